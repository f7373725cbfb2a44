"""Headline results under test (issue 17, item 4): the critical-diameter estimator including
its no-bracket case, a sweep that changes a layout parameter (a new mesh per variant),
trapped cells counted through the ensemble path, a sphere critical diameter at one lattice
point and the designs' ordering for rods."""

import math

import numpy as np
import pytest

from cases import load_case
from cases.analysis import critical_diameter
from cases.ensemble import run_ensemble, run_sweep
from cases.sieve import aperture
from flowfem.geometry import UM
from paper_figures.model_outcomes import REDUCED_SIEVE


def test_critical_diameter_interpolates_the_first_crossing_of_one_half():
    # linear between the bracketing diameters: 0.2 -> 0.6 between 2 and 3 um: 2.75 um
    assert critical_diameter([1.0, 2.0, 3.0, 4.0], [0.0, 0.2, 0.6, 1.0]) == pytest.approx(2.75)
    # unsorted input is sorted first
    assert critical_diameter([4.0, 2.0, 3.0, 1.0], [1.0, 0.2, 0.6, 0.0]) == pytest.approx(2.75)
    # reaching 1/2 exactly counts: the crossing is at that diameter
    assert critical_diameter([1.0, 2.0], [0.0, 0.5]) == pytest.approx(2.0)
    # non-monotone data: the smallest diameter at which the mean reaches 1/2
    assert critical_diameter([1, 2, 3, 4, 5], [0.0, 0.7, 0.3, 0.9, 1.0]) == pytest.approx(
        1 + 0.5 / 0.7
    )
    # no bracket: every diameter bumps, none does, or one diameter only
    assert math.isnan(critical_diameter([1.0, 2.0, 3.0], [0.6, 0.8, 1.0]))
    assert math.isnan(critical_diameter([1.0, 2.0, 3.0], [0.0, 0.1, 0.4]))
    assert math.isnan(critical_diameter([2.0], [1.0]))


CHANNEL = """
[case]
name = "sweep_channel"

[layout]
builder = "straight_channel"
length_um = 40.0
width_um = 12.0
height_um = 8.0

[mesh]
h_max_um = 4.0

[flow]
flow_rate_ul_min = 0.02
solver_rtol = 1e-10

[[cells]]
label = "rod"
a_um = 0.5
beta = 3.0

[seeding]
mode = "inlet_flux"
count = 4
inset_um = 3.0
seed = 5

[track]
t_end_s = 0.004
rtol = 1e-6
walls = "field"

[physics]
gravity = false
pressure_gradient = false
"""


def test_a_sweep_over_a_layout_parameter_meshes_each_variant(tmp_path):
    """``layout.width_um`` changes the device: each variant has its own mesh and field, so
    its flux-weighted seeds span its own width and its cells move at its own mean speed
    (the same flow rate through a 2x wider channel: half the speed)."""
    path = tmp_path / "case.toml"
    path.write_text(CHANNEL)
    case = load_case(path)
    res = run_sweep(case, {"layout.width_um": [12.0, 24.0]}, n_cells=24, scheduler="serial")
    assert [r.params for r in res] == [{"layout.width_um": 12.0}, {"layout.width_um": 24.0}]
    assert res[0].digest != res[1].digest
    (g12,), (g24,) = (list(r.groups.values()) for r in res)
    y12, y24 = (np.ptp(g.initial_position[:, 1]) / UM for g in (g12, g24))
    # seeds keep the semi-minor axis clear of the side walls: width - 2 a at most
    assert 6.0 < y12 <= 12.0 - 1.0 < 12.0 < y24 <= 24.0 - 1.0, (y12, y24)
    # mean axial travel over the same time: ~1/2 in the wider channel (Poiseuille profiles
    # differ between the aspect ratios 1.5 and 3, and 24 flux-weighted seeds are a sample:
    # the ratio lies within 0.35-0.65, far from the 1 a reused mesh would give)
    travel = [np.mean(g.final_position[:, 0] - g.initial_position[:, 0]) for g in (g12, g24)]
    assert 0.35 < travel[1] / travel[0] < 0.65, travel


# the reduced sieve of paper_figures.model_outcomes: one mesh key, cached once per run
SMALL_SIEVE = REDUCED_SIEVE


def test_trapped_cells_are_counted_through_the_ensemble_path():
    """Cells released on the sieve's axis above the aperture (its capture tube) are held
    there: the ensemble (plan, chunks, group statistics) counts them as trapped, with a
    Wilson interval that excludes 0."""
    lay = load_case("sieve_trap", overrides=SMALL_SIEVE).layout()
    ap = aperture(lay)
    y0 = (ap["y_mouth"] + 2.5 * UM) / UM
    seeding = {
        "mode": "line",
        "count": 3,
        "x_um": ap["x"] / UM,
        "y_um": [y0, y0 + 2.0],
        "z_um": lay.height / 2 / UM,
        "orientation": [0.0, -1.0, 0.0],
    }
    case = load_case("sieve_trap", overrides=SMALL_SIEVE | {"seeding": seeding})
    res = run_ensemble(case, n_cells=3, scheduler="serial", chunk=1, progress=False)
    (g,) = res.groups.values()
    assert g.n_seeded == 3 == sum(g.counts.values())
    assert g.counts.get("deposited", 0) >= 1, g.counts
    assert g.trapped_fraction == g.counts["deposited"] / 3 and g.trapped_ci[0] > 0.0
    held = g.status == "deposited"
    # held at the mouth: on the slit's axis, upstream of the bar by less than a cell length
    xf = g.final_position[held]
    assert np.all(np.abs(xf[:, 0] - ap["x"]) < ap["width"])
    gap = xf[:, 1] - ap["y_mouth"]
    assert np.all((gap > 0) & (gap < 2 * case.shapes()[0][1].b)), gap / UM


