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

import numpy as np
from numba import njit

from flowfem.clearance import clearance_bound
from flowfem.locate import locate_range
from flowfem.walls import triangle_dist2, wall_candidates, wall_kernel

from .contacts import LYING, NO_CONTACT, STANDING, body_mobilities
from .dynamics import INERTIAL, rotation4
from .steppers import exp_map
from .walls import wall_point

# layout of the pose array of a contact workspace
ST_ACC, ST_X, ST_Q, ST_MIN, ST_ETA = 0, 1, 4, 8, 9
N_CAND = 160  # capacity of a bead's list of nearby FEM wall triangles


@njit(cache=True)
def contact_workspace(nb):
    """Scratch of one cell's wall projection. ``lbq``: per bead, the gap lower bound plus the
    accumulated motion bound at its query (``-inf``: query); ``st``: [accumulated motion
    bound, last position (3), last quaternion (4), min(lbq), displacement buffer (6)]; then
    per-bead gaps, normals, constraint rows, impulses; the rotation; FEM query buffers;
    active-set buffers; per bead a list of nearby FEM wall triangles (indices, count or -1,
    reference point, validity radius)."""
    st = np.zeros(15)
    st[ST_MIN] = -np.inf
    st[ST_Q + 3] = 1.0
    return (
        np.full(nb, -np.inf),
        st,
        np.empty(nb),
        np.empty((nb, 3)),
        np.empty((nb, 6)),
        np.empty(nb),
        np.empty(nb),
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
    )


@njit(cache=True)
def fem_wall_point(wfem, loc, ib, x, y, z, reach, pts, d, n, tri, face, e):
    """Signed distance to the nearest FEM wall triangle and the normal into the fluid.

    The sign comes from the closest point's face normal when it lies inside a triangle, else
    from locating the point in the mesh (walking from the cell's last element, ``ib[0]``). A
    point outside the mesh but farther than ``reach`` from every wall has left through a port
    (inlet/outlet), not into a wall: it counts as clear of the walls. ``pts .. e``: buffers."""
    tp, tn, glo, ginvh, gdims, bstart, belems, stamp, counter = wfem[:9]
    pts[0, 0], pts[0, 1], pts[0, 2] = x, y, z
    wall_kernel(pts, tp, tn, glo, ginvh, gdims, bstart, belems, stamp, counter, d, n, tri, face)
    if face[0]:
        t = tri[0]
        dd = (
            (x - tp[t, 0, 0]) * tn[t, 0]
            + (y - tp[t, 0, 1]) * tn[t, 1]
            + (z - tp[t, 0, 2]) * tn[t, 2]
        )
        return dd, n[0, 0], n[0, 1], n[0, 2]
    code = locate_range(pts, ib[0:1], True, 0, 1, loc, e, ib[1:4])
    if (code == 0 and e[0] >= 0) or d[0] > reach:
        return d[0], n[0, 0], n[0, 1], n[0, 2]
    return -d[0], -n[0, 0], -n[0, 1], -n[0, 2]


@njit(cache=True, inline="always")
def _list_point(wfem, ws, k, x, y, z):
    """Distance and normal from bead ``k``'s neighbour list, with ``valid`` False when the
    list does not apply (see :func:`fem_bead_point`)."""
    cand, ncand, cref, cskin = ws[17:21]
    tp, tn = wfem[0], wfem[1]
    nc = ncand[k]
    if (
        nc > 0
        and (x - cref[k, 0]) ** 2 + (y - cref[k, 1]) ** 2 + (z - cref[k, 2]) ** 2 < cskin[k] ** 2
    ):
        best = np.inf
        bt = -1
        bface = False
        bqx = bqy = bqz = 0.0
        for j in range(nc):
            t = cand[k, j]
            d2, qx, qy, qz, face = triangle_dist2(x, y, z, tp, tn, t)
            if d2 < best:
                best, bt, bface = d2, t, face
                bqx, bqy, bqz = qx, qy, qz
        d = np.sqrt(best)
        if bface or d == 0.0:
            return d, tn[bt, 0], tn[bt, 1], tn[bt, 2], True
        return d, (x - bqx) / d, (y - bqy) / d, (z - bqz) / d, True
    return 0.0, 0.0, 0.0, 0.0, False


