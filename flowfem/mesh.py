"""Layout -> tetrahedral mesh (gmsh) -> scikit-fem ``MeshTet`` with named boundaries, cached.

>>> from flowfem.geometry import straight_channel, UM
>>> dm = build_mesh(straight_channel(200 * UM, 80 * UM, 20 * UM))   # doctest: +SKIP
>>> dm.mesh.boundaries.keys()                                       # doctest: +SKIP
dict_keys(['inlet', 'outlet', 'wall', 'floor', 'ceiling'])
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import skfem

from . import topology
from .errors import GeometryError, ParameterError, check_positive, check_range
from .geometry import Layout
from .geometry.layout import size_for_gap
from .provenance import atomic_savez, atomic_write, package_version

log = logging.getLogger(__name__)
MESH_FORMAT = 1


@dataclass(frozen=True)
class MeshSizes:
    """Mesh size control (metres). ``None`` means "choose from the layout".

    Defaults: ``h_max = height / 4``; ``h_obstacle = layout.obstacle_size`` or else
    :func:`~flowfem.geometry.layout.size_for_gap` of ``min_gap`` (at least 4 P2 elements, by
    mean edge length, across the smallest gap); ``h_min`` the smallest requested size.
    ``grading`` is the growth of the element size per unit distance away from a refined
    feature (dimensionless, in (0, 2]).
    """

    h_max: float | None = None
    h_obstacle: float | None = None
    h_min: float | None = None
    grading: float = 0.4

    def resolve(self, layout: Layout) -> MeshSizes:
        """Return sizes with every default filled in, validated against the layout."""
        h_max = layout.height / 4 if self.h_max is None else check_positive("h_max", self.h_max)
        gap = layout.min_gap or layout.height
        if self.h_obstacle is None:
            h_obs = layout.obstacle_size if layout.obstacle_size is not None else size_for_gap(gap)
            h_obs = min(h_obs, h_max)
        else:
            h_obs = check_positive("h_obstacle", self.h_obstacle)
        zone_sizes = [z.size for z in layout.refine]
        h_min_default = min([h_obs, h_max, *zone_sizes])
        h_min = h_min_default if self.h_min is None else check_positive("h_min", self.h_min)
        if h_min > h_max:
            raise ParameterError("h_min", h_min, f"<= h_max = {h_max:g} m")
        if layout.min_gap is not None and layout.min_gap < h_min:
            raise GeometryError(
                "h_min",
                h_min,
                f"<= the layout's smallest gap min_gap = {layout.min_gap:g} m",
                hint="a gap below the minimum mesh size cannot be resolved",
            )
        grading = check_range("grading", self.grading, 0.0, 2.0, lo_open=True)
        return MeshSizes(h_max=h_max, h_obstacle=max(h_obs, h_min), h_min=h_min, grading=grading)


def refined(layout: Layout, sizes: MeshSizes, factor: float) -> tuple[Layout, MeshSizes]:
    """The layout and sizes of the mesh ``factor`` times finer: every size divided by
    ``factor``, the defaulted ones (resolved first) and the layout's refinement zones
    (:class:`~flowfem.geometry.layout.RefineZone`) included, the grading kept.

    A mesh check compares a field with the one on ``refined(layout, sizes, 2)``; halving only
    ``h_max`` would leave a sieve aperture's 0.2 um zone as it was. ``factor = 1`` returns
    the inputs unchanged (the same mesh key)."""
    factor = check_range("refine", factor, 1.0, 8.0)
    if factor == 1.0:
        return layout, sizes
    r = sizes.resolve(layout)
    zones = tuple(replace(z, size=z.size / factor) for z in layout.refine)
    obstacle = None if layout.obstacle_size is None else layout.obstacle_size / factor
    finer = replace(layout, refine=zones, obstacle_size=obstacle)
    return finer, MeshSizes(
        h_max=r.h_max / factor,
        h_obstacle=r.h_obstacle / factor,
        h_min=r.h_min / factor,
        grading=r.grading,
    )


@dataclass(frozen=True)
class MeshQuality:
    """Element statistics of a tetrahedral mesh."""

    n_vertices: int
    n_elements: int
    min_dihedral_deg: float
    max_dihedral_deg: float
    h_min: float
    h_mean: float
    h_max: float


def mesh_quality(p: np.ndarray, t: np.ndarray) -> MeshQuality:
    """Dihedral angles and edge lengths of tets ``t`` (4, E) over points ``p`` (3, N)."""
    X = p[:, t].transpose(2, 1, 0)  # (E, 4, 3)
    faces = [(1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2)]
    normals = []
    for a, b, c in faces:
        n = np.cross(X[:, b] - X[:, a], X[:, c] - X[:, a])
        normals.append(n / np.linalg.norm(n, axis=1, keepdims=True))
    angles = []
    for i in range(4):
        for j in range(i + 1, 4):
            cosang = np.clip(-np.einsum("ij,ij->i", normals[i], normals[j]), -1, 1)
            angles.append(np.degrees(np.arccos(cosang)))
    ang = np.stack(angles)
    edges = np.stack(
        [np.linalg.norm(X[:, i] - X[:, j], axis=1) for i in range(4) for j in range(i + 1, 4)]
    )
    return MeshQuality(
        p.shape[1],
        t.shape[1],
        float(ang.min()),
        float(ang.max()),
        float(edges.min()),
        float(edges.mean()),
        float(edges.max()),
    )


def _facet_keys(tri: np.ndarray, n: int) -> np.ndarray:
    s = np.sort(tri, axis=0).astype(np.int64)
    return (s[0] * n + s[1]) * n + s[2]


def _to_skfem(p: np.ndarray, t: np.ndarray, tris: dict[str, np.ndarray]) -> skfem.MeshTet:
    mesh = topology.attach(skfem.MeshTet(p, t))
    n = p.shape[1]
    keys = _facet_keys(mesh.facets, n)
    order = np.argsort(keys)
    boundaries = {}
    for name, tri in tris.items():
        k = _facet_keys(tri, n)
        pos = np.searchsorted(keys, k, sorter=order)
        idx = order[np.clip(pos, 0, len(order) - 1)]
        if np.any(keys[idx] != k):
            raise RuntimeError(f"boundary group {name!r}: triangles not found among mesh facets")
        boundaries[name] = np.sort(idx)
    tagged = np.concatenate(list(boundaries.values()))
    if len(np.setdiff1d(mesh.boundary_facets(), tagged)) or len(np.unique(tagged)) != len(tagged):
        raise RuntimeError("boundary groups do not partition the mesh boundary")
    return topology.share(mesh, mesh.with_boundaries(boundaries))


@dataclass
class DeviceMesh:
    """A meshed device: the skfem mesh (metres), its layout, sizes, quality and content hash."""

    mesh: skfem.MeshTet
    layout: Layout
    sizes: MeshSizes
    quality: MeshQuality
    key: str
    msh_path: Path | None = None
    timings: dict = field(default_factory=dict)
    from_cache: bool = False

    @property
    def wall_groups(self) -> tuple[str, ...]:
        return tuple(
            n for n in self.mesh.boundaries if n not in {p.name for p in self.layout.ports}
        )

    def __repr__(self):
        q = self.quality
        return (
            f"DeviceMesh({self.layout.name!r}, {q.n_elements} tets, {q.n_vertices} vertices, "
            f"min dihedral {q.min_dihedral_deg:.1f} deg, groups={list(self.mesh.boundaries)}, "
            f"key={self.key[:12]}{', cached' if self.from_cache else ''})"
        )

    def to_vtu(self, path) -> Path:
        """Write the linear mesh with a cell-independent boundary-free view for ParaView."""
        import meshio

        path = Path(path)
        m = meshio.Mesh(self.mesh.p.T, [("tetra", self.mesh.t.T)])
        return atomic_write(path, lambda tmp: meshio.write(tmp, m), suffix=".vtu")


def save_cached_mesh(npz: Path, mesh: skfem.MeshTet, **meta) -> None:
    """Write a mesh and its boundary groups to the cache file ``npz`` (atomically), with
    ``meta`` and the package version as JSON."""
    atomic_savez(
        npz,
        p=mesh.p,
        t=mesh.t,
        **{f"tri:{k}": mesh.facets[:, v] for k, v in mesh.boundaries.items()},
        meta=json.dumps(meta | {"version": package_version()}),
    )


def load_cached_mesh(npz: Path) -> skfem.MeshTet:
    """The mesh of a cache file written by :func:`save_cached_mesh`."""
    with np.load(npz) as d:
        tris = {k[4:]: d[k] for k in d.files if k.startswith("tri:")}
        return _to_skfem(d["p"], d["t"], tris)


def content_key(**parts) -> str:
    """SHA-256 of ``parts`` (JSON, sorted keys) and the gmsh version: a mesh cache key."""
    import gmsh

    blob = json.dumps(parts | {"gmsh": gmsh.__version__}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def mesh_key(layout: Layout, sizes: MeshSizes) -> str:
    """Content hash of everything that determines the mesh."""
    return content_key(layout=layout.describe(), sizes=asdict(sizes), format=MESH_FORMAT)


def default_cache_dir() -> Path:
    """``$BACTOSIM_CACHE`` or ``.cache/bactosim`` under the current directory."""
    return Path(os.environ.get("BACTOSIM_CACHE", ".cache/bactosim"))


def build_mesh(
    layout: Layout,
    sizes: MeshSizes | None = None,
    *,
    cache_dir: str | os.PathLike | None = None,
    use_cache: bool = True,
    force: bool = False,
    write_msh: bool = True,
    algorithm3d: int = 10,
) -> DeviceMesh:
    """Mesh ``layout`` with gmsh and return a :class:`DeviceMesh`.

    Parameters
    ----------
    layout : Layout
        The device.
    sizes : MeshSizes, optional
        Size control; defaults from the layout (see :class:`MeshSizes`).
    cache_dir : path, optional
        Where meshes are cached by content hash (default :func:`default_cache_dir`).
    use_cache, force : bool
        Read the cache if present / rebuild even if it is.
    write_msh : bool
        Also write ``mesh.msh`` (opens in gmsh) next to the cached arrays.
    algorithm3d : int
        gmsh's 3D algorithm (1 Delaunay, 10 HXT).
    """
    if not isinstance(layout, Layout):
        raise ParameterError("layout", type(layout).__name__, "a flowfem.geometry.Layout")
    sizes = (sizes or MeshSizes()).resolve(layout)
    key = mesh_key(layout, sizes)
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    npz = folder / "meshes" / key[:16] / "mesh.npz"
    if use_cache and not force and npz.exists():
        t0 = time.perf_counter()
        mesh = load_cached_mesh(npz)
        log.info("mesh %s loaded from cache %s", layout.name, npz.parent)
        msh = npz.with_name("mesh.msh")
        return DeviceMesh(
            mesh,
            layout,
            sizes,
            mesh_quality(mesh.p, mesh.t),
            key,
            msh if msh.exists() else None,
            {"load_s": time.perf_counter() - t0},
            from_cache=True,
        )
    timings = {}
    from . import gmsh_build as gb
    from .progress import bar

    with gb.gmsh_session() as gmsh, bar(3, f"meshing {layout.name}", "stage") as pb:
        t0 = time.perf_counter()
        log.info(
            "meshing %s: h_max %.3g m, near obstacles %.3g m, h_min %.3g m",
            layout.name,
            sizes.h_max,
            sizes.h_obstacle,
            sizes.h_min,
        )
        vol, groups = gb.build_geometry(gmsh, layout)
        gmsh.model.addPhysicalGroup(3, [vol], name="fluid")
        for name, surfs in groups.items():
            gmsh.model.addPhysicalGroup(2, surfs, name=name)
        gb.set_sizes(gmsh, layout, sizes, groups)
        gmsh.option.setNumber("Mesh.Algorithm3D", algorithm3d)
        timings["geometry_s"] = time.perf_counter() - t0
        pb.update()
        gmsh.model.mesh.generate(3)
        timings["mesh_s"] = time.perf_counter() - t0 - timings["geometry_s"]
        pb.update()
        p, t, tris = gb.extract(gmsh, vol, groups)
        pb.update()
        msh_path = None
        if use_cache or write_msh:
            npz.parent.mkdir(parents=True, exist_ok=True)
        if write_msh:
            msh_path = npz.with_name("mesh.msh")
            atomic_write(msh_path, lambda tmp: gmsh.write(str(tmp)), suffix=".msh")
    mesh = _to_skfem(p.T.copy(), t.T.copy(), {k: v.T for k, v in tris.items()})
    if use_cache:
        save_cached_mesh(npz, mesh, layout=layout.describe(), sizes=asdict(sizes))
    q = mesh_quality(mesh.p, mesh.t)
    log.info(
        "meshed %s: %d tets, min dihedral %.1f deg in %.1f s",
        layout.name,
        q.n_elements,
        q.min_dihedral_deg,
        timings["mesh_s"],
    )
    return DeviceMesh(mesh, layout, sizes, q, key, msh_path, timings)
