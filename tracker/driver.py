"""The compiled driver: one cell from t0 to t_end, saving, post-step behaviours, statuses.

:func:`integrate_cell` runs the stepper of a method of :mod:`tracker.methods` (resolved at
compile time from the method's record, so a run compiles its own method's stepper only: the
explicit methods share one, the Rosenbrock methods another) on either
model, under the step-size control of :mod:`tracker.control`, and composes the post-step
behaviours, each a separate compiled function: quaternion renormalisation,
:func:`brownian_kick`, :func:`contact_step` (the wall rule: the projection of
:mod:`tracker.wall_projection` or :mod:`tracker.shape_projection`, or the paper's rule,
contact modes, near-wall factors, then :func:`deposition_step`). :func:`integrate_batch`
loops over cells, compiled. Rosenbrock methods get a finite-difference Jacobian once per
accepted step (reused after rejections). Steps are shortened to land on the save times.

Brownian motion (eq. 8-9): after every accepted step, body-frame displacements with variance
``2 D_i dt`` and a body-frame rotation vector with variance ``2 D_r,i dt`` applied with the
exact exponential map.

Compilation units: numba compiles a function once per argument types and links every
compiled callee into its caller, where LLVM optimises and generates the callee's code again;
an overload that is inlined is typed and generated once on its own and once more where it is
inlined. So the large pieces are units (:mod:`flowfem.numba_units`), each compiled once, on
its own, and called through a pointer: :func:`trial_step` (the method's stepper with its RHS
inlined, one per method record and flow), :func:`rhs_call` (the RHS, one per flow),
:func:`contact_step` (the wall rule inlined, one per wall record and rule: the record class
of ``ContactData.rule`` picks the rule, so a run compiles its own rule only, shared by every
method and flow of a wall record) and the post-step behaviours (:func:`brownian_kick`,
:func:`deposition_step`). :func:`contact_step` declares its return type: a cold compile of it
runs in a second process (:mod:`flowfem.numba_offload`): the largest unit (the rule with
its wall queries and projection) beside the driver, its steppers and its RHS.
:func:`integrate_cell` is inlined into :func:`integrate_batch`, its one caller. The stepper
stays inlined into the trial step: called, it cost ~15 % of the hot throughput of a cheap
flow (``benchmarks/bench_hot_ratio.py`` measures the hot throughput side by side,
``benchmarks/bench_cold_start.py`` the compilation). An inlined function's IR is copied at
every call site; :mod:`flowfem.numba_inliner` makes that copy linear in the callee's size.

Records passed between the pieces: :class:`StepControl`, :class:`tracker.methods.MethodProps`,
the method's tableau record, a flow record (:mod:`tracker.flow_protocol`),
:class:`tracker.contacts.ContactData` (with its wall record, :mod:`tracker.wall_protocol`) and
:class:`Deposited`. Statuses: :class:`tracker.result.Status`.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np
from numba import njit, typeof, types
from numba.extending import overload

from flowfem.numba_units import Unit, renamed, unit

from .contacts import (
    LYING,
    SPHEROID,
    STANDING,
    BeadRule,
    PaperRule,
    ShapeRule,
    bead_world,
    push_by_deposited,
)
from .control import error_norm, propose_step
from .dynamics import FB_W, INERTIAL, OUTSIDE, SW_WALL, rhs, rotation, wall_c, workspace
from .methods import stepper_of, uses_jacobian
from .near_wall import update_wall_factors, update_wall_factors_exact
from .paper_contact import paper_walls
from .result import S_DEPOSITED, S_DONE, S_MAX_STEPS, S_NONFINITE, S_OUTSIDE, S_UNDERFLOW
from .shape_projection import (
    frozen_row_error,
    load_constraints,
    resolve_spheroid,
    shape_motion_bound,
    touch_mode,
)
from .state import FB_C, FB_CH, FB_CM, ST_ACC, ST_MIN, q_at, x_at
from .steppers import exp_map, jacobian
from .wall_projection import contact_workspace, motion_bound, resolve_walls, walls_clear
from .walls import NoWalls

# the step length that tells the wall rules they run before the first step
INITIAL = -1.0


class StepControl(NamedTuple):
    """Tolerances and limits of the step-size control (SI units)."""

    t_end: float
    hmax: float  # largest step (s)
    rtol: float
    atol: float  # relative to each component's scale ysc
    ysc: np.ndarray  # (n,) component scales: cell size, flow speed, shear rate, 1
    w: np.ndarray  # (n,) 1 where a component enters the error norm, else 0
    max_steps: int
    # fixed steps above the device's motion bound (true-shape walls): each step after a
    # shortened one is sized from that step's motion; False: it comes back to dt at once
    motion_steps: bool = False


class BatchOutput(NamedTuple):
    """What :func:`integrate_batch` fills, per cell: saved states, contact modes at the saves,
    step statistics, status and final time."""

    out: np.ndarray  # (N, T, n)
    modes: np.ndarray  # (N, T) int64
    stats: np.ndarray  # (N, 6) int64: accepted, rejected, RHS, Jacobians, lying, standing
    status: np.ndarray  # (N,) int64
    t_final: np.ndarray  # (N,)


class Deposited(NamedTuple):
    """Cells deposited so far in a batch: their world-frame beads and deposition times."""

    beads: np.ndarray  # (N, nb, 3)
    t: np.ndarray  # (N,)
    n: np.ndarray  # (1,) int64: how many


@njit(cache=True, inline="always")
def brownian_on(D):
    """True if a translational or rotational diffusivity of ``D`` is above 0 (the test of
    the driver, and of :func:`prepare_options` in Python)."""
    return D[0] > 0.0 or D[3] > 0.0 or D[1] > 0.0 or D[4] > 0.0


@unit(returns=types.none, lazy=True)  # compiled for a run with Brownian motion only
def brownian_kick(model, y, h, D, P, fb):
    """Body-frame Brownian translation and rotation over ``h`` (D: Dt1..3, Dr1..3); near a
    wall (``P[SW_WALL]``) the displacement is ``C`` times the free one plus the Ito drift."""
    xo = x_at(model)
    qo = q_at(model)
    R = np.empty((3, 3))
    rotation(y[qo : qo + 4], R)
    if D[0] > 0.0 or D[1] > 0.0:
        db = np.empty(3)
        for i in range(3):
            db[i] = np.sqrt(2.0 * D[i] * h) * np.random.standard_normal()  # noqa: NPY002
        g0 = R[0, 0] * db[0] + R[1, 0] * db[1] + R[2, 0] * db[2]
        g1 = R[0, 1] * db[0] + R[1, 1] * db[1] + R[2, 1] * db[2]
        g2 = R[0, 2] * db[0] + R[1, 2] * db[1] + R[2, 2] * db[2]
        if P[SW_WALL] != 0.0:
            g0, g1, g2 = wall_c(fb, g0, g1, g2, False)
            v = fb[FB_W + 5] * h
            g0 += v * fb[FB_W + 2]
            g1 += v * fb[FB_W + 3]
            g2 += v * fb[FB_W + 4]
        y[xo] += g0
        y[xo + 1] += g1
        y[xo + 2] += g2
    if D[3] > 0.0 or D[4] > 0.0:
        th = np.empty(3)
        for i in range(3):
            th[i] = np.sqrt(2.0 * D[3 + i] * h) * np.random.standard_normal()  # noqa: NPY002
        exp_map(y, th, qo)


@njit(cache=True, inline="always")
def _spheroid_step(model, y, P, con, ib, cws, fb, D, h):
    """The true-shape rule (:mod:`tracker.shape_projection`) after a step of length ``h``
    (``INITIAL``: before the first step): the projection, the rows that constrain the next
    step's rates (overdamped, ``ContactParams.constrained``), then the near-wall factors from
    the exact gap of the nearest contact row where there is one."""
    initial = h < 0.0
    cp = con.params
    constrained = cp.constrained and model != INERTIAL
    pr = resolve_spheroid(
        model,
        y,
        P,
        con.walls,
        con.aux,
        cp.tol,
        cp.a,
        cp.b,
        cp.cdrag,
        ib,
        cws,
        # clear by more than the deposition's contact gap, or the walls are queried
        max(cp.step_motion if constrained else 0.0, cp.touch_gap),
    )
    mode = pr.mode
    if mode == 0:  # touching without overlap (constrained rates) is contact too
        mode = touch_mode(model, y, cws, pr.row, cp.tol, cp.b)
    fb[FB_CM] = pr.moved
    if constrained:  # the walls the next step can reach constrain its rates
        rows = pr.rows if pr.row >= 0 else 0
        if not initial:
            fb[FB_CM] += frozen_row_error(fb, cws.cb, rows, h, max(cp.a, cp.b))
        load_constraints(P, cws, rows, cp.cdrag, fb)
    if P[SW_WALL] != 0.0:
        cb = cws.cb
        j = max(pr.row, 0)
        update_wall_factors_exact(
            model,
            y,
            P,
            con.walls,
            ib,
            cws,
            fb,
            D,
            pr.gap_after,
            cb[j, 1],
            cb[j, 2],
            cb[j, 3],
            pr.row >= 0,
        )
    return mode


@njit(cache=True, inline="always")
def _paper_step(model, y, P, con, ib, cws, fb, D, h):
    """The paper's eq. 18-22 on the beads after a step of length ``h`` of the inertial model,
    the bead projection otherwise (before the first step, ``INITIAL``; the overdamped model),
    then the near-wall factors."""
    if model == INERTIAL and h >= 0.0:
        cp = con.params
        mode, _ = paper_walls(y, P, con.beads, cp.r_b, con.tips, con.walls, cp.b_half, ib, cws)
        if P[SW_WALL] != 0.0:
            update_wall_factors(model, y, P, con.walls, ib, cws, fb, D)
        return mode
    return _bead_step(model, y, P, con, ib, cws, fb, D, h)


@njit(cache=True, inline="always")
def _bead_step(model, y, P, con, ib, cws, fb, D, h):
    """The 32-bead projection of :mod:`tracker.wall_projection` after a step of length ``h``
    (``INITIAL``: before the first step), then the near-wall factors."""
    initial = h < 0.0
    cp = con.params
    mode = 0
    if initial or not walls_clear(model, y, cws, cp.b_half, con.beads, cp.r_b, con.walls):
        mode, _ = resolve_walls(
            model,
            y,
            P,
            con.beads,
            cp.r_b,
            con.tips,
            con.walls,
            cp.tol,
            cp.b_half,
            cp.cdrag,
            ib,
            cws,
        )
    if P[SW_WALL] != 0.0:
        update_wall_factors(model, y, P, con.walls, ib, cws, fb, D)
    return mode


_RULES = {ShapeRule: _spheroid_step, BeadRule: _bead_step, PaperRule: _paper_step}


@unit(returns=types.boolean, lazy=True)  # compiled for a run with deposition only
def deposition_step(model, y, P, con, dep, window, mode, t, h, near):
    """The deposition rule after an accepted step of length ``h`` ending at ``t``: pushes by
    deposited cells (eq. 7 springs), then True if the cell is held: in contact (``mode``, a
    deposited cell, or ``near``: within ``Deposition.contact_gap`` of a wall) and inside the
    region for a window of ``Deposition.duration`` with a net displacement below
    ``Deposition.speed`` x window (a held cell may jitter between flow and wall every step).
    ``window`` = [elapsed time in contact (-1: not in contact), start position (3)]."""
    cp = con.params
    xo = x_at(model)
    pairs = push_by_deposited(
        model,
        y,
        P,
        con.beads,
        cp.r_b,
        cp.stiffness,
        dep.beads,
        dep.t,
        dep.n[0],
        t,
        h,
        cp.cdrag,
        cp.h_stable,
    )
    touching = mode != 0 or pairs > 0 or near
    inside = True
    for i in range(3):
        if y[xo + i] < cp.box[i] or y[xo + i] > cp.box[3 + i]:
            inside = False
    held = False
    if not (touching and inside):
        window[0] = -1.0
    elif window[0] < 0.0:
        window[0] = 0.0
        for i in range(3):
            window[1 + i] = y[xo + i]
    else:
        window[0] += h
        if window[0] >= cp.dep_duration:
            net = np.sqrt(
                (y[xo] - window[1]) ** 2
                + (y[xo + 1] - window[2]) ** 2
                + (y[xo + 2] - window[3]) ** 2
            )
            held = net <= cp.dep_speed * window[0]
            window[0] = 0.0
            for i in range(3):
                window[1 + i] = y[xo + i]
    return held


@unit(returns=types.none, lazy=True)
def _deposit(model, y, con, dep, t):
    """Record the cell in ``y`` as an obstacle for the cells after it."""
    if dep.n[0] < dep.beads.shape[0]:
        bead_world(model, y, con.beads, dep.beads[dep.n[0]])
        dep.t[dep.n[0]] = t
        dep.n[0] += 1


def _field_class(con, name):
    """The record class of field ``name`` of a ContactData numba type (None if none)."""
    fields = getattr(con, "fields", ())
    if name not in fields:
        return None
    return getattr(con.types[fields.index(name)], "instance_class", None)


def _rule_of(con):
    """The stepper of the wall rule of a ContactData type (None if it has no known rule)."""
    return _RULES.get(_field_class(con, "rule"))


def _no_contacts(model, y, P, con, ib, cws, fb, D, stats, dep, window, t, h):
    return 0, False


_no_contacts.compile_here = True  # trivial: not worth the second process (numba_offload)


@functools.cache
def _contacts_of(step):
    """The compiled contacts of one wall rule: the rule inlined, then the statistics and
    the deposition rule."""

    def impl(model, y, P, con, ib, cws, fb, D, stats, dep, window, t, h):
        mode = step(model, y, P, con, ib, cws, fb, D, h)
        held = False
        if h >= 0.0:
            if mode == LYING:
                stats[4] += 1
            elif mode == STANDING:
                stats[5] += 1
            if con.params.dep_duration > 0.0:
                # the true-shape rule leaves the least gap (exact after a query; a bound
                # above its margin, at least the contact gap, when the walls were not queried)
                tg = con.params.touch_gap
                near = tg > 0.0 and cws.st[ST_MIN] - cws.st[ST_ACC] <= tg
                held = deposition_step(model, y, P, con, dep, window, mode, t, h, near)
        return mode, held

    return impl


def _resolve_contacts(model, y, P, con, ib, cws, fb, D, stats, dep, window, t, h):
    if _field_class(con, "walls") is NoWalls:
        return _no_contacts
    step = _rule_of(con)
    return None if step is None else _contacts_of(step)


# A unit (flowfem.numba_units): its contacts are compiled once, with the rule inlined, and
# the driver calls them through a pointer instead of linking and generating their code again.
# ``h``, a float, is never a literal type: the initial call and the steps share the unit.
contact_step = Unit(
    "contact_step",
    __name__,
    _resolve_contacts,
    returns=types.Tuple((types.int64, types.boolean)),  # (mode, held)
)
contact_step.__doc__ = """Wall contacts after an accepted step of length ``h`` ending at
``t`` (``INITIAL``: before the first step, where a cell seeded overlapping a wall is moved
out), by the rule of ``con.rule``'s record class, then (after a step, with deposition on)
:func:`deposition_step`; returns ``(mode, held)``, mode 0 none, LYING or STANDING. None (mode
0, not held) without walls. Resolved at compile time: a run without walls compiles no contact
code, a run with walls its own rule only."""


def prepare_options(con, D, P) -> None:
    """Compile the lazy units a run with these options calls, before it runs: the driver's
    own tests of its options (deposition: ``con.params.dep_duration > 0``; Brownian motion:
    :func:`brownian_on`; near-wall factors: ``P[SW_WALL]``).
    A unit left out by mistake stops the run with an error (:mod:`flowfem.numba_units`)."""
    if con.params.dep_duration > 0.0:
        deposition_step.prepare()
        _deposit.prepare()
    if brownian_on.py_func(D):
        brownian_kick.prepare()
    if P[SW_WALL] != 0.0:
        update_wall_factors_exact.prepare()


def has_walls(walls):
    """False for :class:`tracker.walls.NoWalls` (a compile-time constant), else True."""
    raise NotImplementedError  # pragma: no cover - compiled code only


@overload(has_walls, jit_options={"cache": True}, inline="always")
def _has_walls(walls):
    if getattr(walls, "instance_class", None) is NoWalls:
        return lambda walls: False
    return lambda walls: True


def _rhs(model, t, y, dy, P, flow, fb, ib):
    return rhs(model, t, y, dy, P, flow, fb, ib)


rhs_call = Unit("rhs_call", __name__, lambda *args: _rhs)
rhs_call.__doc__ = """:func:`tracker.dynamics.rhs` as a unit: the driver's evaluations (at
the start, for constrained rates, after a step) and the trial step's share one compiled copy
instead of inlining the flow's evaluation at each."""


