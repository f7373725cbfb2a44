"""The lattice sections of the report are computed from their data: synthetic data that flip
each verdict flip the text (paper_figures.lattice_report)."""

import copy
import math

import numpy as np
from helpers import capture_figures, saved_figure

from paper_figures import lattice_report as lr


def _drawn(img) -> float:
    """Share of the PNG's pixels that are neither white nor grey: the plotted colours."""
    rgb = img[..., :3]
    return float(np.mean(rgb.max(axis=-1) - rgb.min(axis=-1) > 0.2))


def _point(dc, davis=2.0, z_last=5.0):
    d = [1.0, 2.0, 3.0]
    return {
        "gap_um": 4.0,
        "eps": 0.1,
        "height_um": 10.0,
        "periods": 3,
        "runs": [
            {"diameter_um": x, "z_end_um": [[5.0, 5.0, z_last], [5.0, 5.0, z_last]]} for x in d
        ],
        "locked": {"bump_fraction": [0.0, 0.5, 1.0], "dc_sim_um": dc, "n": [16, 16, 16]},
        "final": {"bump_fraction": [0.0, 0.0, 1.0], "dc_sim_um": math.nan, "n": [16, 16, 16]},
        "dc_davis_um": davis,
        "dc_inglis_um": 1.6,
    }


def _data(points):
    return {"grid": points, "settings": {"n_diameters": 3, "periods": 3, "elements": 6.7}}


def _row(lines, i=0):
    table = [ln for ln in lines if ln.startswith("| 4 |")]
    return [c.strip() for c in table[i].split("|")[1:-1]]


def test_the_davis_verdict_follows_the_rule(tmp_path, monkeypatch):
    saved = capture_figures(monkeypatch)
    inside = lr.critical_section(_data([_point(2.0 * 1.149)]), tmp_path)
    outside = lr.critical_section(_data([_point(2.0 * 1.151)]), tmp_path)
    assert _row(inside)[7] == "yes" and _row(outside)[7] == "no"
    assert "1 of 1 grid points" in "\n".join(inside)
    assert "0 of 1 grid points" in "\n".join(outside)
    assert _row(inside)[3] == f"{2.0 * 1.149:.2f}"  # the number printed is the data's
    # the figure plots the point's bump fractions against the diameters, with Davis and Inglis
    # (the second call's figure; both points have the same runs, Davis and Inglis)
    fig, img = saved_figure(saved[1:], "lattice_critical_diameter.png")
    p = _point(2.0)
    (ax,) = fig.axes
    curves = [np.asarray(ln.get_xydata()) for ln in ax.get_lines() if len(ln.get_xdata()) == 3]
    d = [r["diameter_um"] for r in p["runs"]]
    assert np.array_equal(curves[0], np.column_stack([d, p["locked"]["bump_fraction"]]))
    assert np.array_equal(curves[1], np.column_stack([d, p["final"]["bump_fraction"]]))
    vlines = {ln.get_xdata()[0] for ln in ax.get_lines() if len(set(ln.get_xdata())) == 1}
    assert vlines == {p["dc_davis_um"], p["dc_inglis_um"]}
    assert _drawn(img) > 1e-3


def test_the_drift_verdict_follows_the_rule(tmp_path):
    stay = lr.critical_section(_data([_point(2.0, z_last=5.9)]), tmp_path)
    left = lr.critical_section(_data([_point(2.0, z_last=8.5)]), tmp_path)
    assert _row(stay)[8] == "no"
    assert _row(left)[8] == "from period 3 (3.5 um)"


def test_design_verdicts_follow_the_intervals():
    group = {
        "n": 8,
        "first_row": 10,
        "disp_per_row_um": {"mean": 0.5, "lo": 0.1, "hi": 0.9, "n": 8},
        "modes": {"bumping": 3, "zigzag": 4, "mixed": 1, "unfinished": 0},
    }
    d = {"count": 8, "lattice_circular": {b: copy.deepcopy(group) for b in lr.BETAS}}
    text = "\n".join(lr.designs_section(d))
    assert text.count("| yes |") == 3 and "3 / 4 / 1" in text
    for b in lr.BETAS:
        d["lattice_circular"][b]["disp_per_row_um"]["lo"] = -0.1
    text = "\n".join(lr.designs_section(d))
    assert text.count("| no |") == 3 and "| yes |" not in text
    assert "from row 10 on" in text


def _group(mean, lo, hi):
    return {
        "n": 4, "first_row": 10,
        "disp_per_row_um": {"mean": mean, "lo": lo, "hi": hi, "n": 4},
        "modes": {"bumping": 4, "zigzag": 0, "mixed": 0, "unfinished": 0},
        "hist": [0, 1, 3], "hist_edges": [0.0, 0.5, 1.0, 1.5],
    }  # fmt: skip


