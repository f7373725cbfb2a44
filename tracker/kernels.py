"""Compiled integration of one cell: step-size control, saving and Brownian increments.

One numba function, :func:`integrate_cell`, runs any of the methods on either model, so a
loop over cells stays compiled. Pieces:

- steppers: explicit Euler / RK4 (fixed step), Dormand-Prince 5(4) (adaptive, FSAL), and a
  generic Rosenbrock stepper for the tables of :mod:`tracker.tableaus` (RODAS4, ROS_NR) with a
  finite-difference Jacobian (one per accepted step, reused after rejections);
- control: ``h_new = h min(fmax, max(0.2, 0.9 err^(-1/order)))`` on the weighted RMS norm
  ``err = rms(w_i e_i / (atol s_i + rtol max(|y_i|, |y_new,i|)))`` where ``s_i`` is the
  component's scale and ``w_i`` = 0 leaves a component (e.g. u_p, omega) out;
- after every accepted step: quaternion renormalisation, then, if switched on, Brownian
  translation (eq. 8-9: body-frame displacements with variance 2 D_i dt) and rotation
  (body-frame rotation vector with variance 2 D_r,i dt applied with the exact exponential map).

Statuses: see :mod:`tracker.result`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .dynamics import INERTIAL, OUTSIDE, rhs, rotation, workspace

EULER, RK4, DOPRI5, RODAS4, ROS_NR = 0, 1, 2, 3, 4
S_DONE, S_OUTSIDE, S_MAX_STEPS, S_UNDERFLOW, S_NONFINITE = 1, 2, 3, 4, 5


@njit(cache=True)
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


@njit(cache=True)
def _omega_from_rate(y, f, o, out):
    """Body angular velocity ``2 conj(q) (x) dq/dt`` (vector part) into ``out[0:3]``."""
    e1, e2, e3, et = y[o], y[o + 1], y[o + 2], y[o + 3]
    d1, d2, d3, dt = f[o], f[o + 1], f[o + 2], f[o + 3]
    # conj(q) = (-e, et); (-e, et) (x) (d, dt) = (et d + dt (-e) + (-e) x d, et dt + e . d)
    out[0] = 2.0 * (et * d1 - dt * e1 - (e2 * d3 - e3 * d2))
    out[1] = 2.0 * (et * d2 - dt * e2 - (e3 * d1 - e1 * d3))
    out[2] = 2.0 * (et * d3 - dt * e3 - (e1 * d2 - e2 * d1))


@njit(cache=True)
def _norm(e, y0, y1, rtol, atol, ysc, w):
    s = 0.0
    nw = 0.0
    for i in range(e.shape[0]):
        if w[i] != 0.0:
            sc = atol * ysc[i] + rtol * max(abs(y0[i]), abs(y1[i]))
            s += (e[i] / sc) ** 2
            nw += 1.0
    return np.sqrt(s / max(nw, 1.0))


@njit(cache=True)
def _jacobian(model, t, y, f0, J, ysc, P, kind, prm, loc, fb, ib):
    n = y.shape[0]
    yj = y.copy()
    fj = np.empty(n)
    for j in range(n):
        d = 1.5e-8 * max(abs(y[j]), ysc[j])
        yj[j] = y[j] + d
        if rhs(model, t, yj, fj, P, kind, prm, loc, fb, ib) == OUTSIDE:
            yj[j] = y[j] - d
            rhs(model, t, yj, fj, P, kind, prm, loc, fb, ib)
            d = -d
        for i in range(n):
            J[i, j] = (fj[i] - f0[i]) / d
        yj[j] = y[j]


@njit(cache=True)
def _brownian(model, y, h, D):
    """Body-frame Brownian translation and rotation over ``h`` (D: Dt1..3, Dr1..3)."""
    xo = 3 if model == INERTIAL else 0
    qo = 9 if model == INERTIAL else 3
    R = np.empty((3, 3))
    rotation(y[qo : qo + 4], R)
    if D[0] > 0.0 or D[1] > 0.0:
        db = np.empty(3)
        for i in range(3):
            db[i] = np.sqrt(2.0 * D[i] * h) * np.random.standard_normal()  # noqa: NPY002
        for i in range(3):
            y[xo + i] += R[0, i] * db[0] + R[1, i] * db[1] + R[2, i] * db[2]
    if D[3] > 0.0 or D[4] > 0.0:
        th = np.empty(3)
        for i in range(3):
            th[i] = np.sqrt(2.0 * D[3 + i] * h) * np.random.standard_normal()  # noqa: NPY002
        exp_map(y, th, qo)


@njit(cache=True)
def integrate_cell(
    method,
    model,
    y,
    t0,
    t_end,
    t_save,
    h0,
    hmax,
    rtol,
    atol,
    ysc,
    w,
    max_steps,
    tab,
    dtab,
    P,
    kind,
    prm,
    loc,
    fb,
    ib,
    D,
    seed,
    out,
    stats,
):
    """Integrate one cell from ``t0`` to ``t_end`` in place; save at ``t_save`` into ``out``.

    ``stats`` += [accepted, rejected, rhs evaluations, jacobians]. Returns
    ``(status, t_reached)``; fixed-step methods use ``h0`` as their step.
    """
    n = y.shape[0]
    qo = 9 if model == INERTIAL else 3
    if seed >= 0:
        np.random.seed(seed)  # noqa: NPY002 - numba has no Generator; per-cell seeds
    ta, tc, tm, te, tal, tnf, tg = tab
    da, db, de = dtab
    adaptive = method >= DOPRI5
    ns = t_save.shape[0]
    k = 0
    t = t0
    while k < ns and t_save[k] <= t0:
        out[k, :] = y
        k += 1
    f0 = np.empty(n)
    y1 = np.empty(n)
    err = np.empty(n)
    yi = np.empty(n)
    J = np.empty((n, n))
    s = int(tg[2])
    K = np.empty((max(s, 7), n))
    if rhs(model, t, y, f0, P, kind, prm, loc, fb, ib) == OUTSIDE:
        return S_OUTSIDE, t
    stats[2] += 1
    h = h0
    need_jac = True
    steps = 0
    order = tg[1] if method >= RODAS4 else 5.0
    while t < t_end:
        if steps >= max_steps:
            return S_MAX_STEPS, t
        target = t_save[k] if k < ns else t_end
        last = False
        hh = min(h, hmax)
        if t + hh >= target * (1 - 1e-14) - 1e-300:
            hh = target - t
            last = True
        if hh <= 1e-14 * max(abs(t), 1e-30) or not np.isfinite(hh):
            return S_UNDERFLOW, t
        status = 0
        if method == EULER:
            for i in range(n):
                y1[i] = y[i] + hh * f0[i]
            # exact exponential-map rotation with omega = 2 conj(q) (x) dq/dt
            _omega_from_rate(y, f0, qo, yi)
            for i in range(4):
                y1[qo + i] = y[qo + i]
            for i in range(3):
                yi[i] *= hh
            exp_map(y1, yi, qo)
        elif method == RK4:
            K[0, :] = f0
            for st in range(1, 4):
                c = 0.5 if st < 3 else 1.0
                for i in range(n):
                    yi[i] = y[i] + c * hh * K[st - 1, i]
                status |= rhs(model, t + c * hh, yi, K[st], P, kind, prm, loc, fb, ib)
            stats[2] += 3
            for i in range(n):
                y1[i] = y[i] + hh / 6.0 * (K[0, i] + 2 * K[1, i] + 2 * K[2, i] + K[3, i])
        elif method == DOPRI5:
            K[0, :] = f0
            for st in range(1, 7):
                for i in range(n):
                    acc = 0.0
                    for j in range(st):
                        acc += da[st, j] * K[j, i]
                    yi[i] = y[i] + hh * acc
                status |= rhs(model, t, yi, K[st], P, kind, prm, loc, fb, ib)
            stats[2] += 6
            for i in range(n):
                y1[i] = yi[i]  # stage 7 point is the 5th-order solution (FSAL)
                acc = 0.0
                for j in range(7):
                    acc += de[j] * K[j, i]
                err[i] = hh * acc
        else:
            if need_jac:
                _jacobian(model, t, y, f0, J, ysc, P, kind, prm, loc, fb, ib)
                stats[2] += n
                stats[3] += 1
                need_jac = False
            M = -J.copy()
            for i in range(n):
                M[i, i] += 1.0 / (hh * tg[0])
            Minv = np.linalg.inv(M)
            fi = f0.copy()
            for st in range(s):
                if st > 0 and tnf[st] != 0.0:
                    for i in range(n):
                        acc = 0.0
                        for j in range(st):
                            acc += ta[st, j] * K[j, i]
                        yi[i] = y[i] + acc
                    status |= rhs(model, t + tal[st] * hh, yi, fi, P, kind, prm, loc, fb, ib)
                    stats[2] += 1
                for i in range(n):
                    acc = fi[i]
                    for j in range(st):
                        acc += tc[st, j] / hh * K[j, i]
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
        if status == OUTSIDE:
            if adaptive and hh > 1e-6 * h0:
                h = 0.5 * hh
                stats[1] += 1
                continue
            return S_OUTSIDE, t
        finite = True
        for i in range(n):
            if not np.isfinite(y1[i]):
                finite = False
        if not finite:
            if adaptive and hh > 1e-6 * h0:
                h = 0.25 * hh
                stats[1] += 1
                continue
            return S_NONFINITE, t
        if adaptive:
            en = _norm(err, y, y1, rtol, atol, ysc, w)
            if en > 1.0:
                stats[1] += 1
                h = hh * max(0.2, 0.9 * en ** (-1.0 / order))
                continue
            fac = 5.0 if en == 0.0 else min(5.0, max(0.2, 0.9 * en ** (-1.0 / order)))
            h_next = hh * fac
        else:
            h_next = h
        # accept
        steps += 1
        stats[0] += 1
        t = target if last else t + hh
        y[:] = y1
        qn = np.sqrt(y[qo] ** 2 + y[qo + 1] ** 2 + y[qo + 2] ** 2 + y[qo + 3] ** 2)
        for i in range(4):
            y[qo + i] /= qn
        if D[0] > 0.0 or D[3] > 0.0 or D[1] > 0.0 or D[4] > 0.0:
            _brownian(model, y, hh, D)
        if last and k < ns:
            out[k, :] = y
            k += 1
        if rhs(model, t, y, f0, P, kind, prm, loc, fb, ib) == OUTSIDE:
            return S_OUTSIDE, t
        stats[2] += 1
        need_jac = True
        if adaptive:
            h = h_next if not last else max(h, h_next)
    return S_DONE, t


@njit(cache=True)
def integrate_batch(
    method,
    model,
    Y,
    t0,
    t_end,
    t_save,
    h0,
    hmax,
    rtol,
    atol,
    ysc,
    w,
    max_steps,
    tab,
    dtab,
    P,
    kind,
    prm,
    loc,
    D,
    seeds,
    out,
    stats,
    status,
    t_final,
):
    """:func:`integrate_cell` for every row of ``Y`` (N, n); per-cell outputs."""
    for c in range(Y.shape[0]):
        fb, ib = workspace()
        y = Y[c].copy()
        out[c, :, :] = np.nan
        st, tf = integrate_cell(
            method,
            model,
            y,
            t0,
            t_end,
            t_save,
            h0[c],
            hmax,
            rtol,
            atol,
            ysc,
            w,
            max_steps,
            tab,
            dtab,
            P,
            kind,
            prm,
            loc,
            fb,
            ib,
            D,
            seeds[c],
            out[c],
            stats[c],
        )
        Y[c, :] = y
        status[c] = st
        t_final[c] = tf
