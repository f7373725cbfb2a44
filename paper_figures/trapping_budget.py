"""Error budget of the trapping answer: the U-sieve's held fraction, time to trap and the
aperture's share of the flow.

The headline numbers of :mod:`paper_figures.trapping` are, for cells started on capture
streamlines (:func:`cases.sieve.capture_seeds`), the fraction held at the aperture and the
mean time to trap, deterministic and with Brownian motion, and the aperture's share of the
device's flow rate. Their budget, measured in the run on the same cells, starts and seeds
(rows as :mod:`paper_figures.budget_terms` defines them):

* **statistical**: the Wilson 95 % interval of the held fraction, the t interval of the mean
  time to trap (its larger half-width);
* **mesh**: the same cells on the 2x finer mesh (``[mesh].refine = 2``); the Brownian step is
  the smaller of the base's and the finer field's :func:`paper_figures.sorting.brownian_dt`;
* **tolerance**: ``rtol / 10`` (deterministic, adaptive) and ``dt / 10`` (Brownian,
  Euler-Maruyama);
* **contact**: the contact projection's ``contact_tol`` tightened 10x;
* **gravity**, where the case leaves it out: buoyant gravity on;
* the flux share's **quadrature** (the plane integral at twice the points in each direction)
  and its **mesh** term (the finer field); it is deterministic, so each row is the change
  itself;
* **left-out terms** the run does not measure: :mod:`tracker.selection`'s position error of
  inertia and, where it is off, the fluid-acceleration term over the capture time. A position
  is not a fraction: the estimate is stated beside the held rule's gap, not ranked.

The time to trap is compared on the cells held in both runs. A change of the held fraction
has the joint interval of the shares of cells gained and lost
(:func:`paper_figures.budget_terms.outcome_change`), so a variant that changes no outcome
among 12 cells is bounded by 30 %, not by 0: the fraction's budget is mostly its sample size,
which is what a reader should know. The **dominant** term is the one with the largest bound;
a term that changed no outcome is not ranked.

Usage: ``python -m paper_figures.trapping_budget --out outputs/report [--count 12]``
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import numpy as np

from cases import load_case
from cases.analysis import mean_interval
from cases.sieve import aperture_flux_fraction, capture_seeds
from flowfem.geometry import UM
from flowfem.provenance import atomic_write_text, git_hash
from paper_figures.budget_terms import (
    TIGHTEN,
    cell_text,
    default_contact_tol,
    dominant,
    outcome_change,
    paired_mean_change,
    row,
    run_times,
    wilson_half_width,
)
from paper_figures.lattice_sorting import _json
from paper_figures.sorting import brownian_dt
from paper_figures.trapping import brownian_hold, brownian_kwargs, each_alone

log = logging.getLogger("paper_figures.trapping_budget")
MODES = ("deterministic", "brownian")
FLUX_POINTS = 40  # cases.sieve.aperture_flux_fraction's default
HEADS = {
    "mesh": "mesh (2x finer)",
    "tolerance": "rtol / 10, dt / 10",
    "contact": "contact_tol / 10",
    "gravity": "gravity on",
    "quadrature": "quadrature (2x points)",
}


def _variant(name: str) -> tuple[dict, dict, float]:
    """``(case overrides, run overrides of both modes, step factor)``: the tolerance term
    divides the case's ``rtol`` and the Brownian step by ``TIGHTEN``."""
    if name == "mesh":
        return {"mesh": {"refine": 2.0}}, {}, 1.0
    if name == "tolerance":
        return {}, {}, 1.0 / TIGHTEN
    if name == "contact":
        return {}, {"contact_tol": default_contact_tol() / TIGHTEN}, 1.0
    if name == "gravity":
        return {"physics": {"gravity": True}}, {}, 1.0
    raise ValueError(f"trapping budget term {name!r}: one of mesh, tolerance, contact, gravity")


def per_cell(res) -> dict:
    """Each cell's outcome: held (deposited), its end time and status, the run's cost."""
    held = res.status_names == np.array("deposited")
    return {
        "held": held.tolist(),
        "t_held_s": np.where(held, res.t_final, np.nan).tolist(),
        "status": [str(s) for s in res.status_names],
        "steps": int(res.stats["accepted"]),
        "wall_s": float(res.stats["wall_time"]),
    }


