"""Cost of the wall-contact projection: steps of cells sliding along a wall, with and without
walls, measured side by side in one run (acceptance: contacts <= 2x a contact-free step).

Usage: ``python benchmarks/bench_contacts.py [--cells 1000] [--steps 2000]``
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from tracker import Cells, CellShape, Physics, simulate
from tracker.flows import Uniform
from tracker.walls import CircularPost, PlaneWall, Walls

UM = 1e-6


def run(walls, cells, t_end, dt, integrator):
    t0 = time.perf_counter()
    res = simulate(
        Uniform((1e-3, 0, -1e-4)),
        cells,
        t_end,
        integrator=integrator,
        dt=dt,
        save_every=t_end,
        physics=Physics.none(),
        walls=walls,
    )
    return time.perf_counter() - t0, res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cells", type=int, default=1000)
    ap.add_argument("--steps", type=int, default=2000)
    a = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    shape = CellShape(beta=4.0)
    n = a.cells
    # cells lying on the floor (centre at z = a), sliding along +x: in contact every step
    x = np.column_stack([rng.uniform(0, 10, n), rng.uniform(0, 10, n), np.full(n, 0.5)]) * UM
    p = np.column_stack([rng.normal(size=n), rng.normal(size=n), np.zeros(n)])
    cells = Cells(x, p, shape)
    dt = 2e-5
    t_end = a.steps * dt
    print(
        f"# {platform.processor() or platform.machine()}, {n} cells x {a.steps} steps, "
        f"beta = 4, sliding along a wall (best of 3 after a warm-up)"
    )
    print(f"{'walls':>14} {'method':>6} {'us/cell-step':>12} {'ratio':>6} {'contact steps':>14}")
    for integrator in ("euler", "rk4"):
        base = None
        for name, walls in (
            ("none", None),
            ("plane", Walls(PlaneWall((0, 0, 0), (0, 0, 1)))),
            (
                "plane + posts",
                Walls(
                    PlaneWall((0, 0, 0), (0, 0, 1)),
                    CircularPost((30 * UM, 5 * UM), 4 * UM),
                    CircularPost((50 * UM, 5 * UM), 4 * UM),
                ),
            ),
        ):
            run(walls, Cells(x[:2], p[:2], shape), 10 * dt, dt, integrator)
            wall = min(run(walls, cells, t_end, dt, integrator)[0] for _ in range(3))
            _, res = run(walls, cells, t_end, dt, integrator)
            us = wall / (n * a.steps) * 1e6
            base = us if base is None else base
            cs = res.stats.get("contact_steps_lying", 0) + res.stats.get(
                "contact_steps_standing", 0
            )
            print(f"{name:>14} {integrator:>6} {us:12.3f} {us / base:6.2f} {cs:14d}")
    print("target: a step with contacts active <= 2x a contact-free step")


if __name__ == "__main__":
    main()
