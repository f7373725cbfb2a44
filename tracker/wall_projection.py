"""Non-penetration of cells and walls: a mobility-weighted projection on the bead model.

After every accepted step the driver calls :func:`resolve_walls`. A bead ``k`` of radius
``r_b`` whose centre is at signed wall distance ``h_k`` overlaps the wall by
``g_k = h_k - r_b < 0``. Overlaps are removed by the displacement contact forces along the
walls' inward normals ``n_k`` would cause in Stokes flow: a translation ``dx = M_t F`` and a
rotation ``dtheta = M_r T`` with the spheroid's mobilities ``M_t = R^T diag(1/(pi a mu K_ii))
R`` and ``M_r = R^T diag(1/C_i) R``, sized so that every overlap closes to first order with
the least mobility-weighted motion; repeated until no bead overlaps by more than ``tol`` (a
final pure translation guarantees it). A tip pushed into a wall therefore tilts (the lever
arm gives a torque), a cell lying on a wall slides: the overdamped counterpart of the paper's
eq. 18-22, the default for both models (the paper's literal rule: :mod:`tracker.paper_contact`).
For the inertial model the inward normal velocity is also removed (eq. 18, 20).

Cost. Wall queries are the expensive part (an exact nearest-triangle search for FEM walls),
so each bead keeps a lower bound on its gap: the signed wall distance is 1-Lipschitz, and no
bead moves further than ``|dx| + 2 b_half sin(dphi / 2)`` when the centre moves by ``dx`` and
the body turns by ``dphi``. A bead is queried only when its bound has dropped to zero; a cell
whose every bound is positive costs O(1) per step. Nothing is approximated: a skipped bead
provably does not touch a wall.

Contact modes (Fig. 2): a contact at a bead of the outermost rings (nearest a pole) is
``standing``, any other is ``lying``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from . import fem_walls as _fem_walls  # noqa: F401 - registers the FEM wall record
from .complementarity import min_norm as _min_norm
from .contacts import LYING, NO_CONTACT, STANDING, body_mobilities
from .dynamics import INERTIAL, rotation4
from .spheroid_walls import N_ROWS, NS_CAND
from .state import ST_ACC, ST_ETA, ST_MIN, ST_Q, ST_X, q_at, x_at
from .steppers import exp_map
from .wall_protocol import bead_wall, quick_gap

N_CAND = 160  # capacity of a bead's list of nearby FEM wall triangles


class ContactWorkspace(NamedTuple):
    """Scratch of one cell's wall projection (:func:`contact_workspace`; ``nb`` beads)."""

    lbq: np.ndarray  # (nb,) per bead: gap lower bound plus the motion bound at its query
    st: np.ndarray  # (16,) motion bound, last pose, min(lbq), displacement (ST_* indices)
    gaps: np.ndarray  # (nb,) bead gaps h_k - r_b
    nrm: np.ndarray  # (nb, 3) wall normals
    B: np.ndarray  # (max(nb, N_ROWS), 6) constraint rows
    gs: np.ndarray  # (max(nb, N_ROWS),) gaps of the rows
    lam: np.ndarray  # (max(nb, N_ROWS),) impulses
    R: np.ndarray  # (3, 3) rotation
    sq: np.ndarray  # (6,) square roots of the body mobilities
    qp: np.ndarray  # (1, 3) FEM query point
    qd: np.ndarray  # (1,) its distance
    qn: np.ndarray  # (1, 3) its normal
    qt: np.ndarray  # (1,) int64 its triangle
    qf: np.ndarray  # (1,) bool: inside a face
    qe: np.ndarray  # (1,) int64 its element
    act: np.ndarray  # (6,) int64 active set
    G: np.ndarray  # (6, 6) Cholesky buffer
    cand: np.ndarray  # (nb, N_CAND) int64 per bead: nearby FEM wall triangles
    ncand: np.ndarray  # (nb,) int64 their count (-1: no list)
    cref: np.ndarray  # (nb, 3) the list's reference point
    cskin: np.ndarray  # (nb,) its validity radius
    g0: np.ndarray  # (nb,) gap at the bead's last query
    p0: np.ndarray  # (nb, 3) bead position at its last query
    cb: np.ndarray  # (N_ROWS, 7) exact spheroid contact rows (tracker.shape_projection)
    scand: np.ndarray  # (NS_CAND,) int64 the cell's list of nearby FEM wall triangles
    sn: np.ndarray  # (1,) int64 its count (-1: no list)
    sref: np.ndarray  # (5,) its reference point, validity radius and reach
    swake: np.ndarray  # (NS_CAND,) per listed triangle: its wake bound plus st[ST_ACC] then


