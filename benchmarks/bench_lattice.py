"""DLD lattice cells: solve time against trajectory accuracy, and ensembles through 100 rows.

``mesh``: for each post mesh size ``h`` of a ladder, the lattice cell of Fig. 4 design A
(8 um circular posts, gap 4 um, eps 0.1, H = 10 um) is meshed and solved (both forcings) on
``h`` and on ``h / 2`` (``h_max = 3 h`` away from the post, so both halve); deterministic
cells are tracked 50 rows in both fields and the largest difference of their row crossings
(y and z where each row's cell boundary is crossed) is the trajectory error of ``h``, per
probe (a 1 um sphere, a 3 um sphere, a beta = 2 rod). Prints DOFs, mesh and solve times (s),
the errors (um), and the coarsest ``h`` within ``--target`` (default 0.1 um).

``spin``: the 3 um sphere from four initial orientations on one mesh (the bead envelope the
walls see turns with the sphere: the spread is the contact model's own error).

``finite``: the periodic cell's velocity against a finite array's interior cell, the lattice
driven along x, by a pure axial gradient, and matched to the interior's mean velocity; the
widths in ``--fine`` also on the 2x finer meshes (the finite array's own mesh error).

``walls``: the cost per cell-step of the ensemble's Brownian rods (``lattice_circular``,
beta = 4, from row 0) with the walls seeing the spheroid (the designed posts in closed form,
``walls="design"``, and the mesh's triangles), the bead envelope, and no walls, measured side
by side (best of two after a warm-up) at the case's dt, and the ratios to no walls.

``steps``: the drift error of the ensemble's fixed steps: deterministic spheres and rods of a
lattice case with the designed walls, Euler's method at the device's motion bound and above it
(steps sized by their motion), against DOPRI5 at rtol 1e-9.

``ensemble``: Brownian cells (Euler-Maruyama, walls on) through 100 rows of a lattice case on
a local Dask cluster of ``--workers`` processes, after a warm-up ensemble that fills the
kernel cache; prints the wall time, the cell-step rate and the mean displacement per row
(95 % interval); ``--walls`` and ``--dt`` replace the case's.

Usage::

    python benchmarks/bench_lattice.py mesh [--sizes 1.2 0.85 0.6] [--json out.json]
    python benchmarks/bench_lattice.py spin [--h 0.6] [--json out.json]
    python benchmarks/bench_lattice.py finite [--h 1.2] [--posts 5 9 13] [--fine 5] [--json o.json]
    python benchmarks/bench_lattice.py walls [--cells 20] [--t-end 0.03] [--json out.json]
    python benchmarks/bench_lattice.py steps [--rows 30] [--dt 2e-5] [--json out.json]
    python benchmarks/bench_lattice.py ensemble [--cells 1000] [--workers 2] [--walls design]
        [--dt 2e-5] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time

import numpy as np

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from cases.analysis import row_crossings  # noqa: E402
from flowfem.geometry import UM  # noqa: E402
from flowfem.lattice import circular_post_cell  # noqa: E402
from flowfem.lattice_field import lattice_field  # noqa: E402
from flowfem.lattice_mesh import build_lattice_mesh  # noqa: E402
from flowfem.periodic_stokes import solve_lattice  # noqa: E402
from flowfem.provenance import git_hash  # noqa: E402
from tracker import Cells, CellShape, Physics, simulate  # noqa: E402

ROWS = 50
U0 = 1e-3  # m/s: overdamped cells without Brownian motion or gravity follow the same paths at
# any speed (Stokes flow is linear), so the speed only scales time


def design_a(height=10 * UM):
    return circular_post_cell(post_diameter=8 * UM, gap=4 * UM, row_shift=0.1, height=height)


def solved(cell, h_post, cache):
    t0 = time.perf_counter()
    lm = build_lattice_mesh(cell, h_post=h_post, h_max=3 * h_post, cache_dir=cache)
    t_mesh = time.perf_counter() - t0
    sol = solve_lattice(lm, mean_velocity=U0, solver="amg", gap_section=False)
    t_solve = time.perf_counter() - t0 - t_mesh
    return sol, {
        "h_post_um": h_post / UM,
        "dofs": int(sol.diagnostics["n_dofs"]),
        "mesh_s": t_mesh,
        "solve_s": t_solve,
        "iterations": sol.diagnostics["iterations"],
        "K_m2": np.asarray(sol.permeability).tolist(),
        "pure_gradient_angle_deg": float(np.degrees(sol.pure_gradient_angle)),
    }


PROBES = ("sphere 1 um", "sphere 3 um", "rod beta 2")


def probe_cells(cell):
    """Spheres of 1 and 3 um (zigzag and bump, Davis's Dc = 1.85 um) and beta = 2 rods, from
    4 starts across a lateral period at the cell face x = -lambda_r / 2, mid-plane."""
    lam = cell.lateral_period
    y = lam * (np.arange(4) + 0.5) / 4 - lam / 2
    x = np.column_stack([np.full(4, -cell.row_period / 2), y, np.full(4, cell.height / 2)])
    shapes = (CellShape(a=0.5 * UM, beta=1.0), CellShape(a=1.5 * UM, beta=1.0), CellShape(beta=2))
    return [(s, x) for s in shapes]


def crossings(field, cell, probes=None, orientation=(1.0, 0.0, 0.0), walls="field"):
    """Row crossings (cells, rows, 2: y and z) of the probe cells, 50 rows (``walls``: the
    mesh's, ``"field"``, or the designed posts, ``"design"``)."""
    out = []
    rows_x = (np.arange(ROWS) + 0.5) * cell.row_period
    for shape, x in probes or probe_cells(cell):
        cells = Cells(x, np.tile(orientation, (len(x), 1)), shape, flow_scale=(3 * U0, 1e3))
        res = simulate(
            field.tracked(ROWS + 1),
            cells,
            3 * (ROWS + 1) * cell.row_period / U0,
            rtol=1e-8,
            walls=walls,
            save_every=cell.row_period / U0 / 40,
            physics=Physics(gravity=False, pressure_gradient=False),
        )
        out.extend(result_crossings(res, rows_x))
    return np.array(out)


def result_crossings(res, rows_x):
    """Row crossings ``(cells, rows, 2)``, y and z where each path crosses each ``rows_x``."""
    pos = res.position
    return np.array([
        np.stack([row_crossings(pos[c, :, 0], pos[c, :, i], rows_x) for i in (1, 2)], 1)
        for c in range(res.n_cells)
    ])  # fmt: skip


def mesh_ladder(sizes_um, target_um, walls="field"):
    cell = design_a()
    rows = []
    with tempfile.TemporaryDirectory() as cache:
        for h in sizes_um:
            sol, info = solved(cell, h * UM, cache)
            fine, finfo = solved(cell, h * UM / 2, cache)
            a = crossings(lattice_field(sol), cell, walls=walls)
            b = crossings(lattice_field(fine), cell, walls=walls)
            d = np.abs(a - b)
            per = d.reshape(len(PROBES), -1, ROWS, 2)
            info["per_probe_max_um"] = {
                k: float(np.nanmax(per[i]) / UM) for i, k in enumerate(PROBES)
            }
            info |= {
                "fine_dofs": finfo["dofs"],
                "fine_solve_s": finfo["solve_s"],
                "trajectory_error_um": float(np.nanmax(d) / UM),
                "rms_error_um": float(np.sqrt(np.nanmean(d**2)) / UM),
                "unmatched_crossings": int(np.isnan(d).sum()),
            }
            rows.append(info)
            print(
                f"h {h:5.2f} um: {info['dofs']:7d} DOFs, mesh {info['mesh_s']:5.1f} s, solve "
                f"{info['solve_s']:5.1f} s | vs h/2 ({finfo['dofs']} DOFs): max "
                f"{info['trajectory_error_um']:.3f} um, rms {info['rms_error_um']:.3f} um "
                f"over {ROWS} rows; max by probe {info['per_probe_max_um']}",
                flush=True,
            )
    ok = [r for r in rows if r["trajectory_error_um"] <= target_um]
    best = max(ok, key=lambda r: r["h_post_um"]) if ok else None
    if best:
        print(
            f"coarsest within {target_um} um: h = {best['h_post_um']} um, "
            f"{best['dofs']} DOFs, mesh + solve {best['mesh_s'] + best['solve_s']:.1f} s"
        )
    else:
        print(f"no size in {sizes_um} within {target_um} um")
    return {"rows": ROWS, "target_um": target_um, "walls": walls, "ladder": rows, "chosen": best}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    m = sub.add_parser("mesh")
    m.add_argument("--sizes", type=float, nargs="+", default=[1.2, 0.85, 0.6])
    m.add_argument("--target", type=float, default=0.1)
    m.add_argument("--walls", choices=("field", "design"), default="field")
    m.add_argument("--json")
    sp = sub.add_parser("spin")
    sp.add_argument("--h", type=float, default=0.6)
    sp.add_argument("--json")
    f = sub.add_parser("finite")
    f.add_argument("--h", type=float, default=1.2)
    f.add_argument("--posts", type=int, nargs="+", default=[5, 9, 13])
    f.add_argument("--fine", type=int, nargs="*", default=[5], help="widths also at h/2")
    f.add_argument("--json")
    w = sub.add_parser("walls")
    w.add_argument("--cells", type=int, default=20)
    w.add_argument("--t-end", type=float, default=0.03)
    w.add_argument("--json")
    st = sub.add_parser("steps")
    st.add_argument("--case", default="lattice_circular")
    st.add_argument("--rows", type=int, default=30)
    st.add_argument("--dt", type=float, nargs="+", default=[2e-5])
    st.add_argument("--json")
    e = sub.add_parser("ensemble")
    e.add_argument("--cells", type=int, default=1000)
    e.add_argument("--workers", type=int, default=2)
    e.add_argument("--case", default="lattice_circular")
    e.add_argument("--walls", choices=("field", "design"), help="default: the case's")
    e.add_argument("--dt", type=float, help="fixed step (s); default: the case's")
    e.add_argument("--json")
    args = ap.parse_args(argv)
    meta = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count()}
    if args.what == "mesh":
        out = mesh_ladder(args.sizes, args.target, args.walls)
    elif args.what == "spin":
        out = spin(args.h)
    elif args.what == "finite":
        out = finite_widths(args.h, args.posts, fine=args.fine)
    elif args.what == "steps":
        out = step_error(args.case, args.rows, args.dt)
    elif args.what == "walls":
        out = wall_cost(args.cells, args.t_end)
    else:
        out = ensemble(args.case, args.cells, args.workers, walls=args.walls, dt=args.dt)
    if args.json:
        meta |= {"commit": git_hash()}
        with open(args.json, "w") as f:
            json.dump(meta | out, f, indent=1)
        with open(os.path.splitext(args.json)[0] + ".md", "w") as f:
            f.write(MARKDOWN[args.what](meta | out))


def _mesh_md(d) -> str:
    lines = [
        f"# Lattice cell: mesh against trajectory error ({d['commit']}, {d['cpus']} CPUs)",
        "",
        "Generated by `benchmarks/bench_lattice.py mesh`. Design A's cell (8 um posts, gap "
        f"4 um, eps 0.1, H 10 um); error: largest difference of the probes' row crossings over "
        f"{d['rows']} rows against the mesh with h and h_max halved"
        + (f"; walls: {d['walls']}." if "walls" in d else "."),
        "",
        "| h_post (um) | DOFs | mesh + solve (s) | error, 1 um sphere (um) | 3 um sphere (um) "
        "| beta 2 rod (um) |",
        "|---|---|---|---|---|---|",
    ]
    for r in d["ladder"]:
        e = r["per_probe_max_um"]
        lines.append(
            f"| {r['h_post_um']:g} | {r['dofs']} | {r['mesh_s'] + r['solve_s']:.1f} | "
            + " | ".join(f"{e[k]:.3f}" for k in PROBES)
            + " |"
        )
    return "\n".join(lines) + "\n"


def _finite_md(d) -> str:
    w0 = d["widths"][0]
    lines = [
        f"# Lattice cell against a finite array's interior ({d['commit']})",
        "",
        f"Generated by `benchmarks/bench_lattice.py finite`: circular posts 8 um, gap 4 um, "
        f"eps {w0['eps']}, {w0['n_rows']} rows, post mesh {w0['h_post_um']} um; the interior "
        "cell (middle row, middle post) of finite arrays of growing width against the lattice "
        "at the same mean speed, with the mean flow along the array (as long side walls impose "
        "it), driven by a pure axial pressure gradient (as in the middle of a wide, short "
        "array), and matched: the combination of the two with the interior cell's own mean "
        "velocity (u_x, u_y). Differences relative to the lattice's max |u|.",
        "",
        "| posts per row | DOFs | rms / max difference | interior flow / lattice flow | "
        "mean u_y / U (finite, lattice) | rms difference, lattice driven by a pure axial "
        "gradient (its mean u_y / U) | rms / max difference, matched lattice | "
        "rms / max difference, matched lattice at h/2 | "
        "lattice mesh error rms / max (h vs h/2) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for w in d["widths"]:
        lines.append(
            f"| {w['n_posts']} | {w['finite_dofs']} | {w['finite_vs_lattice_rms']:.2e} / "
            f"{w['finite_vs_lattice_max']:.2e} | {w['interior_flux_ratio']:.3f} | "
            f"{w['interior_mean_uy_over_U']:+.3f}, {w['lattice_mean_uy_over_U']:+.3f} | "
            f"{w['finite_vs_gradient_lattice_rms']:.2e} "
            f"({w['gradient_lattice_mean_uy_over_U']:+.3f}) | "
            f"{w['finite_vs_matched_lattice_rms']:.2e} / "
            f"{w['finite_vs_matched_lattice_max']:.2e} | "
            f"{w['finite_vs_matched_lattice_h2_rms']:.2e} / "
            f"{w['finite_vs_matched_lattice_h2_max']:.2e} | "
            f"{w['lattice_h_vs_h2_rms']:.2e} / {w['lattice_h_vs_h2_max']:.2e} |"
        )
    fine = [w for w in d["widths"] if "finite_h2_dofs" in w]
    if fine:
        lines += [
            "",
            "The finite array's own mesh error, and the comparison on the finer meshes:",
            "",
            "| posts per row | DOFs at h/2 | finite h vs h/2, rms / max | finite h/2 against "
            "the matched lattice h/2, rms / max |",
            "|---|---|---|---|",
        ]
        for w in fine:
            lines.append(
                f"| {w['n_posts']} | {w['finite_h2_dofs']} | {w['finite_h_vs_h2_rms']:.2e} / "
                f"{w['finite_h_vs_h2_max']:.2e} | "
                f"{w['finite_h2_vs_matched_lattice_h2_rms']:.2e} / "
                f"{w['finite_h2_vs_matched_lattice_h2_max']:.2e} |"
            )
    return "\n".join(lines) + "\n"


def _ensemble_md(d) -> str:
    return (
        f"# Brownian ensemble through a lattice ({d['commit']}, {d['cpus']} CPUs)\n\n"
        f"Generated by `benchmarks/bench_lattice.py ensemble`: {d['cells']} cells "
        f"({d['group']}) of `{d['case']}` through {d['rows']} rows on {d['workers']} Dask "
        f"workers{_ens_setting(d)}: tracking {d['wall_s']:.1f} s (+{d['setup_s']:.1f} s "
        f"set-up), {d['steps']} steps, {d['cell_steps_per_s']:.3g} cell-steps/s; "
        f"{d['counts']}.\n"
    )


def _ens_setting(d) -> str:
    """The walls and step of an ensemble run, where the JSON records them."""
    if "walls" not in d:
        return ""
    m, lo, hi, _ = d["disp_per_row_um"]
    return (
        f" (walls: {d['walls']}, dt {d['dt_s']:g} s; displacement per row {m:.4f} um, "
        f"95 % interval [{lo:.4f}, {hi:.4f}])"
    )


def _spin_md(d) -> str:
    return (
        f"# Lattice: a sphere's path against its orientation ({d['commit']})\n\n"
        f"Generated by `benchmarks/bench_lattice.py spin`: the 3 um sphere, 50 rows, post mesh "
        f"{d['h_post_um']} um ({d['dofs']} DOFs), initial orientations {d['orientations']}: "
        f"largest difference of the row crossings {d['spread_um']:.3f} um.\n"
    )


def _walls_md(d) -> str:
    lines = [
        f"# Lattice: the cost of a Brownian rod's step by wall rule ({d['commit']})",
        "",
        f"Generated by `benchmarks/bench_lattice.py walls`: {d['cells']} cells ({d['group']}) "
        f"of `{d['case']}` from row 0 for {d['t_end_s']:g} s, Euler-Maruyama at the case's dt, "
        "best of two after a warm-up, side by side in one run.",
        "",
        "| walls | us per cell-step | ratio to no walls | steps |",
        "|---|---|---|---|",
    ]
    for r in d["rows"]:
        lines.append(f"| {r['walls']} | {r['us_per_step']:.2f} | {r['ratio']:.2f} | {r['steps']} |")
    return "\n".join(lines) + "\n"


def _steps_md(d) -> str:
    lines = [
        f"# Lattice: the drift error of the ensemble's fixed steps ({d['commit']})",
        "",
        f"Generated by `benchmarks/bench_lattice.py steps`: {d['cells_per_shape']} cells per "
        f"shape of `{d['case']}` across a lateral period, no noise, the designed walls, "
        f"{d['rows']} rows; Euler's method at the device's motion bound and above it (steps "
        "sized by their motion) against DOPRI5 at rtol 1e-9: per cell the largest "
        "row-crossing difference (y, z), its median and largest over the cells whose status "
        "agrees, and the cells that went round a post on the other side.",
        "",
        "| shape | setting | dt (s) | steps | median error (um) | max error (um) | "
        f"off by > {SWITCH_UM:g} um | status differs |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in d["rows_data"]:
        lines.append(
            f"| {r['shape']} | {r['setting']} | {r['dt_s']:.3g} | {r['steps']} | "
            f"{r['median_error_um']:.3f} | {r['max_error_um']:.3f} | {r['switched']} | "
            f"{r['status_differs']} |"
        )
    return "\n".join(lines) + "\n"


MARKDOWN = {
    "mesh": _mesh_md, "spin": _spin_md, "finite": _finite_md, "ensemble": _ensemble_md,
    "walls": _walls_md, "steps": _steps_md,
}  # fmt: skip


def spin(h_um):
    """The 3 um sphere's 50-row path on one mesh from four initial orientations: a sphere's
    orientation is physically meaningless, but the 32-bead envelope the walls see turns with
    it (0.79 to 1 of the radius), so the spread is the contact model's own error."""
    cell = design_a()
    with tempfile.TemporaryDirectory() as cache:
        sol, info = solved(cell, h_um * UM, cache)
    field = lattice_field(sol)
    probe = [probe_cells(cell)[1]]
    axes = ((1.0, 0, 0), (0, 1.0, 0), (0, 0, 1.0), (1.0, 1.0, 0))
    runs = [crossings(field, cell, probe, o) for o in axes]
    spread = max(float(np.nanmax(np.abs(r - runs[0]))) for r in runs[1:]) / UM
    print(f"h {h_um} um: 3 um sphere, orientation spread {spread:.3f} um over {ROWS} rows")
    return {"h_post_um": h_um, "dofs": info["dofs"], "orientations": axes, "spread_um": spread}


def interior_points(cell, n, rng):
    """``n`` random points of the unit cell (the fluid and the post), 1 um clear of floor
    and ceiling."""
    s = rng.uniform(-0.5, 0.5, (n, 2))
    xy = s[:, :1] * cell.a1 + s[:, 1:] * cell.a2
    return np.column_stack([xy, rng.uniform(1 * UM, cell.height - 1 * UM, n)])


def finite_vs_lattice(h_um, eps=0.25, n_rows=9, n_posts=5, fine=False):
    """The periodic cell's flow against a finite array's interior cell (row ``n_rows // 2``,
    post ``n_posts // 2``: 2 lateral periods from a side wall, ``1/eps`` rows from either
    end), on meshes of post size ``h`` (and the lattice at ``h / 2``, to state its own mesh
    error). The lattice is driven three ways: at the finite array's mean speed along x, by a
    pure axial pressure gradient, and *matched*: the combination of those two whose mean
    velocity over the sample points equals the interior cell's (two numbers, the local mean
    flow of homogenisation, not a fit of the field). With ``fine`` the finite array is also
    solved at ``h / 2``: its own mesh error, and the matched lattice against it there."""
    from flowfem.geometry import post_array
    from flowfem.mesh import MeshSizes, build_mesh
    from flowfem.stokes import solve_stokes

    h = h_um * UM
    Q = 0.1e-9 / 60
    lay = post_array(
        post_diameter=8 * UM, gap=4 * UM, row_shift=eps, n_rows=n_rows, n_posts=n_posts,
        height=10 * UM, inlet_length=12 * UM, outlet_length=12 * UM,
    )  # fmt: skip
    p = lay.spec
    U = Q / (p.width * p.height)

    def finite(hh):
        t0 = time.perf_counter()
        sizes = MeshSizes(h_max=3 * hh, h_obstacle=hh)
        dm = build_mesh(lay, sizes, use_cache=False, write_msh=False)
        sol = solve_stokes(dm, flow_rate=Q, solver="amg", rtol=1e-8)
        return sol.field(), int(sol.diagnostics.n_dofs), time.perf_counter() - t0

    fin, fin_dofs, t_fin = finite(h)
    cell = circular_post_cell(post_diameter=8 * UM, gap=4 * UM, row_shift=eps, height=10 * UM)
    lat = {}
    with tempfile.TemporaryDirectory() as cache:
        for k, hh in (("h", h), ("h/2", h / 2)):
            lm = build_lattice_mesh(cell, h_post=hh, h_max=3 * hh, cache_dir=cache)
            sol = solve_lattice(lm, mean_velocity=U, solver="amg", gap_section=False)
            lat[k] = sol.field()
            # the same mean u_x driven by a pure axial pressure gradient
            th = sol.pure_gradient_angle
            lat["gradient " + k] = solve_lattice(
                lm, mean_velocity=U / np.cos(th), direction=(np.cos(th), np.sin(th)),
                solver="amg", gap_section=False,
            ).field()  # fmt: skip
    i0, j0 = n_rows // 2, n_posts // 2
    lam = p.lateral_period
    cy = (j0 + 0.5) * lam + (i0 * eps * lam) % lam  # as post_array places them
    centre = np.array([p.inlet_length + (i0 + 0.5) * p.row_period, cy, 0.0])
    pts = interior_points(cell, 20000, np.random.default_rng(0))
    u_f = fin.velocity(pts + centre)
    u_l, u_l2 = lat["h"].velocity(pts), lat["h/2"].velocity(pts)
    u_g, u_g2 = lat["gradient h"].velocity(pts), lat["gradient h/2"].velocity(pts)
    ok = np.isfinite(u_f[:, 0]) & np.isfinite(u_l[:, 0]) & np.isfinite(u_l2[:, 0])
    umax = np.linalg.norm(u_l2[ok], axis=1).max()
    rms = lambda d: float(np.sqrt(np.mean(np.sum(d**2, axis=1))) / umax)  # noqa: E731

    def matched(u_fin, u_a, u_b, m):
        """``alpha u_a + beta u_b`` with the mean (u_x, u_y) of ``u_fin`` over the points
        ``m``."""
        A = np.column_stack([u_a[m, :2].mean(axis=0), u_b[m, :2].mean(axis=0)])
        c = np.linalg.solve(A, u_fin[m, :2].mean(axis=0))
        return c[0] * u_a + c[1] * u_b

    u_m = matched(u_f, u_l, u_g, ok)
    # the lattice with its own mesh error (lattice_h_vs_h2, below) removed: at h / 2
    u_m2l = matched(u_f, u_l2, u_g2, ok)
    flux_ratio = float(np.sum(u_f[ok, 0]) / np.sum(u_l[ok, 0]))  # the cell's flow share
    out = {
        "h_post_um": h_um, "eps": eps, "n_rows": n_rows, "n_posts": n_posts,
        "interior_flux_ratio": flux_ratio,
        "finite_vs_gradient_lattice_rms": rms(u_f[ok] - u_g[ok]),
        "gradient_lattice_mean_uy_over_U": float(np.mean(u_g[ok, 1]) / U),
        "interior_mean_uy_over_U": float(np.mean(u_f[ok, 1]) / U),
        "lattice_mean_uy_over_U": float(np.mean(u_l[ok, 1]) / U),
        "finite_dofs": fin_dofs, "finite_solve_s": t_fin,
        "mean_speed_m_s": U, "points": int(ok.sum()),
        "finite_vs_lattice_rms": rms(u_f[ok] - u_l[ok]),
        "finite_vs_lattice_max": float(np.abs(u_f[ok] - u_l[ok]).max() / umax),
        "finite_vs_matched_lattice_rms": rms(u_f[ok] - u_m[ok]),
        "finite_vs_matched_lattice_max": float(np.abs(u_f[ok] - u_m[ok]).max() / umax),
        "finite_vs_matched_lattice_h2_rms": rms(u_f[ok] - u_m2l[ok]),
        "finite_vs_matched_lattice_h2_max": float(np.abs(u_f[ok] - u_m2l[ok]).max() / umax),
        "lattice_h_vs_h2_rms": rms(u_l[ok] - u_l2[ok]),
        "lattice_h_vs_h2_max": float(np.abs(u_l[ok] - u_l2[ok]).max() / umax),
    }  # fmt: skip
    msg = (
        f"eps {eps}, {n_rows} rows x {n_posts} posts, h {h_um} um ({fin_dofs} DOFs, "
        f"{t_fin:.0f} s): interior cell vs lattice: rms {out['finite_vs_lattice_rms']:.2e}, "
        f"max {out['finite_vs_lattice_max']:.2e} of max |u|; vs the matched lattice: rms "
        f"{out['finite_vs_matched_lattice_rms']:.2e} (the lattice at h/2: "
        f"{out['finite_vs_matched_lattice_h2_rms']:.2e}); the lattice's own mesh error "
        f"(h vs h/2): rms {out['lattice_h_vs_h2_rms']:.2e}, max {out['lattice_h_vs_h2_max']:.2e}; "
        f"the interior cell carries {flux_ratio:.3f} of the lattice's flow"
    )
    if fine:
        fin2, dofs2, t2 = finite(h / 2)
        u_f2 = fin2.velocity(pts + centre)
        good = ok & np.isfinite(u_f2[:, 0]) & np.isfinite(u_g2[:, 0])
        u_m2 = matched(u_f2, u_l2, u_g2, good)
        d_mesh, d_lat = (u_f - u_f2)[good], (u_f2 - u_m2)[good]
        out |= {
            "finite_h2_dofs": dofs2, "finite_h2_solve_s": t2,
            "finite_h_vs_h2_rms": rms(d_mesh),
            "finite_h_vs_h2_max": float(np.abs(d_mesh).max() / umax),
            "finite_h2_vs_matched_lattice_h2_rms": rms(d_lat),
            "finite_h2_vs_matched_lattice_h2_max": float(np.abs(d_lat).max() / umax),
        }  # fmt: skip
        msg += (
            f"; the finite array's own mesh error (h vs h/2, {dofs2} DOFs, {t2:.0f} s): rms "
            f"{out['finite_h_vs_h2_rms']:.2e}; at h/2 against the matched lattice at h/2: rms "
            f"{out['finite_h2_vs_matched_lattice_h2_rms']:.2e}"
        )
    print(msg, flush=True)
    return out


def finite_widths(h_um, widths, eps=0.25, n_rows=9, fine=()):
    """:func:`finite_vs_lattice` for finite arrays of growing width: the side walls' effect
    on the interior cell as they move away (``fine``: the widths also solved at ``h / 2``)."""
    return {"widths": [finite_vs_lattice(h_um, eps, n_rows, n, n in fine) for n in widths]}


def wall_cost(n_cells, t_end, case_name="lattice_circular", group="beta = 4"):
    """Cost per cell-step of ``n_cells`` Brownian cells of one group with each wall rule."""
    from cases import load_case

    case = load_case(case_name)
    case.field()
    settings = (
        ("design", dict(walls="design", wall_shape="spheroid")),
        ("spheroid", dict(walls="field", wall_shape="spheroid")),
        ("beads", dict(walls="field", wall_shape="beads")),
        ("none", dict(walls=None)),
    )
    rows = []
    for name, kw in settings:
        case.run(groups=[group], count=2, progress=False, t_end=t_end / 10, **kw)  # compile
        best, steps = np.inf, 0
        for _ in range(2):
            t0 = time.perf_counter()
            g = case.run(groups=[group], count=n_cells, progress=False, t_end=t_end, **kw)[group]
            best = min(best, time.perf_counter() - t0)
            steps = int(g.result.stats["accepted"])
        rows.append({"walls": name, "us_per_step": best / steps * 1e6, "steps": steps})
    free = rows[-1]["us_per_step"]
    for r in rows:
        r["ratio"] = r["us_per_step"] / free
        print(f"{r['walls']:>9}: {r['us_per_step']:7.2f} us per cell-step, {r['ratio']:5.2f}x "
              f"no walls ({r['steps']} steps)")  # fmt: skip
    return {"case": case_name, "group": group, "cells": n_cells, "t_end_s": t_end, "rows": rows}


SWITCH_UM = 1.0  # a row crossing off by more than this went round a post on the other side


def _crossing_run(field, cells, t_end, rows_x, **kw):
    """``(row crossings (cells, rows, 2), status, accepted steps, wall s)`` of one run."""
    t0 = time.perf_counter()
    res = simulate(field, cells, t_end, **kw)
    cr = result_crossings(res, rows_x)
    return cr, res.status, int(res.stats["accepted"]), time.perf_counter() - t0


def step_error(case_name, rows, dts):
    """The drift error of the ensemble's fixed steps: deterministic paths (no noise) of the
    spheres and rods of ``case_name`` (its field, the designed walls) over ``rows`` rows with
    Euler's method at the device's motion bound and at each ``dt`` of ``dts`` (above it: steps
    sized by their motion), against DOPRI5 at rtol 1e-9 with the same walls. The error of a
    setting, per cell, is the largest difference of its row crossings (y and z) from the
    reference's; per shape the median and the largest over the cells whose status agrees, and
    how many are off by more than ``SWITCH_UM`` (they went round a post on the other side)."""
    from cases import load_case
    from tracker.contacts import step_motion
    from tracker.step_guard import device_speeds, fixed_step_cap

    case = load_case(case_name)
    field = case.field().field.tracked(rows)
    cell = field.cell
    lam = cell.lateral_period
    n = 8
    y = lam * (np.arange(n) + 0.5) / n - lam / 2
    x0 = np.column_stack([np.full(n, -cell.row_period / 2), y, np.full(n, cell.height / 2)])
    rows_x = (np.arange(rows) + 0.5) * cell.row_period
    shapes = list(case.shapes())
    shapes.insert(1, ("sphere 3 um", CellShape(a=1.5 * UM, beta=1.0)))
    u_mean = case.spec["flow"]["mean_velocity_um_s"] * UM
    t_end = 3 * rows * cell.row_period / u_mean
    kw = dict(
        walls="design", save_every=cell.row_period / u_mean / 40,
        physics=Physics(gravity=False, pressure_gradient=False),
    )  # fmt: skip
    U, _ = device_speeds(field)
    out = []
    for label, sh in shapes:
        cap = fixed_step_cap(sh, step_motion(sh), U, 0.0)
        cells = Cells(x0, np.tile([1.0, 0.0, 0.0], (n, 1)), sh)
        ref = _crossing_run(field, cells, t_end, rows_x, integrator="dopri5", rtol=1e-9, **kw)
        for name, dt in [("at the bound", cap)] + [(f"dt {d:g} s", d) for d in dts]:
            cr, status, steps, wall = _crossing_run(
                field, cells, t_end, rows_x, integrator="euler", dt=dt, **kw
            )
            same = status == ref[1]
            per_cell = np.nanmax(np.abs(cr - ref[0]).reshape(n, -1), axis=1) / UM
            r = {
                "shape": label, "setting": name, "dt_s": dt, "cap_s": cap, "steps": steps,
                "wall_s": wall, "per_cell_error_um": per_cell.tolist(),
                "median_error_um": float(np.median(per_cell[same])),
                "max_error_um": float(per_cell[same].max()),
                "switched": int((per_cell[same] > SWITCH_UM).sum()),
                "status_differs": int((~same).sum()), "reference_steps": ref[2],
            }  # fmt: skip
            out.append(r)
            print(
                f"{label:>12} {name:>16}: {steps:8d} steps, {wall:6.1f} s; row-crossing error "
                f"over {rows} rows, median {r['median_error_um']:.3g} um, max "
                f"{r['max_error_um']:.3g} um; {r['switched']} of {n} off by > {SWITCH_UM} um "
                f"(a different side of a post), status differs for {r['status_differs']}",
                flush=True,
            )
    return {"case": case_name, "rows": rows, "cells_per_shape": n, "rows_data": out}


def ensemble(case_name, n_cells, workers, group="beta = 4", walls=None, dt=None):
    """``n_cells`` Brownian cells of one group of a lattice case through its rows on a
    local Dask cluster; the tracking's wall time, the steps and the cell-step rate. ``walls``
    (``"field"``: the mesh's triangles, ``"design"``: the designed posts) and ``dt`` (s)
    replace the case's where given."""
    from cases import load_case
    from cases.ensemble import run_ensemble

    case = load_case(case_name)
    case.field()  # solved (or loaded) before the clock starts
    kw = {k: v for k, v in (("walls", walls), ("dt", dt)) if v is not None}
    # the kernels compiled into the on-disk cache before the clock starts: the timed run's
    # workers load them (its wall time is the tracking, not a cold compile)
    run_ensemble(
        case, n_cells=workers, groups=[group], n_workers=workers, chunk=1, progress=False, **kw
    )
    t0 = time.perf_counter()
    ens = run_ensemble(
        case, n_cells=n_cells, groups=[group], n_workers=workers, chunk=50, progress=False, **kw
    )
    total = time.perf_counter() - t0
    g = ens.groups[group]
    steps = int(g.steps["accepted"])
    rows = case.layout().spec.n_rows
    out = {
        "case": case_name,
        "group": group,
        "walls": walls or "case",
        "dt_s": dt if dt is not None else case.spec["track"].get("dt_s"),
        "cells": n_cells,
        "rows": rows,
        "workers": workers,
        "wall_s": ens.wall_s,
        "setup_s": ens.setup_s,
        "total_s": total,
        "counts": g.counts,
        "steps": steps,
        "rejected": int(g.steps["rejected"]),
        "cell_steps_per_s": steps / ens.wall_s,
        "disp_per_row_um": [v * 1e6 if isinstance(v, float) else v for v in g.disp_per_row_mean],
    }
    print(
        f"{n_cells} cells ({group}) x {rows} rows of {case_name} on {workers} workers: "
        f"tracking {ens.wall_s:.1f} s (+{ens.setup_s:.1f} s set-up), {steps} steps, "
        f"{out['cell_steps_per_s']:.3g} cell-steps/s; {g.counts}; displacement per row "
        f"{out['disp_per_row_um'][0]:.4f} um [{out['disp_per_row_um'][1]:.4f}, "
        f"{out['disp_per_row_um'][2]:.4f}] (walls {out['walls']}, dt {out['dt_s']:g} s)"
    )
    return out


if __name__ == "__main__":
    main()