@njit(cache=True, inline="always")
def fem_bead_point(wfem, loc, ib, k, x, y, z, r_b, ws):
    """:func:`fem_wall_point` for bead ``k``, exact, through a neighbour list where valid.

    ``wfem`` = the field's ``wall_kernel_args + wall_clearance_args``. A bead that the
    clearance voxels already prove clear gets that lower bound (and no normal) instead.

    A full search at ``p0`` that finds the bead in the fluid at distance ``d0 < 2 r_b`` lists
    the triangles within ``d0 + 2 s`` (``s = min(r_b, d0) / 2``). While the bead stays within
    ``s`` of ``p0`` its nearest triangle is in that list (the old nearest is within
    ``d0 + s``, every unlisted one farther than ``d0 + s``) and it is still in the fluid
    (distance ``>= d0 - s > 0``), so the few listed triangles give the exact answer."""
    qp, qd, qn, qt, qf, qe = ws[9:15]
    cand, ncand, cref, cskin = ws[17:21]
    lbv = clearance_bound(wfem[9], wfem[10], wfem[11], x, y, z)
    if lbv > r_b:  # the voxel bound alone shows the bead clear (no normal needed)
        return lbv, 0.0, 0.0, 0.0
    d, n0, n1, n2, valid = _list_point(wfem, ws, k, x, y, z)
    if valid:
        return d, n0, n1, n2
    d, n0, n1, n2 = fem_wall_point(wfem, loc, ib, x, y, z, r_b, qp, qd, qn, qt, qf, qe)
    ncand[k] = -1
    if 0.0 < d < 4.0 * r_b:  # near contact: worth a list
        s = 0.5 * min(r_b, d)
        m = wall_candidates(x, y, z, d + 2.0 * s, *wfem[:9], cand[k])
        ncand[k] = m
        cref[k, 0], cref[k, 1], cref[k, 2] = x, y, z
        cskin[k] = s
    return d, n0, n1, n2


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
    xo = 3 if model == INERTIAL else 0
    qo = 9 if model == INERTIAL else 3
    st[ST_ACC] += motion_bound(st, ST_X, ST_Q, y, xo, qo, b_half) * (1.0 + 1e-12) + 1e-300
    for i in range(3):
        st[ST_X + i] = y[xo + i]
    for i in range(4):
        st[ST_Q + i] = y[qo + i]


@njit(cache=True, inline="always")
def bead_gaps(model, y, beads, r_b, wkinds, wparams, wfem, loc, ib, ws):
    """Gaps ``h_k - r_b`` (into ``ws[2]``) and wall normals (``ws[3]``) of the beads that are
    not provably clear (the others get a positive lower bound and no normal); the rotation
    must be in ``ws[7]``. Returns ``(worst gap, its bead)``."""
    lbq, st, gaps, nrm, R = ws[0], ws[1], ws[2], ws[3], ws[7]
    g0, p0 = ws[21], ws[22]
    xo = 3 if model == INERTIAL else 0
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
            if wfem is None:
                d, nrm[k, 0], nrm[k, 1], nrm[k, 2], _ = wall_point(wkinds, wparams, bx, by, bz)
            else:
                d, nrm[k, 0], nrm[k, 1], nrm[k, 2] = fem_bead_point(
                    wfem, loc, ib, k, bx, by, bz, r_b, ws
                )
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
def walls_clear(model, y, ws, b_half, beads, r_b, wkinds, wparams, wfem):
    """Account for the cell's motion since the last call; True if every bead is provably
    clear of the walls (then :func:`resolve_walls` has nothing to do).

    Beads whose accumulated bound has run out are re-checked here, without a call of the
    projection (which passes ~50 arrays, whose reference counting costs about 1 us): against
    their own net motion since their last query, then by the cheap exact tests (an analytic
    wall; a FEM bead's clearance voxel or neighbour list). Only if one of them may touch, or
    needs a full triangle search, is the projection called."""
    st = ws[1]
    _track(model, y, st, b_half)
    acc = st[ST_ACC]
    if st[ST_MIN] - acc > 0.0:
        return True
    lbq, R, g0, p0 = ws[0], ws[7], ws[21], ws[22]
    xo = 3 if model == INERTIAL else 0
    qo = 9 if model == INERTIAL else 3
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
                if wfem is None:
                    d, _, _, _, _ = wall_point(wkinds, wparams, bx, by, bz)
                else:
                    d = clearance_bound(wfem[9], wfem[10], wfem[11], bx, by, bz)
                    if d <= r_b:
                        d, _, _, _, valid = _list_point(wfem, ws, k, bx, by, bz)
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
def resolve_walls(
    model, y, P, beads, r_b, tip_mask, wkinds, wparams, tol, b_half, cdrag, wfem, loc, ib, ws
):
    """Project the cell in ``y`` out of the walls; returns ``(mode, min_gap_before)``.

    ``beads`` (nb, 3) body-frame bead centres, ``tip_mask`` (nb,) 1 for tip beads,
    ``wkinds``/``wparams`` the walls (see :mod:`tracker.walls`), ``wfem`` the FEM wall arrays
    (or None), ``b_half`` the largest distance of a bead centre from the cell's centre,
    ``cdrag = pi a mu``, ``ws`` :func:`contact_workspace`.

    All overlapping beads are treated at once: with ``B = J M^(1/2)`` (``J`` the rows
    ``[n_k, r_k x n_k]`` in body coordinates, ``M`` the diagonal body-frame mobility), contact
    impulses ``lam >= 0`` solve the linear complementarity problem ``w = (B B^T) lam + g >= 0``,
    ``lam . w = 0`` (:func:`_min_norm`; a bead that would need a pull is released, as a
    unilateral contact must be) and the generalised displacement is ``xi = M^(1/2) B^T lam``:
    every pushing contact closes to first order. Three passes, then a pure translation removes
    whatever is left.
    """
    lbq, st, gaps, nrm, B, gs, lam, R, sq, qp, qd, qn, qt, qf, qe, act, G = ws[:17]
    xo = 3 if model == INERTIAL else 0
    qo = 9 if model == INERTIAL else 3
    if walls_clear(model, y, ws, b_half, beads, r_b, wkinds, wparams, wfem):  # all clear
        return NO_CONTACT, st[ST_MIN] - st[ST_ACC]
    nb = beads.shape[0]
    mode = NO_CONTACT
    first_gap = np.inf
    eta = st[ST_ETA : ST_ETA + 6]
    for it in range(4):
        rotation4(y[qo], y[qo + 1], y[qo + 2], y[qo + 3], R)
        worst, wk = bead_gaps(model, y, beads, r_b, wkinds, wparams, wfem, loc, ib, ws)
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


