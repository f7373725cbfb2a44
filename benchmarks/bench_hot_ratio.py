"""Hot throughput of this checkout against another commit's, measured side by side.

Each workload runs in a fresh interpreter per checkout, compiled first (a warm-up call, not
timed), then timed as the best of ``--repeat`` calls; the checkouts alternate, so both see
the same machine load. Workloads: overdamped DOPRI5, RK4 and Euler in simple shear (100
cells), RODAS4 on the inertial model (10 cells), rods settling on analytic walls (projection
contacts, 20 cells) and rods in the frozen FEM post-array field of the regression set with its
own walls (10 cells). Prints per workload the cell-steps per second of each checkout and the ratio.

    git worktree add /tmp/base 6cbf864
    python benchmarks/bench_hot_ratio.py --baseline /tmp/base [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIELD = os.path.join(HERE, "tests", "regression", "field.npz")

CHILD = r"""
import json, sys, time
import numpy as np
from tracker import Cells, CellShape, Physics, simulate
from tracker.flows import DuctFlow, SimpleShear
from tracker.walls import CircularPost, PlaneWall, Walls
from flowfem.field import FlowField
UM = 1e-6
rng = np.random.default_rng(1)
def cells(n, x0, s, beta=3.0):
    return Cells(np.asarray(x0) + rng.uniform(-1, 1, (n, 3)) * np.asarray(s),
                 rng.normal(size=(n, 3)), CellShape(beta=beta))
box = Walls(PlaneWall((0, 0, 0), (0, 0, 1)), PlaneWall((0, 0, 10 * UM), (0, 0, -1)),
            PlaneWall((0, 0, 0), (0, 1, 0)), PlaneWall((0, 12 * UM, 0), (0, -1, 0)),
            CircularPost((14 * UM, 5 * UM), 3 * UM))
field = FlowField.load(sys.argv[2])
W = {
 "shear_dopri5": lambda: simulate(SimpleShear(100.0), cells(100, (0, 0, 0), (UM, UM, UM)),
                                  0.5, rtol=1e-8),
 "shear_rk4": lambda: simulate(SimpleShear(100.0), cells(100, (0, 0, 0), (UM, UM, UM)),
                               0.5, integrator="rk4", dt=1e-4),
 "shear_euler": lambda: simulate(SimpleShear(100.0), cells(100, (0, 0, 0), (UM, UM, UM)),
                                 0.5, integrator="euler", dt=2e-5),
 "inertial_rodas4": lambda: simulate(SimpleShear(100.0), cells(10, (0, 0, 0), (UM, UM, UM)),
                                     0.2, model="inertial", rtol=1e-7),
 "walls_contacts": lambda: simulate(DuctFlow(5e-13, 12 * UM, 10 * UM),
                                    cells(20, (3 * UM, 6 * UM, 4 * UM), (UM, 3 * UM, 2 * UM)),
                                    0.03, rtol=1e-6, walls=box,
                                    physics=Physics(g=(0, -3000.0, -3000.0))),
 "fem_walls": lambda: simulate(field, cells(10, (5 * UM, 6 * UM, 3 * UM), (2 * UM, 3 * UM, UM)),
                               0.04, rtol=1e-6, walls="field", physics=Physics(g=(0, 0, -200.0))),
}
name, repeat = sys.argv[1], int(sys.argv[3])
W[name]()
best, steps = float("inf"), 0
for _ in range(repeat):
    t = time.perf_counter()
    r = W[name]()
    best = min(best, time.perf_counter() - t)
    steps = int(r.stats["accepted"])
print(json.dumps({"s": best, "steps": steps}))
"""
WORKLOADS = (
    "shear_dopri5",
    "shear_rk4",
    "shear_euler",
    "inertial_rodas4",
    "walls_contacts",
    "fem_walls",
)


def run(tree, name, repeat):
    env = dict(os.environ, PYTHONPATH=tree, OPENBLAS_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    out = subprocess.run(
        [sys.executable, "-c", CHILD, name, FIELD, str(repeat)],
        env=env,
        capture_output=True,
        text=True,
        cwd=tree,
        check=False,
    )
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-3000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", required=True, help="checkout of the commit to compare with")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", nargs="*", choices=WORKLOADS, default=WORKLOADS)
    args = ap.parse_args(argv)
    rows = {}
    for name in args.only:
        base = run(args.baseline, name, args.repeat)
        this = run(HERE, name, args.repeat)
        if base["steps"] != this["steps"]:
            print(f"{name}: different step counts {base['steps']} / {this['steps']}")
        rate_b, rate_t = base["steps"] / base["s"], this["steps"] / this["s"]
        rows[name] = {"baseline": base, "this": this, "ratio_this_over_baseline": rate_t / rate_b}
        print(
            f"{name:16s} baseline {rate_b:10.4g} cell-steps/s, this {rate_t:10.4g}, "
            f"this / baseline {rate_t / rate_b:.3f}",
            flush=True,
        )
    print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
