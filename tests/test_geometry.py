import json
import math

import numpy as np
import pytest

from flowfem.errors import GeometryError, ParameterError
from flowfem.geometry import (
    UM,
    Circle,
    Ellipse,
    Layout,
    Polygon,
    Port,
    Rectangle,
    SieveTrapParams,
    post_array,
    sieve_trap,
    straight_channel,
)


def test_shape_contains_and_bbox():
    c = Circle(1.0, 2.0, 0.5)
    assert c.contains([[1.0, 2.4], [1.0, 2.6]]).tolist() == [True, False]
    e = Ellipse(0.0, 0.0, 2.0, 1.0, math.pi / 2)  # long axis along y after rotation
    assert e.contains([[0.0, 1.9], [1.5, 0.0]]).tolist() == [True, False]
    np.testing.assert_allclose(e.bbox(), (-1, -2, 1, 2), atol=1e-12)
    p = Polygon(((0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)))  # an L
    assert p.contains([[0.5, 1.5], [1.5, 1.5], [1.5, 0.5]]).tolist() == [True, False, True]
    u = Rectangle(0, 0, 1, 1) | Circle(2, 0.5, 0.5)
    assert u.contains([[1.9, 0.5], [1.2, 0.9]]).tolist() == [True, False]
    d = Rectangle(0, 0, 4, 4) - Circle(2, 2, 1)
    assert d.contains([[2, 2], [0.5, 0.5]]).tolist() == [False, True]
    # area of the difference: 16 - pi, to the grid estimate's accuracy (~1/n)
    assert abs(d.area(n=800) - (16 - math.pi)) < 0.02


def test_post_array_layout_geometry():
    lay = post_array(post_diameter=8 * UM, gap=4 * UM, row_shift=0.1, n_rows=10, n_posts=3)
    lam = lay.params["lateral_period"]
    assert lam == pytest.approx(12 * UM)
    cs = np.array(lay.params["centres"])
    # row i is shifted by i * eps * lambda (mod lambda): check the first post of each row
    for i in range(10):
        row = cs[np.isclose(cs[:, 0], cs[:, 0].min() + i * lay.params["row_period"])]
        frac = (row[:, 1] / lam - 0.5) % 1.0
        assert np.allclose(frac, (i * 0.1) % 1.0, atol=1e-9)
    # no gap narrower than G between a post and a side wall: whatever blocks the fluid just
    # under one gap from a wall also blocks it at the wall (posts near a wall are bridged)
    W = 3 * lam
    x = np.linspace(0, lay.bbox()[2], 20001)
    for y_near, y_wall in ((3.9 * UM, 1e-3 * UM), (W - 3.9 * UM, W - 1e-3 * UM)):
        near = ~lay.fluid_contains(np.column_stack([x, np.full_like(x, y_near)]))
        wall = ~lay.fluid_contains(np.column_stack([x, np.full_like(x, y_wall)]))
        assert near.any() and not np.any(near & ~wall)
    # min gap: within a row G, between rows the diagonal distance is larger
    assert lay.min_gap == pytest.approx(4 * UM)  # the in-row gap G
    json.dumps(lay.describe())


def test_sieve_layout_has_single_aperture():
    lay = sieve_trap(aperture_width=0.8 * UM)
    fam = {o.family for o in lay.obstacles}
    assert fam == {"sieve"}
    # scan across the bar at its centre line: fluid only inside the aperture
    xc, yc = lay.params["sieve_center"]
    x = np.linspace(xc - 14 * UM, xc + 14 * UM, 5601)
    fluid = lay.fluid_contains(np.column_stack([x, np.full_like(x, yc)]))
    runs = np.flatnonzero(np.diff(fluid.astype(int)))
    assert len(runs) == 2  # one fluid run inside the bar: the aperture
    width = x[runs[1]] - x[runs[0]]
    assert width == pytest.approx(0.8 * UM, abs=2 * (x[1] - x[0]))
    assert lay.min_gap == pytest.approx(0.8 * UM)


