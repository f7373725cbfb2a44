"""Layout -> planar triangle mesh (gmsh) -> scikit-fem ``MeshTri`` with named boundaries.

The 2D counterpart of :func:`flowfem.mesh.build_mesh` for depth-averaged models
(:mod:`flowfem.depth_averaged`): the same planar fluid region
(:func:`flowfem.gmsh_build.planar_fluid`), meshed in the plane instead of extruded. Boundary
groups are the ports, ``wall`` (the outline) and one group per obstacle family; there is no
floor or ceiling. Sizes follow :class:`flowfem.mesh.MeshSizes` (``h_max`` far away, the
obstacle size within the smallest gap of obstacles, refine zones), read as triangle sizes.
2D meshes take well under a second, so they are not cached.
"""

from __future__ import annotations

import numpy as np
import skfem

from . import gmsh_build as gb
from .errors import ParameterError
from .geometry import Layout
from .mesh import MeshSizes

SCALE = gb.SCALE


def _groups_2d(gmsh, layout, surfaces) -> dict[str, list[int]]:
    """Boundary curves of the fluid surfaces by group (ports, families, ``wall``)."""
    tol = gb._tolerance(layout)
    fam_boxes = [(o.family, o.shape.bbox()) for o in layout.obstacles]
    groups: dict[str, list[int]] = {}
    for _, c in gmsh.model.getBoundary([(2, s) for s in surfaces], oriented=False):
        c = abs(c)
        name = next((p.name for p in layout.ports if gb._on_port(gmsh, 1, c, p, tol)), None)
        if name is None:
            bb = gmsh.model.getBoundingBox(1, c)
            name = next((f for f, box in fam_boxes if gb._inside_bbox(bb, box, tol)), "wall")
        groups.setdefault(name, []).append(c)
    return groups


def _set_sizes_2d(gmsh, layout, sizes: MeshSizes, groups) -> None:
    """Background size field: as :func:`flowfem.gmsh_build.set_sizes`, on curves."""
    field = gmsh.model.mesh.field
    gmsh.option.setNumber("Mesh.MeshSizeMin", sizes.h_min * SCALE)
    gmsh.option.setNumber("Mesh.MeshSizeMax", sizes.h_max * SCALE)
    for key in ("MeshSizeExtendFromBoundary", "MeshSizeFromPoints", "MeshSizeFromCurvature"):
        gmsh.option.setNumber(f"Mesh.{key}", 0)
    fields = []
    curves = [c for f in layout.families for c in groups.get(f, [])]
    if curves and sizes.h_obstacle < sizes.h_max:
        dist = field.add("Distance")
        field.setNumbers(dist, "CurvesList", curves)
        field.setNumber(dist, "Sampling", 100)
        thr = field.add("Threshold")
        field.setNumber(thr, "InField", dist)
        field.setNumber(thr, "SizeMin", sizes.h_obstacle * SCALE)
        field.setNumber(thr, "SizeMax", sizes.h_max * SCALE)
        dmin = max(2 * sizes.h_obstacle, 0.5 * (layout.min_gap or 0.0))
        dmax = dmin + (sizes.h_max - sizes.h_obstacle) / sizes.grading
        field.setNumber(thr, "DistMin", dmin * SCALE)
        field.setNumber(thr, "DistMax", dmax * SCALE)
        fields.append(thr)
    for z in layout.refine:
        r = field.add("MathEval")
        field.setString(r, "F", f"Sqrt((x-({z.x * SCALE}))^2+(y-({z.y * SCALE}))^2)")
        thr = field.add("Threshold")
        size = max(z.size, sizes.h_min)
        field.setNumber(thr, "InField", r)
        field.setNumber(thr, "SizeMin", size * SCALE)
        field.setNumber(thr, "SizeMax", sizes.h_max * SCALE)
        field.setNumber(thr, "DistMin", z.radius * SCALE)
        field.setNumber(thr, "DistMax", (z.radius + (sizes.h_max - size) / sizes.grading) * SCALE)
        fields.append(thr)
    if not fields:
        const = field.add("MathEval")
        field.setString(const, "F", f"{sizes.h_max * SCALE}")
        fields.append(const)
    fmin = field.add("Min")
    field.setNumbers(fmin, "FieldsList", fields)
    field.setAsBackgroundMesh(fmin)


def build_mesh_2d(layout: Layout, sizes: MeshSizes | None = None) -> skfem.MeshTri:
    """Mesh the planar fluid region of ``layout`` with triangles (coordinates in metres).

    Parameters
    ----------
    layout : Layout
        The device; its height only enters the default sizes.
    sizes : MeshSizes, optional
        Triangle sizes; defaults as for the 3D mesh (:meth:`MeshSizes.resolve`).

    Returns
    -------
    skfem.MeshTri
        With ``boundaries``: one facet group per port, ``wall`` and each obstacle family.
    """
    if not isinstance(layout, Layout):
        raise ParameterError("layout", type(layout).__name__, "a flowfem.geometry.Layout")
    sizes = (sizes or MeshSizes()).resolve(layout)
    with gb.gmsh_session() as gmsh:
        surfaces = gb.planar_fluid(gmsh, layout)
        gmsh.model.occ.synchronize()
        groups = _groups_2d(gmsh, layout, surfaces)
        gmsh.model.addPhysicalGroup(2, surfaces, name="fluid")
        _set_sizes_2d(gmsh, layout, sizes, groups)
        gmsh.option.setNumber("Mesh.Algorithm", 6)  # Frontal-Delaunay
        gmsh.model.mesh.generate(2)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        order = np.argsort(tags)
        tags, pts = tags[order], coords.reshape(-1, 3)[order, :2] / SCALE
        tri = []
        for s in surfaces:
            for et, conn in zip(*gmsh.model.mesh.getElements(2, s)[::2], strict=True):
                if et == 2:
                    tri.append(np.searchsorted(tags, np.asarray(conn, np.int64)).reshape(-1, 3))
        edges = {}
        for name, curves in groups.items():
            parts = []
            for c in curves:
                for et, conn in zip(*gmsh.model.mesh.getElements(1, c)[::2], strict=True):
                    if et == 1:
                        parts.append(np.searchsorted(tags, np.asarray(conn, np.int64)))
            edges[name] = np.concatenate(parts).reshape(-1, 2)
    t = np.concatenate(tri)
    used = np.unique(t)
    remap = -np.ones(len(tags), dtype=np.int64)
    remap[used] = np.arange(len(used))
    mesh = skfem.MeshTri(pts[used].T.copy(), remap[t].T.copy())
    n = mesh.p.shape[1]
    keys = np.sort(mesh.facets, axis=0)
    keys = keys[0].astype(np.int64) * n + keys[1]
    order = np.argsort(keys)
    boundaries = {}
    for name, e in edges.items():
        k = np.sort(remap[e], axis=1)
        k = k[:, 0] * n + k[:, 1]
        pos = order[np.clip(np.searchsorted(keys, k, sorter=order), 0, len(order) - 1)]
        if np.any(keys[pos] != k):
            raise RuntimeError(f"boundary group {name!r}: edges not found among mesh facets")
        boundaries[name] = np.sort(pos)
    tagged = np.concatenate(list(boundaries.values()))
    if len(np.setdiff1d(mesh.boundary_facets(), tagged)):
        raise RuntimeError("boundary groups do not cover the mesh boundary")
    return mesh.with_boundaries(boundaries)
