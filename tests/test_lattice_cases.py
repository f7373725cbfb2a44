"""The dld_lattice case family (issue 16): bundled lattice cases validate and match their
finite designs, bad keys are refused by name, a reduced lattice case runs through Case.run
and through run_ensemble on a local Dask cluster with bit-identical cells, and its field is
cached by content hash."""

import re

import dask
import numpy as np
import pytest

from cases import load_case
from cases.analysis import bump_fraction, displacement_per_row, post_rows
from cases.build import UL_MIN, case_field
from cases.ensemble import OutletAxis, run_ensemble
from cases.lattice_case import DldLatticeParams, LatticeLayout
from flowfem.errors import ParameterError
from flowfem.geometry import UM, PostArrayParams
from flowfem.lattice_field import LatticeField
from tracker.contacts import step_motion

BUNDLED = {  # lattice case -> its finite post array
    "lattice_circular": "posts_circular",
    "lattice_oval_tilted": "posts_oval_tilted",
    "lattice_oval_rotated": "posts_oval_rotated",
}

# A reduced lattice case: 12 rows (a whole shift period after the entry row), the bundled
# default mesh, a slow flow so that the wall rule allows a long step. Euler-Maruyama with
# Brownian motion, as the bundled cases (one compiled (flow, walls, integrator) combination).
# Two spheres either side of Davis's critical diameter 1.85 um (G = 4 um, eps = 0.1).
REDUCED = """
[case]
name = "lattice_reduced"

[layout]
builder = "dld_lattice"
post_diameter_um = 8.0
gap_um = 4.0
row_shift = 0.1
height_um = 10.0
rows = 12

[mesh]
h_max_um = 3.3
h_obstacle_um = 2.0

[flow]
mean_velocity_um_s = 200.0
solver_rtol = 1e-8

[[cells]]
label = "big"
a_um = 1.5
beta = 1.0

[[cells]]
label = "small"
a_um = 0.4
beta = 1.0

[seeding]
mode = "line"
x_um = -6.0
y_um = [-4.0, 4.0]
z_um = 5.0
count = 3
orientation = [1.0, 0.0, 0.0]
seed = 7

[track]
brownian = true
dt_s = 4e-5
t_end_s = 1.6
save_every_s = 0.004
walls = "field"

[physics]
gravity = false
pressure_gradient = false
"""
N = 6  # cells per group in the runs below


@pytest.fixture(scope="module")
def reduced(tmp_path_factory):
    path = tmp_path_factory.mktemp("lattice_case") / "case.toml"
    path.write_text(REDUCED)
    case = load_case(path)
    case.field()
    return case


@pytest.fixture(scope="module")
def runs(reduced):
    return reduced.run(count=N, progress=False)


@pytest.mark.parametrize("name", sorted(BUNDLED))
def test_bundled_lattice_cases_are_their_finite_designs(name):
    """Same post, periods and row shift as the finite case; the mean speed is the finite
    case's flow rate over its cross-section (n_posts lambda x height); 100 rows; the fixed
    step obeys the wall rule at the field's peak speed."""
    case = load_case(name)
    lay = case.layout()
    assert isinstance(lay, LatticeLayout) and isinstance(lay.spec, DldLatticeParams)
    assert lay.spec.n_rows == 100
    finite = load_case(BUNDLED[name])
    fa = finite.layout().params_of(PostArrayParams)
    s = lay.spec
    for k in ("lateral_period", "row_period", "row_shift", "height", "gap", "post_angle"):
        assert getattr(s, k) == pytest.approx(getattr(fa, k), rel=1e-12), k
    assert s.post_radii == pytest.approx(fa.post_radii, rel=1e-12)
    q = finite.spec["flow"]["flow_rate_ul_min"] * UL_MIN
    u = case.spec["flow"]["mean_velocity_um_s"] * UM
    assert u == pytest.approx(q / (fa.width * fa.height), rel=1e-5)
    # seeded across one lateral period, just upstream of row 0's cell
    seed = case.spec["seeding"]
    assert -s.row_period / 2 - 0.2 * UM < seed["x_um"] * UM <= -s.row_period / 2
    y0, y1 = seed["y_um"]
    assert 0 < y0 * UM < y1 * UM < s.lateral_period
    paper = load_case(name, "paper")
    assert paper.spec["mesh"]["h_obstacle_um"] < case.spec["mesh"]["h_obstacle_um"]
    assert paper.spec["seeding"]["count"] > case.spec["seeding"]["count"]
    # the wall rule (the true-shape rule, the cases' default): dt at most the smallest step
    # motion of the groups at the peak speed (default mesh), as the case file's comment says
    cf = case.field()
    assert isinstance(cf.field, LatticeField) and cf.field.rows == 100
    peak = np.linalg.norm(cf.field.cell_field.arrays()["node_velocity"], axis=-1).max()
    assert case.spec["track"].get("wall_shape", "spheroid") == "spheroid"
    lim = min(step_motion(shape) for _, shape in case.shapes())
    assert case.spec["track"]["dt_s"] <= lim / peak
    assert cf.info["dofs"] > 0 and len(cf.info["permeability_m2"]) == 2
    assert 0 < cf.info["pure_gradient_angle_deg"] < 20


