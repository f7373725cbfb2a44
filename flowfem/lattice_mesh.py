"""Periodic tetrahedral mesh of one cell of a DLD post lattice (gmsh OCC), cached on disk.

The cell is the parallelogram ``P = {s1 a1 + s2 a2 : |s1|, |s2| <= 1/2}`` of
:class:`flowfem.lattice.LatticeCell` minus its post, extruded to ``0 <= z <= height``. Its
boundary groups are

``post``, ``floor`` (z = 0), ``ceiling`` (z = height), ``left`` / ``right`` (s1 = -+1/2,
the planes x = -+lambda_r / 2) and ``front`` / ``back`` (s2 = -+1/2, parallel to a1).

The mesh is periodic: gmsh meshes ``left`` and ``front`` and copies their triangles to
``right = left + a1`` and ``back = front + a2`` (``gmsh.model.mesh.setPeriodic``), so every
vertex of ``right`` has a vertex of ``left`` at ``x - a1`` (and ``back`` / ``front`` with
``a2``) up to round-off: :func:`periodic_vertex_pairs` finds and checks those pairs.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import skfem

from .errors import GeometryError, ParameterError, check_positive, check_range
from .geometry.layout import size_for_gap
from .lattice import LatticeCell, support
from .mesh import (
    MeshQuality,
    _to_skfem,
    content_key,
    default_cache_dir,
    load_cached_mesh,
    mesh_quality,
    save_cached_mesh,
)

log = logging.getLogger(__name__)
LATTICE_MESH_FORMAT = 1
FACES = ("left", "right", "front", "back")
"""The periodic faces: ``right = left + a1``, ``back = front + a2``."""
PAIRS = (("right", "left", 0), ("back", "front", 1))
"""``(image, source, k)``: the face ``image`` is ``source`` translated by lattice vector k."""
MATCH_RTOL = 1e-9
"""Relative tolerance (of the cell size) for matching periodic vertices; gmsh copies them by the
affine map, so they agree to round-off (~1e-15 of the cell)."""


@dataclass(frozen=True)
class LatticeSizes:
    """Mesh sizes of a lattice cell (m) and the grading (growth of the element size per unit
    distance from the post, dimensionless, in (0, 2]).

    ``gap`` is the smallest fluid gap between the post and its images,
    ``min_k 2 (w_k - r_k)`` with ``w_k`` the cell's half width along the face normal ``n_k``
    and ``r_k = max(h_post(n_k), h_post(-n_k))`` the post's reach (support function).
    """

    h_max: float
    h_post: float
    grading: float
    gap: float


@dataclass
class LatticeMesh:
    """A meshed lattice cell: skfem mesh (m) with the boundary groups of the module docstring."""

    cell: LatticeCell
    mesh: skfem.MeshTet
    sizes: LatticeSizes
    quality: MeshQuality
    key: str
    timings: dict = field(default_factory=dict)
    from_cache: bool = False

    def __repr__(self):
        q = self.quality
        return (
            f"LatticeMesh({q.n_elements} tets, {q.n_vertices} vertices, h_max "
            f"{self.sizes.h_max:.3g} m, h_post {self.sizes.h_post:.3g} m, min dihedral "
            f"{q.min_dihedral_deg:.1f} deg, key={self.key[:12]}"
            f"{', cached' if self.from_cache else ''})"
        )


def cell_gaps(cell: LatticeCell) -> tuple[float, float]:
    """Fluid gaps (m) between the post and its images across the two face pairs:
    ``g_k = 2 (w_k - max(h(n_k), h(-n_k)))`` with ``h`` the post's support function."""
    out = []
    for _, (nx, ny), half in cell.half_widths():
        reach = max(support(cell.post, nx, ny), support(cell.post, -nx, -ny))
        out.append(2.0 * (half - reach))
    return out[0], out[1]


