"""First-order estimate of what dropping inertia does to a computed trajectory.

The dimensionless bound of :mod:`tracker.selection` (``2 tau_p U``) ignores that a flow with
stagnation points and strong strain (posts, sieves) amplifies a small lag: near a post a path
shifted by 0.007 um ends 0.03 um away, and the shift changes the shear the cell turns in.
This module integrates the linearised difference between the inertial model (eq. 1-16) and
the overdamped one along an overdamped trajectory, to first order in the relaxation times:

* position: the inertial cell slips by ``M (m_p - m_f)(g - a)`` (``M = K~^-1 / (pi a mu)``,
  ``a = (grad u) u`` the fluid acceleration along the path; Maxey & Riley 1983), the
  overdamped one by what its :class:`tracker.Physics` keeps of that: nothing of ``a`` with
  the fluid-acceleration term off, all of it in the consistent form, ``+M m_f a`` in the
  paper's. The difference is ``-f T a`` (``T = m_p M``, the orientation-dependent
  relaxation tensor) with ``f = (m_p - m_f) / m_p``, ``0`` or ``1``, and the flow carries it,
  ``d(dx)/dt = (grad u) dx - f T a``; in the consistent form only higher orders are left;
* axis: the inertial angular velocity trails Jeffery's ``omega`` by ``-tau_r d(omega)/dt``
  plus the gyroscopic torque of eq. 10, ``tau_r (I_22 / I_11 - 1) omega_s (p x omega_perp)``
  (``tau_r`` the transverse rotational relaxation time, eq. 10-12; spin ``omega_s = Omega . p``
  with ``Omega`` half the vorticity; ``omega_perp = p x dp/dt``). ``omega`` includes the spin,
  whose turning ``d(omega_s p)/dt`` has the transverse part ``omega_s dp/dt = -omega_s
  (p x omega_perp)``, so the two spin terms add to ``tau_r (I_22 / I_11) omega_s (p x
  omega_perp)``: the axis lag is ``dOmega = tau_r (I_22 / I_11) omega_s (p x omega_perp) -
  tau_r d(omega_perp)/dt``. Left out, the spin terms make the estimate 1.5x too large for a
  beta = 4 rod in a tilted Jeffery orbit (``tests/test_selection.py``). The axis also turns at
  the rate of the shifted position, ``d(dp)/dt = f(p + dp, G(x + dx)) - f(p, G(x)) +
  dOmega x p`` with ``f`` Jeffery's equation.

It is a prediction of the difference, not a bound: second-order terms and contacts are left
out. :func:`inertia_shift` returns both histories; callers state ``safety`` times the largest
value as the error estimate (``cases.model_check`` uses 2).
"""

from __future__ import annotations

import numpy as np

from flowfem.errors import ParameterError

from .params import Physics
from .shape import CellShape, Fluid


def acceleration_factor(shape: CellShape, fluid: Fluid, physics: Physics) -> float:
    """``f`` of the module docstring: the part of the inertial slip ``-T a`` that an
    overdamped model with ``physics`` leaves out, to first order."""
    if not physics.pressure_gradient:
        return (shape.mass - shape.displaced_fluid_mass(fluid)) / shape.mass
    return 1.0 if physics.overdamped_inertia == "paper" else 0.0


def _jeffery(p, G, lam):
    """Jeffery's dp/dt for axes p (n, 3) in gradients G (n, 3, 3), G[i, j] = du_i/dx_j."""
    W = 0.5 * (G - np.swapaxes(G, 1, 2))
    E = 0.5 * (G + np.swapaxes(G, 1, 2))
    Wp = np.einsum("nij,nj->ni", W, p)
    Ep = np.einsum("nij,nj->ni", E, p)
    pEp = np.einsum("ni,ni->n", p, Ep)
    return Wp + lam * (Ep - pEp[:, None] * p)


