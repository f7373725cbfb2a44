"""Turn the compiled integrator's raw states into a :class:`tracker.result.Result`."""

from __future__ import annotations

import numpy as np
from numba import njit

from . import dynamics as dyn
from .flow_protocol import flow_eval
from .result import S_EXITED, S_OUTSIDE, Result
from .state import Q_OFFSET, X_OFFSET, x_at


def label_exits(res, flow):
    """Outside -> ``exited`` for cells whose last point inside is nearer a port of ``flow``
    (from its metadata, see :meth:`flowfem.field.FlowField.from_skfem`) than any wall;
    fills ``res.exit_port`` (port name, or None)."""
    ports = (getattr(flow, "metadata", None) or {}).get("ports") or {}
    res.exit_port = [None] * res.n_cells
    idx = np.flatnonzero(res.status == S_OUTSIDE)
    if not ports or len(idx) == 0:
        return res
    x = res.final_position[idx]
    names = list(ports)
    dport = np.stack(
        [
            np.linalg.norm(
                x - np.clip(x, ports[k]["lo"], ports[k]["hi"]), axis=1
            )  # distance to the port's bounding box
            for k in names
        ],
        axis=1,
    )
    walls = bool(getattr(flow, "has_walls", False))
    dwall = flow.wall_distance(x)[0] if walls else np.full(len(x), np.inf)
    near = np.argmin(dport, axis=1)
    for j, c in enumerate(idx):
        if dport[j, near[j]] <= dwall[j]:
            res.status[c] = S_EXITED
            res.exit_port[c] = names[near[j]]
    return res


@njit(cache=True)
def _rates(model, out, P, flow, vel, omg):
    """Velocity and body angular velocity at the saved states ``out`` (N, T, n): the state's
    own (inertial model), or the free rates of :func:`tracker.dynamics.rates` (overdamped:
    what :func:`tracker.dynamics.rhs` gives without contact rows), from one flow evaluation
    per state; NaN where a state is NaN (a stopped cell) or outside the flow."""
    fb, ib = dyn.workspace()
    xo = x_at(model)
    dy = np.empty(out.shape[2])
    for c in range(out.shape[0]):
        ib[0] = -1
        for k in range(out.shape[1]):
            y = out[c, k]
            if not np.isfinite(y[0]):
                continue
            if not flow_eval(flow, fb, ib, y[xo], y[xo + 1], y[xo + 2]):
                continue
            if model == dyn.INERTIAL:
                for i in range(3):
                    vel[c, k, i] = y[i]
                    omg[c, k, i] = y[6 + i]
            else:
                o0, o1, o2 = dyn.rates(model, y, fb, P, dy)
                for i in range(3):  # element by element: no shape-error path to compile
                    vel[c, k, i] = dy[i]
                omg[c, k, 0], omg[c, k, 1], omg[c, k, 2] = o0, o1, o2


def orientation_of(q):
    """Symmetry axis ``R(q)[1, :]`` (eq. 4) of quaternions ``(..., 4)``; unlike
    :func:`tracker.quaternion.orientation` it passes NaN rows (stopped cells) through."""
    e1, e2, e3, et = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [2 * (e2 * e1 - e3 * et), 1 - 2 * (e3 * e3 + e1 * e1), 2 * (e2 * e3 + e1 * et)], axis=-1
    )


def assemble_result(res, t_save, model, P, flow, wall, settings, final):
    """A :class:`Result` from the driver's :class:`tracker.driver.BatchOutput` ``res``;
    ``flow`` the flow record (velocities and angular velocities at the saves come from the
    compiled right-hand side), ``final`` the final states (N, n), ``wall`` the wall time."""
    out, stats = res.out, res.stats
    vel = np.full(out.shape[:2] + (3,), np.nan)
    omg = np.full(out.shape[:2] + (3,), np.nan)
    _rates(model, out, P, flow, vel, omg)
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
    return result_from_states(
        out, t_save, model, vel, omg, res.status, res.t_final, st, settings, final, res.modes
    )


def result_from_states(
    out, t_save, model, vel, omg, status, t_final, stats, settings, final, modes=None
):
    """A :class:`Result` from raw states ``out`` (N, T, n), the final states (N, n) and the
    contact modes at the saves (N, T) (None: no contact handling, all 0)."""
    qo, xo = Q_OFFSET[model], X_OFFSET[model]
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
        contact=(np.zeros(out.shape[:2], np.int8) if modes is None else modes.astype(np.int8)),
    )
