"""Mask drawings as layouts (issue 18): round trips of the bundled layouts through DXF, GDS
and OASIS, a DXF and a GDS drawn the way people draw them (imported, meshed, solved), the
``builder = "file"`` case through the CLI, and the SVG export."""

import math
import shutil
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from flowfem.cad import LayerMap, read_layout, samples, write_layout
from flowfem.cad.planar import primitives, to_shapely
from flowfem.geometry import UM, Circle, Ellipse, Polygon, Rectangle, post_array, sieve_trap
from flowfem.mesh import MeshSizes, build_mesh
from flowfem.stokes import solve_stokes
from tests.helpers import small_sieve

TOL = 1e-9  # m: the acceptance's geometric tolerance
Q = 1e-12  # m^3/s
COARSE = MeshSizes(h_max=5 * UM, h_obstacle=1.5 * UM)  # for speed: exactness needs no resolution

LAYOUTS = {
    "sieve": sieve_trap(),
    "posts_circular": post_array(n_rows=4, n_posts=3),
    "posts_oval": post_array(
        post_diameter=None, post_axes=(8 * UM, 4 * UM), post_angle=0.7, n_rows=4, n_posts=3
    ),
}
FORMATS = {"dxf": False, "gds": True, "oas": True}


def canonical(shape) -> tuple:
    """A primitive as comparable numbers: same geometry, same tuple (to rounding)."""
    if isinstance(shape, Circle):
        return ("circle", shape.cx, shape.cy, shape.r)
    if isinstance(shape, Ellipse):
        rx, ry, ang = shape.rx, shape.ry, shape.angle
        if ry > rx:
            rx, ry, ang = ry, rx, ang + math.pi / 2
        return ("ellipse", shape.cx, shape.cy, rx, ry, ang % math.pi)
    if isinstance(shape, Rectangle):
        return ("rectangle", shape.x0, shape.y0, shape.x1, shape.y1)
    assert isinstance(shape, Polygon)
    return ("polygon", *sorted(shape.vertices))


def assert_same_primitive(a, b, tol):
    ca, cb = canonical(a), canonical(b)
    assert ca[0] == cb[0], (a, b)
    va = np.array([v for v in ca[1:]], float).ravel()
    vb = np.array([v for v in cb[1:]], float).ravel()
    assert va.shape == vb.shape
    if ca[0] == "ellipse":  # the angle in radians: as a length, times the major semi-axis
        va[-1] *= ca[3]
        vb[-1] *= ca[3]
    assert np.abs(va - vb).max() <= tol, (a, b)


def assert_same_geometry(orig, back, tol):
    pa, pb = primitives(orig.outline), primitives(back.outline)
    assert len(pa) == len(pb)
    for a, b in zip(pa, pb, strict=True):
        assert_same_primitive(a, b, tol)
    assert len(orig.obstacles) == len(back.obstacles)
    for oa, ob in zip(orig.obstacles, back.obstacles, strict=True):
        assert oa.family == ob.family
        for a, b in zip(primitives(oa.shape), primitives(ob.shape), strict=True):
            assert_same_primitive(a, b, tol)
        ga, gb = to_shapely(oa.shape, 1e-10), to_shapely(ob.shape, 1e-10)
        assert abs(ga.area - gb.area) <= tol * ga.length
    ga, gb = to_shapely(orig.outline, 1e-10), to_shapely(back.outline, 1e-10)
    assert abs(ga.area - gb.area) <= tol * ga.length
    for kind in ("inlets", "outlets"):
        for p, q in zip(getattr(orig, kind), getattr(back, kind), strict=True):
            assert p.name == q.name
            assert max(math.dist(p.p0, q.p0), math.dist(p.p1, q.p1)) <= tol


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("name", LAYOUTS)
def test_round_trip_gives_the_same_geometry(tmp_path, name, fmt):
    lay = LAYOUTS[name]
    layers = LayerMap.for_layout(lay, gds=FORMATS[fmt])
    back = read_layout(write_layout(lay, tmp_path / f"d.{fmt}", layers), layers, height=lay.height)
    assert_same_geometry(lay, back, TOL)
    if fmt != "dxf":  # the exact-shape labels: every primitive to the last bit
        assert back.outline == lay.outline and back.obstacles == lay.obstacles
        assert back.params["import"]["exact_shapes"] > 0
    assert back.params["sha256"] and back.params["format"] == fmt
    # the measured smallest gap is the builders' (their posts' gap, the sieve's aperture)
    assert back.min_gap == pytest.approx(lay.min_gap, abs=TOL)


