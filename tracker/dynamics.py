"""Right-hand sides of the cell's equations of motion (compiled with numba).

State vectors (SI units):

- inertial model, 13 unknowns (the paper's): ``y = [u_p (3), x_p (3), omega_body (3), q (4)]``
  - eq. 1-2: ``m_p du_p/dt = F_H + F_PG + (m_p - m_f) g``, ``dx_p/dt = u_p`` with the drag
    ``F_H = pi a mu K~ (u_f - u_p)``, ``K~ = R^T K^ R`` (eq. 3-5) and the fluid-inertia term of
    eq. 6 in its material-derivative form ``F_PG = m_f Du_f/Dt``, evaluated along the cell's
    path as ``m_f (grad u_f) u_p`` (the paper's finite difference ``(u_f^1 - u_f^0)/dt`` with
    ``x^1 = x^0 + dt u_p``). It vanishes for unidirectional flows (shear, Poiseuille, ducts);
    the ``-V grad p`` form would not, and would bias the speed by ~5e-4 in Poiseuille flow.
  - eq. 10: ``I domega/dt = (I omega) x omega + T_H`` with the Jeffery torques of eq. 12
    from the body-frame deformation and spin rates of eq. 13 (``G^ = R G R^T``).
  - eq. 15: quaternion kinematics.
- overdamped model, 7 unknowns (default): ``y = [x_p (3), q (4)]``: the force balance gives
  ``u_p = u_f + K~^-1 (F_PG + (m_p - m_f) g) / (pi a mu)`` and the torque balance of eq. 12
  (``T_H = 0``) Jeffery's angular velocity ``omega_1 = w_1 + lam d_1``, ``omega_2 = w_2``,
  ``omega_3 = w_3 - lam d_3`` with ``lam = (beta^2 - 1)/(beta^2 + 1)``.

Valid for Stokes flow around the cell (particle Reynolds number << 1) and free-space drag
(no wall corrections). Body axis x2 is the symmetry axis; ``q = (eps1, eps2, eps3, eta)``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from flowfem.p2eval import locate_eval_kernel

from .flows import KIND_FEM, analytic_point

# indices into the model parameter vector P
A, BETA, MU, MP, MF, I11, I22, K11, K22, P1, P2, P3, GX, GY, GZ = range(15)
SW_DRAG, SW_PG, SW_GRAV, LAM = 15, 16, 17, 18
N_PARAMS = 19
INERTIAL, OVERDAMPED = 0, 1
N_STATE = (13, 7)
OK, OUTSIDE = 0, 1


def workspace():
    """Scratch arrays for :func:`flow_point` (one cell)."""
    return (
        np.zeros((1, 3)),
        np.full(1, -1, np.int64),
        np.zeros(1, np.int64),
        np.zeros((1, 3)),
        np.zeros((1, 3, 3)),
        np.zeros(3, np.int64),
        np.zeros(3),
        np.zeros((3, 3)),
        np.zeros((3, 3)),
    )


@njit(cache=True)
def flow_point(kind, prm, loc, ws, x):
    """Evaluate the flow at ``x``; the result is in ``ws[6]`` (u) and ``ws[7]`` (grad u).

    The FEM lookup walks from the cell's last element (``ws[1]``). Returns False outside.
    """
    pts, guess, eout, ub, gb, stats, u, G, _ = ws
    if kind != KIND_FEM:
        return analytic_point(kind, prm, x, u, G)
    pts[0, 0], pts[0, 1], pts[0, 2] = x[0], x[1], x[2]
    code = locate_eval_kernel(pts, guess, True, loc, True, True, eout, ub, gb, stats)
    if code != 0 or eout[0] < 0:
        return False
    guess[0] = eout[0]
    for i in range(3):
        u[i] = ub[0, i]
        for j in range(3):
            G[i, j] = gb[0, i, j]
    return True


@njit(cache=True)
def rotation(q, R):
    """Eq. 4: rotation matrix (global -> body) of ``q = (eps1, eps2, eps3, eta)``."""
    e1, e2, e3, et = q[0], q[1], q[2], q[3]
    R[0, 0] = 1 - 2 * (e2 * e2 + e3 * e3)
    R[0, 1] = 2 * (e1 * e2 + e3 * et)
    R[0, 2] = 2 * (e1 * e3 - e2 * et)
    R[1, 0] = 2 * (e2 * e1 - e3 * et)
    R[1, 1] = 1 - 2 * (e3 * e3 + e1 * e1)
    R[1, 2] = 2 * (e2 * e3 + e1 * et)
    R[2, 0] = 2 * (e3 * e1 + e2 * et)
    R[2, 1] = 2 * (e3 * e2 - e1 * et)
    R[2, 2] = 1 - 2 * (e1 * e1 + e2 * e2)


@njit(cache=True)
def quat_rate(q, w, out, o):
    """Eq. 15: ``dq/dt`` for body angular velocity ``w``, written to ``out[o:o+4]``."""
    e1, e2, e3, et = q[0], q[1], q[2], q[3]
    out[o + 0] = 0.5 * (et * w[0] - e3 * w[1] + e2 * w[2])
    out[o + 1] = 0.5 * (e3 * w[0] + et * w[1] - e1 * w[2])
    out[o + 2] = 0.5 * (-e2 * w[0] + e1 * w[1] + et * w[2])
    out[o + 3] = 0.5 * (-e1 * w[0] - e2 * w[1] - e3 * w[2])


@njit(cache=True)
def body_rates(R, G, Gb):
    """Eq. 13 from ``G^ = R G R^T``: ``(d1, d3, w1, w2, w3)``."""
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                for m in range(3):
                    s += R[i, k] * G[k, m] * R[j, m]
            Gb[i, j] = s
    d1 = 0.5 * (Gb[2, 1] + Gb[1, 2])
    d3 = 0.5 * (Gb[1, 0] + Gb[0, 1])
    w1 = 0.5 * (Gb[2, 1] - Gb[1, 2])
    w2 = 0.5 * (Gb[0, 2] - Gb[2, 0])
    w3 = 0.5 * (Gb[1, 0] - Gb[0, 1])
    return d1, d3, w1, w2, w3


@njit(cache=True)
def external_force(P, G, v, F):
    """Buoyant gravity plus the eq. 6 term ``m_f (grad u_f) v`` (each switchable)."""
    for i in range(3):
        F[i] = 0.0
    if P[SW_GRAV] != 0.0:
        F[0] += (P[MP] - P[MF]) * P[GX]
        F[1] += (P[MP] - P[MF]) * P[GY]
        F[2] += (P[MP] - P[MF]) * P[GZ]
    if P[SW_PG] != 0.0:
        for i in range(3):
            F[i] += P[MF] * (G[i, 0] * v[0] + G[i, 1] * v[1] + G[i, 2] * v[2])


@njit(cache=True)
def rhs(model, t, y, dy, P, kind, prm, loc, ws):
    """``dy/dt`` of the inertial (``model`` 0) or overdamped (1) equations; returns
    ``OUTSIDE`` (and zero rates) when the cell's centre leaves the flow domain."""
    xo = 3 if model == INERTIAL else 0
    if not flow_point(kind, prm, loc, ws, y[xo : xo + 3]):
        dy[:] = 0.0
        return OUTSIDE
    rates(model, y, ws[6], ws[7], P, dy, ws[8])
    return OK


