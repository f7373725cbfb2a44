"""Turn the compiled integrator's raw states into a :class:`tracker.result.Result`."""

from __future__ import annotations

import numpy as np
from numba import njit

from . import dynamics as dyn
from .result import Result


@njit(cache=True)
def _rates(model, out, P, kind, prm, loc, vel, omg):
    fb, ib = dyn.workspace()
    n = out.shape[2]
    dy = np.empty(n)
    for c in range(out.shape[0]):
        ib[0] = -1
        for k in range(out.shape[1]):
            y = out[c, k]
            if not np.isfinite(y[0]):
                continue
            if dyn.rhs(model, 0.0, y, dy, P, kind, prm, loc, fb, ib) == dyn.OUTSIDE:
                continue
            if model == dyn.INERTIAL:
                vel[c, k] = y[0:3]
                omg[c, k] = y[6:9]
            else:
                vel[c, k] = dy[0:3]
                w = np.empty(3)
                dyn.angular_velocity(model, y, P, kind, prm, loc, fb, ib, w)
                omg[c, k] = w


def orientation_of(q):
    """Symmetry axis ``R(q)[1, :]`` (eq. 4) of quaternions ``(..., 4)``; unlike
    :func:`tracker.quaternion.orientation` it passes NaN rows (stopped cells) through."""
    e1, e2, e3, et = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [2 * (e2 * e1 - e3 * et), 1 - 2 * (e3 * e3 + e1 * e1), 2 * (e2 * e3 + e1 * et)], axis=-1
    )


def assemble_result(
    out, t_save, model, P, kind, prm, loc, status, t_final, stats, wall, settings, final
):
    vel = np.full(out.shape[:2] + (3,), np.nan)
    omg = np.full(out.shape[:2] + (3,), np.nan)
    _rates(model, out, P, kind, prm, loc, vel, omg)
    st = {
        "accepted": int(stats[:, 0].sum()),
        "rejected": int(stats[:, 1].sum()),
        "rhs_evals": int(stats[:, 2].sum()),
        "jacobians": int(stats[:, 3].sum()),
        "contact_steps_lying": int(stats[:, 4].sum()),
        "contact_steps_standing": int(stats[:, 5].sum()),
        "per_cell": stats,
        "wall_time": wall,
    }
    return result_from_states(out, t_save, model, vel, omg, status, t_final, st, settings, final)


def result_from_states(out, t_save, model, vel, omg, status, t_final, stats, settings, final):
    """A :class:`Result` from raw states ``out`` (N, T, n) and the final states (N, n)."""
    qo = 9 if model == dyn.INERTIAL else 3
    xo = 3 if model == dyn.INERTIAL else 0
    q = out[:, :, qo : qo + 4]
    return Result(
        t=t_save,
        position=out[:, :, xo : xo + 3],
        velocity=vel,
        orientation=orientation_of(q),
        quaternion=q,
        angular_velocity=omg,
        status=status,
        t_final=t_final,
        stats=stats,
        settings=settings,
        final_position=final[:, xo : xo + 3].copy(),
        final_orientation=orientation_of(final[:, qo : qo + 4]),
    )
