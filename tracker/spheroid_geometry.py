"""Exact gaps between a spheroid and the wall primitives: plane, vertical posts, triangles.

The cell is the spheroid ``S = {c + A u : |u| <= 1}`` with ``A = R^T diag(a, b, a) R`` (body
axis x2 the symmetry axis ``e``, semi-axes ``a`` across and ``b`` along it, SI units), so
``Q = A^2 = a^2 I + (b^2 - a^2) e e^T``. Its support function and support point are

    h(n) = |A n| = sqrt(a^2 |n|^2 + (b^2 - a^2) (n . e)^2),    r(n) = Q n / h(n),

(``c + r(n)`` is the point of ``S`` farthest along ``n``). Every function returns a **gap**
``g`` (negative: overlap), the unit **push normal** ``n`` (moving the cell along ``n``
increases ``g`` at the rate 1) and the **contact offset** ``r`` (the contact point on the
spheroid minus ``c``, so that a rotation ``dtheta`` changes ``g`` by ``dtheta . (r x n)``):
the rows of the contact constraint in :mod:`tracker.shape_projection`. Nothing depends on the
spin about ``e``.

- **Plane** (point ``p0``, unit normal ``n`` into the fluid): ``g = n . (c - p0) - h(n)``,
  ``r = -r(n)``; exact and closed form.
- **Vertical posts** (infinite cylinders along z, fluid outside): the gap is the 2D distance
  between the post's cross-section and the spheroid's shadow on the xy plane, the ellipse of
  shape matrix ``Q_xy = a^2 I + (b^2 - a^2) e_xy e_xy^T`` (semi-axes ``a`` and
  ``sqrt(a^2 + (b^2 - a^2) |e_xy|^2)``, major axis along ``e_xy``). The contact point is the
  support point ``r(m)`` for the shadow's outward normal ``m`` at the closest shadow point
  (its projection is that point). A circular post: the signed distance from the post's
  axis to the shadow (Eberly's point-ellipse distance, :func:`tracker.walls.ellipse_distance_2d`)
  minus the radius. An elliptical post: the least signed distance to the shadow over the
  post's boundary, sampled at ``N_SAMPLE`` angles and refined by golden-section search in the
  best sample's bracket (the minimum over a convex cross-section lies on its boundary when the
  two are disjoint; far-side local minima are farther by the post's thickness).
- **Triangles** (FEM walls): :mod:`tracker.spheroid_triangles`, from :func:`point_distance`,
  the signed distance from a point to ``S`` (exact: the point-ellipse distance in the
  meridian plane of ``e``, semi-axes ``a``, ``b``).

References: D. Eberly, "Distance from a point to an ellipse, an ellipsoid, or a
hyperellipsoid" (2013); C. Ericson, *Real-Time Collision Detection* (2005), 5.1.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .walls import ellipse_distance_2d

N_SAMPLE = 32  # boundary samples of an elliptical post before the golden-section refinement
GOLDEN_ITERS = 48  # golden-section steps: the bracket 2 pi / N_SAMPLE shrinks to ~1e-10 rad


@njit(cache=True, inline="always")
def support(a, b, e0, e1, e2, n0, n1, n2):
    """``(h, r0, r1, r2)``: support function ``h(n) = |A n|`` and support point offset
    ``r(n) = Q n / h`` of the spheroid for a unit ``n``."""
    k = (b - a) * (b + a)
    ne = n0 * e0 + n1 * e1 + n2 * e2
    h = math.sqrt(a * a + k * ne * ne)
    return (
        h,
        (a * a * n0 + k * ne * e0) / h,
        (a * a * n1 + k * ne * e1) / h,
        (a * a * n2 + k * ne * e2) / h,
    )


@njit(cache=True, inline="always")
def plane_gap(c0, c1, c2, e0, e1, e2, a, b, p0, p1, p2, n0, n1, n2):
    """Gap to the plane through ``p`` with unit normal ``n`` (fluid on its side):
    ``(g, n0, n1, n2, r0, r1, r2)``."""
    h, r0, r1, r2 = support(a, b, e0, e1, e2, n0, n1, n2)
    g = n0 * (c0 - p0) + n1 * (c1 - p1) + n2 * (c2 - p2) - h
    return g, n0, n1, n2, -r0, -r1, -r2


@njit(cache=True, inline="always")
def _shadow(e0, e1, a, b):
    """The shadow ellipse's major-axis direction ``(u0, u1)`` and semi-axes ``(A1, a)``."""
    s2 = e0 * e0 + e1 * e1
    A1 = math.sqrt(a * a + (b - a) * (b + a) * s2)
    if s2 > 1e-30:
        s = math.sqrt(s2)
        return e0 / s, e1 / s, A1
    return 1.0, 0.0, A1


