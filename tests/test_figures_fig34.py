"""Fig. 3, Fig. 4 and the movies: the drawing helpers, and plotting from synthetic data files."""

import json

import numpy as np
import pytest
from helpers import capture_figures, pixel_at, saved_figure

from cases import GroupRun
from flowfem.geometry import post_array, sieve_trap
from paper_figures import drawing, fig3_sieve, fig4_posts, movies
from tracker import CellShape, Result

UM = 1e-6


class FakeField:
    """A plug flow of 1 mm/s along ``direction``, NaN outside the layout's fluid."""

    def __init__(self, layout, direction):
        self.layout, self.u = layout, np.asarray(direction, float) * 1e-3

    def velocity(self, pts):
        pts = np.asarray(pts, float)
        out = np.tile(self.u, (len(pts), 1))
        out[~self.layout.fluid_contains(pts[:, :2])] = np.nan
        return out


def fake_run(label, start, end, status, beta=4.0, n_t=30):
    """Cells moving on straight lines ``start -> end`` (um); NaN after a stopped cell stops."""
    start, end = np.asarray(start, float) * UM, np.asarray(end, float) * UM
    n = len(start)
    t = np.linspace(0, 0.06, n_t)
    s = np.linspace(0, 1, n_t)[None, :, None]
    pos = start[:, None] + s * (end - start)[:, None]
    axis = (end - start) / np.linalg.norm(end - start, axis=1)[:, None]
    ori = np.repeat(axis[:, None], n_t, axis=1)
    vel = np.gradient(pos, t, axis=1)
    stop = np.asarray(status) != 1
    pos[stop, -5:] = vel[stop, -5:] = ori[stop, -5:] = np.nan
    res = Result(
        t=t,
        position=pos,
        velocity=vel,
        orientation=ori,
        quaternion=np.zeros((n, n_t, 4)),
        angular_velocity=np.zeros((n, n_t, 3)),
        status=np.asarray(status),
        t_final=np.full(n, t[-1]),
        final_position=pos[:, -6] if stop.any() else pos[:, -1],
        final_orientation=axis,
        contact=np.zeros((n, n_t), np.int8),
    )
    return GroupRun(label, CellShape(a=0.5 * UM, beta=beta), res, start, 0.0)


@pytest.mark.parametrize("n", [49, 97])
def test_outline_spans_2b_along_an_in_plane_axis_and_2a_for_a_vertical_one(n):
    a, b = 0.5, 2.0
    flat = drawing.outline_xy([1.0, 2.0, 3.0], [1.0, 0.0, 0.0], a, b, n=n)
    assert flat.shape == (n, 2)
    np.testing.assert_allclose(np.ptp(flat, axis=0), [2 * b, 2 * a], rtol=1e-12)
    np.testing.assert_allclose(flat.mean(axis=0), [1.0, 2.0], atol=0.05)
    up = drawing.outline_xy([0, 0, 0], [0.0, 0.0, 1.0], a, b, n=n)
    np.testing.assert_allclose(np.ptp(up, axis=0), [2 * a, 2 * a], rtol=1e-12)
    # tilted 30 deg out of the plane, along y: projected semi-axis sqrt(b^2 c^2 + a^2 s^2)
    c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
    tilt = drawing.outline_xy(np.zeros((2, 3)), np.tile([0, c, s], (2, 1)), a, b, n=n)
    assert tilt.shape == (2, n, 2)
    np.testing.assert_allclose(np.ptp(tilt[0], axis=0), [2 * a, 2 * np.hypot(b * c, a * s)])
    side = drawing.outline_xy([0, 0, 5.0], [0.0, 0.0, 1.0], a, b, n=n, plane=(0, 2))
    np.testing.assert_allclose(np.ptp(side, axis=0), [2 * a, 2 * b], rtol=1e-12)


def test_layout_edges_follow_the_true_boundary_and_leave_ports_open():
    lay = sieve_trap()
    p = drawing.layout_polygons(lay)
    wall = p["wall"][np.isfinite(p["wall"][:, 0])]
    R, w = 80.0, 20.0
    # no edge of the union inside the chamber (the circle / channel junctions are removed)
    assert np.hypot(wall[:, 0], wall[:, 1]).min() > R - 0.05
    # nothing drawn across the inlet and outlet
    assert not np.any(
        (np.abs(np.abs(wall[:, 1]) - 120.0) < 1e-6) & (np.abs(wall[:, 0]) < w / 2 - 0.3)
    )
    assert len(drawing.unpack(p["ports"])) == 2
    assert len(drawing.unpack(p["obstacle_fill"])) == 2
    packed = drawing.pack([np.zeros((3, 2)), np.ones((4, 2))])
    assert [len(q) for q in drawing.unpack(packed)] == [3, 4]


def test_speed_grid_is_nan_in_solids_and_in_mm_s():
    lay = post_array(n_rows=2, n_posts=2)
    g = drawing.speed_grid(FakeField(lay, [1, 0, 0]), lay, step=1 * UM)
    assert g["speed"].shape == (len(g["y"]), len(g["x"]))
    assert np.nanmax(g["speed"]) == pytest.approx(1.0)
    assert 0.1 < np.isnan(g["speed"]).mean() < 0.6  # the posts