def _capture(case, cf, x, p, shape, T, seed, run_kw, factor, base_dt):
    """The capture cells, deterministic and Brownian, on the case's field; ``run_kw`` over
    both modes, ``factor`` times the case's ``rtol`` and the Brownian step."""
    lay, fld = cf.layout, cf.field
    kw = case.track_kwargs(lay) | run_kw
    det = kw | {"rtol": kw["rtol"] * factor}
    out = {"deterministic": per_cell(each_alone(fld, x, p, shape, T, **det))}
    dt = brownian_dt(fld, shape)
    if base_dt is not None:  # a finer field's larger peak speed may lower the cap
        dt = min(base_dt, dt)
    dt *= factor
    kb, _ = brownian_kwargs(case, lay, fld, shape, kw, dt=dt)
    kb["max_steps"] = max(kw["max_steps"], int(1.1 * T / dt))  # dt / 10: 10x the steps
    out["brownian"] = per_cell(each_alone(fld, x, p, shape, T, seed=seed, **kb))
    out["brownian"]["dt_s"] = dt
    return out


def _left_out(case, shape, T) -> dict:
    """The selection's position error (um) of the terms the case leaves out, over ``T``."""
    from cases.model_check import scene
    from tracker.selection import select_model

    e = select_model(shape, **(scene(case) | {"transit_time": T})).errors
    out = {"inertia_um": e["inertia_um"]}
    if not case.physics().pressure_gradient:
        out["fluid_acceleration_um"] = e["fluid_acceleration_um"]
    return out


def compute(*, count=12, seed=2, t_end=12.0, preset=None) -> dict:
    """The trapping budget (see the module docstring)."""
    case = load_case("sieve_trap", preset)
    cf = case.field()
    shape = case.shapes()[0][1]
    x = capture_seeds(cf.field, cf.layout, count, np.random.default_rng(seed))
    p = np.tile([0.0, -1.0, 0.0], (len(x), 1))
    dep, rule = brownian_hold(case, cf.layout, shape)
    out = {"commit": git_hash(), "case": "sieve_trap", "preset": preset, "count": count}
    out |= {"seed": seed, "t_end_s": t_end, "held_rule": rule, "terms": {}}
    out["held_gap_um"] = dep.contact_gap / UM
    out["field"] = {k: cf.info.get(k) for k in ("dofs", "solve_s")}
    t0 = time.perf_counter()
    out["base"] = _capture(case, cf, x, p, shape, t_end, seed, {}, 1.0, None)
    out["base"]["wall_s"] = time.perf_counter() - t0
    base_dt = out["base"]["brownian"]["dt_s"]
    flux = {"base": aperture_flux_fraction(cf.field, cf.layout, FLUX_POINTS)}
    flux["quadrature"] = aperture_flux_fraction(cf.field, cf.layout, 2 * FLUX_POINTS)
    log.info("base: %.0f s", out["base"]["wall_s"])
    out["measured"] = ["mesh", "tolerance", "contact"] + (
        [] if case.physics().gravity else ["gravity"]
    )
    for term in out["measured"]:
        over, run_kw, factor = _variant(term)
        t0 = time.perf_counter()
        vcase = load_case("sieve_trap", preset, over) if over else case
        vcf = vcase.field() if over else cf
        if term == "mesh":
            flux["mesh"] = aperture_flux_fraction(vcf.field, vcf.layout, FLUX_POINTS)
        out["terms"][term] = {"overrides": over, "run": run_kw, "step_factor": factor}
        out["terms"][term] |= _capture(
            vcase, vcf, x, p, shape, t_end, seed, run_kw, factor, base_dt
        )
        out["terms"][term]["field"] = {k: vcf.info.get(k) for k in ("dofs", "solve_s")}
        out["terms"][term]["wall_s"] = time.perf_counter() - t0
        log.info("%s: %.0f s", term, out["terms"][term]["wall_s"])
    out["flux_fraction"] = flux
    out["left_out"] = _left_out(case, shape, t_end)
    out["budget"] = budget_of(out)
    return out


def _held_rows(data, mode) -> dict:
    """The budget of one mode's held fraction and time to trap."""
    base = data["base"][mode]
    held = np.asarray(base["held"], bool)
    k, n = int(held.sum()), len(held)
    frac = {"statistical": {"bound": wilson_half_width(k, n)}}
    m, tlo, thi, nt = mean_interval(base["t_held_s"])
    tt = {"statistical": {"bound": float(max(thi - m, m - tlo)) if nt > 1 else np.inf}}
    for term in data["measured"]:
        v = data["terms"][term][mode]
        frac[term] = outcome_change(v["held"], held)
        tt[term] = paired_mean_change(v["t_held_s"], base["t_held_s"])
    return {
        "held_fraction": {
            "value": k / n,
            "k": k,
            "n": n,
            "terms": frac,
            "dominant": dominant(frac),
        },
        "time_to_trap_s": {"value": m, "n": nt, "terms": tt, "dominant": dominant(tt)},
    }


