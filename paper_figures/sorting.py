"""Sorting in the staggered post arrays: ensembles, the oval-tilt sweep and the critical
diameter of spheres, as JSON for the report (:mod:`paper_figures.report`).

* ``designs``: for each Fig. 4 design and beta = 1, 2, 4, an ensemble with Brownian
  translation and rotation on (Euler-Maruyama) started across one lateral period at the
  mid-plane; per cell the lateral displacement per post row (over whole shift periods,
  :func:`cases.analysis.displacement_per_row`), and its contact episodes (a run of saves
  in contact; standing if any save of it was standing, else lying).
* ``tilt``: the oval post's tilt from 0 to 90 degrees, deterministic cells from evenly spaced
  starts (displacement per row against the angle: the design curve the paper samples at two
  points).
* ``critical``: spheres of several diameters in circular-post arrays of two row shifts;
  the simulated critical diameter against Davis's and Inglis's correlations.

Usage: ``python -m paper_figures.sorting --out outputs/report [--preset paper] [--only tilt]``
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import numpy as np

from cases import load_case
from cases.analysis import (
    bump_fraction,
    critical_diameter,
    davis_dc,
    displacement_per_row,
    inglis_dc,
    mean_interval,
)
from flowfem.geometry import UM, PostArrayParams
from tracker import Cells, CellShape, simulate
from tracker.contacts import step_motion
from tracker.step_guard import device_speeds, fixed_step_cap

log = logging.getLogger("paper_figures.sorting")
DESIGNS = ("posts_circular", "posts_oval_tilted", "posts_oval_rotated")


def period_starts(layout, count, x=6 * UM, margin=0.08, period=1):
    """``count`` start points evenly spaced over one lateral period, between the first row's
    posts ``period`` and ``period + 1`` (centres at ``(period + 1/2) lambda`` and
    ``(period + 3/2) lambda``), at ``x`` and the mid-plane. The default keeps the cells a
    period clear of the side wall y = 0, whose gaps (wider than the array's) bend the flow."""
    lam = layout.params_of(PostArrayParams).lateral_period
    y = lam * (period + 0.5 + margin + (1 - 2 * margin) * (np.arange(count) + 0.5) / count)
    return np.column_stack([np.full(count, x), y, np.full(count, layout.height / 2)])


def contact_episodes(contact: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per cell, the number of lying and of standing contact episodes in ``res.contact``."""
    lying = np.zeros(len(contact), int)
    standing = np.zeros(len(contact), int)
    for c, row in enumerate(contact):
        on = np.concatenate([[0], (row > 0).astype(int), [0]])
        starts = np.nonzero(np.diff(on) == 1)[0]
        ends = np.nonzero(np.diff(on) == -1)[0]
        for s, e in zip(starts, ends, strict=False):
            if row[s:e].max() == 2:
                standing[c] += 1
            else:
                lying[c] += 1
    return lying, standing


def brownian_dt(field, shape, wall_shape="spheroid"):
    """The largest Euler-Maruyama step the wall rule allows anywhere in ``field``
    (:func:`tracker.step_guard.fixed_step_cap` at the device's largest speed,
    :func:`tracker.contacts.step_motion` of ``wall_shape``), with a 10 % margin."""
    speed, grad = device_speeds(field)
    return 0.9 * fixed_step_cap(shape, step_motion(shape, wall_shape), speed, grad)


def track(case, field, layout, shape, x, *, brownian=False, seed=0, t_end=None):
    kw = case.track_kwargs(layout)
    kw["save_every"] = min(kw["save_every"] or 5e-4, 2.5e-4)
    if brownian:
        dt = brownian_dt(field, shape, kw.get("wall_shape") or "spheroid")
        kw.update(brownian=True, integrator="euler_maruyama", dt=dt)
    p = np.tile([1.0, 0.0, 0.0], (len(x), 1))
    return simulate(
        field, Cells(x, p, shape), t_end or case.spec["track"]["t_end_s"], seed=seed, **kw
    )


def summarize(res, layout):
    d = displacement_per_row(res, layout)
    f = bump_fraction(d, layout)
    lying, standing = contact_episodes(res.contact)
    m, lo, hi, n = mean_interval(d / UM)
    fm, flo, fhi, _ = mean_interval(f)
    return {
        "n": int(res.n_cells),
        "status": {
            s: int(v)
            for s, v in zip(*np.unique(res.status_names, return_counts=True), strict=False)
        },
        "disp_per_row_um": {"mean": m, "lo": lo, "hi": hi, "n": n},
        "bump_fraction": {"mean": fm, "lo": flo, "hi": fhi},
        "per_cell_disp_um": (d / UM).tolist(),
        "lying_episodes": lying.tolist(),
        "standing_episodes": standing.tolist(),
        "steps": int(res.stats["accepted"]),
        "wall_s": float(res.stats["wall_time"]),
    }


def shape_record(shape):
    """The cell's size for the report: semi-minor axis (um) and aspect ratio."""
    return {"a_um": shape.a / UM, "beta": shape.beta}


def designs(preset, count, seed=1):
    out = {}
    for name in DESIGNS:
        case = load_case(name, preset)
        cf = case.field()
        out[name] = {"layout": case.spec["layout"], "field": cf.info | {"cached": cf.from_cache}}
        for gi, (label, shape) in enumerate(case.shapes()):
            x = period_starts(cf.layout, count)
            res = track(case, cf.field, cf.layout, shape, x, brownian=True, seed=[seed, gi])
            out[name][label] = summarize(res, cf.layout) | shape_record(shape)
            log.info("%s %s: %s um/row", name, label, out[name][label]["disp_per_row_um"])
    return out


TILT_ANGLES = (0, 22.5, 45, 67.5, 90)
CRITICAL_EPS = (0.1, 0.2)
CRITICAL_D_UM = (0.8, 1.2, 1.6, 2.0, 2.4, 2.8, 3.2)


def tilt_case(preset, angle):
    """The tilt sweep's array: design B's ovals at ``angle`` degrees, 10 rows x 4 posts."""
    return load_case(
        "posts_oval_tilted",
        preset,
        {
            "layout": {"post_angle_deg": float(angle), "n_rows": 10, "n_posts": 4},
            "mesh": {"h_max_um": 3.3, "h_obstacle_um": 2.0},
        },
    )


def critical_case(preset, eps):
    """Design A's circular posts at row shift ``eps``, two shift periods long."""
    rows = max(10, int(round(2 / eps)))
    return load_case(
        "posts_circular", preset, {"layout": {"row_shift": float(eps), "n_rows": rows}}
    )


def tilt_sweep(preset, angles, count):
    out = {"angles_deg": list(angles), "runs": {}}
    for ang in angles:
        case = tilt_case(preset, ang)
        # the array (the tilt aside) and the mesh, for the report's description
        out.setdefault("layout", case.spec["layout"])
        out.setdefault("mesh", case.spec["mesh"])
        cf = case.field()
        row = {"field": cf.info | {"cached": cf.from_cache}}
        for label, shape in case.shapes():
            res = track(case, cf.field, cf.layout, shape, period_starts(cf.layout, count))
            row[label] = summarize(res, cf.layout)
        out["runs"][f"{ang:g}"] = row
        log.info("tilt %g deg done", ang)
    return out


def critical(preset, diameters_um, eps_values, count):
    out = {"diameters_um": list(diameters_um), "eps": {}}
    for eps in eps_values:
        case = critical_case(preset, eps)
        out["wall_shape"] = case.spec["track"].get("wall_shape") or "spheroid"
        rows = case.spec["layout"]["n_rows"]
        cf = case.field()
        G = cf.layout.params_of(PostArrayParams).gap
        fr = []
        for D in diameters_um:
            shape = CellShape(a=D / 2 * UM, beta=1.0)
            res = track(case, cf.field, cf.layout, shape, period_starts(cf.layout, count))
            s = summarize(res, cf.layout)
            fr.append(s["bump_fraction"]["mean"])
        dc = critical_diameter(diameters_um, fr)
        out["eps"][f"{eps:g}"] = {
            "rows": rows,
            "gap_um": G / UM,
            "bump_fraction": fr,
            "dc_sim_um": dc,
            "dc_davis_um": davis_dc(G, eps) / UM,
            "dc_inglis_um": inglis_dc(G, eps) / UM,
        }
        log.info(
            "eps %g: Dc %.2f um (Davis %.2f, Inglis %.2f)",
            eps,
            dc,
            davis_dc(G, eps) / UM,
            inglis_dc(G, eps) / UM,
        )
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="outputs/report")
    ap.add_argument("--preset", default=None)
    ap.add_argument("--count", type=int, default=24, help="cells per beta in the ensembles")
    ap.add_argument("--only", choices=("designs", "tilt", "critical"), default=None)
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s", datefmt="%H:%M:%S")
    logging.getLogger("skfem").setLevel(logging.WARNING)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = {
        "designs": lambda: designs(a.preset, a.count),
        "tilt": lambda: tilt_sweep(a.preset, TILT_ANGLES, 8),
        "critical": lambda: critical(a.preset, CRITICAL_D_UM, CRITICAL_EPS, 8),
    }
    for name, job in jobs.items():
        if a.only and name != a.only:
            continue
        t0 = time.perf_counter()
        data = job()
        data["wall_s"] = time.perf_counter() - t0
        data["preset"] = a.preset or "default"
        (out / f"sorting_{name}.json").write_text(json.dumps(data, indent=1, default=float))
        log.info("%s: %.0f s", name, data["wall_s"])


if __name__ == "__main__":
    main()
