"""Model selection on a case: the scene's numbers, the chosen model, and a check that the
chosen model stays within its stated error of the full one (issue 6, part 3).

* :func:`scene` reads the speed, velocity-gradient and length scales from the case's field:
  the largest nodal speed, the largest gradient at element centroids, the feature (post gap
  or sieve aperture), the height, and the case's tracking time as the transit time.
* :func:`choose` passes them to :func:`tracker.selection.select_model`.
* :func:`check` tracks the same cells with the full model (the paper's inertial model,
  RODAS4, gravity and F_PG on) and with the chosen one, deterministically (Brownian motion,
  where chosen, is on in both and is not a left-out term), and reports the largest
  position (um) and axis (deg) difference at the save times, before the first wall contact
  and over the whole run, against the stated estimate, with both wall times. After a
  contact the paths may part for good (one cell held, the other sliding off): that part is
  reported, not estimated.
"""

from __future__ import annotations

import math
import time

import numpy as np

from cases.analysis import post_rows
from flowfem.geometry import UM, SieveTrapParams
from tracker import Cells, Physics, simulate
from tracker.inertia_estimate import inertia_shift
from tracker.selection import ModelChoice, select_model


def scene(case) -> dict:
    """Scales of the case's scene from its field (SI units)."""
    cf = case.field()
    fld, layout = cf.field, cf.layout
    arr = fld.arrays()
    U = float(np.linalg.norm(arr["node_velocity"], axis=-1).max())
    cent = arr["vertices"][arr["tets"]].mean(axis=1)
    G = fld.gradient(cent)
    gamma = float(np.nanmax(np.linalg.norm(G, axis=(1, 2))))
    sieve = layout.spec
    if isinstance(sieve, SieveTrapParams):
        L = sieve.aperture_width
    else:  # a finite post array or a lattice
        L = post_rows(layout).gap
    return {
        "speed": U,
        "shear_rate": gamma,
        "length": float(L),
        "height": float(layout.height),
        "transit_time": float(case.spec["track"]["t_end_s"]),
    }


def choose(case, shape, **tols) -> ModelChoice:
    """The model :func:`tracker.selection.select_model` picks for ``shape`` in ``case``."""
    return select_model(shape, **scene(case), **tols)


def _first_contact(res) -> np.ndarray:
    """Index of each cell's first save in contact (or the number of saves)."""
    c = res.contact if res.contact is not None else np.zeros(res.position.shape[:2], int)
    hit = c > 0
    return np.where(hit.any(axis=1), hit.argmax(axis=1), c.shape[1])


def _axis_deg(p, q):
    s = np.linalg.norm(np.cross(p, q), axis=-1)
    return np.degrees(np.arctan2(s, np.abs(np.sum(p * q, axis=-1))))


def _kwargs(base: dict, choice: ModelChoice) -> tuple[dict, dict]:
    """The simulate keywords of the full model and of the chosen one."""
    full = base | dict(model="inertial", integrator="rodas4", physics=Physics())
    sel = base | dict(
        model=choice.model,
        integrator="rodas4" if choice.model == "inertial" else "dopri5",
        physics=_physics(choice),
    )
    return full, sel


def _physics(choice: ModelChoice) -> Physics:
    """The chosen model's physics (the overdamped model in its consistent form)."""
    return Physics(
        gravity=choice.physics_gravity, pressure_gradient=choice.physics_pressure_gradient
    )


def _timed(fld, cells, T, kw) -> float:
    """Wall time (s) of one simulate call."""
    t0 = time.perf_counter()
    simulate(fld, cells, T, **kw)
    return time.perf_counter() - t0


def _estimate(fld, sel, before, shape, choice) -> tuple[float, float]:
    """Largest predicted position (um) and axis (deg) shift along the chosen model's paths
    before the first contact (:func:`tracker.inertia_estimate.inertia_shift`)."""
    est_um = est_deg = 0.0
    for c in range(len(before)):
        m = np.flatnonzero(before[c])
        if len(m) >= 3:
            pu, pd = inertia_shift(
                fld,
                sel.t[m],
                sel.position[c, m],
                sel.orientation[c, m],
                shape,
                gravity=None if choice.physics_gravity else Physics().g,
                inertia=choice.model != "inertial",
                physics=_physics(choice),
            )
            est_um, est_deg = max(est_um, pu.max()), max(est_deg, pd.max())
    return est_um, est_deg


