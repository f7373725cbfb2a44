"""Benchmark of FlowField evaluation: velocity + gradient evaluations per second.

Side by side on one mesh (a perturbed structured channel, default ~1.3e5 tets):

(a) batched global lookup (bin grid) + evaluation of random points;
(b) warm-started walks: every point moved by a small random step from its previous position,
    ``guess`` = previous elements, batched (random order, and sorted by element);
(c) single-point calls through the Python API (per-call microseconds);
(d) scikit-fem's generic path, ``basis.probes`` (element_finder; values only) on a few
    thousand points in chunks of 200 (its memory grows with the square of the chunk).

Run with ``NUMBA_NUM_THREADS=1`` (the kernels are serial: numbers are per core)::

    NUMBA_NUM_THREADS=1 python benchmarks/bench_field.py
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from skfem import Basis, ElementTetP2, MeshTet  # noqa: E402

from flowfem.field import FlowField  # noqa: E402

SIZE = np.array([200e-6, 100e-6, 20e-6])  # channel (m)


def build(cells, seed):
    """Perturbed structured channel mesh and a Poiseuille-like P2 velocity."""
    m = MeshTet.init_tensor(*(np.linspace(0, s, n + 1) for s, n in zip(SIZE, cells, strict=True)))
    p = m.p.copy()
    inner = np.all((p > 1e-12) & (p < SIZE[:, None] - 1e-12), axis=0)
    h = (SIZE / np.array(cells))[:, None]
    p[:, inner] += 0.1 * h * np.random.default_rng(seed).uniform(-1, 1, (3, inner.sum()))
    m = MeshTet(p, m.t).with_boundaries(
        {
            "inlet": lambda x: x[0] < 1e-12,
            "outlet": lambda x: x[0] > SIZE[0] - 1e-12,
            "wall": lambda x: (x[0] > 1e-12) & (x[0] < SIZE[0] - 1e-12),
        }
    )
    basis = Basis(m, ElementTetP2(), intorder=1)
    x, y, z = basis.doflocs
    prof = 16 * y * (SIZE[1] - y) * z * (SIZE[2] - z) / (SIZE[1] * SIZE[2]) ** 2
    u = 1e-3 * np.stack([prof, 0.1 * prof * np.sin(x / SIZE[0] * 6), 0.0 * x])
    return m, basis, u, FlowField.from_skfem(m, u, np.zeros(m.p.shape[1]))


def timed(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, nargs=3, default=(60, 30, 12), help="cells per axis")
    ap.add_argument("--points", type=int, default=200_000, help="points per batch")
    ap.add_argument("--step", type=float, default=0.1, help="warm step / cell size")
    ap.add_argument("--single", type=int, default=20_000, help="single-point calls")
    ap.add_argument("--generic", type=int, default=2_000, help="points for scikit-fem probes")
    ap.add_argument("--repeat", type=int, default=5, help="best of this many runs")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    mesh, basis, u, field = build(args.cells, args.seed)
    t_build = time.perf_counter() - t0
    print(f"{field!r}\nbuild (mesh + FlowField): {t_build:.1f} s")
    rng = np.random.default_rng(args.seed + 1)
    n = args.points
    pts = rng.uniform(0, 1, (n, 3)) * SIZE
    field.evaluate(pts[:10])  # compile / load the numba cache
    h = (SIZE / np.array(args.cells)).min()
    rows = []

    t = timed(lambda: field.evaluate(pts), args.repeat)
    rows.append(("(a) batched, global bin search", n, t))
    _, _, e0 = field.evaluate(pts)
    moved = pts + args.step * h * rng.normal(size=pts.shape)
    before = field.locate_stats
    t = timed(lambda: field.evaluate(moved, guess=e0), args.repeat)
    st = {k: v - before[k] for k, v in field.locate_stats.items()}
    walk_share = st["walk"] / max(sum(st.values()), 1)
    rows.append((f"(b) warm walk, random order ({walk_share:.1%} walked)", n, t))
    order = np.argsort(e0, kind="stable")
    ps, ms, es = pts[order], moved[order], e0[order]
    t = timed(lambda: field.evaluate(ms, guess=es), args.repeat)
    rows.append(("(b) warm walk, points sorted by element", n, t))

    ns = min(args.single, n)
    xs = [ms[i] for i in range(ns)]
    gs = [int(g) for g in es[:ns]]

    def single():
        for x, g in zip(xs, gs, strict=True):
            field.evaluate(x, guess=g)

    t = timed(single, args.repeat)
    rows.append(("(c) single-point evaluate(x, guess)", ns, t))

    ng = min(args.generic, n)
    chunks = [ps[i : i + 200].T for i in range(0, ng, 200)]

    def generic():
        for c in chunks:
            probe = basis.probes(c)
            np.stack([probe @ u[k] for k in range(3)])

    t_gen = timed(generic, 1)
    rows.append(("(d) scikit-fem basis.probes (values only)", ng, t_gen))

    gen_rate = ng / t_gen
    print(
        f"\nmesh: {field.n_elements} tets, {field.n_nodes} P2 nodes; "
        f"warm step {args.step} x cell ({args.step * h * 1e6:.2f} um); "
        f"NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS')}"
    )
    print(f"{'method':<54}{'points':>9}{'time s':>9}{'eval/s':>11}{'us/eval':>9}{'x generic':>11}")
    for name, npts, t in rows:
        rate = npts / t
        print(
            f"{name:<54}{npts:>9}{t:>9.3f}{rate:>11.3g}{1e6 / rate:>9.3f}{rate / gen_rate:>11.1f}"
        )
    nw = min(20_000, n)
    t_wall = timed(lambda: field.wall_distance(pts[:nw]), args.repeat)
    print(
        f"wall_distance (exact, bin shells): {nw / t_wall:.3g} points/s "
        f"({1e6 * t_wall / nw:.2f} us/point)"
    )
    print(
        "\n(a)-(c): velocity + gradient; (d): velocity only. Targets: >= 5e6 eval/s per core "
        "with warm start, >= 20x the generic path."
    )


if __name__ == "__main__":
    main()
