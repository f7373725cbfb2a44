"""Healing a drawing's contours, each step with its tolerance stated.

- :func:`merge_vertices`: consecutive vertices closer than ``merge_tol`` become one.
- :func:`chain`: open pieces of a layer (LINE, ARC, open polylines) whose ends meet within
  ``merge_tol`` are joined into closed loops (an outline drawn as arcs and lines).
- :func:`is_sliver`: a closed contour whose mean width 2 A / P is below ``merge_tol`` (or of
  zero area) is a drawing artefact, dropped with a warning; A is the area it covers (the
  lobes of a self-crossing contour add up, so a symmetric bow-tie is no sliver).
- :func:`primitive`: a contour becomes the exact :mod:`flowfem.geometry` shape it describes:
  an axis-aligned 4-vertex contour a ``Rectangle``; with ``fit_curves``, a contour of at
  least 16 vertices all within ``chord_tol`` of one circle (least-squares fit, Kasa 1976) or
  ellipse (algebraic conic fit, Fitzgibbon et al. 1999) and covering it without an angular
  gap over 45 deg becomes that ``Circle`` or ``Ellipse`` (mask tools write circles as
  polygons); any other contour a ``Polygon``.
- :func:`crossing`: where a contour crosses itself (shapely's validity test).
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import Circle, Ellipse, Polygon, Rectangle
from .drawing import Contour, require

FIT_MIN_VERTICES = 16
FIT_MAX_GAP = math.pi / 4


def merge_vertices(points: np.ndarray, tol: float, closed: bool) -> tuple[np.ndarray, int]:
    """Drop vertices within ``tol`` of the previous kept one; return (points, merged count)."""
    keep = [points[0]]
    for p in points[1:]:
        if math.dist(p, keep[-1]) > tol:
            keep.append(p)
    if closed and len(keep) > 1 and math.dist(keep[0], keep[-1]) <= tol:
        keep.pop()
    return np.asarray(keep), len(points) - len(keep)


def area_perimeter(points: np.ndarray) -> tuple[float, float]:
    x, y = points[:, 0], points[:, 1]
    area = 0.5 * abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    perim = float(np.sum(np.linalg.norm(np.roll(points, -1, axis=0) - points, axis=1)))
    return float(area), perim


def is_sliver(points: np.ndarray, tol: float) -> bool:
    if len(points) < 3:
        return True
    area, perim = area_perimeter(points)
    poly = require("shapely").Polygon(points)
    if not poly.is_valid:  # the shoelace area cancels between a bow-tie's lobes
        from shapely.validation import make_valid

        area = make_valid(poly).area
    return area == 0.0 or 2.0 * area / perim < tol


def chain(pieces: list[Contour], tol: float) -> tuple[list[Contour], list[Contour]]:
    """Join open pieces end to end (either direction) into closed loops.

    Returns ``(loops, left_open)``; a loop's entity lists the pieces it was made of.
    """
    todo = list(pieces)
    loops, left = [], []
    while todo:
        cur = todo.pop(0)
        pts = [np.asarray(cur.points)]
        names = [cur.entity]
        while math.dist(pts[0][0], pts[-1][-1]) > tol:
            end = pts[-1][-1]
            hit = None
            for k, c in enumerate(todo):
                if math.dist(c.points[0], end) <= tol:
                    hit = (k, np.asarray(c.points))
                    break
                if math.dist(c.points[-1], end) <= tol:
                    hit = (k, np.asarray(c.points)[::-1])
                    break
            if hit is None:
                break
            names.append(todo.pop(hit[0]).entity)
            pts.append(hit[1][1:])
        joined = np.concatenate(pts)
        entity = names[0] if len(names) == 1 else f"loop of {', '.join(names)}"
        if len(joined) > 2 and math.dist(joined[0], joined[-1]) <= tol:
            loops.append(Contour(cur.layer, entity, joined[:-1], True))
        else:
            left.append(Contour(cur.layer, entity, joined, False))
    return loops, left


def crossing(points: np.ndarray):
    """The (x, y) where the closed contour crosses itself, or None when it is simple."""
    sg = require("shapely")
    from shapely.validation import explain_validity

    poly = sg.Polygon(points)
    if poly.is_valid:
        return None
    why = explain_validity(poly)
    if "[" in why:
        x, y = why[why.index("[") + 1 : why.index("]")].split()[:2]
        return (float(x), float(y))
    return tuple(points[0])


def _covers(angles: np.ndarray) -> bool:
    a = np.sort(np.mod(angles, 2 * np.pi))
    gaps = np.diff(np.concatenate([a, [a[0] + 2 * np.pi]]))
    return bool(gaps.max() <= FIT_MAX_GAP)


def fit_circle(points: np.ndarray, tol: float) -> Circle | None:
    """The circle through the vertices (Kasa's least squares) if all lie within ``tol``."""
    if len(points) < FIT_MIN_VERTICES:
        return None
    c0 = points.mean(axis=0)
    p = points - c0
    A = np.column_stack([2 * p, np.ones(len(p))])
    sol, *_ = np.linalg.lstsq(A, (p**2).sum(axis=1), rcond=None)
    cx, cy = sol[0], sol[1]
    r2 = sol[2] + cx * cx + cy * cy
    if r2 <= 0:
        return None
    r = math.sqrt(r2)
    d = np.hypot(p[:, 0] - cx, p[:, 1] - cy)
    if np.abs(d - r).max() > tol or not _covers(np.arctan2(p[:, 1] - cy, p[:, 0] - cx)):
        return None
    return Circle(float(c0[0] + cx), float(c0[1] + cy), float(r))


def fit_ellipse(points: np.ndarray, tol: float) -> Ellipse | None:
    """The ellipse through the vertices (algebraic conic fit) if all lie within ``tol``."""
    if len(points) < FIT_MIN_VERTICES:
        return None
    c0 = points.mean(axis=0)
    s = np.abs(points - c0).max()
    x, y = ((points - c0) / s).T
    D = np.column_stack([x * x, x * y, y * y, x, y, np.ones_like(x)])
    _, _, vt = np.linalg.svd(D, full_matrices=False)
    a, b, c, d, e, f = vt[-1]
    if b * b - 4 * a * c >= 0:
        return None  # not an ellipse
    M = np.array([[a, b / 2], [b / 2, c]])
    centre = np.linalg.solve(2 * M, [-d, -e])
    k = -(f + 0.5 * (d * centre[0] + e * centre[1]))
    w, V = np.linalg.eigh(M / k)
    if np.any(w <= 0):
        return None
    radii = 1.0 / np.sqrt(w)  # along V[:, 0], V[:, 1]
    i = int(np.argmax(radii))
    angle = math.atan2(V[1, i], V[0, i]) % math.pi
    rx, ry = radii[i] * s, radii[1 - i] * s
    ell = Ellipse(float(c0[0] + centre[0] * s), float(c0[1] + centre[1] * s), rx, ry, angle)
    if ellipse_distance(ell, points).max() > tol:
        return None
    cs, sn = math.cos(angle), math.sin(angle)
    q = points - [ell.cx, ell.cy]
    u, v = cs * q[:, 0] + sn * q[:, 1], -sn * q[:, 0] + cs * q[:, 1]
    return ell if _covers(np.arctan2(v / ry, u / rx)) else None


def ellipse_distance(ell: Ellipse, points: np.ndarray) -> np.ndarray:
    """Distance of points to the ellipse (Newton on the parameter, from the nearest sample)."""
    cs, sn = math.cos(ell.angle), math.sin(ell.angle)
    q = points - [ell.cx, ell.cy]
    u, v = cs * q[:, 0] + sn * q[:, 1], -sn * q[:, 0] + cs * q[:, 1]
    t = np.arctan2(v * ell.rx, u * ell.ry)
    for _ in range(20):
        ex, ey = ell.rx * np.cos(t), ell.ry * np.sin(t)
        dx, dy = -ell.rx * np.sin(t), ell.ry * np.cos(t)
        g = (ex - u) * dx + (ey - v) * dy
        h = dx * dx + dy * dy + (ex - u) * (-ex) + (ey - v) * (-ey)
        t = t - g / np.where(np.abs(h) > 0, h, 1.0)
    return np.hypot(ell.rx * np.cos(t) - u, ell.ry * np.sin(t) - v)


def primitive(contour: Contour, chord_tol: float, fit_curves: bool):
    """The exact shape a closed contour describes (see the module docstring)."""
    if contour.shape is not None:
        return contour.shape
    p = contour.points
    if len(p) == 4:
        xs, ys = np.unique(p[:, 0]), np.unique(p[:, 1])
        edges_axis = all(
            p[i, 0] == p[(i + 1) % 4, 0] or p[i, 1] == p[(i + 1) % 4, 1] for i in range(4)
        )
        if len(xs) == 2 and len(ys) == 2 and edges_axis:
            return Rectangle(float(xs[0]), float(ys[0]), float(xs[1]), float(ys[1]))
    if fit_curves:
        fit = fit_circle(p, chord_tol) or fit_ellipse(p, chord_tol)
        if fit is not None:
            return fit
    return Polygon(tuple(map(tuple, p)))
