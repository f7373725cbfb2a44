"""The report's text is computed from its data (paper_figures.report): synthetic data that
flip each verdict flip the text, and a changed input changes the number printed from it.
No solves, no trajectories: dicts and small arrays only."""

import copy
import json
import math

import numpy as np
import pytest

from paper_figures import report

LAYOUT = {
    "builder": "sieve_trap",
    "chamber_radius_um": 80.0,
    "height_um": 20.0,
    "channel_width_um": 20.0,
    "channel_length_um": 40.0,
    "sieve_width_um": 30.0,
    "sieve_depth_um": 15.0,
    "wall_thickness_um": 3.0,
    "aperture_width_um": 0.8,
    "aperture_offset_um": 0.0,
}
BANDS = [30.0, 20.0, 15.0, 10.0, 5.0, 2.0]
SPEEDS = [100.0, 50.0, 20.0, 10.0, 4.0]


def _run(n, trapped, t_end, held=(), stay=()):
    return {
        "n": n,
        "trapped": trapped,
        "fraction": trapped / n,
        "ci95": [0.0, 0.2],
        "status": {"exited": n - trapped - len(stay), "done": len(stay), "deposited": trapped},
        "time_to_trap_s": {"mean": 3.0, "lo": 2.0, "hi": 4.0, "n": trapped},
        "held_at_um": [list(h) for h in held],
        "still_in_device_at_um": [list(s) for s in stay],
        "t_end_s": t_end,
        "steps": 100,
        "wall_s": 1.0,
    }


def _approach(n, speeds):
    return {"bands_um": BANDS, "median_speed_um_s": [list(speeds)] * n}


def trapping(feed_trapped=0, held=((0.0, 2.5, 10.0),), last_speed=4.0, inertial=1.0):
    """Synthetic trapping.json: 60 feed cells at an aperture share of 1e-3, one held capture
    cell, two Brownian cells still in the chamber, the inertial speeds ``inertial`` x the
    overdamped ones."""
    od = [*SPEEDS[:-1], last_speed]
    return {
        "field": {"dofs": 1000, "tets": 200},
        "case": dict(LAYOUT),
        "cell": {"a_um": 0.5, "beta": 4.0, "density_kg_m3": 1040.0},
        "fluid": {"viscosity_pa_s": 8.88e-4, "density_kg_m3": 997.5, "temperature_k": 298.15},
        "feed": _run(60, feed_trapped, 0.6),
        "aperture": {
            "flux_fraction": 1e-3,
            "arrival_rate_per_s": 3.3,
            "trapping_rate_point_tracers_per_s": 3.3e-3,
        },
        "capture": {
            "deterministic": _run(12, len(held), 12.0, held=held),
            "brownian": _run(
                12, 1, 12.0, held=[(0.0, 2.4, 9.0)], stay=[(3.0, 5.5, 10.0), (-4.0, 1.5, 10.0)]
            )
            | {"held_rule": "net displacement < 1 um over 0.2 s in contact"},
        },  # fmt: skip
        "inertia": {
            "overdamped": _run(3, 1, 12.0) | _approach(3, od),
            "inertial": _run(3, 1, 12.0) | _approach(3, [v * inertial for v in od]),
            "max_position_difference_um": 0.5,
            "max_approach_difference_um": 0.01,
            "approach_above_um": 5.0,
            "relaxation_time_s": 2.3e-7,
            "stokes_number": 4.4e-4,
        },
    }


def _text(lines):
    return "\n".join(lines)


def _line(text, start):
    hits = [ln for ln in text.splitlines() if ln.startswith(start)]
    assert len(hits) == 1, (start, hits)
    return hits[0]


# ------------------------------------------------------------------------- trapping


def test_feed_verdict_follows_the_binomial_range():
    none = _text(report.trapping_section(trapping(feed_trapped=0)))
    many = _text(report.trapping_section(trapping(feed_trapped=4)))
    mean, lo, hi = report.feed_expectation(60, 1e-3)
    assert (lo, hi) == (0, 1) and mean == pytest.approx(0.06)
    assert "would trap 0.06 on average" in none and "range of the binomial: 0 to 1" in none
    assert "0 trapped: within that range: what the aperture's share predicts" in none
    assert "4 trapped: above that range: more than the aperture's share predicts" in many
    assert "rule: the count is what the share predicts" in many
    assert "is what it predicts" not in none  # the old sentence, true whatever the counts
    t = trapping()
    t["feed"]["n"] = 600
    assert "would trap 0.6 on average" in _text(report.trapping_section(t))