def inertia_shift(
    flow,
    t,
    x,
    p,
    shape: CellShape,
    fluid: Fluid | None = None,
    *,
    gravity=None,
    inertia=True,
    physics: Physics | None = None,
):
    """First-order inertial shift along one overdamped path (see the module docstring).

    Parameters
    ----------
    flow : FlowField or analytic flow
        The flow the path was computed in (``velocity``, ``gradient``).
    t : (n,) array
        Save times (s), finely spaced (the explicit update needs ``dt |grad u| << 1``).
    x, p : (n, 3) arrays
        Positions (m) and unit axes along the path.
    gravity : (3,) array, optional
        Also predict the effect of leaving out buoyant gravity ``(m_p - m_f) g`` (m/s^2, e.g.
        ``Physics().g``): the settling drift ``K^-1 (m_p - m_f) g / (pi a mu)`` enters the
        position equation, so a cell that settles into slower fluid falls behind (in a shear
        ``gamma`` the lag grows like ``gamma v_s t^2 / 2``, not ``v_s t``).
    inertia : bool
        Predict the effect of leaving out inertia (default).
    physics : Physics, optional
        The overdamped model's physics (default ``Physics()``): its ``pressure_gradient`` and
        ``overdamped_inertia`` set how much of the fluid-acceleration slip it keeps (``f``
        above). The reference is the inertial model with every term on.

    Returns
    -------
    dx_um : (n,) array
        Predicted position difference (um).
    dp_deg : (n,) array
        Predicted axis difference (degrees).
    """
    fluid = fluid or Fluid()
    t, x, p = np.asarray(t, float), np.asarray(x, float), np.asarray(p, float)
    if t.ndim != 1 or x.shape != (len(t), 3) or p.shape != x.shape or len(t) < 3:
        raise ParameterError(
            "t, x, p", f"shapes {t.shape}, {x.shape}, {p.shape}", "(n,), (n, 3), (n, 3), n >= 3"
        )
    u = flow.velocity(x)
    G = flow.gradient(x)
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(G))):
        raise ParameterError("x", "points outside the flow", "a path inside the flow domain")
    tau_t = shape.translational_relaxation_times(fluid)
    tau_ax, tau_perp = float(tau_t[1]), float(tau_t[0])
    rr = shape.rotational_relaxation_times(fluid)
    tau_r = float(max(rr[0], rr[2]))
    lam = (shape.beta**2 - 1) / (shape.beta**2 + 1)
    acc = np.einsum("nij,nj->ni", G, u)
    pa = np.einsum("ni,ni->n", p, acc)
    f = acceleration_factor(shape, fluid, physics or Physics())
    lag = f * (tau_perp * acc + (tau_ax - tau_perp) * pa[:, None] * p)  # f T a
    if not inertia:
        lag[:] = 0.0
        tau_r = 0.0
    if gravity is not None:
        F = (shape.mass - shape.displaced_fluid_mass(fluid)) * np.asarray(gravity, float)
        K = shape.drag_coefficients
        c = np.pi * shape.a * fluid.viscosity
        pF = p @ F
        v_s = (F[None] - pF[:, None] * p) / (c * K[0]) + pF[:, None] * p / (c * K[1])
        lag -= v_s  # the full model drifts by v_s; the chosen one does not
    dt = np.diff(t)
    n = len(t)
    dx = np.zeros((n, 3))
    for k in range(n - 1):  # trapezoidal on the linear equation: stable for any dt |G|
        A = np.eye(3) - 0.5 * dt[k] * G[k + 1]
        rhs = dx[k] + dt[k] * (0.5 * (G[k] @ dx[k]) - 0.5 * (lag[k] + lag[k + 1]))
        dx[k + 1] = np.linalg.solve(A, rhs)
    # the axis: Jeffery rates at the shifted positions, and the rotational lag
    G2 = flow.gradient(x + dx)
    G2 = np.where(np.isfinite(G2), G2, G)
    pdot = _jeffery(p, G, lam)
    omega = np.cross(p, pdot)  # the axis' angular velocity (transverse part)
    domega = np.gradient(omega, t, axis=0)
    vort = np.stack([G[:, 2, 1] - G[:, 1, 2], G[:, 0, 2] - G[:, 2, 0], G[:, 1, 0] - G[:, 0, 1]], 1)
    spin = 0.5 * np.einsum("ni,ni->n", vort, p)  # Jeffery's spin about the axis
    # the spin terms of dOmega: gyroscopic (I_22/I_11 - 1) and the spin's turning (+1)
    dom_spin = tau_r * (shape.inertia[1] / shape.inertia[0]) * spin[:, None] * np.cross(p, omega)
    dp = np.zeros((n, 3))
    for k in range(n - 1):
        q = p[k] + dp[k]
        q = q / np.linalg.norm(q)
        rate = _jeffery(q[None], G2[k][None], lam)[0] - pdot[k]
        rate += np.cross(dom_spin[k] - tau_r * domega[k], p[k])
        dp[k + 1] = dp[k] + dt[k] * rate
    q = p + dp
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    ang = np.degrees(np.arctan2(np.linalg.norm(np.cross(q, p), axis=1), np.abs((q * p).sum(1))))
    return np.linalg.norm(dx, axis=1) / 1e-6, ang
