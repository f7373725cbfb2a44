"""Inertial against overdamped model after contacts: outcome statistics of Brownian ensembles.

Between contacts the two models differ by the inertial lag that :mod:`tracker.selection`
bounds. At a contact the paths can part for good (one cell slides past a post, the other
bumps), so path differences say nothing there; what a design answer depends on is the
outcome statistics. This study runs the same Brownian ensembles with both models and
compares them with intervals:

* **Lattice** (``lattice_circular``, Fig. 4 A as an infinite lattice): ``count`` cells per
  shape (beta = 1, 2, 4) over ``rows`` rows; per cell the lateral displacement per row after
  the lock-in period (:func:`paper_figures.lattice_sorting.group_summary`). Compared: the
  mean displacement per row (Welch's 95 % interval of the difference) and the fraction of
  bumping cells (Newcombe's 95 % interval of the difference of two proportions).
* **Sieve** (``sieve_trap`` reduced to the tests' 25 um chamber, :data:`REDUCED_SIEVE`):
  ``count`` cells started 5 um upstream of the aperture on streamlines that end in it
  (:func:`sieve_starts`), Brownian, each meeting the empty sieve alone, with the held rule of
  :mod:`paper_figures.trapping`; compared: the fraction held and the fraction at the slit at
  the end (:func:`at_slit`; Newcombe). (Started at the
  inlet, as :func:`cases.sieve.capture_seeds` does, Brownian cells mostly miss: diffusion
  over the transit moves them off a capture tube narrower than the slit.)

Both models take the same Brownian step ``dt``: Euler-Maruyama for the overdamped model, and
RODAS4 with ``dt`` as its largest step for the inertial one (an explicit step there would be
unstable above ``2 tau_min`` ~ 5e-8 s; the Brownian kicks are the same position and rotation
increments, eq. 8-9). The physics switches are the case's, in both models.

Rule (stated in the generated text): the models **agree** on an outcome when the 95 %
interval of the difference contains 0; the interval's larger bound is then how far apart
they can be, at this sample size.

Usage: ``python -m paper_figures.model_outcomes --out outputs/report [--count 32]
[--rows 30] [--quick]``
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from pathlib import Path

import numpy as np
from scipy import stats

from cases.analysis import Z95, wilson_interval
from flowfem.geometry import UM
from flowfem.provenance import git_hash
from paper_figures.lattice_sorting import _json

log = logging.getLogger("paper_figures.model_outcomes")
INERTIAL_TRACK = {"model": "inertial", "integrator": "rodas4"}


def welch_difference(a, b, level: float = 0.95) -> dict:
    """Mean of ``a`` minus mean of ``b`` with Welch's t interval (NaNs dropped)."""
    a, b = (np.asarray(v, float) for v in (a, b))
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if len(a) < 2 or len(b) < 2:
        return {"diff": math.nan, "lo": math.nan, "hi": math.nan, "n": [len(a), len(b)]}
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    d = float(a.mean() - b.mean())
    se = math.sqrt(va + vb)
    if se == 0.0:
        return {"diff": d, "lo": d, "hi": d, "n": [len(a), len(b)]}
    dof = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    h = float(stats.t.ppf(0.5 + level / 2, dof)) * se
    return {"diff": d, "lo": d - h, "hi": d + h, "n": [len(a), len(b)]}


def newcombe_difference(k1: int, n1: int, k2: int, n2: int) -> dict:
    """``k1/n1 - k2/n2`` with Newcombe's hybrid score 95 % interval (method 10), built from
    the two Wilson intervals: exact enough at 0 or n successes, where Wald's fails."""
    if n1 <= 0 or n2 <= 0:
        raise ValueError(f"n1 = {n1}, n2 = {n2}: must be > 0")
    p1, p2 = k1 / n1, k2 / n2
    l1, u1 = wilson_interval(k1, n1, Z95)
    l2, u2 = wilson_interval(k2, n2, Z95)
    d = p1 - p2
    lo = d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2)
    hi = d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2)
    return {"diff": d, "lo": lo, "hi": hi, "k": [k1, k2], "n": [n1, n2]}


