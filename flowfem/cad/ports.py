"""Ports from a drawing's markers.

A line marker (DXF LINE or a two-point polyline, a GDS path's spine) must be straight and lie
on the outline's boundary within ``tol`` (the mesher's tolerance, 1e-3 of the smallest gap);
a closed marker polygon's port is the one straight piece of the boundary inside it. A label
on the port layer (DXF TEXT / MTEXT, GDS label) within one port length of a marker's middle
names it, else ``inlet`` / ``outlet`` (numbered when there are several). Names must be
unique, and no obstacle may cover a port.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import Port
from .drawing import require


def _port(drawing, c, outline_geom, tol):
    """A marker -> (p0, p1), or an error naming it."""
    sg = require("shapely")
    from shapely.ops import linemerge

    boundary = outline_geom.exterior
    pts = np.asarray(c.points if not c.closed else [], float)
    if not c.closed:
        p0, p1 = pts[0], pts[-1]
        if math.dist(p0, p1) <= tol:
            raise drawing.error(
                c.entity,
                "a port marker of non-zero length (its ends meet)",
                layer=c.layer,
                where=p0,
            )
        dev = _off_line(pts, p0, p1)
        on = [boundary.distance(sg.Point(p)) for p in (p0, p1, 0.5 * (p0 + p1))]
        if dev > tol or max(on) > tol:
            where = (p0, p1, 0.5 * (p0 + p1))[int(np.argmax(on))]
            raise drawing.error(
                c.entity,
                f"a straight port marker on the outline's boundary (within {tol * 1e6:.3g} um;"
                f" it is {max(max(on), dev) * 1e6:.3g} um off)",
                layer=c.layer,
                where=where,
            )
        return tuple(p0), tuple(p1)
    inter = boundary.intersection(sg.Polygon(c.points))
    if inter.geom_type == "MultiLineString":
        inter = linemerge(inter)
    if inter.is_empty or inter.geom_type != "LineString":
        raise drawing.error(
            c.entity,
            "a marker polygon across one straight piece of the outline's boundary",
            layer=c.layer,
            where=c.points[0],
            hint="it covers no boundary" if inter.is_empty else f"it covers a {inter.geom_type}",
        )
    xy = np.asarray(inter.coords)
    if _off_line(xy, xy[0], xy[-1]) > tol:
        raise drawing.error(
            c.entity,
            "a marker polygon over a straight piece of the outline",
            layer=c.layer,
            where=xy[len(xy) // 2],
            hint="the piece bends",
        )
    return tuple(xy[0]), tuple(xy[-1])


def _off_line(pts, p0, p1) -> float:
    d = np.asarray(p1) - np.asarray(p0)
    n = np.hypot(*d)
    if n == 0:
        return math.inf
    return float(np.abs(np.cross(d, pts - p0)).max() / n) if len(pts) > 2 else 0.0


def ports(drawing, layers, outline_geom, obstacle_geoms, tol):
    """The inlet and outlet ports of ``drawing`` (see the module docstring)."""
    out = {"inlet": [], "outlet": []}
    for kind, specs in (("inlet", layers.inlets), ("outlet", layers.outlets)):
        keys = drawing.layers_for(specs, f"{kind}s")
        for k in keys:
            drawing.refuse_unsupported(
                k,
                "a port marker (a line, polyline, GDS path or closed marker polygon) or a "
                "text label on a port layer",
            )
        markers = [c for k in keys for c in drawing.on(k)]
        labels = [lab for k in keys for lab in drawing.labels if lab.layer == k]
        if not markers:
            raise drawing.error(f"{kind} layers {keys}", f"at least one {kind} marker")
        for n, c in enumerate(markers):
            p0, p1 = _port(drawing, c, outline_geom, tol)
            length = math.dist(p0, p1)
            mid = np.add(p0, p1) / 2
            near = [(math.dist(lab.xy, mid), lab) for lab in labels]
            near = [t for t in near if t[0] <= length]
            if near:
                name = min(near, key=lambda t: t[0])[1].text
            else:
                name = kind if len(markers) == 1 else f"{kind}_{n + 1}"
            out[kind].append((name, p0, p1, c))
    sg = require("shapely")
    seen = {}
    for kind in out:
        for name, p0, p1, c in out[kind]:
            if name in seen:
                raise drawing.error(
                    c.entity,
                    f"a port with a name of its own ({name!r} also names {seen[name]})",
                    layer=c.layer,
                    where=np.add(p0, p1) / 2,
                )
            seen[name] = c.entity
            seg = sg.LineString([p0, p1])
            for fam, geom, entity in obstacle_geoms:
                if geom.intersection(seg).length > tol:
                    raise drawing.error(
                        c.entity,
                        f"a port clear of obstacles ({fam} obstacle {entity} covers it)",
                        layer=c.layer,
                        where=np.add(p0, p1) / 2,
                    )
    mk = lambda lst: tuple(Port(n, p0, p1) for n, p0, p1, _ in lst)  # noqa: E731
    return mk(out["inlet"]), mk(out["outlet"])
