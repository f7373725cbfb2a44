"""Analytic walls: planes and vertical posts, with exact signed distance and inward normal.

Every wall bounds a solid region; the fluid is the rest. ``signed_distance`` is positive in
the fluid and negative inside the solid, ``normal`` is its gradient: a unit vector pointing
INTO the fluid, the wall's outward (fluid-side) normal at the closest wall point, on both
sides of the wall. SI units (m).

For compiled code each wall is a kind code and a float64 parameter row (``N_PARAMS``
entries, zero-padded): :class:`PlaneWall` kind 0, ``(px, py, pz, nx, ny, nz)`` (a point and
the unit normal); :class:`CircularPost` kind 1, ``(cx, cy, R)``; :class:`EllipticalPost`
kind 2, ``(cx, cy, rx, ry, cos(angle), sin(angle))``. The kernels ``plane_distance``,
``circle_post_distance`` and ``ellipse_post_distance`` take a point and one row and return
``(d, nx, ny, nz)``; :func:`wall_point` takes ``kinds (n,)`` and ``params (n, N_PARAMS)``
(``Walls.kernel()``) and returns the wall of least signed distance and its index: in the
fluid the nearest wall, inside a solid the one penetrated deepest (the union's signed
distance is exact wherever the solids do not overlap).

The ellipse distance solves the stationarity condition of the closest point after Eberly
("Distance from a point to an ellipse, an ellipsoid, or a hyperellipsoid", 2013): in the
ellipse's frame, reflected to the first quadrant with ``e0 >= e1``, the closest point is
``x0 = y0 e0^2 / (e1^2 (t + k))``, ``x1 = y1 / t`` (``k = e0^2 / e1^2 - 1``) with ``t`` the
root of a convex, decreasing function, found by Newton's method started below the root
(monotone, no overshoot) within a guaranteed bracket; the signed distance is then
``(t - 1) |(y0 / (t + k), y1 / t)|``. The axes and the centre are handled in closed form.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from flowfem.errors import ParameterError, check_points, check_positive

from .wall_protocol import register_walls

KIND_PLANE, KIND_CIRCLE, KIND_ELLIPSE = 0, 1, 2
N_PARAMS = 8


@njit(cache=True)
def plane_distance(px, py, pz, prm):
    """Signed distance ``n . (x - x0)`` to a plane and its (constant) normal."""
    d = prm[3] * (px - prm[0]) + prm[4] * (py - prm[1]) + prm[5] * (pz - prm[2])
    return d, prm[3], prm[4], prm[5]


@njit(cache=True)
def circle_post_distance(px, py, pz, prm):
    """Signed distance ``r - R`` to a vertical cylinder, radial normal (``+x`` on the axis)."""
    dx, dy = px - prm[0], py - prm[1]
    r = math.hypot(dx, dy)
    if r == 0.0:
        return -prm[2], 1.0, 0.0, 0.0
    return r - prm[2], dx / r, dy / r, 0.0


@njit(cache=True)
def _ellipse_quadrant(e0, e1, y0, y1):
    """Signed distance and unit normal for ``e0 >= e1 > 0``, ``y0, y1 >= 0`` (ellipse frame)."""
    if y1 < 1e-20 * e1:  # 1 / t would overflow; d is 1-Lipschitz: this changes it by < y1
        y1 = 0.0
    if y1 > 0.0 and y0 > 0.0:
        # t > 0 is the root of f(t) = (n0 / (t + k))^2 + (z1 / t)^2 - 1 (convex, decreasing)
        z0, z1 = y0 / e0, y1 / e1
        n0 = z0 * (e0 / e1) ** 2
        k = (e0 - e1) * (e0 + e1) / (e1 * e1)
        big = math.hypot(n0, z1)
        t = max(z1, big - k)  # f(t) >= 0 here: Newton from below is monotone
        hi = 1.0 if z0 * z0 + z1 * z1 < 1.0 else big
        for _ in range(100):
            u, v = n0 / (t + k), z1 / t
            f = u * u + v * v - 1.0
            if f <= 0.0:
                break
            fp = -2.0 * (u * u / (t + k) + v * v / t)
            tn = t - f / fp
            if tn > hi:
                tn = 0.5 * (t + hi)
            if tn - t <= 4e-16 * t:
                t = max(t, tn)
                break
            t = tn
        g0, g1 = y0 / (t + k), y1 / t  # e1^2 * gradient of the implicit function at the foot
        m = math.hypot(g0, g1)
        return (t - 1.0) * m, g0 / m, g1 / m
    if y1 > 0.0:  # on the minor axis: the co-vertex (0, e1) is closest
        return y1 - e1, 0.0, 1.0
    den = (e0 - e1) * (e0 + e1)
    if e0 * y0 < den:  # on the major axis inside the evolute: two symmetric feet off the axis
        x0 = e0 * e0 * y0 / den
        x1 = e1 * math.sqrt(max(0.0, 1.0 - (x0 / e0) ** 2))
        g0, g1 = x0 / (e0 * e0), x1 / (e1 * e1)
        m = math.hypot(g0, g1)
        return -math.hypot(x0 - y0, x1), g0 / m, g1 / m
    return y0 - e0, 1.0, 0.0


@njit(cache=True)
def ellipse_distance_2d(u, v, rx, ry):
    """``(d, nu, nv)``: signed distance to ``(u/rx)^2 + (v/ry)^2 = 1``, outward unit normal."""
    swap = ry > rx
    y0, y1, e0, e1 = (abs(v), abs(u), ry, rx) if swap else (abs(u), abs(v), rx, ry)
    d, g0, g1 = _ellipse_quadrant(e0, e1, y0, y1)
    if swap:
        g0, g1 = g1, g0
    return d, math.copysign(g0, u), math.copysign(g1, v)


@njit(cache=True)
def ellipse_post_distance(px, py, pz, prm):
    """Signed distance to a vertical elliptic cylinder (fluid outside) and its normal."""
    dx, dy = px - prm[0], py - prm[1]
    c, s = prm[4], prm[5]
    d, nu, nv = ellipse_distance_2d(c * dx + s * dy, -s * dx + c * dy, prm[2], prm[3])
    return d, c * nu - s * nv, s * nu + c * nv, 0.0


@njit(cache=True)
def wall_point(kinds, params, x, y, z):
    """``(d, nx, ny, nz, index)`` of the wall of least signed distance (-1 if there is none)."""
    best, bn0, bn1, bn2, bi = np.inf, 0.0, 0.0, 0.0, -1
    for i in range(kinds.shape[0]):
        prm = params[i]
        if kinds[i] == KIND_PLANE:
            d, n0, n1, n2 = plane_distance(x, y, z, prm)
        elif kinds[i] == KIND_CIRCLE:
            d, n0, n1, n2 = circle_post_distance(x, y, z, prm)
        else:
            d, n0, n1, n2 = ellipse_post_distance(x, y, z, prm)
        if d < best:
            best, bn0, bn1, bn2, bi = d, n0, n1, n2, i
    return best, bn0, bn1, bn2, bi


class AnalyticWalls(NamedTuple):
    """Wall record of analytic walls (:mod:`tracker.wall_protocol`): ``kinds (n,)`` and
    ``params (n, N_PARAMS)``; ``n = 0``: no walls."""

    kinds: np.ndarray
    params: np.ndarray


@njit(cache=True, inline="always")
def _wall_at(rec, ib, ws, x, y, z, reach):
    d, n0, n1, n2, _ = wall_point(rec.kinds, rec.params, x, y, z)
    return d, n0, n1, n2


@njit(cache=True, inline="always")
def _bead_wall(rec, ib, ws, k, x, y, z, r_b):
    d, n0, n1, n2, _ = wall_point(rec.kinds, rec.params, x, y, z)
    return d, n0, n1, n2


@njit(cache=True, inline="always")
def _quick_gap(rec, ws, k, x, y, z, r_b):
    d, _, _, _, _ = wall_point(rec.kinds, rec.params, x, y, z)
    return d, True


register_walls(AnalyticWalls, _wall_at, _bead_wall, _quick_gap)


class NoWalls(NamedTuple):
    """Wall record of a run without walls: the driver compiles no contact code for it."""

    n: int = 0


def no_walls() -> NoWalls:
    """The wall record of a run without walls (contact handling off)."""
    return NoWalls()


@njit(cache=True)
def _wall_points(kinds, params, pts):
    n = pts.shape[0]
    d, nrm, idx = np.empty(n), np.empty((n, 3)), np.empty(n, np.int64)
    for j in range(n):
        d[j], nrm[j, 0], nrm[j, 1], nrm[j, 2], idx[j] = wall_point(
            kinds, params, pts[j, 0], pts[j, 1], pts[j, 2]
        )
    return d, nrm, idx


def _finite(name, value, n, nonzero=False):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = np.full(n + 1, np.nan)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)) or (nonzero and not np.any(arr)):
        raise ParameterError(name, value, f"{n} finite numbers" + (", not all 0" * nonzero))
    return arr


class _Wall:
    """Common interface; subclasses set ``kind``, ``name`` and ``_row``."""

    def params(self) -> np.ndarray:
        """The wall's parameter row ``(N_PARAMS,)`` for the kernels."""
        return np.concatenate([self._row, np.zeros(N_PARAMS - len(self._row))])

    def kernel(self) -> AnalyticWalls:
        """``(kinds (n,), params (n, N_PARAMS))`` for :func:`wall_point`: the wall record of
        :mod:`tracker.wall_protocol`."""
        return AnalyticWalls(np.array([self.kind], np.int64), self.params()[None, :])

    @property
    def wall_names(self) -> tuple[str, ...]:
        """Names of the walls (indexed by ``wall_distance``'s third output)."""
        return (self.name,)

    def _query(self, points):
        pts = check_points("points", points)
        if not np.all(np.isfinite(pts)):
            raise ParameterError("points", "non-finite coordinates", "finite numbers (m)")
        kinds, params = self.kernel()
        return _wall_points(kinds, params, np.ascontiguousarray(pts))

    def signed_distance(self, points) -> np.ndarray:
        """``(N,)`` signed distance (m) of ``(N, 3)`` points: positive in the fluid."""
        return self._query(points)[0]

    def normal(self, points) -> np.ndarray:
        """``(N, 3)`` unit normal into the fluid at the closest wall point."""
        return self._query(points)[1]

    def wall_distance(self, points, signed=False):
        """Distance, inward normal and wall index, as :meth:`flowfem.field.FlowField.wall_distance`.

        Parameters
        ----------
        points : array_like
            ``(N, 3)`` points (m).
        signed : bool
            If True the distance is negative inside a solid.

        Returns
        -------
        distance : numpy.ndarray
            ``(N,)`` exact distance (m) to the wall of least signed distance.
        normal : numpy.ndarray
            ``(N, 3)`` unit normal into the fluid (the gradient of the signed distance) for
            both values of ``signed``, as FlowField returns for a closest point inside a face.
        wall : numpy.ndarray
            ``(N,)`` index into :attr:`wall_names`.
        """
        d, nrm, idx = self._query(points)
        return (d if signed else np.abs(d)), nrm, idx


