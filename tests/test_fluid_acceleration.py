"""The overdamped model's fluid-acceleration term against the inertial model (issue 17).

A sphere in solid-body rotation ``u = Omega (-y, x, 0)`` is the case with an exact answer:
the fluid acceleration is centripetal, ``Du/Dt = -Omega^2 r``, and a heavy sphere spirals
outward. In complex notation ``z = x + i y`` the inertial model (eq. 1 with F_PG =
m_f (grad u) u_p) is linear, ``m_p z'' = R (i Omega z - z') + i m_f Omega z'``
(``R = 6 pi mu a``), so its slow mode ``z ~ exp(s t)`` is the small root of
``m_p s^2 + (R - i m_f Omega) s - i R Omega = 0``. Writing ``s = i Omega + eps``,
``eps (1 + i c) + tau eps^2 = sigma_0`` with ``sigma_0 = (m_p - m_f) Omega^2 / R``,
``c = (2 m_p - m_f) Omega / R``, ``tau = m_p / R``; hence the radial growth rate
``Re s = sigma_0 (1 - c^2 - tau sigma_0 + O(St^3))``.

The consistent overdamped model, ``u_p = u_f + M (m_p - m_f)(g - Du/Dt)``, grows at exactly
``sigma_0``: it is the first order, its residual against the inertial model is second order.
The paper's form ``u_p = u_f + M m_f Du/Dt`` grows at ``-m_f Omega^2 / R``: inward.
"""

import numpy as np
import pytest

from flowfem.errors import ParameterError
from tracker import Cells, CellShape, Fluid, Physics, simulate
from tracker.flows import LinearFlow

RTOL = 1e-10


def _growth(flow, cells, t_end, **kw):
    """Radial growth rate (1/s) over the second half of the run."""
    r = simulate(flow, cells, t_end, rtol=RTOL, save_every=t_end / 10, **kw)
    assert r.status_names == ["done"]
    rad = np.linalg.norm(r.position[0, :, :2], axis=1)
    k = len(r.t) // 2
    return np.log(rad[-1] / rad[k]) / (r.t[-1] - r.t[k])


def _sphere():
    fluid, shape = Fluid(), CellShape(a=2e-6, beta=1.0, density=2000.0)
    mp, mf = shape.mass, shape.displaced_fluid_mass(fluid)
    R = mp / shape.translational_relaxation_times(fluid)[0]
    return shape, mp, mf, R


@pytest.mark.parametrize("omega", [1e4, 2e4])
def test_consistent_overdamped_drift_matches_the_inertial_model_to_second_order(omega):
    shape, mp, mf, R = _sphere()
    sigma0 = (mp - mf) * omega**2 / R
    tau, c = mp / R, (2 * mp - mf) * omega / R
    st = omega * tau  # 0.02 and 0.04
    flow = LinearFlow.solid_body_rotation(omega)
    cells = Cells(np.array([[10e-6, 0.0, 5e-6]]), np.array([[1.0, 0.0, 0.0]]), shape)
    T = 1.0 / sigma0  # one e-fold of the radius
    phys = Physics(gravity=False)
    g_in = _growth(flow, cells, T, model="inertial", integrator="rodas4", physics=phys)
    g_od = _growth(flow, cells, T, physics=phys)
    g_paper = _growth(flow, cells, T, physics=Physics(gravity=False, overdamped_inertia="paper"))

    roots = np.roots([mp, R - 1j * mf * omega, -1j * R * omega])
    exact = roots[np.argmin(np.abs(roots))].real
    # each model against its own exact rate: the integrator's tolerance (rtol 1e-10; the log
    # of the radius over one e-fold amplifies it by at most the ~10 save intervals)
    assert g_in == pytest.approx(exact, rel=100 * RTOL)
    assert g_od == pytest.approx(sigma0, rel=100 * RTOL)
    assert g_paper == pytest.approx(-mf * omega**2 / R, rel=100 * RTOL)
    # the consistent form's residual is the second-order term, not a first-order one: its
    # size is c^2 + tau sigma0 (O(St^2)) up to the O(St^3) remainder (relative O(St) < 10 %)
    residual = 1.0 - g_in / g_od
    assert residual == pytest.approx(c**2 + tau * sigma0, rel=0.1), (st, residual)
    # the paper's form is wrong at first order: opposite sign, m_f / (m_p - m_f) the size
    assert g_paper / g_od == pytest.approx(-mf / (mp - mf), rel=100 * RTOL)


def test_fluid_acceleration_options_are_checked():
    with pytest.raises(ParameterError, match="overdamped_inertia"):
        Physics(overdamped_inertia="exact")
    shape, *_ = _sphere()
    cells = Cells(np.array([[10e-6, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0]]), shape)
    with pytest.raises(ParameterError, match="physics.overdamped_inertia"):
        simulate(
            LinearFlow.solid_body_rotation(1e3),
            cells,
            1e-4,
            model="inertial",
            physics=Physics(overdamped_inertia="paper"),
        )
    with pytest.raises(ParameterError, match="traceless"):
        LinearFlow(np.eye(3))
    with pytest.raises(ParameterError, match="3x3"):
        LinearFlow(np.zeros(4))


def test_linear_flow_velocity_and_acceleration():
    A = np.array([[1.0, 2.0, 0.5], [-3.0, -2.0, 1.0], [0.25, 4.0, 1.0]])
    flow = LinearFlow(A * 100.0)
    x = np.array([[1e-6, -2e-6, 3e-6], [4e-6, 0.5e-6, -1e-6]])
    assert np.allclose(flow.velocity(x), x @ (A * 100.0).T, rtol=1e-15, atol=0)
    assert np.array_equal(flow.gradient(x), np.broadcast_to(A * 100.0, (2, 3, 3)))
