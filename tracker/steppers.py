"""One step of each integrator (compiled; the driver :mod:`tracker.driver` calls the one of
its method through the table of :mod:`tracker.methods`).

Every stepper has the signature ``step(tab, model, t, y, f0, h, J, y1, yi, err, K, P, flow,
fb, ib) -> status``: it takes the state ``y`` at ``t`` with its rate ``f0``, the step ``h``
and its method's record ``tab`` (:mod:`tracker.tableaus`), writes the new state into ``y1``
(and, if adaptive, the local error estimate into ``err``), and returns the status of its
right-hand-side evaluations (``OUTSIDE`` if a stage left the domain). ``J`` is the Jacobian
(methods that declare one), ``yi`` and ``K`` are scratch, ``P, flow, fb, ib`` go to
:func:`tracker.dynamics.rhs`.

- :func:`explicit_step`: every explicit method (one record class, ``ExplicitRK``; its table
  is data): explicit Euler (:func:`euler_step`: the position by Euler, the quaternion by the
  exact exponential map with ``omega = 2 conj(q) (x) dq/dt``; with Brownian increments this
  is Euler-Maruyama; stable for ``h < 2 tau_min`` on the inertial model), classical RK4
  (stable for ``h < 2.785 tau_min``) and Dormand-Prince 5(4). A run of any of them compiles
  the same stepper, so runs that differ only in the explicit method share their kernels.
- :func:`rosenbrock_step`: the linearly implicit methods of :mod:`tracker.tableaus`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .dynamics import OUTSIDE, rhs
from .state import q_at
from .tableaus import EULER, FSAL


@njit(cache=True, inline="always")
def exp_map(q, th, o):
    """``q[o:o+4] <- q (x) exp(th / 2)``: rotate the body by the body-frame vector ``th``."""
    phi = np.sqrt(th[0] ** 2 + th[1] ** 2 + th[2] ** 2)
    if phi == 0.0:
        return
    s = np.sin(0.5 * phi) / phi
    b0, b1, b2, bw = s * th[0], s * th[1], s * th[2], np.cos(0.5 * phi)
    e1, e2, e3, et = q[o], q[o + 1], q[o + 2], q[o + 3]
    # Hamilton product (vector, scalar): (et b + bw e + e x b, et bw - e . b)
    q[o] = et * b0 + bw * e1 + (e2 * b2 - e3 * b1)
    q[o + 1] = et * b1 + bw * e2 + (e3 * b0 - e1 * b2)
    q[o + 2] = et * b2 + bw * e3 + (e1 * b1 - e2 * b0)
    q[o + 3] = et * bw - (e1 * b0 + e2 * b1 + e3 * b2)


@njit(cache=True, inline="always")
def omega_from_rate(y, f, o, out):
    """Body angular velocity ``2 conj(q) (x) dq/dt`` (vector part) into ``out[0:3]``."""
    e1, e2, e3, et = y[o], y[o + 1], y[o + 2], y[o + 3]
    d1, d2, d3, dt = f[o], f[o + 1], f[o + 2], f[o + 3]
    out[0] = 2.0 * (et * d1 - dt * e1 - (e2 * d3 - e3 * d2))
    out[1] = 2.0 * (et * d2 - dt * e2 - (e3 * d1 - e1 * d3))
    out[2] = 2.0 * (et * d3 - dt * e3 - (e1 * d2 - e2 * d1))


@njit(cache=True, inline="always")
def euler_step(tab, model, t, y, f0, h, J, y1, yi, err, K, P, flow, fb, ib):
    """Explicit Euler (the rate ``f0`` is the driver's: no RHS evaluation here)."""
    qo = q_at(model)
    for i in range(y.shape[0]):
        y1[i] = y[i] + h * f0[i]
    omega_from_rate(y, f0, qo, yi)
    for i in range(4):
        y1[qo + i] = y[qo + i]
    for i in range(3):
        yi[i] *= h
    exp_map(y1, yi, qo)
    return 0


@njit(cache=True, inline="always")
def explicit_step(tab, model, t, y, f0, h, J, y1, yi, err, K, P, flow, fb, ib):
    """Every explicit method, by its record's ``kind`` (``tab`` an ``ExplicitRK``):
    :func:`euler_step`, or the stages ``k_i = f(t + c_i h, y + h sum_{j<i} a_ij k_j)`` (stage
    1 is the driver's ``f0``) and then ``y + h / div * sum_j w_j k_j`` (``WEIGHTED``) or the
    last stage with ``err = h sum_j e_j k_j`` (``FSAL``)."""
    if tab.kind == EULER:
        return euler_step(tab, model, t, y, f0, h, J, y1, yi, err, K, P, flow, fb, ib)
    T = tab.coef  # rows: a (s), c, w, e
    n = y.shape[0]
    s = T.shape[1]
    status = 0
    for i in range(n):
        K[0, i] = f0[i]
    for st in range(1, s):
        for i in range(n):
            acc = 0.0
            for j in range(st):
                acc += T[st, j] * K[j, i]
            yi[i] = y[i] + h * acc
        status |= rhs(model, t + T[s, st] * h, yi, K[st], P, flow, fb, ib)
    if tab.kind == FSAL:
        for i in range(n):
            y1[i] = yi[i]
            acc = 0.0
            for j in range(s):
                acc += T[s + 2, j] * K[j, i]
            err[i] = h * acc
    else:
        hd = h / tab.div
        for i in range(n):
            acc = 0.0
            for j in range(s):
                acc += T[s + 1, j] * K[j, i]
            y1[i] = y[i] + hd * acc
    return status


@njit(cache=True)
def jacobian(model, t, y, f0, J, ysc, P, flow, fb, ib):
    """Forward-difference Jacobian (backward where the forward point leaves the domain)."""
    n = y.shape[0]
    yj = y.copy()
    fj = np.empty(n)
    for j in range(n):
        d = 1.5e-8 * max(abs(y[j]), ysc[j])
        yj[j] = y[j] + d
        if rhs(model, t, yj, fj, P, flow, fb, ib) == OUTSIDE:
            yj[j] = y[j] - d
            rhs(model, t, yj, fj, P, flow, fb, ib)
            d = -d
        for i in range(n):
            J[i, j] = (fj[i] - f0[i]) / d
        yj[j] = y[j]


@njit(cache=True)
def rosenbrock_step(tab, model, t, y, f0, h, J, y1, yi, err, K, P, flow, fb, ib):
    """``(I/(h gamma) - J) k_i = f(y + sum a_ij k_j) + sum (c_ij/h) k_j``; ``y1 = y + sum m_j
    k_j``, ``err = sum e_j k_j`` (``tab`` a ``Rosenbrock``, see :mod:`tracker.tableaus`)."""
    ta, tc, tm, te, tal, tnf = tab.a, tab.c, tab.m, tab.e, tab.alpha, tab.new_f
    n = y.shape[0]
    s = tab.stages
    M = -J.copy()
    for i in range(n):
        M[i, i] += 1.0 / (h * tab.gamma)
    if not np.all(np.isfinite(M)):  # a NaN flow: a non-finite trial, as the explicit steps
        y1[:] = np.nan  # give it (np.linalg.inv would raise LinAlgError out of simulate)
        err[:] = np.nan
        return 0
    Minv = np.linalg.inv(M)
    fi = f0.copy()
    status = 0
    for st in range(s):
        if st > 0 and tnf[st] != 0.0:
            for i in range(n):
                acc = 0.0
                for j in range(st):
                    acc += ta[st, j] * K[j, i]
                yi[i] = y[i] + acc
            status |= rhs(model, t + tal[st] * h, yi, fi, P, flow, fb, ib)
        for i in range(n):
            acc = fi[i]
            for j in range(st):
                acc += tc[st, j] / h * K[j, i]
            yi[i] = acc
        K[st, :] = Minv @ yi
    for i in range(n):
        a1 = 0.0
        a2 = 0.0
        for j in range(s):
            a1 += tm[j] * K[j, i]
            a2 += te[j] * K[j, i]
        y1[i] = y[i] + a1
        err[i] = a2
    return status
