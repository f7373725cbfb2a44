"""A drawing's contours -> a :class:`~flowfem.geometry.Layout`, refusing what breaks a rule.

Order of work, each step naming the entity it refuses:

1. every layer of the map is in the file (else: the layers found); no unsupported entity on
   a mapped layer; layers the map does not use are reported and left out;
2. geometry layers (outline, obstacles): GDS paths of zero width refused, others become
   their outline; open pieces chained into loops (an open end left over is refused);
   vertices merged, slivers dropped, self-crossing contours refused; each contour its exact
   primitive (:func:`flowfem.cad.heal.primitive`);
3. the outline is the union of its contours: one region without holes;
4. obstacles: touching or overlapping contours of a family are one obstacle; an obstacle
   must overlap the outline, must not cross it (unless its family is a wall bump) and must
   not overlap an obstacle of another family;
5. ports: a line marker must lie on the outline's boundary (within the mesher's tolerance,
   1e-3 of the smallest gap); a marker polygon's port is the one straight piece of the
   boundary inside it; a label on the port layer within one port length names it; names
   must be unique and no obstacle may cover a port.
"""

from __future__ import annotations

import logging

import numpy as np

from ..geometry import Layout, Obstacle, Union
from .drawing import Drawing, require, um
from .heal import chain, crossing, is_sliver, merge_vertices, primitive
from .layers import LayerMap
from .measure import measure
from .planar import to_shapely
from .ports import ports

log = logging.getLogger(__name__)
MEASURE_CHORD = 1e-9


def _closed_contours(drawing, keys, report, *, merge_tol, chord_tol, fit_curves):
    """Step 2 for the layers ``keys``: the primitives, with the contour each came from."""
    out = []
    for key in keys:
        drawing.refuse_unsupported(
            key,
            "LINE, ARC, CIRCLE, ELLIPSE, LWPOLYLINE, POLYLINE, SPLINE, INSERT (DXF) or "
            "boundaries and paths (GDS) on a geometry layer",
        )
        closed, pieces = [], []
        for c in drawing.on(key):
            if c.width is not None:
                if c.width <= 0:
                    raise drawing.error(
                        c.entity,
                        "a path of non-zero width on a geometry layer",
                        layer=key,
                        where=c.points[0],
                    )
                if c.outline is None:
                    raise drawing.error(
                        c.entity,
                        "a path whose outline is one polygon",
                        layer=key,
                        where=c.points[0],
                    )
                closed.append(type(c)(key, c.entity, c.outline, True))
            elif c.closed:
                closed.append(c)
            else:
                pieces.append(c)
        loops, left = chain(pieces, merge_tol)
        if left:
            c = left[0]
            raise drawing.error(
                c.entity,
                f"a closed contour (its ends are {um(c.points[0])} and {um(c.points[-1])}, "
                f"no other piece within merge_tol = {merge_tol * 1e6:g} um)",
                layer=key,
                where=c.points[-1],
            )
        report["chained"] += sum(1 for lp in loops if lp.entity.startswith("loop of"))
        for c in closed + loops:
            pts = np.asarray(c.points)
            if c.shape is None:
                pts, merged = merge_vertices(pts, merge_tol, True)
                report["merged_vertices"] += merged
            if is_sliver(pts, merge_tol):  # curves too: a CIRCLE of radius < merge_tol
                report["warnings"].append(
                    f"{c.entity} on {key!r} at {um(c.points[0])}: "
                    "zero-area or sliver contour dropped"
                )
                continue
            if c.shape is None:
                at = crossing(pts)
                if at is not None:
                    raise drawing.error(
                        c.entity, "a simple contour (it crosses itself)", layer=key, where=at
                    )
                c = type(c)(key, c.entity, pts, True)
            shape = primitive(c, chord_tol, fit_curves)
            kind = type(shape).__name__
            if c.shape is None and kind in ("Circle", "Ellipse"):
                report["curves_recognised"] += 1
            out.append((shape, c))
    return out


def _components(items, chord):
    """Group (shape, contour) items whose shapes touch or overlap; keeps file order."""
    geoms = [to_shapely(s, chord) for s, _ in items]
    parent = list(range(len(items)))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    sg = require("shapely")
    tree = sg.STRtree(geoms)
    for i, g in enumerate(geoms):
        for j in tree.query(g, predicate="intersects"):
            a, b = find(i), find(int(j))
            if a != b:
                parent[max(a, b)] = min(a, b)
    groups: dict[int, list[int]] = {}
    for i in range(len(items)):
        groups.setdefault(find(i), []).append(i)
    return [(idx, sg.unary_union([geoms[i] for i in idx])) for idx in groups.values()]


def _joined(items, idx, geom, chord_tol, fit_curves, report):
    """The shape of a group of touching contours: the one primitive, or the union of the
    parts; a group of polygons that together trace one circle or ellipse (a curve a GDS
    writer split into pieces, e.g. gdstk's 199-vertex limit) becomes that curve."""
    parts = tuple(items[i][0] for i in idx)
    if len(parts) == 1:
        return parts[0]
    if fit_curves and all(items[i][1].shape is None for i in idx) and geom.geom_type == "Polygon":
        ring = np.asarray(geom.exterior.coords)[:-1]
        c = type(items[idx[0]][1])(items[idx[0]][1].layer, "joined", ring, True)
        fit = primitive(c, chord_tol, True)
        if type(fit).__name__ in ("Circle", "Ellipse"):
            report["curves_recognised"] += 1
            return fit
    return Union(parts)


