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
- overdamped model, 7 unknowns (default): ``y = [x_p (3), q (4)]``: the force balance of
  eq. 1 to first order in the relaxation time (``du_p/dt = Du_f/Dt``) gives
  ``u_p = u_f + K~^-1 (m_p - m_f)(g - Du_f/Dt) / (pi a mu)`` (``P[OD_PG] = -(m_p - m_f)``,
  the default; ``Physics(overdamped_inertia='paper')`` sets ``P[OD_PG] = m_f``, the paper's
  ``u_p = u_f + K~^-1 (F_PG + (m_p - m_f) g) / (pi a mu)``), and the torque balance of eq. 12
  (``T_H = 0``) Jeffery's angular velocity ``omega_1 = w_1 + lam d_1``, ``omega_2 = w_2``,
  ``omega_3 = w_3 - lam d_3`` with ``lam = (beta^2 - 1)/(beta^2 + 1)``.

Valid for Stokes flow around the cell (particle Reynolds number << 1) and free-space drag;
optional near-wall corrections (``P[SW_WALL]``, :mod:`tracker.near_wall`) scale the mobility
by the factors the driver stores in the workspace. Body axis x2 is the symmetry axis;
``q = (eps1, eps2, eps3, eta)``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from flowfem.numba_units import unit

from . import flows as _flows  # noqa: F401 - registers the built-in flow records
from .complementarity import min_norm
from .flow_protocol import flow_eval
from .state import (
    FB_C,
    FB_CB,
    FB_CE,
    FB_CG,
    FB_CGG,
    FB_CH,
    FB_CL,
    FB_CR,
    FB_CRM,
    FB_CV,
    FB_G,
    FB_MX,
    FB_SIZE,
    FB_SQ,
    FB_UF,
    FB_W,
    IB_ACT,
    IB_SIZE,
    INERTIAL,
    q_at,
    x_at,
)
from .state import N_STATE as N_STATE  # re-exported: the model constants live in .state
from .state import OVERDAMPED as OVERDAMPED

# indices into the model parameter vector P
A, BETA, MU, MP, MF, I11, I22, K11, K22, P1, P2, P3, GX, GY, GZ = range(15)
SW_DRAG, SW_PG, SW_GRAV, LAM, SW_WALL, OD_PG = 15, 16, 17, 18, 19, 20
N_PARAMS = 21
OK, OUTSIDE = 0, 1


@njit(cache=True)
def workspace():
    """Scratch of one cell: ``(fb, ib)``: floats (FEM lookup buffers, u_f at ``FB_UF``, grad
    u_f row-major at ``FB_G``) and ints (``ib[0]`` last FEM element, ``ib[1:4]`` lookup
    stats). Two arrays only: every array argument costs reference counting per call."""
    ib = np.zeros(IB_SIZE, np.int64)
    ib[0] = -1
    fb = np.zeros(FB_SIZE)
    fb[FB_W], fb[FB_W + 1] = 1.0, 1.0  # no wall correction until one is computed
    fb[FB_MX] = np.nan  # no flow evaluated yet
    return fb, ib


@njit(cache=True, inline="always")
def wall_c(fb, v0, v1, v2, inverse):
    """``C v`` (or ``C^-1 v``), ``C = P_par / sqrt(f_par) + P_perp / sqrt(f_perp)``."""
    cp, cn = fb[FB_W], fb[FB_W + 1]
    if inverse:
        cp, cn = 1.0 / cp, 1.0 / cn
    n0, n1, n2 = fb[FB_W + 2], fb[FB_W + 3], fb[FB_W + 4]
    k = (cn - cp) * (v0 * n0 + v1 * n1 + v2 * n2)
    return cp * v0 + k * n0, cp * v1 + k * n1, cp * v2 + k * n2


@njit(cache=True, inline="always")
def rotation4(e1, e2, e3, et, R):
    """Eq. 4: rotation matrix (global -> body) of ``q = (eps1, eps2, eps3, eta)`` into R."""
    R[0, 0] = 1 - 2 * (e2 * e2 + e3 * e3)
    R[0, 1] = 2 * (e1 * e2 + e3 * et)
    R[0, 2] = 2 * (e1 * e3 - e2 * et)
    R[1, 0] = 2 * (e2 * e1 - e3 * et)
    R[1, 1] = 1 - 2 * (e3 * e3 + e1 * e1)
    R[1, 2] = 2 * (e2 * e3 + e1 * et)
    R[2, 0] = 2 * (e3 * e1 + e2 * et)
    R[2, 1] = 2 * (e3 * e2 - e1 * et)
    R[2, 2] = 1 - 2 * (e1 * e1 + e2 * e2)