def test_held_position_and_tip_follow_the_layout_and_the_cell():
    tip = _text(report.trapping_section(trapping(held=[(0.0, 2.5, 10.0)])))
    far = _text(report.trapping_section(trapping(held=[(0.0, 4.0, 10.0)])))
    assert "upstream face at y = 1.50 um: 1.00..1.00 um upstream" in tip
    assert "1 of 1 have a tip in the slit" in tip
    assert "0 of 1 have a tip in the slit" in far  # 2.5 um upstream > b = 2 um
    thick = trapping(held=[(0.0, 2.5, 10.0)])
    thick["case"]["wall_thickness_um"] = 4.0  # the face moves to y = 2: computed, not quoted
    text = _text(report.trapping_section(thick))
    assert "upstream face at y = 2.00 um" in text and "y = 1.5 um" not in text
    longer = trapping(held=[(0.0, 4.0, 10.0)])
    longer["cell"]["beta"] = 6.0  # b = 3 um reaches past 2.5 um
    assert "1 of 1 have a tip" in _text(report.trapping_section(longer))


def test_diffusion_is_computed_from_the_cell_and_fluid_and_its_verdict_flips():
    from tracker import CellShape, Fluid

    d = float(np.mean(CellShape(a=0.5e-6, beta=4.0).diffusivities(Fluid()))) / 1e-12
    slow = _text(report.trapping_section(trapping(last_speed=4.0)))
    fast = _text(report.trapping_section(trapping(last_speed=4000.0)))
    assert f"D = {d:.2g} um^2/s" in slow and "D ~" not in slow and "a few um/s" not in slow
    assert f"in {3 / 4:.2g} s" in slow and f"{math.sqrt(2 * d * 0.75):.2g} um rms" in slow
    assert "can move it off its capture streamline" in slow
    assert "does not explain the cells that are not held" in fast
    thick = trapping()
    thick["fluid"]["viscosity_pa_s"] *= 2  # D halves
    assert f"D = {d / 2:.2g} um^2/s" in _text(report.trapping_section(thick))


def test_the_brownian_held_count_is_reported_with_or_without_cells_left():
    t = trapping()
    t["capture"]["brownian"] = _run(12, 4, 12.0, held=[(0.0, 2.4, 9.0)] * 4)
    text = _text(report.trapping_section(t))
    assert "With Brownian motion 4 of 12 capture cells are held; none is still in" in text
    assert "can move it off its capture streamline" in text  # 8 not held: judged
    t["capture"]["brownian"] = _run(12, 12, 12.0, held=[(0.0, 2.4, 9.0)] * 12)
    text = _text(report.trapping_section(t))
    assert "With Brownian motion 12 of 12 capture cells are held" in text
    # every cell held: no diffusion judgement of cells that are not held
    assert "off its capture streamline" not in text and "does not explain" not in text


def test_inertia_verdict_follows_its_rule_and_quotes_the_data():
    alike = _text(report.trapping_section(trapping(inertial=1.0)))
    apart = _text(report.trapping_section(trapping(inertial=1.05)))
    assert "**Paper's claim (deceleration before the sieve is inertial):** Not supported" in alike
    assert "St = 0.00044" in alike and "tau_p = 2.3e-07 s" in alike
    assert "St ~ 1e-4" not in alike and "1e-7 s" not in alike
    assert "falls from 100 to 4 um/s" in alike
    assert "Inertia changes the approach" in apart and "up to 5 %" in apart
    assert "rule: not supported when the speeds agree within 1 %" in apart
    far = trapping()
    far["inertia"]["max_approach_difference_um"] = 0.5  # paths apart: the other verdict
    assert "Inertia changes the approach" in _text(report.trapping_section(far))
    t = trapping()
    t["inertia"]["approach_above_um"] = 7.0
    assert "more than 7 um above the aperture" in _text(report.trapping_section(t))


