"""Non-penetration of cells and walls: a mobility-weighted projection on the bead model.

After every accepted step the driver calls :func:`resolve_walls`. A bead ``k`` of radius
``r_b`` whose centre is at signed wall distance ``h_k`` overlaps the wall by
``g_k = h_k - r_b < 0``. The deepest overlap is removed by the displacement a contact force
along the wall's inward normal ``n`` would cause in Stokes flow,

    dx = lam M_t n,      dtheta = lam M_r (r_c x n),
    lam = -g / (n . M_t n + (r_c x n) . M_r (r_c x n)),

with the translational and rotational mobilities ``M_t = R^T diag(1/(pi a mu K_ii)) R`` and
``M_r = R^T diag(1/C_i) R`` of the spheroid and ``r_c`` the contact point relative to the
centre; the first-order gap change is then exactly ``-g``. Repeated on the deepest bead until
no bead overlaps by more than ``tol`` (a final pure translation guarantees it). A tip pushed
into a wall therefore tilts (the lever arm gives a torque), a cell lying on a wall slides:
the overdamped counterpart of the paper's eq. 18-22, which it replaces for both models. For
the inertial model the inward normal velocity is also removed (eq. 18, 20).

Contact modes (Fig. 2): a contact at a bead of the outermost rings (nearest a pole) is
``standing``, any other is ``lying``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .dynamics import BETA, INERTIAL, K11, K22, MU, P1, P2, rotation4
from .steppers import exp_map
from .walls import N_PARAMS as N_WALL_PARAMS
from .walls import wall_point

NO_CONTACT, LYING, STANDING = 0, 1, 2


def contact_data(shape, walls, P, tol):
    """The ``con`` tuple of :func:`tracker.kernels.integrate_cell` (empty walls: off)."""
    from .beads import BeadModel

    if walls is None:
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
        ]
    )
    return (
        beads,
        cp,
        tips,
        np.ascontiguousarray(kinds, dtype=np.int64),
        np.ascontiguousarray(params, dtype=np.float64),
    )


@njit(cache=True)
def resolve_walls(model, y, P, beads, r_b, tip_mask, wkinds, wparams, tol, b_half, cdrag):
    """Project the cell in ``y`` out of the walls; returns ``(mode, min_gap_before)``.

    ``beads`` (nb, 3) body-frame bead centres, ``tip_mask`` (nb,) 1 for tip beads,
    ``wkinds``/``wparams`` the walls (see :mod:`tracker.walls`), ``b_half`` the largest
    distance of a bead centre from the cell's centre, ``cdrag = pi a mu``.
    """
    xo = 3 if model == INERTIAL else 0
    qo = 9 if model == INERTIAL else 3
    d0, _, _, _, _ = wall_point(wkinds, wparams, y[xo], y[xo + 1], y[xo + 2])
    if d0 - b_half - r_b > tol:
        return NO_CONTACT, d0 - b_half - r_b
    R = np.empty((3, 3))
    mode = NO_CONTACT
    first_gap = np.inf
    nb = beads.shape[0]
    mt = np.array([1.0 / (cdrag * P[K11]), 1.0 / (cdrag * P[K22]), 1.0 / (cdrag * P[K11])])
    b2 = P[BETA] * P[BETA]
    mr = np.array([1.0 / ((b2 + 1.0) * P[P1]), 1.0 / P[P2], 1.0 / ((b2 + 1.0) * P[P1])])
    for it in range(12):
        rotation4(y[qo], y[qo + 1], y[qo + 2], y[qo + 3], R)
        worst = np.inf
        wk = -1
        wn0 = wn1 = wn2 = 0.0
        for k in range(nb):
            bx = y[xo] + R[0, 0] * beads[k, 0] + R[1, 0] * beads[k, 1] + R[2, 0] * beads[k, 2]
            by = y[xo + 1] + R[0, 1] * beads[k, 0] + R[1, 1] * beads[k, 1] + R[2, 1] * beads[k, 2]
            bz = y[xo + 2] + R[0, 2] * beads[k, 0] + R[1, 2] * beads[k, 1] + R[2, 2] * beads[k, 2]
            d, n0, n1, n2, _ = wall_point(wkinds, wparams, bx, by, bz)
            g = d - r_b
            if g < worst:
                worst, wk, wn0, wn1, wn2 = g, k, n0, n1, n2
        if it == 0:
            first_gap = worst
        if worst >= -tol:
            break
        if mode != STANDING:
            mode = STANDING if tip_mask[wk] else LYING
        # lever arm of the contact point (bead centre minus r_b n), global frame
        rc0 = R[0, 0] * beads[wk, 0] + R[1, 0] * beads[wk, 1] + R[2, 0] * beads[wk, 2] - r_b * wn0
        rc1 = R[0, 1] * beads[wk, 0] + R[1, 1] * beads[wk, 1] + R[2, 1] * beads[wk, 2] - r_b * wn1
        rc2 = R[0, 2] * beads[wk, 0] + R[1, 2] * beads[wk, 1] + R[2, 2] * beads[wk, 2] - r_b * wn2
        c0 = rc1 * wn2 - rc2 * wn1
        c1 = rc2 * wn0 - rc0 * wn2
        c2 = rc0 * wn1 - rc1 * wn0
        # body-frame components of n and of r_c x n
        nb0 = R[0, 0] * wn0 + R[0, 1] * wn1 + R[0, 2] * wn2
        nb1 = R[1, 0] * wn0 + R[1, 1] * wn1 + R[1, 2] * wn2
        nb2 = R[2, 0] * wn0 + R[2, 1] * wn1 + R[2, 2] * wn2
        cb0 = R[0, 0] * c0 + R[0, 1] * c1 + R[0, 2] * c2
        cb1 = R[1, 0] * c0 + R[1, 1] * c1 + R[1, 2] * c2
        cb2 = R[2, 0] * c0 + R[2, 1] * c1 + R[2, 2] * c2
        last = it == 11
        denom = mt[0] * nb0 * nb0 + mt[1] * nb1 * nb1 + mt[2] * nb2 * nb2
        if not last:
            denom += mr[0] * cb0 * cb0 + mr[1] * cb1 * cb1 + mr[2] * cb2 * cb2
        lam = -worst / denom
        if last:  # guarantee: a pure translation removes the remaining overlap
            y[xo] += -worst * wn0
            y[xo + 1] += -worst * wn1
            y[xo + 2] += -worst * wn2
            break
        t0, t1, t2 = lam * mt[0] * nb0, lam * mt[1] * nb1, lam * mt[2] * nb2
        y[xo] += R[0, 0] * t0 + R[1, 0] * t1 + R[2, 0] * t2
        y[xo + 1] += R[0, 1] * t0 + R[1, 1] * t1 + R[2, 1] * t2
        y[xo + 2] += R[0, 2] * t0 + R[1, 2] * t1 + R[2, 2] * t2
        th = np.array([lam * mr[0] * cb0, lam * mr[1] * cb1, lam * mr[2] * cb2])
        exp_map(y, th, qo)
        if model == INERTIAL:  # eq. 18, 20: no velocity into the wall
            un = y[0] * wn0 + y[1] * wn1 + y[2] * wn2
            if un < 0.0:
                y[0] -= un * wn0
                y[1] -= un * wn1
                y[2] -= un * wn2
    qn = np.sqrt(y[qo] ** 2 + y[qo + 1] ** 2 + y[qo + 2] ** 2 + y[qo + 3] ** 2)
    for i in range(4):
        y[qo + i] /= qn
    return mode, first_gap