@njit(cache=True)
def contact_workspace(nb):
    """A :class:`ContactWorkspace` for ``nb`` beads (the constraint buffers hold at least
    ``N_ROWS`` rows, for the spheroid's contacts)."""
    nr = max(nb, N_ROWS)
    st = np.zeros(16)
    st[ST_MIN] = -np.inf
    st[ST_Q + 3] = 1.0
    return ContactWorkspace(
        np.full(nb, -np.inf),
        st,
        np.empty(nb),
        np.empty((nb, 3)),
        np.empty((nr, 6)),
        np.empty(nr),
        np.empty(nr),
        np.empty((3, 3)),
        np.empty(6),
        np.empty((1, 3)),
        np.empty(1),
        np.empty((1, 3)),
        np.empty(1, np.int64),
        np.empty(1, np.bool_),
        np.empty(1, np.int64),
        np.empty(6, np.int64),
        np.empty((6, 6)),
        np.empty((nb, N_CAND), np.int64),
        np.full(nb, -1, np.int64),
        np.empty((nb, 3)),
        np.empty(nb),
        np.full(nb, -np.inf),
        # zeros, not empty: with g0 = -inf the net-motion test gives -inf - |x - p0|, which a
        # NaN left in uninitialised memory would turn into NaN, and a NaN bound is never
        # re-checked (the bead would pass through walls)
        np.zeros((nb, 3)),
        np.empty((N_ROWS, 7)),
        np.empty(NS_CAND, np.int64),
        np.full(1, -1, np.int64),
        np.zeros(5),
        np.full(NS_CAND, -np.inf),
    )


@njit(cache=True, inline="always")
def motion_bound(a, ao, aq, b, bo, bq, b_half):
    """Bound on any bead's motion between two poses: centre ``a[ao:ao+3]`` to
    ``b[bo:bo+3]``, unit quaternion ``a[aq:aq+4]`` to ``b[bq:bq+4]``:
    ``|dx| + 2 b_half sin(dphi / 2)``."""
    dx = np.sqrt((b[bo] - a[ao]) ** 2 + (b[bo + 1] - a[ao + 1]) ** 2 + (b[bo + 2] - a[ao + 2]) ** 2)
    dot = 0.0
    nq = 0.0
    for i in range(4):
        dot += a[aq + i] * b[bq + i]
        nq += b[bq + i] * b[bq + i]
    c2 = min(dot * dot / max(nq, 1e-300), 1.0)  # cos^2(dphi / 2)
    return dx + 2.0 * b_half * np.sqrt(1.0 - c2)


@njit(cache=True, inline="always")
def _track(model, y, st, b_half):
    """Add the motion bound of every bead since the last call to ``st[ST_ACC]``."""
    xo = x_at(model)
    qo = q_at(model)
    st[ST_ACC] += motion_bound(st, ST_X, ST_Q, y, xo, qo, b_half) * (1.0 + 1e-12) + 1e-300
    for i in range(3):
        st[ST_X + i] = y[xo + i]
    for i in range(4):
        st[ST_Q + i] = y[qo + i]


@njit(cache=True, inline="always")
def bead_gaps(model, y, beads, r_b, walls, ib, ws):
    """Gaps ``h_k - r_b`` (into ``ws.gaps``) and wall normals (``ws.nrm``) of the beads that
    are not provably clear (the others get a positive lower bound and no normal); the
    rotation must be in ``ws.R``. Returns ``(worst gap, its bead)``."""
    lbq, st, gaps, nrm, R = ws.lbq, ws.st, ws.gaps, ws.nrm, ws.R
    g0, p0 = ws.g0, ws.p0
    xo = x_at(model)
    nb = beads.shape[0]
    acc = st[ST_ACC]
    worst = np.inf
    wk = -1
    mn = np.inf
    for k in range(nb):
        if lbq[k] - acc > 0.0:  # provably clear: skip the query
            gaps[k] = lbq[k] - acc
        else:
            bx = y[xo] + R[0, 0] * beads[k, 0] + R[1, 0] * beads[k, 1] + R[2, 0] * beads[k, 2]
            by = y[xo + 1] + R[0, 1] * beads[k, 0] + R[1, 1] * beads[k, 1] + R[2, 1] * beads[k, 2]
            bz = y[xo + 2] + R[0, 2] * beads[k, 0] + R[1, 2] * beads[k, 1] + R[2, 2] * beads[k, 2]
            net = g0[k] - np.sqrt(
                (bx - p0[k, 0]) ** 2 + (by - p0[k, 1]) ** 2 + (bz - p0[k, 2]) ** 2
            )
            if net > 0.0:  # the bead's own net motion since its query: still clear
                gaps[k] = net
                lbq[k] = net + acc
                mn = min(mn, lbq[k])
                continue
            d, nrm[k, 0], nrm[k, 1], nrm[k, 2] = bead_wall(walls, ib, ws, k, bx, by, bz, r_b)
            gaps[k] = d - r_b
            lbq[k] = gaps[k] + acc
            g0[k] = gaps[k]
            p0[k, 0], p0[k, 1], p0[k, 2] = bx, by, bz
        mn = min(mn, lbq[k])
        if gaps[k] < worst:
            worst, wk = gaps[k], k
    st[ST_MIN] = mn
    return worst, wk


