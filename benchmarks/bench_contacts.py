"""Cost of wall contacts per cell-step, with and without walls, measured side by side in one
run (issue 4, acceptance 7: a step with contacts active <= 2x a contact-free step for a cell
near a wall).

Two scenes, each run with contacts off (``walls=None``) and on, with the walls seeing the
32-bead envelope (``wall_shape="beads"``) and the true spheroid (``"spheroid"``, the
default; issue 15, acceptance 5: <= 2x a contact-free step at rtol 1e-6 in the FEM post
array), same cells, same steps:

- ``fem``: cells seeded within one cell length of the posts, floor and ceiling of a meshed
  post array, tracked through its FEM field with the FEM walls (``walls="field"``): the
  setting of the paper's Fig. 4. Methods: Euler-Maruyama with Brownian motion (the default
  for ensembles), RK4, and adaptive DOPRI5 and RODAS4.
- ``sliding``: the worst case, every step in contact: cells lying on an analytic floor,
  pushed into it by the flow, against a free-space flow step (Euler, RK4), with one plane and
  with a plane and two posts.

Then the paper's eq. 18-22 rule against the default projection (inertial model, random
approaches to a plane, a circular and an elliptical post): how often a saved state has a
bead overlapping a wall by more than 1e-3 a, and the deepest overlap.

Usage: ``python benchmarks/bench_contacts.py [--cells 400] [--t-end 0.01] [--json out.json]
[--md out.md]``; the stored table is ``docs/charts/contact_cost.{json,md}``.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

from flowfem.geometry import UM, post_array
from flowfem.mesh import MeshSizes, build_mesh
from flowfem.provenance import git_hash
from flowfem.stokes import solve_stokes
from tracker import Cells, CellShape, Physics, simulate
from tracker.beads import BeadModel
from tracker.flows import Uniform
from tracker.walls import CircularPost, EllipticalPost, PlaneWall, Walls


def timed(flow, cells, t_end, reps=3, **kw):
    """Best of ``reps`` wall times after a warm-up, and the result."""
    simulate(
        flow, Cells(cells.positions[:2], cells.orientations[:2], cells.shape), t_end / 50, **kw
    )
    best = np.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        res = simulate(flow, cells, t_end, **kw)
        best = min(best, time.perf_counter() - t0)
    return best, res


ROWS = []  # every printed row, for --json


def row(scene, method, walls, wall, res, base):
    acc = int(res.stats["accepted"])
    us = wall / max(acc, 1) * 1e6
    cs = int(res.stats.get("contact_steps_lying", 0) + res.stats.get("contact_steps_standing", 0))
    ratio = us / base if base else 1.0
    ROWS.append(
        dict(
            scene=scene,
            method=method,
            walls=walls,
            us_per_step=us,
            ratio=ratio,
            steps=acc,
            contact_fraction=cs / max(acc, 1),
        )
    )
    print(f"{scene:>8} {method:>8} {walls:>16} {us:10.3f} {ratio:6.2f} {acc:9d} {cs / acc:8.1%}")
    return us


def fem_scene(n, t_end):
    lay = post_array(
        n_rows=4, n_posts=2, height=10 * UM, inlet_length=15 * UM, outlet_length=30 * UM
    )
    field = solve_stokes(build_mesh(lay, MeshSizes()), flow_rate=0.05e-9 / 60).field()
    rng = np.random.default_rng(1)
    _, _, L, W = lay.bbox()
    H = lay.height
    x = np.column_stack(
        [
            rng.uniform(15, 15 + 0.5 * (L / UM - 45), n) * UM,
            rng.uniform(1.5 * UM, W - 1.5 * UM, n),
            rng.uniform(1, H / UM - 1, n) * UM,
        ]
    )
    d, _, _ = field.wall_distance(x, signed=True)
    keep = (d > 0.8 * UM) & (d < 2.5 * UM)  # near a wall, within about one cell length
    x = x[keep]
    return field, Cells(x, rng.normal(size=(len(x), 3)), CellShape(beta=4.0))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cells", type=int, default=400)
    ap.add_argument("--t-end", type=float, default=0.01, help="s of tracking in the FEM scene")
    ap.add_argument("--json", help="also write the rows and machine information to this file")
    ap.add_argument("--md", help="also write the rows as a markdown table to this file")
    a = ap.parse_args(argv)
    print(f"# {platform.processor() or platform.machine()}, beta = 4, best of 3 after a warm-up")
    print(
        f"{'scene':>8} {'method':>8} {'walls':>16} {'us/step':>10} {'ratio':>6} "
        f"{'steps':>9} {'contact':>8}"
    )
    field, cells = fem_scene(a.cells, a.t_end)
    print(f"# fem: {cells.n} cells seeded 0.8-2.5 um from a wall, {a.t_end:g} s each")
    for method, kw in (
        ("em", dict(integrator="euler_maruyama", dt=1e-6, brownian=True, seed=1)),
        ("rk4", dict(integrator="rk4", dt=1e-6)),
        ("dopri5", dict(integrator="dopri5", rtol=1e-6)),
        ("rodas4", dict(integrator="rodas4", rtol=1e-6)),
    ):
        base = None
        for wname, walls, shape in (
            ("none", None, None),
            ("field beads", "field", "beads"),
            ("field spheroid", "field", "spheroid"),
        ):
            wall, res = timed(
                field, cells, a.t_end, walls=walls, wall_shape=shape, save_every=a.t_end, **kw
            )
            us = row("fem", method, wname, wall, res, base)
            base = base or us
    rng = np.random.default_rng(0)
    n = a.cells
    shape = CellShape(beta=4.0)
    x = np.column_stack([rng.uniform(0, 10, n), rng.uniform(0, 10, n), np.full(n, 0.5)]) * UM
    p = np.column_stack([rng.normal(size=n), rng.normal(size=n), np.zeros(n)])
    lying = Cells(x, p, shape)
    dt = 2e-5
    print(f"# sliding: {n} cells lying on the floor, pushed into it, {1000} steps")
    for method in ("euler", "rk4"):
        base = None
        plane = Walls(PlaneWall((0, 0, 0), (0, 0, 1)))
        posts = Walls(
            PlaneWall((0, 0, 0), (0, 0, 1)),
            CircularPost((30 * UM, 5 * UM), 4 * UM),
            CircularPost((50 * UM, 5 * UM), 4 * UM),
        )
        for wname, walls, ws in (
            ("none", None, None),
            ("plane beads", plane, "beads"),
            ("plane spheroid", plane, "spheroid"),
            ("posts beads", posts, "beads"),
            ("posts spheroid", posts, "spheroid"),
        ):
            wall, res = timed(
                Uniform((1e-3, 0, -1e-4)),
                lying,
                1000 * dt,
                integrator=method,
                dt=dt,
                save_every=1000 * dt,
                physics=Physics.none(),
                walls=walls,
                wall_shape=ws,
            )
            us = row("sliding", method, wname, wall, res, base)
            base = base or us
    print("target: a step with contacts active <= 2x a contact-free step for a cell near a wall")
    paper_vs_projection(max(a.cells // 4, 20))
    info = dict(
        commit=git_hash(),
        machine=platform.machine(),
        processor=platform.processor(),
        python=platform.python_version(),
        cells=a.cells,
        t_end=a.t_end,
    )
    if a.json:
        with open(a.json, "w") as f:
            json.dump(dict(info=info, rows=ROWS), f, indent=1)
    if a.md:
        with open(a.md, "w") as f:
            f.write(markdown(info, ROWS))


def markdown(info, rows):
    """The rows as a table: cost per accepted cell-step, and its ratio to the same cells'
    step without walls, measured side by side in one run."""
    out = [
        "# Cost of wall contacts per cell-step (benchmarks/bench_contacts.py)",
        "",
        f"Commit {info['commit']}, {info['machine']}, Python {info['python']}; "
        f"beta = 4, best of 3 after a warm-up. `fem`: {info['cells']} cells seeded, those "
        f"0.8-2.5 um from a wall of a meshed post array kept, {info['t_end']:g} s each. "
        "`sliding`: every step in contact with analytic walls. `ratio`: against the first "
        "row of the same scene and method (no walls).",
        "",
        "| scene | method | walls | us/step | ratio | steps | in contact |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        out.append(
            f"| {r['scene']} | {r['method']} | {r['walls']} | {r['us_per_step']:.2f} | "
            f"{r['ratio']:.2f} | {r['steps']} | {r['contact_fraction']:.1%} |"
        )
    return "\n".join(out) + "\n"


def overlaps(res, shape, walls):
    """Deepest bead overlap (m, >= 0) of each saved state."""
    bm = BeadModel(shape)
    out = []
    for c in range(res.n_cells):
        for k in range(len(res.t)):
            x, q = res.position[c, k], res.quaternion[c, k]
            if np.isfinite(x[0]):
                g = walls.signed_distance(bm.world_positions(x, q)) - bm.bead_radius
                out.append(max(-g.min(), 0.0))
    return np.array(out)


def paper_vs_projection(n):
    rng = np.random.default_rng(5)
    shape = CellShape(beta=4.0)
    U = 1e-3
    scenes = {
        "plane": (
            Walls(PlaneWall((0, 0, 0), (0, 0, 1))),
            Uniform((0.3 * U, 0, -U)),
            np.column_stack([rng.uniform(-5, 5, n), rng.uniform(-5, 5, n), rng.uniform(3, 5.5, n)])
            * UM,
        ),
        "circle": (
            Walls(CircularPost((0, 0), 4 * UM)),
            Uniform((U, 0, 0)),
            np.column_stack([rng.uniform(-11, -7, n), rng.uniform(-4, 4, n), rng.uniform(0, 10, n)])
            * UM,
        ),
        "ellipse": (
            Walls(EllipticalPost((0, 0), 5 * UM, 2.5 * UM, 0.6)),
            Uniform((U, 0, 0)),
            np.column_stack([rng.uniform(-12, -8, n), rng.uniform(-4, 4, n), rng.uniform(0, 10, n)])
            * UM,
        ),
    }
    print(f"# inertial model, beta = 4, {n} approaches per wall, saved 100 times each")
    print(f"{'wall':>8} {'rule':>10} {'states > 1e-3 a':>16} {'deepest / a':>12} {'s':>6}")
    for name, (walls, flow, x) in scenes.items():
        p = rng.normal(size=(n, 3))
        for rule in ("projection", "paper"):
            t_end = 12 * UM / U
            t0 = time.perf_counter()
            res = simulate(
                flow,
                Cells(x, p, shape),
                t_end,
                model="inertial",
                rtol=1e-6,
                save_every=t_end / 100,
                physics=Physics.none(),
                walls=walls,
                contact=rule,
                wall_shape="beads",  # both rules on the bead envelope, as the paper
            )
            wall = time.perf_counter() - t0
            ov = overlaps(res, shape, walls)
            print(
                f"{name:>8} {rule:>10} {np.mean(ov > 1e-3 * shape.a):16.2%} "
                f"{ov.max() / shape.a:12.2e} {wall:6.2f}"
            )


if __name__ == "__main__":
    main()