def test_round_trip_mesh_defaults_are_the_builders(tmp_path):
    """What the import measures sets the mesh as the builders do: the aperture's refine zone
    at its centre, the size next to posts from their gap, next to the sieve from its wall."""
    for lay in (LAYOUTS["sieve"], LAYOUTS["posts_circular"]):
        back = read_layout(
            write_layout(lay, tmp_path / "d.dxf"), LayerMap.for_layout(lay), height=lay.height
        )
        sizes = MeshSizes(h_max=lay.height / 4)
        assert sizes.resolve(back) == sizes.resolve(lay)
        assert back.refine == lay.refine
    rep = back.params["import"]
    assert rep["min_feature_um"] == pytest.approx(8.0, abs=2e-3)  # the post's diameter


@pytest.fixture(scope="module")
def solved_pairs(tmp_path_factory):
    """Small post array and sieve: solved as built and after a DXF / GDS round trip (and, for
    the posts, a GDS without its exact-shape labels)."""
    root = tmp_path_factory.mktemp("cadsolve")
    out = {}
    cases = {
        "posts": post_array(
            n_rows=2, n_posts=2, inlet_length=8 * UM, outlet_length=8 * UM, height=6 * UM
        ),
        "sieve": small_sieve(),
    }
    for name, lay in cases.items():
        dm = build_mesh(lay, COARSE, cache_dir=root)
        ref = solve_stokes(dm, flow_rate=Q, solver="amg", rtol=1e-9)
        for fmt in ("dxf", "gds", "gds_grid") if name == "posts" else ("dxf", "gds"):
            layers = LayerMap.for_layout(lay, gds=fmt != "dxf")
            path = write_layout(
                lay, root / f"{name}_{fmt}.{fmt[:3]}", layers, exact_labels=fmt != "gds_grid"
            )
            back = read_layout(path, layers, height=lay.height)
            dm1 = build_mesh(back, COARSE, cache_dir=root)
            sol = solve_stokes(dm1, flow_rate=Q, solver="amg", rtol=1e-9)
            out[name, fmt] = (dm, ref, dm1, sol)
    return out


@pytest.mark.parametrize("fmt", ["dxf", "gds"])
@pytest.mark.parametrize("name", ["posts", "sieve"])
def test_round_trip_gives_the_same_mesh_and_stokes_solution(solved_pairs, name, fmt):
    dm, ref, dm1, sol = solved_pairs[name, fmt]
    # DXF keeps each coordinate's double (to an ulp of the um scaling); GDS its exact-shape
    # labels: the same mesh, node for node
    assert np.array_equal(dm.mesh.p, dm1.mesh.p) and np.array_equal(dm.mesh.t, dm1.mesh.t)
    du = np.abs(sol.velocity - ref.velocity).max() / np.abs(ref.velocity).max()
    assert du <= 1e-9  # the solver tolerance
    assert sol.diagnostics.mass_balance <= 1e-8