@njit(cache=True, inline="always")
def defect_step(h, moved, tol):
    """The next step after a step of the constrained rates whose contact treatment had the
    local error ``moved`` (the projection's correction plus the frozen rows' error,
    ``fb[FB_CM]``; O(h^2)): held below ``tol`` (the error norm's scale of a position,
    ``atol a + rtol max |x_i|``) by ``h (tol / moved)^(1/2)``, so the contact error follows
    the tolerance. (Split, the projection's correction is O(h): the
    split rule keeps the step of the motion rule, for comparison.)"""
    if moved <= tol:
        return np.inf
    return 0.9 * h * np.sqrt(tol / moved)


@njit(cache=True, inline="always")
def step_motion_bound(y, y1, xo, qo, cp):
    """How far a step from ``y`` to ``y1`` may have moved the cell toward a wall: the bead
    bound (any bead centre) or, for the true shape, the spheroid's (spin-free) bound."""
    if cp.wall_shape == SPHEROID:
        return shape_motion_bound(y, xo, qo, y1, xo, qo, cp.motion_arm)
    return motion_bound(y, xo, qo, y1, xo, qo, cp.motion_arm)


@njit(cache=True, inline="always")
def _jacobian(model, t, y, f0, J, ysc, P, flow, fb, ib, jac, st):
    """The finite-difference Jacobian into ``J`` if ``jac`` asks for a new one."""
    if jac:
        jacobian(model, t, y, f0, J, ysc, P, flow, fb, ib)
        st[2] += y.shape[0]
        st[3] += 1


