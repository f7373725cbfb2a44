"""Build a layout in gmsh (OpenCASCADE), tag its boundaries, mesh it and read the mesh back.

Internally gmsh works in micrometres (``SCALE = 1e6`` per metre): OCC's tolerances are absolute
(about 1e-7), so a model drawn in metres would lose its features.
"""

from __future__ import annotations

import contextlib
import logging

import numpy as np

from .errors import GeometryError

SCALE = 1e6  # gmsh model units per metre
log = logging.getLogger(__name__)


@contextlib.contextmanager
def gmsh_session(verbose: bool = False):
    """Initialise gmsh for one model and finalise it afterwards (even on error)."""
    import gmsh

    was = gmsh.isInitialized()
    if not was:
        gmsh.initialize(interruptible=False)
    gmsh.option.setNumber("General.Terminal", 1 if verbose else 0)
    gmsh.option.setNumber("General.NumThreads", 1)
    gmsh.model.add("device")
    try:
        yield gmsh
    finally:
        gmsh.model.remove()
        if not was:
            gmsh.finalize()


def _on_port(gmsh, dim, tag, port, tol) -> bool:
    """True if the entity's xy bounding box lies on the port segment."""
    x0, y0, _, x1, y1, _ = gmsh.model.getBoundingBox(dim, tag)
    d = port.distance(np.array([[x0, y0], [x1, y1]]) / SCALE) * SCALE
    return bool(np.all(d < tol))


def _inside_bbox(bb, box, tol) -> bool:
    x0, y0, _, x1, y1, _ = bb
    bx0, by0, bx1, by1 = (v * SCALE for v in box)
    return x0 >= bx0 - tol and y0 >= by0 - tol and x1 <= bx1 + tol and y1 <= by1 + tol


def _tolerance(layout) -> float:
    """Geometric tolerance (gmsh units) for classifying boundary entities."""
    return 1e-3 * min(layout.min_gap or layout.height, layout.height) * SCALE


def planar_fluid(gmsh, layout) -> list[int]:
    """Create the planar fluid region (outline minus obstacles, pockets not joined to every
    port dropped) in the plane z = 0; return the tags of its surfaces (one after fusing)."""
    occ = gmsh.model.occ
    tol = _tolerance(layout)
    base = layout.outline.occ(gmsh, SCALE)
    if layout.obstacles:
        tools = [t for o in layout.obstacles for t in o.shape.occ(gmsh, SCALE)]
        surfaces, _ = occ.cut(base, tools)
    else:
        surfaces = base
    occ.synchronize()
    surfaces = [s for s in surfaces if s[0] == 2]
    # Which surface pieces touch each port: obstacles may split the fluid into pieces.
    touches = {}
    for s in surfaces:
        curves = gmsh.model.getBoundary([s], oriented=False)
        touches[s[1]] = {
            p.name for p in layout.ports for c in curves if _on_port(gmsh, 1, abs(c[1]), p, tol)
        }
    found = set().union(*touches.values()) if touches else set()
    for p in layout.ports:
        if p.name not in found:
            raise GeometryError(
                f"port {p.name!r}",
                (p.p0, p.p1),
                "a segment of the layout's outer boundary "
                "(no boundary edge of the fluid region lies on it)",
            )
    names = {p.name for p in layout.ports}
    keep = [t for t, n in touches.items() if n == names]
    if not keep:
        raise GeometryError(
            "obstacles",
            f"{len(layout.obstacles)} obstacles",
            "obstacles that leave a fluid path joining every inlet and outlet "
            "(the fluid region splits into pieces touching "
            f"{[sorted(v) for v in touches.values()]})",
        )
    drop = [(2, t) for t in touches if t not in keep]
    if drop:
        log.warning("dropping %d closed fluid pocket(s) not connected to the ports", len(drop))
        occ.remove(drop, recursive=True)
    if len(keep) > 1:
        fused, _ = occ.fuse([(2, keep[0])], [(2, t) for t in keep[1:]])
        keep = [t for d, t in fused if d == 2]
    return keep


def build_geometry(gmsh, layout) -> tuple[int, dict[str, list[int]]]:
    """Create the extruded fluid volume; return its tag and the boundary surfaces by group."""
    occ = gmsh.model.occ
    tol = _tolerance(layout)
    keep = planar_fluid(gmsh, layout)
    H = layout.height * SCALE
    out = occ.extrude([(2, t) for t in keep], 0.0, 0.0, H)
    occ.synchronize()
    vols = [t for d, t in out if d == 3]
    if len(vols) != 1:
        raise GeometryError("layout", layout.name, f"one fluid volume (got {len(vols)})")
    vol = vols[0]
    groups: dict[str, list[int]] = {}
    fam_boxes = [(o.family, o.shape.bbox()) for o in layout.obstacles]
    for _, s in gmsh.model.getBoundary([(3, vol)], oriented=False):
        s = abs(s)
        bb = gmsh.model.getBoundingBox(2, s)
        if bb[5] - bb[2] < tol:
            name = "floor" if abs(bb[2]) < tol else "ceiling"
        else:
            name = next((p.name for p in layout.ports if _on_port(gmsh, 2, s, p, tol)), None)
            if name is None:
                name = next((f for f, box in fam_boxes if _inside_bbox(bb, box, tol)), "wall")
        groups.setdefault(name, []).append(s)
    for p in layout.ports:
        if p.name not in groups:
            raise GeometryError(f"port {p.name!r}", (p.p0, p.p1), "a face of the extruded device")
    return vol, groups


