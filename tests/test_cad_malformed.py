"""Malformed mask drawings: each is written here with ezdxf or gdstk and must be refused by
``read_layout`` with a :class:`CadError` (or a ``ParameterError`` for a bad argument) whose
message names the entity (DXF type and handle, GDS element) or the layer, and the rule it
breaks; plus the healing that is not a refusal (slivers dropped, near vertices merged)."""

from __future__ import annotations

import re

import pytest

ezdxf = pytest.importorskip("ezdxf")
gdstk = pytest.importorskip("gdstk")
pytest.importorskip("shapely")

from flowfem.cad import CadError, LayerMap, read_layout  # noqa: E402
from flowfem.errors import GeometryError, ParameterError  # noqa: E402
from flowfem.geometry import Layout, Rectangle  # noqa: E402

LAYERS = LayerMap("CHANNEL", {"post": "POSTS"}, "INLET", "OUTLET")
GDS_LAYERS = LayerMap("1/0", {"post": "2/0"}, "10/0", "11/0")
HEIGHT = 10e-6
RECT = [(0, 0), (100, 0), (100, 40), (0, 40)]


def on(layer: str) -> dict:
    return {"layer": layer}


def base_dxf(*, outline=True, post=True, inlet=True, outlet=True):
    """The valid drawing (um): channel 100 x 40, a post r = 5 at (50, 20), ports at x = 0, 100.
    Returns (doc, modelspace) for a test to add or leave out entities."""
    doc = ezdxf.new("R2010")
    doc.header["$INSUNITS"] = 13
    msp = doc.modelspace()
    if outline:
        msp.add_lwpolyline(RECT, close=True, dxfattribs=on("CHANNEL"))
    if post:
        msp.add_circle((50, 20), 5, dxfattribs=on("POSTS"))
    if inlet:
        msp.add_line((0, 0), (0, 40), dxfattribs=on("INLET"))
    if outlet:
        msp.add_line((100, 0), (100, 40), dxfattribs=on("OUTLET"))
    return doc, msp


def base_gds(*, post=True, inlet=True):
    """The same drawing as GDSII (user unit 1 um, 1 nm grid): layers 1/0, 2/0, 10/0, 11/0."""
    lib = gdstk.Library(unit=1e-6, precision=1e-9)
    top = lib.new_cell("TOP")
    top.add(gdstk.rectangle((0, 0), (100, 40), layer=1, datatype=0))
    if post:
        top.add(gdstk.ellipse((50, 20), 5, tolerance=1e-3, layer=2, datatype=0))
    if inlet:
        top.add(gdstk.FlexPath([(0, 0), (0, 40)], 1.0, layer=10, datatype=0, simple_path=True))
    top.add(gdstk.FlexPath([(100, 0), (100, 40)], 1.0, layer=11, datatype=0, simple_path=True))
    return lib, top


def save(doc, tmp_path, name="device.dxf"):
    path = tmp_path / name
    doc.saveas(path)
    return path


def save_gds(lib, tmp_path, name="device.gds"):
    path = tmp_path / name
    lib.write_gds(path)
    return path


def read(path, layers=LAYERS, **kw):
    return read_layout(path, layers, height=HEIGHT, **kw)


def tag(e) -> str:
    """How a message names a DXF entity: its type and handle."""
    return f"{e.dxftype()} #{e.dxf.handle}"


def refused(path, match, layers=LAYERS, **kw) -> CadError:
    with pytest.raises(CadError, match=match) as info:
        read(path, layers, **kw)
    err = info.value
    assert isinstance(err, GeometryError) and isinstance(err, ValueError)
    assert str(path) in str(err), "the message names the file"
    assert err.rule in str(err)
    return err


# --- the valid base drawings (so each refusal below is the perturbation's doing) ---------


def test_base_drawings_read(tmp_path):
    doc, _ = base_dxf()
    layout = read(save(doc, tmp_path))
    assert isinstance(layout, Layout) and len(layout.obstacles) == 1
    assert [p.name for p in layout.inlets] == ["inlet"]
    assert layout.params["import"]["warnings"] == []
    lib, _ = base_gds()
    layout = read(save_gds(lib, tmp_path), GDS_LAYERS)
    assert len(layout.obstacles) == 1 and [p.name for p in layout.outlets] == ["outlet"]


# --- contours ----------------------------------------------------------------------------


