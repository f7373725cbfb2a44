"""Work-precision charts of the tracker's integrators (issue 6): error against wall time.

Three scenes, every method and setting measured in one run:

* ``jeffery``: E. coli (beta = 4) in simple shear (1000 1/s), 4 cells in the shear plane,
  1.25 Jeffery periods. Overdamped error: the orientation against Jeffery's closed form
  ``tan phi = -(1/beta) tan(rate t / (beta + 1/beta) + theta0)``; inertial error: against
  RODAS4 at rtol 1e-12 (inertia moves the orbit off Jeffery's by ~St, see ``meta``).
* ``fem``: 3 cells (beta = 4) through the circular-post case's FEM field without walls (the
  centres follow streamlines, so every method, scipy's included, can run it); error: the
  largest position (um) and orientation (deg) deviation at the save times from RODAS4 at
  rtol 1e-11.
* ``fem_walls``: the same cells with wall contacts (``walls="field"``); scipy's methods
  cannot apply the contact projection after each step and are left out.

Adaptive methods sweep rtol from 1e-2 to 1e-12 (the tolerance extremes); the fixed-step
methods sweep dt. A run that ends in a failure status is recorded with it. The data go to
``docs/charts/wp_tracker.{json,csv}`` and the chart to ``docs/charts/wp_tracker.png``.

Usage: ``python -m benchmarks.charts.wp_tracker [--quick] [--plot-only]``
"""

from __future__ import annotations

import math
import time

import numpy as np

from benchmarks.charts.chartio import chart_main, load_rows, stamp
from tracker import Cells, CellShape, Physics, simulate
from tracker.flows import SimpleShear
from tracker.stability import fastest_relaxation

RATE = 1000.0
BETA = 4.0
ADAPTIVE = ("rodas4", "ros_nr", "dopri5", "radau", "lsoda")
COMPILED = ("rodas4", "ros_nr", "dopri5")
RTOLS = (1e-2, 1e-4, 1e-6, 1e-8, 1e-10, 1e-12)
NAME = "wp_tracker"


def jeffery_period(beta=BETA, rate=RATE):
    return 2 * math.pi * (beta + 1 / beta) / rate


def jeffery_axis(p0, t, beta=BETA, rate=RATE):
    """Exact Jeffery orbit for u = (rate y, 0, 0): the axis is the normalised solution of the
    linear equation q' = (W + lam E) q, q(t) = expm(t (W + lam E)) p0 (Jeffery 1922;
    lam = (beta^2 - 1)/(beta^2 + 1)), for any starting axis, in or out of the shear plane."""
    from scipy.linalg import expm

    lam = (beta**2 - 1) / (beta**2 + 1)
    G = np.zeros((3, 3))
    G[0, 1] = rate
    A = 0.5 * (G - G.T) + lam * 0.5 * (G + G.T)
    q = np.asarray(p0, float) @ expm(t * A).T
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def axis_angle_deg(p, q):
    """Angle between axes (a rod's axis has no sign), degrees; atan2 keeps full precision
    at small angles (arccos of the dot product bottoms out at ~1e-6 deg)."""
    c = np.abs(np.sum(p * q, axis=-1))
    s = np.linalg.norm(np.cross(p, q), axis=-1)
    return np.degrees(np.arctan2(s, c))


_WARM = set()


def timed(repeats, *args, **kwargs):
    """Best wall time of ``repeats`` runs of ``simulate(*args, **kwargs)``, and the result.
    The first run of each compiled method, model, flow and wall setting runs once untimed
    before: numba compiles each such combination on its first call (10-86 s each in the
    charts before this warm-up)."""
    from tracker.methods import METHODS

    key = (type(args[0]).__name__, kwargs.get("model"), kwargs.get("integrator"))
    key += (kwargs.get("walls") is not None,)
    if kwargs.get("integrator") in METHODS and key not in _WARM:
        simulate(*args, **kwargs)
        _WARM.add(key)
    best, out = math.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = simulate(*args, **kwargs)
        best = min(best, time.perf_counter() - t0)
    return best, out