def test_bad_trapping_data_give_a_clear_error():
    t = trapping()
    del t["feed"]
    with pytest.raises(ValueError, match=r"trapping.json: missing \['feed'\]"):
        report.trapping_section(t)
    with pytest.raises(ValueError, match="need n >= 1"):
        report.feed_expectation(0, 0.1)


# ------------------------------------------------------------------------- sorting


def _group(mean, lo, hi, bf_hi=0.3, standing=(0, 1, 2, 3), disp=(0.0, 0.1, 0.2, 0.3)):
    return {
        "n": len(disp),
        "disp_per_row_um": {"mean": mean, "lo": lo, "hi": hi, "n": len(disp)},
        "bump_fraction": {"mean": bf_hi / 2, "lo": 0.0, "hi": bf_hi},
        "per_cell_disp_um": list(disp),
        "lying_episodes": [1] * len(disp),
        "standing_episodes": list(standing),
        "a_um": 0.5,
        "beta": 4.0,
    }


def designs(c4=(0.1, 0.0, 0.2), gap=4.0, a_hi=0.3, standing=(0, 1, 2, 3)):
    low = _group(0.1, 0.0, 0.2, bf_hi=a_hi)
    return {
        "posts_circular": {b: copy.deepcopy(low) for b in report.BETAS},
        "posts_oval_tilted": {b: _group(0.1, 0.0, 0.2, standing=standing) for b in report.BETAS},
        "posts_oval_rotated": {
            "layout": {"gap_um": gap, "row_shift": 0.1},
            "beta = 1": _group(0.1, 0.0, 0.2),
            "beta = 2": _group(0.1, 0.0, 0.2),
            "beta = 4": _group(*c4),
        },
    }


def test_design_claims_flip_with_the_intervals():
    from cases.analysis import davis_dc, inglis_dc

    base = _text(report.claims(designs()))
    assert "A, circular posts" in base and "Agrees: no shape bumps" in base
    assert "Disagrees: some shape bumps" in _text(report.claims(designs(a_hi=0.6)))
    assert "Supported: the more standing collisions" in base  # displacement rises with them
    flat = _text(report.claims(designs(standing=(3, 0, 2, 1))))
    assert "Not supported: a cell's displacement does not follow" in flat
    assert "Not confirmed" in base
    assert "Agrees: beta = 4's interval lies above both" in _text(
        report.claims(designs(c4=(1.0, 0.8, 1.2)))
    )
    assert f"Inglis {inglis_dc(4.0, 0.1):.2f}, Davis {davis_dc(4.0, 0.1):.2f} um" in base
    wide = _text(report.claims(designs(gap=6.0)))
    assert f"Inglis {inglis_dc(6.0, 0.1):.2f}, Davis {davis_dc(6.0, 0.1):.2f} um" in wide
    assert "Inglis 1.6, Davis 1.9" not in wide
    assert "width 2a = 1 um is below both" in base and "length 2b = 4 um above both" in base


def _tilt(rows=10):
    d = {"mean": 0.1, "lo": 0.0, "hi": 0.2, "n": 4}
    run = {b: {"n": 4, "disp_per_row_um": d} for b in report.BETAS}
    return {
        "angles_deg": [0, 45],
        "runs": {"0": run, "45": run},
        "layout": {"post_axes_um": [11.31, 5.66], "gap_um": 4.0, "row_shift": 0.1,
                   "n_rows": rows},
        "mesh": {"h_max_um": 3.3, "h_obstacle_um": 2.0},
    }  # fmt: skip


def test_tilt_description_is_read_from_its_layout(tmp_path):
    text = _text(report.tilt_section(_tilt(10), tmp_path))
    assert "10 rows, mesh h 3.3 / 2 um, 2:1 ovals, gap 4 um, eps = 0.1" in text
    assert "12 rows" in _text(report.tilt_section(_tilt(12), tmp_path))
    old = _tilt()
    del old["layout"], old["mesh"]
    assert "rows as recorded" in _text(report.tilt_section(old, tmp_path))


# ------------------------------------------------------------------------- figures


