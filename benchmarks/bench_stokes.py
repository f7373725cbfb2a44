"""Stokes assembly + solve time, iterations and peak memory against DOFs, direct vs AMG.

Runs every case in its own subprocess (so peak memory is per case) on the 200 x 80 x 20 um
duct, side by side in one run, and prints a table plus the AMG iteration-count ratio across
sizes and the AMG-vs-direct difference where both fit. Usage::

    python benchmarks/bench_stokes.py [--sizes 8 5 3 2.2 1.8] [--direct-max 70000] [--json out]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time

CASE = r"""
import json, resource, sys, time, logging
logging.getLogger("skfem").setLevel(logging.WARNING)
import numpy as np
from flowfem.geometry import UM, straight_channel
from flowfem.mesh import MeshSizes, build_mesh
from flowfem.stokes import solve_stokes
h, solver, rtol = float(sys.argv[1]), sys.argv[2], float(sys.argv[3])
t0 = time.perf_counter()
dm = build_mesh(straight_channel(200 * UM, 80 * UM, 20 * UM), MeshSizes(h_max=h * UM),
                use_cache=False, write_msh=False)
t_mesh = time.perf_counter() - t0
sol = solve_stokes(dm, flow_rate=0.1e-9 / 60, solver=solver, rtol=rtol)
d = sol.diagnostics
out = dict(h_um=h, solver=d.solver, dofs=d.n_dofs, tets=dm.quality.n_elements, mesh_s=t_mesh,
           assemble_s=d.timings["assemble_s"] + d.timings["boundary_s"],
           solve_s=d.timings["solve_s"], total_s=d.timings["total_s"], iterations=d.iterations,
           residual=d.residual, mass_balance=d.mass_balance,
           peak_gb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2)
if len(sys.argv) > 4:
    np.save(sys.argv[4], sol.velocity)
print("RESULT " + json.dumps(out))
"""


def run_case(h, solver, rtol, save=None):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    args = [sys.executable, "-c", CASE, str(h), solver, str(rtol)] + ([save] if save else [])
    p = subprocess.run(args, capture_output=True, text=True, env=env)
    for line in p.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    return {"h_um": h, "solver": solver, "error": (p.stderr or p.stdout)[-400:]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument(
        "--sizes",
        type=float,
        nargs="+",
        default=[8, 5, 3, 2.2, 1.8],
        help="mesh sizes h_max in um (default spans ~2e4 to ~1e6 DOFs)",
    )
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument(
        "--direct-max", type=int, default=70_000, help="run the direct solver up to this many DOFs"
    )
    ap.add_argument("--json", default=None, help="write the rows to this JSON file")
    a = ap.parse_args(argv)
    import numpy as np

    rows = []
    tmp = f"/tmp/bench_stokes_{os.getpid()}"
    print(
        f"# {platform.node()} {platform.processor()} python {platform.python_version()}, "
        f"{os.cpu_count()} cores, OPENBLAS_NUM_THREADS=1; duct 200x80x20 um, rtol {a.rtol:g}"
    )
    hdr = (
        f"{'h_um':>5} {'solver':>6} {'DOFs':>9} {'mesh s':>7} {'asm s':>7} {'solve s':>8} "
        f"{'asm+solve':>9} {'its':>4} {'residual':>9} {'mass bal':>9} {'peak GB':>7}"
    )
    print(hdr)
    for h in a.sizes:
        amg = run_case(h, "amg", a.rtol, tmp + "_amg.npy")
        rows.append(amg)
        pair = [amg]
        if "error" not in amg and amg["dofs"] <= a.direct_max:
            d = run_case(h, "direct", a.rtol, tmp + "_direct.npy")
            ua, ud = np.load(tmp + "_amg.npy"), np.load(tmp + "_direct.npy")
            d["amg_vs_direct"] = float(np.abs(ua - ud).max() / np.abs(ud).max())
            rows.append(d)
            pair.append(d)
        for r in pair:
            if "error" in r:
                print(f"{r['h_um']:5.2f} {r['solver']:>6} FAILED: {r['error']}")
                continue
            extra = f"  amg vs direct {r['amg_vs_direct']:.1e}" if "amg_vs_direct" in r else ""
            print(
                f"{r['h_um']:5.2f} {r['solver']:>6} {r['dofs']:9d} {r['mesh_s']:7.1f} "
                f"{r['assemble_s']:7.1f} {r['solve_s']:8.1f} "
                f"{r['assemble_s'] + r['solve_s']:9.1f} {r['iterations']:4d} "
                f"{r['residual']:9.1e} {r['mass_balance']:9.1e} {r['peak_gb']:7.2f}{extra}",
                flush=True,
            )
    its = [r["iterations"] for r in rows if r.get("solver") == "amg" and "error" not in r]
    if its:
        print(
            f"# AMG iterations from {min(r['dofs'] for r in rows if 'dofs' in r):.2e} to "
            f"{max(r['dofs'] for r in rows if 'dofs' in r):.2e} DOFs: {min(its)}..{max(its)}, "
            f"ratio max/min {max(its) / min(its):.2f} (target <= 1.5)"
        )
    for f in (tmp + "_amg.npy", tmp + "_direct.npy"):
        if os.path.exists(f):
            os.remove(f)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(
                {"machine": platform.platform(), "time": time.ctime(), "rows": rows}, fh, indent=1
            )


if __name__ == "__main__":
    main()
