"""The tracker's regression set: trajectories frozen before a refactor, compared after it.

Every scenario is one :func:`tracker.simulate` call (or one ensemble) on fixed inputs; its
saved positions, quaternions, statuses, final times, step statistics and contact modes are
stored next to this file. The set covers every compiled integrator
on both models, analytic and FEM flows, walls on and off (analytic planes, circles and
ellipses, a FEM field's wall triangles), both wall rules, near-wall terms, Brownian motion
with a seed, deposition, and an ensemble on a local Dask cluster. The FEM flow is a frozen
field (``field.npz``), so the set does not depend on gmsh's or pyamg's bits.

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=.:tests python -m regression.scenarios --freeze

(on the commit the set is frozen on only; one BLAS thread, as in the test run)

Bits depend on the machine as well as on the code: numba compiles for the host CPU, and
OpenBLAS picks its kernels by CPU (the LU solves of the Rosenbrock methods and the mesh
locator's affine inverses differ in the last bit between an Intel and an AMD Zen 3 core;
contacts then amplify that). A freeze therefore records :func:`machine` and is kept per
machine under ``frozen/``; the test compares bit for bit against the set of the machine it
runs on, and falls back to the first freeze (``trajectories.npz``, whose machine was not
recorded) elsewhere. Every set is frozen from the code before the redesign.
"""

from __future__ import annotations

import json
import subprocess
import sys
from functools import partial
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
FIELD = HERE / "field.npz"
FROZEN = HERE / "trajectories.npz"  # the first freeze (machine not recorded)
FROZEN_DIR = HERE / "frozen"
UM = 1e-6


def _field():
    from flowfem.field import FlowField

    if not FIELD.exists():
        from flowfem.geometry import post_array
        from flowfem.mesh import MeshSizes, build_mesh
        from flowfem.stokes import solve_stokes

        lay = post_array(
            n_rows=2, n_posts=2, height=6 * UM, inlet_length=12 * UM, outlet_length=12 * UM
        )
        sol = solve_stokes(build_mesh(lay, MeshSizes(h_max=3 * UM)), flow_rate=0.02e-9 / 60)
        sol.field().save(FIELD)
    return FlowField.load(FIELD)


def _cells(n, x0, spread, shape, seed):
    from tracker import Cells

    rng = np.random.default_rng(seed)
    x = np.asarray(x0) + rng.uniform(-1, 1, (n, 3)) * np.asarray(spread)
    return Cells(x, rng.normal(size=(n, 3)), shape)