def resolve_sizes(cell: LatticeCell, h_max=None, h_post=None, grading=0.4) -> LatticeSizes:
    """Fill in the defaults of :func:`build_lattice_mesh`: ``h_max = height / 4``,
    ``h_post = size_for_gap(gap)`` (at least 4 P2 elements across the smallest gap), at most
    ``h_max``."""
    gap = min(cell_gaps(cell))
    hm = cell.height / 4 if h_max is None else check_positive("h_max", h_max, unit="m")
    hp = (
        min(size_for_gap(gap), hm) if h_post is None else check_positive("h_post", h_post, unit="m")
    )
    if hp > hm:
        raise ParameterError("h_post", hp, f"<= h_max = {hm:g} m")
    if hp > gap:
        raise GeometryError(
            "h_post", hp, f"<= the smallest gap {gap:g} m", hint="the gap would not be resolved"
        )
    g = check_range("grading", grading, 0.0, 2.0, lo_open=True)
    return LatticeSizes(float(hm), float(hp), float(g), float(gap))


def lattice_mesh_key(cell: LatticeCell, sizes: LatticeSizes) -> str:
    """Content hash of everything that determines the mesh."""
    return content_key(cell=cell.as_dict(), sizes=asdict(sizes), format=LATTICE_MESH_FORMAT)


def _face_name(cell: LatticeCell, bb, centre, tol_z, tol_s) -> str:
    """Boundary group of a face from its bounding box and centre of mass (gmsh units)."""
    from .gmsh_build import SCALE

    if bb[5] - bb[2] < tol_z:
        return "floor" if abs(bb[2]) < tol_z else "ceiling"
    s1, s2 = cell.fractional(np.asarray(centre[:2]) / SCALE)
    for s, lo, hi in ((s1, "left", "right"), (s2, "front", "back")):
        if abs(abs(s) - 0.5) < tol_s:
            return hi if s > 0 else lo
    return "post"


def build_cell_geometry(gmsh, cell: LatticeCell) -> tuple[int, dict[str, list[int]]]:
    """Create the cell's fluid volume in OCC (micrometres); return its tag and the surfaces of
    each boundary group."""
    from .gmsh_build import SCALE

    occ = gmsh.model.occ
    pts = [occ.addPoint(x * SCALE, y * SCALE, 0.0) for x, y in cell.corners()]
    lines = [occ.addLine(pts[i], pts[(i + 1) % 4]) for i in range(4)]
    base = occ.addPlaneSurface([occ.addCurveLoop(lines)])
    surfs, _ = occ.cut([(2, base)], cell.post.occ(gmsh, SCALE))
    surfs = [s for s in surfs if s[0] == 2]
    if len(surfs) != 1:
        raise GeometryError("post", type(cell.post).__name__, "a post leaving one fluid region")
    out = occ.extrude(surfs, 0.0, 0.0, cell.height * SCALE)
    occ.synchronize()
    vols = [t for d, t in out if d == 3]
    vol = vols[0]
    tol_z = 1e-6 * cell.height * SCALE
    groups: dict[str, list[int]] = {}
    for _, s in gmsh.model.getBoundary([(3, vol)], oriented=False):
        s = abs(s)
        name = _face_name(
            cell,
            gmsh.model.getBoundingBox(2, s),
            gmsh.model.occ.getCenterOfMass(2, s),
            tol_z,
            1e-6,
        )
        groups.setdefault(name, []).append(s)
    missing = [g for g in ("post", "floor", "ceiling", *FACES) if g not in groups]
    if missing:
        raise GeometryError("cell", cell.as_dict(), f"a cell with all its faces (no {missing})")
    return vol, groups


def _translation(vector_m) -> list[float]:
    """Row-major 4x4 affine matrix of the translation by ``vector_m`` (m) in gmsh units."""
    from .gmsh_build import SCALE

    tx, ty = np.asarray(vector_m, dtype=float) * SCALE
    return [1.0, 0.0, 0.0, tx, 0.0, 1.0, 0.0, ty, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]


def set_periodic(gmsh, cell: LatticeCell, groups) -> None:
    """Tie ``right`` to ``left`` by ``a1`` and ``back`` to ``front`` by ``a2``."""
    vectors = (cell.a1, cell.a2)
    for image, source, k in PAIRS:
        if len(groups[image]) != 1 or len(groups[source]) != 1:
            raise GeometryError(
                "cell", cell.as_dict(), f"one surface on each of {image!r} and {source!r}"
            )
        gmsh.model.mesh.setPeriodic(2, groups[image], groups[source], _translation(vectors[k]))