def budget_of(data: dict) -> dict:
    """Every headline's budget rows from the per-cell data (see the module docstring)."""
    out = {mode: _held_rows(data, mode) for mode in MODES}
    f = data["flux_fraction"]
    rows = {t: row(f[t] - f["base"], f[t] - f["base"], f[t] - f["base"]) for t in f if t != "base"}
    out["flux_fraction"] = {"value": f["base"], "terms": rows, "dominant": dominant(rows)}
    return out


def _num(v, digits=3):
    return "n/a" if not np.isfinite(v) else f"{v:.{digits}g}"


def section(data: dict) -> str:
    """The budget as report text; every number from ``data``."""
    terms = data["measured"]
    lines = [
        "## Error budget: trapping in the U-sieve",
        "",
        f"Data: `trapping_budget.json` (commit {data['commit']}): {data['count']} cells on "
        f"capture streamlines, tracked {data['t_end_s']:g} s each on its own, the same starts "
        f"and seeds in every variant; Brownian cells are held {data['held_rule']}. A held "
        "fraction's term is the change in held cells with the joint 95 % interval of the "
        "shares gained and lost (each share's Wilson interval at 97.5 %); a time to trap's "
        "term is the mean change over the cells held in both runs with its paired 95 % t "
        "interval; resolved when the interval excludes 0. Statistical: the 95 % interval's "
        "larger half-width. Dominant: the largest bound (unbounded: fewer than 2 cells held in "
        "both runs); a term that changed no cell's outcome is not ranked (its bound is the "
        "sample's resolution).",
        "",
        "| headline | value | statistical | "
        + " | ".join(HEADS[t] for t in terms)
        + " | dominant |",
        "|---|---|---|" + "---|" * len(terms) + "---|",
    ]
    b = budget_of(data)  # from the per-cell data, by the rules stated above
    for mode in MODES:
        h, t = b[mode]["held_fraction"], b[mode]["time_to_trap_s"]
        cells = [f"+/- {h['terms']['statistical']['bound']:.2f}"]
        cells += [cell_text(h["terms"][k], 2) for k in terms]
        lines.append(
            f"| held fraction, {mode} | {h['k']} of {h['n']} | " + " | ".join(cells)
            + f" | {h['dominant']} |"
        )  # fmt: skip
        cells = [f"+/- {_num(t['terms']['statistical']['bound'], 2)}"]
        cells += [
            cell_text(t["terms"][k], 2) if np.isfinite(t["terms"][k]["bound"])
            else f"n/a ({t['terms'][k].get('n', 0)} held in both)"
            for k in terms
        ]  # fmt: skip
        top = t["dominant"]
        if top in t["terms"] and not np.isfinite(t["terms"][top]["bound"]):
            top += " (unbounded)"
        lines.append(
            f"| time to trap (s), {mode} | {_num(t['value'])} (n = {t['n']}) | "
            + " | ".join(cells) + f" | {top} |"
        )  # fmt: skip
    f = b["flux_fraction"]
    lines += [
        "",
        f"Aperture's share of the flow: {f['value']:.4g} (plane integral, {FLUX_POINTS} x "
        f"{4 * FLUX_POINTS} points): "
        + "; ".join(
            f"{HEADS[k]} {r['diff']:+.2g} ({100 * r['diff'] / f['value']:+.2g} %)"
            for k, r in f["terms"].items()
        )
        + f"; dominant: {f['dominant']}.",
    ]
    lo = data["left_out"]
    gap = data.get("held_gap_um")
    lines += [
        "",
        "Left out and estimated (tracker.selection, position error over "
        f"{data['t_end_s']:g} s): "
        + ", ".join(f"{k.removesuffix('_um').replace('_', ' ')} {v:.2g} um" for k, v in lo.items())
        + (f", against the held rule's gap of {gap:.2g} um." if gap else "."),
        "",
        run_times(data),
    ]  # fmt: skip
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("outputs/report"))
    ap.add_argument("--count", type=int, default=12)
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--t-end", type=float, default=12.0, help="seconds per cell")
    ap.add_argument("--preset", default=None)
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s", datefmt="%H:%M:%S")
    logging.getLogger("skfem").setLevel(logging.WARNING)
    a.out.mkdir(parents=True, exist_ok=True)
    data = compute(count=a.count, seed=a.seed, t_end=a.t_end, preset=a.preset)
    atomic_write_text(a.out / "trapping_budget.json", _json(data))
    atomic_write_text(a.out / "trapping_budget.md", section(data))
    print(section(data))


if __name__ == "__main__":
    main()
