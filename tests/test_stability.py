"""Explicit integrators on the inertial model fail where linear stability theory says: at
dt / tau_min = 2 (Euler) and 2.785 (RK4), tau_min the spin relaxation about the symmetry
axis (issue 6, acceptance 2: within 2 %; tested to the measurement's own accuracy)."""

import math

import pytest

from tracker import CellShape
from tracker.stability import THEORY, explicit_threshold, fastest_relaxation, growth


def test_fastest_mode_is_the_spin_about_the_symmetry_axis():
    shape = CellShape(beta=4.0)
    tau = fastest_relaxation(shape)
    assert tau == pytest.approx(shape.rotational_relaxation_times()[1])
    # the spin about the axis: about 2.7e-8 s, below the translational ~1.3e-7 s
    assert 2.5e-8 < tau < 3e-8
    assert tau < shape.translational_relaxation_times().min() / 4


# d|R|/dr at the limit r* of the stability function R(-r) (|R(-r*)| = 1): Euler
# |R| = r - 1, slope 1; RK4 R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 = +1 at z* = -r*, slope
# -R'(z*) = -(1 + z* + z*^2/2 + z*^3/6)
def _slope(method):
    z = -THEORY[method]
    return 1.0 if method == "euler" else -(1 + z + z**2 / 2 + z**3 / 6)


@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_measured_stability_limit_matches_theory(method):
    """The measured limit against theory, to the accuracy of the measurement itself.

    A run of n = 20,000 steps counts as unstable when max |omega| / shear passes
    ``blowup`` = 1e3. The spin mode starts with about the amplitude g0 of the stable
    response (omega starts at 0), so it must grow by B = blowup / g0: at a ratio r above
    r* it grows as |R|^n, with ln|R| = s (r - r*) (s = d|R|/dr at r*), so the measured
    limit is above theory by delta = ln(B) / (n s r*) (relative; Euler ~2.2e-4, RK4
    ~1.1e-4). The bisection (rtol 1e-3) returns the midpoint of a bracket of relative
    width <= rtol around the measured limit: +-rtol/2. The mode's initial amplitude is
    known only roughly: allowed within a factor sqrt(B) of g0, i.e. +-delta/2. Window:
    delta +- (rtol/2 + delta/2), about 20 times tighter than the 2 % of issue 6's
    acceptance (an error of 0.1 % in tau_min or in a stability polynomial fails it)."""
    n, blowup, rtol = 20_000, 1e3, 1e-3
    shape = CellShape(beta=4.0)
    g0, status = growth(method, shape, 1.0, n_steps=100)
    assert status == "done" and 0 < g0 < 1
    r = explicit_threshold(method, shape, n_steps=n, rtol=rtol, blowup=blowup)
    delta = math.log(blowup / g0) / (n * _slope(method) * THEORY[method])
    assert abs(r / THEORY[method] - 1 - delta) <= rtol / 2 + delta / 2, (r, delta)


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
