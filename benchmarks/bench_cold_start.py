"""Cold start: the first ``case.run()`` of a small case from an empty numba cache.

Each run is a fresh interpreter with ``NUMBA_CACHE_DIR`` pointed at a new, empty folder, so
nothing compiled before is reused (the field itself comes from the case cache: solving is not
compilation). The child process times, in order: importing the packages, loading the case,
getting its field (solved once and cached, so later repeats only read it), the first
``case.run()`` (compilation plus tracking) and a second ``case.run()`` in the same process
(tracking only). Compilation is the first run minus the second. A last child runs the same
case on the cache the first child left behind: what a researcher's second session costs.

    python benchmarks/bench_cold_start.py [--rows 4] [--repeat 1]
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
case.run()
t4 = time.perf_counter()
case.run()
t5 = time.perf_counter()
json.dump({"import_s": t1 - t0, "load_s": t2 - t1, "field_s": t3 - t2,
           "first_run_s": t4 - t3, "second_run_s": t5 - t4}, sys.stdout)
"""


def child(rows: int, cache_dir: str) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    code = CHILD.replace("ROWS", str(int(rows)))
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=False
    )
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-3000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=4, help="post rows of the case (default 4)")
    ap.add_argument("--repeat", type=int, default=1, help="cold runs (default 1)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as warmup:
        child(args.rows, warmup)  # solves and caches the field, so the cold runs only read it
    rows = []
    for i in range(args.repeat):
        with tempfile.TemporaryDirectory() as cache:
            t = time.perf_counter()
            cold = child(args.rows, cache)
            cold["process_s"] = time.perf_counter() - t
            warm = child(args.rows, cache)
        cold["compile_s"] = cold["first_run_s"] - cold["second_run_s"]
        print(
            f"cold {i + 1}: import {cold['import_s']:.1f} s, field {cold['field_s']:.1f} s, "
            f"first run {cold['first_run_s']:.1f} s, second {cold['second_run_s']:.2f} s, "
            f"compilation {cold['compile_s']:.1f} s; next session (cached) first run "
            f"{warm['first_run_s']:.2f} s, import {warm['import_s']:.1f} s",
            flush=True,
        )
        rows.append({"cold": cold, "cached": warm})
    print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