def test_sieve_mouth_zones_sit_on_the_channels_re_entrant_corners():
    """``mouth_size``: one zone of that size and radius on each vertical edge where a
    channel's side wall meets the chamber: on the channel's side wall and on the chamber's
    rim, with the fluid's angle round it 270 deg less the rim's slope there, asin(w / 2R)
    (263 deg here: a re-entrant corner)."""
    R, w = 80 * UM, 20 * UM
    plain = sieve_trap(chamber_radius=R, channel_width=w)
    lay = sieve_trap(chamber_radius=R, channel_width=w, mouth_size=1 * UM)
    assert lay.refine[: len(plain.refine)] == plain.refine
    mouths = lay.refine[len(plain.refine) :]
    assert len(mouths) == 4
    assert lay.params["mouth_size"] == 1 * UM and plain.params["mouth_size"] is None
    s = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    for z in mouths:
        assert (z.size, z.radius) == (1 * UM, 1 * UM)
        assert abs(z.x) == pytest.approx(w / 2, rel=1e-12)
        assert np.hypot(z.x, z.y) == pytest.approx(R, rel=1e-12)
        ring = np.column_stack([z.x + 0.1 * UM * np.cos(s), z.y + 0.1 * UM * np.sin(s)])
        angle = 1.5 * np.pi - np.arcsin(w / (2 * R))
        assert lay.fluid_contains(ring).mean() == pytest.approx(angle / (2 * np.pi), abs=2 / 720)
    assert {(np.sign(z.x), np.sign(z.y)) for z in mouths} == {(1, 1), (-1, 1), (1, -1), (-1, -1)}


def test_sieve_stream_zones_cover_the_inlet_channel_its_jet_and_the_sieve_opening():
    """``stream_size``: three zones of that size, over the inlet channel, the chamber just
    inside its mouth and the chamber just above the sieve's opening (between its arms)."""
    lay = sieve_trap(stream_size=2.5 * UM)
    plain = sieve_trap()
    zones = lay.refine[len(plain.refine) :]
    assert [z.size for z in zones] == [2.5 * UM] * 3 and lay.params["stream_size"] == 2.5 * UM
    p = lay.params_of(SieveTrapParams)
    ym = p.mouth_y
    tips = p.sieve_center[1] - p.wall_thickness / 2 + p.sieve_depth

    def covered(x, y):
        return any(np.hypot(x - z.x, y - z.y) <= z.radius for z in zones)

    # the channel's axis from the inlet port to the mouth, on into the chamber, and the
    # chamber's axis down to the arms' tips: within a zone but for stretches shorter than
    # one element of the zones' size (graded from both sides)
    y = np.arange(ym + 0.95 * p.channel_length, tips, -0.05 * UM)
    out = np.array([not covered(0.0, v) for v in y])
    assert not out[0] and not out[-1]
    edges = np.flatnonzero(np.diff(out.astype(int)))
    gaps = np.abs(y[edges[1::2]] - y[edges[::2]])
    assert len(gaps) <= 1 and (gaps < 2.5 * UM).all(), gaps / UM
    assert lay.fluid_contains(np.array([[z.x, z.y] for z in zones])).all()


@pytest.mark.parametrize(
    "make, name",
    [
        (lambda: straight_channel(-1e-6, 80 * UM, 20 * UM), "length"),
        (lambda: straight_channel(200 * UM, 80 * UM, 0.0), "height"),
        (lambda: Circle(0, 0, -1e-6), "radius"),
        (lambda: Ellipse(0, 0, 1e-6, 0.0), "ry"),
        (lambda: Polygon(((0, 0), (1, 0))), "Polygon vertices"),
        (lambda: Polygon(((0, 0), (1, 1), (1, 0), (0, 1))), "Polygon vertices"),  # bow tie
        (lambda: post_array(post_diameter=8 * UM, lateral_period=6 * UM), "lateral_period"),
        (lambda: post_array(post_diameter=8 * UM, row_period=8 * UM), "row_period"),
        (lambda: post_array(gap=0.0), "gap"),
        (lambda: post_array(row_shift=1.5), "row_shift"),
        (lambda: post_array(n_rows=0), "n_rows"),
        (lambda: post_array(post_diameter=None), "post_diameter"),
        (lambda: sieve_trap(aperture_width=40 * UM), "aperture_width"),
        (lambda: sieve_trap(aperture_offset=20 * UM), "aperture_offset"),
        (lambda: sieve_trap(sieve_width=200 * UM), "sieve"),
        (lambda: sieve_trap(channel_width=200 * UM), "channel_width"),
        (lambda: sieve_trap(mouth_size=0.0), "mouth_size"),
        (lambda: sieve_trap(stream_size=-1 * UM), "stream_size"),
        (lambda: Layout(Rectangle(0, 0, 1, 1), 1.0, inlets=(), outlets=()), "inlets"),
        (
            lambda: Layout(
                Rectangle(0, 0, 1, 1),
                1.0,
                inlets=(Port("a", (0, 0), (0, 1)),),
                outlets=(Port("a", (1, 0), (1, 1)),),
            ),
            "port names",
        ),
    ],
)
def test_bad_geometry_input_names_parameter(make, name):
    with pytest.raises(ParameterError) as err:
        make()
    assert name in str(err.value)
    assert "must be" in str(err.value)


def test_geometry_error_is_parameter_error():
    assert issubclass(GeometryError, ParameterError)
