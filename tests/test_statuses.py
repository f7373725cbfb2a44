"""The tracker's failure statuses ``nonfinite`` and ``step_underflow``: driven by flows made to
produce them, each run ends with its status at the time it stopped, and what it computed
before stopping (the saves, the final state) is kept, unchanged by the stop.

The flows are compiled records of the flow protocol (:mod:`tracker.testing`, one record class
for both, one compilation of the driver; in the package because numba's cache must be able to
import it):

- ``kind 0``, a point sink, ``u = -k x / |x|^3``: a cell on its way in reaches the origin
  in the finite time ``T = |x0|^3 / (3 k)``, where the speed diverges; an adaptive method's
  steps shrink with ``T - t`` to nothing (``step_underflow``);
- ``kind 1``, uniform ``u = (U, 0, 0)`` with NaN from ``x = x_nan`` on (a corrupt field):
  the trial steps into it are non-finite (``nonfinite``).
"""

import math

import numpy as np

from tracker import Cells, CellShape, Physics, simulate
from tracker.dynamics import OVERDAMPED
from tracker.flows import SimpleShear
from tracker.stability import fastest_relaxation
from tracker.testing import StatusFlow

UM = 1e-6


SPHERE = CellShape(a=0.5 * UM, beta=1.0)


def _prefix_is_kept(res, flow, cells, **kw):
    """The saves before the stop are those of a run that ends at the last of them ('done'):
    the stop changed nothing computed before it."""
    ok = np.isfinite(res.position[0, :, 0])
    assert ok[0], "the saves before the stop were dropped"
    k = int(np.nonzero(ok)[0][-1])
    assert np.all(ok[: k + 1]) and not np.any(ok[k + 1 :])  # NaN only after the stop
    assert res.t[k] <= res.t_final[0] < res.t[k + 1]
    pre = simulate(flow, cells, res.t[k], **kw)
    assert pre.status_names == ["done"]
    for name in ("position", "quaternion"):
        np.testing.assert_array_equal(getattr(pre, name)[0], getattr(res, name)[0, : k + 1])
    return k


def test_cell_sucked_into_a_point_sink_ends_step_underflow():
    """dx/dt = -k / x^2 on the x axis: z = x^3 = z0 - 3 k t, at the sink at T = z0 / (3 k).
    The adaptive steps shrink with T - t until shorter than 1e-14 t (the resolution of t):
    'step_underflow', at the sink and at T.

    Tolerances from rtol: an accepted step's local error in x is at most sqrt(7) rtol
    (a + x) (the RMS error norm over 7 components, atol = rtol relative to a). In z the ODE
    is z' = -3k, which carries local errors unchanged: after N steps |dz| <= 3 N sqrt(7)
    rtol (1 + a / x0) z0 =: eps_z z0. So t_final / T - 1 is within eps_z (+ (x_f / x0)^3,
    the time left from the final position), and the saves' relative error in x,
    dz / (3 z), within eps_z z0 / (3 z)."""
    x0, k, rtol = 10 * UM, 1e-14, 1e-8  # 1e-4 m/s at x0; T = 1/30 s
    T = x0**3 / (3 * k)
    flow = StatusFlow(0, k)
    cells = Cells.single((x0, 0, 0), (1, 0, 0), SPHERE)
    kw = dict(rtol=rtol, save_every=T / 20.5, physics=Physics.none())
    res = simulate(flow, cells, 2 * T, **kw)
    assert res.status_names == ["step_underflow"]
    n_steps = res.stats["per_cell"][0, 0]
    eps_z = 3 * n_steps * math.sqrt(7) * rtol * (1 + SPHERE.a / x0)
    xf = res.final_position[0, 0]
    assert 0 <= xf < 1e-3 * x0  # at the sink
    assert abs(res.t_final[0] / T - 1) <= eps_z + (xf / x0) ** 3, res.t_final[0] / T - 1
    k_last = _prefix_is_kept(res, flow, cells, **kw)
    assert k_last == 20  # saves at 0, T/20.5, ..., 20 T/20.5 before the stop, none after
    t = res.t[: k_last + 1]
    z = x0**3 - 3 * k * t
    rel = res.position[0, : k_last + 1, 0] / np.cbrt(z) - 1
    assert np.all(np.abs(rel) <= eps_z * x0**3 / (3 * z)), rel


