"""The compiled driver: one cell from t0 to t_end, saving, Brownian increments, statuses.

:func:`integrate_cell` runs any stepper of :mod:`tracker.steppers` on either model under the
step-size control of :mod:`tracker.control` (the pieces are separate functions, inlined by
numba), so a loop over cells (:func:`integrate_batch`) stays compiled. The Rosenbrock
methods get a finite-difference Jacobian once per accepted step (reused after rejections).
Steps are shortened to land on the save times. After every accepted step: quaternion
renormalisation, then, if switched on, Brownian
  translation (eq. 8-9: body-frame displacements with variance 2 D_i dt) and rotation
  (body-frame rotation vector with variance 2 D_r,i dt applied with the exact exponential map).

Statuses: see :mod:`tracker.result`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .contacts import LYING, STANDING, bead_world, push_by_deposited
from .control import error_norm, propose_step
from .dynamics import FB_W, INERTIAL, OUTSIDE, SW_WALL, rhs, rotation, wall_c, workspace
from .near_wall import update_wall_factors
from .paper_contact import paper_walls
from .steppers import dopri5_step, euler_step, exp_map, jacobian, rk4_step, rosenbrock_step
from .wall_projection import contact_workspace, motion_bound, resolve_walls, walls_clear

EULER, RK4, DOPRI5, RODAS4, ROS_NR = 0, 1, 2, 3, 4
S_DONE, S_OUTSIDE, S_MAX_STEPS, S_UNDERFLOW, S_NONFINITE, S_DEPOSITED = 1, 2, 3, 4, 5, 6


@njit(cache=True)
def _brownian(model, y, h, D, P, fb):
    """Body-frame Brownian translation and rotation over ``h`` (D: Dt1..3, Dr1..3); near a
    wall (``P[SW_WALL]``) the displacement is ``C`` times the free one plus the Ito drift."""
    xo = 3 if model == INERTIAL else 0
    qo = 9 if model == INERTIAL else 3
    R = np.empty((3, 3))
    rotation(y[qo : qo + 4], R)
    if D[0] > 0.0 or D[1] > 0.0:
        db = np.empty(3)
        for i in range(3):
            db[i] = np.sqrt(2.0 * D[i] * h) * np.random.standard_normal()  # noqa: NPY002
        g0 = R[0, 0] * db[0] + R[1, 0] * db[1] + R[2, 0] * db[2]
        g1 = R[0, 1] * db[0] + R[1, 1] * db[1] + R[2, 1] * db[2]
        g2 = R[0, 2] * db[0] + R[1, 2] * db[1] + R[2, 2] * db[2]
        if P[SW_WALL] != 0.0:
            g0, g1, g2 = wall_c(fb, g0, g1, g2, False)
            v = fb[FB_W + 5] * h
            g0 += v * fb[FB_W + 2]
            g1 += v * fb[FB_W + 3]
            g2 += v * fb[FB_W + 4]
        y[xo] += g0
        y[xo + 1] += g1
        y[xo + 2] += g2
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
    con,
    wfem,
    dep,
    seed,
    out,
    cmode,
    stats,
):
    """Integrate one cell from ``t0`` to ``t_end`` in place; save at ``t_save`` into ``out``.

    ``stats`` += [accepted, rejected, rhs evaluations, jacobians, steps ending in lying
    contact, in standing contact]; ``cmode[k]`` the strongest contact mode (0 none, 1 lying,
    2 standing) since the save before save ``k``. ``con`` = (beads, [r_b, tol, b_half,
    pi a mu, deposition speed, duration, stiffness, paper rule], tip mask,
    wall kinds, wall parameters); ``wfem`` the FEM field's wall arrays or None; no walls
    (empty kinds, ``wfem`` None): no contact handling. Returns
    ``(status, t_reached)``; fixed-step methods use ``h0`` as their step.
    """
    n = y.shape[0]
    qo = 9 if model == INERTIAL else 3
    if seed >= 0:
        np.random.seed(seed)  # noqa: NPY002 - numba has no Generator; per-cell seeds
    tg = tab[6]
    n_new_f = int(tab[5][1:].sum())
    da, de = dtab[0], dtab[2]
    adaptive = method >= DOPRI5
    ns = t_save.shape[0]
    k = 0
    t = t0
    contacts = wfem is not None or con[3].shape[0] > 0
    dep_t = -1.0  # deposition window: elapsed time (-1: not in contact), start position
    dep_x = np.zeros(3)
    xo = 3 if model == INERTIAL else 0
    if contacts:  # a cell seeded overlapping a wall is moved out first
        beads, cp, tips, wkinds, wparams = con
        cws = contact_workspace(beads.shape[0])
        resolve_walls(
            model,
            y,
            P,
            beads,
            cp[0],
            tips,
            wkinds,
            wparams,
            cp[1],
            cp[2],
            cp[3],
            wfem,
            loc,
            ib,
            cws,
        )
        if P[SW_WALL] != 0.0:
            update_wall_factors(model, y, P, wkinds, wparams, wfem, loc, ib, cws, fb, D)
    while k < ns and t_save[k] <= t0:
        out[k, :] = y
        k += 1
    seg_mode = 0  # contact mode since the last save (max: standing > lying > none)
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
    rejected_last = False
    steps = 0
    order = tg[1] if method >= RODAS4 else 5.0
    t_out = -1.0  # time of the last step rejected for leaving the domain
    while t < t_end:
        if steps >= max_steps:
            return S_MAX_STEPS, t
        target = t_save[k] if k < ns else t_end
        last = False
        hh = min(h, hmax)
        if t + hh >= target * (1 - 1e-14) - 1e-300:
            hh = target - t
            last = True
        # a step landing on a save time may be tiny (the rest of a roundoff): not underflow
        if (hh <= 1e-14 * max(abs(t), 1e-30) and not last) or not np.isfinite(hh):
            # steps that collapsed against the domain's boundary (accepted short of it,
            # rejected across it, ever shorter): the cell is leaving, not stuck
            if t_out >= 0.0 and t - t_out <= 1e-9 * max(abs(t), 1e-30):
                return S_OUTSIDE, t
            return S_UNDERFLOW, t
        if method == EULER:
            status = euler_step(y, f0, hh, qo, y1, yi)
        elif method == RK4:
            status = rk4_step(model, t, y, f0, hh, y1, yi, K, P, kind, prm, loc, fb, ib)
            stats[2] += 3
        elif method == DOPRI5:
            status = dopri5_step(
                model, t, y, f0, hh, y1, yi, err, K, da, de, P, kind, prm, loc, fb, ib
            )
            stats[2] += 6
        else:
            if need_jac:
                jacobian(model, t, y, f0, J, ysc, P, kind, prm, loc, fb, ib)
                stats[2] += n
                stats[3] += 1
                need_jac = False
            status = rosenbrock_step(
                model, t, y, f0, hh, J, y1, yi, err, K, tab, P, kind, prm, loc, fb, ib
            )
            stats[2] += n_new_f
        if status == OUTSIDE:
            t_out = t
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
        reach = 0.0
        if adaptive and contacts:  # no bead may move more than a quarter bead radius a step
            reach = motion_bound(y, xo, qo, y1, xo, qo, cp[2])
            if reach > 0.25 * cp[0]:
                h = 0.9 * hh * 0.25 * cp[0] / reach
                stats[1] += 1
                continue
        if adaptive:
            accepted, h_new = propose_step(hh, error_norm(err, y, y1, rtol, atol, ysc, w), order)
            if accepted and reach > 0.0:
                h_new = min(h_new, 0.9 * hh * 0.25 * cp[0] / reach)
            if not accepted:
                stats[1] += 1
                h = h_new
                rejected_last = True
                continue
            h_next = min(h_new, hh) if rejected_last else h_new
            rejected_last = False
        else:
            h_next = h
        # accept
        steps += 1
        stats[0] += 1
        t = target if last else t + hh
        y[:] = y1
        qn = np.sqrt(y[qo] ** 2 + y[qo + 1] ** 2 + y[qo + 2] ** 2 + y[qo + 3] ** 2)
        if not (qn > 1e-150 and qn < 1e150):  # degenerate quaternion: a status, not a crash
            return S_NONFINITE, t
        for i in range(4):
            y[qo + i] /= qn
        if D[0] > 0.0 or D[3] > 0.0 or D[1] > 0.0 or D[4] > 0.0:
            _brownian(model, y, hh, D, P, fb)
        if contacts:
            mode = 0
            if model == INERTIAL and cp[7] > 0.0:  # the paper's eq. 18-22
                mode, _ = paper_walls(
                    y, P, beads, cp[0], tips, wkinds, wparams, cp[2], wfem, loc, ib, cws
                )
            elif not walls_clear(model, y, cws, cp[2], beads, cp[0], wkinds, wparams, wfem):
                mode, _ = resolve_walls(
                    model,
                    y,
                    P,
                    beads,
                    cp[0],
                    tips,
                    wkinds,
                    wparams,
                    cp[1],
                    cp[2],
                    cp[3],
                    wfem,
                    loc,
                    ib,
                    cws,
                )
            seg_mode = max(seg_mode, mode)
            if P[SW_WALL] != 0.0:
                update_wall_factors(model, y, P, wkinds, wparams, wfem, loc, ib, cws, fb, D)
            if mode == LYING:
                stats[4] += 1
            elif mode == STANDING:
                stats[5] += 1
            if cp[5] > 0.0:  # deposition: in contact and slow for cp[5] seconds
                obs, obs_t, n_obs = dep
                pairs = push_by_deposited(
                    model, y, P, beads, cp[0], cp[6], obs, obs_t, n_obs[0], t, hh, cp[3], cp[14]
                )
                touching = mode != 0 or pairs > 0
                inside = True  # the Deposition region, cp[8:11] to cp[11:14]
                for i in range(3):
                    if y[xo + i] < cp[8 + i] or y[xo + i] > cp[11 + i]:
                        inside = False
                # held: in contact for a window of cp[5] s with a net displacement below
                # cp[4] * window (a held cell may jitter between flow and wall every step)
                held = False
                if not (touching and inside):
                    dep_t = -1.0
                elif dep_t < 0.0:
                    dep_t = 0.0
                    for i in range(3):
                        dep_x[i] = y[xo + i]
                else:
                    dep_t += hh
                    if dep_t >= cp[5]:
                        net = np.sqrt(
                            (y[xo] - dep_x[0]) ** 2
                            + (y[xo + 1] - dep_x[1]) ** 2
                            + (y[xo + 2] - dep_x[2]) ** 2
                        )
                        held = net <= cp[4] * dep_t
                        dep_t = 0.0
                        for i in range(3):
                            dep_x[i] = y[xo + i]
                if held:
                    if last and k < ns:
                        out[k, :] = y
                        cmode[k] = seg_mode
                    if n_obs[0] < obs.shape[0]:
                        bead_world(model, y, beads, obs[n_obs[0]])
                        obs_t[n_obs[0]] = t
                        n_obs[0] += 1
                    return S_DEPOSITED, t
        if last and k < ns:
            out[k, :] = y
            cmode[k] = seg_mode
            seg_mode = 0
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
    con,
    wfem,
    seeds,
    out,
    modes,
    stats,
    status,
    t_final,
):
    """:func:`integrate_cell` for every row of ``Y`` (N, n); per-cell outputs. Cells run in
    order; deposited cells become obstacles for the cells after them."""
    nb = con[0].shape[0]
    dep = (np.empty((Y.shape[0], nb, 3)), np.empty(Y.shape[0]), np.zeros(1, np.int64))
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
            con,
            wfem,
            dep,
            seeds[c],
            out[c],
            modes[c],
            stats[c],
        )
        Y[c, :] = y
        status[c] = st
        t_final[c] = tf
