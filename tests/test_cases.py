"""Case files: the bundled cases validate, bad files are refused clearly, a case runs from its
file alone, and a parameter changed in the file changes the result as physics says."""

import numpy as np
import pytest

from cases import load_case
from cases.analysis import davis_dc, inglis_dc, mean_interval, wilson_interval
from flowfem.errors import ParameterError
from flowfem.geometry import UM

BUNDLED = ("sieve_trap", "posts_circular", "posts_oval_tilted", "posts_oval_rotated")

SMALL = """
[case]
name = "small_channel"

[layout]
builder = "straight_channel"
length_um = 60.0
width_um = 16.0
height_um = 8.0

[mesh]
h_max_um = 4.0

[flow]
flow_rate_ul_min = {q}
solver_rtol = 1e-10

[[cells]]
label = "rod"
a_um = 0.5
beta = 3.0

[seeding]
mode = "inlet_flux"
count = 4
orientation = "flow"
inset_um = 3.0
seed = 3

[track]
t_end_s = 1.0
rtol = 1e-7
walls = "field"

[physics]
gravity = false
pressure_gradient = false
"""


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_cases_validate_and_build_their_layouts(name):
    case = load_case(name)
    assert case.preset == "default"
    lay = case.layout()
    assert lay.height == pytest.approx(case.spec["layout"]["height_um"] * UM)
    paper = load_case(name, "paper")
    assert paper.spec["mesh"]["h_max_um"] < case.spec["mesh"]["h_max_um"]
    assert paper.digest() != case.digest()


def test_post_designs_are_the_documented_shapes():
    rot = load_case("posts_oval_rotated").layout().params
    tilt = load_case("posts_oval_tilted").layout().params
    circ = load_case("posts_circular").layout().params
    assert np.degrees(tilt["post_angle"]) == pytest.approx(45.0)
    assert np.degrees(rot["post_angle"]) > np.degrees(tilt["post_angle"])
    # the ovals have the circle's area (2:1 axes)
    rx, ry = tilt["post_radii"]
    assert rx / ry == pytest.approx(2.0, rel=1e-3)
    assert np.pi * rx * ry == pytest.approx(np.pi * circ["post_radii"][0] ** 2, rel=1e-3)
    for p in (rot, tilt, circ):
        assert p["n_rows"] * p["row_shift"] >= 2  # two shift periods


