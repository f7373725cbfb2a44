"""Deposition and contacts with deposited cells (eq. 7), and the shared contact helpers.

Wall contacts (the projection, contact modes) are in :mod:`tracker.wall_projection`.
Contact modes (Fig. 2): a contact at a bead of the outermost rings (nearest a pole) is
``standing``, any other is ``lying``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from .beads import K_P, spring_contact
from .dynamics import BETA, K11, K22, MU, P1, P2, rotation4
from .state import q_at, x_at
from .steppers import exp_map
from .walls import no_walls

NO_CONTACT, LYING, STANDING = 0, 1, 2
# the no-tunnelling rule: with walls, no step may move any bead further than this fraction of
# the bead radius (the adaptive driver rejects longer steps; fixed steps are checked before)
MAX_BEAD_STEP = 0.25
# the true-shape rule (tracker.shape_projection): no surface point moves further than
# MAX_SHAPE_STEP min(a, b) in a step, nor than half the spheroid's least normal chord
# min(a, b)^2 / max(a, b) (so a one-step overlap never exceeds it: see tracker.spheroid_geometry)
MAX_SHAPE_STEP = 0.25
WALL_SHAPES = {"beads": 0, "spheroid": 1}
BEADS, SPHEROID = 0, 1


def step_motion(shape, wall_shape="spheroid") -> float:
    """Largest motion (m) of any point of the cell in one step with walls: a quarter bead
    radius (``"beads"``) or the true-shape rule above (``"spheroid"``)."""
    if wall_shape == "beads":
        from .beads import BeadModel

        return MAX_BEAD_STEP * BeadModel(shape).bead_radius
    lo, hi = min(shape.a, shape.b), max(shape.a, shape.b)
    return min(MAX_SHAPE_STEP * lo, 0.5 * lo * lo / hi)


class ContactParams(NamedTuple):
    """The numbers of the contact rules (SI units)."""

    r_b: float  # bead radius
    tol: float  # allowed overlap after the projection (contact_tol x a)
    b_half: float  # largest distance of a bead centre from the cell's centre
    cdrag: float  # pi a mu
    dep_speed: float  # Deposition.speed (0: no deposition)
    dep_duration: float  # Deposition.duration (0: no deposition)
    stiffness: float  # k_p of the eq. 7 springs
    box: np.ndarray  # (6,) Deposition region: lower then upper corner
    h_stable: float  # largest stable explicit step of one eq. 7 spring
    wall_shape: int  # what the walls see: BEADS (32-bead envelope) or SPHEROID (true shape)
    a: float  # the cell's semi-axes: across
    b: float  # along the axis
    step_motion: float  # largest motion of any point of the cell in one step (step_motion())
    motion_arm: float  # lever of the motion bound: b_half (beads), |b^2 - a^2| / b (spheroid)
    constrained: bool  # true shape, overdamped: the reachable walls constrain the step's rates
    touch_gap: float  # Deposition.contact_gap: within it a cell is in contact for deposition


class ShapeRule(NamedTuple):
    """Wall rule: the walls see the true spheroid (:mod:`tracker.shape_projection`)."""

    code: int = SPHEROID


class BeadRule(NamedTuple):
    """Wall rule: the walls see the 32 beads, projected out (:mod:`tracker.wall_projection`)."""

    code: int = BEADS


class PaperRule(NamedTuple):
    """Wall rule: the paper's eq. 18-22 on the beads after a step of the inertial model
    (:mod:`tracker.paper_contact`), the bead projection otherwise."""

    code: int = BEADS


class ContactData(NamedTuple):
    """What the driver needs for contacts: the bead model, the walls and the wall rule (its
    record class picks the compiled rule, so a run compiles its own rule only)."""

    beads: np.ndarray  # (nb, 3) body-frame bead centres
    params: ContactParams
    tips: np.ndarray  # (nb,) 1.0 for the beads of the two outermost rings
    walls: tuple  # a wall record (tracker.wall_protocol); no walls: tracker.walls.NoWalls
    aux: np.ndarray  # the wall record's auxiliary array (tracker.spheroid_walls.wall_aux)
    rule: tuple  # ShapeRule, BeadRule or PaperRule


@dataclass(frozen=True)
class Deposition:
    """Rule that turns a moving cell into a deposited (trapped) one: in contact (with a wall
    or a deposited cell) without a break for ``duration`` (s), over which its centre's net
    displacement is below ``speed * duration`` (``speed`` in m/s). The net displacement, not
    the per-step one, is compared: a cell held in a corner jitters between the flow's push
    and the wall's every step while going nowhere.

    A deposited cell stops with status ``deposited``; from then on its 32 beads push later
    cells through the eq. 7 springs of ``stiffness`` k_p (cells are run in order, so cell i
    meets the cells deposited before it, from their deposition times on). ``region``
    ``((x0, y0, z0), (x1, y1, z1))`` (m) restricts deposition to cells whose centre is in
    that box (for example around a sieve's aperture, so that cells resting on the floor
    elsewhere keep moving); default everywhere.

    ``contact_gap`` (m, default 0): with the true-shape walls, a cell whose least gap to a
    wall is at most this counts as in contact for the rule (not for the contact statistics).
    With Brownian motion a cell pressed against a wall by the flow is knocked off contact by
    most kicks (a kick of ``sqrt(2 D dt)`` ~ nm against a contact tolerance of ``1e-4 a``),
    so a window without a break is never completed however long the cell stays; a gap of a
    fraction of ``a`` (below the contact rows' reach, ``0.2 min(a, b)``) counts the cell held
    against the wall while a free cell diffuses out of it within milliseconds.
    """

    speed: float = 1e-6
    duration: float = 1e-3
    stiffness: float = K_P
    region: tuple | None = None
    contact_gap: float = 0.0

    def __post_init__(self):
        from flowfem.errors import check_positive, check_range

        check_positive("Deposition speed", self.speed, unit="m/s")
        check_positive("Deposition duration", self.duration, unit="s")
        check_positive("Deposition stiffness", self.stiffness, unit="N/m")
        check_range("Deposition contact_gap", self.contact_gap, 0.0, np.inf, unit="m")
        if self.region is not None:
            from flowfem.errors import ParameterError

            r = np.asarray(self.region, dtype=float)
            if r.shape != (2, 3) or not np.all(np.isfinite(r)) or np.any(r[1] <= r[0]):
                raise ParameterError(
                    "Deposition region",
                    self.region,
                    "((x0, y0, z0), (x1, y1, z1)) in m with x0 < x1, y0 < y1, z0 < z1",
                )

    def box(self):
        """``(6,)`` lower then upper corner (m); +-inf without a region."""
        if self.region is None:
            return np.array([-np.inf] * 3 + [np.inf] * 3)
        return np.asarray(self.region, dtype=float).reshape(6)


def _spring_step(shape, P, beads, k_p):
    """Largest stable explicit step of the eq. 7 springs, ``h k_p m < 1/2``, with ``m`` the
    largest mobility of a bead point: translation plus rotation about the transverse axes
    (lever arm up to the farthest bead) and about the symmetry axis (lever arm up to a)."""
    mob = np.empty(6)
    body_mobilities(P, np.pi * shape.a * P[MU], mob)
    arm = float(np.linalg.norm(beads, axis=1).max())
    m = mob[:3].max() + max(mob[3], mob[5]) * arm**2 + mob[4] * shape.a**2
    return 0.5 / (k_p * m)


def contact_data(
    shape,
    walls,
    P,
    tol,
    deposition=None,
    paper_rule=False,
    wall_shape="beads",
    constrained=False,
) -> ContactData:
    """The :class:`ContactData` of a run. ``walls``: a wall record of
    :mod:`tracker.wall_protocol` (None: no walls, contacts off); ``paper_rule``: eq. 18-22
    (:mod:`tracker.paper_contact`) instead of the projection; ``wall_shape``: what the walls
    see, ``"spheroid"`` (:mod:`tracker.shape_projection`) or ``"beads"``
    (:mod:`tracker.wall_projection`); ``constrained``: with the spheroid, the walls within a
    step's reach constrain the overdamped rates inside the step
    (:func:`tracker.dynamics.constrain_rates`). Beads always serve the contacts between
    cells."""
    from .beads import BeadModel
    from .spheroid_walls import wall_aux

    bm = BeadModel(shape)
    beads = bm.body_positions()
    nr, pr = bm.n_rings, bm.per_ring
    ring = np.repeat(np.arange(nr), pr)
    tips = ((ring == 0) | (ring == nr - 1)).astype(np.float64)
    k_p = K_P if deposition is None else deposition.stiffness
    cp = ContactParams(
        r_b=float(bm.bead_radius),
        tol=float(tol * shape.a),
        b_half=float(np.linalg.norm(beads, axis=1).max()),
        cdrag=float(np.pi * shape.a * P[MU]),
        dep_speed=0.0 if deposition is None else float(deposition.speed),
        dep_duration=0.0 if deposition is None else float(deposition.duration),
        stiffness=float(k_p),
        box=np.ascontiguousarray(
            Deposition().box() if deposition is None else deposition.box(), dtype=np.float64
        ),
        h_stable=float(_spring_step(shape, P, beads, k_p)),
        wall_shape=WALL_SHAPES[wall_shape],
        a=float(shape.a),
        b=float(shape.b),
        step_motion=float(step_motion(shape, wall_shape)),
        motion_arm=float(
            np.linalg.norm(beads, axis=1).max()
            if wall_shape == "beads"
            else abs(shape.b**2 - shape.a**2) / shape.b
        ),
        constrained=bool(constrained and wall_shape == "spheroid"),
        touch_gap=0.0 if deposition is None else float(deposition.contact_gap),
    )
    rec = no_walls() if walls is None else walls
    aux = wall_aux(rec) if wall_shape == "spheroid" else np.zeros((1, 3), bool)
    if paper_rule:
        rule = PaperRule()
    else:
        rule = ShapeRule() if wall_shape == "spheroid" else BeadRule()
    return ContactData(beads, cp, tips, rec, aux, rule)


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
def bead_world(model, y, beads, out):
    """Bead centres of the cell in ``y`` in the global frame, into ``out`` (nb, 3)."""
    xo = x_at(model)
    qo = q_at(model)
    R = np.empty((3, 3))
    rotation4(y[qo], y[qo + 1], y[qo + 2], y[qo + 3], R)
    for k in range(beads.shape[0]):
        for i in range(3):
            out[k, i] = (
                y[xo + i] + R[0, i] * beads[k, 0] + R[1, i] * beads[k, 1] + R[2, i] * beads[k, 2]
            )


@njit(cache=True)
def push_by_deposited(model, y, P, beads, r_b, k_p, obs, obs_t, n_obs, t, h, cdrag, h_stable):
    """Eq. 7 springs from the beads of cells deposited before ``t``, applied over the step
    ``h`` as the overdamped displacement ``h M_t F``, rotation ``h M_r T``. Returns the
    number of overlapping bead pairs.

    ``n`` overlapping pairs act as one spring ``n k_p`` stiff, stable for explicit steps up
    to ``h_stable / n`` (``h_stable`` the one-spring limit): a longer ``h`` is split into
    sub-steps (forces recomputed, at most 64; the rest of ``h`` is dropped), so even two
    cells seeded on top of each other separate instead of being flung apart, and a cell
    pushed against a deposited one by the flow settles at the springs' true equilibrium."""
    if n_obs == 0:
        return 0
    xo = x_at(model)
    qo = q_at(model)
    xa = np.empty((beads.shape[0], 3))
    R = np.empty((3, 3))
    mob = np.empty(6)
    body_mobilities(P, cdrag, mob)
    th = np.empty(3)
    F = np.empty(3)
    T = np.empty(3)
    left = h
    first = -1
    for _ in range(64):
        bead_world(model, y, beads, xa)
        F[:] = 0.0
        T[:] = 0.0
        pairs = 0
        for o in range(n_obs):
            if obs_t[o] > t:
                continue
            f, tq, npair, _ = spring_contact(xa, r_b, obs[o], r_b, k_p, y[xo : xo + 3])
            F += f
            T += tq
            pairs += npair
        if first < 0:
            first = pairs
        if pairs == 0 or left <= 0.0:
            break
        hs = min(left, h_stable / pairs)
        left -= hs
        rotation4(y[qo], y[qo + 1], y[qo + 2], y[qo + 3], R)
        for i in range(3):
            fb = R[i, 0] * F[0] + R[i, 1] * F[1] + R[i, 2] * F[2]
            tb = R[i, 0] * T[0] + R[i, 1] * T[1] + R[i, 2] * T[2]
            th[i] = hs * mob[3 + i] * tb
            for j in range(3):
                y[xo + j] += hs * mob[i] * fb * R[i, j]
        exp_map(y, th, qo)
    return first
