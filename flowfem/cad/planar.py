"""Layout shapes as polygons (shapely), for the import checks, measurements and export.

Curved primitives are sampled with their vertices on the curve and the chord error (the
largest distance between a chord and its arc) at most ``chord``: a circle of radius r needs
n >= pi / arccos(1 - chord / r) vertices; an ellipse is sampled like the circle of its
largest radius of curvature, rx^2 / ry.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import Circle, Difference, Ellipse, Polygon, Rectangle, Union
from .drawing import require

MIN_VERTICES = 16


def n_for_chord(radius: float, chord: float) -> int:
    """Vertices on a full circle of ``radius`` for a chord error <= ``chord``."""
    if chord >= radius:
        return MIN_VERTICES
    return max(MIN_VERTICES, math.ceil(math.pi / math.acos(1.0 - chord / radius)))


def ring(shape, chord: float) -> np.ndarray:
    """The boundary of a primitive as an (N, 2) counter-clockwise vertex ring (metres)."""
    if isinstance(shape, Circle):
        n = n_for_chord(shape.r, chord)
        t = 2 * np.pi * np.arange(n) / n
        return np.column_stack([shape.cx + shape.r * np.cos(t), shape.cy + shape.r * np.sin(t)])
    if isinstance(shape, Ellipse):
        big, small = max(shape.rx, shape.ry), min(shape.rx, shape.ry)
        n = n_for_chord(big * big / small, chord)
        t = 2 * np.pi * np.arange(n) / n
        x, y = shape.rx * np.cos(t), shape.ry * np.sin(t)
        c, s = math.cos(shape.angle), math.sin(shape.angle)
        return np.column_stack([shape.cx + c * x - s * y, shape.cy + s * x + c * y])
    if isinstance(shape, Rectangle):
        return np.array(
            [[shape.x0, shape.y0], [shape.x1, shape.y0], [shape.x1, shape.y1], [shape.x0, shape.y1]]
        )
    if isinstance(shape, Polygon):
        v = np.asarray(shape.vertices, float)
        area2 = np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1])
        return v if area2 > 0 else v[::-1]
    raise TypeError(f"no ring for {type(shape).__name__}")


def primitives(shape) -> list:
    """The primitives of a union (in order); a primitive is its own list."""
    if isinstance(shape, Union):
        return [p for part in shape.parts for p in primitives(part)]
    return [shape]


def to_shapely(shape, chord: float):
    """A shapely geometry of ``shape`` (unions and differences included)."""
    sg = require("shapely")
    if isinstance(shape, Union):
        return sg.unary_union([to_shapely(p, chord) for p in shape.parts])
    if isinstance(shape, Difference):
        return to_shapely(shape.base, chord).difference(to_shapely(shape.cut, chord))
    return sg.Polygon(ring(shape, chord))


def crossing_families(layout, chord: float = 1e-9) -> tuple[str, ...]:
    """Obstacle families of which some obstacle reaches outside the outline (wall bumps)."""
    outline = to_shapely(layout.outline, chord)
    out = []
    for o in layout.obstacles:
        if o.family not in out and not outline.contains(to_shapely(o.shape, chord)):
            out.append(o.family)
    return tuple(out)


def rings_of(shape, chord: float) -> list[np.ndarray]:
    """The boundary rings of a primitive, or of a difference's pieces (refused if one has a
    hole: a mask polygon is one boundary)."""
    try:
        return [ring(shape, chord)]
    except TypeError:
        pass
    from ..errors import GeometryError

    geom = to_shapely(shape, chord)
    out = []
    for g in getattr(geom, "geoms", [geom]):
        if len(g.interiors):
            raise GeometryError(type(shape).__name__, "a shape with a hole", "shapes without holes")
        out.append(np.asarray(g.exterior.coords)[:-1])
    return out
