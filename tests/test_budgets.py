"""Error-budget rows and the trapping and critical-diameter budgets on synthetic data whose
answer is known: each verdict (resolved, dominant) flips when the data flip it."""

import math

import numpy as np
import pytest

from cases.analysis import wilson_interval
from paper_figures.budget_terms import (
    Z_JOINT,
    bootstrap_half_width,
    outcome_change,
    paired_bootstrap,
    paired_mean_change,
)


def test_an_unchanged_outcome_is_bounded_by_the_sample_not_by_zero():
    held = np.array([True] * 4 + [False] * 8)
    r = outcome_change(held, held)
    assert r["diff"] == 0 and not r["resolved"]
    # 0 of 12 changed: the joint interval's 97.5 % Wilson limit, about 30 %
    assert r["bound"] == pytest.approx(wilson_interval(0, 12, Z_JOINT)[1])
    assert 0.29 < r["bound"] < 0.30 and r["lo"] == -r["hi"]


def test_an_outcome_change_all_one_way_is_resolved_and_a_mixed_one_is_not():
    base = np.zeros(12, bool)
    r = outcome_change(np.ones(12, bool), base)
    assert r["resolved"] and r["diff"] == 1.0 and r["gained"] == 12
    mixed = np.array([True, False] * 6)
    r = outcome_change(mixed, ~mixed)  # 6 gained, 6 lost
    assert r["diff"] == 0 and not r["resolved"] and 0.5 < r["bound"] < 1.0
    one = base.copy()
    one[0] = True  # one cell of 12 gained: no evidence of a change
    r = outcome_change(one, base)
    assert r["diff"] == pytest.approx(1 / 12) and r["lo"] < 0 < r["hi"] and not r["resolved"]
    some = base.copy()
    some[:8] = True  # 8 of 12 one way: the joint interval excludes 0
    assert (
        outcome_change(some, base)["resolved"]
        and not outcome_change(some[1:], base[1:])["lo"] > 0.1
    )
    with pytest.raises(ValueError, match="variant cells"):
        outcome_change(base[:3], base)


def test_a_mean_change_needs_two_paired_cells():
    r = paired_mean_change([1.0, np.nan], [0.5, 2.0])
    assert r["n"] == 1 and math.isinf(r["bound"]) and not r["resolved"]


def test_paired_bootstrap_resolves_a_shift_and_not_noise():
    rng = np.random.default_rng(0)
    base = rng.normal(0, 1, 40)
    noise = rng.normal(0, 1, 40)

    def mean_of(x):
        return lambda i: x[i].mean()

    shifted = paired_bootstrap(mean_of(base), mean_of(base + 0.5), 40, n_boot=300)
    assert shifted["diff"] == pytest.approx(0.5) and shifted["resolved"]
    assert shifted["lo"] == pytest.approx(0.5) and shifted["hi"] == pytest.approx(0.5)
    noisy = paired_bootstrap(mean_of(base), mean_of(base + noise), 40, n_boot=300)
    assert noisy["lo"] < 0 < noisy["hi"] and not noisy["resolved"]
    # the bootstrap's half-width of a mean: 1.96 sigma / sqrt(n) to the sample's accuracy
    h = bootstrap_half_width(mean_of(base), 40, n_boot=2000)
    assert h == pytest.approx(1.96 * base.std() / np.sqrt(40), rel=0.2)


# ---------------------------------------------------------------- trapping budget
def _capture(held, t):
    return {
        "held": list(held),
        "t_held_s": [ti if h else np.nan for h, ti in zip(held, t, strict=True)],
    }


def _trapping_data(flip_mesh: int):
    """12 cells, 4 held in the base; the finer mesh holds ``flip_mesh`` more."""
    t = np.linspace(4.0, 6.0, 12)
    held = np.array([True] * 4 + [False] * 8)
    fine = held.copy()
    fine[4 : 4 + flip_mesh] = True
    modes = {m: _capture(held, t) for m in ("deterministic", "brownian")}
    data = {
        "commit": "c0ffee",
        "count": 12,
        "t_end_s": 12.0,
        "held_rule": "within 0.09 um of a wall",
        "held_gap_um": 0.09,
        "measured": ["mesh", "contact"],
        "base": modes | {"wall_s": 1.0},
        "terms": {
            "mesh": {m: _capture(fine, t + 0.5) for m in modes} | {"wall_s": 2.0},
            "contact": {m: _capture(held, t) for m in modes} | {"wall_s": 3.0},
        },
        "flux_fraction": {"base": 2.6e-4, "quadrature": 2.61e-4, "mesh": 2.8e-4},
        "left_out": {"inertia_um": 1e-3},
    }
    return data


