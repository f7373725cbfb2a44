"""The tracker's entry point, :func:`simulate`: cells through a flow, one call.

>>> from tracker import simulate, Cells, CellShape
>>> from tracker.flows import SimpleShear
>>> res = simulate(SimpleShear(100.0), Cells.single((0, 0, 0), (1, 0, 0), CellShape()),
...                t_end=0.5, save_every=0.01)                                # doctest: +SKIP
"""

from __future__ import annotations

import math
import time

import numpy as np

from flowfem.errors import ParameterError, check_positive, check_range

from . import dynamics as dyn
from .cells import Cells
from .contacts import SPHEROID, WALL_SHAPES, Deposition, contact_data
from .driver import BatchOutput, StepControl, integrate_batch, prepare_options
from .flows import kernel_of
from .methods import METHODS
from .params import Physics, model_vector
from .result import Result
from .shape import Fluid
from .step_guard import device_speeds, fixed_step_cap
from .wall_protocol import has_spheroid, is_wall_record

INTEGRATORS = METHODS  # the integrator table's names (tracker.methods)
SCIPY_METHODS = ("radau", "bdf", "lsoda", "rk45")
MODELS = {"inertial": dyn.INERTIAL, "overdamped": dyn.OVERDAMPED}


def _brownian_flags(brownian):
    if brownian in (None, False):
        return False, False
    if brownian is True:
        return True, True
    if brownian == "translation":
        return True, False
    if brownian == "rotation":
        return False, True
    raise ParameterError("brownian", brownian, "True, False, 'translation' or 'rotation'")