def agree(diff: dict) -> bool:
    """The rule: the 95 % interval of the difference contains 0."""
    return bool(diff["lo"] <= 0.0 <= diff["hi"])


def lattice(count: int, rows: int, seed: int, preset=None) -> dict:
    """Both models on ``lattice_circular`` over ``rows`` rows, ``count`` cells per shape."""
    from cases import load_case

    from .lattice_sorting import group_summary

    out = {}
    for model, track in (("overdamped", {}), ("inertial", INERTIAL_TRACK)):
        case = load_case(
            "lattice_circular",
            preset,
            {"layout": {"rows": rows}, "seeding": {"seed": seed}, "track": track},
        )
        cf = case.field()
        t0 = time.perf_counter()
        runs = case.run(count=count, progress=False)
        out[model] = {g: group_summary(r.result, cf.layout) for g, r in runs.items()}
        out[model]["run_s"] = time.perf_counter() - t0
        out["track"] = {k: v for k, v in case.spec["track"].items() if k != "model"}
        out["bump_um"] = float(cf.layout.spec.bump / UM)
        log.info("lattice %s: %.0f s", model, out[model]["run_s"])
    groups = [g for g in out["overdamped"] if g != "run_s"]
    out["compare"] = {}
    for g in groups:
        od, inn = out["overdamped"][g], out["inertial"][g]
        fo, fi = np.asarray(od["bump_fraction"], float), np.asarray(inn["bump_fraction"], float)
        out["compare"][g] = {
            "disp_per_row_um": welch_difference(fi * out["bump_um"], fo * out["bump_um"]),
            "bumping": newcombe_difference(
                inn["modes"]["bumping"], _finished(inn), od["modes"]["bumping"], _finished(od)
            ),
        }
    return out


def _finished(summary) -> int:
    return int(sum(v for k, v in summary["modes"].items() if k != "unfinished"))


REDUCED_SIEVE = {  # a 25 um chamber, 8 um high: also the tests' reduced sieve
    "layout": {
        "chamber_radius_um": 25.0,
        "height_um": 8.0,
        "channel_width_um": 10.0,
        "channel_length_um": 15.0,
        "sieve_width_um": 12.0,
        "sieve_depth_um": 7.0,
        "wall_thickness_um": 2.0,
        # the full sieve's mesh zones (sized for its 80 um chamber) left out: this mesh is
        # the one its stored outcomes and the tests' reference values were computed on
        "mouth_size_um": None,
        "stream_size_um": None,
    },
    "mesh": {"h_max_um": 3.0},
    "flow": {"flow_rate_ul_min": 0.02, "solver_rtol": 1e-8},
}


def sieve_starts(fld, lay, count, rng, above_um):
    """``count`` points ``above_um`` upstream of the aperture's mouth on streamlines that end
    in it (traced back from random points of the mouth, as
    :func:`cases.sieve.capture_seeds` does to the inlet): from there a Brownian cell's
    capture is neither certain nor hopeless."""
    from cases.sieve import aperture, back_trace

    ap = aperture(lay)
    m = 4 * count
    start = np.column_stack([
        ap["x"] + rng.uniform(-0.4, 0.4, m) * ap["width"],
        np.full(m, ap["y_mouth"] + 0.3 * UM),
        rng.uniform(0.5 * UM, lay.height - 0.5 * UM, m),
    ])  # fmt: skip
    end = back_trace(fld, start, ap["y_mouth"] + above_um * UM)
    end = end[np.all(np.isfinite(end), axis=1)]
    if len(end) < count:
        raise ValueError(f"count = {count}: only {len(end)} streamlines traced back")
    return end[:count]