def _fig3(tmp_path, deposited=0, fast_outside=True, tip_down=True, feed_axis=(1.0, 0, 0),
          mouth=1.5):  # fmt: skip
    counts = {"exited": 24 - deposited} | ({"deposited": deposited} if deposited else {})
    j = {
        "cells": 26,
        "status_counts": counts,
        "aimed_status": ["deposited", "done"],
        "max_fluid_speed_mm_s": 20.0,
        "aperture_speed_mm_s": 0.02,
        "aperture_um": {"x": 0.0, "y_mouth": mouth, "width": 0.8},
    }
    (tmp_path / "fig3_sieve.json").write_text(json.dumps(j))
    dep = report._status_code("deposited")
    out_v, in_v = (1.0, 0.01) if fast_outside else (0.01, 1.0)
    pos = np.array(
        [
            [[0, 60, 10], [0, 40, 10], [0, 10, 10], [5, 3, 10]],  # feed: closest at (5, 3)
            [[0, 60, 10], [0, 10, 10], [0, 5, 10], [0, 2.5, 10]],
            [[0, 60, 10], [0, 10, 10], [0, 5, 10], [0, 4, 10]],
        ],
        float,
    )
    ori = np.tile([1.0, 0.0, 0.0], (3, 4, 1))
    ori[0] = feed_axis  # the feed cell's axis (its closest approach is in the zoom)
    z = {
        "lapse_pos": pos,
        "lapse_ori": ori,
        "lapse_speed": np.array([[out_v, out_v, in_v, in_v]] * 3),
        "lapse_dt": 0.006,
        "zoom_box": np.array([-20.0, -10.0, 20.0, 20.0]),
        "aimed": np.array([False, True, True]),
        "aperture": np.array([0.0, 0.0]),
        "aperture_width": 0.8,
        "status": np.array([5, dep, 1]),
        "final_pos": pos[:, -1],
        "final_ori": np.array([[1.0, 0, 0], [0, 1.0, 0] if tip_down else [1.0, 0, 0], [0, 1, 0]]),
        "cell_b": np.array([2.0, 2.0, 2.0]),
    }
    np.savez(tmp_path / "fig3_sieve.npz", **z)


def test_fig3_matches_and_differs_follow_the_counts(tmp_path):
    _fig3(tmp_path, deposited=0)
    none = _text(report.figures_section(tmp_path))
    differs = _line(none, "- Differs: ")
    assert "0 of the feed's 24 cells are trapped" in differs
    assert "trapped" not in _line(none, "- Matches: ")
    _fig3(tmp_path, deposited=2)
    some = _text(report.figures_section(tmp_path))
    assert "2 of the feed's 24 cells are trapped" in _line(some, "- Matches: ")
    assert "feed's" not in _line(some, "- Differs: ")
    j = json.loads((tmp_path / "fig3_sieve.json").read_text())
    j["aimed_status"] = ["deposited", "deposited"]  # every aimed cell held: nothing differs
    (tmp_path / "fig3_sieve.json").write_text(json.dumps(j))
    every = _text(report.figures_section(tmp_path))
    assert "2 of the 2 cells on the aperture's streamlines are held" in _line(every, "- Matches")
    assert "- Differs: " not in every
    assert "(1e+03 times slower at the aperture)" in some


def test_fig3_outline_orientation_and_tip_verdicts_flip(tmp_path):
    _fig3(tmp_path, deposited=1)
    text = _text(report.figures_section(tmp_path))
    m = _line(text, "- Matches: ")
    assert "median 6 um between outlines away from the sieve and 0.06 um in the zoom" in m
    assert "make a median 0 deg with the bar" in m
    assert "1 of the 1 held cells on the aperture's streamlines have a tip in the slit" in m
    assert "1 of the 2 cells on the aperture's streamlines are held" in _line(text, "- Differs: ")
    _fig3(tmp_path, deposited=1, fast_outside=False, tip_down=False, feed_axis=(0, 1.0, 0))
    d = _line(_text(report.figures_section(tmp_path)), "- Differs: ")
    assert "the axes of 1 cells make a median 90 deg with the bar" in d
    assert "0.06 um between outlines away from the sieve and 6 um" in d
    assert "0 of the 1 held cells" in d
    assert "three orders" not in text and "Seen in every panel" not in text