def test_open_outline_of_lines(tmp_path):
    doc, msp = base_dxf(outline=False)
    lines = [
        msp.add_line(a, b, dxfattribs=on("CHANNEL"))
        for a, b in [((0, 0), (100, 0)), ((100, 0), (100, 40)), ((100, 40), (0, 40))]
    ]
    err = refused(
        save(doc, tmp_path),
        r"loop of LINE #\w+, LINE #\w+, LINE #\w+ on layer 'CHANNEL' at \(0, 40\) um: "
        r"must be a closed contour \(its ends are \(0, 0\) um and \(0, 40\) um, no other piece",
    )
    assert all(tag(e) in str(err) for e in lines)
    assert err.layer == "CHANNEL"


def test_open_polyline_post(tmp_path):
    doc, msp = base_dxf(post=False)
    e = msp.add_lwpolyline([(45, 15), (55, 15), (55, 25), (45, 25)], dxfattribs=on("POSTS"))
    refused(
        save(doc, tmp_path),
        re.escape(f"{tag(e)} on layer 'POSTS' at (45, 25) um: must be a closed contour"),
    )


def test_bow_tie_post_dxf(tmp_path):
    # symmetric: its shoelace area is zero, yet it is a crossing contour, not a sliver
    doc, msp = base_dxf(post=False)
    e = msp.add_lwpolyline(
        [(45, 15), (55, 25), (55, 15), (45, 25)], close=True, dxfattribs=on("POSTS")
    )
    err = refused(
        save(doc, tmp_path),
        re.escape(
            f"{tag(e)} on layer 'POSTS' at (50, 20) um: must be a simple contour "
            "(it crosses itself)"
        ),
    )
    assert err.where == pytest.approx((50e-6, 20e-6))


def test_bow_tie_post_gds(tmp_path):
    lib, top = base_gds(post=False)
    top.add(gdstk.Polygon([(45, 15), (55, 25), (55, 15), (45, 25)], layer=2, datatype=0))
    refused(
        save_gds(lib, tmp_path),
        r"polygon \d+ of cell 'TOP' on layer '2/0' at \([\d.]+, [\d.]+\) um: "
        r"must be a simple contour \(it crosses itself\)",
        GDS_LAYERS,
    )


@pytest.mark.parametrize("layer", [1, 2], ids=["outline", "obstacle"])
def test_zero_width_gds_path(tmp_path, layer):
    lib, top = base_gds()
    spine = [(0, 40), (100, 40)] if layer == 1 else [(40, 10), (60, 10)]
    top.add(gdstk.FlexPath(spine, 0, layer=layer, datatype=0, simple_path=True))
    x, y = spine[0]
    refused(
        save_gds(lib, tmp_path),
        rf"path \d+ of cell 'TOP' on layer '{layer}/0' at \({x}, {y}\) um: "
        r"must be a path of non-zero width on a geometry layer",
        GDS_LAYERS,
    )


def test_zero_width_gds_path_is_a_port_marker(tmp_path):
    # on a port layer only the spine counts: width 0 is fine there
    lib, top = base_gds(inlet=False)
    top.add(gdstk.FlexPath([(0, 0), (0, 40)], 0, layer=10, datatype=0, simple_path=True))
    layout = read(save_gds(lib, tmp_path), GDS_LAYERS)
    assert layout.inlets[0].length == pytest.approx(40e-6)


@pytest.mark.parametrize("radius", [0.0, -3.0])
def test_circle_without_positive_radius(tmp_path, radius):
    doc, msp = base_dxf(post=False)
    e = msp.add_circle((50, 20), radius, dxfattribs=on("POSTS"))
    refused(
        save(doc, tmp_path),
        re.escape(
            f"{tag(e)} on layer 'POSTS' at (50, 20) um: must be a curve of positive "
            "radius (Circle radius"
        ),
    )


@pytest.mark.parametrize("kind", ["HATCH", "POINT"])
def test_unsupported_entity_on_geometry_layer(tmp_path, kind):
    doc, msp = base_dxf()
    if kind == "HATCH":
        e = msp.add_hatch(dxfattribs=on("POSTS"))
        e.paths.add_polyline_path([(20, 10), (30, 10), (30, 20)])
    else:
        e = msp.add_point((20, 10), dxfattribs=on("POSTS"))
    err = refused(
        save(doc, tmp_path),
        re.escape(f"{tag(e)} on layer 'POSTS': must be LINE, ARC, CIRCLE, ELLIPSE, LWPOLYLINE")
        + r".* on a geometry layer \(1 such entities on this layer\)",
    )
    assert err.entity == tag(e)


def test_unsupported_entity_on_port_layer(tmp_path):
    doc, msp = base_dxf()
    e = msp.add_point((0, 20), dxfattribs=on("INLET"))
    refused(
        save(doc, tmp_path),
        re.escape(f"{tag(e)} on layer 'INLET': must be a port marker (a line, polyline"),
    )