class _HalfSpace:
    """u = (1, -1, 0) mm/s for x < 0, outside (NaN) elsewhere; like a FlowField it refuses
    non-finite coordinates."""

    def velocity(self, x):
        x = np.asarray(x, float)
        if not np.all(np.isfinite(x)):
            raise ValueError("non-finite coordinates")
        u = np.tile([1e-3, -1e-3, 0.0], (len(x), 1))
        u[x[:, 0] >= 0] = np.nan
        return u


def test_capture_back_trace_ends_a_streamline_that_leaves_the_flow():
    """A streamline whose start lies outside the flow ends as NaN (it was passed on as NaN
    coordinates and stopped the whole trace); the others are traced upstream."""
    from cases.sieve import back_trace

    end = back_trace(_HalfSpace(), [[0.1 * UM, 0.0, 0.0], [-1 * UM, 0.0, 0.0]], 1 * UM)
    assert np.all(np.isnan(end[0]))
    assert end[1, 1] >= 1 * UM and end[1, 0] < -1 * UM


def test_sphere_critical_diameter_at_one_lattice_point_matches_the_stored_grid(tmp_path):
    """G = 4 um, eps = 0.2, H = 10 um on the stored grid's mesh (G / 6.7 at the post): a
    1.9 um sphere zigzags and a 2.4 um one bumps over periods 2-3 (4 spheres each over one
    lateral period), so the critical diameter lies between them, where the stored grid
    (``docs/charts/lattice_sorting.json``: 9 diameters x 16 spheres x 6 periods) puts it.
    The resolution of this reduced run is its bracket, 0.5 um."""
    import json
    from pathlib import Path

    from paper_figures.lattice_sorting import lattice_of, sphere_runs, summarise

    stored = json.loads(
        (Path(__file__).parents[1] / "docs" / "charts" / "lattice_sorting.json").read_text()
    )
    (point,) = [
        g for g in stored["grid"] if (g["gap_um"], g["eps"], g["height_um"]) == (4.0, 0.2, 10.0)
    ]
    field, _ = lattice_of(4.0, 0.2, 10.0, elements_across_gap=6.7, cache_dir=tmp_path)
    runs = sphere_runs(field, [1.9, 2.4], 4, 3)
    s = summarise(runs, slice(1, 3))
    f_small, f_big = s["bump_fraction"]
    assert f_small < 0.1 and f_big > 0.9, s  # zigzag and bump, not mixed
    assert 1.9 <= s["dc_sim_um"] <= 2.4
    assert 1.9 <= point["locked"]["dc_sim_um"] <= 2.4, point["locked"]["dc_sim_um"]


def test_rods_bump_in_design_a_and_zigzag_in_b_and_c_as_the_stored_ensembles_show():
    """The designs' ordering for beta = 4 rods with Brownian motion (8 per design over 30
    rows, rows 10-30 counted): design A (circular posts) moves them a bump per row, the
    tilted (B) and rotated (C) ovals let them zigzag, as the stored 32-cell, 100-row
    ensembles (``docs/charts/lattice_designs.json``) give. Rule: A's 95 % interval of the
    displacement per row lies above B's and C's, and A's mean is at least half a bump."""
    import json
    from pathlib import Path

    from paper_figures.lattice_sorting import LATTICE_DESIGNS, group_summary

    stored = json.loads(
        (Path(__file__).parents[1] / "docs" / "charts" / "lattice_designs.json").read_text()
    )
    got = {}
    for name in LATTICE_DESIGNS:
        case = load_case(name, overrides={"layout": {"rows": 30}, "seeding": {"seed": 3}})
        cf = case.field()
        (run,) = case.run(groups=["beta = 4"], count=8, progress=False).values()
        got[name] = group_summary(run.result, cf.layout)["disp_per_row_um"]
    a, b, c = (got[n] for n in LATTICE_DESIGNS)
    bump = load_case(LATTICE_DESIGNS[0]).layout().spec.bump / UM
    assert a["mean"] >= 0.5 * bump, got
    assert a["lo"] > b["hi"] and a["lo"] > c["hi"], got
    # the stored ensembles order the designs the same way
    sa, sb, sc = (stored[n]["beta = 4"]["disp_per_row_um"] for n in LATTICE_DESIGNS)
    assert sa["lo"] > sb["hi"] and sa["lo"] > sc["hi"]