def _fig4(tmp_path, dz=0.2):
    g = {
        b: {"status": ["exited"] * 2, "bump_fraction": [f, f]}
        for b, f in zip(report.BETAS, (0.1, 0.2, 0.9), strict=True)
    }
    j = {"groups": g, "post_angle_deg": 67.5}
    (tmp_path / "fig4_posts_oval_rotated.json").write_text(json.dumps(j))
    t = np.linspace(0, 1, 5)
    pos = np.zeros((3, 5, 3))
    pos[..., 2] = 5.0 + dz * t
    ang = np.radians(90 * t)
    ori = np.stack([np.cos(ang), np.sin(ang), 0 * ang], axis=-1)[None].repeat(3, axis=0)
    z = {"pos": pos, "ori": ori, "height": 10.0, "cell_a": np.full(3, 0.5),
         "betas": np.array([1.0, 2.0, 4.0]), "group": np.array([0, 1, 2])}  # fmt: skip
    np.savez(tmp_path / "fig4_posts_oval_rotated.npz", **z)


def test_fig4_midplane_and_angles_are_computed(tmp_path):
    _fig4(tmp_path, dz=0.2)
    flat = _text(report.figures_section(tmp_path))
    assert "the cells stay in the mid-plane (centres at most 0.2 um from it" in flat
    rods = np.tile(90 * np.linspace(0, 1, 5), 2)  # beta = 2 and 4: 0..90 deg in five steps
    p5, p95 = np.percentile(rods, [5, 95])
    assert f"axes make {p5:.0f}-{p95:.0f} deg with the flow" in flat
    assert "C, ovals rotated to 67.5 deg: beta = 1: 0.10, beta = 2: 0.20, beta = 4: 0.90" in flat
    assert "beta = 4 is displaced further than beta = 1 and 2" in flat
    _fig4(tmp_path, dz=0.8)
    assert "the cells leave the mid-plane (centres at most 0.8 um" in _text(
        report.figures_section(tmp_path)
    )


def test_every_verdict_states_its_rule(tmp_path):
    lines = report.trapping_section(trapping()) + report.claims(designs())
    _fig3(tmp_path, deposited=1)
    _fig4(tmp_path)
    lines += report.figures_section(tmp_path)
    judged = ("predicts", "Supported", "Not supported", "Agrees", "Disagrees", "Not confirmed",
              "Matches", "Differs", "stay in", "tip in the slit", "streamline before")  # fmt: skip
    for ln in lines:
        if any(w in ln for w in judged):
            assert "rule" in ln, ln


def _critical(gap=4.0):
    r = {"rows": 20, "gap_um": gap, "bump_fraction": [0.0, 1.0], "dc_sim_um": 1.5,
         "dc_davis_um": 1.9, "dc_inglis_um": 1.6}  # fmt: skip
    return {"diameters_um": [1.0, 2.0], "eps": {"0.1": r}, "wall_shape": "spheroid"}


