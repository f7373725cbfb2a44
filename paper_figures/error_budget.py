"""Error budget of the sorting answer: how far to trust a lattice design's displacement per row.

The headline numbers of a DLD design are each shape's mean lateral displacement per row and
its fraction of bumping cells (:func:`paper_figures.lattice_sorting.group_summary`). Their
budget, measured in the run itself on the same cells and seeds:

* **statistical**: the 95 % t interval of the mean over the cells (half-width), and the
  Wilson interval of the bumping fraction;
* **mesh**: the same run on a 2x finer mesh (``[mesh].refine = 2``: every size halved; the fixed
  step is lowered to the finer field's wall-rule cap where that is below the case's,
  recorded as ``dt_s``);
* **tolerance**: the step tightened 10x (``dt / 10`` for the fixed-step Euler-Maruyama runs,
  ``rtol / 10`` for adaptive ones);
* **contact**: the contact projection's tolerance ``contact_tol`` tightened 10x;
* **gravity**, where the case leaves it out: the same run with buoyant gravity on (measured:
  the selection's settling-lag bound, ``v_s (4 U / H) T^2 / 2``, takes the wall shear of the
  height profile for the whole transit and is far looser than what a cell at mid-height
  sees);
* **left-out terms** the run does not measure: what :mod:`tracker.selection` estimates for
  inertia (the inertial model's outcomes are :mod:`paper_figures.model_outcomes`) and the
  fluid-acceleration term where it is off, a position error ``dx`` that shifts the
  displacement per row by at most ``dx / rows``, with ``rows`` the rows it is averaged over.

Each measured term is the mean change per cell (variant minus base, the same start and
seed) with its paired 95 % t interval: the Brownian paths part between the variants (rods
among posts are chaotic), so a change is **resolved** only when its interval excludes 0, and
otherwise bounded by the interval's larger magnitude. The
**dominant** term is the one with the largest bound (the statistical half-width included).

Usage: ``python -m paper_figures.error_budget --out outputs/report [--case lattice_circular]
[--count 32] [--rows 40] [--quick]``
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import numpy as np

from cases.analysis import wilson_interval
from flowfem.geometry import UM
from flowfem.provenance import git_hash
from paper_figures.budget_terms import (
    TIGHTEN,
    cell_text,
    default_contact_tol,
    dominant,
    outcome_change,
    paired_mean_change,
    run_times,
    wilson_half_width,
)
from paper_figures.lattice_sorting import _json

log = logging.getLogger("paper_figures.error_budget")
TERMS = ("mesh", "tolerance", "contact")
HEADS = {
    "mesh": "mesh (2x finer)",
    "tolerance": "step / 10",
    "contact": "contact_tol / 10",
    "gravity": "gravity on",
}


def _variant(name: str, case) -> tuple[dict, dict]:
    """``(case overrides, run overrides)`` of a budget variant."""
    track = case.spec["track"]
    if name == "mesh":
        return {"mesh": {"refine": 2.0}}, {}
    if name == "tolerance":
        if track.get("dt_s") is not None and track.get("integrator") in (None, "euler_maruyama"):
            return {}, {"dt": track["dt_s"] / 10}
        return {}, {"rtol": track.get("rtol", 1e-6) / 10}
    if name == "contact":
        return {}, {"contact_tol": default_contact_tol() / TIGHTEN}
    if name == "gravity":
        return {"physics": {"gravity": True}}, {}
    raise ValueError(f"budget term {name!r}: one of {TERMS + ('gravity',)}")


def terms_of(case) -> tuple[str, ...]:
    """The measured terms: ``TERMS``, and gravity where the case leaves it out."""
    return TERMS + (() if case.physics().gravity else ("gravity",))


def _run(name, preset, overrides, run_kw, count):
    """One ensemble of the case: per group its summary and per-cell displacement per row."""
    from cases import load_case

    from .lattice_sorting import group_summary
    from .sorting import brownian_dt

    case = load_case(name, preset, overrides)
    t0 = time.perf_counter()
    cf = case.field()
    run_kw = dict(run_kw)
    dt = run_kw.get("dt", case.spec["track"].get("dt_s"))
    if dt is not None and "mesh" in overrides:  # a finer field's peak speed moves the cap
        cap = min(brownian_dt(cf.field, sh) / 0.9 for _, sh in case.shapes())
        if dt > 0.999 * cap:
            run_kw["dt"] = 0.999 * cap
    runs = case.run(count=count, progress=False, **run_kw)
    bump = cf.layout.spec.bump / UM
    out = {"field": {k: cf.info.get(k) for k in ("dofs", "solve_s")}, "dt_s": run_kw.get("dt", dt)}
    for g, r in runs.items():
        s = group_summary(r.result, cf.layout)
        s["disp_um"] = (np.asarray(s["bump_fraction"], float) * bump).tolist()
        out[g] = s
    out["wall_s"] = time.perf_counter() - t0
    return out


def _left_out(case, rows: int) -> dict:
    """The selection's position error of the terms the case leaves out, and its bound on the
    displacement per row."""
    from cases.model_check import scene
    from tracker.selection import select_model

    phys = case.physics()
    out = {}
    for label, shape in case.shapes():
        e = select_model(shape, **scene(case)).errors
        dx = e["inertia_um"]
        if not phys.pressure_gradient:
            dx += e["fluid_acceleration_um"]
        out[label] = {"position_um": dx, "disp_per_row_um": dx / rows}
    return out


def compute(case_name="lattice_circular", *, count=32, rows=40, seed=4, preset=None) -> dict:
    """The budget of every shape of one lattice design (see the module docstring)."""
    from cases import load_case

    base_over = {"layout": {"rows": rows}, "seeding": {"seed": seed}}
    case = load_case(case_name, preset, base_over)
    first = int(round(1 / case.layout().spec.row_shift))
    out = {"commit": git_hash(), "case": case_name, "preset": preset, "count": count}
    out |= {"rows": rows, "seed": seed, "first_row": first, "terms": {}}
    out["base"] = _run(case_name, preset, base_over, {}, count)
    log.info("base: %.0f s", out["base"]["wall_s"])
    out["measured"] = list(terms_of(case))
    for term in out["measured"]:
        over, kw = _variant(term, case)
        merged = {k: base_over.get(k, {}) | over.get(k, {}) for k in base_over.keys() | over}
        out["terms"][term] = {"overrides": over, "run": {k: v for k, v in kw.items()}}
        out["terms"][term] |= _run(case_name, preset, merged, kw, count)
        log.info("%s: %.0f s", term, out["terms"][term]["wall_s"])
    out["left_out"] = _left_out(case, rows - first)
    out["budget"] = {g: budget_of(out, g) for g in out["left_out"]}
    return out


def budget_of(data: dict, group: str) -> dict:
    """The budget rows of one shape: each term's change and bound (um per row)."""
    base = data["base"][group]
    m = base["disp_per_row_um"]
    rows = {"statistical": {"bound": float(max(m["hi"] - m["mean"], m["mean"] - m["lo"]))}}
    for term in data["measured"]:
        v = data["terms"][term][group]
        rows[term] = paired_mean_change(v["disp_um"], base["disp_um"])
    rows["left_out"] = {"bound": float(data["left_out"][group]["disp_per_row_um"])}
    k, n = base["modes"]["bumping"], base["n"]
    return {
        "mean_um": m["mean"],
        "terms": rows,
        "dominant": dominant(rows),
        "bumping": {"k": k, "n": n, "ci95": list(wilson_interval(k, n))}
        | bumping_rows(data, group),
    }