def test_unsupported_entity_on_unmapped_layer_is_left_out(tmp_path):
    doc, msp = base_dxf()
    msp.add_point((20, 10), dxfattribs=on("NOTES"))
    layout = read(save(doc, tmp_path))
    assert any("'NOTES'" in w for w in layout.params["import"]["warnings"])


# --- layers and units --------------------------------------------------------------------


def test_missing_layer_lists_layers_found(tmp_path):
    doc, _ = base_dxf()
    err = refused(
        save(doc, tmp_path),
        re.escape(
            "layer 'PILLARS' (the obstacle post): must be a layer of the file; it has "
            "['CHANNEL', 'INLET', 'OUTLET', 'POSTS']"
        ),
        LayerMap("CHANNEL", {"post": "PILLARS"}, "INLET", "OUTLET"),
    )
    assert "PILLARS" in err.entity
    lib, _ = base_gds()
    refused(
        save_gds(lib, tmp_path),
        re.escape(
            "layer '3/0' (the obstacle post): must be a layer of the file; it has "
            "['1/0', '10/0', '11/0', '2/0']"
        ),
        LayerMap("1/0", {"post": "3/0"}, "10/0", "11/0"),
    )


def test_unknown_units(tmp_path):
    doc, _ = base_dxf()
    doc.header["$INSUNITS"] = 0
    path = save(doc, tmp_path)
    refused(
        path,
        r"header \$INSUNITS = 0: must be a length unit: one of the codes \[.*13.*\] or "
        r"units = one of \[.*'um'.*\].* \(the file does not say its units\)",
    )
    with pytest.raises(
        ParameterError,
        match=r"units: must be one of \[.*'um'.*\] "
        r"\(got 'furlong'\)",
    ):
        read(path, units="furlong")
    assert len(read(path, units="um").obstacles) == 1  # the caller's units save it
    lib, _ = base_gds()
    with pytest.raises(ParameterError, match=r"units = 'um': must be None for GDS/OASIS"):
        read(save_gds(lib, tmp_path), GDS_LAYERS, units="um")


# --- files -------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["empty.dxf", "empty.gds"])
def test_zero_byte_file(tmp_path, name):
    path = tmp_path / name
    path.write_bytes(b"")
    refused(path, r"empty\.\w+: file: must be a drawing with content \(the file is empty\)")


def test_drawing_without_entities(tmp_path):
    doc = ezdxf.new("R2010")
    doc.header["$INSUNITS"] = 13
    refused(save(doc, tmp_path), r"drawing: must be a drawing with entities \(it has none\)")
    lib = gdstk.Library(unit=1e-6, precision=1e-9)
    lib.new_cell("TOP")
    refused(save_gds(lib, tmp_path), r"drawing: must be a drawing with entities", GDS_LAYERS)


PNG = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x00\x00\x01\x00\x00\x00\x01\x08\x02\x00\x00\x00"


@pytest.mark.parametrize(
    ("name", "content", "match"),
    [
        (
            "image.dxf",
            "png",
            r"file: must be DXF data, as its extension says \(it holds no drawing "
            r"format this reader knows\)",
        ),
        ("stream.dxf", "gds", r"file: must be DXF data, as its extension says \(it holds GDSII\)"),
        ("drawing.gds", "dxf", r"file: must be GDSII data, as its extension says \(it holds DXF\)"),
        (
            "drawing.txt",
            "dxf",
            r"file name: must be a drawing with one of the extensions "
            r"\[.*'\.dxf'.*\] \(got '\.txt'\)",
        ),
        (
            "drawing",
            "dxf",
            r"file name: must be a drawing with one of the extensions .* "
            r"\(got 'no extension'\)",
        ),
    ],
)
def test_wrong_file_type(tmp_path, name, content, match):
    if content == "png":
        data = PNG
    elif content == "gds":
        data = save_gds(base_gds()[0], tmp_path, "real.gds").read_bytes()
    else:
        data = save(base_dxf()[0], tmp_path, "real.dxf").read_bytes()
    path = tmp_path / name
    path.write_bytes(data)
    refused(path, re.escape(f"{path}: ") + match)


