"""Stability map of the explicit integrators on the inertial model (issue 6): the measured
largest stable dt / tau_min of Euler and RK4 against linear theory (2 and 2.785), for cells
from oblate to long prolate. tau_min is the fastest relaxation (the spin about the symmetry
axis for prolate cells).

Usage: ``python benchmarks/bench_stability.py [--json out.json]``
"""

from __future__ import annotations

import argparse
import json
import platform
import time

from tracker import CellShape
from tracker.stability import THEORY, explicit_threshold, fastest_relaxation


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    rows = []
    print(f"{'beta':>5} {'tau_min (s)':>12} {'method':>6} {'measured':>9} {'theory':>7} {'rel':>8}")
    for beta in (0.5, 1.0, 2.0, 4.0, 8.0):
        shape = CellShape(beta=beta)
        for method in ("euler", "rk4"):
            t0 = time.perf_counter()
            r = explicit_threshold(method, shape)
            rel = r / THEORY[method] - 1
            rows.append(
                dict(
                    beta=beta,
                    tau_min_s=fastest_relaxation(shape),
                    method=method,
                    measured=r,
                    theory=THEORY[method],
                    rel=rel,
                    wall_s=time.perf_counter() - t0,
                )
            )
            print(
                f"{beta:5.1f} {fastest_relaxation(shape):12.3e} {method:>6} {r:9.4f} "
                f"{THEORY[method]:7.4f} {rel:+8.1e}"
            )
    if a.json:
        info = {"machine": platform.platform(), "python": platform.python_version()}
        with open(a.json, "w") as f:
            json.dump({"machine": info, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