@njit(cache=True, inline="always")
def walls_clear(model, y, ws, b_half, beads, r_b, walls):
    """Account for the cell's motion since the last call; True if every bead is provably
    clear of the walls (then :func:`resolve_walls` has nothing to do).

    Beads whose accumulated bound has run out are re-checked here, without a call of the
    projection (which passes ~50 arrays, whose reference counting costs about 1 us): against
    their own net motion since their last query, then by the cheap exact tests (an analytic
    wall; a FEM bead's clearance voxel or neighbour list). Only if one of them may touch, or
    needs a full triangle search, is the projection called."""
    st = ws.st
    _track(model, y, st, b_half)
    acc = st[ST_ACC]
    if st[ST_MIN] - acc > 0.0:
        return True
    lbq, R, g0, p0 = ws.lbq, ws.R, ws.g0, ws.p0
    xo = x_at(model)
    qo = q_at(model)
    rotation4(y[qo], y[qo + 1], y[qo + 2], y[qo + 3], R)
    mn = np.inf
    for k in range(beads.shape[0]):
        if lbq[k] - acc <= 0.0:
            bx = y[xo] + R[0, 0] * beads[k, 0] + R[1, 0] * beads[k, 1] + R[2, 0] * beads[k, 2]
            by = y[xo + 1] + R[0, 1] * beads[k, 0] + R[1, 1] * beads[k, 1] + R[2, 1] * beads[k, 2]
            bz = y[xo + 2] + R[0, 2] * beads[k, 0] + R[1, 2] * beads[k, 1] + R[2, 2] * beads[k, 2]
            net = g0[k] - np.sqrt(
                (bx - p0[k, 0]) ** 2 + (by - p0[k, 1]) ** 2 + (bz - p0[k, 2]) ** 2
            )
            if net <= 0.0:  # cheap exact tests, else the projection must look
                d, valid = quick_gap(walls, ws, k, bx, by, bz, r_b)
                if not valid:
                    return False
                net = d - r_b
                if net <= 0.0:
                    return False
                g0[k] = net
                p0[k, 0], p0[k, 1], p0[k, 2] = bx, by, bz
            lbq[k] = net + acc
        mn = min(mn, lbq[k])
    st[ST_MIN] = mn
    return True


