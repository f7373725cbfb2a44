"""The layout builders' typed parameter records (``Layout.spec``) and the run planner's
chunking rule (:mod:`cases.plan`)."""

import numpy as np
import pytest

from cases import load_case
from cases.plan import Chunk, chunks_of, selected_shapes
from flowfem.errors import ParameterError
from flowfem.geometry import (
    UM,
    PostArrayParams,
    SieveTrapParams,
    StraightChannelParams,
    post_array,
    sieve_trap,
    straight_channel,
)


@pytest.mark.parametrize(
    "layout, kind",
    [
        (straight_channel(60 * UM, 16 * UM, 8 * UM), StraightChannelParams),
        (sieve_trap(aperture_offset=1 * UM), SieveTrapParams),
        (post_array(n_rows=3, n_posts=2), PostArrayParams),
    ],
)
def test_each_builder_attaches_its_record_and_params_is_the_same_dict(layout, kind):
    spec = layout.params_of(kind)
    assert spec is layout.spec
    assert layout.params == spec.as_dict()
    other = PostArrayParams if kind is not PostArrayParams else SieveTrapParams
    with pytest.raises(ParameterError, match=f"a {other.builder} layout"):
        layout.params_of(other)


def test_post_array_record_derived_quantities():
    lay = post_array(post_diameter=8 * UM, gap=4 * UM, row_shift=0.25, n_rows=4, n_posts=3)
    p = lay.params_of(PostArrayParams)
    assert p.width == pytest.approx(lay.bbox()[3])
    assert p.bump == pytest.approx(0.25 * 12 * UM)
    np.testing.assert_allclose(p.row_centres() - p.row_starts(), 0.5 * p.row_period)
    np.testing.assert_allclose(p.row_offsets(), [0, 3 * UM, 6 * UM, 9 * UM])
    assert isinstance(lay.params["centres"], list) and len(p.centres) == len(lay.obstacles)


def test_sieve_record_aperture():
    p = sieve_trap(aperture_offset=2 * UM, sieve_center=(1 * UM, -3 * UM)).spec
    assert p.aperture_x == pytest.approx(3 * UM)


def test_drawing_record():
    from flowfem.cad.files import DrawingParams

    lay = load_case("drawn_posts").layout()
    d = lay.params_of(DrawingParams)
    assert d.source == "drawn_posts.dxf" and d.report is lay.params["import"]
    assert d.as_dict() == lay.params


def test_chunks_cover_the_cells_once():
    assert chunks_of(5, 2) == (Chunk(0, 2), Chunk(2, 4), Chunk(4, 5))
    assert chunks_of(4, 4) == (Chunk(0, 4),)
    case = load_case("posts_circular")
    labels = [lab for lab, _ in case.shapes()]
    assert [i for i, _, _ in selected_shapes(case, labels[1:2])] == [1]
    with pytest.raises(ParameterError, match="groups"):
        selected_shapes(case, ["no such group"])
