"""scipy's ``solve_ivp`` (Radau, BDF, LSODA, RK45) as reference backends, one cell at a time.

Works with any flow object that has ``velocity(points)`` and ``gradient(points)``; the rates
come from the same compiled :func:`tracker.dynamics.rates`. scipy adds 20-70 us of its own per
right-hand-side call (docs/speed_accuracy.md, "Radau and LSODA"), so this path is for
reference and for flows without a compiled record (:mod:`tracker.flow_protocol`).
"""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import solve_ivp

from . import dynamics as dyn
from .post import result_from_states
from .result import S_DONE, S_OUTSIDE, S_UNDERFLOW
from .state import Q_OFFSET, X_OFFSET

NAMES = {"radau": "Radau", "bdf": "BDF", "lsoda": "LSODA", "rk45": "RK45"}


def run_scipy(
    flow, cells, Y0, model, P, t_save, t_end, integrator, rtol, atol, scales, w, D, seeds, t_start
):
    if np.any(D > 0):
        from flowfem.errors import ParameterError

        raise ParameterError("integrator", integrator, "a tracker integrator for Brownian runs")
    qo, xo = Q_OFFSET[model], X_OFFSET[model]
    fb = np.zeros(dyn.FB_SIZE)
    omega = np.zeros(3)
    N, n = Y0.shape
    out = np.full((N, len(t_save), n), np.nan)
    status = np.zeros(N, dtype=np.int64)
    t_final = np.zeros(N)
    counts = {"accepted": 0, "rejected": 0, "rhs_evals": 0, "jacobians": 0}
    vel = np.full((N, len(t_save), 3), np.nan)
    omg = np.full((N, len(t_save), 3), np.nan)
    # atol relative to the component scales (scipy's atol is absolute); u_p and omega can be
    # left out of the norm only approximately: give them a loose absolute tolerance.
    atol_vec = atol * scales * np.where(w > 0, 1.0, 1e6)

    def f(t, y):
        x = y[xo : xo + 3][None]
        uf = np.asarray(flow.velocity(x), dtype=float)[0]
        G = np.asarray(flow.gradient(x), dtype=float)[0]
        dy = np.empty(n)
        if not np.all(np.isfinite(uf)):
            raise _Outside(t)
        fb[dyn.FB_UF : dyn.FB_UF + 3] = uf
        fb[dyn.FB_G : dyn.FB_G + 9] = G.ravel()
        omega[:] = dyn.rates(model, y, fb, P, dy)
        return dy

    for c in range(N):
        # segment by segment between save times: a cell that leaves the domain keeps the
        # samples before it and its last accepted state
        y = Y0[c].copy()
        out[c, 0] = y
        status[c] = S_DONE
        for k in range(1, len(t_save)):
            try:
                sol = solve_ivp(
                    f,
                    (t_save[k - 1], t_save[k]),
                    y,
                    method=NAMES[integrator],
                    rtol=rtol,
                    atol=atol_vec,
                )
            except _Outside:
                status[c] = S_OUTSIDE
                break
            counts["rhs_evals"] += int(sol.nfev)
            counts["jacobians"] += int(getattr(sol, "njev", 0))
            if sol.status != 0:
                status[c] = S_UNDERFLOW  # solve_ivp gave up: the step size became too small
                break
            y = sol.y[:, -1].copy()
            y[qo : qo + 4] /= np.linalg.norm(y[qo : qo + 4])
            out[c, k] = y
            t_final[c] = t_save[k]
        for k in range(len(t_save)):
            y = out[c, k]
            if np.isfinite(y[0]):
                dy = f(t_save[k], y)
                vel[c, k] = y[0:3] if model == dyn.INERTIAL else dy[0:3]
                omg[c, k] = omega
    counts["wall_time"] = time.perf_counter() - t_start
    ok = np.isfinite(out[:, :, 0])
    last = np.where(ok.any(axis=1), ok.shape[1] - 1 - np.argmax(ok[:, ::-1], axis=1), 0)
    final = out[np.arange(N), last]
    settings = dict(integrator=integrator, rtol=rtol, atol=atol)
    return result_from_states(
        out, t_save, model, vel, omg, status, t_final, counts, settings, final
    )


class _Outside(Exception):
    def __init__(self, t):
        super().__init__(f"outside at t={t}")
        self.t = t