def test_gds_on_its_grid_alone_changes_the_solution_as_a_remeshing_does(solved_pairs, tmp_path):
    """Without the exact-shape labels a GDS keeps integers on its grid (1 pm here): the
    geometry moves by <= 0.5 pm, gmsh's mesh changes with it, and so the solution changes as
    under any remeshing: no more than remeshing the original with mesh sizes 1 % larger
    does (x2: two remeshings differ at random)."""
    dm, ref, dm1, sol = solved_pairs["posts", "gds_grid"]
    lay = post_array(n_rows=2, n_posts=2, inlet_length=8 * UM, outlet_length=8 * UM, height=6 * UM)
    sizes = MeshSizes(h_max=COARSE.h_max * 1.01, h_obstacle=COARSE.h_obstacle * 1.01)
    dm2 = build_mesh(lay, sizes, cache_dir=tmp_path)
    remesh = solve_stokes(dm2, flow_rate=Q, solver="amg", rtol=1e-9)
    pts = dm.mesh.p[:, ::7].T
    f0 = ref.field()
    keep = np.asarray(f0.wall_distance(pts)[0]) > 0.2 * UM
    u0 = f0.velocity(pts[keep])
    scale = np.abs(u0).max()
    d_gds = np.abs(sol.field().velocity(pts[keep]) - u0).max() / scale
    d_remesh = np.abs(remesh.field().velocity(pts[keep]) - u0).max() / scale
    assert d_gds <= 2 * d_remesh
    assert sol.diagnostics.mass_balance <= 1e-8


def test_an_edited_gds_polygon_is_read_as_drawn_with_a_warning(tmp_path):
    """An exact-shape label applies only while its polygon is unchanged."""
    import gdstk

    lay = LAYOUTS["posts_circular"]
    layers = LayerMap.for_layout(lay, gds=True)
    path = write_layout(lay, tmp_path / "d.gds", layers)
    lib = gdstk.read_gds(path)
    top = lib.top_level()[0]
    post = next(p for p in top.polygons if p.layer == 2 and len(p.points) > 16)
    post.translate(0.5, 0.0)  # moved by 0.5 um in another tool (its label stays behind)
    lib.write_gds(path)
    back = read_layout(path, layers, height=lay.height)
    rep = back.params["import"]
    n_prims = len(primitives(lay.outline)) + sum(len(primitives(o.shape)) for o in lay.obstacles)
    assert rep["exact_shapes"] == n_prims - 1
    assert any("match no polygon" in w for w in rep["warnings"])
    moved = [o for o in back.obstacles if o not in lay.obstacles]
    assert len(moved) == 1
    (circle,) = [p for p in primitives(moved[0].shape) if isinstance(p, Circle)]
    assert circle.r == pytest.approx(4 * UM, abs=1e-9)  # fitted to the polygon as drawn


def _solve(layout):
    dm = build_mesh(layout, MeshSizes(h_max=6 * UM, h_obstacle=3 * UM))
    sol = solve_stokes(dm, flow_rate=Q, solver="amg", rtol=1e-10)
    d = sol.diagnostics
    q_in = -sum(d.fluxes[p.name] for p in layout.inlets)
    return dm, d, q_in


def test_a_hand_drawn_dxf_imports_meshes_and_solves(tmp_path):
    path = tmp_path / "drawn.dxf"
    samples.hand_drawn_dxf(path)
    lay = read_layout(path, samples.DXF_LAYERS, height=samples.HEIGHT)
    rep = lay.params["import"]
    assert lay.params["unit_m"] == 1e-3  # $INSUNITS = 4: millimetres
    # the outline: four LINEs, an ARC and a LINE drawn backwards, chained into one loop
    assert rep["chained"] == 1 and isinstance(lay.outline, Polygon)
    chamber = 200 * 60 + math.pi * 30**2 / 2  # um^2
    area = to_shapely(lay.outline, 1e-9).area * 1e12
    assert area == pytest.approx(chamber, abs=300 * 5e-8 * 1e6 * 2)  # perimeter x chord
    kinds = [type(o.shape).__name__ for o in lay.obstacles]
    assert kinds.count("Circle") == 4  # three CIRCLEs and a two-bulge polyline, exactly
    assert kinds.count("Polygon") == 2  # the rounded rectangles, bulges flattened
    assert all(o.shape.r == pytest.approx(5 * UM, abs=1e-15) for o in lay.obstacles[:4])
    assert [p.name for p in lay.ports] == ["in", "out"]
    assert any("NOTES" in w for w in rep["warnings"])
    assert rep["min_gap_um"] == pytest.approx(10.0, abs=1e-6)  # post top edge to the wall
    assert rep["min_feature_um"] == pytest.approx(8.0, abs=1e-3)  # the rounded posts' width
    dm, d, q_in = _solve(lay)
    assert q_in == pytest.approx(Q, rel=1e-6)
    assert d.mass_balance <= 1e-8
    assert {"post", "in", "out"} <= set(dm.mesh.boundaries)