def sieve(count, seed, preset=None, t_end=1.0, above_um=5.0, overrides=REDUCED_SIEVE) -> dict:
    """Both models from the same starts on capture streamlines ``above_um`` upstream of the
    aperture, Brownian, each cell meeting the empty sieve alone, the held rule of
    :mod:`paper_figures.trapping`; the fraction held."""
    from cases import concat_results, load_case
    from tracker import Cells, simulate

    from .sorting import brownian_dt
    from .trapping import brownian_hold, held_summary

    case = load_case("sieve_trap", preset, overrides)
    cf = case.field()
    fld, lay = cf.field, cf.layout
    shape = case.shapes()[0][1]
    x = sieve_starts(fld, lay, count, np.random.default_rng(seed), above_um)
    p = np.tile([0.0, -1.0, 0.0], (len(x), 1))
    dt = brownian_dt(fld, shape)
    dep, rule = brownian_hold(case, lay, shape)
    kw = case.track_kwargs(lay) | dict(brownian=True, dt=dt, save_every=2e-3, deposition=dep)
    out = {"dt_s": dt, "t_end_s": t_end, "held_rule": rule}
    out |= {"start_above_um": above_um, "layout": case.spec["layout"]}
    for model, extra in (
        ("overdamped", {"integrator": "euler_maruyama"}),
        ("inertial", INERTIAL_TRACK),
    ):  # noqa: E501
        t0 = time.perf_counter()
        parts = [
            simulate(fld, Cells(x[i : i + 1], p[i : i + 1], shape), t_end, seed=[seed, i],
                     **(kw | extra))
            for i in range(len(x))
        ]  # fmt: skip
        res = concat_results(parts)
        out[model] = held_summary(res, t_end)
        out[model]["at_slit"] = at_slit(res, lay, shape)
        out[model]["run_s"] = time.perf_counter() - t0
        log.info("sieve %s: %d / %d held, %.0f s", model, out[model]["trapped"], count,
                 out[model]["run_s"])  # fmt: skip
    od, inn = out["overdamped"], out["inertial"]
    out["compare"] = {
        "held": newcombe_difference(inn["trapped"], inn["n"], od["trapped"], od["n"]),
        "at_slit": newcombe_difference(inn["at_slit"], inn["n"], od["at_slit"], od["n"]),
    }
    return out


def at_slit(res, lay, shape) -> int:
    """Cells at the aperture at the end (held or not): the centre within the slit's width of
    its axis and less than ``a + b`` upstream of the bar: the cells there, whether the held
    rule (:func:`paper_figures.trapping.brownian_hold`) has stopped them yet or not."""
    from cases.sieve import aperture

    ap = aperture(lay)
    xf = res.final_position
    ok = np.all(np.isfinite(xf), axis=1)
    gap = xf[:, 1] - ap["y_mouth"]
    near = ok & (np.abs(xf[:, 0] - ap["x"]) < ap["width"]) & (gap > 0) & (gap < shape.a + shape.b)
    return int(near.sum())


def compute(count=32, rows=30, seed=3, sieve_count=24, preset=None, out_dir=None) -> dict:
    """Both studies; with ``out_dir`` the lattice part is saved before the sieve runs (a
    failure there keeps it)."""
    t0 = time.perf_counter()
    out = {"commit": git_hash(), "preset": preset, "count": count, "rows": rows, "seed": seed}
    out["lattice"] = lattice(count, rows, seed, preset)
    if out_dir is not None:
        (Path(out_dir) / "model_outcomes_lattice.json").write_text(_json(out))
    out["sieve"] = sieve(sieve_count, seed, preset)
    out["wall_s"] = time.perf_counter() - t0
    return out


def _interval(d, fmt="{:+.3f}") -> str:
    return f"{fmt.format(d['diff'])} [{fmt.format(d['lo'])}, {fmt.format(d['hi'])}]"


