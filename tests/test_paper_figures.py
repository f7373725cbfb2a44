"""The figure scripts write their data and a plot from it."""

import json

import numpy as np
from helpers import capture_figures, pixel_at, saved_figure
from matplotlib.patches import Circle, Ellipse

from paper_figures import fig1c_beads

# tab:blue (what the beads are drawn in), RGB
BLUE = np.array([0x1F, 0x77, 0xB4]) / 255


def _bead_pixels_are_blue(fig, img, ax, centres, radius, inside, alpha):
    """Each bead shows in the PNG: blue over the white axes at a point 0.6 radius from its
    centre towards ``inside`` (a point inside the cell: clear of the cell's outline, and of
    a marker at the centre). One layer of tab:blue at ``alpha`` over white has blue - red =
    alpha (0.71 - 0.12); overlaps only add to it; half of that allows for antialiasing."""
    for c in centres:
        v = np.asarray(inside, float) - c
        r, _, b = pixel_at(fig, img, ax, *(c + 0.6 * radius * v / np.linalg.norm(v)))
        assert b - r > 0.5 * alpha * (BLUE[2] - BLUE[0]), (c, r, b)


def test_fig1c_writes_beads_inside_the_cell(tmp_path, monkeypatch):
    saved = capture_figures(monkeypatch)
    fig1c_beads.main(["--out", str(tmp_path)])
    d = json.loads((tmp_path / "fig1c_beads.json").read_text())
    x = np.asarray(d["beads_um"])
    assert x.shape == (32, 3) and d["bead_radius_um"] == 0.285
    inside = (x[:, 0] ** 2 + x[:, 2] ** 2) / d["a_um"] ** 2 + x[:, 1] ** 2 / d["b_um"] ** 2
    assert np.all(inside < 1.0)
    assert 0 < d["union_volume_um3"] < d["ellipsoid_volume_um3"]
    # the figure draws these beads: in the x1-x2 and x3-x2 planes, each a circle of the
    # bead radius at its centre, inside the cell's outline (2a x 2b)
    fig, img = saved_figure(saved, "fig1c_beads.png")
    assert len(fig.axes) == 2
    for ax, (i, j) in zip(fig.axes, ((0, 1), (2, 1)), strict=True):
        circles = [p for p in ax.patches if isinstance(p, Circle)]
        np.testing.assert_allclose([c.center for c in circles], x[:, [i, j]])
        assert all(c.radius == d["bead_radius_um"] for c in circles)
        (cell,) = [p for p in ax.patches if type(p) is Ellipse]  # (a Circle is one too)
        assert (cell.width, cell.height) == (2 * d["a_um"], 2 * d["b_um"])
        _bead_pixels_are_blue(fig, img, ax, x[:, [i, j]], d["bead_radius_um"], (0, 0), 0.35)
        # and nothing but the white background in the axes' corner, outside the cell
        x0, x1 = ax.get_xlim()
        y0, y1 = ax.get_ylim()
        assert np.all(pixel_at(fig, img, ax, x0 + 0.03 * (x1 - x0), y1 - 0.03 * (y1 - y0)) > 0.95)


def test_fig2_records_standing_none_and_lying(tmp_path, monkeypatch):
    from paper_figures import fig2_contacts

    saved = capture_figures(monkeypatch)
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
    # one panel a case, in the x-z plane: the case's beads as circles at their centres
    # (drawn blue in the PNG), the wall z < 0 shaded grey 0.75
    fig, img = saved_figure(saved, "fig2_contacts.png")
    assert len(fig.axes) == 3
    for ax, c in zip(fig.axes, d["cases"], strict=True):
        beads = np.asarray(c["beads_um"])[:, [0, 2]]
        circles = [p for p in ax.patches if isinstance(p, Circle)]
        np.testing.assert_allclose([p.center for p in circles], beads)
        centre = np.asarray(c["centre_um"])[[0, 2]]
        above = beads[beads[:, 1] > d["bead_radius_um"]]  # not under the wall's shading
        _bead_pixels_are_blue(fig, img, ax, above, d["bead_radius_um"], centre, 0.25)
        x0 = ax.get_xlim()[0] + 0.1
        np.testing.assert_allclose(pixel_at(fig, img, ax, x0, -0.25), 0.75, atol=0.02)
        assert np.all(pixel_at(fig, img, ax, x0, 3.8) > 0.95)  # white above, away from it