def _drawn_paths(ax):
    """The (x, y) data of the lines drawn in ``ax``."""
    return [np.asarray(line.get_xydata(), float) for line in ax.get_lines()]


def _has_path(ax, xy):
    return any(p.shape == xy.shape and np.allclose(p, xy, equal_nan=True) for p in _drawn_paths(ax))


def test_fig3_plots_from_its_data_file(tmp_path, monkeypatch):
    lay = sieve_trap()
    runs = {
        "E. coli": fake_run(
            "E. coli", [[-30, 110, 10], [30, 110, 10]], [[-30, -110, 10], [2, 1, 10]], [7, 6]
        )
    }
    aimed = [fake_run("E. coli", [[0, 110, 10]], [[0, 20, 10]], [1])]
    arrays, summary = fig3_sieve.collect(
        lay, FakeField(lay, [0, -1, 0]), runs, every=2, aimed=aimed
    )
    assert arrays["lapse_pos"].shape == (3, 15, 3) and arrays["zspeed"].shape == (301, 401)
    drawing.save_data(str(tmp_path / "fig3_sieve"), arrays, summary)
    saved = capture_figures(monkeypatch)
    fig3_sieve.main(["--out", str(tmp_path), "--plot-only"])
    s = json.loads((tmp_path / "fig3_sieve.json").read_text())
    assert s["deposited"] == 1 and s["status_counts"] == {"exited": 1, "deposited": 1}
    assert s["aimed_status"] == ["done"]
    # the figure draws what the data file holds: in the chamber and the zoom, every cell's
    # path; the deposited cell's final position marked with a red X (red in the PNG)
    fig, img = saved_figure(saved, "fig3_sieve.png")
    d = dict(np.load(tmp_path / "fig3_sieve.npz"))
    chamber, zoom = fig.axes[:2]
    for ax in (chamber, zoom):
        for path in d["path"]:
            assert _has_path(ax, path[:, :2].astype(float))
    dep = d["final_pos"][d["status"] == 6]
    assert len(dep) == 1 and _has_path(chamber, dep[:, :2])
    r, g, b = pixel_at(fig, img, chamber, *dep[0, :2])
    assert r > 0.8 and g < 0.3 and b < 0.3, (r, g, b)


def test_fig4_and_movie_from_data_files(tmp_path, monkeypatch):
    lay = post_array(n_rows=3, n_posts=2, inlet_length=10 * UM, outlet_length=10 * UM)
    L = lay.bbox()[2] / UM
    runs = {
        f"beta = {b}": fake_run(
            f"beta = {b}", [[1, 6, 5], [1, 9, 4]], [[L, 6 + b, 5], [L, 9, 6]], [7, 7], beta=b
        )
        for b in (1, 2, 4)
    }
    names = fig4_posts.CASES[:2]
    for name in names:
        arrays, summary = fig4_posts.collect(
            lay, FakeField(lay, [1, 0, 0]), runs, {"figure": "Fig. 4A"}
        )
        drawing.save_data(str(tmp_path / f"fig4_{name}"), arrays, summary)
    assert arrays["pos"].shape == (6, 30, 3) and list(arrays["labels"]) == list(runs)
    saved = capture_figures(monkeypatch)
    fig4_posts.main(["--out", str(tmp_path), "--plot-only", "--cases", *names])
    # each design's figure (and the combined one, a row a design) draws every cell's path
    # in its top view (x, y) and its side view (x, z), in the colour of its group
    for png, rows in [(f"fig4_{n}.png", [n]) for n in names] + [("fig4_posts.png", names)]:
        fig, img = saved_figure(saved, png)
        tops = [ax for ax in fig.axes if "top view" in ax.get_title(loc="left")]
        sides = [ax for ax in fig.axes if ax.get_title().startswith("side view")]
        assert len(tops) == len(sides) == len(rows)
        for top, side, name in zip(tops, sides, rows, strict=True):
            d = dict(np.load(tmp_path / f"fig4_{name}.npz"))
            for p, g in zip(d["pos"], d["group"], strict=True):
                assert _has_path(side, p[:, [0, 2]])
                colours = [
                    ln.get_color()
                    for ln in top.get_lines()
                    if ln.get_xydata().shape == p[:, :2].shape
                    and np.allclose(ln.get_xydata(), p[:, :2], equal_nan=True)
                ]  # (cells of different groups may share a path)
                assert fig4_posts.COLOURS[g % len(fig4_posts.COLOURS)] in colours
    idx = movies.frame_indices(arrays["pos"], max_frames=8)
    assert len(idx) == 8 and idx[-1] == 24  # the last save with a cell still moving
    out = movies.make_movie(
        str(tmp_path / f"fig4_{names[0]}.npz"), str(tmp_path / "m"), max_frames=8, dpi=40
    )
    from PIL import Image

    with Image.open(out[0]) as im:
        assert im.format == "GIF" and im.n_frames == 8
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB"), float))
    # the cells move between frames: the first and last frames differ, and each frame has
    # more than the background in it
    assert np.abs(frames[0] - frames[-1]).max() > 0
    assert all(f.std() > 0 for f in frames)