def simulate(
    flow,
    cells: Cells,
    t_end: float,
    *,
    model: str = "overdamped",
    integrator: str | None = None,
    rtol: float = 1e-10,
    atol: float | None = None,
    dt: float | None = None,
    max_step: float | None = None,
    brownian=False,
    seed=None,
    save_every: float | None = None,
    physics: Physics | None = None,
    fluid: Fluid | None = None,
    max_steps: int = 10_000_000,
    error_fast: bool = False,
    walls=None,
    contact_tol: float = 1e-4,
    deposition=None,
    contact: str = "projection",
    wall_shape: str | None = None,
    contact_integration: str | None = None,
) -> Result:
    """Track ``cells`` through ``flow`` from t = 0 to ``t_end``.

    Parameters
    ----------
    flow : object
        A :class:`flowfem.field.FlowField` or an analytic flow of :mod:`tracker.flows`
        (compiled path); any other object with ``velocity``/``gradient`` runs through scipy.
    cells : Cells
        Initial positions, orientations (unit symmetry axes) and the shape.
    t_end : float
        End time (s).
    model : {"overdamped", "inertial"}
        Overdamped (7 unknowns, default) or the paper's inertial model (13 unknowns).
    integrator : str, optional
        ``euler``/``euler_maruyama``, ``rk4`` (fixed ``dt``), ``dopri5``, ``rodas4``,
        ``ros_nr`` (adaptive), or scipy's ``radau``, ``bdf``, ``lsoda``, ``rk45`` (references
        that see only the flow: walls, deposition and contact options are refused). Default:
        ``rodas4`` (inertial), ``dopri5`` (overdamped), ``euler_maruyama`` with Brownian motion.
    rtol, atol : float
        Tolerances of the adaptive methods; ``atol`` is relative to each component's scale
        (cell size a, flow speed, shear rate, 1 for quaternions); default ``atol = rtol``.
        The default 1e-10 gives Jeffery periods to ~1e-9 in analytic flows; in FEM fields
        the field's own error (~1e-3) dominates, and 1e-6 is usually enough.
    dt : float, optional
        Step of the fixed-step methods (and the largest step when Brownian motion is on).
        With walls a step may move no point of the cell toward a wall by more than
        ``step_motion`` (:mod:`tracker.step_guard`). The bead rule refuses a ``dt`` beyond
        that at the cells' speed. The true-shape rule checks every step's motion: a ``dt``
        within the bound at the device's largest speed is taken as given (shortened only where
        a turning rod's tips would move further); a larger one is the largest step, and where
        the cell moves fast the steps are sized by their motion (the step after a shortened
        one is ``0.9 h step_motion / motion``; ``stats["rejected"]`` counts the steps taken
        again shorter).
    brownian : bool or {"translation", "rotation"}
        Brownian translation (eq. 8-9) and/or rotation (rotational diffusivities).
    seed : int, numpy.random.Generator or (N,) integer ndarray, optional
        Seeds of the per-cell random streams (same seed, same trajectories); an integer
        ndarray gives each cell's seed itself (:meth:`Cells.seeds`).
    save_every : float, optional
        Save interval (s); default about 100 samples over ``[0, t_end]`` (a multiple of
        ``dt`` for fixed steps). Steps are shortened to land on save times, so with a fixed
        step ``save_every`` should be a multiple of ``dt``.
    physics : Physics, optional
        Switches for drag, F_PG, gravity and the gravity vector.
    fluid : Fluid, optional
        Viscosity, density, temperature.
    max_steps : int
        Steps per cell before the cell stops with status ``max_steps``.
    error_fast : bool
        Include u_p and omega in the inertial model's error norm (off: their fast relaxation
        would set the step at tight tolerances).
    walls : tracker.walls.Walls, "field" or "design", optional
        Walls the cells must not pass: analytic walls, ``"field"`` for a
        :class:`flowfem.field.FlowField`'s (or a lattice field's) own wall triangles (posts,
        sieves, floor, ceiling, side walls), or ``"design"`` for a
        :class:`flowfem.lattice_field.LatticeField`'s designed circular or elliptical posts,
        floor and ceiling in closed form (:mod:`tracker.lattice_walls`); default none.
    contact_tol : float
        Allowed overlap of the cell (or of a bead) with a wall after the contact projection,
        as a fraction of ``a``, in (0, 1).
    deposition : Deposition, optional
        Rule that stops a cell held against a wall (status ``deposited``).
    contact : {"projection", "paper"}
        Wall rule: the mobility-weighted projection (default, both models, no overlap beyond
        ``contact_tol``) or the paper's eq. 18-22 (inertial model only, for comparison; see
        :mod:`tracker.paper_contact`). Eq. 22 does not conserve energy: a tip contact gains
        rotational energy beyond the normal kinetic energy eq. 20 removes (about 1.6x for a
        beta = 4 rod at 45 deg, 2.4x at 30 deg; ``tests/test_contacts.py``).
    wall_shape : {"spheroid", "beads"}, optional
        What the walls see: the cell's true spheroid (exact gaps, independent of the spin;
        :mod:`tracker.shape_projection`; the default) or the paper's 32-bead envelope
        (:mod:`tracker.wall_projection`; the default, and the only choice, with
        ``contact="paper"``). Contacts between cells (deposition) always use the beads.
    contact_integration : {"constrained", "split"}, optional
        With the true shape and the overdamped model, the walls within a step's reach
        constrain the rates inside the step (``"constrained"``, the default there:
        :func:`tracker.dynamics.constrain_rates`), and the projection after the step removes
        what is left; ``"split"``: the projection alone (the only choice for the inertial
        model and the beads).
    """
    t0 = time.perf_counter()
    if not isinstance(cells, Cells):
        raise ParameterError("cells", type(cells).__name__, "a tracker.Cells")
    t_end = check_positive("t_end", t_end, unit="s")
    if model not in MODELS:
        raise ParameterError("model", model, "'overdamped' or 'inertial'")
    m = MODELS[model]
    bt, br = _brownian_flags(brownian)
    integrator = _integrator_name(integrator, m, bt or br)
    rtol = check_range("rtol", rtol, 0.0, 1.0, lo_open=True, hi_open=True)
    atol = rtol if atol is None else check_positive("atol", atol)
    if max_steps < 1:
        raise ParameterError("max_steps", max_steps, "an integer >= 1")
    fluid = _typed("fluid", fluid, Fluid)
    physics = _typed("physics", physics, Physics)
    if m == dyn.INERTIAL and physics.overdamped_inertia != "consistent":
        raise ParameterError(
            "physics.overdamped_inertia",
            physics.overdamped_inertia,
            "'consistent' with model='inertial' (the inertial model solves eq. 1 itself; the "
            "option chooses the overdamped model's reduction)",
        )
    _check_flow(flow)
    P = model_vector(cells.shape, fluid, physics)
    meth = METHODS.get(integrator)
    fixed = meth is not None and not meth.adaptive
    dt, hmax = _steps(integrator, fixed, bt or br, dt, max_step)
    if m == dyn.INERTIAL and fixed and (bt or br):
        _check_noise_step(integrator, meth, dt, cells.shape, fluid)
    t_save = _save_times(t_end, dt, save_every)
    Y0 = cells.initial_state(m, flow)
    D = _diffusivities(cells.shape, fluid, bt, br)
    seeds = cells.seeds(seed) if (bt or br) else -np.ones(cells.n, dtype=np.int64)
    U, rate = cells.flow_scales(flow)
    scales = cells.scales(m, U, rate)
    w = np.ones(Y0.shape[1])
    if m == dyn.INERTIAL and not error_fast:
        w[0:3] = 0.0
        w[6:9] = 0.0
    wall_shape = _check_contact_options(
        m, physics, walls, deposition, contact, contact_tol, wall_shape, cells.shape
    )
    constrained = _contact_integration(contact_integration, m, wall_shape)
    settings = dict(
        model=model,
        integrator=integrator,
        rtol=rtol,
        atol=atol,
        dt=dt,
        brownian=(bt, br),
        wall_shape=None if walls is None else wall_shape,
        contact_integration=None if walls is None else ("constrained" if constrained else "split"),
    )
    if integrator in SCIPY_METHODS:
        _refuse_for_scipy(integrator, walls)
        from .post import label_exits
        from .scipy_backend import run_scipy

        res = run_scipy(
            flow, cells, Y0, m, P, t_save, t_end, integrator, rtol, atol, scales, w, D, seeds, t0
        )
        return label_exits(res, flow)
    flow_rec = kernel_of(flow)
    if flow_rec is None:
        raise ParameterError(
            "integrator",
            integrator,
            "one of scipy's " + ", ".join(SCIPY_METHODS) + " for a flow without a compiled kernel",
        )
    h0 = np.full(cells.n, dt if fixed else cells.initial_step(m, U, rate, t_end))
    rec = _wall_record(walls, flow, voxels=wall_shape == "beads")
    if rec is not None:
        from .lattice_walls import check_reach
        from .shape_projection import REACH

        sh = cells.shape
        check_reach(rec, max(sh.a, sh.b), REACH * min(sh.a, sh.b))
    if rec is not None and wall_shape == "spheroid" and not has_spheroid(rec):
        raise ParameterError(
            "wall_shape", wall_shape, f"'beads' for {type(rec).__name__} (no spheroid contacts)"
        )
    con = contact_data(
        cells.shape, rec, P, contact_tol, deposition, contact == "paper", wall_shape, constrained
    )
    motion_steps = False
    if walls is not None:
        hmax, motion_steps = _wall_step_cap(
            cells.shape, fluid, physics, con, U, rate, flow, fixed, bt or br, dt, hmax
        )
    ctl = StepControl(
        float(t_end), float(hmax), float(rtol), float(atol), scales, w, int(max_steps),
        motion_steps,
    )  # fmt: skip
    res = _run_compiled(meth, m, Y0, h0, ctl, t_save, P, flow_rec, D, con, seeds, t0, settings)
    if physics.near_wall and m == dyn.OVERDAMPED and len(t_save) > 1:
        # the post-hoc RHS knows no wall factors: velocities from the saved path instead
        res.velocity = np.gradient(res.position, t_save, axis=1)
        res.settings["velocity"] = "finite differences of the saved positions (near_wall)"
    from .post import label_exits

    return label_exits(res, flow)