@njit(cache=True)
def resolve_walls(model, y, P, beads, r_b, tip_mask, walls, tol, b_half, cdrag, ib, ws):
    """Project the cell in ``y`` out of the walls; returns ``(mode, min_gap_before)``.

    ``beads`` (nb, 3) body-frame bead centres, ``tip_mask`` (nb,) 1 for tip beads,
    ``walls`` a wall record (:mod:`tracker.wall_protocol`), ``b_half`` the largest distance
    of a bead centre from the cell's centre, ``cdrag = pi a mu``, ``ws`` a
    :class:`ContactWorkspace`.

    All overlapping beads are treated at once: with ``B = J M^(1/2)`` (``J`` the rows
    ``[n_k, r_k x n_k]`` in body coordinates, ``M`` the diagonal body-frame mobility), contact
    impulses ``lam >= 0`` solve the linear complementarity problem ``w = (B B^T) lam + g >= 0``,
    ``lam . w = 0`` (:func:`_min_norm`; a bead that would need a pull is released, as a
    unilateral contact must be) and the generalised displacement is ``xi = M^(1/2) B^T lam``:
    every pushing contact closes to first order. Three passes, then a pure translation removes
    whatever is left.
    """
    st, gaps, nrm, B, gs, lam, R, sq = ws.st, ws.gaps, ws.nrm, ws.B, ws.gs, ws.lam, ws.R, ws.sq
    act, G = ws.act, ws.G
    xo = x_at(model)
    qo = q_at(model)
    if walls_clear(model, y, ws, b_half, beads, r_b, walls):  # all clear
        return NO_CONTACT, st[ST_MIN] - st[ST_ACC]
    nb = beads.shape[0]
    mode = NO_CONTACT
    first_gap = np.inf
    eta = st[ST_ETA : ST_ETA + 6]
    for it in range(4):
        rotation4(y[qo], y[qo + 1], y[qo + 2], y[qo + 3], R)
        worst, wk = bead_gaps(model, y, beads, r_b, walls, ib, ws)
        if it == 0:
            first_gap = worst
        if worst >= -tol:
            break
        if mode == NO_CONTACT:  # first overlap: the mobilities are needed from here on
            body_mobilities(P, cdrag, sq)
            for i in range(6):
                sq[i] = np.sqrt(sq[i])
        if mode != STANDING:
            mode = STANDING if tip_mask[wk] else LYING
        if it == 3:  # guarantee: a pure translation removes the remaining overlap
            for i in range(3):
                y[xo + i] -= worst * nrm[wk, i]
            _track(model, y, st, b_half)
            break
        m = 0
        for k in range(nb):
            if gaps[k] >= -tol:
                continue
            n0, n1, n2 = nrm[k, 0], nrm[k, 1], nrm[k, 2]
            # lever arm of the contact point (bead centre minus r_b n), global frame
            rc0 = R[0, 0] * beads[k, 0] + R[1, 0] * beads[k, 1] + R[2, 0] * beads[k, 2] - r_b * n0
            rc1 = R[0, 1] * beads[k, 0] + R[1, 1] * beads[k, 1] + R[2, 1] * beads[k, 2] - r_b * n1
            rc2 = R[0, 2] * beads[k, 0] + R[1, 2] * beads[k, 1] + R[2, 2] * beads[k, 2] - r_b * n2
            c0, c1, c2 = rc1 * n2 - rc2 * n1, rc2 * n0 - rc0 * n2, rc0 * n1 - rc1 * n0
            for i in range(3):  # body-frame n and r_c x n, scaled by sqrt(M)
                B[m, i] = sq[i] * (R[i, 0] * n0 + R[i, 1] * n1 + R[i, 2] * n2)
                B[m, 3 + i] = sq[3 + i] * (R[i, 0] * c0 + R[i, 1] * c1 + R[i, 2] * c2)
            gs[m] = gaps[k]
            m += 1
        _min_norm(B, gs, m, eta, act, G, lam, tol)
        # A jammed cell (overlaps that no small motion closes to first order, e.g. a tip
        # wedged in a slit) gives an ill-conditioned active set: no pass may move a bead by
        # more than max(2 r_b, 10 x the deepest overlap) (bound |dx| + b_half |dtheta|);
        # non-finite impulses move nothing.
        mt = np.sqrt((sq[0] * eta[0]) ** 2 + (sq[1] * eta[1]) ** 2 + (sq[2] * eta[2]) ** 2)
        mr = np.sqrt((sq[3] * eta[3]) ** 2 + (sq[4] * eta[4]) ** 2 + (sq[5] * eta[5]) ** 2)
        reach = mt + b_half * mr
        if not np.isfinite(reach):
            for i in range(6):
                eta[i] = 0.0
        elif reach > max(2.0 * r_b, -10.0 * worst):
            cap = max(2.0 * r_b, -10.0 * worst)
            for i in range(6):
                eta[i] *= cap / reach
        t0, t1, t2 = sq[0] * eta[0], sq[1] * eta[1], sq[2] * eta[2]
        y[xo] += R[0, 0] * t0 + R[1, 0] * t1 + R[2, 0] * t2
        y[xo + 1] += R[0, 1] * t0 + R[1, 1] * t1 + R[2, 1] * t2
        y[xo + 2] += R[0, 2] * t0 + R[1, 2] * t1 + R[2, 2] * t2
        for i in range(3):
            eta[i] = sq[3 + i] * eta[3 + i]
        exp_map(y, eta, qo)
        _track(model, y, st, b_half)
        if model == INERTIAL:  # eq. 18, 20: no velocity into the wall
            un = y[0] * nrm[wk, 0] + y[1] * nrm[wk, 1] + y[2] * nrm[wk, 2]
            if un < 0.0:
                for i in range(3):
                    y[i] -= un * nrm[wk, i]
    qn2 = np.sqrt(y[qo] ** 2 + y[qo + 1] ** 2 + y[qo + 2] ** 2 + y[qo + 3] ** 2)
    for i in range(4):
        y[qo + i] /= qn2
    return mode, first_gap
