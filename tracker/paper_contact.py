"""The paper's own wall correction, eq. 18-22, for the inertial model (``contact="paper"``).

After each accepted step the bead nearest the wall (centre at distance ``h_b`` from it, unit
normal ``n_w`` into the fluid) decides; if ``h_b < r_b`` (eq. 19):

- eq. 18: ``U_b = |u_p* . n_w|`` if the cell moves into the wall (``u_p* . n_w < 0``), else 0;
- eq. 20: the inward velocity is removed, ``u_p = u_p* + U_b n_w``;
- eq. 21: the cell is moved out by ``delta_b = 1.5 (r_b - h_b)`` along ``n_w``;
- eq. 22: the contact impulse ``m_p U_b n_w`` acting at the contact point ``r_c`` (bead
  centre minus ``r_b n_w``, from the cell's centre) changes the body angular velocity by
  ``I^-1 R (r_c x m_p U_b n_w)``.

Signs. The printed equations cannot all hold with one ``n_w``: with ``n_w`` pointing into the
wall, eq. 20 and 22 (minus signs) remove the inward motion but eq. 21 (plus) pushes the cell
into the wall; with ``n_w`` into the fluid, eq. 21 is right and eq. 20 doubles the inward
velocity. We take ``n_w`` into the fluid and the signs that remove the inward motion in all
three, which is what the text says the corrections are for.

Energy. Eq. 20 spends the impulse ``m_p U_b`` on stopping the centre's normal motion, and
eq. 22 applies the same impulse once more as a torque: the rotation it starts carries
``m_p (L . I^-1 L)`` times the normal kinetic energy removed (``L`` the body-frame
``r_c x n_w``), more than 1 for a tip contact (about 1.6 for a beta = 4 rod at 45 deg, 2.4 at
30 deg; ``tests/test_contacts.py::test_paper_rule_eq22_adds_rotational_energy``). A rigid
impulse that conserves momentum and does not add energy would use the effective mass
``1 / (1/m_p + L . I^-1 L)``; the rule is kept as printed, to compare with the paper.

One bead and one correction per step: unlike the default projection
(:mod:`tracker.wall_projection`) the rule does not guarantee that no bead overlaps a wall
after the step (a second contact, or a turn, can leave an overlap until later steps): it is
here to compare with the paper, not as the default.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .contacts import LYING, NO_CONTACT, STANDING
from .dynamics import I11, I22, INERTIAL, MP, rotation4
from .wall_projection import bead_gaps, walls_clear

DELTA_FACTOR = 1.5  # eq. 19


@njit(cache=True)
def paper_walls(y, P, beads, r_b, tip_mask, walls, b_half, ib, ws):
    """Apply eq. 18-22 to the inertial state ``y`` in place; returns ``(mode, min_gap)``.
    ``walls`` a wall record (:mod:`tracker.wall_protocol`), ``ws`` the contact workspace."""
    if walls_clear(INERTIAL, y, ws, b_half, beads, r_b, walls):
        return NO_CONTACT, np.inf
    R = ws.R
    rotation4(y[9], y[10], y[11], y[12], R)
    worst, wk = bead_gaps(INERTIAL, y, beads, r_b, walls, ib, ws)
    if worst >= 0.0:  # eq. 19: h_b >= r_b, no contact
        return NO_CONTACT, worst
    nrm = ws.nrm
    n0, n1, n2 = nrm[wk, 0], nrm[wk, 1], nrm[wk, 2]
    un = y[0] * n0 + y[1] * n1 + y[2] * n2
    ub = -un if un < 0.0 else 0.0  # eq. 18
    delta = DELTA_FACTOR * (-worst)  # eq. 19: 1.5 (r_b - h_b)
    # contact point from the centre, global frame (bead centre minus r_b n_w)
    rc = np.empty(3)
    for i in range(3):
        rc[i] = R[0, i] * beads[wk, 0] + R[1, i] * beads[wk, 1] + R[2, i] * beads[wk, 2]
    rc[0] -= r_b * n0
    rc[1] -= r_b * n1
    rc[2] -= r_b * n2
    j = P[MP] * ub  # impulse magnitude m_p U_b along n_w
    t0, t1, t2 = (
        (rc[1] * n2 - rc[2] * n1) * j,
        (rc[2] * n0 - rc[0] * n2) * j,
        (rc[0] * n1 - rc[1] * n0) * j,
    )
    inv_i = (1.0 / P[I11], 1.0 / P[I22], 1.0 / P[I11])
    for i in range(3):  # eq. 22: body-frame angular velocity change
        y[6 + i] += inv_i[i] * (R[i, 0] * t0 + R[i, 1] * t1 + R[i, 2] * t2)
    y[0] += ub * n0  # eq. 20
    y[1] += ub * n1
    y[2] += ub * n2
    y[3] += delta * n0  # eq. 21
    y[4] += delta * n1
    y[5] += delta * n2
    return (STANDING if tip_mask[wk] else LYING), worst