def set_post_sizes(gmsh, cell: LatticeCell, sizes: LatticeSizes, groups) -> None:
    """Background size: ``h_post`` up to ``max(2 h_post, min(gap, D) / 2)`` from the post
    (``D`` its width; the whole gap fine when the gap is no wider than the post), then
    growing by ``grading`` per unit distance to ``h_max`` (as
    :func:`flowfem.gmsh_build.set_sizes` does next to obstacles)."""
    from .gmsh_build import SCALE, _constant

    opt, fld = gmsh.option, gmsh.model.mesh.field
    opt.setNumber("Mesh.MeshSizeMin", sizes.h_post * SCALE)
    opt.setNumber("Mesh.MeshSizeMax", sizes.h_max * SCALE)
    for name in ("MeshSizeExtendFromBoundary", "MeshSizeFromPoints", "MeshSizeFromCurvature"):
        opt.setNumber(f"Mesh.{name}", 0)
    if sizes.h_post >= sizes.h_max:
        fld.setAsBackgroundMesh(_constant(gmsh, sizes.h_max * SCALE))
        return
    ext = max(cell.height, cell.row_period, cell.lateral_period) * SCALE
    dist = fld.add("Distance")
    fld.setNumbers(dist, "SurfacesList", groups["post"])
    fld.setNumber(dist, "Sampling", int(np.clip(2 * ext / (sizes.h_post * SCALE), 20, 400)))
    thr = fld.add("Threshold")
    fld.setNumber(thr, "InField", dist)
    fld.setNumber(thr, "SizeMin", sizes.h_post * SCALE)
    fld.setNumber(thr, "SizeMax", sizes.h_max * SCALE)
    # the whole gap fine (DLD cells: gap ~ post size), but no farther out than the post's
    # own size, so that a small post in a wide cell does not refine the whole cell
    reach = max(support(cell.post, c, s) for c, s in ((1, 0), (-1, 0), (0, 1), (0, -1)))
    dmin = max(2 * sizes.h_post, 0.5 * min(sizes.gap, 2 * reach))
    fld.setNumber(thr, "DistMin", dmin * SCALE)
    fld.setNumber(thr, "DistMax", (dmin + (sizes.h_max - sizes.h_post) / sizes.grading) * SCALE)
    fld.setAsBackgroundMesh(thr)


def _mesh_with_gmsh(cell, sizes, verbose, algorithm3d):
    from . import gmsh_build as gb

    timings = {}
    with gb.gmsh_session(verbose) as gmsh:
        t0 = time.perf_counter()
        vol, groups = build_cell_geometry(gmsh, cell)
        gmsh.model.addPhysicalGroup(3, [vol], name="fluid")
        for name, surfs in groups.items():
            gmsh.model.addPhysicalGroup(2, surfs, name=name)
        set_periodic(gmsh, cell, groups)
        set_post_sizes(gmsh, cell, sizes, groups)
        gmsh.option.setNumber("Mesh.Algorithm3D", algorithm3d)
        timings["geometry_s"] = time.perf_counter() - t0
        gmsh.model.mesh.generate(3)
        timings["mesh_s"] = time.perf_counter() - t0 - timings["geometry_s"]
        p, t, tris = gb.extract(gmsh, vol, groups)
    mesh = _to_skfem(p.T.copy(), t.T.copy(), {k: v.T for k, v in tris.items()})
    return mesh, timings