def _lattice_file(tmp_path, text):
    path = tmp_path / "case.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("edit", "key"),
    [
        (
            lambda s: s.replace("[flow]\n", "[flow]\nflow_rate_ul_min = 0.1\n"),
            "[flow].flow_rate_ul_min",
        ),
        (lambda s: s.replace("mean_velocity_um_s = 200.0\n", ""), "[flow].mean_velocity_um_s"),
        (lambda s: s.replace("rows = 12", "rows = 0"), "[layout].rows"),
        (lambda s: s.replace("rows = 12", "rows = -3"), "[layout].rows"),
        (lambda s: s.replace("rows = 12", "rows = 2.5"), "[layout].rows"),
        (lambda s: s.replace("rows = 12\n", ""), "[layout].rows"),
        (lambda s: s.replace("[flow]\n", "[flow]\ndirection_deg = 60.0\n"), "[flow].direction_deg"),
        (lambda s: s.replace("[flow]\n", "[flow]\nmean_velocity = 1.0\n"), "[flow].mean_velocity"),
        (lambda s: s.replace("rows = 12", "rows = 12\nn_posts = 5"), "[layout].n_posts"),
        (lambda s: s.replace("row_shift = 0.1", "row_shift = 1.5"), "[layout].row_shift"),
    ],
)
def test_bad_lattice_keys_are_refused_by_name(tmp_path, edit, key):
    with pytest.raises(ParameterError, match=re.escape(key)) as err:
        load_case(_lattice_file(tmp_path, edit(REDUCED)))
    assert err.value.name == key


def test_messages_name_the_value_the_range_and_a_suggestion(tmp_path):
    with pytest.raises(ParameterError, match=r"mean_velocity_um_s") as err:
        load_case(
            _lattice_file(tmp_path, REDUCED.replace("[flow]\n", "[flow]\nflow_rate_ul_min = 0.1\n"))
        )
    assert "0.1" in str(err.value)
    with pytest.raises(ParameterError, match=r"did you mean 'mean_velocity_um_s'"):
        load_case(
            _lattice_file(tmp_path, REDUCED.replace("mean_velocity_um_s", "mean_velocty_um_s"))
        )
    with pytest.raises(ParameterError, match=r"\[-45, 45\]"):
        load_case(
            _lattice_file(tmp_path, REDUCED.replace("[flow]\n", "[flow]\ndirection_deg = 60.0\n"))
        )
    with pytest.raises(ParameterError, match=r"did you mean 'rows'") as err:
        load_case(_lattice_file(tmp_path, REDUCED.replace("rows = 12", "rowz = 12")))
    assert err.value.name == "[layout].rowz"
    with pytest.raises(ParameterError, match=r"integer >= 1") as err:
        load_case(_lattice_file(tmp_path, REDUCED.replace("rows = 12", "rows = 0")))
    assert err.value.value == 0


@pytest.mark.parametrize("key", ["mean_velocity_um_s", "direction_deg"])
def test_lattice_flow_keys_are_refused_for_a_post_array(key):
    with pytest.raises(ParameterError, match=re.escape(f"[flow].{key}")) as err:
        load_case("posts_circular", overrides={"flow": {key: 10.0}})
    assert "dld_lattice" in str(err.value) and "flow_rate_ul_min" in str(err.value)


def test_a_post_array_still_needs_its_flow_rate(tmp_path):
    text = (load_case("posts_circular").path).read_text().replace("flow_rate_ul_min = 0.1\n", "")
    with pytest.raises(ParameterError, match=re.escape("[flow].flow_rate_ul_min")):
        load_case(_lattice_file(tmp_path, text))


def test_the_layout_record_fits_the_case_machinery(reduced):
    lay = reduced.layout()
    s = post_rows(lay)
    assert s is lay.spec and post_rows(s) is s
    np.testing.assert_allclose(s.row_starts(), (np.arange(12) - 0.5) * 12 * UM, rtol=0, atol=1e-18)
    assert s.bump == pytest.approx(1.2 * UM)
    axis = OutletAxis.of(lay)
    assert axis.name == "outlet"
    np.testing.assert_allclose(axis.direction, [0.0, 1.0])
    assert axis.origin[0] == pytest.approx(11.5 * 12 * UM)
    assert lay.fluid_contains(
        np.array([[0.0, 0.0], [6 * UM, 0.0], [12 * UM, 1.2 * UM]])
    ).tolist() == [
        False,
        True,
        False,
    ]
    with pytest.raises(ParameterError, match="sieve_trap"):
        from flowfem.geometry import SieveTrapParams

        lay.params_of(SieveTrapParams)