def test_flow_turning_nan_ends_nonfinite_where_it_turns():
    """Uniform 1e-4 m/s up to x_nan = 2.1 um, NaN beyond: the cell arrives at t = x_nan / U;
    trial steps across are cut (a quarter each) until shorter than 1e-6 h0 (h0 the first
    step): the run ends 'nonfinite' at most that short step from x_nan. (Only while
    1e-6 h0 > 1e-14 t: the same stop with the inertial model, h0 = tau / 10, reached at
    t = 0.5 s, reads 'step_underflow': left to the driver's owners.)"""
    U, x_nan = 1e-4, 2.1 * UM
    flow = StatusFlow(1, U, x_nan)
    cells = Cells.single((0, 0, 0), (1, 0, 0), SPHERE)
    kw = dict(rtol=1e-8, save_every=2e-3, physics=Physics.none())
    res = simulate(flow, cells, 0.05, **kw)
    assert res.status_names == ["nonfinite"]
    h0 = cells.initial_step(OVERDAMPED, *cells.flow_scales(flow), 0.05)
    assert x_nan / U - 1e-6 * h0 <= res.t_final[0] <= x_nan / U
    assert x_nan - 1e-6 * h0 * U <= res.final_position[0, 0] < x_nan
    k = _prefix_is_kept(res, flow, cells, **kw)
    assert k == 10  # saves at 0, 2, ..., 20 ms; the cell reaches x_nan at 21 ms
    np.testing.assert_allclose(res.position[0, : k + 1, 0], U * res.t[: k + 1], rtol=1e-12)


def test_rosenbrock_step_into_a_nan_flow_ends_nonfinite():
    """RODAS4's Jacobian in the NaN region is not finite: the trial is non-finite, as an
    explicit method's (it raised numpy's LinAlgError out of simulate); the saves before the
    NaN region are kept."""
    U, x_nan = 1e-4, 2.1 * UM
    flow = StatusFlow(1, U, x_nan)
    cells = Cells.single((0, 0, 0), (1, 0, 0), SPHERE)
    kw = dict(rtol=1e-8, save_every=2e-3, physics=Physics.none(), integrator="rodas4")
    res = simulate(flow, cells, 0.05, **kw)
    assert res.status_names == ["nonfinite"]
    assert res.t_final[0] <= x_nan / U and res.final_position[0, 0] < x_nan
    k = _prefix_is_kept(res, flow, cells, **kw)
    assert k == 10
    np.testing.assert_allclose(res.position[0, : k + 1, 0], U * res.t[: k + 1], rtol=1e-12)


def test_fixed_step_beyond_the_stability_limit_ends_nonfinite():
    """RK4 at dt = 2.9 tau_min on the inertial model (limit 2.785): the spin mode grows by
    |R(-2.9)| = 1.19 a step until the state overflows; the run ends 'nonfinite' after a
    whole number of steps, its saves (one a step) and its final state those of the same
    steps in a run that stops before the blow-up."""
    shape = CellShape(beta=4.0)
    dt = 2.9 * fastest_relaxation(shape)
    cells = Cells(np.array([[0, 1 * UM, 0]]), np.array([[1.0, 0.3, 0.2]]), shape)
    kw = dict(model="inertial", integrator="rk4", dt=dt, save_every=dt)
    kw["physics"] = Physics.none()
    flow = SimpleShear(100.0)
    res = simulate(flow, cells, 4000 * dt, **kw)
    assert res.status_names == ["nonfinite"]
    k = _prefix_is_kept(res, flow, cells, **kw)
    assert res.t_final[0] == res.t[k] and 10 < k < 4000  # stopped after step k
    w = np.linalg.norm(res.angular_velocity[0, : k + 1], axis=1)
    assert w[k] > 1e3 * w[10]  # growing before the stop: the instability, not a stray NaN
    # the final state is the state after the last finite step
    np.testing.assert_array_equal(res.final_position[0], res.position[0, k])
    np.testing.assert_array_equal(res.final_orientation[0], res.orientation[0, k])