@njit(cache=True, inline="always")
def _no_jacobian(model, t, y, f0, J, ysc, P, flow, fb, ib, jac, st):
    """A method without a Jacobian computes none."""


@functools.cache
def _trial_step_of(step, prepare):
    def impl(meth, tab, model, t, y, f0, h, J, y1, yi, err, K, P, flow, fb, ib, ysc, jac, st):
        if fb[FB_C] > 0.0:
            fb[FB_CH] = 1.0 / h
            rhs_call(model, t, y, f0, P, flow, fb, ib)
            st[2] += 1
        prepare(model, t, y, f0, J, ysc, P, flow, fb, ib, jac, st)
        status = step(tab, model, t, y, f0, h, J, y1, yi, err, K, P, flow, fb, ib)
        st[2] += meth.rhs_per_step
        return status

    return impl


def _resolve_trial_step(meth, tab, *args):
    step = stepper_of(tab)
    if step is None:
        return None
    return _trial_step_of(step, _jacobian if uses_jacobian(tab) else _no_jacobian)


# One unit per method record and flow: the stepper (and its RHS) is inlined into it, and it
# is compiled once (an inlined overload, or a stepper behind a wrapper, is typed, and
# generated, once more).
trial_step = Unit("trial_step", __name__, _resolve_trial_step)
trial_step.__doc__ = """One trial step of the method (its Jacobian first, for a method that
has one, if ``jac`` asks for it); returns the stages' status. Contact rows constraining the
rates (``fb[FB_C]``) depend on the step: the rates at the start are then evaluated for this
``h``. Resolved at compile time from the class of ``tab`` (:mod:`tracker.methods`)."""