def _outline(drawing, layers, report, kw):
    """Step 3: the outline shape and its polygon."""
    o_keys = drawing.layers_for(layers.outline, "outline")
    outline_items = _closed_contours(drawing, o_keys, report, **kw)
    if not outline_items:
        raise drawing.error(f"outline layers {o_keys}", "at least one closed contour")
    comps = _components(outline_items, MEASURE_CHORD)
    if len(comps) > 1:
        c = outline_items[comps[1][0][0]][1]
        raise drawing.error(
            c.entity,
            f"part of one connected outline (the outline layer has {len(comps)} separate regions)",
            layer=c.layer,
            where=c.points[0],
        )
    o_geom = comps[0][1]
    if o_geom.geom_type != "Polygon" or len(o_geom.interiors):
        c = outline_items[0][1]
        raise drawing.error(
            c.entity,
            "an outline without holes (draw islands on an obstacle layer)",
            layer=c.layer,
            where=np.asarray(o_geom.interiors[0].coords)[0]
            if o_geom.geom_type == "Polygon"
            else c.points[0],
        )
    outline = _joined(outline_items, comps[0][0], o_geom, kw["chord_tol"], kw["fit_curves"], report)
    return outline, o_geom


def _obstacles(drawing, layers, o_geom, report, kw):
    """Step 4: the obstacles and, per obstacle, (family, polygon, first entity)."""
    chord_tol, fit_curves = kw["chord_tol"], kw["fit_curves"]
    obstacles, obstacle_geoms = [], []
    for fam, specs in layers.obstacles.items():
        items = _closed_contours(
            drawing, drawing.layers_for(specs, f"{fam} obstacles"), report, **kw
        )
        for idx, geom in _components(items, MEASURE_CHORD):
            first = items[idx[0]][1]
            where = np.asarray(geom.representative_point().coords)[0]
            if not geom.intersection(o_geom).area > 0:
                raise drawing.error(
                    first.entity,
                    "an obstacle inside the outline (it lies outside)",
                    layer=first.layer,
                    where=where,
                )
            if not o_geom.contains(geom) and fam not in layers.wall_bumps:
                cross = geom.boundary.intersection(o_geom.exterior).representative_point()
                raise drawing.error(
                    first.entity,
                    "an obstacle inside the outline (it crosses the outline)",
                    layer=first.layer,
                    where=np.asarray(cross.coords)[0],
                    hint=f"to join it to the side wall, list {fam!r} in wall_bumps",
                )
            for ofam, og, oent in obstacle_geoms:
                if ofam != fam and geom.intersects(og):
                    at = geom.intersection(og).representative_point()
                    raise drawing.error(
                        first.entity,
                        f"an obstacle clear of the other families' (it overlaps {ofam} "
                        f"obstacle {oent})",
                        layer=first.layer,
                        where=np.asarray(at.coords)[0],
                    )
            shape = _joined(items, idx, geom, chord_tol, fit_curves, report)
            obstacles.append(Obstacle(shape, fam))
            obstacle_geoms.append((fam, geom, first.entity))
    return obstacles, obstacle_geoms


def assemble(
    drawing: Drawing,
    layers: LayerMap,
    *,
    height: float,
    merge_tol: float,
    chord_tol: float,
    fit_curves: bool,
    name: str,
) -> Layout:
    """Build the layout (see the module docstring); its ``params['import']`` is the report."""
    report = {
        "merged_vertices": 0,
        "chained": 0,
        "curves_recognised": 0,
        "exact_shapes": drawing.exact,
        "warnings": list(drawing.warnings),
    }
    kw = {"merge_tol": merge_tol, "chord_tol": chord_tol, "fit_curves": fit_curves}
    used = set()
    for role, spec in layers.roles():
        used |= set(drawing.layers_for([spec], role))
    unused = sorted(set(drawing.layers) - used)
    if unused:
        report["warnings"].append(f"layers not in the layer map, left out: {unused}")
    outline, o_geom = _outline(drawing, layers, report, kw)
    obstacles, obstacle_geoms = _obstacles(drawing, layers, o_geom, report, kw)
    m = measure(o_geom, [g for _, g, _ in obstacle_geoms], height, MEASURE_CHORD)
    tol = 1e-3 * min(m.min_gap, height)
    inlets, outlets = ports(drawing, layers, o_geom, obstacle_geoms, tol)
    report |= m.describe()
    for w in report["warnings"]:
        log.warning("%s: %s", drawing.path, w)
    return Layout(
        outline=outline,
        height=height,
        inlets=inlets,
        outlets=outlets,
        obstacles=tuple(obstacles),
        min_gap=m.min_gap,
        obstacle_size=m.obstacle_size,
        refine=tuple(m.refine),
        name=name,
        params={
            "source": drawing.path.rsplit("/", 1)[-1],
            "sha256": drawing.sha256,
            "format": drawing.kind,
            "unit_m": drawing.unit,
            "layers": layers.describe(),
            "merge_tol": merge_tol,
            "chord_tol": chord_tol,
            "fit_curves": fit_curves,
            "import": report,
        },
    )
