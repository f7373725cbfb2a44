"""Cold start: the first ``case.run()`` of a small case from an empty numba cache.

Each run is a fresh interpreter with ``NUMBA_CACHE_DIR`` pointed at a new, empty folder, so
nothing compiled before is reused (the field itself comes from the case cache: solving is not
compilation). The child process times, in order: importing the packages, loading the case,
getting its field (solved once and cached, so later repeats only read it), the first
``case.run()`` (compilation plus tracking) and a second ``case.run()`` in the same process
(tracking only). Compilation is the first run minus the second, in wall-clock seconds: part
of it runs in a second process (:mod:`flowfem.numba_offload`), so the CPU time of both
processes over the two runs is printed too (``--baseline-env BACTOSIM_NUMBA_OFFLOAD=0``
compiles in one). A last child runs the same case on the cache the first child left behind:
what a researcher's second session costs.

    python benchmarks/bench_cold_start.py [--rows 4] [--repeat 1] [--baseline DIR]

``--baseline DIR``: also run a checkout of another commit (e.g. ``git worktree add
/tmp/base 6cbf864``), alternating with this one, and print the ratio of the compilation
times measured side by side (the machine is shared: only same-run ratios compare).
``--baseline-env VAR=VALUE`` (repeatable): the baseline is this tree with the variable set, e.g.
``BACTOSIM_NUMBA_FLAGS=0`` (:mod:`flowfem.numba_flags` off); ``--inliner-off`` is
``--baseline-env BACTOSIM_NUMBA_INLINER=0`` (:mod:`flowfem.numba_inliner` off).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
from cases import load_case
t1 = time.perf_counter()
case = load_case("posts_circular", overrides={"layout": {"n_rows": ROWS}})
t2 = time.perf_counter()
case.field()
t3 = time.perf_counter()
c3 = time.process_time()
case.run()
t4 = time.perf_counter()
case.run()
t5 = time.perf_counter()
c4 = time.process_time()
import resource
try:
    from flowfem import numba_offload
    numba_offload.shutdown()  # the compile worker's CPU time counts once it has ended
except ImportError:  # a baseline from before the offload
    pass
ch = resource.getrusage(resource.RUSAGE_CHILDREN)
json.dump({"import_s": t1 - t0, "load_s": t2 - t1, "field_s": t3 - t2,
           "first_run_s": t4 - t3, "second_run_s": t5 - t4, "cpu_s": c4 - c3,
           "worker_cpu_s": ch.ru_utime + ch.ru_stime}, sys.stdout)
"""


HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def child(
    rows: int, cache_dir: str, tree: str = HERE, field_cache: str | None = None, extra=None
) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir, PYTHONPATH=tree, **(extra or {}))
    if field_cache:
        env["BACTOSIM_CACHE"] = field_cache
    code = CHILD.replace("ROWS", str(int(rows)))
    out = subprocess.run(
        [sys.executable, "-c", code],
        env=env,
        capture_output=True,
        text=True,
        check=False,
        cwd=tree,
    )
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-3000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def cold_and_cached(rows, tree, field_cache, extra=None):
    """One cold run (empty numba cache) and one on the cache it left."""
    with tempfile.TemporaryDirectory() as cache:
        t = time.perf_counter()
        cold = child(rows, cache, tree, field_cache, extra)
        cold["process_s"] = time.perf_counter() - t
        warm = child(rows, cache, tree, field_cache, extra)
    cold["compile_s"] = cold["first_run_s"] - cold["second_run_s"]
    return {"cold": cold, "cached": warm}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=4, help="post rows of the case (default 4)")
    ap.add_argument("--repeat", type=int, default=1, help="cold runs (default 1)")
    ap.add_argument("--baseline", default=None, help="checkout of a commit to compare with")
    ap.add_argument(
        "--inliner-off",
        action="store_true",
        help="baseline: this tree with flowfem.numba_inliner switched off",
    )
    ap.add_argument(
        "--baseline-env",
        action="append",
        default=[],
        metavar="VAR=VALUE",
        help="baseline: this tree with the environment variable set (repeatable)",
    )
    args = ap.parse_args(argv)
    env = dict(kv.split("=", 1) for kv in args.baseline_env if "=" in kv)
    if len(env) != len(args.baseline_env):
        ap.error(f"--baseline-env takes VAR=VALUE, got {args.baseline_env}")
    if args.inliner_off:
        env["BACTOSIM_NUMBA_INLINER"] = "0"
    if args.baseline and env:
        ap.error("--baseline and a baseline environment are two baselines: give one")
    trees = {"this": (HERE, None)}
    if args.baseline:
        trees["baseline"] = (args.baseline, None)
    elif env:
        trees["baseline"] = (HERE, env)
    rows = []
    with tempfile.TemporaryDirectory() as fields:
        for tree, extra in trees.values():  # solves and caches the field: cold runs read it
            with tempfile.TemporaryDirectory() as warmup:
                child(args.rows, warmup, tree, fields, extra)
        for i in range(args.repeat):
            row = {}
            for name, (tree, extra) in trees.items():
                r = cold_and_cached(args.rows, tree, fields, extra)
                c, w = r["cold"], r["cached"]
                print(
                    f"{name} {i + 1}: import {c['import_s']:.1f} s, field {c['field_s']:.1f} s, "
                    f"first run {c['first_run_s']:.1f} s, second {c['second_run_s']:.2f} s, "
                    f"compilation {c['compile_s']:.1f} s (CPU: this process "
                    f"{c.get('cpu_s', float('nan')):.1f} s, compile worker "
                    f"{c.get('worker_cpu_s', float('nan')):.1f} s); next session (cached) "
                    f"first run {w['first_run_s']:.2f} s",
                    flush=True,
                )
                row[name] = r
            if "baseline" in row:
                ratio = row["baseline"]["cold"]["compile_s"] / row["this"]["cold"]["compile_s"]
                print(f"compilation, baseline / this: {ratio:.2f}", flush=True)
            rows.append(row)
    print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