def _integrator_name(integrator, m, brownian):
    """The integrator's name: the default of the model (and noise), or a known one."""
    if integrator is None:
        return "euler_maruyama" if brownian else ("rodas4" if m == dyn.INERTIAL else "dopri5")
    if integrator not in METHODS and integrator not in SCIPY_METHODS:
        raise ParameterError(
            "integrator", integrator, "one of " + ", ".join([*METHODS, *SCIPY_METHODS])
        )
    return integrator


def _steps(integrator, fixed, brownian, dt, max_step):
    """``(dt, hmax)``: the fixed step (required by fixed-step methods and noise), the
    largest step (noise: at most ``dt`` for the adaptive methods too)."""
    if fixed or brownian:
        if dt is None:
            raise ParameterError(
                "dt",
                None,
                f"a step in s (required by {integrator!r}"
                f"{' and Brownian motion' if brownian else ''})",
            )
        dt = check_positive("dt", dt, unit="s")
    hmax = math.inf if max_step is None else check_positive("max_step", max_step, unit="s")
    if brownian and not fixed:
        hmax = min(hmax, dt)
    return dt, hmax


def _check_noise_step(name, meth, dt, shape, fluid):
    """A fixed explicit step on the inertial model is stable only up to the method's
    ``real_stability`` times the fastest relaxation time (the spin about the axis, ~2.7e-8 s
    for E. coli). Beyond it a deterministic run ends ``nonfinite``; with Brownian kicks the
    growing mode is driven by the noise, so it is refused up front."""
    tau = float(
        min(
            shape.translational_relaxation_times(fluid).min(),
            shape.rotational_relaxation_times(fluid).min(),
        )
    )
    limit = meth.real_stability * tau
    if dt > limit:
        raise ParameterError(
            "dt",
            dt,
            f"<= {limit:.3g} s for {name!r} on the inertial model with Brownian motion "
            f"({meth.real_stability:.4g} x the fastest relaxation time {tau:.3g} s; beyond it "
            "the explicit step is unstable): a smaller dt, integrator='rodas4' (dt is then "
            "the largest step) or model='overdamped'",
        )


