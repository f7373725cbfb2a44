"""Exact gaps between a spheroid and FEM wall triangles, with a bound on how long each stays
far (the triangle rows of :func:`tracker.wall_protocol.spheroid_contacts`).

Notation as in :mod:`tracker.spheroid_geometry` (centre ``c``, unit axis ``e``, semi-axes
``a`` across and ``b`` along it, SI units). ``phi(x)`` is the signed distance from a point to
the spheroid (:func:`tracker.spheroid_geometry.point_distance`). The gap to a triangle ``T``
is ``g = min over T of phi``. ``phi`` is convex (the signed distance to a convex body is the
largest of the affine functions ``n . x - h(n)``), so the minimum is:

- the **face case**: the plane's contact point ``f = c - r(n) - g n`` projects inside ``T``,
  and ``g`` is the plane's gap. In overlap this is the depth of the cell's lowest point below
  the face (the one-sided plane gap), which for a closed wall surface is the penetration
  wherever the overlap is thinner than the wall. The two measures agree to ``O(g^2 / rho)``
  for small overlaps, and the face case does not lose a deep overlap (a cell seeded through a
  ceiling) as the edges of a flat face would.
- else on an **edge**: a 1D convex problem, the root of the monotone derivative
  ``phi'(s) = grad phi . (P1 - P0)``, found by regula falsi (Illinois) in its sign bracket to
  ``EDGE_TOL`` (an error ``dx`` in the location changes ``g`` by ``O(dx^2 / rho)``,
  ``rho >= a^2 / b`` the spheroid's least radius of curvature). An edge is visited only if
  a lower bound on its gap is below ``reach`` (:func:`edge_bound`): the capsule of radius
  ``a`` about the axis segment ``c +- max(b - a, 0) e`` holds the spheroid (a point at axial
  height ``z`` beyond the segment's end is within ``a`` of it: the squared distance is convex
  in ``b - |z|`` and ``<= a^2`` at both ends), so the segment-segment distance minus ``a``
  is one; the spheroid's norm gives the other. Edges whose neighbour across is coplanar
  (``flat``) are skipped: on a flat region the minimum is its face case or on its non-flat
  boundary.

**Wake bound.** :func:`triangle_gap` also returns ``w``: the triangle yields no row (gap
below ``reach``) until the cell has moved by a motion bound ``delta > w - reach``
(:func:`tracker.shape_projection.shape_motion_bound`, which bounds the change of every
support value ``h(n)`` and of ``phi`` at every point). So a cell's triangle list need not
visit a triangle again before then (:mod:`tracker.spheroid_walls`). By case:

- plane farther than ``reach``: ``w = g_plane`` (every row of ``T`` is at least its plane
  gap, which changes by at most ``delta``);
- face turned away (``s + h < 0``, ``s`` the centre's distance to the plane): ``w = reach -
  (s + h)`` (it stays turned away while ``s + h`` stays negative);
- face case: ``w = g``;
- edges: ``L`` = the least of the edges' gaps and capsule bounds (all three edges), a lower
  bound on ``min over the edges of phi``. Two bounds hold, and ``w`` is the larger:
  ``min(L, reach + D / K)``, ``D`` the distance from ``f`` to ``T`` in its plane, while the
  point ``f`` cannot reach ``T`` (it moves by at most ``K delta``, :func:`face_factor`);
  and, when the cell is in front of the plane (``g_plane >= 0``),
  ``max(g_plane, min(L, g_plane + CH))``: a face case reached later with a negative gap
  above ``-CH`` (``CH`` half the least normal chord of the spheroid, :func:`normal_chord`)
  has ``f`` inside the cell, so the edges would be in overlap too, and they stay above
  ``L - delta``.

References: D. Eberly, "Distance from a point to an ellipse, an ellipsoid, or a
hyperellipsoid" (2013); C. Ericson, *Real-Time Collision Detection* (2005), 5.1.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from flowfem.walls import triangle_dist2

from .spheroid_geometry import plane_gap, point_distance

EDGE_ITERS = 60  # regula falsi steps on an edge at most (it converges in ~5-10)
EDGE_TOL = 1e-16  # m: the edge's closest point located to this (1e-10 of a 1 um edge)
FLAT_COS = 1.0 - 1e-10  # neighbouring triangles with normals this close are coplanar


@njit(cache=True, inline="always")
def segment_distance(px, py, pz, qx, qy, qz, ux, uy, uz, vx, vy, vz):
    """Euclidean distance between the segments ``p q`` and ``u v`` (either may be a point):
    the closest parameters of the two lines, clamped to the segments in turn (the squared
    distance is a convex quadratic in the two parameters; Ericson 5.1.9)."""
    d1x, d1y, d1z = qx - px, qy - py, qz - pz
    d2x, d2y, d2z = vx - ux, vy - uy, vz - uz
    rx, ry, rz = px - ux, py - uy, pz - uz
    aa = d1x * d1x + d1y * d1y + d1z * d1z
    ee = d2x * d2x + d2y * d2y + d2z * d2z
    ff = d2x * rx + d2y * ry + d2z * rz
    if aa <= 0.0 and ee <= 0.0:
        s = t = 0.0
    elif aa <= 0.0:
        s, t = 0.0, min(max(ff / ee, 0.0), 1.0)
    else:
        cc = d1x * rx + d1y * ry + d1z * rz
        if ee <= 0.0:
            s, t = min(max(-cc / aa, 0.0), 1.0), 0.0
        else:
            bb = d1x * d2x + d1y * d2y + d1z * d2z
            den = aa * ee - bb * bb
            s = min(max((bb * ff - cc * ee) / den, 0.0), 1.0) if den > 0.0 else 0.0
            t = (bb * s + ff) / ee
            if t < 0.0:
                s, t = min(max(-cc / aa, 0.0), 1.0), 0.0
            elif t > 1.0:
                s, t = min(max((bb - cc) / aa, 0.0), 1.0), 1.0
    dx = rx + s * d1x - t * d2x
    dy = ry + s * d1y - t * d2y
    dz = rz + s * d1z - t * d2z
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, inline="always")
def edge_bound(px, py, pz, qx, qy, qz, c0, c1, c2, e0, e1, e2, a, b, ux, uy, uz, vx, vy, vz):
    """A lower bound on ``phi`` over the segment ``p q``, the larger of two:

    - the capsule about the axis segment ``u v`` (radius ``a``): segment distance minus ``a``;
    - the spheroid's own norm ``rho(x) = |A^-1 (x - c)|`` (``rho S`` passes through ``x``): at
      a point of ``rho S`` the supporting plane of outward normal ``n`` lies ``(rho - 1)
      h(n)`` beyond ``S``'s, so ``phi >= (rho - 1) min(a, b)`` for ``rho >= 1`` (``(rho - 1)
      max(a, b)`` inside), and ``rho^2`` is a quadratic along the segment, least in closed
      form. It is tight along the cell's flanks, the capsule at its tips."""
    cap = segment_distance(px, py, pz, qx, qy, qz, ux, uy, uz, vx, vy, vz) - a
    k = 1.0 / (b * b) - 1.0 / (a * a)
    w0, w1, w2 = px - c0, py - c1, pz - c2
    l0, l1, l2 = qx - px, qy - py, qz - pz
    we = w0 * e0 + w1 * e1 + w2 * e2
    le = l0 * e0 + l1 * e1 + l2 * e2
    qa = (l0 * l0 + l1 * l1 + l2 * l2) / (a * a) + k * le * le
    qb = (w0 * l0 + w1 * l1 + w2 * l2) / (a * a) + k * we * le
    qc = (w0 * w0 + w1 * w1 + w2 * w2) / (a * a) + k * we * we
    s = min(max(-qb / qa, 0.0), 1.0) if qa > 0.0 else 0.0
    rho = math.sqrt(max(qc + s * (2.0 * qb + s * qa), 0.0))
    ell = (rho - 1.0) * (min(a, b) if rho >= 1.0 else max(a, b))
    return max(cap, ell)