def test_a_gds_with_an_arrayed_post_cell_imports_meshes_and_solves(tmp_path):
    path = tmp_path / "array.gds"
    samples.arrayed_gds(path)
    lay = read_layout(path, samples.GDS_LAYERS, height=samples.HEIGHT)
    assert len(lay.obstacles) == 8  # the 4 x 2 array reference, flattened
    centres = sorted((o.shape.cx, o.shape.cy) for o in lay.obstacles)
    want = sorted(((24 + 24 * i) * UM, (10 + 20 * j) * UM) for i in range(4) for j in range(2))
    # the 64-gon read as its circle: vertices on a 1 nm grid, so centres and radius to 1 nm
    assert np.abs(np.subtract(centres, want)).max() <= 1e-9
    assert all(abs(o.shape.r - 4 * UM) <= 1e-9 for o in lay.obstacles)
    assert lay.params["import"]["curves_recognised"] == 8
    assert [p.name for p in lay.ports] == ["feed", "drain"]
    _, d, q_in = _solve(lay)
    assert q_in == pytest.approx(Q, rel=1e-6)
    assert d.mass_balance <= 1e-8


def test_svg_export_draws_every_obstacle_and_port(tmp_path):
    lay = LAYOUTS["posts_circular"]
    root = ET.parse(write_layout(lay, tmp_path / "d.svg")).getroot()
    ns = {"s": "http://www.w3.org/2000/svg"}
    group = root.find("s:g[@id='post']", ns)
    assert len(group.findall("s:path", ns)) == len(lay.obstacles)
    texts = [t.text for t in root.findall("s:text", ns)]
    assert texts == [p.name for p in lay.ports]


CASE = """
[case]
name = "drawn"

[layout]
builder = "file"
path = "drawing/drawn.dxf"
height_um = 10.0
outline = "CHANNEL"
obstacles = {{ post = "POSTS" }}
inlets = "INLET"
outlets = "OUTLET"

[mesh]
h_max_um = 5.0

[flow]
flow_rate_ul_min = 0.01
solver_rtol = 1e-8

[[cells]]
label = "rod"
a_um = 0.5
beta = 2.0

[seeding]
mode = "inlet_flux"
count = 2
orientation = "flow"
inset_um = 3.0
seed = 3

[track]
t_end_s = {t_end}
rtol = 1e-6
walls = "field"

[physics]
gravity = false
pressure_gradient = false
"""


def run_cli(args, cwd, cache):
    import os

    from tests.test_cli import run

    env = dict(os.environ, BACTOSIM_CACHE=str(cache), OPENBLAS_NUM_THREADS="1")
    env["PYTHONPATH"] = os.getcwd() + os.pathsep + env.get("PYTHONPATH", "")
    return run(args, env, cwd)


def test_file_case_through_the_cli_and_its_hash_follows_the_bytes(tmp_path):
    from cases import load_case
    from cases.build import make_layout
    from flowfem.mesh import mesh_key

    (tmp_path / "drawing").mkdir()
    samples.hand_drawn_dxf(tmp_path / "drawing" / "drawn.dxf")
    case_file = tmp_path / "case.toml"
    case_file.write_text(CASE.format(t_end=0.05))
    cache = tmp_path / "cache"
    rc, out = run_cli(["validate", str(case_file)], tmp_path, cache)
    assert rc == 0 and "smallest gap 10 um" in out and "NOTES" in out, out
    rc, out = run_cli(["solve", str(case_file)], tmp_path, cache)
    assert rc == 0 and "solved in" in out, out
    rc, out = run_cli(["track", str(case_file), "--out", str(tmp_path / "tr")], tmp_path, cache)
    assert rc == 0, out
    assert (tmp_path / "tr" / "rod.vtp").exists()
    # the digest and the mesh key follow the drawing's bytes, not its name
    case = load_case(case_file)
    key0 = mesh_key(make_layout(case.spec), MeshSizes(h_max=5 * UM))
    digest0 = case.digest()
    moved = tmp_path / "elsewhere"
    shutil.copytree(tmp_path / "drawing", moved / "drawing")
    shutil.copy(case_file, moved / "case.toml")
    assert load_case(moved / "case.toml").digest() == digest0  # same bytes, same digest
    import ezdxf

    doc = ezdxf.readfile(tmp_path / "drawing" / "drawn.dxf")
    circle = next(e for e in doc.modelspace() if e.dxftype() == "CIRCLE")
    circle.dxf.center = (circle.dxf.center.x + 0.001, circle.dxf.center.y)
    doc.saveas(tmp_path / "drawing" / "drawn.dxf")
    case = load_case(case_file)
    assert case.digest() != digest0
    assert mesh_key(make_layout(case.spec), MeshSizes(h_max=5 * UM)) != key0


