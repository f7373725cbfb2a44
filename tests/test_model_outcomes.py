"""Inertial against overdamped outcome statistics (issue 17, item 8): the intervals against
published and scipy values, and the generated text's verdicts flip with the data."""

import numpy as np
import pytest
from scipy import stats

from paper_figures.model_outcomes import agree, newcombe_difference, section, welch_difference


@pytest.mark.parametrize(
    "k1, n1, k2, n2, lo, hi",
    [  # Newcombe (1998) Stat. Med. 17:873, Table II, method 10 (4 decimals)
        (56, 70, 48, 80, 0.0524, 0.3339),
        (9, 10, 3, 10, 0.1705, 0.8090),
        (5, 56, 0, 29, -0.0381, 0.1926),
    ],
)
def test_newcombe_interval_matches_the_published_values(k1, n1, k2, n2, lo, hi):
    d = newcombe_difference(k1, n1, k2, n2)
    assert d["diff"] == pytest.approx(k1 / n1 - k2 / n2, abs=1e-15)
    assert (d["lo"], d["hi"]) == pytest.approx((lo, hi), abs=5e-5)


def test_welch_interval_matches_scipy():
    rng = np.random.default_rng(0)
    a, b = rng.normal(1.0, 0.3, 20), rng.normal(0.8, 0.6, 31)
    d = welch_difference(a, np.append(b, np.nan))  # NaN cells (unfinished) are dropped
    ci = stats.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    assert (d["lo"], d["hi"]) == pytest.approx((ci.low, ci.high), rel=1e-12)
    assert d["n"] == [20, 31]
    assert np.isnan(welch_difference([1.0], b)["lo"])


def _data(shift_um, held_in):
    """Synthetic study data: the inertial cells displaced by ``shift_um`` per row."""
    rng = np.random.default_rng(1)
    f_od = rng.normal(0.5, 0.1, 32)
    f_in = f_od + shift_um / 2.0
    summ = lambda f: {  # noqa: E731
        "disp_per_row_um": {"mean": float(2.0 * f.mean())},
        "bump_fraction": f.tolist(),
        "modes": {"bumping": int((f > 0.8).sum()), "zigzag": 0, "mixed": 0, "unfinished": 0},
    }
    od, inn = summ(f_od), summ(f_in)
    od["modes"]["mixed"] = 32 - od["modes"]["bumping"]
    inn["modes"]["mixed"] = 32 - inn["modes"]["bumping"]
    cmp = {
        "disp_per_row_um": welch_difference(2.0 * f_in, 2.0 * f_od),
        "bumping": newcombe_difference(inn["modes"]["bumping"], 32, od["modes"]["bumping"], 32),
    }
    held = {"overdamped": {"n": 24, "trapped": 12, "at_slit": 20, "run_s": 1.0}}
    held["inertial"] = {"n": 24, "trapped": held_in, "at_slit": 20, "run_s": 2.0}
    sieve = held | {
        "layout": {"chamber_radius_um": 25.0},
        "start_above_um": 5.0,
        "t_end_s": 12.0,
        "held_rule": "net displacement < 1 um over 0.2 s",
        "compare": {
            "held": newcombe_difference(held_in, 24, 12, 24),
            "at_slit": newcombe_difference(20, 24, 20, 24),
        },
    }
    lat = {
        "overdamped": {"beta = 2": od, "run_s": 3.0},
        "inertial": {"beta = 2": inn, "run_s": 4.0},
    }
    lat["compare"] = {"beta = 2": cmp}
    return {"commit": "c0ffee", "rows": 30, "count": 32, "lattice": lat, "sieve": sieve}


def test_the_text_verdicts_follow_the_intervals():
    same = section(_data(0.0, 12))
    row = next(line for line in same.splitlines() if line.startswith("| beta = 2"))
    assert row.count("| agree |") == 2
    assert "difference +0.00 [" in same and ": agree." in same
    moved = section(_data(0.5, 23))  # displaced by 0.5 um/row, and held 23 / 24
    row = next(line for line in moved.splitlines() if line.startswith("| beta = 2"))
    assert "| differ |" in row
    assert "inertial 23 / 24" in moved and ": differ. At the slit" in moved
    assert moved.rstrip().count(": agree.") == 1  # the slit counts agree (20 / 24 both)
    assert agree({"lo": -0.1, "hi": 0.2}) and not agree({"lo": 0.01, "hi": 0.2})


def _budget_data(mesh_shift):
    """Synthetic error-budget data: 16 cells, the finer mesh shifting each by ``mesh_shift``."""
    rng = np.random.default_rng(2)
    base = rng.normal(1.0, 0.2, 16)

    def run(d):
        return {"g": {"disp_um": d.tolist()}}

    m = float(base.mean())
    h = float(stats.t.ppf(0.975, 15) * base.std(ddof=1) / 4)
    data = {
        "case": "lattice_x",
        "commit": "c0ffee",
        "count": 16,
        "rows": 40,
        "first_row": 10,
        "measured": ["mesh", "tolerance", "contact", "gravity"],
        "base": {
            "g": {
                "disp_um": base.tolist(),
                "disp_per_row_um": {"mean": m, "lo": m - h, "hi": m + h},
                "modes": {"bumping": 5},
                "n": 16,
            },
            "wall_s": 1.0,
        },
        "terms": {
            "mesh": run(base + mesh_shift) | {"wall_s": 2.0},
            "tolerance": run(base + rng.normal(0, 1e-3, 16)) | {"wall_s": 3.0},
            "contact": run(base.copy()) | {"wall_s": 4.0},
            "gravity": run(base + rng.normal(0, 1e-3, 16)) | {"wall_s": 5.0},
        },
        "left_out": {"g": {"disp_per_row_um": 1e-5}},
    }
    return data


def test_error_budget_names_the_dominant_term_and_whether_each_is_resolved():
    from paper_figures.error_budget import budget_of, section

    small = _budget_data(1e-3)
    b = budget_of(small, "g")
    assert b["dominant"] == "statistical"  # the 95 % half-width beats every change
    assert not b["terms"]["contact"]["resolved"] and b["terms"]["contact"]["bound"] == 0.0
    big = _budget_data(0.5)
    b = budget_of(big, "g")
    assert b["dominant"] == "mesh" and b["terms"]["mesh"]["resolved"]
    assert b["terms"]["mesh"]["diff"] == pytest.approx(0.5, abs=1e-12)
    big["budget"] = {"g": b}
    text = section(big)
    assert "gravity on" in text and "| mesh |" in text and "+0.500 [+0.500, +0.500]" in text
    small["budget"] = {"g": budget_of(small, "g")}
    assert "| statistical |" in section(small) and "(not resolved)" in section(small)