@njit(cache=True, inline="always")
def _renormalise(y, qo):
    """Unit quaternion after a step; False if it degenerated (a status, not a crash)."""
    qn = np.sqrt(y[qo] ** 2 + y[qo + 1] ** 2 + y[qo + 2] ** 2 + y[qo + 3] ** 2)
    if not (qn > 1e-150 and qn < 1e150):
        return False
    for i in range(4):
        y[qo + i] /= qn
    return True


@njit(cache=True, inline="always")
def _copy(dst, src):
    """``dst[:] = src`` element by element (a slice assignment compiles numba's shape-error
    path, string formatting included: ~3 s of a cold start)."""
    for i in range(src.shape[0]):
        dst[i] = src[i]


@njit(cache=True, inline="always")
def _all_finite(v):
    for i in range(v.shape[0]):
        if not np.isfinite(v[i]):
            return False
    return True


_CELL_WORKSPACE = renamed(contact_workspace, "cell_workspace")
# deferred (flowfem.numba_units): each cell's contact workspace is compiled after the driver
# is typed, so the driver reaches the contact unit, and offloads it, sooner
cell_workspace = Unit(
    "cell_workspace",
    __name__,
    lambda nb: _CELL_WORKSPACE,
    returns=typeof(contact_workspace.py_func(1)),
    defer=True,
)


