"""Model selection from a scene's dimensionless numbers (issue 6, part 3)."""

import math

import pytest

from flowfem.errors import ParameterError
from tracker import CellShape, Fluid
from tracker.selection import select_model


def test_ecoli_in_a_post_array_is_overdamped_brownian_with_gravity():
    c = select_model(CellShape(beta=4.0), speed=5e-3, length=4e-6, height=10e-6, path_length=280e-6)
    assert c.model == "overdamped" and c.numbers["stokes"] < 1e-3
    assert c.brownian is True  # ~0.2 um and ~6 deg over the 56 ms transit
    # it settles only ~4e-3 um, but into fluid slower by 2000 1/s x that: a 0.2 um lag
    assert c.errors["settling_um"] < 0.01 < 0.1 < c.errors["settling_lag_um"]
    assert c.physics_gravity and not c.sphere_ok
    assert "St = " in str(c)


def test_a_scene_with_large_stokes_number_selects_the_inertial_model():
    bead = CellShape(a=5e-6, beta=1.0, density=2500.0)
    c = select_model(bead, speed=1.0, length=10e-6, height=50e-6, path_length=1e-3)
    assert c.numbers["stokes"] >= 1e-2
    assert c.model == "inertial" and c.sphere_ok and c.brownian is False
    assert any("Re_p" in w for w in c.warnings)


def test_brownian_estimate_is_stokes_einstein_for_a_sphere():
    fluid = Fluid()
    a, T = 0.5e-6, 2.0
    c = select_model(
        CellShape(a=a, beta=1.0), speed=1e-6, length=1e-6, height=10e-6, transit_time=T
    )
    D = fluid.thermal_energy / (6 * math.pi * fluid.viscosity * a)
    # the 3D RMS displacement, a norm like the other estimates: sqrt(3 x 2 D T)
    assert c.errors["brownian_t_um"] == pytest.approx(math.sqrt(6 * D * T) / 1e-6, rel=1e-6)
    # the axis' two rotational degrees of freedom: sqrt(2 x 2 D_r T) rad
    Dr = fluid.thermal_energy / (8 * math.pi * fluid.viscosity * a**3)
    assert c.errors["brownian_r_deg"] == pytest.approx(math.degrees(math.sqrt(4 * Dr * T)), 1e-6)
    # Stokes settling v = (rho_p - rho_f) g (4/3 pi a^3) / (6 pi mu a): 0.05 um in 2 s
    v = (1040.0 - fluid.density) * 9.80665 * (4 / 3 * math.pi * a**3) / (6 * math.pi * 8.88e-4 * a)
    assert c.errors["settling_um"] == pytest.approx(v * T / 1e-6, rel=1e-6)
    assert not c.physics_gravity  # below the 0.1 um tolerance
    with pytest.raises(ParameterError, match="speed"):
        select_model(CellShape(), speed=-1.0, length=1e-6, height=1e-5)


def test_selected_model_stays_within_its_estimate_in_a_post_array():
    """Issue 6, acceptance 3, on the circular-post case cut to 4 rows (beta = 4, 3 cells,
    15 ms; ``benchmarks/charts/model_selection.py`` runs every case in full): the
    overdamped model chosen for E. coli differs from the paper's full inertial model by less
    than its stated estimate before the first contact. The estimate is twice the first-order
    inertial shift along the path. That shift is the claim of docs/speed_accuracy.md: it matches
    the measured difference to 0.98-1.17x over the ten groups of the paper's cases (read here
    from their stored run, ``docs/charts/model_selection.json``), and this reduced run must lie
    in the same band. (First-order theory leaves O(St) ~ 1e-3 of the shift out; the band is
    what the integration of two paths 1e-3 um apart adds, measured.) A factor error in either
    the lag or the rotational term moves the ratio out of it."""
    import json
    from pathlib import Path

    from cases import load_case
    from cases.model_check import check, within

    stored = json.loads(
        (Path(__file__).parent.parent / "docs/charts/model_selection.json").read_text()
    )["rows"]
    ratios = [r["diff_um_before_contact"] / r["predicted_um"] for r in stored]
    assert len(ratios) == 10

    case = load_case("posts_circular", overrides={"layout": {"n_rows": 4, "n_posts": 4}})
    (row,) = check(case, count=3, t_end=0.015, groups=["beta = 4"])
    assert row["selected"] == "overdamped"
    assert within(row), row
    # the prediction is first-order theory, not a loose cap: in the band the full cases measured
    ratio = row["diff_um_before_contact"] / row["predicted_um"]
    assert min(ratios) <= ratio <= max(ratios), (ratio, min(ratios), max(ratios))
    # the dimensionless 2 tau_d U ignores the strain near posts: here it underestimates
    assert not row["pressure_gradient"]
    assert row["bound_um"] < row["diff_um_before_contact"]