def scenarios():
    """``{name: callable() -> tracker.Result}``: every simulate scenario of the set."""
    from tracker import CellShape, Deposition, Physics, simulate
    from tracker.flows import DuctFlow, PlanePoiseuille, SimpleShear
    from tracker.walls import CircularPost, EllipticalPost, PlaneWall, Walls

    rod = CellShape(beta=3.0)
    sphere = CellShape(beta=1.0)
    oblate = CellShape(beta=0.5)
    shear = SimpleShear(200.0)
    duct = DuctFlow(flow_rate=2e-13, width=20 * UM, height=10 * UM)
    pois = PlanePoiseuille(u_max=1e-4, h=20 * UM)
    box = Walls(
        PlaneWall((0, 0, 0), (0, 0, 1), name="floor"),
        PlaneWall((0, 0, 10 * UM), (0, 0, -1), name="ceiling"),
        PlaneWall((0, 0, 0), (0, 1, 0), name="side0"),
        PlaneWall((0, 12 * UM, 0), (0, -1, 0), name="side1"),
        CircularPost((14 * UM, 5 * UM), 3 * UM),
        EllipticalPost((30 * UM, 9 * UM), 4 * UM, 2 * UM, angle=0.6),
    )
    field = _field()
    # the FEM flow's fluid acceleration is not zero: the overdamped scenarios in it keep the
    # form frozen with them (the paper's F_PG, before the consistent default of issue 17)
    PAPER = dict(overdamped_inertia="paper")
    sc = {}
    for model in ("overdamped", "inertial"):
        for integ in ("euler", "rk4", "dopri5", "rodas4", "ros_nr"):
            fixed = integ in ("euler", "rk4")
            dt = (2e-6 if model == "overdamped" else 2e-8) if fixed else None
            # explicit methods on the stiff inertial model: a short run (tau_spin ~ 3e-8 s)
            t_end = 0.02 if model == "overdamped" else (2e-5 if fixed else 1e-3)
            if model == "inertial" and integ == "dopri5":
                t_end = 2e-4
            for fname, flow, x0 in (
                ("shear", shear, (0, 1 * UM, 0)),
                ("duct", duct, (0, 10 * UM, 5 * UM)),
            ):
                sc[f"{model}-{integ}-{fname}"] = partial(
                    simulate,
                    flow,
                    _cells(3, x0, (0, 2 * UM, 2 * UM), rod, 1),
                    t_end,
                    model=model,
                    integrator=integ,
                    dt=dt,
                    rtol=1e-7,
                )
    sc["overdamped-dopri5-oblate-poiseuille"] = lambda: simulate(
        pois, _cells(3, (0, 0, 6 * UM), (0, 0, 3 * UM), oblate, 2), 0.05, rtol=1e-8
    )
    sc["inertial-radau-shear"] = lambda: simulate(
        shear,
        _cells(2, (0, 0, 0), (0, 1 * UM, 0), rod, 3),
        0.01,
        model="inertial",
        integrator="radau",
        rtol=1e-6,
    )
    sc["overdamped-dopri5-sphere-duct-gravity"] = lambda: simulate(
        duct,
        _cells(3, (0, 10 * UM, 5 * UM), (0, 3 * UM, 2 * UM), sphere, 4),
        0.05,
        rtol=1e-6,
        physics=Physics(g=(0, 0, -50.0)),
    )
    # analytic walls: a channel with a circular and an elliptical post, rods settling
    heavy = Physics(g=(0, -3000.0, -3000.0))
    wall_x = (3 * UM, 6 * UM, 4 * UM)
    wall_s = (1 * UM, 3 * UM, 2 * UM)
    flow_w = DuctFlow(flow_rate=5e-13, width=12 * UM, height=10 * UM)
    for model, integ, t_end in (
        ("overdamped", "dopri5", 0.03),
        ("overdamped", "ros_nr", 0.03),
        ("inertial", "rodas4", 0.03),
        ("inertial", "dopri5", 1e-3),
    ):
        sc[f"{model}-{integ}-walls"] = lambda m=model, i=integ, t=t_end: simulate(
            flow_w,
            _cells(4, wall_x, wall_s, rod, 5),
            t,
            model=m,
            integrator=i,
            rtol=1e-6,
            walls=box,
            wall_shape="beads",
            physics=heavy,
        )
    sc["inertial-rodas4-walls-paper"] = lambda: simulate(
        flow_w,
        _cells(3, wall_x, wall_s, rod, 6),
        0.004,
        model="inertial",
        rtol=1e-6,
        walls=box,
        wall_shape="beads",
        physics=heavy,
        contact="paper",
    )
    sc["overdamped-dopri5-walls-near_wall"] = lambda: simulate(
        flow_w,
        _cells(3, wall_x, wall_s, rod, 7),
        0.02,
        rtol=1e-6,
        walls=box,
        wall_shape="beads",
        physics=Physics(g=(0, 0, -3000.0), near_wall=True),
    )
    sc["overdamped-rk4-walls"] = lambda: simulate(
        flow_w,
        _cells(3, wall_x, wall_s, rod, 8),
        0.01,
        integrator="rk4",
        dt=5e-6,
        walls=box,
        wall_shape="beads",
        physics=heavy,
    )
    sc["overdamped-em-brownian-walls-deposition"] = lambda: simulate(
        flow_w,
        _cells(4, wall_x, wall_s, rod, 9),
        0.02,
        dt=5e-6,
        brownian=True,
        seed=11,
        walls=box,
        wall_shape="beads",
        physics=heavy,
        deposition=Deposition(speed=2e-5, duration=2e-3),
    )
    sc["overdamped-dopri5-brownian-rotation"] = lambda: simulate(
        shear,
        _cells(3, (0, 0, 0), (1 * UM, 1 * UM, 1 * UM), rod, 10),
        0.02,
        dt=1e-4,
        integrator="dopri5",
        brownian="rotation",
        seed=12,
        rtol=1e-6,
    )
    sc["inertial-em-brownian"] = lambda: simulate(
        shear,
        _cells(2, (0, 0, 0), (1 * UM, 1 * UM, 1 * UM), rod, 13),
        2e-5,
        dt=2e-8,
        model="inertial",
        brownian=True,
        seed=14,
    )
    # the FEM field and its own walls
    fem_x, fem_s = (5 * UM, 6 * UM, 3 * UM), (2 * UM, 3 * UM, 1.5 * UM)
    sc["overdamped-dopri5-fem"] = lambda: simulate(
        field, _cells(4, fem_x, fem_s, rod, 15), 0.03, rtol=1e-6, physics=Physics(**PAPER)
    )
    sc["inertial-rodas4-fem"] = lambda: simulate(
        field, _cells(3, fem_x, fem_s, rod, 16), 0.02, model="inertial", rtol=1e-6
    )
    sc["overdamped-dopri5-fem-walls"] = lambda: simulate(
        field,
        _cells(4, fem_x, fem_s, rod, 17),
        0.04,
        rtol=1e-5,
        walls="field",
        wall_shape="beads",
        physics=Physics(g=(0, 0, -200.0), **PAPER),
    )
    sc["inertial-rodas4-fem-walls"] = lambda: simulate(
        field,
        _cells(3, fem_x, fem_s, rod, 18),
        0.03,
        model="inertial",
        rtol=1e-5,
        walls="field",
        wall_shape="beads",
        physics=Physics(g=(0, 0, -200.0)),
    )
    sc["overdamped-em-fem-walls-brownian-deposition"] = lambda: simulate(
        field,
        _cells(4, fem_x, fem_s, rod, 19),
        0.02,
        dt=1e-5,
        brownian=True,
        seed=20,
        walls="field",
        wall_shape="beads",
        physics=Physics(g=(0, 0, -2000.0), **PAPER),
        deposition=Deposition(speed=3e-5, duration=1e-3),
    )
    sc["overdamped-dopri5-fem-walls-near_wall"] = lambda: simulate(
        field,
        _cells(3, fem_x, fem_s, rod, 21),
        0.02,
        rtol=1e-5,
        walls="field",
        wall_shape="beads",
        physics=Physics(g=(0, 0, -500.0), near_wall=True, **PAPER),
    )
    return sc