def bumping_rows(data: dict, group: str) -> dict:
    """The budget of one shape's bumping fraction (cells whose bump fraction exceeds
    :data:`paper_figures.lattice_sorting.MODES`'s bumping threshold): the Wilson half-width and
    each term's :func:`paper_figures.budget_terms.outcome_change` over the cells finished in
    both runs. ``{}`` where the data hold no per-cell bump fractions."""
    from paper_figures.lattice_sorting import MODES

    def bumping(v):
        f = np.asarray(v["bump_fraction"], float)
        return f > MODES["bumping"][0], np.isfinite(f)

    base = data["base"][group]
    if "bump_fraction" not in base:
        return {}
    b0, ok0 = bumping(base)
    k, n = int(b0[ok0].sum()), int(ok0.sum())
    rows = {"statistical": {"bound": wilson_half_width(k, n)}}
    for term in data["measured"]:
        b1, ok1 = bumping(data["terms"][term][group])
        ok = ok0 & ok1
        rows[term] = outcome_change(b1[ok], b0[ok])
    return {"terms": rows, "dominant": dominant(rows)}


def section(data: dict) -> str:
    """The budget as report text; every number from ``data`` (the budget derived from its
    per-cell data by :func:`budget_of`)."""
    budget = {g: budget_of(data, g) for g in data["left_out"]}
    lines = [
        f"## Error budget: displacement per row in `{data['case']}`",
        "",
        f"Data: `error_budget.json` (commit {data['commit']}): {data['count']} Brownian cells "
        f"per shape over {data['rows']} rows (rows from {data['first_row']} counted), the same "
        "seeds in every variant. A measured term is the mean change per cell, variant minus "
        "base, with its paired 95 % t interval; it is resolved when the interval excludes 0 and "
        "otherwise bounded by the interval's larger magnitude. Statistical: the 95 % t "
        "half-width. Estimated: tracker.selection's position error over the rows counted. "
        "Dominant: the largest bound.",
        "",
        "| shape | displacement per row (um) | statistical | "
        + " | ".join(HEADS[t] for t in data["measured"])
        + " | inertia, fluid acceleration (estimated) | dominant |",
        "|---|---|---|" + "---|" * len(data["measured"]) + "---|---|",
    ]
    for g, b in budget.items():
        t = b["terms"]
        cells = [f"+/- {t['statistical']['bound']:.3f}"]
        cells += [cell_text(t[term]) for term in data["measured"]]
        cells.append(f"<= {t['left_out']['bound']:.2g}")
        lines.append(f"| {g} | {b['mean_um']:.3f} | " + " | ".join(cells) + f" | {b['dominant']} |")
    lines += _bumping_table(data, budget)
    lines += ["", run_times(data)]
    return "\n".join(lines) + "\n"