@njit(cache=True)
def rates(model, y, uf, G, P, dy, R):
    """``dy/dt`` given the fluid velocity ``uf`` and gradient ``G`` at the cell's centre."""
    qo = 9 if model == INERTIAL else 3
    q = y[qo : qo + 4]
    Gb = np.empty((3, 3))
    rotation(q, R)
    d1, d3, w1, w2, w3 = body_rates(R, G, Gb)
    b2 = P[BETA] * P[BETA]
    cdrag = np.pi * P[A] * P[MU]
    F = np.empty(3)
    rel = np.empty(3)
    rb = np.empty(3)
    w = np.empty(3)
    if model == INERTIAL:
        up = y[0:3]
        om = y[6:9]
        for i in range(3):
            rel[i] = uf[i] - up[i]
        external_force(P, G, up, F)
        if P[SW_DRAG] != 0.0:
            for i in range(3):  # K~ (u_f - u_p) = R^T K^ R (u_f - u_p)
                rb[i] = R[i, 0] * rel[0] + R[i, 1] * rel[1] + R[i, 2] * rel[2]
            rb[0] *= P[K11]
            rb[1] *= P[K22]
            rb[2] *= P[K11]
            for i in range(3):
                F[i] += cdrag * (R[0, i] * rb[0] + R[1, i] * rb[1] + R[2, i] * rb[2])
        for i in range(3):
            dy[i] = F[i] / P[MP]
            dy[3 + i] = up[i]
        T1 = P[P1] * ((b2 - 1.0) * d1 + (b2 + 1.0) * (w1 - om[0]))
        T2 = P[P2] * (w2 - om[1])
        T3 = P[P3] * ((1.0 - b2) * d3 + (1.0 + b2) * (w3 - om[2]))
        i1, i2 = P[I11], P[I22]
        # eq. 10: I dw/dt = (I w) x w + T, I = diag(i1, i2, i1)
        dy[6] = ((i2 * om[1]) * om[2] - (i1 * om[2]) * om[1] + T1) / i1
        dy[7] = ((i1 * om[2]) * om[0] - (i1 * om[0]) * om[2] + T2) / i2
        dy[8] = ((i1 * om[0]) * om[1] - (i2 * om[1]) * om[0] + T3) / i1
        quat_rate(q, om, dy, 9)
        return
    external_force(P, G, uf, F)
    for i in range(3):
        rb[i] = R[i, 0] * F[0] + R[i, 1] * F[1] + R[i, 2] * F[2]
    rb[0] /= cdrag * P[K11]
    rb[1] /= cdrag * P[K22]
    rb[2] /= cdrag * P[K11]
    for i in range(3):
        dy[i] = uf[i] + R[0, i] * rb[0] + R[1, i] * rb[1] + R[2, i] * rb[2]
    lam = P[LAM]
    w[0] = w1 + lam * d1
    w[1] = w2
    w[2] = w3 - lam * d3
    quat_rate(q, w, dy, 3)


@njit(cache=True)
def angular_velocity(model, y, P, kind, prm, loc, ws, out):
    """Body angular velocity of the state (the state's own for the inertial model)."""
    if model == INERTIAL:
        out[:] = y[6:9]
        return True
    R = ws[8]
    if not flow_point(kind, prm, loc, ws, y[0:3]):
        out[:] = np.nan
        return False
    rotation(y[3:7], R)
    Gb = np.empty((3, 3))
    d1, d3, w1, w2, w3 = body_rates(R, ws[7], Gb)
    out[0] = w1 + P[LAM] * d1
    out[1] = w2
    out[2] = w3 - P[LAM] * d3
    return True