class PlaneWall(_Wall):
    """The plane through ``point`` with unit normal ``normal``; fluid on the normal's side.

    Parameters
    ----------
    point : array_like
        ``(3,)`` a point of the plane (m).
    normal : array_like
        ``(3,)`` nonzero normal (normalised here), pointing into the fluid.
    """

    kind = KIND_PLANE

    def __init__(self, point, normal, name="plane"):
        self.point = _finite("point", point, 3)
        n = _finite("normal", normal, 3, nonzero=True)
        self.unit_normal = n / np.linalg.norm(n)
        self.name = str(name)
        self._row = np.concatenate([self.point, self.unit_normal])


class CircularPost(_Wall):
    """An infinite vertical (z-axis) circular cylinder; fluid outside.

    Parameters
    ----------
    center_xy : array_like
        ``(2,)`` axis position (m).
    radius : float
        Radius (m), > 0.
    """

    kind = KIND_CIRCLE

    def __init__(self, center_xy, radius, name="circular_post"):
        self.center_xy = _finite("center_xy", center_xy, 2)
        self.radius = check_positive("radius", radius, unit="m")
        self.name = str(name)
        self._row = np.array([*self.center_xy, self.radius])


class EllipticalPost(_Wall):
    """An infinite vertical elliptic cylinder; fluid outside.

    Parameters
    ----------
    center_xy : array_like
        ``(2,)`` centre (m).
    rx, ry : float
        Semi-axes (m), > 0, along the ellipse's own axes before rotation.
    angle : float
        Counter-clockwise angle (rad) from the global x axis to the ``rx`` axis.
    """

    kind = KIND_ELLIPSE

    def __init__(self, center_xy, rx, ry, angle=0.0, name="elliptical_post"):
        self.center_xy = _finite("center_xy", center_xy, 2)
        self.rx = check_positive("rx", rx, unit="m")
        self.ry = check_positive("ry", ry, unit="m")
        self.angle = float(_finite("angle", [angle], 1)[0])
        self.name = str(name)
        c, s = math.cos(self.angle), math.sin(self.angle)
        self._row = np.array([*self.center_xy, self.rx, self.ry, c, s])


class Walls(_Wall):
    """Union of walls (nested ones flattened): least signed distance wins; index in given order."""

    def __init__(self, *walls):
        flat = []
        for w in walls:
            if isinstance(w, Walls):
                flat.extend(w.walls)
            elif isinstance(w, _Wall):
                flat.append(w)
            else:
                raise ParameterError("walls", w, "PlaneWall, CircularPost, EllipticalPost or Walls")
        if not flat:
            raise ParameterError("walls", walls, "at least one wall")
        self.walls = tuple(flat)

    def kernel(self) -> AnalyticWalls:
        kinds = np.array([w.kind for w in self.walls], np.int64)
        return AnalyticWalls(kinds, np.stack([w.params() for w in self.walls]))

    @property
    def wall_names(self) -> tuple[str, ...]:
        return tuple(w.name for w in self.walls)
