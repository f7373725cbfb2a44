"""Explicit integrators on the inertial model fail where linear stability theory says: at
dt / tau_min = 2 (Euler) and 2.785 (RK4), tau_min the spin relaxation about the symmetry
axis (issue 6, acceptance 2: within 2 %)."""

import pytest

from tracker import CellShape
from tracker.stability import THEORY, explicit_threshold, fastest_relaxation


def test_fastest_mode_is_the_spin_about_the_symmetry_axis():
    shape = CellShape(beta=4.0)
    tau = fastest_relaxation(shape)
    assert tau == pytest.approx(shape.rotational_relaxation_times()[1])
    # the spin about the axis: about 2.7e-8 s, below the translational ~1.3e-7 s
    assert 2.5e-8 < tau < 3e-8
    assert tau < shape.translational_relaxation_times().min() / 4


@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_measured_stability_limit_matches_theory(method):
    r = explicit_threshold(method)
    # 20,000 steps: just above the limit the error grows as |R|^n, so the measured limit
    # sits slightly above theory by ~ln(blow-up range)/n relative, far inside 2 %
    assert r == pytest.approx(THEORY[method], rel=0.02), r


def test_fixed_steps_landing_on_save_times_end_done():
    """Roundoff can leave a last step to a save time of ~1e-14 t: that is a landing, not a
    step-size underflow (this run used to end 'step_underflow')."""
    import numpy as np

    from tracker import Cells, Physics, simulate
    from tracker.flows import SimpleShear

    shape = CellShape(beta=4.0)
    dt = 2.76 * fastest_relaxation(shape)
    T = 20_000 * dt
    res = simulate(
        SimpleShear(100.0),
        Cells(np.zeros((1, 3)), np.array([[1.0, 0.3, 0.2]]), shape),
        T,
        model="inertial",
        integrator="rk4",
        dt=dt,
        save_every=T / 10,
        physics=Physics.none(),
    )
    assert res.status_names[0] == "done"
    assert res.t_final[0] == pytest.approx(T)


@pytest.mark.parametrize("method", ["rodas4", "ros_nr", "dopri5"])
def test_tolerance_extremes_end_cleanly(method):
    """rtol 1e-2 and 1e-12 on Jeffery orbits (issue 6). At 1e-2 a trial step used to be so
    long that its error estimate was NaN, which the controller accepted; the quaternion then
    overflowed (a ZeroDivisionError inside the kernel). At 1e-12 the orbit is exact to the
    accumulated local errors: the orbit is neutrally stable, so the error grows at most
    linearly, |error| <= steps * rtol (radians)."""
    import math

    import numpy as np
    from scipy.linalg import expm

    from tracker import Cells, Physics, simulate
    from tracker.flows import SimpleShear

    beta, rate = 4.0, 1000.0
    T = 1.25 * 2 * math.pi * (beta + 1 / beta) / rate
    p0 = np.array([[np.cos(0.6), np.sin(0.6), 0.0], [0.8, 0.5, 0.3], [-0.5, 0.3, 0.8]])
    lam = (beta**2 - 1) / (beta**2 + 1)
    A = np.array([[0.0, rate / 2 * (1 + lam), 0], [rate / 2 * (lam - 1), 0, 0], [0, 0, 0]])
    q = p0 @ expm(T * A).T  # Jeffery: the axis is the normalised solution of q' = A q
    exact = q / np.linalg.norm(q, axis=1, keepdims=True)
    cells = Cells(np.zeros((3, 3)), p0, CellShape(beta=beta))
    for rtol in (1e-2, 1e-12):
        res = simulate(
            SimpleShear(rate),
            cells,
            T,
            integrator=method,
            rtol=rtol,
            physics=Physics.none(),
            save_every=T,
        )
        assert res.status_names == ["done"] * 3
        assert np.allclose(np.linalg.norm(res.quaternion[:, -1], axis=1), 1.0, atol=1e-12)
        p = res.orientation[:, -1]
        err = np.arctan2(np.linalg.norm(np.cross(p, exact), axis=1), np.abs((p * exact).sum(1)))
        if rtol == 1e-12:
            steps = res.stats["per_cell"][:, 0]
            assert np.all(err <= steps * rtol), (err, steps)
