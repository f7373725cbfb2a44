"""Non-penetration of cells and walls: a mobility-weighted projection on the bead model.

After every accepted step the driver calls :func:`resolve_walls`. A bead ``k`` of radius
``r_b`` whose centre is at signed wall distance ``h_k`` overlaps the wall by
``g_k = h_k - r_b < 0``. Overlaps are removed by the displacement contact forces along the
walls' inward normals ``n_k`` would cause in Stokes flow: a translation ``dx = M_t F`` and a
rotation ``dtheta = M_r T`` with the spheroid's mobilities ``M_t = R^T diag(1/(pi a mu K_ii))
R`` and ``M_r = R^T diag(1/C_i) R``, sized so that every overlap closes to first order with
the least mobility-weighted motion (see :func:`resolve_walls`); repeated until no bead
overlaps by more than ``tol`` (a final pure translation guarantees it). A tip pushed
into a wall therefore tilts (the lever arm gives a torque), a cell lying on a wall slides:
the overdamped counterpart of the paper's eq. 18-22, which it replaces for both models. For
the inertial model the inward normal velocity is also removed (eq. 18, 20).

Contact modes (Fig. 2): a contact at a bead of the outermost rings (nearest a pole) is
``standing``, any other is ``lying``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from flowfem.locate import locate_range
from flowfem.walls import wall_kernel

from .beads import K_P, spring_contact
from .dynamics import BETA, INERTIAL, K11, K22, MU, P1, P2, rotation4
from .steppers import exp_map
from .walls import N_PARAMS as N_WALL_PARAMS
from .walls import wall_point

NO_CONTACT, LYING, STANDING = 0, 1, 2


@dataclass(frozen=True)
class Deposition:
    """Rule that turns a moving cell into a deposited (trapped) one: in contact (with a wall
    or a deposited cell) and slower than ``speed`` (m/s) for ``duration`` (s) without a break.

    A deposited cell stops with status ``deposited``; from then on its 32 beads push later
    cells through the eq. 7 springs of ``stiffness`` k_p (cells are run in order, so cell i
    meets the cells deposited before it, from their deposition times on).
    """

    speed: float = 1e-6
    duration: float = 1e-3
    stiffness: float = K_P

    def __post_init__(self):
        from flowfem.errors import check_positive

        check_positive("Deposition speed", self.speed, unit="m/s")
        check_positive("Deposition duration", self.duration, unit="s")
        check_positive("Deposition stiffness", self.stiffness, unit="N/m")


def contact_data(shape, walls, P, tol, deposition=None):
    """The ``con`` tuple of :func:`tracker.kernels.integrate_cell` (empty walls: off)."""
    from .beads import BeadModel

    if walls is None or walls == "field":
        kinds, params = np.zeros(0, np.int64), np.zeros((0, N_WALL_PARAMS))
    else:
        if not hasattr(walls, "kernel"):
            from flowfem.errors import ParameterError

            raise ParameterError("walls", type(walls).__name__, "a tracker.walls wall set")
        kinds, params = walls.kernel()
    bm = BeadModel(shape)
    beads = bm.body_positions()
    nr, pr = bm.n_rings, bm.per_ring
    ring = np.repeat(np.arange(nr), pr)
    tips = ((ring == 0) | (ring == nr - 1)).astype(np.float64)
    cp = np.array(
        [
            bm.bead_radius,
            tol * shape.a,
            float(np.linalg.norm(beads, axis=1).max()),
            np.pi * shape.a * P[MU],
            0.0 if deposition is None else deposition.speed,
            0.0 if deposition is None else deposition.duration,
            K_P if deposition is None else deposition.stiffness,
        ]
    )
    return (
        beads,
        cp,
        tips,
        np.ascontiguousarray(kinds, dtype=np.int64),
        np.ascontiguousarray(params, dtype=np.float64),
    )


@njit(cache=True, inline="always")
def body_mobilities(P, cdrag, out):
    """Body-frame mobilities into ``out`` (6,): translation ``1/(pi a mu K_ii)`` along x1, x2,
    x3, then rotation ``1/C_i`` (``C_perp = (beta^2 + 1) P1``, ``C_par = P2``, eq. 12)."""
    b2 = P[BETA] * P[BETA]
    out[0] = out[2] = 1.0 / (cdrag * P[K11])
    out[1] = 1.0 / (cdrag * P[K22])
    out[3] = out[5] = 1.0 / ((b2 + 1.0) * P[P1])
    out[4] = 1.0 / P[P2]


@njit(cache=True)
def fem_wall_point(wfem, loc, ib, x, y, z, reach):
    """Signed distance to the nearest FEM wall triangle and the normal into the fluid.

    The sign comes from the closest point's face normal when it lies inside a triangle, else
    from locating the point in the mesh (walking from the cell's last element, ``ib[0]``). A
    point outside the mesh but farther than ``reach`` from every wall has left through a port
    (inlet/outlet), not into a wall: it counts as clear of the walls."""
    tp, tn, glo, ginvh, gdims, bstart, belems, stamp, counter = wfem
    pts = np.empty((1, 3))
    pts[0, 0], pts[0, 1], pts[0, 2] = x, y, z
    d = np.empty(1)
    n = np.empty((1, 3))
    tri = np.empty(1, np.int64)
    face = np.empty(1, np.bool_)
    wall_kernel(pts, tp, tn, glo, ginvh, gdims, bstart, belems, stamp, counter, d, n, tri, face)
    if face[0]:
        t = tri[0]
        dd = (
            (x - tp[t, 0, 0]) * tn[t, 0]
            + (y - tp[t, 0, 1]) * tn[t, 1]
            + (z - tp[t, 0, 2]) * tn[t, 2]
        )
        return dd, n[0, 0], n[0, 1], n[0, 2], t
    e = np.empty(1, np.int64)
    code = locate_range(pts, ib[0:1], True, 0, 1, loc, e, ib[1:4])
    if (code == 0 and e[0] >= 0) or d[0] > reach:
        return d[0], n[0, 0], n[0, 1], n[0, 2], tri[0]
    return -d[0], -n[0, 0], -n[0, 1], -n[0, 2], tri[0]


@njit(cache=True, inline="always")
def any_wall_point(wkinds, wparams, wfem, loc, ib, x, y, z, reach):
    """Analytic walls (``wfem`` None: the FEM branch is pruned at compile time) or FEM walls."""
    if wfem is None:
        return wall_point(wkinds, wparams, x, y, z)
    return fem_wall_point(wfem, loc, ib, x, y, z, reach)


@njit(cache=True)
def resolve_walls(
    model, y, P, beads, r_b, tip_mask, wkinds, wparams, tol, b_half, cdrag, wfem, loc, ib
):
    """Project the cell in ``y`` out of the walls; returns ``(mode, min_gap_before)``.

    ``beads`` (nb, 3) body-frame bead centres, ``tip_mask`` (nb,) 1 for tip beads,
    ``wkinds``/``wparams`` the walls (see :mod:`tracker.walls`), ``b_half`` the largest
    distance of a bead centre from the cell's centre, ``cdrag = pi a mu``.

    All overlapping beads are treated at once: with ``B = J M^(1/2)`` (``J`` the rows
    ``[n_k, r_k x n_k]`` in body coordinates, ``M`` the diagonal body-frame mobility), contact
    impulses ``lam >= 0`` solve ``(B B^T) lam = -g`` on an active set (beads that would need a
    pull are released) and the generalised displacement is ``xi = M^(1/2) B^T lam``: every
    pushing contact closes to first order, with the motion contact forces would cause. Three
    passes, then a pure translation removes whatever is left.
    """
    xo = 3 if model == INERTIAL else 0
    qo = 9 if model == INERTIAL else 3
    d0, _, _, _, _ = any_wall_point(
        wkinds, wparams, wfem, loc, ib, y[xo], y[xo + 1], y[xo + 2], b_half + r_b
    )
    if d0 - b_half - r_b > tol:
        return NO_CONTACT, d0 - b_half - r_b
    nb = beads.shape[0]
    R = np.empty((3, 3))
    gaps = np.empty(nb)
    nrm = np.empty((nb, 3))
    sq = np.empty(6)  # square roots of the body-frame mobilities
    body_mobilities(P, cdrag, sq)
    for i in range(6):
        sq[i] = np.sqrt(sq[i])
    mode = NO_CONTACT
    first_gap = np.inf
    B = np.empty((nb, 6))
    gs = np.empty(nb)
    th = np.empty(3)
    for it in range(4):
        rotation4(y[qo], y[qo + 1], y[qo + 2], y[qo + 3], R)
        worst = np.inf
        wk = -1
        for k in range(nb):
            bx = y[xo] + R[0, 0] * beads[k, 0] + R[1, 0] * beads[k, 1] + R[2, 0] * beads[k, 2]
            by = y[xo + 1] + R[0, 1] * beads[k, 0] + R[1, 1] * beads[k, 1] + R[2, 1] * beads[k, 2]
            bz = y[xo + 2] + R[0, 2] * beads[k, 0] + R[1, 2] * beads[k, 1] + R[2, 2] * beads[k, 2]
            d, nrm[k, 0], nrm[k, 1], nrm[k, 2], _ = any_wall_point(
                wkinds, wparams, wfem, loc, ib, bx, by, bz, r_b
            )
            gaps[k] = d - r_b
            if gaps[k] < worst:
                worst, wk = gaps[k], k
        if it == 0:
            first_gap = worst
        if worst >= -tol:
            break
        if mode != STANDING:
            mode = STANDING if tip_mask[wk] else LYING
        if it == 3:  # guarantee: a pure translation removes the remaining overlap
            for i in range(3):
                y[xo + i] -= worst * nrm[wk, i]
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
        # contact impulses lam >= 0 (active set): (B B^T) lam = -g on the active beads; a bead
        # that would need a pull (lam < 0) is released, as a unilateral contact must be
        active = np.ones(m, np.bool_)
        eta = np.zeros(6)
        for _ in range(m):
            idx = np.flatnonzero(active)
            Ba = B[idx]
            G = Ba @ Ba.T
            G += (1e-10 * np.trace(G) + 1e-300) * np.eye(idx.shape[0])
            lam = np.linalg.solve(G, -gs[idx])
            j = np.argmin(lam)
            if lam[j] >= 0.0 or idx.shape[0] == 1:
                eta = Ba.T @ np.maximum(lam, 0.0)
                break
            active[idx[j]] = False
        t0, t1, t2 = sq[0] * eta[0], sq[1] * eta[1], sq[2] * eta[2]
        y[xo] += R[0, 0] * t0 + R[1, 0] * t1 + R[2, 0] * t2
        y[xo + 1] += R[0, 1] * t0 + R[1, 1] * t1 + R[2, 1] * t2
        y[xo + 2] += R[0, 2] * t0 + R[1, 2] * t1 + R[2, 2] * t2
        th[0], th[1], th[2] = sq[3] * eta[3], sq[4] * eta[4], sq[5] * eta[5]
        exp_map(y, th, qo)
        if model == INERTIAL:  # eq. 18, 20: no velocity into the wall
            un = y[0] * nrm[wk, 0] + y[1] * nrm[wk, 1] + y[2] * nrm[wk, 2]
            if un < 0.0:
                for i in range(3):
                    y[i] -= un * nrm[wk, i]
    qn = np.sqrt(y[qo] ** 2 + y[qo + 1] ** 2 + y[qo + 2] ** 2 + y[qo + 3] ** 2)
    for i in range(4):
        y[qo + i] /= qn
    return mode, first_gap


@njit(cache=True)
def bead_world(model, y, beads, out):
    """Bead centres of the cell in ``y`` in the global frame, into ``out`` (nb, 3)."""
    xo = 3 if model == INERTIAL else 0
    qo = 9 if model == INERTIAL else 3
    R = np.empty((3, 3))
    rotation4(y[qo], y[qo + 1], y[qo + 2], y[qo + 3], R)
    for k in range(beads.shape[0]):
        for i in range(3):
            out[k, i] = (
                y[xo + i] + R[0, i] * beads[k, 0] + R[1, i] * beads[k, 1] + R[2, i] * beads[k, 2]
            )


@njit(cache=True)
def push_by_deposited(model, y, P, beads, r_b, k_p, obs, obs_t, n_obs, t, h, cdrag):
    """Eq. 7 springs from the beads of cells deposited before ``t``, applied over the step
    ``h`` as the overdamped displacement ``h M_t F``, rotation ``h M_r T``. Returns the
    number of overlapping bead pairs."""
    if n_obs == 0:
        return 0
    xo = 3 if model == INERTIAL else 0
    qo = 9 if model == INERTIAL else 3
    xa = np.empty((beads.shape[0], 3))
    bead_world(model, y, beads, xa)
    F = np.zeros(3)
    T = np.zeros(3)
    pairs = 0
    for o in range(n_obs):
        if obs_t[o] > t:
            continue
        f, tq, npair, _ = spring_contact(xa, r_b, obs[o], r_b, k_p, y[xo : xo + 3])
        F += f
        T += tq
        pairs += npair
    if pairs == 0:
        return 0
    R = np.empty((3, 3))
    rotation4(y[qo], y[qo + 1], y[qo + 2], y[qo + 3], R)
    mob = np.empty(6)
    body_mobilities(P, cdrag, mob)
    th = np.empty(3)
    for i in range(3):
        fb = R[i, 0] * F[0] + R[i, 1] * F[1] + R[i, 2] * F[2]
        tb = R[i, 0] * T[0] + R[i, 1] * T[1] + R[i, 2] * T[2]
        th[i] = h * mob[3 + i] * tb
        for j in range(3):
            y[xo + j] += h * mob[i] * fb * R[i, j]
    exp_map(y, th, qo)
    return pairs