def set_sizes(gmsh, layout, sizes, groups) -> None:
    """Background mesh size: h_max far away, refined next to obstacles and in refine zones."""
    opt = gmsh.option
    opt.setNumber("Mesh.MeshSizeMin", sizes.h_min * SCALE)
    opt.setNumber("Mesh.MeshSizeMax", sizes.h_max * SCALE)
    opt.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
    opt.setNumber("Mesh.MeshSizeFromPoints", 0)
    opt.setNumber("Mesh.MeshSizeFromCurvature", 0)
    field = gmsh.model.mesh.field
    fields = []
    obstacle_surfs = [s for f in layout.families for s in groups.get(f, [])]
    if obstacle_surfs and sizes.h_obstacle < sizes.h_max:
        ext = (
            max(
                layout.height,
                *(
                    np.ptp(np.reshape(o.shape.bbox(), (2, 2)), axis=0).max()
                    for o in layout.obstacles
                ),
            )
            * SCALE
        )
        dist = field.add("Distance")
        field.setNumbers(dist, "SurfacesList", obstacle_surfs)
        field.setNumber(
            dist, "Sampling", int(np.clip(2 * ext / (sizes.h_obstacle * SCALE), 20, 400))
        )
        thr = field.add("Threshold")
        field.setNumber(thr, "InField", dist)
        field.setNumber(thr, "SizeMin", sizes.h_obstacle * SCALE)
        field.setNumber(thr, "SizeMax", sizes.h_max * SCALE)
        # keep the fine size across the whole of the smallest gap, then grade
        dmin = max(2 * sizes.h_obstacle, 0.5 * (layout.min_gap or 0.0))
        field.setNumber(thr, "DistMin", dmin * SCALE)
        field.setNumber(
            thr, "DistMax", (dmin + (sizes.h_max - sizes.h_obstacle) / sizes.grading) * SCALE
        )
        fields.append(thr)
    for z in layout.refine:
        r = field.add("MathEval")
        field.setString(r, "F", f"Sqrt((x-({z.x * SCALE}))^2+(y-({z.y * SCALE}))^2)")
        thr = field.add("Threshold")
        field.setNumber(thr, "InField", r)
        size = max(z.size, sizes.h_min)
        field.setNumber(thr, "SizeMin", size * SCALE)
        field.setNumber(thr, "SizeMax", sizes.h_max * SCALE)
        field.setNumber(thr, "DistMin", z.radius * SCALE)
        field.setNumber(thr, "DistMax", (z.radius + (sizes.h_max - size) / sizes.grading) * SCALE)
        fields.append(thr)
    if fields:
        fmin = field.add("Min")
        field.setNumbers(fmin, "FieldsList", fields)
        field.setAsBackgroundMesh(fmin)
    else:
        opt.setNumber("Mesh.MeshSizeFromPoints", 0)
        field.setAsBackgroundMesh(_constant(gmsh, sizes.h_max * SCALE))


def _constant(gmsh, h) -> int:
    f = gmsh.model.mesh.field.add("MathEval")
    gmsh.model.mesh.field.setString(f, "F", f"{h}")
    return f


def extract(gmsh, vol, groups):
    """Read nodes (metres), tetrahedra and boundary triangles per group from gmsh."""
    tags, coords, _ = gmsh.model.mesh.getNodes()
    order = np.argsort(tags)
    tags = tags[order]
    pts = coords.reshape(-1, 3)[order] / SCALE
    _, _, conn = gmsh.model.mesh.getElements(3, vol)
    tets = np.searchsorted(tags, np.asarray(conn[0], dtype=np.int64)).reshape(-1, 4)
    used = np.unique(tets)
    remap = -np.ones(len(tags), dtype=np.int64)
    remap[used] = np.arange(len(used))
    tris = {}
    for name, surfs in groups.items():
        parts = []
        for s in surfs:
            etypes, _, econn = gmsh.model.mesh.getElements(2, s)
            for et, c in zip(etypes, econn, strict=True):
                if et == 2:  # 3-node triangle
                    parts.append(np.searchsorted(tags, np.asarray(c, np.int64)).reshape(-1, 3))
        tris[name] = remap[np.concatenate(parts)] if parts else np.zeros((0, 3), np.int64)
    return pts[used], remap[tets], tris