@njit(cache=True)
def _min_norm(B, g, m, eta, act, G, lam, tol):
    """Least generalised displacement closing every overlap to first order: ``eta`` minimises
    ``|eta|^2`` subject to ``B_r . eta >= -g_r`` (rows ``0..m-1``), ``eta = B_A^T lam`` with
    ``lam >= 0`` on an active set ``A`` (KKT conditions of the projection).

    Dual active set: the most violated row joins ``A``; ``(B_A B_A^T) lam = -g_A`` is solved
    (Cholesky, at most 6 rows: ``eta`` has 6 components); a row that would need a pull
    (``lam < 0``) leaves. Rows satisfied within ``tol / 10`` count as satisfied."""
    na = 0
    for i in range(6):
        eta[i] = 0.0
    for _ in range(2 * m + 6):
        j = -1
        vmax = 0.1 * tol
        for r in range(m):
            v = -g[r]
            for i in range(6):
                v -= B[r, i] * eta[i]
            if v > vmax:
                vmax, j = v, r
        if j < 0 or na == 6:
            return
        for i in range(na):
            if act[i] == j:  # round-off: no progress possible
                return
        act[na] = j
        na += 1
        while True:
            _solve_active(B, g, act, na, G, lam)
            jm = 0
            for i in range(1, na):
                if lam[i] < lam[jm]:
                    jm = i
            if lam[jm] >= 0.0 or na == 1:
                break
            for i in range(jm, na - 1):
                act[i] = act[i + 1]
            na -= 1
        for i in range(6):
            eta[i] = 0.0
            for r in range(na):
                eta[i] += max(lam[r], 0.0) * B[act[r], i]


@njit(cache=True, inline="always")
def _solve_active(B, g, act, na, G, lam):
    """``(B_A B_A^T + eps I) lam = -g_A`` by Cholesky in the (6, 6) buffer ``G``."""
    tr = 0.0
    for r in range(na):
        for c in range(r + 1):
            v = 0.0
            for i in range(6):
                v += B[act[r], i] * B[act[c], i]
            G[r, c] = v
        tr += G[r, r]
    eps = 1e-12 * tr + 1e-300
    for r in range(na):  # in-place Cholesky, lower triangle
        for c in range(r + 1):
            v = G[r, c] + (eps if r == c else 0.0)
            for i in range(c):
                v -= G[r, i] * G[c, i]
            G[r, c] = np.sqrt(max(v, eps)) if r == c else v / G[c, c]
    for r in range(na):
        v = -g[act[r]]
        for i in range(r):
            v -= G[r, i] * lam[i]
        lam[r] = v / G[r, r]
    for r in range(na - 1, -1, -1):
        v = lam[r]
        for i in range(r + 1, na):
            v -= G[i, r] * lam[i]
        lam[r] = v / G[r, r]
