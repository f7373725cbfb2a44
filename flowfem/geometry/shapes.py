"""Planar shapes (SI metres) that make up a 2.5D layout, and their gmsh/OpenCASCADE build.

Shapes are frozen dataclasses: plain data that can be hashed (for the mesh cache), tested
(``contains`` works on numpy arrays, for plots and tests) and built in gmsh's OpenCASCADE
kernel (``occ``). They combine with ``|`` (union) and ``-`` (difference).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError, check_positive


class Shape:
    """Base class of planar shapes in the xy-plane (coordinates in metres)."""

    def bbox(self) -> tuple[float, float, float, float]:  # pragma: no cover - abstract
        """Return ``(xmin, ymin, xmax, ymax)``."""
        raise NotImplementedError

    def contains(self, xy) -> np.ndarray:  # pragma: no cover - abstract
        """Boolean mask of the points ``xy`` (shape ``(N, 2)``) inside the shape."""
        raise NotImplementedError

    def occ(self, gmsh, scale: float) -> list[tuple[int, int]]:  # pragma: no cover - abstract
        """Build the shape in gmsh's OCC kernel (coordinates multiplied by ``scale``)."""
        raise NotImplementedError

    def __or__(self, other: Shape) -> Union:
        return Union((self, other))

    def __sub__(self, other: Shape) -> Difference:
        return Difference(self, other)

    def area(self, n: int = 400) -> float:
        """Area estimated on an ``n x n`` grid over the bounding box (for checks, not physics)."""
        x0, y0, x1, y1 = self.bbox()
        xs = x0 + (np.arange(n) + 0.5) * (x1 - x0) / n
        ys = y0 + (np.arange(n) + 0.5) * (y1 - y0) / n
        X, Y = np.meshgrid(xs, ys)
        inside = self.contains(np.column_stack([X.ravel(), Y.ravel()]))
        return float(inside.mean() * (x1 - x0) * (y1 - y0))


def _xy(xy) -> np.ndarray:
    a = np.asarray(xy, dtype=float)
    return a.reshape(-1, 2)


@dataclass(frozen=True)
class Rectangle(Shape):
    """Axis-aligned rectangle ``[x0, x1] x [y0, y1]``."""

    x0: float
    y0: float
    x1: float
    y1: float

    def __post_init__(self):
        check_positive("Rectangle width (x1 - x0)", self.x1 - self.x0, unit="m")
        check_positive("Rectangle height (y1 - y0)", self.y1 - self.y0, unit="m")

    @classmethod
    def centered(cls, cx: float, cy: float, width: float, height: float) -> Rectangle:
        """Rectangle of the given ``width`` (x) and ``height`` (y) centred at ``(cx, cy)``."""
        check_positive("width", width, unit="m")
        check_positive("height", height, unit="m")
        return cls(cx - width / 2, cy - height / 2, cx + width / 2, cy + height / 2)

    def bbox(self):
        return (self.x0, self.y0, self.x1, self.y1)

    def contains(self, xy):
        p = _xy(xy)
        return (
            (p[:, 0] >= self.x0)
            & (p[:, 0] <= self.x1)
            & (p[:, 1] >= self.y0)
            & (p[:, 1] <= self.y1)
        )

    def occ(self, gmsh, scale):
        tag = gmsh.model.occ.addRectangle(
            self.x0 * scale,
            self.y0 * scale,
            0.0,
            (self.x1 - self.x0) * scale,
            (self.y1 - self.y0) * scale,
        )
        return [(2, tag)]


@dataclass(frozen=True)
class Circle(Shape):
    """Disc of radius ``r`` centred at ``(cx, cy)``."""

    cx: float
    cy: float
    r: float

    def __post_init__(self):
        check_positive("Circle radius r", self.r, unit="m")

    def bbox(self):
        return (self.cx - self.r, self.cy - self.r, self.cx + self.r, self.cy + self.r)

    def contains(self, xy):
        p = _xy(xy)
        return (p[:, 0] - self.cx) ** 2 + (p[:, 1] - self.cy) ** 2 <= self.r**2

    def occ(self, gmsh, scale):
        tag = gmsh.model.occ.addDisk(
            self.cx * scale, self.cy * scale, 0.0, self.r * scale, self.r * scale
        )
        return [(2, tag)]