@njit(cache=True, inline="always")
def _edge_point(px, py, pz, lx, ly, lz, s, c0, c1, c2, e0, e1, e2, a, b):
    """:func:`point_distance` at ``p + s l`` and the slope ``phi'(s) = grad phi . l``."""
    d, n0, n1, n2, r0, r1, r2 = point_distance(
        px + s * lx, py + s * ly, pz + s * lz, c0, c1, c2, e0, e1, e2, a, b
    )
    return n0 * lx + n1 * ly + n2 * lz, d, n0, n1, n2, r0, r1, r2


@njit(cache=True)
def edge_gap(px, py, pz, qx, qy, qz, c0, c1, c2, e0, e1, e2, a, b):
    """Least signed distance from the segment ``p q`` to the spheroid, as a contact row
    (the push normal is minus the spheroid's outward normal at the closest point).

    ``phi(p + s (q - p))`` is convex in ``s``: its minimiser is an end whose slope points
    inwards, else the root of the monotone slope, found by the Illinois variant of regula
    falsi inside the sign bracket (superlinear; the bracket keeps it safe at the kinks of
    ``grad phi`` inside the cell) until the point moves by less than ``EDGE_TOL`` (m)."""
    lx, ly, lz = qx - px, qy - py, qz - pz
    f0, d, n0, n1, n2, r0, r1, r2 = _edge_point(
        px, py, pz, lx, ly, lz, 0.0, c0, c1, c2, e0, e1, e2, a, b
    )
    if f0 >= 0.0:
        return d, -n0, -n1, -n2, r0, r1, r2
    f1, d, n0, n1, n2, r0, r1, r2 = _edge_point(
        px, py, pz, lx, ly, lz, 1.0, c0, c1, c2, e0, e1, e2, a, b
    )
    if f1 <= 0.0:
        return d, -n0, -n1, -n2, r0, r1, r2
    length = math.sqrt(lx * lx + ly * ly + lz * lz)
    lo, hi, flo, fhi = 0.0, 1.0, f0, f1
    s, side = 0.5, 0
    for _ in range(EDGE_ITERS):
        s_new = (lo * fhi - hi * flo) / (fhi - flo)
        if not (lo < s_new < hi):  # round-off at a converged bracket
            s_new = 0.5 * (lo + hi)
        ds = abs(s_new - s)
        s = s_new
        fs, d, n0, n1, n2, r0, r1, r2 = _edge_point(
            px, py, pz, lx, ly, lz, s, c0, c1, c2, e0, e1, e2, a, b
        )
        if ds * length < EDGE_TOL or fs == 0.0 or (hi - lo) * length < EDGE_TOL:
            break
        if fs < 0.0:
            lo, flo = s, fs
            if side == -1:
                fhi *= 0.5
            side = -1
        else:
            hi, fhi = s, fs
            if side == 1:
                flo *= 0.5
            side = 1
    return d, -n0, -n1, -n2, r0, r1, r2