def _save_times(t_end, dt, save_every):
    """Save times from 0 to ``t_end`` (included) every ``save_every`` (default about 100
    samples; with a fixed step, a whole number of steps per sample)."""
    if save_every is None:
        save_every = t_end / 100 if dt is None else dt * max(1, math.ceil(t_end / 100 / dt))
    save_every = check_positive("save_every", save_every, unit="s")
    t_save = np.arange(0.0, t_end * (1 + 1e-12), save_every)
    if t_save[-1] < t_end * (1 - 1e-12):
        t_save = np.append(t_save, t_end)
    return t_save


def _diffusivities(shape, fluid, translation, rotation):
    """``(6,)`` Dt1..3, Dr1..3 (body frame; zero where that noise is off)."""
    D = np.zeros(6)
    if translation:
        D[:3] = shape.diffusivities(fluid)
    if rotation:
        D[3:] = shape.rotational_diffusivities(fluid)
    return D


def _wall_step_cap(sh, fluid, physics, con, U, rate, flow, fixed, brownian, dt, hmax):
    """With walls no step may move a cell toward a wall by more than ``step_motion`` (no
    tunnelling): a fixed ``dt`` beyond the bound is refused; the adaptive methods reject such
    steps themselves (the cap follows the local motion), except with noise (``hmax``). The
    true-shape rule's bound (:mod:`tracker.step_guard`) takes the device's largest speed where
    the flow has one, else the cells', and the driver shortens a fixed step where a turning
    rod's motion toward a wall exceeds it; the bead rule's is a quarter bead radius at the
    speed at the cells."""
    v_g = (sh.mass - sh.displaced_fluid_mass(fluid)) * float(np.linalg.norm(physics.g))
    drag = np.pi * sh.a * fluid.viscosity * sh.drag_coefficients.min()
    v_settle = physics.gravity * v_g / drag
    lim = con.params.step_motion
    if con.params.wall_shape == SPHEROID:
        dev = device_speeds(flow)
        speed, grad = dev if dev is not None else (U, rate)
        h_wall = fixed_step_cap(sh, lim, speed, grad, v_settle)
    else:
        h_wall = lim / (U + v_settle)
    if fixed and dt > h_wall:
        if con.params.wall_shape == SPHEROID:
            # dt is the largest step: the driver takes a step that moved the cell by more
            # than step_motion again shorter (tracker.driver.integrate_cell), where it is fast
            return hmax, True
        raise ParameterError(
            "dt",
            dt,
            f"<= {h_wall:.6g} s with walls: a step may move a cell toward a wall by at most "
            f"{lim:.3g} m (tracker.step_guard)",
        )
    if not fixed and not brownian:
        h_wall = np.inf
    # deposited-cell springs sub-step themselves (tracker.contacts.push_by_deposited)
    return min(hmax, h_wall), False


def _run_compiled(meth, m, Y0, h0, ctl, t_save, P, flow_rec, D, con, seeds, t0, settings):
    """The compiled driver over all cells, then the :class:`Result`."""
    from .post import assemble_result

    N, n = Y0.shape
    res = BatchOutput(
        np.full((N, len(t_save), n), np.nan),
        np.zeros((N, len(t_save)), dtype=np.int64),
        np.zeros((N, 6), dtype=np.int64),
        np.zeros(N, dtype=np.int64),
        np.zeros(N),
    )
    Y = Y0.copy()
    args = (meth.props(), meth.tableau(), m, Y, 0.0, h0, ctl, t_save, P, flow_rec, D, con, seeds)
    # compiled (or loaded) first, then the lazy units these options call, then run
    integrate_batch.compile(tuple(integrate_batch.typeof_pyval(a) for a in (*args, res)))
    prepare_options(con, D, P)
    integrate_batch(*args, res)
    return assemble_result(res, t_save, m, P, flow_rec, time.perf_counter() - t0, settings, Y)


def _typed(name, value, kind):
    """``value`` if it is a ``kind``, a default ``kind()`` for None, else a ParameterError."""
    if value is None:
        return kind()
    if not isinstance(value, kind):
        raise ParameterError(name, type(value).__name__, f"a tracker.{kind.__name__} or None")
    return value