def test_the_trapping_budget_names_the_sample_or_the_mesh_as_the_data_say():
    from paper_figures.trapping_budget import budget_of, section

    quiet = _trapping_data(0)
    b = budget_of(quiet)["brownian"]["held_fraction"]
    assert b["dominant"] == "statistical" and b["k"] == 4
    assert not b["terms"]["mesh"]["resolved"]
    loud = _trapping_data(8)  # 8 of 12 one way: resolved by the joint interval
    b = budget_of(loud)
    h = b["brownian"]["held_fraction"]
    assert h["dominant"] == "mesh" and h["terms"]["mesh"]["resolved"]
    assert h["terms"]["mesh"]["diff"] == pytest.approx(8 / 12)
    tt = b["deterministic"]["time_to_trap_s"]
    assert tt["terms"]["mesh"]["diff"] == pytest.approx(0.5) and tt["terms"]["mesh"]["resolved"]
    assert b["flux_fraction"]["dominant"] == "mesh"
    assert b["flux_fraction"]["terms"]["mesh"]["diff"] == pytest.approx(2e-5)
    text, calm = section(loud), section(quiet)
    assert "| held fraction, brownian | 4 of 12 |" in text
    assert text.count("| mesh |") == 4 and calm.count("| mesh |") == 2  # times still shift
    assert "mesh (2x finer) +2e-05 (+7.7 %)" in text and "dominant: mesh" in text
    assert "against the held rule's gap of 0.09 um" in text


# ---------------------------------------------------------------- critical diameter
def _runs(diameters, thresholds):
    """Spheres that bump (fraction 1) above their own threshold diameter, zigzag below."""
    return [
        {
            "diameter_um": d,
            "period_fraction": [[0.0, float(d > th), float(d > th)] for th in thresholds],
        }
        for d in diameters
    ]


def _dc_data(mesh_shift):
    d = np.linspace(1.0, 2.0, 9)
    th = np.linspace(1.2, 1.8, 16)  # Dc where half the starts bump: between 1.45 and 1.55
    data = {
        "commit": "c0ffee", "gap_um": 4.0, "eps": 0.1, "height_um": 10.0, "count": 16,
        "n_boot": 400, "measured": ["mesh", "tolerance"],
        "dc_davis_um": 1.854, "base": {"runs": _runs(d, th), "wall_s": 1.0},
        "terms": {
            "mesh": {"runs": _runs(d, th + mesh_shift), "wall_s": 2.0},
            "tolerance": {"runs": _runs(d, th), "wall_s": 3.0},
        },
        "left_out": {"dc_um": 1e-4},
    }  # fmt: skip
    return data


def test_the_dc_budget_finds_a_mesh_shift_and_otherwise_the_diameter_spacing():
    from paper_figures.dc_budget import budget_of, section, spacing_bound

    assert spacing_bound([1.0, 2.0, 3.0], 2.25) == pytest.approx(0.75)
    assert math.isinf(spacing_bound([1.0, 2.0], 2.5)) and math.isinf(spacing_bound([1, 2], np.nan))
    calm = _dc_data(0.0)
    b = budget_of(calm)
    assert 1.375 <= b["dc_um"] <= 1.625  # inside the bracket of the 9 diameters
    assert b["terms"]["tolerance"]["bound"] == 0 and not b["terms"]["tolerance"]["resolved"]
    assert b["dominant"] in ("statistical", "diameter spacing")
    moved = _dc_data(0.4)
    b2 = budget_of(moved)
    assert b2["dominant"] == "mesh" and b2["terms"]["mesh"]["resolved"]
    assert b2["terms"]["mesh"]["diff"] == pytest.approx(0.4, abs=0.13)  # the spacing, 0.125
    assert section(moved).rstrip().splitlines()[-3].endswith("| mesh |")
    assert not section(calm).rstrip().splitlines()[-3].endswith("| mesh |")