@njit(cache=True, inline="always")
def integrate_cell(
    meth, tab, model, y, t0, h0, ctl, t_save, P, flow, D, con, dep, seed, out, cmode, stats
):
    """Integrate one cell from ``t0`` to ``ctl.t_end`` in place; save at ``t_save`` into
    ``out``; returns ``(status, t_reached)``. Fixed-step methods use ``h0`` as their step.

    ``stats`` += [accepted, rejected, rhs evaluations, jacobians, steps ending in lying
    contact, in standing contact]; ``cmode[k]`` the strongest contact mode (0 none, 1 lying,
    2 standing) since the save before save ``k``. Contacts are handled when the wall record
    of ``con`` has walls. The loop is long by nature: its state (t, h, save index, rejection
    history) is shared by every branch; each behaviour it composes is its own function."""
    n = y.shape[0]
    qo = q_at(model)
    xo = x_at(model)
    if seed >= 0:
        np.random.seed(seed)  # noqa: NPY002 - numba has no Generator; per-cell seeds
    fb, ib = workspace()
    ns = t_save.shape[0]
    k = 0
    t = t0
    contacts = has_walls(con.walls)
    window = np.array([-1.0, 0.0, 0.0, 0.0])  # deposition window: elapsed, start position
    cws = cell_workspace(con.beads.shape[0])
    if contacts:  # a cell seeded overlapping a wall is moved out first
        contact_step(model, y, P, con, ib, cws, fb, D, stats, dep, window, t, INITIAL)
    while k < ns and t_save[k] <= t0:
        _copy(out[k], y)
        k += 1
    seg_mode = 0  # contact mode since the last save (max: standing > lying > none)
    f0, y1, err, yi = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    J = np.empty((n, n))
    K = np.empty((meth.stages, n))
    if rhs_call(model, t, y, f0, P, flow, fb, ib) == OUTSIDE:
        return S_OUTSIDE, t
    stats[2] += 1
    h = h0
    need_jac = True
    rejected_last = False
    steps = 0
    lim = con.params.step_motion  # no point of the cell may move further in a step
    t_out = -1.0  # time of the last step rejected for leaving the domain
    while t < ctl.t_end:
        if steps >= ctl.max_steps:
            return S_MAX_STEPS, t
        target = t_save[k] if k < ns else ctl.t_end
        last = False
        hh = min(h, ctl.hmax)
        if t + hh >= target * (1 - 1e-14) - 1e-300:
            hh = target - t
            last = True
        # a step landing on a save time may be tiny (the rest of a roundoff): not underflow
        if (hh <= 1e-14 * max(abs(t), 1e-30) and not last) or not np.isfinite(hh):
            # steps that collapsed against the domain's boundary (accepted short of it,
            # rejected across it, ever shorter): the cell is leaving, not stuck
            if t_out >= 0.0 and t - t_out <= 1e-9 * max(abs(t), 1e-30):
                return S_OUTSIDE, t
            return S_UNDERFLOW, t
        status = trial_step(
            meth,
            tab,
            model,
            t,
            y,
            f0,
            hh,
            J,
            y1,
            yi,
            err,
            K,
            P,
            flow,
            fb,
            ib,
            ctl.ysc,
            need_jac,
            stats,
        )
        need_jac = False
        if status == OUTSIDE:
            t_out = t
            if meth.adaptive and hh > 1e-6 * h0:
                h = 0.5 * hh
                stats[1] += 1
                continue
            return S_OUTSIDE, t
        if not _all_finite(y1):
            if meth.adaptive and hh > 1e-6 * h0:
                h = 0.25 * hh
                stats[1] += 1
                continue
            return S_NONFINITE, t
        reach = 0.0
        # no tunnelling: a step that moved the cell toward a wall by more than ``lim`` is
        # taken again shorter; with the true shape fixed-step methods too (their step comes
        # back to h0 after), so a turning rod's tips are covered wherever it is
        if contacts and (meth.adaptive or con.params.wall_shape == SPHEROID):
            reach = step_motion_bound(y, y1, xo, qo, con.params)
            if reach > lim and (meth.adaptive or hh > 1e-6 * h0):
                h = 0.9 * hh * lim / reach
                stats[1] += 1
                continue
        if meth.adaptive:
            accepted, h_new = propose_step(
                hh, error_norm(err, y, y1, ctl.rtol, ctl.atol, ctl.ysc, ctl.w), meth.order
            )
            if accepted and reach > 0.0:
                h_new = min(h_new, 0.9 * hh * lim / reach)
            if not accepted:
                stats[1] += 1
                h = h_new
                rejected_last = True
                continue
            h_next = min(h_new, hh) if rejected_last else h_new
            rejected_last = False
        else:
            h_next = h0  # a fixed step shortened by the wall rule comes back
            if ctl.motion_steps and reach > 0.0:  # sized from this step's motion
                h_next = min(h0, 0.9 * hh * lim / reach)
        steps += 1  # accept
        stats[0] += 1
        t = target if last else t + hh
        _copy(y, y1)
        if not _renormalise(y, qo):
            return S_NONFINITE, t
        if brownian_on(D):
            brownian_kick(model, y, hh, D, P, fb)
        if contacts:
            mode, held = contact_step(model, y, P, con, ib, cws, fb, D, stats, dep, window, t, hh)
            seg_mode = max(seg_mode, mode)
            if meth.adaptive and con.params.constrained and model != INERTIAL:
                # the error norm's scale of a position (tracker.control.error_norm)
                big = max(abs(y[xo]), abs(y[xo + 1]), abs(y[xo + 2]))
                tol_c = ctl.atol * con.params.a + ctl.rtol * big
                h_next = min(h_next, defect_step(hh, fb[FB_CM], tol_c))
            if held:
                if last and k < ns:
                    _copy(out[k], y)
                    cmode[k] = seg_mode
                _deposit(model, y, con, dep, t)
                return S_DEPOSITED, t
        if last and k < ns:
            _copy(out[k], y)
            cmode[k] = seg_mode
            seg_mode = 0
            k += 1
        if rhs_call(model, t, y, f0, P, flow, fb, ib) == OUTSIDE:
            return S_OUTSIDE, t
        stats[2] += 1
        need_jac = True
        if meth.adaptive:
            h = h_next if not last else max(h, h_next)
        else:
            h = h_next
    return S_DONE, t


@njit(cache=True)
def integrate_batch(meth, tab, model, Y, t0, h0, ctl, t_save, P, flow, D, con, seeds, res):
    """:func:`integrate_cell` for every row of ``Y`` (N, n), into the :class:`BatchOutput`
    ``res``. Cells run in order; deposited cells become obstacles for the cells after them."""
    nb = con.beads.shape[0]
    dep = Deposited(np.empty((Y.shape[0], nb, 3)), np.empty(Y.shape[0]), np.zeros(1, np.int64))
    for c in range(Y.shape[0]):
        y = Y[c].copy()
        res.out[c, :, :] = np.nan
        st, tf = integrate_cell(
            meth,
            tab,
            model,
            y,
            t0,
            h0[c],
            ctl,
            t_save,
            P,
            flow,
            D,
            con,
            dep,
            seeds[c],
            res.out[c],
            res.modes[c],
            res.stats[c],
        )
        _copy(Y[c], y)
        res.status[c] = st
        res.t_final[c] = tf