@njit(cache=True)
def normal_chord(a, b):
    """Half the least normal chord (m) of the spheroid: the inward normal line at any surface
    point stays inside for at least twice this. The normal lies in the meridian plane, so it
    is the meridian ellipse's (semi-axes ``p <= q``): ``2 p`` if ``q^2 <= 2 p^2``, else
    ``3 sqrt(3) p^2 q^2 / (p^2 + q^2)^(3/2)``."""
    p, q = min(a, b), max(a, b)
    if q * q <= 2.0 * p * p:
        return p
    return 0.5 * 3.0 * math.sqrt(3.0) * p * p * q * q / (p * p + q * q) ** 1.5


@njit(cache=True)
def face_factor(a, b):
    """``K``: the plane's contact point ``f`` of any plane moves by at most ``K delta`` for a
    motion bound ``delta = |dx| + lever |de|`` (``lever = |b^2 - a^2| / b``). From ``r(n) = Q
    n / h``: ``|dr| <= (|k| / p + sqrt|k| + q sqrt|k| / p) |de|`` with ``k = b^2 - a^2``,
    ``h >= p = min(a, b)``, ``|r| <= q = max(a, b)``, ``|n . e| <= h / sqrt|k|``, times
    ``pi / 2`` for the arc against the chord ``|e' - e|``; 1 for a sphere."""
    k = abs(b * b - a * a)
    if k == 0.0:
        return 1.0
    p, q = min(a, b), max(a, b)
    rk = math.sqrt(k)
    c = 0.5 * math.pi * (k / p + rk + q * rk / p)
    return max(1.0, c / (k / b))