def test_truncated_dxf(tmp_path):
    data = save(base_dxf()[0], tmp_path, "real.dxf").read_bytes()
    path = tmp_path / "cut.dxf"
    path.write_bytes(data[: len(data) // 3] + b"\n  0\nGARBAGE\nnot a tag\n")
    refused(path, r"cut\.dxf: file: must be a readable DXF file")


def test_missing_file(tmp_path):
    refused(tmp_path / "absent.dxf", r"absent\.dxf: file: must be an existing file")


# --- obstacles ---------------------------------------------------------------------------


def test_obstacle_outside_outline(tmp_path):
    doc, msp = base_dxf()
    e = msp.add_circle((200, 20), 5, dxfattribs=on("POSTS"))
    refused(
        save(doc, tmp_path),
        re.escape(f"{tag(e)} on layer 'POSTS' at (")
        + r"\d+(\.\d+)?, [\d.]+\) um: must be an obstacle inside the outline \(it lies outside\)",
    )


def test_obstacle_crossing_outline_unless_wall_bump(tmp_path):
    doc, msp = base_dxf(post=False)
    e = msp.add_circle((50, 40), 5, dxfattribs=on("POSTS"))
    path = save(doc, tmp_path)
    err = refused(
        path,
        re.escape(f"{tag(e)} on layer 'POSTS' at (")
        + r"[\d.]+, 40\) um: must be an obstacle inside the outline \(it crosses the outline\) "
        r"\(to join it to the side wall, list 'post' in wall_bumps\)",
    )
    assert err.where[1] == pytest.approx(40e-6)
    bumps = LayerMap("CHANNEL", {"post": "POSTS"}, "INLET", "OUTLET", wall_bumps=("post",))
    layout = read(path, bumps)
    assert [o.family for o in layout.obstacles] == ["post"]


def test_obstacles_of_two_families_overlap(tmp_path):
    doc, msp = base_dxf()
    sieve = msp.add_lwpolyline(
        [(52, 10), (60, 10), (60, 30), (52, 30)], close=True, dxfattribs=on("SIEVE")
    )
    post = next(e for e in msp if e.dxftype() == "CIRCLE")
    layers = LayerMap("CHANNEL", {"post": "POSTS", "sieve": "SIEVE"}, "INLET", "OUTLET")
    refused(
        save(doc, tmp_path),
        re.escape(f"{tag(sieve)} on layer 'SIEVE' at (")
        + r"[\d.]+, [\d.]+\) um: "
        + re.escape(
            f"must be an obstacle clear of the other families' (it overlaps post "
            f"obstacle {tag(post)})"
        ),
        layers,
    )


def test_outline_of_two_regions(tmp_path):
    doc, msp = base_dxf()
    e = msp.add_lwpolyline(
        [(200, 0), (300, 0), (300, 40), (200, 40)], close=True, dxfattribs=on("CHANNEL")
    )
    refused(
        save(doc, tmp_path),
        re.escape(
            f"{tag(e)} on layer 'CHANNEL' at (200, 0) um: must be part of one connected "
            "outline (the outline layer has 2 separate regions)"
        ),
    )


# --- ports -------------------------------------------------------------------------------


def test_port_off_the_outline(tmp_path):
    doc, msp = base_dxf(inlet=False)
    e = msp.add_line((10, 5), (10, 35), dxfattribs=on("INLET"))
    refused(
        save(doc, tmp_path),
        re.escape(
            f"{tag(e)} on layer 'INLET' at (10, 20) um: must be a straight port marker "
            "on the outline's boundary (within "
        )
        + r"[\d.e-]+ um; it is 10 um off\)",
    )


@pytest.mark.parametrize("kind", ["LINE", "LWPOLYLINE"])
def test_port_of_zero_length(tmp_path, kind):
    doc, msp = base_dxf(inlet=False)
    if kind == "LINE":
        e = msp.add_line((0, 20), (0, 20), dxfattribs=on("INLET"))
    else:  # one vertex
        e = msp.add_lwpolyline([(0, 20)], dxfattribs=on("INLET"))
    refused(
        save(doc, tmp_path),
        re.escape(
            f"{tag(e)} on layer 'INLET' at (0, 20) um: must be a port marker of non-zero length"
        ),
    )


def test_port_covered_by_a_wall_bump(tmp_path):
    doc, msp = base_dxf()
    bump = msp.add_circle((0, 20), 5, dxfattribs=on("POSTS"))
    inlet = next(e for e in msp if e.dxftype() == "LINE")
    bumps = LayerMap("CHANNEL", {"post": "POSTS"}, "INLET", "OUTLET", wall_bumps="post")
    refused(
        save(doc, tmp_path),
        re.escape(
            f"{tag(inlet)} on layer 'INLET' at (0, 20) um: must be a port clear of "
            f"obstacles (post obstacle {tag(bump)} covers it)"
        ),
        bumps,
    )


def test_duplicate_port_names(tmp_path):
    doc, msp = base_dxf(inlet=False)
    first = msp.add_line((0, 0), (0, 20), dxfattribs=on("INLET"))
    second = msp.add_line((0, 20), (0, 40), dxfattribs=on("INLET"))
    for y in (10, 30):
        msp.add_text("in", dxfattribs={"layer": "INLET", "height": 2}).set_placement((2, y))
    refused(
        save(doc, tmp_path),
        re.escape(
            f"{tag(second)} on layer 'INLET' at (0, 30) um: must be a port with a name "
            f"of its own ('in' also names {tag(first)})"
        ),
    )


# --- GDS structure and arguments ---------------------------------------------------------


def test_gds_cells(tmp_path):
    lib, _ = base_gds()
    lib.new_cell("OTHER")
    path = save_gds(lib, tmp_path)
    refused(
        path,
        re.escape(
            "top cells: must be exactly one top cell, or cell = one of "
            "['TOP', 'OTHER'] (2 top cells)"
        ),
        GDS_LAYERS,
    )
    refused(
        path,
        re.escape("cell 'NOPE': must be one of the cells ['TOP', 'OTHER']"),
        GDS_LAYERS,
        cell="NOPE",
    )
    assert len(read(path, GDS_LAYERS, cell="TOP").obstacles) == 1


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"height": 0}, r"height = 0: must be a finite number > 0 m"),
        ({"merge_tol": -1e-9}, r"merge_tol = -1e-09: must be a finite number > 0 m"),
        ({"layers": {"outline": "CHANNEL"}}, r"layers = 'dict': must be a flowfem\.cad\.LayerMap"),
        ({"cell": "TOP"}, r"cell = 'TOP': must be None for DXF files"),
    ],
)
def test_bad_arguments(tmp_path, kw, match):
    path = save(base_dxf()[0], tmp_path)
    args = {"layers": LAYERS, "height": HEIGHT} | kw
    with pytest.raises(ParameterError, match=match) as info:
        read_layout(path, **args)
    assert not isinstance(info.value, CadError)