@dataclass(frozen=True)
class Ellipse(Shape):
    """Ellipse with semi-axes ``rx`` (along its own x) and ``ry``, rotated by ``angle`` (radians,
    counter-clockwise) about its centre ``(cx, cy)``."""

    cx: float
    cy: float
    rx: float
    ry: float
    angle: float = 0.0

    def __post_init__(self):
        check_positive("Ellipse semi-axis rx", self.rx, unit="m")
        check_positive("Ellipse semi-axis ry", self.ry, unit="m")
        if not math.isfinite(self.angle):
            raise ParameterError("Ellipse angle", self.angle, "a finite angle in radians")

    def bbox(self):
        c, s = math.cos(self.angle), math.sin(self.angle)
        hx = math.hypot(self.rx * c, self.ry * s)
        hy = math.hypot(self.rx * s, self.ry * c)
        return (self.cx - hx, self.cy - hy, self.cx + hx, self.cy + hy)

    def contains(self, xy):
        p = _xy(xy) - [self.cx, self.cy]
        c, s = math.cos(self.angle), math.sin(self.angle)
        u = c * p[:, 0] + s * p[:, 1]
        v = -s * p[:, 0] + c * p[:, 1]
        return (u / self.rx) ** 2 + (v / self.ry) ** 2 <= 1.0

    def occ(self, gmsh, scale):
        occ = gmsh.model.occ
        # OCC requires the first radius >= the second: build along the major axis.
        if self.rx >= self.ry:
            tag = occ.addDisk(
                self.cx * scale, self.cy * scale, 0.0, self.rx * scale, self.ry * scale
            )
            ang = self.angle
        else:
            tag = occ.addDisk(
                self.cx * scale, self.cy * scale, 0.0, self.ry * scale, self.rx * scale
            )
            ang = self.angle + math.pi / 2
        if ang % (2 * math.pi) != 0.0:
            occ.rotate([(2, tag)], self.cx * scale, self.cy * scale, 0.0, 0.0, 0.0, 1.0, ang)
        return [(2, tag)]


def _segments_intersect(p1, p2, p3, p4) -> bool:
    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    d1, d2 = orient(p3, p4, p1), orient(p3, p4, p2)
    d3, d4 = orient(p1, p2, p3), orient(p1, p2, p4)
    return (d1 * d2 < 0) and (d3 * d4 < 0)


@dataclass(frozen=True)
class Polygon(Shape):
    """Simple polygon through ``vertices``: ``(x, y)`` pairs, the first not repeated at the end."""

    vertices: tuple[tuple[float, float], ...]

    def __post_init__(self):
        v = tuple((float(x), float(y)) for x, y in self.vertices)
        object.__setattr__(self, "vertices", v)
        n = len(v)
        if n < 3:
            raise ParameterError("Polygon vertices", f"{n} vertices", "at least 3 vertices")
        if not np.all(np.isfinite(np.asarray(v))):
            raise ParameterError("Polygon vertices", v, "finite coordinates")
        for i in range(n):
            for j in range(i + 2, n):
                if i == 0 and j == n - 1:
                    continue
                if _segments_intersect(v[i], v[(i + 1) % n], v[j], v[(j + 1) % n]):
                    raise ParameterError(
                        "Polygon vertices", f"edges {i} and {j} cross", "a simple polygon"
                    )
        a = np.asarray(v)
        area2 = np.sum(a[:, 0] * np.roll(a[:, 1], -1) - np.roll(a[:, 0], -1) * a[:, 1])
        if abs(area2) == 0.0:
            raise ParameterError("Polygon vertices", v, "a polygon of non-zero area")

    def bbox(self):
        a = np.asarray(self.vertices)
        return (a[:, 0].min(), a[:, 1].min(), a[:, 0].max(), a[:, 1].max())

    def contains(self, xy):
        p = _xy(xy)
        v = np.asarray(self.vertices)
        inside = np.zeros(len(p), dtype=bool)
        x, y = p[:, 0], p[:, 1]
        for (xa, ya), (xb, yb) in zip(v, np.roll(v, -1, axis=0), strict=True):
            cond = (ya > y) != (yb > y)
            with np.errstate(divide="ignore", invalid="ignore"):
                xint = xa + (y - ya) * (xb - xa) / (yb - ya)
            inside ^= cond & (x < xint)
        return inside

    def occ(self, gmsh, scale):
        occ = gmsh.model.occ
        pts = [occ.addPoint(x * scale, y * scale, 0.0) for x, y in self.vertices]
        lines = [occ.addLine(pts[i], pts[(i + 1) % len(pts)]) for i in range(len(pts))]
        loop = occ.addCurveLoop(lines)
        return [(2, occ.addPlaneSurface([loop]))]


@dataclass(frozen=True)
class Union(Shape):
    """Union of shapes."""

    parts: tuple[Shape, ...]

    def __post_init__(self):
        if len(self.parts) < 1:
            raise ParameterError("Union parts", self.parts, "at least one shape")

    def __or__(self, other):
        return Union(self.parts + (other,))

    def bbox(self):
        b = np.array([p.bbox() for p in self.parts])
        return (b[:, 0].min(), b[:, 1].min(), b[:, 2].max(), b[:, 3].max())

    def contains(self, xy):
        return np.logical_or.reduce([p.contains(xy) for p in self.parts])

    def occ(self, gmsh, scale):
        tags = [t for p in self.parts for t in p.occ(gmsh, scale)]
        if len(tags) == 1:
            return tags
        out, _ = gmsh.model.occ.fuse(tags[:1], tags[1:])
        return out


@dataclass(frozen=True)
class Difference(Shape):
    """``base`` minus ``cut``."""

    base: Shape
    cut: Shape

    def bbox(self):
        return self.base.bbox()

    def contains(self, xy):
        return self.base.contains(xy) & ~self.cut.contains(xy)

    def occ(self, gmsh, scale):
        a = self.base.occ(gmsh, scale)
        b = self.cut.occ(gmsh, scale)
        out, _ = gmsh.model.occ.cut(a, b)
        return out