ENSEMBLE_CASE = """
[case]
name = "regression_ensemble"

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

[seeding]
mode = "inlet_flux"
count = 4
orientation = "random"
inset_um = 3.0
seed = 3

[track]
t_end_s = 0.01
rtol = 1e-6
brownian = true
dt_s = 1e-5
walls = "field"
wall_shape = "beads"

[physics]
gravity = false
pressure_gradient = false
"""
ENSEMBLE_FIELD = HERE / "ensemble_field.npz"


def ensemble(folder, scheduler="local"):
    """The Dask ensemble and the ``Case.run`` of the set: a case whose solved field is the
    frozen one (written into the case cache ``folder`` under the case's key before the run).
    Returns ``(EnsembleResult, {label: GroupRun})``."""
    import os

    from cases import load_case
    from cases.build import field_key, mesh_sizes
    from cases.ensemble import run_ensemble
    from flowfem.field import FlowField
    from flowfem.mesh import build_mesh

    old = os.environ.get("BACTOSIM_CACHE")
    os.environ["BACTOSIM_CACHE"] = str(folder)  # the case cache, inherited by Dask's workers
    try:
        path = Path(folder) / "case.toml"
        path.write_text(ENSEMBLE_CASE)
        case = load_case(path)
        if ENSEMBLE_FIELD.exists():
            dm = build_mesh(case.layout(), mesh_sizes(case.spec), cache_dir=folder)
            key = field_key(dm.key, case.spec)
            target = Path(folder) / "fields" / f"{key[:20]}.npz"
            target.parent.mkdir(parents=True, exist_ok=True)
            FlowField.load(ENSEMBLE_FIELD).save(target)
        else:
            case.field().field.save(ENSEMBLE_FIELD)
        ens = run_ensemble(
            case, n_cells=24, scheduler=scheduler, n_workers=2, chunk=10, progress=False
        )
        return ens, case.run()
    finally:
        if old is None:
            os.environ.pop("BACTOSIM_CACHE", None)
        else:
            os.environ["BACTOSIM_CACHE"] = old