def _write(tmp_path, text, name="case.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


BAD = [
    ("[flow].flow_rate", lambda s: s.replace("flow_rate_ul_min", "flow_rate"), "did you mean"),
    ("[layout]", lambda s: s.replace("length_um", "lenght_um"), "straight_channel"),
    ("[mesh].h_max_um", lambda s: s.replace("h_max_um = 4.0", 'h_max_um = "4"'), "int/float"),
    ("[mesh].h_max_um", lambda s: s.replace("h_max_um = 4.0", "h_max_um = 1e4"), "in [0.05"),
    ("[cells].beta", lambda s: s.replace("beta = 3.0\n", ""), "required"),
    ("[track].model", lambda s: s.replace("t_end_s", 'model = "inertia"\nt_end_s'), "inertial"),
    ("[seeding].mode", lambda s: s.replace('"inlet_flux"', '"inlet"'), "inlet_flux"),
    ("[physic]", lambda s: s.replace("[physics]", "[physic]"), "did you mean 'physics'"),
    ("[trak]", lambda s: s.replace("[track]", "[trak]"), "did you mean 'track'"),
    ("case", lambda s: s.replace('name = "small_channel"', "name = "), "valid TOML"),
    ("[track].brownian", lambda s: s.replace("t_end_s", "brownian = 1\nt_end_s"), "bool"),
    ("[layout].width_um", lambda s: s.replace("width_um = 16.0", "width_um = -16.0"), "> 0"),
    ("[layout].heigth_um", lambda s: s.replace("height_um", "heigth_um"), "'height_um'"),
    ("[cells].a_um", lambda s: s.replace("a_um = 0.5", "a_um = 0.0"), "in ["),
    ("[flow].flow_rate_ul_min", lambda s: s.replace("_min = 0.01", "_min = -1.0"), "in ["),
    ("[track].t_end_s", lambda s: s.replace("t_end_s = 1.0", 't_end_s = "1 s"'), "int/float"),
    ("[layout].builder", lambda s: s.replace('"straight_channel"', '"channel"'), "post_array"),
    ("[seeding].count", lambda s: s.replace("count = 4", "count = 0"), "in ["),
    (
        "[physics].overdamped_inertia",
        lambda s: s.replace("[physics]", '[physics]\noverdamped_inertia = "exact"'),
        "consistent",
    ),
]


@pytest.mark.parametrize("param, edit, says", BAD, ids=[b[0] + str(i) for i, b in enumerate(BAD)])
def test_malformed_case_files_are_refused_with_the_key_named(tmp_path, param, edit, says):
    path = _write(tmp_path, edit(SMALL.format(q=0.01)))
    with pytest.raises(ParameterError) as e:
        case = load_case(path)
        case.layout()
    assert e.value.name.startswith(param)
    assert says in str(e.value)


def test_missing_case_and_unknown_preset(tmp_path):
    with pytest.raises(ParameterError, match="one of"):
        load_case(tmp_path / "nothing.toml")
    with pytest.raises(ParameterError, match="preset"):
        load_case("sieve_trap", preset="fastest")


def test_case_runs_from_its_file_and_flow_rate_rescales_time(tmp_path):
    """Stokes flow is linear in the flow rate and the overdamped cell moves with it, so
    doubling ``flow_rate_ul_min`` in the file halves every exit time (to the tolerance)."""
    t_exit = []
    for q, folder in ((0.01, "q1"), (0.02, "q2")):
        d = tmp_path / folder
        d.mkdir()
        case = load_case(_write(d, SMALL.format(q=q)))
        runs = case.run(progress=False)
        res = runs["rod"].result
        assert set(res.status_names) == {"exited"}
        assert all(p == "outlet" for p in res.exit_port)
        t_exit.append(res.t_final)
    ratio = t_exit[0] / t_exit[1]
    assert np.allclose(ratio, 2.0, rtol=1e-3), ratio
    # the second run of the same file loads the cached field
    again = load_case(tmp_path / "q1" / "case.toml")
    assert again.field().from_cache


def test_intervals_and_dld_correlations():
    lo, hi = wilson_interval(0, 60)
    assert lo == 0.0 and 0.05 < hi < 0.07  # the "rule of three" region (3/60 = 0.05)
    lo, hi = wilson_interval(30, 60)
    assert lo < 0.5 < hi and hi - lo == pytest.approx(2 * 1.96 * 0.5 / np.sqrt(60), rel=0.05)
    m, lo, hi, n = mean_interval([1.0, 2.0, 3.0])
    assert (m, n) == (2.0, 3) and hi - m == pytest.approx(4.303 / np.sqrt(3), rel=1e-3)
    # reference numbers (the formulas by hand): G = 10 um, eps = 0.1
    assert inglis_dc(10.0, 0.1) == pytest.approx(3.916, abs=1e-3)
    assert davis_dc(10.0, 0.1) == pytest.approx(4.636, abs=1e-3)
    with pytest.raises(ParameterError, match="eps"):
        inglis_dc(4.0, 1.5)


def test_a_stored_clearance_grid_is_loaded_with_the_cached_field(tmp_path, monkeypatch):
    """``CaseField.store_clearance`` keeps the wall-clearance voxels next to the cached field;
    the next ``case.field()`` has them before any wall query, the same arrays, and a run in
    it gives the same trajectories bit for bit."""
    monkeypatch.setenv("BACTOSIM_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "case.toml"
    path.write_text(SMALL.format(q=0.01))
    case = load_case(path, overrides={"track": {"t_end_s": 0.01}})
    first = case.field()
    assert getattr(first.field, "_clearance", None) is None  # built on first use only
    ref = case.run(progress=False)["rod"].result
    assert first.store_clearance()
    built = first.field.wall_clearance_args
    case = load_case(path, overrides={"track": {"t_end_s": 0.01}})  # a fresh Case: no memo
    again = case.field()
    assert again.from_cache and again.field._clearance is not None
    for a, b in zip(built, again.field.wall_clearance_args, strict=True):
        assert np.array_equal(a, b)
    res = case.run(progress=False)["rod"].result
    assert np.array_equal(res.position, ref.position, equal_nan=True)
