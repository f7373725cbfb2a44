"""Non-penetration of the cell's true shape: the multi-contact projection on the spheroid.

The walls see the spheroid itself (``contact_params.wall_shape == "spheroid"``, the default):
its exact gap to every wall primitive comes from :mod:`tracker.spheroid_geometry` through the
wall protocol (:func:`tracker.wall_protocol.spheroid_contacts`), one constraint row
``(g_j, n_j, r_j)`` per plane, post or wall triangle within ``REACH x a`` of the cell. The
gap is a function of the centre and the symmetry axis only: the spin about the axis never
enters, and a cell wider than a slit cannot pass it at any spin.

After every accepted step the overlaps are removed by the least mobility-weighted motion
(the overdamped counterpart of contact forces, as in :mod:`tracker.wall_projection`):
translation ``dx = M_t F`` and rotation ``dtheta = M_r T`` with ``xi = M^(1/2) B^T lam``,
``B = J M^(1/2)``, ``J_j = [n_j, r_j x n_j]`` (body frame), and impulses ``lam >= 0`` from the
linear complementarity problem of **all** rows at once (overlapping and near ones:
``g_j + B_j . eta >= 0``), so a correction at one wall does not push the cell into another in
a slit or a corner. The rows are re-queried after every correction (the problem is solved
again at the new pose) until the deepest overlap is below ``tol`` (at most ``MAX_PASSES``); a
cell that no admissible motion frees (jammed) keeps its residual overlap, reported as the
``min_gap`` of the call, never hidden by a one-sided push.

Cost: the gap lower bound ``min_j g_j`` at the last query (or, far from walls, the centre's
wall distance minus ``b_max``) is kept, and reduced by the motion bound of every step
(:func:`shape_motion_bound`: ``|dx| + |b^2 - a^2| / b |e' - e|``); the walls are queried only
when it runs out.

Contact modes (Fig. 2): a cell is in contact when it overlaps a wall or touches one (its
nearest row within ``tol``: :func:`touch_mode`; with constrained rates a touching cell need
not overlap); ``standing`` when the deepest contact point lies within the tips,
``|r . e| >= Z_TIP b`` (``Z_TIP = sin 67.5 deg``, between the 32-bead model's two outermost
rings, so that both models classify alike), else ``lying``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from flowfem.numba_units import unit

from . import spheroid_walls as _spheroid_walls  # noqa: F401 - registers the spheroid contacts
from .contacts import LYING, NO_CONTACT, STANDING, body_mobilities
from .dynamics import INERTIAL, OVERDAMPED, rotation4
from .state import (
    FB_C,
    FB_CR,
    FB_CV,
    FB_SQ,
    N_CROWS,
    ST_ACC,
    ST_ETA,
    ST_MIN,
    ST_NEAR,
    ST_Q,
    ST_X,
    q_at,
    x_at,
)
from .steppers import exp_map
from .wall_projection import _min_norm, contact_workspace
from .wall_protocol import spheroid_contacts, wall_at


class Projection(NamedTuple):
    """What :func:`resolve_spheroid` did (SI units)."""

    mode: int  # contact mode: NO_CONTACT, LYING or STANDING
    gap_before: float  # least gap before (a lower bound when the walls were not queried)
    gap_after: float  # least gap after
    row: int  # index in ws.cb of the nearest contact row at the final pose; -1: none / clear
    rows: int  # contact rows within reach at the final pose (0 when not queried)
    moved: float  # bound on how far the projection moved the cell's surface


MAX_PASSES = 12
REACH = 0.2  # rows within this fraction of min(a, b) enter the projection as constraints
Z_TIP = math.sin(math.radians(67.5))


@njit(cache=True, inline="always")
def _axis_q(q, o):
    """The symmetry axis (row 1 of eq. 4's R) of the quaternion ``q[o:o+4]``."""
    e1, e2, e3, et = q[o], q[o + 1], q[o + 2], q[o + 3]
    n2 = e1 * e1 + e2 * e2 + e3 * e3 + et * et
    return (
        2 * (e2 * e1 - e3 * et) / n2,
        1 - 2 * (e3 * e3 + e1 * e1) / n2,
        2 * (e2 * e3 + e1 * et) / n2,
    )


@njit(cache=True, inline="always")
def shape_motion_bound(a, ao, aq, b, bo, bq, lever):
    """Bound on the change of the spheroid's gap to any wall between two poses: centre
    ``a[ao:ao+3]`` to ``b[bo:bo+3]``, axis of ``a[aq:aq+4]`` to that of ``b[bq:bq+4]``:
    ``|dx| + lever |e' - e|``, ``lever = |b^2 - a^2| / b`` (the Hausdorff distance of two
    convex bodies is the sup of their support functions' difference, and ``h`` changes by at
    most ``lever`` per unit change of ``n . e``). A spin about the axis moves nothing."""
    dx = np.sqrt((b[bo] - a[ao]) ** 2 + (b[bo + 1] - a[ao + 1]) ** 2 + (b[bo + 2] - a[ao + 2]) ** 2)
    u0, u1, u2 = _axis_q(a, aq)
    v0, v1, v2 = _axis_q(b, bq)
    return dx + lever * np.sqrt((v0 - u0) ** 2 + (v1 - u1) ** 2 + (v2 - u2) ** 2)


@njit(cache=True, inline="always")
def _track_shape(model, y, st, lever):
    """Add the shape motion bound since the last call to ``st[ST_ACC]``."""
    xo = x_at(model)
    qo = q_at(model)
    st[ST_ACC] += shape_motion_bound(st, ST_X, ST_Q, y, xo, qo, lever) * (1.0 + 1e-12) + 1e-300
    for i in range(3):
        st[ST_X + i] = y[xo + i]
    for i in range(4):
        st[ST_Q + i] = y[qo + i]


def shape_lever(a, b):
    """``|b^2 - a^2| / b``: the gap's sensitivity to the axis (0 for a sphere)."""
    return abs(b * b - a * a) / b


@njit(cache=True, inline="always")
def _axis(R):
    """The symmetry axis (body x2) in the global frame: row 1 of ``R`` (global -> body)."""
    return R[1, 0], R[1, 1], R[1, 2]


@njit(cache=True, inline="always")
def spheroid_rows(model, y, walls, aux, a, b, reach, ib, ws):
    """Query the contact rows of the cell in ``y`` into ``ws.cb``; ``(m, worst, its row)``.
    The motion bound ``ws.st[ST_ACC]`` is brought up to the pose first: the triangle lists of
    the wall records skip triangles by it (:mod:`tracker.spheroid_walls`)."""
    xo = x_at(model)
    qo = q_at(model)
    _track_shape(model, y, ws.st, abs(b * b - a * a) / b)
    R = ws.R
    rotation4(y[qo], y[qo + 1], y[qo + 2], y[qo + 3], R)
    e0, e1, e2 = _axis(R)
    m = spheroid_contacts(
        walls, aux, ib, ws, y[xo], y[xo + 1], y[xo + 2], e0, e1, e2, a, b, reach, ws.cb
    )
    worst, wk = np.inf, -1
    for j in range(m):
        if ws.cb[j, 0] < worst:
            worst, wk = ws.cb[j, 0], j
    return m, worst, wk


@njit(cache=True, inline="always")
def spheroid_clear(model, y, ws, a, b, walls, ib, margin):
    """Account for the motion since the last call; True if the cell is provably clear of the
    walls by more than ``margin`` (then :func:`resolve_spheroid` has nothing to do)."""
    st = ws.st
    bmax = max(a, b)
    _track_shape(model, y, st, abs(b * b - a * a) / b)
    if st[ST_MIN] - st[ST_ACC] > margin:
        return True
    if st[ST_NEAR] != 0.0:  # the last query found walls near: query the rows
        return False
    xo = x_at(model)
    d, _, _, _ = wall_at(walls, ib, ws, y[xo], y[xo + 1], y[xo + 2], 2.0 * bmax)
    if d - bmax > margin:  # the ball about the centre is clear
        st[ST_MIN] = d - bmax + st[ST_ACC]
        return True
    return False


@njit(cache=True, inline="always")
def resolve_spheroid(model, y, P, walls, aux, tol, a, b, cdrag, ib, ws, margin=0.0):
    """Project the cell in ``y`` out of the walls; returns a :class:`Projection` (see the
    module docstring; ``ws`` a :class:`tracker.wall_projection.ContactWorkspace`; the walls
    are not queried when the cell is provably clear by more than ``margin``)."""
    st, B, gs, lam, R, sq, cb = ws.st, ws.B, ws.gs, ws.lam, ws.R, ws.sq, ws.cb
    act, G = ws.act, ws.G
    xo = x_at(model)
    qo = q_at(model)
    if spheroid_clear(model, y, ws, a, b, walls, ib, margin):
        lb = st[ST_MIN] - st[ST_ACC]
        return Projection(NO_CONTACT, lb, lb, -1, 0, 0.0)
    bmax = max(a, b)
    reach = REACH * min(a, b)
    mode = NO_CONTACT
    first_gap = np.inf
    worst = np.inf
    wk = -1
    m = 0
    moved = 0.0
    eta = st[ST_ETA : ST_ETA + 6]
    have_mob = False
    for it in range(MAX_PASSES + 1):
        m, worst, wk = spheroid_rows(model, y, walls, aux, a, b, reach, ib, ws)
        if it == 0:
            first_gap = worst
        if worst >= -tol or it == MAX_PASSES:
            break
        if not have_mob:  # first overlap: the mobilities are needed from here on
            body_mobilities(P, cdrag, sq)
            for i in range(6):
                sq[i] = np.sqrt(sq[i])
            have_mob = True
        e0, e1, e2 = _axis(R)
        if mode != STANDING:
            ze = cb[wk, 4] * e0 + cb[wk, 5] * e1 + cb[wk, 6] * e2
            mode = STANDING if abs(ze) >= Z_TIP * b else LYING
        for j in range(m):
            n0, n1, n2 = cb[j, 1], cb[j, 2], cb[j, 3]
            rc0, rc1, rc2 = cb[j, 4], cb[j, 5], cb[j, 6]
            c0, c1, c2 = rc1 * n2 - rc2 * n1, rc2 * n0 - rc0 * n2, rc0 * n1 - rc1 * n0
            for i in range(3):  # body-frame n and r x n, scaled by sqrt(M)
                B[j, i] = sq[i] * (R[i, 0] * n0 + R[i, 1] * n1 + R[i, 2] * n2)
                B[j, 3 + i] = sq[3 + i] * (R[i, 0] * c0 + R[i, 1] * c1 + R[i, 2] * c2)
            gs[j] = cb[j, 0]
        _min_norm(B, gs, m, eta, act, G, lam, tol)
        # no pass may move the surface by more than max(a / 4, 2 x the deepest overlap)
        # (bound |dx| + b_max |dtheta|): a jammed cell's ill-conditioned active set cannot
        # fling it; non-finite impulses move nothing
        mt = np.sqrt((sq[0] * eta[0]) ** 2 + (sq[1] * eta[1]) ** 2 + (sq[2] * eta[2]) ** 2)
        mr = np.sqrt((sq[3] * eta[3]) ** 2 + (sq[4] * eta[4]) ** 2 + (sq[5] * eta[5]) ** 2)
        move = mt + bmax * mr
        cap = max(0.25 * min(a, b), -2.0 * worst)
        if not np.isfinite(move):
            for i in range(6):
                eta[i] = 0.0
        elif move > cap:
            for i in range(6):
                eta[i] *= cap / move
            moved += cap
        else:
            moved += move
        t0, t1, t2 = sq[0] * eta[0], sq[1] * eta[1], sq[2] * eta[2]
        y[xo] += R[0, 0] * t0 + R[1, 0] * t1 + R[2, 0] * t2
        y[xo + 1] += R[0, 1] * t0 + R[1, 1] * t1 + R[2, 1] * t2
        y[xo + 2] += R[0, 2] * t0 + R[1, 2] * t1 + R[2, 2] * t2
        for i in range(3):
            eta[i] = sq[3 + i] * eta[3 + i]
        exp_map(y, eta, qo)
        qn = np.sqrt(y[qo] ** 2 + y[qo + 1] ** 2 + y[qo + 2] ** 2 + y[qo + 3] ** 2)
        for i in range(4):
            y[qo + i] /= qn
        # (the next pass's spheroid_rows accounts for this correction in st[ST_ACC])
        if model == INERTIAL:  # eq. 18, 20: no velocity into a wall the cell touched
            for j in range(m):
                if cb[j, 0] < -tol:
                    un = y[0] * cb[j, 1] + y[1] * cb[j, 2] + y[2] * cb[j, 3]
                    if un < 0.0:
                        for i in range(3):
                            y[i] -= un * cb[j, i + 1]
    # the bound for the next steps: the exact least gap now (no row: at least ``reach``)
    st[ST_MIN] = min(worst, reach) + st[ST_ACC]
    st[ST_NEAR] = 1.0 if np.isfinite(worst) else 0.0
    return Projection(mode, first_gap, worst, wk, m, moved)


@njit(cache=True)
def _gaps_of_states(X, Q, walls, aux, a, b, reach, out):
    ws = contact_workspace(1)
    ib = np.zeros(8, np.int64)
    ib[0] = -1
    y = np.empty(7)
    for i in range(X.shape[0]):
        for j in range(3):
            y[j] = X[i, j]
        for j in range(4):
            y[3 + j] = Q[i, j]
        m, worst, _ = spheroid_rows(OVERDAMPED, y, walls, aux, a, b, reach, ib, ws)
        out[i] = worst if m > 0 else np.inf


def spheroid_gaps(centers, quaternions, walls, shape, reach=None):
    """Exact least gap (m) between the spheroid and ``walls`` (a :class:`tracker.walls.Walls`
    set, or a field with ``wall_kernel()``) for states of any leading shape (``centers[...,
    3]``, ``quaternions[..., 4]``, e.g. a Result's ``position`` and ``quaternion``); ``inf``
    where no wall is within ``reach`` (default ``max(a, b)``), NaN for non-finite states."""
    from .spheroid_walls import wall_aux

    rec = walls.wall_kernel(voxels=False) if hasattr(walls, "wall_kernel") else walls.kernel()
    X = np.asarray(centers, dtype=float)
    Q = np.asarray(quaternions, dtype=float)
    lead = X.shape[:-1]
    X, Q = X.reshape(-1, 3), Q.reshape(-1, 4)
    ok = np.all(np.isfinite(X), axis=1) & np.all(np.isfinite(Q), axis=1)
    out = np.full(len(X), np.nan)
    g = np.empty(int(ok.sum()))
    r = max(shape.a, shape.b) if reach is None else float(reach)
    _gaps_of_states(
        np.ascontiguousarray(X[ok]), np.ascontiguousarray(Q[ok]), rec, wall_aux(rec), shape.a,
        shape.b, r, g,
    )  # fmt: skip
    out[ok] = g
    return out.reshape(lead)


@unit
def load_constraints(P, ws, m, cdrag, fb):
    """Store the contact rows of ``ws.cb`` (``m`` rows within reach, as queried at the
    current pose: every wall the next step can reach) in ``fb`` for the constrained rates of
    the next step (:func:`tracker.dynamics.constrain_rates`), at most ``N_CROWS``, the
    closest first; no row: the next step is free."""
    cb = ws.cb
    k = 0
    if m > 0:
        used = np.zeros(m, np.bool_)
        for _ in range(min(m, N_CROWS)):
            best, j = np.inf, -1
            for i in range(m):
                if not used[i] and cb[i, 0] < best:
                    best, j = cb[i, 0], i
            used[j] = True
            o = FB_CR + 7 * k
            for i in range(6):
                fb[o + i] = cb[j, 1 + i]
            fb[o + 6] = cb[j, 0]
            k += 1
        body_mobilities(P, cdrag, fb[FB_SQ : FB_SQ + 6])
        for i in range(6):
            fb[FB_SQ + i] = np.sqrt(fb[FB_SQ + i])
    fb[FB_C] = float(k)


@unit
def frozen_row_error(fb, cb, m, h, lever):
    """Local error estimate (m) of a step of the constrained rates, whose rows were frozen at
    the step's start (``fb``) while the contact moved (the rows ``cb[:m]`` queried at its
    end): ``h / 2 |dJ| v_c``, ``|dJ| = |dn| + |d(r x n)| / lever`` of the row that changed
    most (each old row matched to the new row of the nearest normal), ``v_c = fb[FB_CV]``
    the speed of the constraint's correction. Frozen rows make the constrained step first
    order; the estimate is O(h^2), and holding it below the error norm's scale (``atol a +
    rtol max |x_i|``, :func:`tracker.driver.defect_step`) makes the contact error
    follow the tolerance."""
    k = int(fb[FB_C])
    if k == 0 or m == 0:
        return 0.0
    worst = 0.0
    for j in range(k):
        o = FB_CR + 7 * j
        n0, n1, n2 = fb[o], fb[o + 1], fb[o + 2]
        r0, r1, r2 = fb[o + 3], fb[o + 4], fb[o + 5]
        c0, c1, c2 = r1 * n2 - r2 * n1, r2 * n0 - r0 * n2, r0 * n1 - r1 * n0
        best, bi = -2.0, 0
        for i in range(m):
            d = n0 * cb[i, 1] + n1 * cb[i, 2] + n2 * cb[i, 3]
            if d > best:
                best, bi = d, i
        m0, m1, m2 = cb[bi, 1], cb[bi, 2], cb[bi, 3]
        s0, s1, s2 = cb[bi, 4], cb[bi, 5], cb[bi, 6]
        d0, d1, d2 = s1 * m2 - s2 * m1, s2 * m0 - s0 * m2, s0 * m1 - s1 * m0
        dn = np.sqrt((m0 - n0) ** 2 + (m1 - n1) ** 2 + (m2 - n2) ** 2)
        dc = np.sqrt((d0 - c0) ** 2 + (d1 - c1) ** 2 + (d2 - c2) ** 2) / lever
        worst = max(worst, dn + dc)
    return 0.5 * h * worst * fb[FB_CV]


@unit
def touch_mode(model, y, ws, row, tol, b):
    """The contact mode of a cell whose nearest contact row ``row`` (of ``ws.cb``, queried at
    the pose ``y``) is within ``tol`` of touching: STANDING when the contact point lies
    within the tips (``|r . e| >= Z_TIP b``), else LYING; NO_CONTACT when farther. With
    constrained rates a touching cell need not overlap, so its mode is read from the gap."""
    if row < 0 or ws.cb[row, 0] > tol:
        return NO_CONTACT
    e0, e1, e2 = _axis_q(y, q_at(model))
    cb = ws.cb
    ze = cb[row, 4] * e0 + cb[row, 5] * e1 + cb[row, 6] * e2
    return STANDING if abs(ze) >= Z_TIP * b else LYING
