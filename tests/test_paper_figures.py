"""The figure scripts write their data and a plot from it."""

import json

import numpy as np

from paper_figures import fig1c_beads


def test_fig1c_writes_beads_inside_the_cell(tmp_path):
    fig1c_beads.main(["--out", str(tmp_path)])
    d = json.loads((tmp_path / "fig1c_beads.json").read_text())
    x = np.asarray(d["beads_um"])
    assert x.shape == (32, 3) and d["bead_radius_um"] == 0.285
    inside = (x[:, 0] ** 2 + x[:, 2] ** 2) / d["a_um"] ** 2 + x[:, 1] ** 2 / d["b_um"] ** 2
    assert np.all(inside < 1.0)
    assert 0 < d["union_volume_um3"] < d["ellipsoid_volume_um3"]
    assert (tmp_path / "fig1c_beads.png").stat().st_size > 10_000


def test_fig2_records_standing_none_and_lying(tmp_path):
    from paper_figures import fig2_contacts

    fig2_contacts.main(["--out", str(tmp_path)])
    d = json.loads((tmp_path / "fig2_contacts.json").read_text())
    modes = [c["mode"] for c in d["cases"]]
    assert modes == ["standing", "moving", "lying"]
    a = d["a_um"]
    gaps = [c["gap_um"] for c in d["cases"]]  # the spheroid's exact gap: what walls see
    assert gaps[0] >= -1e-4 * a and gaps[2] >= -1e-4 * a  # touching (contact_tol), not in
    assert gaps[0] <= 1e-4 * a and gaps[2] <= 1e-4 * a and gaps[1] > a
    assert all(np.isfinite(c["min_bead_gap_um"]) for c in d["cases"])
    standing_axis = np.asarray(d["cases"][0]["axis"])
    assert abs(standing_axis[2]) > 0.5  # a standing cell points into the wall
    assert (tmp_path / "fig2_contacts.png").stat().st_size > 10_000
