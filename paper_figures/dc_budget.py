"""Error budget of a sphere critical diameter in a periodic DLD lattice.

The critical diameter ``Dc`` of :mod:`paper_figures.lattice_sorting` is where the mean bump
fraction of the spheres over shift periods 2-3 crosses 1/2 (linear between the bracketing
diameters). Its budget at one grid point, on the same starts and diameters in every variant
(rows as :mod:`paper_figures.budget_terms` defines them):

* **statistical**: the spheres start evenly over one lateral period, so ``Dc`` is a quadrature
  over the start; its sampling error is the bootstrap over the starts (2.5-97.5 % percentiles,
  the larger half-width);
* **diameter spacing**: ``Dc`` lies between the bracketing diameters wherever the bump
  fraction rises monotonically between them, so linear interpolation is off by at most the
  larger distance from ``Dc`` to either;
* **mesh**: a 2x finer lattice mesh (every size halved);
* **tolerance**: DOPRI5's ``rtol`` tightened 10x;
* **contact**: the contact projection's ``contact_tol`` tightened 10x;
* **gravity** and **Brownian motion**, which the grid leaves out, switched on (Brownian:
  translation and rotation, Euler-Maruyama at the grid's speed);
* **inertia and fluid acceleration**, estimated: :mod:`tracker.selection`'s position error
  ``dx`` of a sphere of diameter ``Dc`` over the tracked rows. A sphere's side of the critical
  streamline is set by its radius against the first stream's width, so a lateral error
  ``dx`` acts like a radius change: ``|dDc| <= 2 dx``.

Each measured term is the change of ``Dc`` with a paired bootstrap interval (the same
resampled starts in the base and the variant); it is resolved when the interval excludes 0.
The **dominant** term is the one with the largest bound.

:func:`compute_grid` repeats it at every point of the lattice grid and :func:`grid_section`
states, per point, whether the difference from Davis's correlation exceeds the budget's total
(the sum of the bounds).

Usage: ``python -m paper_figures.dc_budget --out outputs/report [--gap 4 --eps 0.1]
[--grid]``
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from pathlib import Path

import numpy as np

from cases.analysis import critical_diameter, davis_dc, inglis_dc
from flowfem.geometry import UM
from flowfem.lattice import circular_post_cell
from flowfem.provenance import atomic_write_text, git_hash
from paper_figures.budget_terms import (
    TIGHTEN,
    bootstrap_half_width,
    cell_text,
    default_contact_tol,
    dominant,
    paired_bootstrap,
    run_times,
)
from paper_figures.lattice_sorting import POST_UM, U0, _json, lattice_of, sphere_runs

log = logging.getLogger("paper_figures.dc_budget")
LOCKED = slice(1, 3)  # shift periods 2-3, as lattice_sorting's reported Dc
RESOLUTION_UM = 0.01  # the bisection's last bracket
TERMS = ("mesh", "tolerance", "contact", "gravity", "brownian")
HEADS = {
    "mesh": "mesh (2x finer)",
    "tolerance": "rtol / 10",
    "contact": "contact_tol / 10",
    "gravity": "gravity on",
    "brownian": "Brownian on",
}


def fractions(runs) -> np.ndarray:
    """Per start and diameter, the bump fraction over the locked periods (cells, diameters)."""
    f = [np.nanmean(np.asarray(r["period_fraction"])[:, LOCKED], axis=1) for r in runs]
    return np.column_stack(f)


def dc_statistic(runs):
    """``Dc`` of the starts ``idx``: ``stat(idx)`` over the runs' diameters (any order)."""
    d = np.array([r["diameter_um"] for r in runs])
    f = fractions(runs)

    def stat(idx):
        return critical_diameter(d, np.nanmean(f[idx], axis=0))

    return stat


def spacing_bound(diameters, dc) -> float:
    """Larger distance from ``dc`` to the diameters that bracket it (inf: no bracket)."""
    d = np.sort(np.asarray(diameters, float))
    if not np.isfinite(dc) or dc < d[0] or dc > d[-1]:
        return math.inf
    i = min(int(np.searchsorted(d, dc, side="right")) - 1, len(d) - 2)
    return float(max(dc - d[i], d[i + 1] - dc))