def _bumping_table(data: dict, budget: dict) -> list[str]:
    """The bumping fractions' budget as table lines (none where the data lack them)."""
    have = {g: b["bumping"] for g, b in budget.items() if "terms" in b["bumping"]}
    if not have:
        return []
    lines = [
        "",
        "Bumping fraction (cells with a bump fraction above the bumping threshold): a term is "
        "the change in bumping cells with the joint 95 % interval of the shares gained and "
        "lost (each share's Wilson interval at 97.5 %); statistical: the Wilson interval's "
        "larger half-width; a term that changed no cell's mode is not ranked (its bound is the "
        "sample's resolution), nor are the estimated terms (positions).",
        "",
        "| shape | bumping cells | statistical | "
        + " | ".join(HEADS[t] for t in data["measured"]) + " | dominant |",
        "|---|---|---|" + "---|" * len(data["measured"]) + "---|",
    ]  # fmt: skip
    for g, b in have.items():
        t = b["terms"]
        cells = [f"+/- {t['statistical']['bound']:.2f}"]
        cells += [cell_text(t[term], 2) for term in data["measured"]]
        lines.append(
            f"| {g} | {b['k']} of {b['n']} | " + " | ".join(cells) + f" | {b['dominant']} |"
        )
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("outputs/report"))
    ap.add_argument("--case", default="lattice_circular")
    ap.add_argument("--count", type=int, default=32)
    ap.add_argument("--rows", type=int, default=40)
    ap.add_argument("--seed", type=int, default=4)
    ap.add_argument("--preset", default=None)
    ap.add_argument("--quick", action="store_true", help="8 cells per shape, 20 rows")
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if a.quick:
        a.count, a.rows = 8, 20
    a.out.mkdir(parents=True, exist_ok=True)
    data = compute(a.case, count=a.count, rows=a.rows, seed=a.seed, preset=a.preset)
    (a.out / "error_budget.json").write_text(_json(data))
    (a.out / "error_budget.md").write_text(section(data))
    print(section(data))


if __name__ == "__main__":
    main()