def test_the_whole_report_keeps_its_order_and_quotes_no_fixed_number(tmp_path):
    """build() from synthetic files of every part, with inputs unlike the paper's case (a
    4 um bar, a 6 um gap, 12 rows, another mesh): the sections come in their order and none
    of the numbers the text used to print whatever the data appears."""
    data, figs = tmp_path / "data", tmp_path / "figs"
    data.mkdir()
    figs.mkdir()
    t = trapping(held=[(0.0, 3.0, 10.0)])
    t["case"]["wall_thickness_um"] = 4.0
    t["cell"]["a_um"] = 0.6  # D, b and the width differ from the E. coli numbers
    d = designs(gap=6.0)
    for name in report.DESIGN_NAMES:
        d[name].setdefault("layout", {})["post_angle_deg"] = 30.0
    tilt = _tilt(12)
    tilt["mesh"] = {"h_max_um": 3.0, "h_obstacle_um": 1.5}
    tilt["layout"]["gap_um"] = 6.0
    parts = {"trapping": t, "sorting_designs": d, "sorting_tilt": tilt,
             "sorting_critical": _critical(gap=6.0)}  # fmt: skip
    for name, v in parts.items():
        (data / f"{name}.json").write_text(json.dumps(v | {"wall_s": 1.0, "preset": "default"}))
    _fig3(figs, deposited=0, mouth=2.0)
    _fig4(figs)
    text = report.build(data, figs).read_text()
    heads = [ln for ln in text.splitlines() if ln.startswith("## ")]
    assert heads == [
        "## Trapping in the U-sieve (Fig. 3)",
        "## Sorting in the post arrays (Fig. 4)",
        "## Beyond the paper: the oval tilt sweep",
        "## Beyond the paper: critical diameter of spheres",
        "## The figures against the paper's descriptions",
    ]
    for old in ("y = 1.5 um", "D ~", "a few um/s", "St ~", "1e-7 s", "Inglis 1.6, Davis 1.9",
                "1 um width", "4 um long", "10 rows", "h 3.3 / 2.0", "gap 4 um",
                "tilted 45 deg", "Seen in every panel", "three orders",
                "is what it predicts"):  # fmt: skip
        assert old not in text, old
    assert "upstream face at y = 2.00 um" in text and "12 rows, mesh h 3 / 1.5 um" in text
    assert "gap 6 um" in text and "B, ovals tilted to 30 deg, beta = 4" in text
    assert "width 2a = 1 um" in text  # the designs' own cells (a = 0.5 um), not the sieve's


def test_the_figure_text_reads_what_the_figure_scripts_write(tmp_path):
    """fig3_sieve.collect and fig4_posts.collect on synthetic runs (no solve, no tracking):
    the report reads their files as written, and its counts are theirs."""
    from flowfem.geometry import post_array, sieve_trap
    from paper_figures import drawing, fig3_sieve, fig4_posts
    from tests.test_figures_fig34 import UM, FakeField, fake_run

    lay = sieve_trap()
    runs = {"E. coli": fake_run("E. coli", [[-30, 110, 10], [30, 110, 10]],
                                [[-30, -110, 10], [2, 1, 10]], [7, 6])}  # fmt: skip
    aimed = [fake_run("E. coli", [[0, 110, 10]], [[0, 20, 10]], [1])]
    arrays, summary = fig3_sieve.collect(lay, FakeField(lay, [0, -1, 0]), runs, aimed=aimed)
    drawing.save_data(str(tmp_path / "fig3_sieve"), arrays, summary)
    assert summary["aperture_um"] == {"x": 0.0, "y_mouth": 1.5, "width": 0.8}
    posts = post_array(n_rows=3, n_posts=2, inlet_length=10 * UM, outlet_length=10 * UM)
    L = posts.bbox()[2] / UM
    runs4 = {f"beta = {b}": fake_run(f"beta = {b}", [[1, 6, 5]], [[L, 6 + b, 5]], [7], beta=b)
             for b in (1, 2, 4)}  # fmt: skip
    a4, s4 = fig4_posts.collect(posts, FakeField(posts, [1, 0, 0]), runs4)
    drawing.save_data(str(tmp_path / "fig4_posts_circular"), a4, s4)
    text = _text(report.figures_section(tmp_path))
    assert "1 of the feed's 2 cells are trapped" in _line(text, "- Matches: ")
    assert "0 of the 1 cells on the aperture's streamlines are held" in _line(text, "- Differs")
    assert "A, circular posts: the cells stay in the mid-plane (centres at most 0 um" in text
    assert "- A, circular posts: beta = 1: n/a" in text  # 3 rows: too short for a fraction
    assert "- C (rule" not in text  # no design C drawn, no verdict on it


def test_the_recorded_cell_gives_the_tracker_s_own_scales():
    """paper_figures.trapping.cell_record -> report.cell_scales: the tracker's D, b, tau_p."""
    from paper_figures.trapping import cell_record
    from tracker import CellShape, Fluid

    shape, fluid = CellShape(a=0.6e-6, beta=3.0), Fluid(viscosity=1e-3)
    sc = report.cell_scales(*cell_record(shape, fluid))
    assert sc["D_um2_s"] == pytest.approx(np.mean(shape.diffusivities(fluid)) / 1e-12)
    assert sc["b_um"] == pytest.approx(1.8)
    assert sc["tau_s"] == pytest.approx(shape.translational_relaxation_times(fluid).max())