def _compare(case, fld, group, choice, base, T, fine, own_save, safety) -> dict:
    """One group's row of :func:`check`."""
    cells = Cells(group.x, group.p, group.shape)
    full_kw, sel_kw = _kwargs(base, choice)
    full = simulate(fld, cells, T, **(full_kw | {"save_every": fine}))
    sel = simulate(fld, cells, T, **(sel_kw | {"save_every": fine}))
    t_full = _timed(fld, cells, T, full_kw | {"save_every": own_save})
    t_sel = _timed(fld, cells, T, sel_kw | {"save_every": own_save})
    dx = np.linalg.norm(full.position - sel.position, axis=-1) / UM
    da = _axis_deg(full.orientation, sel.orientation)
    ok = np.isfinite(dx) & np.isfinite(da)
    k = np.minimum(_first_contact(full), _first_contact(sel))
    before = ok & (np.arange(dx.shape[1])[None] < k[:, None])
    mx = lambda a, m: float(a[m].max()) if m.any() else 0.0  # noqa: E731
    est_um, est_deg = _estimate(fld, sel, before, group.shape, choice)
    return {
        "case": case.name,
        "group": group.label,
        "cells": cells.n,
        "t_end_s": T,
        "selected": choice.model,
        "gravity": choice.physics_gravity,
        "brownian": choice.brownian,
        "stokes": choice.numbers["stokes"],
        "pressure_gradient": choice.physics_pressure_gradient,
        "bound_um": choice.errors["inertia_um"]
        + (0.0 if choice.physics_pressure_gradient else choice.errors["fluid_acceleration_um"]),
        "predicted_um": est_um,
        "predicted_deg": est_deg,
        "estimate_um": safety * est_um,
        "estimate_deg": safety * est_deg,
        "diff_um_before_contact": mx(dx, before),
        "diff_deg_before_contact": mx(da, before),
        "diff_um": mx(dx, ok),
        "diff_deg": mx(da, ok),
        "cells_in_contact": int((k < dx.shape[1]).sum()),
        "same_status": bool(np.all(full.status == sel.status)),
        "wall_full_s": t_full,
        "wall_selected_s": t_sel,
        "speedup": t_full / max(t_sel, 1e-9),
        "choice": str(choice),
    }


def check(
    case, *, count: int = 3, t_end: float | None = None, groups=None, safety: float = 2.0
) -> list[dict]:
    """Full against chosen model for every cell group of ``case`` (see the module doc).

    The stated estimate is ``safety`` times the first-order shift predicted along the chosen
    model's path (:func:`tracker.inertia_estimate.inertia_shift`) before the first contact,
    of inertia and, when gravity is left out, of settling. Paths are saved every
    ``0.02 / gamma_max`` s (the prediction's explicit update needs ``dt gamma << 1``, and a
    contact shorter than the save interval would go unseen); the speed-up is timed in a
    second pair of runs at the case's own save interval. The cells are seeded as
    :meth:`cases.Case.run` seeds them (:func:`cases.plan.plan_run`), ``count`` per group.
    """
    from .plan import plan_run

    cf = case.field()
    sc = scene(case)
    T = t_end or sc["transit_time"]
    base = case.track_kwargs(cf.layout)
    for k in ("model", "integrator", "brownian", "dt", "physics"):
        base.pop(k)
    own_save = base["save_every"] or T / 100
    fine = 0.02 / sc["shear_rate"]
    rows = []
    for g in plan_run(case, count=count, groups=groups).groups:
        choice = select_model(g.shape, **(sc | {"transit_time": T}))
        rows.append(_compare(case, cf.field, g, choice, base, T, fine, own_save, safety))
    return rows


def within(row) -> bool:
    """Whether the measured differences before contact are inside the stated estimate."""
    return (
        row["diff_um_before_contact"] <= row["estimate_um"]
        and row["diff_deg_before_contact"] <= row["estimate_deg"]
        and math.isfinite(row["diff_um"])
    )