def _bracket(runs):
    """The diameters bracketing ``Dc`` of all starts, ``(lo, hi)``; a side is None where every
    diameter lies on the other side of 1/2."""
    d = np.array([r["diameter_um"] for r in runs])
    f = np.nanmean(fractions(runs), axis=0)
    o = np.argsort(d)
    d, f = d[o], f[o]
    for i in range(len(d) - 1):
        if f[i] < 0.5 <= f[i + 1]:
            return d[i], d[i + 1]
    return (None, d[0]) if f[0] >= 0.5 else (d[-1], None)


def locate(field, diameters, *, d_max, resolution=RESOLUTION_UM, max_runs=24, **kw):
    """Runs at ``diameters``, then more until a bracket of ``Dc`` is found (stepping out by
    the diameters' span, doubling; below ``d_max``) and bisected to ``resolution`` (um).
    ``kw``: :func:`paper_figures.lattice_sorting.sphere_runs`'s (``seed``: each new diameter
    gets its own, ``seed * 1000 + run``)."""
    seed = kw.pop("seed", 0)

    def run(d):
        return sphere_runs(field, [round(float(d), 4)], seed=seed * 1000 + len(runs), **kw)

    runs = sphere_runs(field, list(diameters), seed=seed * 1000, **kw)
    step = max(float(np.ptp(diameters)), resolution)
    while len(runs) < max_runs:
        lo, hi = _bracket(runs)
        if lo is None:
            runs += run(max(hi - step, 0.05))
        elif hi is None:
            if lo + step >= d_max:
                break
            runs += run(lo + step)
        elif hi - lo > resolution:
            runs += run(0.5 * (lo + hi))
            continue
        else:
            break
        step *= 2
    return runs


def _setup(term, *, gap, eps, height, elements, seed):
    """The field, its record and the sphere_runs settings of a variant (None: the base)."""
    from tracker import Physics

    if term not in (None,) + TERMS:
        raise ValueError(f"Dc budget term {term!r}: one of {TERMS}")
    el = 2 * elements if term == "mesh" else elements
    field, info = lattice_of(gap, eps, height, elements_across_gap=el)
    kw = {
        "tolerance": {"rtol": 1e-7},
        "contact": {"contact_tol": default_contact_tol() / TIGHTEN},
        "gravity": {"physics": Physics(gravity=True, pressure_gradient=False)},
        "brownian": {"brownian": True, "seed": seed},
    }.get(term, {})
    return field, info, kw


def _left_out(dc_um, gap, height, rows, row_period_m) -> dict:
    """The selection's position error of a sphere of diameter ``dc_um`` over ``rows`` rows,
    and its bound on ``Dc`` (um)."""
    from tracker import CellShape
    from tracker.selection import select_model

    shape = CellShape(a=dc_um / 2 * UM, beta=1.0)
    e = select_model(
        shape,
        speed=3 * U0,  # the cells' flow scale in sphere_runs
        length=gap * UM,
        height=height * UM,
        path_length=rows * row_period_m,
    ).errors
    dx = e["inertia_um"] + e["fluid_acceleration_um"]
    return {"position_um": dx, "dc_um": 2 * dx}