def result_arrays(res) -> dict:
    """The arrays of a Result that the set compares."""
    out = {
        k: np.asarray(getattr(res, k))
        for k in (
            "position",
            "velocity",
            "quaternion",
            "angular_velocity",
            "status",
            "t_final",
            "final_position",
            "final_orientation",
            "contact",
        )
        if getattr(res, k) is not None
    }
    for k, v in res.stats.items():
        if isinstance(v, np.ndarray):
            out[f"stats.{k}"] = v
        elif k != "wall_time" and np.isscalar(v):
            out[f"stats.{k}"] = np.asarray(v)
    return out


def ensemble_arrays(ens) -> dict:
    out = {}
    for label, g in ens.groups.items():
        out[f"{label}.initial_position"] = g.initial_position
        out[f"{label}.final_position"] = g.final_position
        out[f"{label}.status"] = np.asarray(g.status)
        out[f"{label}.t_final"] = np.asarray(g.t_final)
    return out


def machine() -> dict:
    """What the bits of a run depend on besides the code: the CPU as LLVM sees it (numba
    compiles for it, OpenBLAS dispatches on it) and the numerical libraries' versions."""
    import hashlib

    import llvmlite.binding as llvm
    import numba
    import scipy

    feats = llvm.get_host_cpu_features().flatten()
    return {
        "cpu": llvm.get_host_cpu_name(),
        "cpu_features": hashlib.sha256(feats.encode()).hexdigest()[:16],
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
    }


def frozen_set(m: dict | None = None) -> tuple[Path, dict]:
    """``(arrays .npz, provenance)`` of the set frozen on this machine, else the first one.

    A machine whose freeze came out byte for byte equal to another machine's set records only
    its provenance, with ``"arrays"`` naming that set's file."""
    m = machine() if m is None else m
    for p in sorted(FROZEN_DIR.glob("*.json")):
        prov = json.loads(p.read_text())
        if prov.get("machine") == m:
            return p.parent / prov.get("arrays", p.with_suffix(".npz").name), prov
    return FROZEN, json.loads((HERE / "provenance.json").read_text())


def freeze():
    import tempfile

    arrays, meta = {}, {}
    for name, run in scenarios().items():
        res = run()
        for k, v in result_arrays(res).items():
            arrays[f"{name}/{k}"] = v
        meta[name] = {
            "status": sorted(set(res.status_names)),
            "stats": {k: int(v) for k, v in res.stats.items() if np.isscalar(v)},
        }
        print(f"{name}: {meta[name]}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        ens, runs = ensemble(tmp)
        for k, v in ensemble_arrays(ens).items():
            arrays[f"ensemble/{k}"] = v
        for label, g in runs.items():
            for k, v in result_arrays(g.result).items():
                arrays[f"case_run/{label}/{k}"] = v
    m = machine()
    target = FROZEN_DIR / f"{m['cpu']}-{m['cpu_features'][:8]}.npz"
    target.parent.mkdir(exist_ok=True)
    np.savez_compressed(target, **arrays)
    commit = subprocess.run(
        ["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=HERE
    ).stdout.strip()
    dirty = subprocess.run(
        ["git", "status", "--porcelain", "tracker", "flowfem", "cases"],
        capture_output=True,
        text=True,
        cwd=HERE,
    ).stdout.strip()
    prov = {"commit": commit, "tracker_flowfem_cases_clean": not dirty, "machine": m}
    target.with_suffix(".json").write_text(json.dumps(prov | {"scenarios": meta}, indent=1))


if __name__ == "__main__":
    if sys.argv[1:] == ["--freeze"]:
        freeze()
    else:
        print(__doc__)