def test_a_reduced_lattice_case_runs_through_case_run(reduced, runs):
    """Every cell crosses the 12 rows and leaves through "outlet"; the big sphere bumps
    (about eps lambda per row), the small one zigzags (about none)."""
    lay = reduced.layout()
    frac = {}
    for label, run in runs.items():
        res = run.result
        assert list(res.status_names) == ["exited"] * N, label
        assert res.exit_port == ["outlet"] * N
        assert np.all(res.final_position[:, 0] > lay.spec.x_outlet)
        d = displacement_per_row(res, lay)
        assert np.all(np.isfinite(d)), label
        frac[label] = bump_fraction(d, lay)
    assert frac["big"].mean() > 0.7, frac  # measured 0.87 (two cells lock in late: 0.8)
    assert abs(frac["small"].mean()) < 0.25, frac


def test_the_ensemble_on_a_local_dask_cluster_gives_case_run_s_cells(reduced, runs, tmp_path):
    with dask.config.set({"temporary-directory": str(tmp_path)}):
        ens = run_ensemble(
            reduced, n_cells=N, scheduler="local", n_workers=2, chunk=2, progress=False
        )
    assert "2 workers" in ens.scheduler
    serial = run_ensemble(reduced, n_cells=N, scheduler="serial", chunk=4, progress=False)
    assert ens.same_cells(serial)
    lay = reduced.layout()
    for label, run in runs.items():
        g = ens.groups[label]
        np.testing.assert_array_equal(g.final_position, run.result.final_position)
        np.testing.assert_array_equal(g.status, run.result.status)
        np.testing.assert_array_equal(g.t_final, run.result.t_final)
        assert g.exit_port == run.result.exit_port
        assert g.counts["exited"] == N
        assert g.outlet_hist.sum() == N  # every exit lies on the outlet axis
        np.testing.assert_array_equal(g.disp_per_row, displacement_per_row(run.result, lay))
        np.testing.assert_array_equal(g.lateral, g.final_position[:, 1] - g.initial_position[:, 1])


def test_the_lattice_field_is_cached_by_content(reduced, tmp_path):
    spec = reduced.spec
    first = case_field(spec, cache_dir=tmp_path)
    again = case_field(spec, cache_dir=tmp_path)
    assert not first.from_cache and again.from_cache
    assert again.key == first.key and again.info["path"] == first.info["path"]
    assert again.info["dofs"] == first.info["dofs"]
    assert isinstance(again.field, LatticeField) and again.field.rows == 12
    rng = np.random.default_rng(0)
    p = np.column_stack(
        [
            rng.uniform(-6, 150, 500) * UM,
            rng.uniform(-30, 30, 500) * UM,
            rng.uniform(0, 10, 500) * UM,
        ]
    )
    u1, u2 = first.field.velocity(p), again.field.velocity(p)
    assert np.isfinite(u1[:, 0]).sum() > 200
    np.testing.assert_array_equal(u1, u2)
    # other rows: the same cell field (same file), another field to the ensemble's workers
    more = reduced.with_overrides({"layout": {"rows": 20}})
    other = case_field(more.spec, cache_dir=tmp_path)
    assert other.from_cache and other.info["path"] == first.info["path"]
    assert other.key != first.key and other.field.rows == 20
    # another mean speed: another field, the velocity scaled exactly (Stokes is linear)
    fast = reduced.with_overrides({"flow": {"mean_velocity_um_s": 400.0}})
    f2 = case_field(fast.spec, cache_dir=tmp_path)
    assert not f2.from_cache and f2.key != first.key
    ok = np.isfinite(u1[:, 0])
    np.testing.assert_allclose(
        f2.field.velocity(p)[ok], 2 * u1[ok], rtol=1e-6, atol=1e-9 * 200 * UM
    )


def test_inlet_flux_seeds_the_upstream_cell_face(reduced):
    """``inlet_flux`` seeding works on the lattice: flux-weighted points on the face
    ``x = -lambda_r / 2`` (one lateral period), ``inset_um`` downstream, clear of the walls."""
    from cases.plan import plan_run

    seeding = {
        "mode": "inlet_flux",
        "count": 200,
        "inset_um": 1.0,
        "orientation": "flow",
        "seed": 2,
    }
    case = reduced.with_overrides({})
    case.spec["seeding"] = seeding
    plan = plan_run(case)
    lay, fld = reduced.layout(), reduced.field().field
    port = lay.inlets[0]
    for g in plan.groups:
        assert g.n == 200
        np.testing.assert_allclose(g.x[:, 0], port.p0[0] + 1.0 * UM)
        assert np.all((g.x[:, 1] >= port.p1[1]) & (g.x[:, 1] <= port.p0[1]))
        assert np.all(fld.velocity(g.x)[:, 0] > 0)
        assert np.all(fld.wall_distance(g.x)[0] > g.shape.a)


def test_the_designed_walls_are_a_lattice_case_choice():
    """``[track] walls = "design"`` reaches simulate for a lattice case and is refused, named,
    for a finite array (whose walls are the mesh's)."""
    case = load_case("lattice_circular", overrides={"track": {"walls": "design"}})
    assert case.track_kwargs(case.layout())["walls"] == "design"
    assert load_case("lattice_circular").track_kwargs(case.layout())["walls"] == "field"
    with pytest.raises(ParameterError, match=re.escape("[track].walls")) as err:
        load_case("posts_circular", overrides={"track": {"walls": "design"}})
    assert "dld_lattice" in str(err.value)