def compute(*, gap=4.0, eps=0.1, height=10.0, count=16, n_diameters=9, periods=6,
            elements=6.7, seed=1, terms=TERMS, n_boot=2000) -> dict:  # fmt: skip
    """The budget of ``Dc`` at one grid point (see the module docstring)."""
    geo = dict(gap=gap, eps=eps, height=height, elements=elements, seed=seed)
    run_kw = dict(count=count, periods=periods, d_max=0.95 * min(gap, height))
    davis = davis_dc(gap, eps)
    out = {"commit": git_hash(), "gap_um": gap, "eps": eps, "height_um": height, "count": count}
    out |= {"periods": periods, "elements": elements, "seed": seed, "n_boot": n_boot}
    out |= {
        "resolution_um": RESOLUTION_UM,
        "dc_davis_um": davis,
        "dc_inglis_um": inglis_dc(gap, eps),
    }
    t0 = time.perf_counter()
    field, info, kw = _setup(None, **geo)
    d0 = np.round(davis * np.linspace(0.55, 1.45, n_diameters), 3)  # as the grid
    runs = locate(field, d0[d0 < run_kw["d_max"]], **run_kw, **kw)
    out["base"] = {"runs": runs, "field": info, "wall_s": time.perf_counter() - t0}
    lo, hi = _bracket(runs)
    log.info("base: bracket [%s, %s] um, %.0f s", lo, hi, out["base"]["wall_s"])
    out["measured"], out["terms"] = list(terms), {}
    start = [d for d in (lo, hi) if d is not None]
    for term in terms:
        t0 = time.perf_counter()
        field, info, kw = _setup(term, **geo)
        runs = locate(field, start, **run_kw, **kw)
        out["terms"][term] = {"runs": runs, "field": info, "wall_s": time.perf_counter() - t0}
        log.info("%s: %.0f s", term, out["terms"][term]["wall_s"])
    rows = periods * int(round(1 / eps))
    cell = circular_post_cell(
        post_diameter=POST_UM * UM, gap=gap * UM, row_shift=eps, height=height * UM
    )
    dc = dc_statistic(out["base"]["runs"])(np.arange(count))
    out["left_out"] = _left_out(dc, gap, height, rows, cell.row_period)
    out["budget"] = budget_of(out)
    return out


def budget_of(data: dict) -> dict:
    """The rows of the budget from the stored runs (see the module docstring)."""
    runs = data["base"]["runs"]
    n, n_boot = data["count"], data.get("n_boot", 2000)
    stat = dc_statistic(runs)
    dc = stat(np.arange(n))
    rows = {
        "statistical": {"bound": bootstrap_half_width(stat, n, n_boot=n_boot)},
        "diameter spacing": {"bound": spacing_bound([r["diameter_um"] for r in runs], dc)},
    }
    for term in data["measured"]:
        vs = dc_statistic(data["terms"][term]["runs"])
        rows[term] = paired_bootstrap(stat, vs, n, n_boot=n_boot) | {"dc_um": vs(np.arange(n))}
    rows["inertia, fluid acceleration (estimated)"] = {"bound": float(data["left_out"]["dc_um"])}
    return {"dc_um": dc, "terms": rows, "dominant": dominant(rows)}


def section(data: dict) -> str:
    """The budget as report text; every number from ``data``."""
    b = budget_of(data)  # from the per-start data, by the rules stated above
    t = b["terms"]
    base = data["base"]
    measured = data["measured"]
    lines = [
        f"## Error budget: sphere critical diameter at G = {data['gap_um']:g} um, "
        f"eps = {data['eps']:g}, H = {data['height_um']:g} um",
        "",
        f"Data: `dc_budget.json` (commit {data['commit']}): {data['count']} spheres per "
        f"diameter over one lateral period, {len(base['runs'])} diameters, Dc from shift "
        "periods 2-3 (as the grid). A measured term is the change of Dc with the 2.5-97.5 % "
        f"percentiles of {data['n_boot']} paired bootstrap resamples of the starts; resolved "
        "when they exclude 0, and otherwise bounded by their larger magnitude. Statistical: "
        "the bootstrap's larger half-width. Diameter spacing: the larger distance from Dc to "
        "the bracketing diameters. Estimated: twice tracker.selection's position error. "
        "Dominant: the largest bound.",
        "",
        "| Dc (um) | Davis (um) | statistical | diameter spacing | "
        + " | ".join(HEADS[k] for k in measured)
        + " | inertia, fluid acceleration (estimated) | dominant |",
        "|---|---|---|---|" + "---|" * len(measured) + "---|---|",
        f"| {b['dc_um']:.3f} | {data['dc_davis_um']:.3f} | +/- {t['statistical']['bound']:.3f} "
        f"| <= {t['diameter spacing']['bound']:.3f} | "
        + " | ".join(cell_text(t[k]) for k in measured)
        + f" | <= {t['inertia, fluid acceleration (estimated)']['bound']:.2g} | {b['dominant']} |",
        "",
        run_times(data),
    ]  # fmt: skip
    return "\n".join(lines) + "\n"