def _verdict(d) -> str:
    if not all(np.isfinite([d["lo"], d["hi"]])):
        return "not enough cells"
    return "agree" if agree(d) else "differ"


def section(data: dict) -> str:
    """The report's section, every number and verdict from ``data``."""
    lat, sv = data["lattice"], data["sieve"]
    lines = [
        "## Inertial against overdamped model after contacts",
        "",
        f"Data: `model_outcomes.json` (commit {data['commit']}). The same Brownian ensembles "
        "with both models (overdamped: Euler-Maruyama; inertial: RODAS4 with the same step as "
        "its largest), the case's physics switches in both. Rule: the models agree on an "
        "outcome when the 95 % interval of the difference (inertial minus overdamped) "
        "contains 0.",
        "",
        f"Lattice `lattice_circular`, {data['rows']} rows, {data['count']} cells per shape, "
        "displacement per row after the lock-in period (Welch interval) and the fraction of "
        "bumping cells (bump fraction > 0.8; Newcombe interval):",
        "",
        "| shape | overdamped (um/row) | inertial (um/row) | difference (um/row) | verdict | "
        "bumping od / in | difference of fractions | verdict |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for g, c in lat["compare"].items():
        od, inn = lat["overdamped"][g], lat["inertial"][g]
        lines.append(
            f"| {g} | {od['disp_per_row_um']['mean']:.3f} | {inn['disp_per_row_um']['mean']:.3f}"
            f" | {_interval(c['disp_per_row_um'])} | {_verdict(c['disp_per_row_um'])} | "
            f"{od['modes']['bumping']} / {inn['modes']['bumping']} | "
            f"{_interval(c['bumping'], '{:+.2f}')} | {_verdict(c['bumping'])} |"
        )
    h, s_ = sv["compare"]["held"], sv["compare"]["at_slit"]
    lines += [
        "",
        f"Sieve `sieve_trap` (reduced: {sv['layout']['chamber_radius_um']:g} um chamber): "
        f"{sv['overdamped']['n']} Brownian cells started {sv['start_above_um']:g} um upstream "
        "of the aperture on capture streamlines, "
        f"{sv['t_end_s']:g} s, held: {sv['held_rule']}. Held: overdamped "
        f"{sv['overdamped']['trapped']} / {sv['overdamped']['n']}, inertial "
        f"{sv['inertial']['trapped']} / {sv['inertial']['n']}; difference "
        f"{_interval(h, '{:+.2f}')}: {_verdict(h)}. At the slit at the end (held or not): "
        f"overdamped {sv['overdamped']['at_slit']} / {sv['overdamped']['n']}, inertial "
        f"{sv['inertial']['at_slit']} / {sv['inertial']['n']}; difference "
        f"{_interval(s_, '{:+.2f}')}: {_verdict(s_)}.",
        "",
        f"Run times (s): lattice overdamped {lat['overdamped']['run_s']:.0f}, inertial "
        f"{lat['inertial']['run_s']:.0f}; sieve overdamped {sv['overdamped']['run_s']:.0f}, "
        f"inertial {sv['inertial']['run_s']:.0f}.",
    ]
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("outputs/report"))
    ap.add_argument("--count", type=int, default=32)
    ap.add_argument("--rows", type=int, default=30)
    ap.add_argument("--sieve-count", type=int, default=24)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--preset", default=None)
    ap.add_argument("--quick", action="store_true", help="8 cells, 20 rows, 6 sieve cells")
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if a.quick:
        a.count, a.rows, a.sieve_count = 8, 20, 6
    a.out.mkdir(parents=True, exist_ok=True)
    data = compute(a.count, a.rows, a.seed, a.sieve_count, a.preset, out_dir=a.out)
    (a.out / "model_outcomes.json").write_text(_json(data))
    (a.out / "model_outcomes.md").write_text(section(data))
    print(section(data))


if __name__ == "__main__":
    main()