@njit(cache=True, inline="always")
def rotation(q, R):
    """:func:`rotation4` of a quaternion array ``q``."""
    rotation4(q[0], q[1], q[2], q[3], R)


@njit(cache=True, inline="always")
def rhs(model, t, y, dy, P, flow, fb, ib):
    """``dy/dt`` of the inertial (``model`` 0) or overdamped (1) equations in the flow of
    record ``flow`` (:mod:`tracker.flow_protocol`); returns ``OUTSIDE`` (and zero rates) when
    the cell's centre leaves the flow domain."""
    xo = x_at(model)
    x0, x1, x2 = y[xo], y[xo + 1], y[xo + 2]
    if not (x0 == fb[FB_MX] and x1 == fb[FB_MX + 1] and x2 == fb[FB_MX + 2]):
        if not flow_eval(flow, fb, ib, x0, x1, x2):
            fb[FB_MX] = np.nan
            for i in range(dy.shape[0]):
                dy[i] = 0.0
            return OUTSIDE
        fb[FB_MX], fb[FB_MX + 1], fb[FB_MX + 2] = x0, x1, x2
    o0, o1, o2 = rates(model, y, fb, P, dy)
    if model != INERTIAL and fb[FB_C] > 0.0:
        constrain_rates(y, dy, P, fb, ib, o0, o1, o2)
    return OK


@unit
def constrain_rates(y, dy, P, fb, ib, o0, o1, o2):
    """Overdamped rates held to the contact rows stored in ``fb`` (the true-shape rule's
    constrained integration, :func:`tracker.shape_projection.load_constraints`): the
    generalised velocity ``xi = (u, omega)`` (body frame) closest to the free one in the
    mobility metric with ``J_j xi >= -max(g_j, 0) / h`` for every row ``j`` of gap ``g_j``
    at the step's start, ``h`` the step (``fb[FB_CH] = 1 / h``): a wall within reach may be
    approached but not crossed within the step, a touched one not approached, and a row whose
    contact would pull is released. ``xi_c = xi + M^(1/2) eta``, ``eta`` the least ``|eta|``
    with ``B_j . eta >= -(J_j xi + max(g_j, 0) / h)``, ``B = J M^(1/2)`` (the velocity
    counterpart of the projection in :mod:`tracker.shape_projection`)."""
    m = int(fb[FB_C])
    e1, e2, e3, et = y[3], y[4], y[5], y[6]
    R = fb[FB_CRM : FB_CRM + 9].reshape((3, 3))
    rotation4(e1, e2, e3, et, R)
    sq = fb[FB_SQ : FB_SQ + 6]
    B = fb[FB_CB : FB_CB + 36].reshape((6, 6))
    g = fb[FB_CG : FB_CG + 6]
    eta = fb[FB_CE : FB_CE + 6]
    G = fb[FB_CGG : FB_CGG + 36].reshape((6, 6))
    lam = fb[FB_CL : FB_CL + 6]
    act = ib[IB_ACT : IB_ACT + 6]
    ub0 = R[0, 0] * dy[0] + R[0, 1] * dy[1] + R[0, 2] * dy[2]
    ub1 = R[1, 0] * dy[0] + R[1, 1] * dy[1] + R[1, 2] * dy[2]
    ub2 = R[2, 0] * dy[0] + R[2, 1] * dy[1] + R[2, 2] * dy[2]
    scale = 0.0
    for j in range(m):
        o = FB_CR + 7 * j
        n0, n1, n2 = fb[o], fb[o + 1], fb[o + 2]
        r0, r1, r2 = fb[o + 3], fb[o + 4], fb[o + 5]
        c0, c1, c2 = r1 * n2 - r2 * n1, r2 * n0 - r0 * n2, r0 * n1 - r1 * n0
        nb0 = R[0, 0] * n0 + R[0, 1] * n1 + R[0, 2] * n2
        nb1 = R[1, 0] * n0 + R[1, 1] * n1 + R[1, 2] * n2
        nb2 = R[2, 0] * n0 + R[2, 1] * n1 + R[2, 2] * n2
        cb0 = R[0, 0] * c0 + R[0, 1] * c1 + R[0, 2] * c2
        cb1 = R[1, 0] * c0 + R[1, 1] * c1 + R[1, 2] * c2
        cb2 = R[2, 0] * c0 + R[2, 1] * c1 + R[2, 2] * c2
        B[j, 0], B[j, 1], B[j, 2] = sq[0] * nb0, sq[1] * nb1, sq[2] * nb2
        B[j, 3], B[j, 4], B[j, 5] = sq[3] * cb0, sq[4] * cb1, sq[5] * cb2
        rate = nb0 * ub0 + nb1 * ub1 + nb2 * ub2 + cb0 * o0 + cb1 * o1 + cb2 * o2
        g[j] = rate + max(fb[o + 6], 0.0) * fb[FB_CH]
        scale = max(scale, abs(rate))
    min_norm(B, g, m, eta, act, G, lam, 1e-12 * scale + 1e-300)
    t0, t1, t2 = sq[0] * eta[0], sq[1] * eta[1], sq[2] * eta[2]
    w0, w1, w2 = sq[3] * eta[3], sq[4] * eta[4], sq[5] * eta[5]
    # the correction's speed at the cell's surface (for the error estimate of frozen rows)
    lever = P[A] * max(1.0, P[BETA])
    fb[FB_CV] = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2) + lever * np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    ub0 += t0
    ub1 += t1
    ub2 += t2
    o0 += w0
    o1 += w1
    o2 += w2
    dy[0] = R[0, 0] * ub0 + R[1, 0] * ub1 + R[2, 0] * ub2
    dy[1] = R[0, 1] * ub0 + R[1, 1] * ub1 + R[2, 1] * ub2
    dy[2] = R[0, 2] * ub0 + R[1, 2] * ub1 + R[2, 2] * ub2
    dy[3] = 0.5 * (et * o0 - e3 * o1 + e2 * o2)  # eq. 15
    dy[4] = 0.5 * (e3 * o0 + et * o1 - e1 * o2)
    dy[5] = 0.5 * (-e2 * o0 + e1 * o1 + et * o2)
    dy[6] = 0.5 * (-e1 * o0 - e2 * o1 - e3 * o2)