def _row(scene, model, method, setting, value, wall, res, **extra):
    """One measured setting: what ran, its cost and how it ended."""
    head = dict(scene=scene, model=model, method=method, setting=setting, value=value)
    cost = dict(wall_s=wall, steps=res.stats.get("accepted", 0), rhs=res.stats.get("rhs_evals", 0))
    return head | cost | dict(status=_status(res)) | extra


def _status(res):
    names = set(res.status_names)
    return "+".join(sorted(names))


def run_jeffery(models, quick):
    shape = CellShape(beta=BETA)
    T = 1.25 * jeffery_period()
    # in and out of the shear plane (out of it the spin about the axis is excited, whose
    # relaxation is the inertial model's stiffest mode)
    p0 = np.array([[1.0, 0.0, 0.0], [0.8, 0.5, 0.3], [0.2, 0.9, 0.4], [-0.5, 0.3, 0.8]])
    cells = Cells(np.zeros((4, 3)), p0, shape)
    flow = SimpleShear(RATE)
    kw = dict(physics=Physics.none(), save_every=T)
    exact = jeffery_axis(cells.orientations, T)
    for m in ("rodas4", "radau"):  # compile (and import) before timing
        simulate(flow, cells, T / 100, integrator=m, **kw)
    rows, meta = [], {"t_end_s": T, "rate_1_s": RATE, "beta": BETA, "tau_min_s": 0.0}
    tau = fastest_relaxation(shape)
    meta["tau_min_s"] = tau
    for model in models:
        ref = None
        if model == "inertial":
            ref = simulate(flow, cells, T, model=model, integrator="rodas4", rtol=1e-12, **kw)
            rr = simulate(flow, cells, T, model=model, integrator="radau", rtol=1e-12, **kw)
            meta["inertial_ref_vs_radau_deg"] = float(
                axis_angle_deg(ref.orientation[:, -1], rr.orientation[:, -1]).max()
            )
            meta["inertial_ref_vs_jeffery_deg"] = float(
                axis_angle_deg(ref.orientation[:, -1], exact).max()
            )
            target = ref.orientation[:, -1]
        else:
            target = exact
        settings = [(m, "rtol", r) for m in ADAPTIVE for r in RTOLS]
        if model == "overdamped":
            n_steps = (25, 100, 400, 1600) if quick else (25, 50, 100, 200, 400, 1600, 6400)
            settings += [(m, "dt", T / n) for m in ("rk4", "euler") for n in n_steps]
        else:
            # explicit methods on the inertial model: stable only below 2.79 (RK4) tau_min
            settings += [("rk4", "dt", f * tau) for f in ((2.5, 1.0) if quick else (2.7, 2.5, 1.0))]
            settings += [("rk4", "dt", 3.0 * tau)]  # past the stability limit: fails
        if quick:
            settings = [s for s in settings if not (s[1] == "rtol" and s[2] in (1e-4, 1e-8))]
        for method, kind, val in settings:
            if model == "inertial" and method == "dopri5" and kind == "rtol" and val < 1e-6:
                continue  # stiff: the same ~3 tau_min steps at every rtol (shown at 1e-2..1e-6)
            args = dict(integrator=method, **kw)
            args.update(rtol=val) if kind == "rtol" else args.update(dt=val, max_step=val)
            if kind == "dt":
                args["save_every"] = T
            wall, res = timed(1, flow, cells, T, model=model, **args)
            if wall < 0.3:
                wall, res = timed(3, flow, cells, T, model=model, **args)
            err = axis_angle_deg(res.orientation[:, -1], target)
            e = float(np.nanmax(err)) if np.all(np.isfinite(err)) else math.inf
            rows.append(_row("jeffery", model, method, kind, val, wall, res, err_deg=e))
            print(_fmt(rows[-1]), flush=True)
    return rows, meta