def test_the_design_and_tilt_figures_are_drawn_from_the_data(tmp_path, monkeypatch):
    saved = capture_figures(monkeypatch)
    d = {"count": 4, "lattice_circular": {b: _group(1.2, 1.1, 1.3) for b in lr.BETAS}}
    text = "\n".join(lr.designs_section(d, tmp_path))
    assert "![lattice designs](lattice_designs.png)" in text
    t = {"count": 4, "angles_deg": [0.0, 45.0],
         "runs": {"0": {b: _group(1.0, 0.9, 1.1) for b in lr.BETAS},
                  "45": {b: _group(0.0, -0.1, 0.1) for b in lr.BETAS}}}  # fmt: skip
    text = "\n".join(lr.tilt_section(t, tmp_path))
    assert "| 45 | 0.000 [-0.100, 0.100] |" in text and "lattice_tilt.png" in text
    # designs: one histogram step line per shape, its heights the data's
    fig, img = saved_figure(saved, "lattice_designs.png")
    (ax,) = fig.axes
    steps = ax.get_lines()
    assert len(steps) == len(lr.BETAS) and _drawn(img) > 1e-3
    for ln in steps:
        assert np.array_equal(ln.get_xdata(), [0.0, 0.5, 1.0])
        assert np.array_equal(ln.get_ydata(), [0, 1, 3])
    # tilt: per shape, the means at the angles and error bars from lo to hi
    fig, img = saved_figure(saved, "lattice_tilt.png")
    (ax,) = fig.axes
    assert _drawn(img) > 1e-3
    bars = [c for c in ax.containers if hasattr(c, "lines")]
    assert len(bars) == len(lr.BETAS)
    for c in bars:
        line, _, (vbars,) = c.lines
        assert np.array_equal(line.get_xydata(), [[0.0, 1.0], [45.0, 0.0]])
        spans = [sorted(seg[:, 1]) for seg in vbars.get_segments()]
        assert np.allclose(spans, [[0.9, 1.1], [-0.1, 0.1]], rtol=0, atol=1e-15)


def test_drift_reports_the_first_period_beyond_the_threshold():
    p = _point(2.0, z_last=5.0)
    assert lr.drift(p)[0] == 0 and np.isnan(lr.drift(p)[1])
    p["runs"][1]["z_end_um"] = [[5.0, 6.5, 9.0], [5.0, 6.5, 9.0]]
    assert lr.drift(p) == (2, 1.5)


def test_sensitivity_rows_are_read_from_the_data(tmp_path):
    data = _data([_point(2.0)])
    finer = _point(2.2) | {"field": {"h_post_um": 0.4}, "tracking": {"speed_m_s": 1e-3}}
    noisy = _point(1.9) | {"field": {"h_post_um": 0.6}, "tracking": {"speed_m_s": 2.5e-3}}
    data["sensitivity"] = {"finer mesh": finer, "brownian": noisy}
    text = "\n".join(lr.critical_section(data, tmp_path))
    assert "| finer mesh (0.40 um at the post) | 2.20 | +10.0 % |" in text
    assert "| Brownian motion at 2.50 mm/s | 1.90 | -5.0 % |" in text


def test_the_report_builds_from_lattice_data_alone(tmp_path):
    """paper_figures.report with only the lattice files (whose preset is None)."""
    import json

    from paper_figures import report

    sorting = _data([_point(2.0)]) | {"wall_s": 1.0}
    designs = {"count": 4, "preset": None, "wall_s": 2.0,
               "lattice_circular": {b: _group(1.2, 1.1, 1.3) for b in lr.BETAS}}  # fmt: skip
    for name, d in (("lattice_sorting", sorting), ("lattice_designs", designs)):
        (tmp_path / f"{name}.json").write_text(json.dumps(d))
    text = report.build(tmp_path).read_text()
    assert "## Lattices: critical diameter of spheres" in text
    assert "## Lattices: the Fig. 4 designs over 100 rows" in text
    assert "Preset: default" in text


def test_the_wall_rule_comparison_follows_its_data():
    """Dc with the walls seeing the spheroid beside the bead envelope: the printed numbers are
    the data's, the counts follow the Davis rule, and the explanation follows the direction
    of the change (synthetic data flip it)."""
    beads = _data([_point(2.4)])
    smaller = lr.rules_section(_data([_point(2.1)]), beads)
    larger = lr.rules_section(_data([_point(2.6)]), beads)
    row = _row(smaller)
    assert row[3:6] == ["2.10", "2.40", f"{2.1 / 2.4:.3f}"]
    text_s, text_l = "\n".join(smaller), "\n".join(larger)
    assert "1 of 1 points with the spheroid, 0 with the beads" in text_s
    assert "0 of 1 points with the spheroid, 0 with the beads" in text_l
    assert "(smaller). Why:" in text_s and "do not show it" not in text_s
    assert "(larger)." in text_l and "do not show it" in text_l
    # the envelope's reach is computed: a sphere's 32 beads fall short of its radius
    assert 0.8 < lr.envelope_reach() < 1.0


def test_the_finite_array_critical_text_names_the_wall_rule_of_its_data(tmp_path):
    from paper_figures import report

    r = {"rows": 10, "bump_fraction": [0.0, 1.0], "dc_sim_um": 1.5, "dc_davis_um": 1.9,
         "dc_inglis_um": 1.6}  # fmt: skip
    base = {"diameters_um": [1.0, 2.0], "eps": {"0.1": r}}
    spheroid = "\n".join(report.critical_section(base | {"wall_shape": "spheroid"}, tmp_path))
    beads = "\n".join(report.critical_section(base | {"wall_shape": "beads"}, tmp_path))
    assert "true spheroid" in spheroid and "32-bead" not in spheroid
    assert f"reaches only {lr.envelope_reach():.3f}" in beads
