"""Checkpoint and resume (issue 8, acceptance 2): an ensemble and a sweep killed with SIGKILL
midway resume from their checkpoint folders and end with results identical to uninterrupted
runs; a folder of another run is refused."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from cases import load_case
from cases.ensemble import run_ensemble, run_sweep
from flowfem.errors import ParameterError
from tests.test_ensemble import CASE, _assert_identical

N, CHUNK = 60, 10
KW = dict(scheduler="serial", chunk=CHUNK, progress=False, dt=2e-6)
GRID = {"track.t_end_s": [0.01, 0.02]}

CHILD = f"""
import sys
from cases import load_case
from cases.ensemble import run_ensemble, run_sweep
case = load_case(sys.argv[1])
kw = dict(scheduler="serial", chunk={CHUNK}, progress=False, dt=2e-6, checkpoint=sys.argv[3])
if sys.argv[2] == "ensemble":
    run_ensemble(case, n_cells={N}, **kw)
else:
    run_sweep(case, {GRID!r}, n_cells={N}, **kw)
"""


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    path = tmp_path_factory.mktemp("ckpt") / "case.toml"
    path.write_text(CASE)
    c = load_case(path)
    c.field()  # solved into the session's cache, which the child reads
    return c


def kill_midway(case, mode, folder, total):
    """Run the ensemble/sweep in a child process and SIGKILL it after 2 chunks are saved."""
    env = dict(os.environ, PYTHONPATH=os.getcwd() + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.Popen([sys.executable, "-c", CHILD, str(case.path), mode, str(folder)], env=env)
    t0 = time.time()
    while time.time() - t0 < 300 and p.poll() is None:
        if folder.exists() and len(list(folder.glob("v*.npz"))) >= 2:
            break
        time.sleep(0.005)
    p.send_signal(signal.SIGKILL)
    p.wait()
    saved = len(list(folder.glob("v*.npz")))
    assert p.returncode == -signal.SIGKILL, "the child ended before it could be killed"
    assert 2 <= saved < total, saved
    # no half-written file: every chunk file a reader can see is complete (a write in
    # flight at the kill is a hidden temporary name, ignored)
    for f in folder.glob("v*.npz"):
        with np.load(f) as z:
            assert {"final_position", "status", "t_final", "exit_port"} <= set(z.files)
            assert len(z["status"]) == CHUNK
    return saved


def test_killed_ensemble_resumes_to_the_uninterrupted_result(case, tmp_path):
    folder = tmp_path / "run"
    total = 2 * N // CHUNK  # two groups
    saved = kill_midway(case, "ensemble", folder, total)
    resumed = run_ensemble(case, n_cells=N, checkpoint=folder, **KW)
    assert resumed.resumed_chunks >= saved
    _assert_identical(run_ensemble(case, n_cells=N, **KW), resumed)
    for g in resumed.groups.values():  # every cell accounted for
        assert sum(g.counts.values()) == g.n_seeded == N


def test_killed_sweep_resumes_to_the_uninterrupted_result(case, tmp_path):
    folder = tmp_path / "sweep"
    total = 2 * 2 * N // CHUNK
    saved = kill_midway(case, "sweep", folder, total)
    resumed = run_sweep(case, GRID, n_cells=N, checkpoint=folder, **KW)
    assert resumed[0].resumed_chunks >= saved
    fresh = run_sweep(case, GRID, n_cells=N, **KW)
    for a, b in zip(fresh, resumed, strict=True):
        assert a.params == b.params
        _assert_identical(a, b)


def test_a_folder_of_another_run_is_refused(case, tmp_path):
    folder = tmp_path / "other"
    run_ensemble(case, n_cells=20, checkpoint=folder, **KW)
    with pytest.raises(ParameterError, match="checkpoint"):
        run_ensemble(case, n_cells=30, checkpoint=folder, **KW)


def test_ten_thousand_cells_are_all_accounted_for(case):
    """Issue 8, acceptance 3: seeded = exited + done + ... exactly, over 1e4 cells."""
    res = run_ensemble(
        case, n_cells=5000, scheduler="serial", chunk=1000, progress=False, brownian=False,
        dt=None, t_end=0.03, walls=None, rtol=1e-4,
    )  # fmt: skip
    total = 0
    for g in res.groups.values():
        assert sum(g.counts.values()) == g.n_seeded == len(g.status) == 5000
        assert g.counts["exited"] > 0 and g.counts["done"] > 0  # both outcomes occur
        total += g.n_seeded
    assert total == 10_000