def test_relaxation_times_follow_the_given_fluid():
    """The Stokes number and the inertia error scale with m / (mu ...): a fluid of 10 % more
    viscosity shortens the relaxation time by 1/1.1 (it was computed with the default fluid
    whatever was given)."""
    shape = CellShape(beta=4.0)
    kw = dict(speed=5e-3, length=4e-6, height=10e-6, path_length=280e-6)
    base = select_model(shape, fluid=Fluid(viscosity=8.88e-4), **kw)
    thick = select_model(shape, fluid=Fluid(viscosity=1.1 * 8.88e-4), **kw)
    ratio = thick.numbers["relaxation_time_s"] / base.numbers["relaxation_time_s"]
    assert ratio == pytest.approx(1 / 1.1, rel=1e-12)
    assert thick.numbers["stokes"] / base.numbers["stokes"] == pytest.approx(1 / 1.1, rel=1e-12)
    assert thick.errors["inertia_deg"] / base.errors["inertia_deg"] == pytest.approx(
        1 / 1.1, rel=1e-12
    )


def test_the_inertia_estimate_uses_the_given_fluid_for_rotation():
    """A tumbling rod in shear: its axis lag ``tau_r * d(omega)/dt`` scales with the
    rotational relaxation time, ``1 / mu`` (the rotational part used the default fluid)."""
    import numpy as np

    from tracker.flows import SimpleShear
    from tracker.inertia_estimate import inertia_shift

    shape, flow = CellShape(beta=4.0), SimpleShear(rate=200.0)
    t = np.linspace(0.0, 0.05, 2001)
    x = np.zeros((len(t), 3))
    ang = 0.3 + 20.0 * t  # any smooth turning of the axis in the shear plane
    p = np.column_stack([np.cos(ang), np.sin(ang), np.zeros(len(t))])
    runs = [
        inertia_shift(flow, t, x, p, shape, Fluid(viscosity=mu), inertia=True)[1]
        for mu in (8.88e-4, 1.1 * 8.88e-4)
    ]
    assert runs[0].max() > 0
    assert runs[1].max() / runs[0].max() == pytest.approx(1 / 1.1, rel=1e-6)


def test_fluid_acceleration_term_is_switched_on_when_its_lag_exceeds_the_tolerance():
    """The overdamped model without its fluid-acceleration term trails the inertial cell by
    up to ``2 tau_d U`` (``tau_d = tau (1 - m_f / m_p)``); with it (the consistent form) by
    the second order ``2 tau tau_d U gamma`` only."""
    shape, fluid = CellShape(beta=4.0), Fluid()
    tau = shape.translational_relaxation_times(fluid).max()
    tau_d = tau * (1 - shape.displaced_fluid_mass(fluid) / shape.mass)
    kw = dict(length=4e-6, height=10e-6, path_length=280e-6)
    slow = select_model(shape, speed=5e-3, **kw)
    assert slow.errors["fluid_acceleration_um"] == pytest.approx(2 * tau_d * 5e-3 / 1e-6, 1e-12)
    assert not slow.physics_pressure_gradient
    assert slow.errors["inertia_um"] == pytest.approx(
        slow.errors["fluid_acceleration_um"] * tau * slow.numbers["shear_rate_1_s"], rel=1e-12
    )
    fast = select_model(shape, speed=2.0, **kw)  # 2 tau_d U = 0.027 um at 2 m/s
    tol = 0.5 * fast.errors["fluid_acceleration_um"]
    assert select_model(shape, speed=2.0, tol_um=tol, **kw).physics_pressure_gradient


def test_axis_estimate_includes_the_spin_terms():
    """A beta = 4 rod in a tilted Jeffery orbit of a 1000 1/s shear, 0.1 s (about 4 orbits):
    the inertial model's axis parts from the overdamped one's mostly through the spin terms
    of :mod:`tracker.inertia_estimate` (eq. 10's gyroscopic torque and the turning spin
    axis). With them the first-order estimate is within 15 % of the measured difference
    (the rest: the estimate's explicit update, dt gamma = 0.025, and the inertial start at
    omega = 0); without them it is 1.45x too large."""
    import numpy as np

    from tracker import Cells, Physics, simulate
    from tracker.flows import SimpleShear
    from tracker.inertia_estimate import inertia_shift

    shape, fluid, flow = CellShape(beta=4.0), Fluid(), SimpleShear(1000.0)
    p0 = np.array([[1.0, 0.2, 0.5]]) / np.linalg.norm([1.0, 0.2, 0.5])
    cells = Cells(np.zeros((1, 3)), p0, shape)
    T, phys = 0.1, Physics.none()
    kw = dict(rtol=1e-11, save_every=T / 4000, physics=phys)
    od = simulate(flow, cells, T, **kw)
    full = simulate(flow, cells, T, model="inertial", integrator="rodas4", **kw)
    p, q = od.orientation[0], full.orientation[0]
    measured = np.degrees(
        np.arctan2(np.linalg.norm(np.cross(p, q), axis=1), np.abs((p * q).sum(1)))
    )
    _, pred = inertia_shift(flow, od.t, od.position[0], p, shape, fluid, physics=phys)
    assert pred.max() / measured.max() == pytest.approx(1.0, abs=0.15)
    # the drift accumulates: the lag alone is bounded by 2 tau_r gamma, exceeded here
    tau_r = shape.rotational_relaxation_times(fluid).max()
    assert measured.max() > math.degrees(2 * tau_r * 1000.0)