def _fem_cells():
    y = np.array([20.0, 24.0, 28.0]) * 1e-6
    x = np.column_stack([np.full(3, 6e-6), y, np.full(3, 5e-6)])
    return Cells(x, np.tile([1.0, 0.0, 0.0], (3, 1)), CellShape(beta=BETA))


def _deviation(res, ref):
    n = min(res.position.shape[1], ref.position.shape[1])
    dx = np.linalg.norm(res.position[:, :n] - ref.position[:, :n], axis=-1) / 1e-6
    dp = axis_angle_deg(res.orientation[:, :n], ref.orientation[:, :n])
    ok = np.isfinite(ref.position[:, :n, 0])
    if not np.all(np.isfinite(dx[ok])):
        return math.inf, math.inf
    return float(dx[ok].max()), float(dp[ok].max())


def run_fem(models, quick, walls):
    from cases import load_case

    field = load_case("posts_circular").field().field
    cells = _fem_cells()
    T = 10e-3 if quick else 20e-3  # past the first rows of posts
    kw = dict(save_every=T / 50, physics=Physics.none())
    if walls:
        kw["walls"] = "field"
    scene = "fem_walls" if walls else "fem"
    rows, meta = [], {"t_end_s": T, "cells": 3, "beta": BETA}
    tau = fastest_relaxation(cells.shape)
    # compile (and import) before timing; scipy's radau does not see walls (it is refused)
    for m in ("rodas4",) if walls else ("rodas4", "radau"):
        simulate(field, cells, T / 100, integrator=m, **kw)
    for model in models:
        ref = simulate(field, cells, T, model=model, integrator="rodas4", rtol=1e-11, **kw)
        meta[f"{model}_ref_status"] = _status(ref)
        methods = COMPILED if walls else ADAPTIVE
        rtols = (1e-2, 1e-4, 1e-6, 1e-8) if quick else (1e-2, 1e-3, 1e-4, 1e-6, 1e-8, 1e-10)
        settings = [(m, "rtol", r) for m in methods for r in rtols]
        if model == "overdamped":
            ns = (200, 800, 3200) if quick else (100, 200, 400, 800, 1600, 3200, 12800)
            settings += [(m, "dt", T / n) for m in ("rk4", "euler") for n in ns]
        else:
            settings += [("rk4", "dt", 2.5 * tau)]
        for method, kind, val in settings:
            if model == "inertial" and method == "dopri5" and kind == "rtol" and val < 1e-4:
                continue
            if method in ("radau", "lsoda") and model == "inertial" and val < 1e-8:
                continue  # minutes per run through the Python field evaluation
            args = dict(integrator=method, **kw)
            if kind == "dt":  # a whole number of steps per save interval: same save times
                val = kw["save_every"] / max(1, round(kw["save_every"] / val))
            args.update(rtol=val) if kind == "rtol" else args.update(dt=val)
            try:
                wall, res = timed(1, field, cells, T, model=model, **args)
            except Exception as e:  # noqa: BLE001 - a refused setting is a data point
                rows.append(
                    dict(
                        scene=scene,
                        model=model,
                        method=method,
                        setting=kind,
                        value=val,
                        status=f"refused: {str(e)[:80]}",
                    )
                )
                print(rows[-1], flush=True)
                continue
            ex, ep = _deviation(res, ref)
            contact = res.stats.get("contact_steps_lying", 0)
            contact += res.stats.get("contact_steps_standing", 0)
            row = _row(scene, model, method, kind, val, wall, res, contact_steps=contact)
            rows.append(row | dict(err_um=ex, err_deg=ep))
            print(_fmt(rows[-1]), flush=True)
    return rows, meta