def test_a_budget_with_no_bounded_row_names_no_dominant_term():
    from paper_figures.budget_terms import dominant

    assert dominant({"a": {"bound": math.inf}, "b": {"bound": math.inf}}) == "n/a"
    assert dominant({"a": {"bound": math.inf}, "b": {"bound": 1.0}}) == "a"  # unbounded wins


def test_locate_brackets_and_bisects_the_critical_diameter(monkeypatch):
    """With spheres that bump above 1.5 um, from a start far below it or across it."""
    from paper_figures import dc_budget

    def fake_runs(field, diameters, count, periods, seed=0, **kw):
        return _runs(diameters, np.full(count, 1.5))

    monkeypatch.setattr(dc_budget, "sphere_runs", fake_runs)
    kw = dict(count=4, periods=3, d_max=3.8, resolution=0.01)
    for start in ([1.0, 1.4, 1.8, 2.2], [0.6, 0.7], [2.0, 2.1]):
        runs = dc_budget.locate(None, start, **kw)
        lo, hi = dc_budget._bracket(runs)
        assert lo <= 1.5 < hi and hi - lo <= 0.01, start
        dc = dc_budget.dc_statistic(runs)(np.arange(4))
        assert abs(dc - 1.5) <= 0.01
    never = dc_budget.locate(None, [1.0, 1.2], **(kw | {"d_max": 1.3}))
    assert dc_budget._bracket(never)[1] is None  # no sphere below d_max bumps: no bracket


def test_the_bumping_fraction_budget_ranks_only_terms_that_changed_a_mode():
    from paper_figures.error_budget import bumping_rows

    def data(mesh):
        run = {"g": {"bump_fraction": [1.0] * 8 + [0.0] * 8}}
        return {
            "measured": ["mesh", "contact"],
            "base": run,
            "terms": {"mesh": {"g": {"bump_fraction": mesh}}, "contact": run},
        }

    calm = bumping_rows(data([1.0] * 8 + [0.0] * 8), "g")
    assert calm["dominant"] == "statistical" and not calm["terms"]["mesh"]["resolved"]
    moved = bumping_rows(data([1.0] * 16), "g")  # the finer mesh bumps every cell
    assert moved["dominant"] == "mesh" and moved["terms"]["mesh"]["resolved"]
    assert moved["terms"]["mesh"]["diff"] == 0.5 and moved["terms"]["mesh"]["gained"] == 8
    nan = bumping_rows(data([np.nan] * 8 + [0.0] * 8), "g")  # unfinished cells drop out
    assert nan["terms"]["mesh"]["n"] == 8 and nan["terms"]["mesh"]["lost"] == 0


def test_the_grid_verdict_on_davis_follows_the_total_budget():
    from paper_figures.dc_budget import budget_of, grid_section, total_bound

    far = _dc_data(0.0) | {"dc_inglis_um": 1.6}
    tot = total_bound(budget_of(far))
    assert np.isfinite(tot) and tot > 0
    dc = budget_of(far)["dc_um"]
    near = far | {"dc_davis_um": dc + 0.5 * tot}
    text = grid_section({"commit": "c0ffee", "points": [far, near]})
    assert text.count("not numerical |") == 1 and text.count("within the budget |") == 1
    assert "exceeds the total budget at 1 of 2 points" in text


@pytest.mark.parametrize(
    "name, render",
    [
        ("error_budget", "section"),
        ("dc_budget", "section"),
        ("dc_budget_grid", "grid_section"),
        ("trapping_budget", "section"),
    ],
)
def test_the_stored_budget_tables_are_their_data(name, render):
    """docs/charts/<name>.md is the section its JSON gives, and the data come from a clean
    commit."""
    import importlib
    import json
    import re
    from pathlib import Path

    charts = Path(__file__).resolve().parent.parent / "docs" / "charts"
    data = json.loads((charts / f"{name}.json").read_text())
    module = importlib.import_module(f"paper_figures.{name.removesuffix('_grid')}")
    assert getattr(module, render)(data) == (charts / f"{name}.md").read_text()
    assert re.fullmatch(r"[0-9a-f]{40}", data["commit"])
