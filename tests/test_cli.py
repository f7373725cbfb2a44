"""The command line end to end (issue 7, acceptance 3): ``python -m bactosim`` in a
subprocess on a small case, ``--help`` on every command, the cache reused on a rerun, and
bad input refused with exit status 2 and the parameter named."""

import json
import os
import subprocess
import sys

import meshio
import numpy as np
import pytest

from tests.test_cases import SMALL

COMMANDS = ("validate", "mesh", "solve", "track", "ensemble", "sweep", "report", "export")


def run(args, env, cwd):
    p = subprocess.run(
        [sys.executable, "-m", "bactosim", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=600,
    )
    return p.returncode, p.stdout + p.stderr


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli")
    e = dict(os.environ, BACTOSIM_CACHE=str(root / "cache"), OPENBLAS_NUM_THREADS="1")
    e["PYTHONPATH"] = os.getcwd() + os.pathsep + e.get("PYTHONPATH", "")
    case = root / "case.toml"
    case.write_text(SMALL.format(q=0.01))
    return e, root, case


def test_help_on_every_command(env):
    e, root, _ = env
    rc, out = run(["--help"], e, root)
    assert rc == 0 and all(c in out for c in COMMANDS)
    for c in COMMANDS:
        rc, out = run([c, "--help"], e, root)
        assert rc == 0 and "usage: bactosim " + c in out, out


def test_solve_twice_reuses_the_cached_mesh_and_field(env):
    e, root, case = env
    rc, out = run(["solve", str(case), "--vtu", str(root / "field.vtu")], e, root)
    assert rc == 0, out
    assert "solved in" in out and "mesh built" in out
    rc, out = run(["solve", str(case)], e, root)
    assert rc == 0 and "field from the cache (mesh cached)" in out, out
    m = meshio.read(root / "field.vtu")
    assert {"velocity", "pressure", "speed", "wall_distance"} <= set(m.point_data)


def test_track_writes_trajectories_and_a_summary(env):
    e, root, case = env
    out_dir = root / "track"
    rc, out = run(["track", str(case), "--count", "3", "--out", str(out_dir)], e, root)
    assert rc == 0, out
    summary = json.loads((out_dir / "summary.json").read_text())
    assert sum(summary["rod"].values()) == 3
    assert (out_dir / "rod.vtp").exists() and (out_dir / "rod.npz").exists()
    tab = np.load(out_dir / "rod.npz")
    assert set(np.unique(tab["cell"])) == {0, 1, 2}


def test_bad_input_exits_2_naming_the_parameter(env):
    e, root, case = env
    bad = [
        (["validate", str(case), "--set", "layout.width_um=-3"], "[layout].width_um"),
        (["validate", str(case), "--set", "flow.flow_rate=0.1"], "[flow].flow_rate"),
        (["validate", str(case), "--set", "gap=3"], "--set"),
        (["validate", str(root / "missing.toml")], "missing.toml"),
        (["validate", "no_such_case"], "no_such_case"),
        (["report", str(root / "nothing.json")], "result"),
    ]
    for args, name in bad:
        rc, out = run(args, e, root)
        assert rc == 2, (args, out)
        assert "error: " in out and name in out, (args, out)


def test_ensemble_serial_and_on_dask_agree_and_report(env):
    e, root, case = env
    e = dict(e, DASK_TEMPORARY_DIRECTORY=str(root / "dask"))
    docs = {}
    for sched in ("serial", "local"):
        out = root / f"ens_{sched}.json"
        args = [
            "ensemble",
            str(case),
            "--cells",
            "40",
            "--t-end",
            "0.01",
            "--chunk",
            "15",
            "--scheduler",
            sched,
            "--workers",
            "2",
            "--seed",
            "5",
            "--out",
            str(out),
            "-q",
        ]
        rc, text = run(args, e, root)
        assert rc == 0, text
        docs[sched] = json.loads(out.read_text())
    a, b = docs["serial"]["groups"]["rod"], docs["local"]["groups"]["rod"]
    for key in ("counts", "trapped_fraction", "lateral_mean_m", "outlet_hist", "lateral_hist"):
        assert a[key] == b[key], key
    assert sum(a["counts"].values()) == 40
    rc, text = run(["report", str(root / "ens_serial.json")], e, root)
    assert rc == 0 and "| rod | 40 |" in text, text


def test_sweep_writes_one_result_per_value(env):
    e, root, case = env
    out = root / "sweep.json"
    args = [
        "sweep",
        str(case),
        "--param",
        "track.t_end_s=0.002,0.004",
        "--cells",
        "10",
        "--scheduler",
        "serial",
        "--out",
        str(out),
        "-q",
    ]
    rc, text = run(args, e, root)
    assert rc == 0, text
    doc = json.loads(out.read_text())
    assert [r["params"]["track.t_end_s"] for r in doc["results"]] == [0.002, 0.004]
    rc, text = run(["report", str(out)], e, root)
    assert rc == 0 and text.count("| rod |") == 2, text


def test_quiet_switch_turns_progress_bars_off(monkeypatch):
    from flowfem.progress import bar, quiet

    monkeypatch.setenv("BACTOSIM_QUIET", "1")
    assert quiet() and bar(10, "x").disable
    monkeypatch.setenv("BACTOSIM_QUIET", "0")
    assert not quiet()