def test_bad_layer_map():
    with pytest.raises(
        ParameterError,
        match=r"layers\.wall_bumps = \['sieve'\]: must be "
        r"families of \['post'\]",
    ):
        LayerMap("CHANNEL", {"post": "POSTS"}, "INLET", "OUTLET", wall_bumps=("sieve",))
    with pytest.raises(
        ParameterError,
        match=r"layers\.inlet = 'INLET': must be a layer no "
        r"other role uses \(it is also obstacle post\)",
    ):
        LayerMap("CHANNEL", {"post": "INLET"}, "INLET", "OUTLET")


# --- healing: not refusals ---------------------------------------------------------------


def test_sliver_dropped_and_near_vertices_merged(tmp_path):
    doc, msp = base_dxf(outline=False)
    # a corner drawn twice, 1e-10 m (1e-4 um) apart: one vertex after merging (merge_tol 1 nm)
    msp.add_lwpolyline(
        [(0, 0), (100, 0), (100, 1e-4), (100, 40), (0, 40)], close=True, dxfattribs=on("CHANNEL")
    )
    sliver = msp.add_lwpolyline([(20, 10), (30, 10), (25, 10)], close=True, dxfattribs=on("POSTS"))
    dot = msp.add_circle((70, 30), 1e-4, dxfattribs=on("POSTS"))  # radius < merge_tol
    layout = read(save(doc, tmp_path))
    report = layout.params["import"]
    assert report["merged_vertices"] > 0
    o = layout.outline
    assert isinstance(o, Rectangle)
    assert (o.x0, o.y0, o.x1, o.y1) == pytest.approx((0, 0, 100e-6, 40e-6), abs=1e-15)
    warnings = report["warnings"]
    for e, at in ((sliver, "(20, 10)"), (dot, "(70, 30)")):
        assert any(
            re.search(
                re.escape(f"{tag(e)} on 'POSTS' at {at} um: zero-area or sliver contour dropped"), w
            )
            for w in warnings
        ), warnings
    assert len(layout.obstacles) == 1 and layout.obstacles[0].family == "post"
    assert [p.name for p in layout.inlets] == ["inlet"]


def test_one_vertex_closed_polyline_is_a_sliver(tmp_path):
    doc, msp = base_dxf()
    e = msp.add_lwpolyline([(20, 10)], close=True, dxfattribs=on("POSTS"))
    layout = read(save(doc, tmp_path))
    assert any(tag(e) in w and "sliver" in w for w in layout.params["import"]["warnings"])
    assert len(layout.obstacles) == 1