@njit(cache=True, inline="always")
def rates(model, y, fb, P, dy):
    """``dy/dt`` given u_f and grad u_f in ``fb`` at the cell's centre. Scalar code, the
    equations written out term by term (long by design: no temporaries, no arrays)."""
    qo = q_at(model)
    e1, e2, e3, et = y[qo], y[qo + 1], y[qo + 2], y[qo + 3]
    # eq. 4
    r00 = 1 - 2 * (e2 * e2 + e3 * e3)
    r01 = 2 * (e1 * e2 + e3 * et)
    r02 = 2 * (e1 * e3 - e2 * et)
    r10 = 2 * (e2 * e1 - e3 * et)
    r11 = 1 - 2 * (e3 * e3 + e1 * e1)
    r12 = 2 * (e2 * e3 + e1 * et)
    r20 = 2 * (e3 * e1 + e2 * et)
    r21 = 2 * (e3 * e2 - e1 * et)
    r22 = 1 - 2 * (e1 * e1 + e2 * e2)
    u0, u1, u2 = fb[FB_UF], fb[FB_UF + 1], fb[FB_UF + 2]
    g = FB_G
    g00, g01, g02 = fb[g], fb[g + 1], fb[g + 2]
    g10, g11, g12 = fb[g + 3], fb[g + 4], fb[g + 5]
    g20, g21, g22 = fb[g + 6], fb[g + 7], fb[g + 8]
    # body-frame gradient G^ = R G R^T (eq. 13 needs six entries): H = G R^T, G^ = R H
    h00 = g00 * r00 + g01 * r01 + g02 * r02
    h01 = g00 * r10 + g01 * r11 + g02 * r12
    h02 = g00 * r20 + g01 * r21 + g02 * r22
    h10 = g10 * r00 + g11 * r01 + g12 * r02
    h11 = g10 * r10 + g11 * r11 + g12 * r12
    h12 = g10 * r20 + g11 * r21 + g12 * r22
    h20 = g20 * r00 + g21 * r01 + g22 * r02
    h21 = g20 * r10 + g21 * r11 + g22 * r12
    h22 = g20 * r20 + g21 * r21 + g22 * r22
    b21 = r20 * h01 + r21 * h11 + r22 * h21
    b12 = r10 * h02 + r11 * h12 + r12 * h22
    b10 = r10 * h00 + r11 * h10 + r12 * h20
    b01 = r00 * h01 + r01 * h11 + r02 * h21
    b02 = r00 * h02 + r01 * h12 + r02 * h22
    b20 = r20 * h00 + r21 * h10 + r22 * h20
    # eq. 13
    d1 = 0.5 * (b21 + b12)
    d3 = 0.5 * (b10 + b01)
    w1 = 0.5 * (b21 - b12)
    w2 = 0.5 * (b02 - b20)
    w3 = 0.5 * (b10 - b01)
    b2 = P[BETA] * P[BETA]
    cdrag = np.pi * P[A] * P[MU]
    grav = P[SW_GRAV] * (P[MP] - P[MF])
    if model == INERTIAL:
        vx, vy, vz = y[0], y[1], y[2]
    else:
        vx, vy, vz = u0, u1, u2
    # external force: buoyant gravity + the fluid acceleration's term c (grad u_f) v, with
    # c = m_f (eq. 6) in the inertial model and P[OD_PG] in the overdamped one
    pg = P[SW_PG] * (P[MF] if model == INERTIAL else P[OD_PG])
    F0 = grav * P[GX] + pg * (g00 * vx + g01 * vy + g02 * vz)
    F1 = grav * P[GY] + pg * (g10 * vx + g11 * vy + g12 * vz)
    F2 = grav * P[GZ] + pg * (g20 * vx + g21 * vy + g22 * vz)
    if model == INERTIAL:
        if P[SW_DRAG] != 0.0:  # F_H = pi a mu R^T K^ R (u_f - u_p), eq. 1, 3
            s0, s1, s2 = u0 - vx, u1 - vy, u2 - vz
            if P[SW_WALL] != 0.0:  # near-wall resistance C^-1 R C^-1
                s0, s1, s2 = wall_c(fb, s0, s1, s2, True)
            c0 = P[K11] * (r00 * s0 + r01 * s1 + r02 * s2)
            c1 = P[K22] * (r10 * s0 + r11 * s1 + r12 * s2)
            c2 = P[K11] * (r20 * s0 + r21 * s1 + r22 * s2)
            h0 = cdrag * (r00 * c0 + r10 * c1 + r20 * c2)
            h1 = cdrag * (r01 * c0 + r11 * c1 + r21 * c2)
            h2 = cdrag * (r02 * c0 + r12 * c1 + r22 * c2)
            if P[SW_WALL] != 0.0:
                h0, h1, h2 = wall_c(fb, h0, h1, h2, True)
            F0 += h0
            F1 += h1
            F2 += h2
        dy[0], dy[1], dy[2] = F0 / P[MP], F1 / P[MP], F2 / P[MP]
        dy[3], dy[4], dy[5] = vx, vy, vz
        o0, o1, o2 = y[6], y[7], y[8]
        T1 = P[P1] * ((b2 - 1.0) * d1 + (b2 + 1.0) * (w1 - o0))  # eq. 12
        T2 = P[P2] * (w2 - o1)
        T3 = P[P3] * ((1.0 - b2) * d3 + (1.0 + b2) * (w3 - o2))
        i1, i2 = P[I11], P[I22]
        # eq. 10: I dw/dt = (I w) x w + T, I = diag(i1, i2, i1)
        dy[6] = ((i2 - i1) * o1 * o2 + T1) / i1
        dy[7] = T2 / i2
        dy[8] = ((i1 - i2) * o0 * o1 + T3) / i1
    else:
        # force balance: u_p = u_f + R^T K^-1 R F / (pi a mu) (near a wall: C M C F)
        if P[SW_WALL] != 0.0:
            F0, F1, F2 = wall_c(fb, F0, F1, F2, False)
        c0 = (r00 * F0 + r01 * F1 + r02 * F2) / (cdrag * P[K11])
        c1 = (r10 * F0 + r11 * F1 + r12 * F2) / (cdrag * P[K22])
        c2 = (r20 * F0 + r21 * F1 + r22 * F2) / (cdrag * P[K11])
        m0 = r00 * c0 + r10 * c1 + r20 * c2
        m1 = r01 * c0 + r11 * c1 + r21 * c2
        m2 = r02 * c0 + r12 * c1 + r22 * c2
        if P[SW_WALL] != 0.0:
            m0, m1, m2 = wall_c(fb, m0, m1, m2, False)
        dy[0] = vx + m0
        dy[1] = vy + m1
        dy[2] = vz + m2
        o0 = w1 + P[LAM] * d1  # torque balance of eq. 12: Jeffery's angular velocity
        o1 = w2
        o2 = w3 - P[LAM] * d3
    # eq. 15
    dy[qo + 0] = 0.5 * (et * o0 - e3 * o1 + e2 * o2)
    dy[qo + 1] = 0.5 * (e3 * o0 + et * o1 - e1 * o2)
    dy[qo + 2] = 0.5 * (-e2 * o0 + e1 * o1 + et * o2)
    dy[qo + 3] = 0.5 * (-e1 * o0 - e2 * o1 - e3 * o2)
    return o0, o1, o2