def test_bundled_drawn_case_validates():
    from cases import load_case

    case = load_case("drawn_posts")
    lay = case.layout()
    assert lay.params["source"] == "drawn_posts.dxf"
    assert lay.height == pytest.approx(10 * UM)
    assert [o.family for o in lay.obstacles] == ["post"] * 6


def test_a_circle_split_by_the_gds_writer_is_read_as_one_circle(tmp_path):
    """gdstk splits polygons of more than 199 vertices into pieces when it writes GDS; the
    pieces of one post trace one circle, and are read as it (to the 1 nm grid)."""
    import gdstk

    lib = gdstk.Library(unit=1e-6, precision=1e-9)
    top = lib.new_cell("TOP")
    top.add(gdstk.rectangle((0, 0), (100, 40), layer=1))
    post = gdstk.ellipse((50, 20), 8, tolerance=1e-4, layer=2)
    assert len(post.points) > 199
    top.add(post)
    top.add(gdstk.FlexPath([(0, 0), (0, 40)], 1, layer=10, simple_path=True))
    top.add(gdstk.FlexPath([(100, 0), (100, 40)], 1, layer=11, simple_path=True))
    lib.write_gds(tmp_path / "split.gds")
    assert len(gdstk.read_gds(tmp_path / "split.gds").cells[0].polygons) > 2
    lay = read_layout(tmp_path / "split.gds", LayerMap(1, {"post": 2}, 10, 11), height=10 * UM)
    (post,) = lay.obstacles
    assert isinstance(post.shape, Circle)
    assert (
        abs(post.shape.r - 8 * UM) <= 1e-8
        and math.dist((post.shape.cx, post.shape.cy), (50 * UM, 20 * UM)) <= 1e-8
    )


def test_cli_export_writes_a_drawing_that_reads_back_as_the_case(tmp_path):
    """``bactosim export`` (issue 18.3): a bundled case to DXF, GDS and SVG, read back with the
    layer map it prints; a drawing's own map is kept when it suits the format."""
    from cases import load_case

    lay = load_case("sieve_trap").layout()
    for ext, gds in (("dxf", False), ("gds", True)):
        out = tmp_path / f"sieve.{ext}"
        rc, text = run_cli(["export", "sieve_trap", str(out)], tmp_path, tmp_path / "c")
        assert rc == 0 and "wrote" in text, text
        back = read_layout(out, LayerMap.for_layout(lay, gds=gds), height=lay.height)
        assert_same_geometry(lay, back, TOL)
    rc, text = run_cli(["export", "drawn_posts", str(tmp_path / "d.dxf")], tmp_path, tmp_path)
    assert rc == 0 and "outline CHANNEL, post POSTS, inlets INLET" in text, text
    rc, text = run_cli(["export", "sieve_trap", str(tmp_path / "s.svg")], tmp_path, tmp_path)
    assert rc == 0 and (tmp_path / "s.svg").read_text().startswith("<svg")
    rc, text = run_cli(["export", "sieve_trap", str(tmp_path / "s.png")], tmp_path, tmp_path)
    assert rc == 2 and "s.png" in text, text