def _check_flow(flow):
    """A flow is one with a compiled record, or one with ``velocity`` and ``gradient``."""
    if kernel_of(flow) is None and not (
        callable(getattr(flow, "velocity", None)) and callable(getattr(flow, "gradient", None))
    ):
        raise ParameterError(
            "flow",
            type(flow).__name__,
            "a FlowField, a LatticeField, an analytic flow of tracker.flows, or an object with "
            "velocity(points) and gradient(points)",
        )


def _check_contact_options(m, physics, walls, deposition, contact, contact_tol, wall_shape, shape):
    """Every wall and contact option, checked before a backend is chosen; returns the wall
    shape to use."""
    check_range("contact_tol", contact_tol, 0.0, 1.0, lo_open=True, hi_open=True)
    if deposition is not None and not isinstance(deposition, Deposition):
        raise ParameterError("deposition", type(deposition).__name__, "a tracker.Deposition")
    if deposition is not None and walls is None:
        raise ParameterError("deposition", deposition, "given together with walls")
    if physics.near_wall and walls is None:
        raise ParameterError(
            "physics.near_wall",
            True,
            "used together with walls (the corrections need the distance to the nearest wall)",
        )
    if contact not in ("projection", "paper"):
        raise ParameterError("contact", contact, "'projection' or 'paper'")
    if contact == "paper" and (m != dyn.INERTIAL or walls is None):
        raise ParameterError(
            "contact",
            contact,
            "'paper' only with model='inertial' and walls (eq. 18-22 act on the cell's velocity)",
        )
    if wall_shape is None:
        wall_shape = "beads" if contact == "paper" else "spheroid"
    if wall_shape not in WALL_SHAPES:
        raise ParameterError("wall_shape", wall_shape, "'spheroid', 'beads' or None")
    if contact == "paper" and wall_shape != "beads":
        raise ParameterError(
            "wall_shape", wall_shape, "'beads' with contact='paper' (eq. 18-22 act on beads)"
        )
    gap = 0.0 if deposition is None else deposition.contact_gap
    if gap > 0.0:  # the true shape's exact gaps, below the contact rows' reach
        if wall_shape != "spheroid":
            raise ParameterError(
                "deposition.contact_gap", gap, "0 with wall_shape='beads' (it needs the spheroid)"
            )
        from .shape_projection import REACH

        check_range("deposition.contact_gap", gap, 0.0, REACH * min(shape.a, shape.b),
                    hi_open=True, unit="m")  # fmt: skip
    return wall_shape


def _contact_integration(value, m, wall_shape):
    """True for constrained rates (see ``simulate``'s ``contact_integration``)."""
    can = m != dyn.INERTIAL and wall_shape == "spheroid"
    if value is None:
        return can
    if value not in ("constrained", "split"):
        raise ParameterError("contact_integration", value, "'constrained', 'split' or None")
    if value == "constrained" and not can:
        raise ParameterError(
            "contact_integration",
            value,
            "'split' with the inertial model or wall_shape='beads' (constrained rates are "
            "those of the overdamped model on the true shape)",
        )
    return value == "constrained"


def _wall_record(walls, flow, voxels=True):
    """The wall record (:mod:`tracker.wall_protocol`) of ``walls``: None, an analytic wall
    set (``kernel()``), or ``"field"`` for a FlowField's own walls (with its clearance voxels
    when ``voxels``: only the bead rule reads them)."""
    if walls is None:
        return None
    if isinstance(walls, str):
        if walls == "design":
            from .lattice_walls import DesignWalls

            return DesignWalls(flow).kernel()
        if walls != "field" or not callable(getattr(flow, "wall_kernel", None)):
            raise ParameterError(
                "walls",
                walls,
                "a tracker.walls wall set, 'field' for a FlowField's own walls, or 'design' "
                "for a LatticeField's designed posts",
            )
        rec = flow.wall_kernel(voxels=voxels)
        if rec is None:
            raise ParameterError("walls", "'field'", "a FlowField with wall triangles")
        return rec
    rec = walls.kernel() if callable(getattr(walls, "kernel", None)) else None
    if not is_wall_record(rec):
        raise ParameterError(
            "walls",
            type(walls).__name__,
            "a tracker.walls wall set, or 'field' for a FlowField's own walls",
        )
    return rec


def _refuse_for_scipy(integrator, walls):
    """scipy's integrators see only the flow: walls are refused by name, never ignored
    (deposition, near-wall terms and the paper's rule all need walls, checked before)."""
    if walls is not None:
        raise ParameterError(
            "walls",
            walls,
            f"None with integrator={integrator!r} (scipy's methods do not see walls or "
            "contacts); use a compiled integrator (dopri5, rodas4, ros_nr, rk4, euler)",
        )
