"""Ensembles: the same cells give bit-identical final states serially, in any chunking and
on a local Dask cluster of 2 workers; every seeded cell is accounted for; sweeps."""

import multiprocessing

import dask
import numpy as np
import pytest

from cases import load_case
from cases.ensemble import run_ensemble, run_sweep
from flowfem.errors import ParameterError
from tracker import Cells, CellShape

CASE = """
[case]
name = "ensemble_channel"

[layout]
builder = "straight_channel"
length_um = 60.0
width_um = 16.0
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

[[cells]]
label = "sphere"
a_um = 0.5
beta = 1.0

[seeding]
mode = "inlet_flux"
count = 4
orientation = "random"
inset_um = 3.0
seed = 3

[track]
t_end_s = 0.02
rtol = 1e-6
brownian = true
dt_s = 1e-5
walls = "field"

[physics]
gravity = false
pressure_gradient = false
"""
N = 200


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    path = tmp_path_factory.mktemp("ensemble") / "case.toml"
    path.write_text(CASE)
    c = load_case(path)
    c.field()
    return c


@pytest.fixture(scope="module")
def serial(case):
    return run_ensemble(case, n_cells=N, scheduler="serial", chunk=64)


def _assert_identical(a, b):
    assert a.groups.keys() == b.groups.keys()
    for k, g in a.groups.items():
        h = b.groups[k]
        np.testing.assert_array_equal(g.initial_position, h.initial_position)
        np.testing.assert_array_equal(g.final_position, h.final_position)
        np.testing.assert_array_equal(g.status, h.status)
        np.testing.assert_array_equal(g.t_final, h.t_final)
        assert g.exit_port == h.exit_port
        assert g.counts == h.counts
        np.testing.assert_array_equal(g.outlet_hist, h.outlet_hist)
        np.testing.assert_array_equal(g.lateral_hist, h.lateral_hist)
        assert g.lateral_mean == h.lateral_mean
    assert a.same_cells(b)


def test_local_dask_cluster_gives_the_serial_cells_bit_for_bit(case, serial, tmp_path):
    with dask.config.set({"temporary-directory": str(tmp_path)}):
        dist = run_ensemble(case, n_cells=N, scheduler="local", n_workers=2, chunk=50)
    assert "2 workers" in dist.scheduler
    _assert_identical(serial, dist)
    assert not multiprocessing.active_children()  # the cluster's workers are gone


def test_chunking_does_not_change_any_cell(case, serial):
    _assert_identical(serial, run_ensemble(case, n_cells=N, scheduler="serial", chunk=37))
    # adaptive steps (no Brownian motion): the first step and the scales are the group's
    det = [
        run_ensemble(case, n_cells=30, scheduler="serial", chunk=c, brownian=False, dt=None)
        for c in (7, 30)
    ]
    _assert_identical(*det)


def test_brownian_streams_follow_the_seed(case, serial):
    other = run_ensemble(case, n_cells=N, scheduler="serial", seed=4, groups=["rod"])
    assert list(other.groups) == ["rod"]
    assert not np.array_equal(
        other.groups["rod"].final_position, serial.groups["rod"].final_position
    )


def test_every_seeded_cell_is_accounted_for(serial):
    for g in serial.groups.values():
        assert g.n_seeded == N == len(g.status) == sum(g.counts.values())
        assert g.counts["exited"] + g.counts["done"] == N  # short run: nothing else happens
        assert 0 < g.counts["exited"] == g.outlet_hist.sum() and g.lateral_hist.sum() == N
        lo, hi = g.trapped_ci
        assert g.trapped_fraction == 0.0 and lo == 0.0 < hi < 0.05
        m, mlo, mhi, n = g.lateral_mean
        assert n == N and mlo < m < mhi and abs(m) < 1e-6
        assert np.all(np.isfinite(g.final_position)) and np.all(g.t_final <= 0.02 + 1e-12)
    assert "seeded 200 =" in serial.summary()


def test_a_sweep_returns_one_result_per_value(case):
    res = run_sweep(case, {"track.t_end_s": [0.002, 0.004]}, n_cells=20, scheduler="serial")
    assert [r.params for r in res] == [{"track.t_end_s": 0.002}, {"track.t_end_s": 0.004}]
    assert [r.t_end for r in res] == [0.002, 0.004]
    assert all(sum(g.counts.values()) == 20 for r in res for g in r.groups.values())
    with pytest.raises(ParameterError, match="param_grid"):
        run_sweep(case, {"t_end_s": [0.1]}, n_cells=2, scheduler="serial")


def test_bad_arguments_are_refused(case):
    with pytest.raises(ParameterError, match="chunk"):
        run_ensemble(case, n_cells=2, scheduler="serial", chunk=0)
    with pytest.raises(ParameterError, match="scheduler"):
        run_ensemble(case, n_cells=2, scheduler="serail")
    with pytest.raises(ParameterError, match="groups"):
        run_ensemble(case, n_cells=2, scheduler="serial", groups=["nope"])


def test_cells_take_per_cell_seeds_and_a_fixed_flow_scale():
    cells = Cells(np.zeros((3, 3)), np.ones((3, 3)), CellShape(), flow_scale=(1e-3, 10.0))
    s = np.array([5, 0, 2**32 - 1], dtype=np.uint32)
    np.testing.assert_array_equal(cells.seeds(s), [5, 0, 2**32 - 1])
    with pytest.raises(ParameterError, match="seed"):
        cells.seeds(np.array([1, 2]))
    with pytest.raises(ParameterError, match="flow_scale"):
        Cells(np.zeros((1, 3)), np.ones((1, 3)), CellShape(), flow_scale=(0.0, 1.0))


def test_case_run_gives_the_ensemble_s_cells(case, serial):
    """Same seed, same cells: Case.run (chunks of 64) and run_ensemble share per-cell
    streams and the group's flow scales."""
    runs = case.run(count=N, progress=False)
    for label, run in runs.items():
        g = serial.groups[label]
        np.testing.assert_array_equal(run.result.final_position, g.final_position)
        np.testing.assert_array_equal(run.result.status, g.status)