def compute_grid(points=None, **kw) -> dict:
    """:func:`compute` at every point of :mod:`paper_figures.lattice_sorting`'s grid (G x eps
    at H = 10 um and its height point), or at ``points`` ((gap, eps, height) in um)."""
    from paper_figures.lattice_sorting import EPS, GAPS_UM, HEIGHT_POINT, HEIGHT_UM

    if points is None:
        points = [(g, e, HEIGHT_UM) for g in GAPS_UM for e in EPS]
        points.append((HEIGHT_POINT["gap_um"], HEIGHT_POINT["eps"], HEIGHT_POINT["height_um"]))
    t0 = time.perf_counter()
    out = {"commit": git_hash(), "points": []}
    for g, e, h in points:
        out["points"].append(compute(gap=g, eps=e, height=h, **kw))
        log.info("G %g eps %g H %g: %.0f s so far", g, e, h, time.perf_counter() - t0)
    out["wall_s"] = time.perf_counter() - t0
    return out


def total_bound(budget: dict) -> float:
    """The budget's total: the sum of every term's bound (a conservative bound on the total
    error; the terms are not assumed independent)."""
    return float(sum(r["bound"] for r in budget["terms"].values()))


def grid_section(data: dict) -> str:
    """The grid's budgets as report text; every number and verdict from ``data``."""
    lines = [
        "## Error budget: sphere critical diameters against Davis",
        "",
        f"Data: `dc_budget_grid.json` (commit {data['commit']}): at each grid point the budget "
        "of the section above (bisected Dc, statistical, diameter spacing, mesh, tolerance, "
        "contact, gravity, Brownian, estimated inertia). Total: the sum of the bounds. Rule: "
        "the difference from Davis is **not numerical** when |Dc - Davis| exceeds the total.",
        "",
        "| G (um) | eps | H (um) | Dc (um) | Davis (um) | Dc / Davis | Inglis (um) | "
        "Dc / Inglis | total budget (um) | dominant | Dc - Davis |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    n_real = 0
    for p in data["points"]:
        b = budget_of(p)
        tot, diff = total_bound(b), b["dc_um"] - p["dc_davis_um"]
        real = bool(np.isfinite(tot) and abs(diff) > tot)
        n_real += real
        lines.append(
            f"| {p['gap_um']:g} | {p['eps']:g} | {p['height_um']:g} | {b['dc_um']:.3f} | "
            f"{p['dc_davis_um']:.3f} | {b['dc_um'] / p['dc_davis_um']:.3f} | "
            f"{p['dc_inglis_um']:.3f} | {b['dc_um'] / p['dc_inglis_um']:.3f} | {tot:.3f} | "
            f"{b['dominant']} | {diff:+.3f}: {'not numerical' if real else 'within the budget'} |"
        )
    lines += [
        "",
        f"The difference from Davis exceeds the total budget at {n_real} of "
        f"{len(data['points'])} points.",
    ]
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("outputs/report"))
    ap.add_argument("--gap", type=float, default=4.0, help="um")
    ap.add_argument("--eps", type=float, default=0.1)
    ap.add_argument("--height", type=float, default=10.0, help="um")
    ap.add_argument("--count", type=int, default=16)
    ap.add_argument("--diameters", type=int, default=9)
    ap.add_argument("--terms", nargs="+", default=list(TERMS), choices=TERMS)
    ap.add_argument("--grid", action="store_true", help="every point of lattice_sorting's grid")
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s", datefmt="%H:%M:%S")
    logging.getLogger("skfem").setLevel(logging.WARNING)
    if a.grid:
        data = compute_grid(count=a.count, n_diameters=a.diameters, terms=a.terms)
        atomic_write_text(a.out / "dc_budget_grid.json", _json(data))
        atomic_write_text(a.out / "dc_budget_grid.md", grid_section(data))
        print(grid_section(data))
        return
    data = compute(
        gap=a.gap, eps=a.eps, height=a.height, count=a.count, n_diameters=a.diameters,
        terms=a.terms,
    )  # fmt: skip
    atomic_write_text(a.out / "dc_budget.json", _json(data))
    atomic_write_text(a.out / "dc_budget.md", section(data))
    print(section(data))


if __name__ == "__main__":
    main()
