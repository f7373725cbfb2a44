"""The exact spheroid contacts of every wall record (``wall_protocol.spheroid_contacts``).

- :class:`tracker.walls.AnalyticWalls`: one row per plane, circular or elliptical post, from
  the closed forms of :mod:`tracker.spheroid_geometry` (a post is culled first by its
  bounding circle).
- :class:`flowfem.field.FemWalls`: one row per wall triangle within ``reach``
  (:func:`tracker.spheroid_triangles.triangle_gap`), the triangles taken from a per-cell
  neighbour list. A list built at ``p0`` holds every triangle within ``b_max + reach + 2 s``
  of it (``s = SKIN x b_max``); while the centre stays within ``s`` of ``p0`` every triangle
  within ``b_max + reach`` of the centre is listed, and no other can come within ``reach`` of
  the cell (it lies inside the ball of radius ``b_max`` about its centre). Each listed
  triangle keeps its wake bound plus the cell's motion bound at its visit (``ws.swake``,
  ``ws.st[ST_ACC]`` the motion bound now, kept by the caller): it is not visited again
  before the cell has moved far enough for it to come within ``reach``. Nothing is
  approximated. The auxiliary array (:func:`wall_aux`) flags the triangles' edges with a
  coplanar neighbour, which the gap need not visit.
- :class:`flowfem.lattice_field.LatticeWalls`: the centre wrapped into the unit cell, then as
  for FEM walls on the cell's triangles and their images (normals and contact offsets do not
  change under a lattice translation).
- :class:`tracker.lattice_walls.LatticeDesignWalls`: the centre wrapped into the unit cell,
  then as for analytic walls on the cell's designed post, its eight images, floor and ceiling.

When more than ``cb.shape[0]`` primitives are within ``reach`` the closest ones are kept.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from flowfem.field import FemWalls
from flowfem.lattice_field import LatticeWalls, wrap_point
from flowfem.walls import wall_candidates

from .fem_walls import _search  # the FEM records' search arguments (and their registration)
from .lattice_walls import LatticeDesignWalls
from .spheroid_geometry import circle_post_gap, ellipse_post_gap, plane_gap
from .spheroid_triangles import FLAT_COS, face_factor, normal_chord, triangle_gap
from .state import ST_ACC
from .wall_protocol import register_spheroid
from .walls import KIND_CIRCLE, KIND_PLANE, AnalyticWalls

SKIN = 0.25  # validity radius of a cell's triangle list, in units of b_max
N_ROWS = 24  # contact rows a query returns at most
NS_CAND = 4096  # capacity of a cell's triangle list


@njit(cache=True, inline="always")
def _keep(cb, m, g, n0, n1, n2, r0, r1, r2):
    """Add a row to ``cb`` (``m`` rows so far); when full, replace the row of largest gap."""
    j = m
    if m == cb.shape[0]:
        j = 0
        for i in range(1, m):
            if cb[i, 0] > cb[j, 0]:
                j = i
        if cb[j, 0] <= g:
            return m
    else:
        m += 1
    cb[j, 0], cb[j, 1], cb[j, 2], cb[j, 3] = g, n0, n1, n2
    cb[j, 4], cb[j, 5], cb[j, 6] = r0, r1, r2
    return m


@njit(cache=True, inline="always")
def _analytic_rows(kinds, params, c0, c1, c2, e0, e1, e2, a, b, reach, cb):
    """Rows of analytic walls (``kinds``, ``params`` as :class:`tracker.walls.AnalyticWalls`);
    a post is culled first by its bounding circle (the spheroid lies in the ball of radius
    ``b_max`` about its centre, so a culled post's gap exceeds ``reach``)."""
    m = 0
    bmax = max(a, b)
    for i in range(kinds.shape[0]):
        p = params[i]
        if kinds[i] == KIND_PLANE:
            g, n0, n1, n2, r0, r1, r2 = plane_gap(
                c0, c1, c2, e0, e1, e2, a, b, p[0], p[1], p[2], p[3], p[4], p[5]
            )
        elif kinds[i] == KIND_CIRCLE:
            if np.hypot(c0 - p[0], c1 - p[1]) - p[2] - bmax > reach:
                continue
            g, n0, n1, n2, r0, r1, r2 = circle_post_gap(
                c0, c1, c2, e0, e1, e2, a, b, p[0], p[1], p[2]
            )
        else:
            if np.hypot(c0 - p[0], c1 - p[1]) - max(p[2], p[3]) - bmax > reach:
                continue
            g, n0, n1, n2, r0, r1, r2 = ellipse_post_gap(c0, c1, c2, e0, e1, e2, a, b, p)
        if g < reach:
            m = _keep(cb, m, g, n0, n1, n2, r0, r1, r2)
    return m


@njit(cache=True, inline="always")
def analytic_contacts(rec, aux, ib, ws, c0, c1, c2, e0, e1, e2, a, b, reach, cb):
    """Rows of the planes and posts of :class:`tracker.walls.AnalyticWalls`."""
    return _analytic_rows(rec.kinds, rec.params, c0, c1, c2, e0, e1, e2, a, b, reach, cb)


@njit(cache=True, inline="always")
def design_contacts(rec, aux, ib, ws, c0, c1, c2, e0, e1, e2, a, b, reach, cb):
    """Rows of :class:`tracker.lattice_walls.LatticeDesignWalls`: the centre wrapped into the
    unit cell, then the cell's nine posts, floor and ceiling in closed form."""
    xw, yw = wrap_point(rec.a1x, rec.a1y, rec.a2y, c0, c1)
    return _analytic_rows(rec.kinds, rec.params, xw, yw, c2, e0, e1, e2, a, b, reach, cb)


@njit(cache=True, inline="always")
def fem_contacts(rec, aux, ib, ws, c0, c1, c2, e0, e1, e2, a, b, reach, cb):
    """Rows of the wall triangles of :class:`flowfem.field.FemWalls` near the cell."""
    bmax = max(a, b)
    sref = ws.sref
    wake = ws.swake
    if (
        ws.sn[0] == -1
        or (c0 - sref[0]) ** 2 + (c1 - sref[1]) ** 2 + (c2 - sref[2]) ** 2 >= (sref[3] * sref[3])
        or sref[4] < reach
    ):
        s = SKIN * bmax
        ws.sn[0] = wall_candidates(c0, c1, c2, bmax + reach + 2.0 * s, *_search(rec), ws.scand)
        sref[0], sref[1], sref[2], sref[3], sref[4] = c0, c1, c2, s, reach
        for j in range(max(ws.sn[0], 0)):
            wake[j] = -np.inf
    n = ws.sn[0]
    full = n < 0  # more triangles than the list holds: every triangle is looked at
    if full:
        n = rec.tp.shape[0]
    acc = ws.st[ST_ACC]  # the cell's motion bound now
    ch, kf = normal_chord(a, b), face_factor(a, b)
    m = 0
    for j in range(n):
        if not full and wake[j] - acc > reach:  # cannot have come within reach yet
            continue
        t = j if full else ws.scand[j]
        g, n0, n1, n2, r0, r1, r2, w = triangle_gap(
            rec.tp, rec.tn, aux, t, c0, c1, c2, e0, e1, e2, a, b, reach, ch, kf
        )
        if not full:
            wake[j] = w + acc
        if g < reach:
            m = _keep(cb, m, g, n0, n1, n2, r0, r1, r2)
    return m


@njit(cache=True, inline="always")
def lattice_contacts(rec, aux, ib, ws, c0, c1, c2, e0, e1, e2, a, b, reach, cb):
    """Rows of a lattice's walls: the centre wrapped into the unit cell."""
    xw, yw = wrap_point(rec.a1x, rec.a1y, rec.a2y, c0, c1)
    return fem_contacts(rec.walls, aux, ib, ws, xw, yw, c2, e0, e1, e2, a, b, reach, cb)


register_spheroid(AnalyticWalls, analytic_contacts)
register_spheroid(FemWalls, fem_contacts)
register_spheroid(LatticeWalls, lattice_contacts)
register_spheroid(LatticeDesignWalls, design_contacts)


def flat_edges(tp, tn) -> np.ndarray:
    """``(T, 3)`` bool: edge ``j`` (vertices ``j``, ``j+1``) of triangle ``t`` is shared with a
    triangle of the same unit normal (within ``FLAT_COS``). Vertices are matched on a 1e-12 m
    grid; an unmatched edge is simply visited (slower, never wrong)."""
    T = tp.shape[0]
    flat = np.zeros((T, 3), bool)
    if T == 0:
        return flat
    q = np.round(np.asarray(tp) / 1e-12).astype(np.int64)
    a = q[:, [0, 1, 2], :]
    b = q[:, [1, 2, 0], :]
    # order the two end points of every edge so that shared edges get equal keys
    first = (
        (a[..., 0] < b[..., 0])
        | ((a[..., 0] == b[..., 0]) & (a[..., 1] < b[..., 1]))
        | ((a[..., 0] == b[..., 0]) & (a[..., 1] == b[..., 1]) & (a[..., 2] <= b[..., 2]))
    )[..., None]
    lo = np.where(first, a, b).reshape(-1, 3)
    hi = np.where(first, b, a).reshape(-1, 3)
    keys = np.concatenate([lo, hi], axis=1)
    order = np.lexsort(keys.T[::-1])
    ks = keys[order]
    same = np.all(ks[1:] == ks[:-1], axis=1)
    i0, i1 = order[:-1][same], order[1:][same]
    t0, t1 = i0 // 3, i1 // 3
    n = np.asarray(tn)
    cop = np.einsum("ij,ij->i", n[t0], n[t1]) > FLAT_COS
    flat.reshape(-1)[i0[cop]] = True
    flat.reshape(-1)[i1[cop]] = True
    return flat


_AUX_CACHE: dict[int, tuple] = {}


def wall_aux(rec) -> np.ndarray:
    """The auxiliary array of a wall record for :func:`tracker.wall_protocol.spheroid_contacts`:
    :func:`flat_edges` of FEM and lattice walls (cached per triangle array), else a dummy."""
    inner = rec.walls if isinstance(rec, LatticeWalls) else rec
    if not isinstance(inner, FemWalls):
        return np.zeros((1, 3), bool)
    key = id(inner.tp)
    hit = _AUX_CACHE.get(key)
    if hit is not None and hit[0] is inner.tp:
        return hit[1]
    flat = flat_edges(inner.tp, inner.tn)
    if len(_AUX_CACHE) > 8:
        _AUX_CACHE.clear()
    _AUX_CACHE[key] = (inner.tp, flat)
    return flat