def build_lattice_mesh(
    cell: LatticeCell,
    *,
    h_max: float | None = None,
    h_post: float | None = None,
    grading: float = 0.4,
    cache_dir=None,
    use_cache: bool = True,
    verbose: bool = False,
    algorithm3d: int = 10,
) -> LatticeMesh:
    """Mesh one periodic lattice cell.

    Parameters
    ----------
    cell : LatticeCell
        The cell and its post.
    h_max : float, optional
        Element size away from the post (m); default ``height / 4``.
    h_post : float, optional
        Element size at the post and across the smallest gap (m); default
        :func:`flowfem.geometry.layout.size_for_gap` of that gap (see :class:`LatticeSizes`).
    grading : float
        Growth of the size per unit distance from the post, in (0, 2].
    cache_dir : path, optional
        Meshes are cached by content hash under ``<cache_dir>/lattice_meshes`` (default
        :func:`flowfem.mesh.default_cache_dir`).
    use_cache : bool
        Read and write the cache.
    verbose : bool
        Let gmsh print to the terminal.
    algorithm3d : int
        gmsh's 3D algorithm (1 Delaunay, 10 HXT).

    Returns
    -------
    LatticeMesh
        With ``mesh.boundaries`` ``post``, ``floor``, ``ceiling``, ``left``, ``right``,
        ``front``, ``back``; its periodic vertices checked by :func:`periodic_vertex_pairs`.
    """
    if not isinstance(cell, LatticeCell):
        raise ParameterError("cell", type(cell).__name__, "a flowfem.lattice.LatticeCell")
    sizes = resolve_sizes(cell, h_max, h_post, grading)
    key = lattice_mesh_key(cell, sizes)
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    npz = folder / "lattice_meshes" / key[:16] / "mesh.npz"
    if use_cache and npz.exists():
        t0 = time.perf_counter()
        mesh = load_cached_mesh(npz)
        q = mesh_quality(mesh.p, mesh.t)
        timings = {"load_s": time.perf_counter() - t0}
        return LatticeMesh(cell, mesh, sizes, q, key, timings, from_cache=True)
    mesh, timings = _mesh_with_gmsh(cell, sizes, verbose, algorithm3d)
    periodic_vertex_pairs(cell, mesh)  # raises if gmsh did not make the faces periodic
    if use_cache:
        save_cached_mesh(npz, mesh, cell=cell.as_dict(), sizes=asdict(sizes))
    q = mesh_quality(mesh.p, mesh.t)
    log.info(
        "meshed lattice cell: %d tets, min dihedral %.1f deg in %.1f s",
        q.n_elements,
        q.min_dihedral_deg,
        timings["mesh_s"],
    )
    return LatticeMesh(cell, mesh, sizes, q, key, timings)


def match_points(src: np.ndarray, dst: np.ndarray, shift, tol: float) -> np.ndarray:
    """Index ``j`` into ``src`` (N, 3) with ``src[j] + shift == dst[i]`` for each row of ``dst``
    (M, 3), to ``tol`` (m); raise ``RuntimeError`` if a point has no partner."""
    from scipy.spatial import cKDTree

    moved = src.copy()
    moved[:, : len(shift)] += shift
    dist, j = cKDTree(moved).query(dst)
    if len(dst) and (len(src) == 0 or dist.max() > tol):
        worst = float(dist.max()) if len(src) else float("inf")
        raise RuntimeError(f"periodic faces do not match: a point is {worst:.3g} m off its image")
    return j


def face_vertices(mesh: skfem.MeshTet, name: str) -> np.ndarray:
    """Indices of the vertices on boundary group ``name``."""
    return np.unique(mesh.facets[:, mesh.boundaries[name]])


def periodic_vertex_pairs(cell: LatticeCell, mesh: skfem.MeshTet) -> dict[str, np.ndarray]:
    """``{"right": (M, 2), "back": (M', 2)}``: rows ``(image vertex, source vertex)`` with
    ``x_image = x_source + a_k`` to ``MATCH_RTOL`` of the cell size (raises otherwise)."""
    tol = MATCH_RTOL * max(cell.row_period, cell.lateral_period, cell.height)
    vectors = (cell.a1, cell.a2)
    out = {}
    for image, source, k in PAIRS:
        vi, vs = face_vertices(mesh, image), face_vertices(mesh, source)
        if len(vi) != len(vs):
            raise RuntimeError(f"{image!r} has {len(vi)} vertices, {source!r} {len(vs)}")
        j = match_points(mesh.p[:, vs].T, mesh.p[:, vi].T, vectors[k], tol)
        out[image] = np.column_stack([vi, vs[j]])
    return out