@njit(cache=True, inline="always")
def triangle_gap(tp, tn, flat, t, c0, c1, c2, e0, e1, e2, a, b, reach, ch, kf):
    """Gap to wall triangle ``t`` (vertices ``tp[t]``, normal ``tn[t]`` into the fluid,
    ``flat[t, j]`` True where edge ``j`` (vertices ``j, j+1``) has a coplanar neighbour):
    ``(g, n0, n1, n2, r0, r1, r2, w)``, ``g = inf`` when the triangle is provably farther
    than ``reach`` or faces away from the cell (the cell wholly behind its plane); ``w`` its
    wake bound (module docstring) for ``ch = normal_chord(a, b)``, ``kf = face_factor(a,
    b)``."""
    n0, n1, n2 = tn[t, 0], tn[t, 1], tn[t, 2]
    ox, oy, oz = tp[t, 0, 0], tp[t, 0, 1], tp[t, 0, 2]
    g, _, _, _, r0, r1, r2 = plane_gap(c0, c1, c2, e0, e1, e2, a, b, ox, oy, oz, n0, n1, n2)
    if g > reach:  # the plane bound
        return np.inf, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, g
    s = n0 * (c0 - ox) + n1 * (c1 - oy) + n2 * (c2 - oz)
    if s < g - s:  # s < -h(n): the cell is wholly behind the plane (a face turned away)
        return np.inf, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, reach + (g - 2.0 * s)
    # face case: the plane's contact point c + r - g n inside the triangle (the signs of the
    # three edge cross products agree, whichever the vertex order)
    fx, fy, fz = c0 + r0 - g * n0, c1 + r1 - g * n1, c2 + r2 - g * n2
    pos = neg = False
    for j in range(3):
        k = (j + 1) % 3
        ex, ey, ez = tp[t, k, 0] - tp[t, j, 0], tp[t, k, 1] - tp[t, j, 1], tp[t, k, 2] - tp[t, j, 2]
        vx, vy, vz = fx - tp[t, j, 0], fy - tp[t, j, 1], fz - tp[t, j, 2]
        cr = (ey * vz - ez * vy) * n0 + (ez * vx - ex * vz) * n1 + (ex * vy - ey * vx) * n2
        pos = pos or cr > 0.0
        neg = neg or cr < 0.0
    if not (pos and neg):
        return g, n0, n1, n2, r0, r1, r2, g
    best = np.inf
    low = np.inf  # L: a lower bound on phi over the three edges
    bn0 = bn1 = bn2 = br0 = br1 = br2 = 0.0
    # an edge whose lower bound (the capsule about the axis segment c +- half e, radius a,
    # or the spheroid's norm) exceeds min(reach, best) cannot matter
    half = max(b - a, 0.0)
    ux, uy, uz = c0 - half * e0, c1 - half * e1, c2 - half * e2
    vx, vy, vz = c0 + half * e0, c1 + half * e1, c2 + half * e2
    for j in range(3):
        k = (j + 1) % 3
        lb = edge_bound(
            tp[t, j, 0], tp[t, j, 1], tp[t, j, 2], tp[t, k, 0], tp[t, k, 1], tp[t, k, 2],
            c0, c1, c2, e0, e1, e2, a, b, ux, uy, uz, vx, vy, vz,
        )  # fmt: skip
        if flat[t, j] or lb > min(reach, best):
            low = min(low, lb)
            continue
        d, m0, m1, m2, s0, s1, s2 = edge_gap(
            tp[t, j, 0],
            tp[t, j, 1],
            tp[t, j, 2],
            tp[t, k, 0],
            tp[t, k, 1],
            tp[t, k, 2],
            c0,
            c1,
            c2,
            e0,
            e1,
            e2,
            a,
            b,
        )
        low = min(low, d)
        if d < best:
            best, bn0, bn1, bn2, br0, br1, br2 = d, m0, m1, m2, s0, s1, s2
    out = math.sqrt(triangle_dist2(fx, fy, fz, tp, tn, t)[0])  # D: f's distance from T
    w = min(low, reach + out / kf)
    if g >= 0.0:
        w = max(w, max(g, min(low, g + ch)))
    return best, bn0, bn1, bn2, br0, br1, br2, w
