"""Benchmark of ensembles: serial against a local Dask cluster, same cells, side by side.

``--cells`` (default 10 000) cells of one group of a paper case (default ``posts_circular``,
default preset, group ``beta = 4``) are seeded by the case's own seeding and tracked over a
short ``--t-end`` (default 5 ms; the fraction of the mean transit through the device it is
gets printed) with Brownian motion on (Euler-Maruyama, ``--dt``), so that every cell's
random stream matters; ``--no-brownian`` keeps the case's deterministic tracking. The same
ensemble runs serially in this process and on a LocalCluster of ``--workers`` processes x 1
thread; the benchmark prints both wall times and the speed-up, checks that every cell's
final state (position, status, time, exit port) is bit-identical and the statistics equal,
and exits with status 1 if not.

Wall times: ``tracking`` is from the first task to the last result (a worker's first task
also loads the compiled kernels and builds the field's locator and wall grids); ``set-up``
is seeding plus, for Dask, starting the cluster and scattering the field. Both runs load the
field from the cache first (not timed).

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_ensemble.py [--cells 10000] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from cases import load_case  # noqa: E402
from cases.ensemble import run_ensemble  # noqa: E402


def _stats(res):
    """The statistics of a result, as plain values (for an exact comparison)."""
    out = {}
    for k, g in res.groups.items():
        out[k] = dict(
            counts=g.counts,
            trapped=[g.trapped_fraction, *g.trapped_ci],
            outlet_hist=g.outlet_hist.tolist(),
            lateral_hist=g.lateral_hist.tolist(),
            lateral_edges=g.lateral_edges.tolist(),
            lateral_mean=[float(v) for v in g.lateral_mean],
            disp_per_row_mean=[float(v) for v in g.disp_per_row_mean],
        )
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--case", default="posts_circular")
    ap.add_argument("--preset", default="default")
    ap.add_argument("--group", default="beta = 4")
    ap.add_argument("--cells", type=int, default=10_000)
    ap.add_argument("--t-end", type=float, default=5e-3, help="s")
    ap.add_argument("--dt", type=float, default=2e-6, help="Euler-Maruyama step (s)")
    ap.add_argument("--no-brownian", action="store_true")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--chunk", type=int, default=128)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", help="write the numbers here")
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    import distributed  # noqa: F401 - its import sets its loggers' levels: quieten after it

    logging.getLogger("distributed").setLevel(logging.WARNING)

    case = load_case(a.case, preset=a.preset)
    cf = case.field()
    over = dict(t_end=a.t_end)
    if not a.no_brownian:
        over |= dict(brownian=True, dt=a.dt, integrator=None)
    kw = dict(n_cells=a.cells, seed=a.seed, groups=[a.group], chunk=a.chunk, progress=False)

    # the fraction of a transit: from the seeding line to the outlet at the seeds' mean speed
    seeding = dict(case.spec["seeding"], count=64)
    from cases.seeding import seed_group

    x, _ = seed_group(cf.field, cf.layout, seeding, 0.5e-6, np.random.default_rng(0))
    out = cf.layout.outlets[0]
    length = float(np.mean(np.abs(out.p0[0] - x[:, 0])))
    transit = length / float(np.linalg.norm(cf.field.velocity(x), axis=1).mean())

    print(f"{a.case} ({a.preset}), group {a.group!r}: {a.cells} cells, t_end {a.t_end:g} s")
    print(f"  mean transit to the outlet ~{transit * 1e3:.1f} ms: t_end is {a.t_end / transit:.1%}")
    print(f"  {'Brownian, dt ' + format(a.dt, 'g') + ' s' if not a.no_brownian else 'no Brownian'}")
    load = os.getloadavg()[0]
    print(
        f"  machine: {platform.machine()}, {os.cpu_count()} CPUs, load average {load:.1f} at start"
    )
    runs = {}
    for name, sched in (("serial", "serial"), (f"dask {a.workers} workers", "local")):
        t0 = time.perf_counter()
        res = run_ensemble(case, scheduler=sched, n_workers=a.workers, **kw, **over)
        runs[name] = (res, time.perf_counter() - t0)
        print(res.summary())

    (ser, t_ser), (dis, t_dis) = runs.values()
    same = ser.same_cells(dis)
    same_stats = json.dumps(_stats(ser)) == json.dumps(_stats(dis))  # NaN == NaN here
    print(f"\n{'run':<18}{'tracking s':>12}{'set-up s':>10}{'total s':>10}{'cells/s':>10}")
    for name, (r, tot) in runs.items():
        print(
            f"{name:<18}{r.wall_s:>12.1f}{r.setup_s:>10.1f}{tot:>10.1f}{a.cells / r.wall_s:>10.0f}"
        )
    print(f"speed-up (tracking): {ser.wall_s / dis.wall_s:.2f}x; total: {t_ser / t_dis:.2f}x")
    print(f"every cell bit-identical: {same}; statistics identical: {same_stats}")
    if a.json:
        body = dict(
            case=a.case,
            preset=a.preset,
            group=a.group,
            cells=a.cells,
            t_end_s=a.t_end,
            transit_s=transit,
            brownian=not a.no_brownian,
            dt_s=a.dt,
            workers=a.workers,
            chunk=a.chunk,
            cpus=os.cpu_count(),
            serial=dict(tracking_s=ser.wall_s, setup_s=ser.setup_s, total_s=t_ser),
            dask=dict(tracking_s=dis.wall_s, setup_s=dis.setup_s, total_s=t_dis),
            speedup_tracking=ser.wall_s / dis.wall_s,
            speedup_total=t_ser / t_dis,
            identical_cells=same,
            identical_stats=same_stats,
            stats=_stats(ser),
        )
        with open(a.json, "w") as f:
            json.dump(body, f, indent=1)
    return 0 if same and same_stats else 1


if __name__ == "__main__":
    raise SystemExit(main())