def _fmt(r):
    e = f"{r.get('err_um', float('nan')):9.2e} um " if "err_um" in r else ""
    return (
        f"{r['scene']:>9} {r['model']:>10} {r['method']:>7} {r['setting']}={r['value']:8.1e} "
        f"{r['wall_s']:8.3f} s {r['rhs']:>8} rhs {e}{r['err_deg']:9.2e} deg {r['status']}"
    )


COLORS = {
    "rodas4": "C0",
    "ros_nr": "C1",
    "dopri5": "C2",
    "radau": "C3",
    "lsoda": "C4",
    "rk4": "C5",
    "euler": "C7",
}


def plot(path_json, out_png):
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    doc = load_rows(path_json)
    rows = doc["rows"]
    panels = [
        (s, m)
        for s in ("jeffery", "fem", "fem_walls")
        for m in ("overdamped", "inertial")
        if any(r["scene"] == s and r["model"] == m for r in rows)
    ]
    fig, axes = plt.subplots(2, 3, figsize=(15, 8.5), squeeze=False)
    titles = {
        "jeffery": "Jeffery orbit, shear 1000 1/s",
        "fem": "FEM post array, no walls",
        "fem_walls": "FEM post array, wall contacts",
    }
    for ax in axes.ravel():
        ax.set_visible(False)
    for k, (scene, model) in enumerate(panels):
        ax = axes[
            ("overdamped", "inertial").index(model), ("jeffery", "fem", "fem_walls").index(scene)
        ]
        ax.set_visible(True)
        key = "err_deg" if scene == "jeffery" else "err_um"
        floor = 1e-13 if scene == "jeffery" else 1e-9
        for method in COLORS:
            pts = [
                r
                for r in rows
                if r["scene"] == scene
                and r["model"] == model
                and r["method"] == method
                and "wall_s" in r
            ]
            if not pts:
                continue
            # the reference itself (RODAS4 at the reference tolerance) is not a data point
            if scene == "jeffery" and model == "inertial":
                pts = [r for r in pts if not (r["method"] == "rodas4" and r["value"] <= 1e-12)]
            pts.sort(key=lambda r: -r["value"])  # loose to tight: one line per method
            ok = [
                r
                for r in pts
                if math.isfinite(r[key]) and r["status"] in ("done", "done+exited", "exited")
            ]
            bad = [r for r in pts if r not in ok]
            if ok:
                ax.loglog(
                    [r["wall_s"] for r in ok],
                    [max(r[key], floor) for r in ok],
                    "o-",
                    color=COLORS[method],
                    label=method,
                    ms=4,
                )
            for r in bad:
                ax.loglog(
                    r["wall_s"], 1e2 if scene == "jeffery" else 1e2, "x", color=COLORS[method], ms=8
                )
                ax.annotate(r["status"][:14], (r["wall_s"], 1e2), fontsize=6, color=COLORS[method])
        ax.set_title(f"{titles[scene]}: {model}", fontsize=10)
        ax.set_xlabel("wall time (s), 3-4 cells")
        ax.set_ylabel("orientation error (deg)" if scene == "jeffery" else "position error (um)")
        ax.grid(True, which="major", alpha=0.3)
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.legend(fontsize=7)
        if k == 0:
            stamp(ax, doc["machine"])
    fig.suptitle("Work-precision: integrators (x = failed run, marked at the top)", fontsize=11)
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)
    plt.close(fig)
    return out_png


def measure(quick):
    models = ("overdamped", "inertial")
    rows, meta = [], {}
    for fn in (
        lambda: run_jeffery(models, quick),
        lambda: run_fem(models, quick, walls=False),
        lambda: run_fem(models, quick, walls=True),
    ):
        r, m = fn()
        rows += r
        meta[r[0]["scene"]] = m
    return rows, meta


def main(argv=None):
    chart_main(__doc__, NAME, measure, plot, argv, quick_help="fewer settings (a few minutes)")


if __name__ == "__main__":
    main()
