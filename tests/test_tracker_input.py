"""Bad input to the tracker raises ParameterError naming the parameter; cells that leave the
flow end with status "outside" (not an exception), and the summary says why."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flowfem.errors import ParameterError
from tracker import Cells, CellShape, Fluid, Physics, simulate
from tracker.flows import DuctFlow, PlanePoiseuille, Quiescent, SimpleShear
from tracker.result import STATUS_ADVICE, STATUS_NAMES

SHAPE = CellShape(a=0.5e-6, beta=4.0)
ONE = Cells.single((0.0, 1e-6, 0.0), (1.0, 0.0, 0.0), SHAPE)
SHEAR = SimpleShear(100.0)


def expect_parameter_error(name: str, fn, *fragments: str) -> ParameterError:
    """``fn()`` raises ParameterError for ``name`` with a "name = ...: must be" message."""
    with pytest.raises(ParameterError) as info:
        fn()
    err = info.value
    assert isinstance(err, ValueError)
    assert err.name == name or err.name.endswith("." + name), (err.name, name)
    msg = str(err)
    assert msg.startswith(f"{err.name} = "), msg
    assert "must be" in msg, msg
    for f in fragments:
        assert f in msg, (f, msg)
    return err


def run(**kw):
    args = dict(flow=SHEAR, cells=ONE, t_end=1e-3)
    args.update(kw)
    return simulate(args.pop("flow"), args.pop("cells"), args.pop("t_end"), **args)


# --- shape, fluid, physics ----------------------------------------------------------------
@pytest.mark.parametrize("a", [0.0, -1e-6, math.nan, math.inf, "big"])
def test_bad_semi_axis(a):
    expect_parameter_error("a", lambda: CellShape(a=a))


@pytest.mark.parametrize("beta", [0.0, -2.0, math.nan])
def test_bad_aspect_ratio(beta):
    expect_parameter_error("beta", lambda: CellShape(beta=beta))


def test_bad_density_and_fluid():
    expect_parameter_error("density", lambda: CellShape(density=0.0))
    expect_parameter_error("viscosity", lambda: Fluid(viscosity=-1e-3))
    expect_parameter_error("temperature", lambda: Fluid(temperature=0.0))
    expect_parameter_error("g", lambda: Physics(g=(0.0, 9.81)))
    expect_parameter_error("g", lambda: Physics(g=(0.0, 0.0, math.nan)))


# --- cells --------------------------------------------------------------------------------
def test_nan_position():
    x = np.zeros((3, 3))
    x[1, 2] = math.nan
    expect_parameter_error("positions", lambda: Cells(x, np.ones((3, 3)), SHAPE))
    x[1, 2] = math.inf
    expect_parameter_error("positions", lambda: Cells(x, np.ones((3, 3)), SHAPE))


def test_zero_length_or_nan_orientation():
    p = np.ones((3, 3))
    p[2] = 0.0
    expect_parameter_error("orientations", lambda: Cells(np.zeros((3, 3)), p, SHAPE))
    p[2] = (1.0, math.nan, 0.0)
    expect_parameter_error("orientations", lambda: Cells(np.zeros((3, 3)), p, SHAPE))


def test_inconsistent_shapes():
    expect_parameter_error(
        "orientations", lambda: Cells(np.zeros((4, 3)), np.ones((3, 3)), SHAPE), "(4, 3)"
    )
    expect_parameter_error("positions", lambda: Cells(np.zeros((4, 2)), np.ones((4, 2)), SHAPE))
    expect_parameter_error(
        "velocities",
        lambda: Cells(np.zeros((2, 3)), np.ones((2, 3)), SHAPE, velocities=np.zeros((3, 3))),
    )


def test_shape_must_be_a_cellshape():
    expect_parameter_error("shape", lambda: Cells(np.zeros((1, 3)), np.ones((1, 3)), 0.5e-6))


def test_cells_must_be_cells():
    expect_parameter_error("cells", lambda: simulate(SHEAR, np.zeros((1, 3)), 1e-3))


# --- simulate() arguments -----------------------------------------------------------------
@pytest.mark.parametrize("t_end", [0.0, -1.0, math.nan, math.inf])
def test_bad_t_end(t_end):
    expect_parameter_error("t_end", lambda: run(t_end=t_end))


def test_unknown_integrator_lists_the_choices():
    err = expect_parameter_error("integrator", lambda: run(integrator="rk5"))
    for known in ("rodas4", "dopri5", "rk4", "radau"):
        assert known in str(err)


def test_unknown_model():
    expect_parameter_error("model", lambda: run(model="stokesian"), "overdamped", "inertial")


@pytest.mark.parametrize("rtol", [0.0, -1e-6, 1.0, 2.0, math.nan])
def test_bad_rtol(rtol):
    expect_parameter_error("rtol", lambda: run(rtol=rtol))


@pytest.mark.parametrize("atol", [0.0, -1e-9, math.nan])
def test_bad_atol(atol):
    expect_parameter_error("atol", lambda: run(atol=atol))


@pytest.mark.parametrize("integrator", ["rk4", "euler", "euler_maruyama"])
def test_fixed_step_method_needs_dt(integrator):
    expect_parameter_error("dt", lambda: run(integrator=integrator), integrator)
    expect_parameter_error("dt", lambda: run(integrator=integrator, dt=0.0))
    expect_parameter_error("dt", lambda: run(integrator=integrator, dt=-1e-4))


@pytest.mark.parametrize("integrator", [None, "dopri5", "rodas4"])
def test_brownian_needs_dt(integrator):
    kw = dict(brownian=True, physics=Physics.none())
    if integrator == "rodas4":
        kw["model"] = "inertial"
    expect_parameter_error("dt", lambda: run(integrator=integrator, **kw), "Brownian")


def test_bad_brownian_choice_and_scipy_brownian():
    expect_parameter_error("brownian", lambda: run(brownian="both", dt=1e-4))
    expect_parameter_error("integrator", lambda: run(integrator="radau", brownian=True, dt=1e-4))


def test_other_bad_arguments():
    expect_parameter_error("save_every", lambda: run(save_every=0.0))
    expect_parameter_error("max_step", lambda: run(max_step=-1.0))
    expect_parameter_error("max_steps", lambda: run(max_steps=0))


@pytest.mark.parametrize("model", ["inertial", "overdamped"])
def test_cell_outside_the_field(model):
    flow = PlanePoiseuille(u_max=1e-3, h=20e-6)
    x = np.array([[0, 0, 5e-6], [0, 0, 10e-6], [0, 0, 25e-6]])  # row 2: z > h
    cells = Cells(x, np.ones((3, 3)), SHAPE)
    expect_parameter_error("positions", lambda: run(flow=flow, cells=cells, model=model), "row 2")
    x[2, 2] = -1e-6  # below the floor
    cells = Cells(x, np.ones((3, 3)), SHAPE)
    expect_parameter_error("positions", lambda: run(flow=flow, cells=cells, model=model), "row 2")


class PythonShear:
    """A flow with velocity/gradient but no compiled kernel (scipy path only); NaN beyond
    ``|y| > y_max`` (outside its domain)."""

    def __init__(self, rate=100.0, y_max=math.inf):
        self.rate, self.y_max = rate, y_max

    def velocity(self, x):
        x = np.atleast_2d(x)
        u = np.zeros_like(x)
        u[:, 0] = self.rate * x[:, 1]
        u[np.abs(x[:, 1]) > self.y_max] = math.nan
        return u

    def gradient(self, x):
        x = np.atleast_2d(x)
        G = np.zeros((len(x), 3, 3))
        G[:, 0, 1] = self.rate
        G[np.abs(x[:, 1]) > self.y_max] = math.nan
        return G


@pytest.mark.parametrize("integrator", ["rodas4", "dopri5", "rk4"])
def test_flow_without_kernel_needs_a_scipy_method(integrator):
    err = expect_parameter_error(
        "integrator", lambda: run(flow=PythonShear(), integrator=integrator, dt=1e-4)
    )
    assert "radau" in str(err)


def test_flow_without_kernel_runs_through_scipy():
    res = run(flow=PythonShear(), integrator="radau", rtol=1e-8, t_end=0.05, save_every=0.05)
    ref = run(flow=SHEAR, integrator="dopri5", rtol=1e-10, t_end=0.05, save_every=0.05)
    assert np.all(res.status == 1), res.summary()
    np.testing.assert_allclose(res.orientation[:, -1], ref.orientation[:, -1], atol=1e-6)


# --- cells leaving the domain -------------------------------------------------------------
# A cell 1.5 um from the side wall y = W of a duct, pushed towards it by a strong body force
# along +y: it reaches the wall after d / v with the buoyant drift v = (m_p - m_f) g / (pi mu a
# K), K between K22 (along the axis) and K11 (across): the exit time is bracketed by the two.
DUCT = DuctFlow(flow_rate=1.667e-12, width=80e-6, height=20e-6)
G_SIDE = 1e4  # m/s^2
GAP = 1.5e-6


def _exit_time_bounds(fluid=None):
    fluid = fluid or Fluid()
    dm = SHAPE.mass - SHAPE.displaced_fluid_mass(fluid)
    v = dm * G_SIDE / SHAPE.translational_resistance(fluid)  # per body axis
    return GAP / v.max(), GAP / v.min()


def _duct_cells():
    x = np.array([[10e-6, DUCT.W - GAP, DUCT.H / 2], [10e-6, DUCT.W / 2, DUCT.H / 2]])
    return Cells(x, np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]), SHAPE)


@pytest.mark.parametrize(
    "model, integrator, dt",
    [
        ("overdamped", "dopri5", None),
        ("overdamped", "rk4", 2e-4),
        ("overdamped", "euler", 2e-4),
        ("inertial", "rodas4", None),
        ("inertial", "ros_nr", None),
        ("overdamped", "radau", None),
    ],
)
def test_cell_leaving_a_duct_ends_outside(model, integrator, dt):
    t_end = 0.1
    lo, hi = _exit_time_bounds()
    assert hi < t_end
    res = simulate(
        DUCT,
        _duct_cells(),
        t_end,
        model=model,
        integrator=integrator,
        dt=dt,
        rtol=1e-6,
        save_every=2e-3,
        physics=Physics(g=(0.0, G_SIDE, 0.0)),
    )
    assert list(res.status) == [2, 1], res.summary()
    assert res.status_names == [STATUS_NAMES[2], STATUS_NAMES[1]]
    assert res.status_names[0] == "outside"
    # the exit time: within the drift bracket (less the fixed step's resolution)
    step = dt or 0.0
    assert lo - step <= res.t_final[0] <= hi + step, (res.t_final[0], lo, hi)
    assert res.t_final[1] == pytest.approx(t_end)
    # saved samples: finite and inside before the exit, NaN after it
    before = res.t < res.t_final[0] - 1e-12
    after = res.t > res.t_final[0] + 1e-12
    if integrator != "radau":  # scipy's path drops the trajectory of an exit: see below
        assert np.all(np.isfinite(res.position[0, before]))
        assert np.all(res.position[0, before, 1] <= DUCT.W)
    assert np.all(np.isnan(res.position[0, after]))
    assert np.all(np.isfinite(res.position[1]))
    s = res.summary()
    assert "outside" in s and STATUS_ADVICE[2] in s, s
    assert "t_final" in STATUS_ADVICE[2]


def test_scipy_exit_keeps_the_trajectory_before_the_exit():
    res = simulate(
        DUCT,
        _duct_cells(),
        0.1,
        integrator="radau",
        rtol=1e-6,
        save_every=2e-3,
        physics=Physics(g=(0.0, G_SIDE, 0.0)),
    )
    assert res.status_names[0] == "outside"
    before = res.t < res.t_final[0] - 1e-12
    assert before.sum() > 5
    assert np.all(np.isfinite(res.position[0, before]))
    assert np.all(np.isfinite(res.final_position[0]))


def test_cell_sinking_through_the_floor_of_a_channel():
    flow = PlanePoiseuille(u_max=1e-3, h=20e-6)
    cells = Cells.single((0.0, 0.0, 1e-6), (1.0, 0.0, 0.0), SHAPE)
    res = simulate(flow, cells, 0.1, model="inertial", physics=Physics(g=(0.0, 0.0, -1e4)))
    assert res.status_names == ["outside"], res.summary()
    assert 0.0 < res.t_final[0] < 0.1
    assert STATUS_ADVICE[2] in res.summary()


def test_scipy_path_reports_outside():
    cells = Cells.single((0.0, 9e-6, 0.0), (1.0, 0.0, 0.0), SHAPE)
    res = simulate(
        PythonShear(y_max=10e-6),
        cells,
        0.1,
        integrator="radau",
        physics=Physics(g=(0.0, G_SIDE, 0.0)),
    )
    assert res.status_names == ["outside"], res.summary()
    assert STATUS_ADVICE[2] in res.summary()


def test_max_steps_status_and_advice():
    res = simulate(Quiescent(), ONE, 1.0, integrator="rk4", dt=1e-3, max_steps=10)
    assert res.status_names == ["max_steps"], res.summary()
    assert STATUS_ADVICE[3] in res.summary()
    # exactly max_steps steps are allowed (saving only at t_end: no extra save-point steps)
    ok = simulate(Quiescent(), ONE, 1e-2, integrator="rk4", dt=1e-3, max_steps=10, save_every=1e-2)
    assert ok.status_names == ["done"] and ok.ok
    assert "done" in ok.summary() and STATUS_ADVICE[3] not in ok.summary()


def test_scipy_integrator_refuses_walls_and_contact_options_by_name():
    """Before, ``integrator="radau", walls=...`` returned a path that went through the wall
    without a word (the scipy branch never looked at walls); each option is now refused."""
    from tracker import Deposition, Physics
    from tracker.walls import PlaneWall, Walls

    floor = Walls(PlaneWall((0, 0, -5e-6), (0, 0, 1)))
    cells = Cells.single((0, 0, 0), (1, 0, 0))
    for kw, name in (
        (dict(walls=floor), "walls"),
        (dict(walls=floor, physics=Physics(near_wall=True)), "walls"),
        (dict(walls=floor, deposition=Deposition(1e-6, 1e-3)), "walls"),
    ):
        with pytest.raises(ParameterError, match=f"^{name} = .*scipy's methods do not see"):
            simulate(SimpleShear(1.0), cells, 0.1, integrator="radau", **kw)


def test_explicit_noise_step_on_the_inertial_model_is_refused_beyond_its_stability_limit():
    """Euler-Maruyama (the default with Brownian motion) on the inertial model is stable only
    for dt <= 2 tau_min (tau_min the spin relaxation, eq. 10-12): above it the step is refused
    with the limit; just below it the run is finite and done."""
    from tracker.stability import fastest_relaxation

    tau = fastest_relaxation(SHAPE)
    run = lambda dt, **kw: simulate(  # noqa: E731
        SHEAR, ONE, 200 * dt, dt=dt, model="inertial", brownian=True, seed=1, **kw
    )
    err = expect_parameter_error("dt", lambda: run(2.05 * tau), "euler_maruyama", "rodas4")
    assert f"{2 * tau:.3g}" in str(err)
    expect_parameter_error("dt", lambda: run(2.9 * tau, integrator="rk4"), "rk4")
    ok = run(1.9 * tau)
    assert ok.status_names == ["done"] and np.all(np.isfinite(ok.position))
    # the implicit method takes the noise at any step (dt is its largest step)
    assert run(10 * tau, integrator="rodas4").status_names == ["done"]