@njit(cache=True, inline="always")
def _shadow_distance(c0, c1, u0, u1, A1, a, x, y):
    """Signed distance of ``(x, y)`` from the shadow ellipse and its outward normal there."""
    dx, dy = x - c0, y - c1
    d, mu, mv = ellipse_distance_2d(u0 * dx + u1 * dy, -u1 * dx + u0 * dy, A1, a)
    return d, u0 * mu - u1 * mv, u1 * mu + u0 * mv


@njit(cache=True, inline="always")
def _post_row(d, m0, m1, e0, e1, e2, a, b):
    """The row of a vertical post from the shadow's distance ``d`` and normal ``m``."""
    _, r0, r1, r2 = support(a, b, e0, e1, e2, m0, m1, 0.0)
    return d, -m0, -m1, 0.0, r0, r1, r2


@njit(cache=True)
def circle_post_gap(c0, c1, c2, e0, e1, e2, a, b, px, py, rad):
    """Gap to a vertical circular post (axis ``(px, py)``, radius ``rad``)."""
    u0, u1, A1 = _shadow(e0, e1, a, b)
    d, m0, m1 = _shadow_distance(c0, c1, u0, u1, A1, a, px, py)
    return _post_row(d - rad, m0, m1, e0, e1, e2, a, b)


@njit(cache=True, inline="always")
def _ellipse_boundary(prm, t):
    """Point of an elliptical post's boundary at parameter angle ``t``."""
    x, y = prm[2] * math.cos(t), prm[3] * math.sin(t)
    return prm[0] + prm[4] * x - prm[5] * y, prm[1] + prm[5] * x + prm[4] * y


@njit(cache=True)
def ellipse_post_gap(c0, c1, c2, e0, e1, e2, a, b, prm):
    """Gap to a vertical elliptical post, ``prm = (cx, cy, rx, ry, cos, sin)`` as in
    :mod:`tracker.walls`."""
    u0, u1, A1 = _shadow(e0, e1, a, b)
    best, tb = np.inf, 0.0
    dt = 2.0 * math.pi / N_SAMPLE
    for i in range(N_SAMPLE):
        x, y = _ellipse_boundary(prm, i * dt)
        d, _, _ = _shadow_distance(c0, c1, u0, u1, A1, a, x, y)
        if d < best:
            best, tb = d, i * dt
    lo, hi = tb - dt, tb + dt
    gr = 0.5 * (math.sqrt(5.0) - 1.0)
    t1, t2 = hi - gr * (hi - lo), lo + gr * (hi - lo)
    x, y = _ellipse_boundary(prm, t1)
    f1, _, _ = _shadow_distance(c0, c1, u0, u1, A1, a, x, y)
    x, y = _ellipse_boundary(prm, t2)
    f2, _, _ = _shadow_distance(c0, c1, u0, u1, A1, a, x, y)
    for _ in range(GOLDEN_ITERS):
        if f1 < f2:
            hi, t2, f2 = t2, t1, f1
            t1 = hi - gr * (hi - lo)
            x, y = _ellipse_boundary(prm, t1)
            f1, _, _ = _shadow_distance(c0, c1, u0, u1, A1, a, x, y)
        else:
            lo, t1, f1 = t1, t2, f2
            t2 = lo + gr * (hi - lo)
            x, y = _ellipse_boundary(prm, t2)
            f2, _, _ = _shadow_distance(c0, c1, u0, u1, A1, a, x, y)
    t = t1 if f1 < f2 else t2
    if best < min(f1, f2):  # the sample itself (round-off at a flat minimum)
        t = tb
    x, y = _ellipse_boundary(prm, t)
    d, m0, m1 = _shadow_distance(c0, c1, u0, u1, A1, a, x, y)
    return _post_row(d, m0, m1, e0, e1, e2, a, b)


@njit(cache=True, inline="always")
def point_distance(x, y, z, c0, c1, c2, e0, e1, e2, a, b):
    """Signed distance from ``(x, y, z)`` to the spheroid's surface (negative inside), the
    outward unit normal ``n`` at the closest surface point ``f`` and ``f - c``:
    ``(d, n0, n1, n2, r0, r1, r2)``."""
    v0, v1, v2 = x - c0, y - c1, z - c2
    ax = v0 * e0 + v1 * e1 + v2 * e2
    w0, w1, w2 = v0 - ax * e0, v1 - ax * e1, v2 - ax * e2
    rho = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    if rho > 0.0:
        w0, w1, w2 = w0 / rho, w1 / rho, w2 / rho
    else:  # on the axis: any direction across it (the foot is a pole, or a whole circle)
        if abs(e0) < 0.9:
            w0, w1, w2 = 0.0, -e2, e1
        else:
            w0, w1, w2 = e2, 0.0, -e0
        s = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        w0, w1, w2 = w0 / s, w1 / s, w2 / s
    d, nr, nz = ellipse_distance_2d(rho, ax, a, b)
    n0, n1, n2 = nr * w0 + nz * e0, nr * w1 + nz * e1, nr * w2 + nz * e2
    return d, n0, n1, n2, v0 - d * n0, v1 - d * n1, v2 - d * n2
