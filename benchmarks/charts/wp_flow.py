"""Flow error against DOFs and wall time, and what it does to a trajectory (issue 6).

Three parts, measured side by side in one run:

* ``duct``: the 60 x 40 x 20 um straight duct against the rectangular-duct series
  (:mod:`flowfem.analytic`), for several mesh sizes and the solver settings ``direct``
  (scipy's SuperLU, up to 3e4 DOFs) and ``amg`` (GMRES + pyamg block preconditioner) at the
  true relative residuals 1e-2, 1e-4 and 1e-8. Errors on a 200 x 100 cell-centred grid over
  the cross-section mid-way along the duct: relative L2 (all three components over the grid,
  relative to the exact axial velocity) and max (largest error over the largest exact speed);
  and the flow-rate error at a fixed pressure drop, ``|G / G_fem - 1|`` with G_fem = -dp/dx
  fitted over the interior vertices (the flow rate itself is imposed, and the FEM flux through
  any section equals it to the mass balance, ~1e-9). Time = mesh + assembly + boundary
  conditions + solve (the mesh time counted for every solver setting on that mesh). P2 theory:
  velocity error ~ h^3 (~ DOFs^-1); the fitted slopes are in ``meta.summary``.
* ``posts``: the circular-post case (``posts_circular``, 6 rows instead of 20) for several
  (h_max, h_obstacle) settings, AMG at rtol 1e-8; the velocity error against the finest mesh at
  random points in the post rows (points inside every mesh), relative L2 and max, also over
  the points at least one cell radius (0.5 um) from every wall.
* ``trajectory``: 4 cells of beta = 1 (spheres) and 4 of beta = 4 (E. coli rods) seeded as the
  case does (a line across one lateral period at x = 6 um, mid-plane, along the flow) and
  tracked through each post field (overdamped, no Brownian motion, ``walls="field"``, DOPRI5 at
  rtol 1e-7). Per mesh and shape, against the finest mesh's cells: the lateral position y where
  a cell crosses the x of each row's posts (inside a gap) and an exit station 1 um before the
  outlet; the largest difference over cells and stations (``dy_max_um``; ``dy_exit_um`` at the
  exit alone); the gap each cell passes in each row and the number of cells whose sequence of
  gaps differs (``n_split``: the cell went round a post on the other side, an O(lateral
  period) difference); the largest y difference before a cell's first differing gap
  (``dy_before_split_um``, the part that is continuous in the field); and the displacement per
  row (least-squares slope over rows 1-6: less than one shift period, so not a bump/zigzag
  measure). ``meta`` records the tracker's own floor (the finest field at rtol 1e-9 against
  1e-7).

The error against the finest mesh underestimates the true error of the next-finest ones (by
1 / (1 - (h_ref / h)^p) for order p). Data: ``docs/charts/flow_error.{json,csv}``; chart
``docs/charts/flow_error.png``.

The default run takes 4-8 minutes on a shared 2-core machine (peak memory ~4 GB, the finest
post mesh); ``--quick`` (4 duct meshes, 4 post meshes with 2.5/1.4 as the reference) about one
minute, plus ~2 minutes the first time the tracker's kernels compile. ``--quick`` writes the
same file names: give ``--out`` to keep the full run's data.

Usage: ``python -m benchmarks.charts.wp_flow [--quick] [--plot-only] [--out DIR]``
"""

from __future__ import annotations

import gc
import logging
import math
import os
import resource
import time

import numpy as np

from benchmarks.charts.chartio import chart_main, load_rows, stamp

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
logging.getLogger("skfem").setLevel(logging.WARNING)

NAME = "flow_error"
UM = 1e-6
Q = 0.1e-9 / 60  # 0.1 uL/min
DUCT = (60 * UM, 40 * UM, 20 * UM)  # length, width, height
DUCT_SIZES = (8.0, 6.0, 4.5, 3.5, 2.5, 1.8, 1.4)
DUCT_SIZES_QUICK = (8.0, 5.0, 3.5, 2.5)
SOLVERS = (("amg", 1e-8), ("amg", 1e-4), ("amg", 1e-2), ("direct", 1e-8))  # direct: no rtol
DIRECT_MAX = 30_000  # scipy's SuperLU: 5-7 s at 2.8e4 DOFs, 68 s at 6.6e4 on this box
N_ROWS = 6
# (h_max, h_obstacle) um, coarse to fine; the last one is the reference. 3.3/2.0 is the
# case's default preset, 2.5/1.0 its paper preset.
POSTS = ((5.0, 3.0), (4.0, 2.5), (3.3, 2.0), (2.5, 1.4), (2.5, 1.0), (2.0, 0.8), (2.0, 0.7))
POSTS_QUICK = ((5.0, 3.0), (4.0, 2.5), (3.3, 2.0), (2.5, 1.4))
SHAPES = ("beta = 1", "beta = 4")
N_CELLS = 4
TRACK_RTOL = 1e-7
TOL_UM = 0.1  # the trajectory error asked about: "below 0.1 um"


def _peak_gb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2


def _solve(dm, solver, rtol):
    from flowfem.stokes import solve_stokes

    return solve_stokes(dm, flow_rate=Q, solver=solver, rtol=rtol)


def _timings(sol, mesh_s):
    d = sol.diagnostics
    asm = d.timings["assemble_s"] + d.timings["boundary_s"]
    return dict(
        mesh_s=mesh_s,
        assemble_s=asm,
        solve_s=d.timings["solve_s"],
        time_s=mesh_s + asm + d.timings["solve_s"],
        iterations=d.iterations,
        residual=d.residual,
        mass_balance=d.mass_balance,
    )


def _mesh(layout, sizes):
    from flowfem.mesh import build_mesh

    t0 = time.perf_counter()
    dm = build_mesh(layout, sizes, use_cache=False, write_msh=False)
    return dm, time.perf_counter() - t0


# ------------------------------------------------------------------------------ duct
def duct_errors(sol, ny=200, nz=100):
    """Errors of a duct solution against the series (see the module docstring)."""
    from flowfem.analytic import duct_pressure_gradient, duct_velocity

    L, W, H = DUCT
    mu = sol.viscosity
    G = duct_pressure_gradient(Q, W, H, mu)
    y = (np.arange(ny) + 0.5) * W / ny
    z = (np.arange(nz) + 0.5) * H / nz
    Y, Z = np.meshgrid(y, z)
    pts = np.column_stack([np.full(Y.size, L / 2), Y.ravel(), Z.ravel()])
    u = sol.field().velocity(pts)
    ue = duct_velocity(pts[:, 1], pts[:, 2], W, H, G, mu)
    du = u.copy()
    du[:, 0] -= ue
    err = np.linalg.norm(du, axis=1)
    x = sol.device.mesh.p
    m = (x[0] > 0.1 * L) & (x[0] < 0.9 * L)
    slope = np.polyfit(x[0][m], sol.pressure[m], 1)[0]
    return dict(
        l2=float(np.sqrt(np.mean(err**2) / np.mean(ue**2))),
        max=float(err.max() / ue.max()),
        dpdx_err=float(abs(-slope / G - 1)),
        q_err=float(abs(G / -slope - 1)),
    )


def run_duct(sizes):
    from flowfem.geometry import straight_channel
    from flowfem.mesh import MeshSizes

    L, W, H = DUCT
    layout = straight_channel(L, W, H)
    rows = []
    for h in sizes:
        dm, mesh_s = _mesh(layout, MeshSizes(h_max=h * UM))
        tets = dm.quality.n_elements
        h_eff = (L * W * H / tets) ** (1 / 3) / UM
        for solver, rtol in SOLVERS:
            if solver == "direct" and rows and rows[-1]["dofs"] > DIRECT_MAX:
                continue
            sol = _solve(dm, solver, rtol)
            r = dict(
                part="duct",
                setting=solver if solver == "direct" else f"amg rtol {rtol:g}",
                h_max_um=h,
                h_eff_um=h_eff,
                dofs=sol.diagnostics.n_dofs,
                tets=tets,
                **_timings(sol, mesh_s),
                **duct_errors(sol),
            )
            rows.append(r)
            print(
                f"duct h {h:4.2f} {r['setting']:>13} {r['dofs']:8d} DOFs {r['time_s']:7.2f} s "
                f"({r['iterations']:3d} it)  L2 {r['l2']:.2e} max {r['max']:.2e} "
                f"Q at fixed dp {r['q_err']:.1e}",
                flush=True,
            )
            del sol
        del dm
        gc.collect()
    return rows


def fit_slope(x, y):
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    if ok.sum() < 2:
        return math.nan
    return float(np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)[0])


def duct_slopes(rows):
    """Fitted log-log slopes of the L2 and max errors against h_eff and against DOFs."""
    out = {}
    for setting in sorted({r["setting"] for r in rows}):
        rs = [r for r in rows if r["setting"] == setting]
        if len(rs) < 2:
            continue
        h = [r["h_eff_um"] for r in rs]
        n = [r["dofs"] for r in rs]
        out[setting] = {
            "l2_vs_h": fit_slope(h, [r["l2"] for r in rs]),
            "max_vs_h": fit_slope(h, [r["max"] for r in rs]),
            "l2_vs_dofs": fit_slope(n, [r["l2"] for r in rs]),
            "q_err_vs_h": fit_slope(h, [r["q_err"] for r in rs]),
            "points": len(rs),
        }
    return out


# ------------------------------------------------------------------------------ posts
def posts_case(h_max, h_obs):
    from cases import load_case

    return load_case(
        "posts_circular",
        overrides={
            "layout": {"n_rows": N_ROWS},
            "mesh": {"h_max_um": h_max, "h_obstacle_um": h_obs},
            "seeding": {"count": N_CELLS},
        },
    )


def sample_points(layout, n=20_000, seed=0):
    """Uniform random points over the post rows (x), the full width and height."""
    from flowfem.geometry import PostArrayParams

    posts = layout.params_of(PostArrayParams)
    x0 = posts.inlet_length
    x1 = x0 + posts.n_rows * posts.row_period
    rng = np.random.default_rng(seed)
    return np.column_stack(
        [
            rng.uniform(x0, x1, n),
            rng.uniform(0, posts.width, n),
            rng.uniform(0, layout.height, n),
        ]
    )


def track(case, field, rtol=TRACK_RTOL):
    """Per shape: the tracker Result of the case's seeded cells and its wall time."""
    from cases.seeding import seed_group
    from tracker import Cells, simulate

    layout = case.layout()
    kw = case.track_kwargs(layout) | dict(
        integrator="dopri5", rtol=rtol, save_every=1e-5, brownian=False
    )
    out = {}
    for label, shape in case.shapes():
        if label not in SHAPES:
            continue
        x, p = seed_group(field, layout, case.spec["seeding"], shape.a, np.random.default_rng(0))
        t0 = time.perf_counter()
        res = simulate(field, Cells(x, p, shape), 0.1, **kw)
        out[label] = (res, time.perf_counter() - t0)
    return out


def stations(layout):
    """x of the post centres of each row and of the exit station, 1 um before the outlet."""
    from flowfem.geometry import PostArrayParams

    posts = layout.params_of(PostArrayParams)
    x_exit = posts.inlet_length + posts.n_rows * posts.row_period + posts.outlet_length - 1 * UM
    return np.append(posts.row_centres(), x_exit)


def crossings(res, layout):
    """(cells, rows + 1) lateral positions y (um) where each cell crosses the x of each row's
    posts and the exit station (NaN where it does not)."""
    from cases.analysis import row_crossings

    xs = stations(layout)
    return np.array(
        [
            row_crossings(res.position[c, :, 0], res.position[c, :, 1], xs) / UM
            for c in range(res.n_cells)
        ]
    )


def gaps(y_um, layout):
    """(cells, rows) index of the gap each cell passes in each row, from :func:`crossings`
    (gap k lies between the posts k and k + 1 of a row as
    :func:`flowfem.geometry.post_array` numbers them); -99 where the cell did not reach it."""
    from flowfem.geometry import PostArrayParams

    posts = layout.params_of(PostArrayParams)
    lam, n, shift = posts.lateral_period, posts.n_rows, posts.row_offsets()
    y = y_um[:, :n] * UM
    out = np.full(y.shape, -99, dtype=int)
    ok = np.isfinite(y)
    out[ok] = np.floor((y - shift - 0.5 * lam)[ok] / lam).astype(int)
    return out


def path_errors(y, g, y_ref, g_ref):
    """Trajectory differences of one shape's cells against the reference (see the module
    docstring); NaN crossings (a cell that did not reach a row) count as infinite."""
    dy = np.abs(y - y_ref)
    dy = np.where(np.isfinite(dy), dy, np.inf)
    split = g != g_ref
    before = []
    for c in range(len(y)):
        k = np.nonzero(split[c])[0]
        before.append(dy[c, : k[0]].max(initial=0.0) if len(k) else dy[c].max())
    return dict(
        dy_max_um=float(dy.max()),
        dy_rows_um=float(dy[:, :-1].max()),
        dy_exit_um=float(dy[:, -1].max()),
        dy_before_split_um=float(max(before)),
        n_split=int(split.any(axis=1).sum()),
        first_split_row=int(min([np.nonzero(s)[0][0] for s in split if s.any()], default=-1)),
    )


def run_posts(settings):
    from cases.analysis import displacement_per_row
    from cases.build import make_layout, mesh_sizes

    prows, fields, tracks = [], [], []
    pts = None
    for h_max, h_obs in settings:
        case = posts_case(h_max, h_obs)
        layout = make_layout(case.spec)
        dm, mesh_s = _mesh(layout, mesh_sizes(case.spec))
        tets = dm.quality.n_elements
        sol = _solve(dm, "amg", 1e-8)
        r = dict(
            part="posts",
            setting="amg rtol 1e-08",
            h_max_um=h_max,
            h_obstacle_um=h_obs,
            dofs=sol.diagnostics.n_dofs,
            tets=tets,
            min_dihedral_deg=dm.quality.min_dihedral_deg,
            **_timings(sol, mesh_s),
        )
        t0 = time.perf_counter()
        field = sol.field()
        r["field_s"] = time.perf_counter() - t0
        del sol, dm
        gc.collect()
        r["peak_gb"] = _peak_gb()
        if pts is None:
            pts = sample_points(layout)
        tr = track(case, field)
        r["track_s"] = sum(w for _, w in tr.values())
        tracks.append(
            {
                lab: dict(
                    y=crossings(res, layout),
                    disp=displacement_per_row(res, layout) / UM,
                    status=list(res.status_names),
                    exit_port=list(res.exit_port or []),
                    steps=int(res.stats.get("accepted", 0)),
                )
                for lab, (res, _) in tr.items()
            }
        )
        for t in tracks[-1].values():
            t["gaps"] = gaps(t["y"], layout)
        fields.append(field)
        prows.append(r)
        print(
            f"posts {h_max:3.1f}/{h_obs:3.1f} um {r['dofs']:8d} DOFs {r['time_s']:7.1f} s "
            f"({r['iterations']} it), field {r['field_s']:.1f} s, tracks {r['track_s']:.1f} s, "
            f"peak {r['peak_gb']:.1f} GB",
            flush=True,
        )
    # velocity error against the finest field
    ref = fields[-1]
    inside = np.all([f.contains(pts) for f in fields], axis=0)
    p_in = pts[inside]
    u_ref = ref.velocity(p_in)
    d_wall, _, _ = ref.wall_distance(p_in)
    far = d_wall >= 0.5 * UM
    s_ref = np.linalg.norm(u_ref, axis=1)
    for r, f in zip(prows, fields, strict=True):
        e = np.linalg.norm(f.velocity(p_in) - u_ref, axis=1)
        r.update(
            n_points=int(inside.sum()),
            l2=float(np.sqrt(np.mean(e**2) / np.mean(s_ref**2))),
            max=float(e.max() / s_ref.max()),
            l2_far=float(np.sqrt(np.mean(e[far] ** 2) / np.mean(s_ref[far] ** 2))),
            max_far=float(e[far].max() / s_ref.max()),
            is_ref=f is ref,
        )
    # the tracker's own floor on the finest field
    case = posts_case(*settings[-1])
    layout = case.layout()
    tight = track(case, ref, rtol=1e-9)
    floor = {
        lab: float(np.nanmax(np.abs(crossings(res, layout) - tracks[-1][lab]["y"])))
        for lab, (res, _) in tight.items()
    }
    trows = []
    for r, tr in zip(prows, tracks, strict=True):
        for lab in SHAPES:
            t, t_ref = tr[lab], tracks[-1][lab]
            dd = np.abs(t["disp"] - t_ref["disp"])
            trows.append(
                dict(
                    part="trajectory",
                    setting=lab,
                    h_max_um=r["h_max_um"],
                    h_obstacle_um=r["h_obstacle_um"],
                    dofs=r["dofs"],
                    time_s=r["time_s"],
                    **path_errors(t["y"], t["gaps"], t_ref["y"], t_ref["gaps"]),
                    ddisp_per_row_um=float(np.max(np.where(np.isfinite(dd), dd, np.inf))),
                    cells=len(t["y"]),
                    statuses="+".join(sorted(set(t["status"]))),
                    steps=t["steps"],
                    is_ref=r["is_ref"],
                )
            )
    meta = {
        "n_rows": N_ROWS,
        "sample_points": int(len(pts)),
        "points_in_every_mesh": int(inside.sum()),
        "points_far_from_walls": int(far.sum()),
        "tracker_floor_um": floor,
        "reference": {
            lab: {
                "y_at_rows_um": tracks[-1][lab]["y"].tolist(),
                "gaps": tracks[-1][lab]["gaps"].tolist(),
                "disp_per_row_um": tracks[-1][lab]["disp"].tolist(),
                "status": tracks[-1][lab]["status"],
            }
            for lab in SHAPES
        },
        "dy_at_rows_um": {
            f"{r['h_max_um']}/{r['h_obstacle_um']}": {
                lab: np.abs(tr[lab]["y"] - tracks[-1][lab]["y"]).tolist() for lab in SHAPES
            }
            for r, tr in zip(prows, tracks, strict=True)
        },
        "gaps": {
            f"{r['h_max_um']}/{r['h_obstacle_um']}": {
                lab: tr[lab]["gaps"].tolist() for lab in SHAPES
            }
            for r, tr in zip(prows, tracks, strict=True)
        },
    }
    return prows, trows, meta


def summarize(rows):
    """Fitted slopes, and per post mesh the worst trajectory difference over both shapes."""
    trows = [r for r in rows if r["part"] == "trajectory" and not r["is_ref"]]
    meshes = sorted({(r["dofs"], r["h_max_um"], r["h_obstacle_um"]) for r in trows})
    by_mesh = {}
    for n, hm, ho in meshes:
        rs = [r for r in trows if r["dofs"] == n]
        by_mesh[f"{hm}/{ho}"] = dict(
            dofs=n,
            dy_max_um=max(r["dy_max_um"] for r in rs),
            dy_exit_um=max(r["dy_exit_um"] for r in rs),
            dy_before_split_um=max(r["dy_before_split_um"] for r in rs),
            n_split=sum(r["n_split"] for r in rs),
            cells=sum(r["cells"] for r in rs),
        )
    # coarsest mesh from which on every finer one stays below the tolerance
    coarsest = None
    for k in reversed(list(by_mesh)):
        if by_mesh[k]["dy_max_um"] >= TOL_UM:
            break
        coarsest = k
    prow = [r for r in rows if r["part"] == "posts" and not r["is_ref"]]
    return {
        "duct_slopes": duct_slopes([r for r in rows if r["part"] == "duct"]),
        "posts_l2_vs_dofs": fit_slope([r["dofs"] for r in prow], [r["l2"] for r in prow]),
        "posts_l2_far_vs_dofs": fit_slope([r["dofs"] for r in prow], [r["l2_far"] for r in prow]),
        "trajectory_by_mesh": by_mesh,
        "coarsest_below_tol": coarsest,
        "tol_um": TOL_UM,
    }


# ------------------------------------------------------------------------------ plot
DUCT_STYLE = {
    "direct": "C0",
    "amg rtol 1e-08": "C1",
    "amg rtol 0.0001": "C2",
    "amg rtol 0.01": "C4",
}


def plot(path_json, out_png):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    doc = load_rows(path_json)
    rows = doc["rows"]
    meta = doc["meta"]
    fig, axes = plt.subplots(1, 3, figsize=(16, 5))
    for k, xkey in enumerate(("dofs", "time_s")):
        ax = axes[k]
        for setting, color in DUCT_STYLE.items():
            rs = sorted(
                [r for r in rows if r["part"] == "duct" and r["setting"] == setting],
                key=lambda r: r["dofs"],
            )
            if not rs:
                continue
            x = [r[xkey] for r in rs]
            big = dict(ms=9, mfc="none") if setting == "direct" else {}  # under amg 1e-8
            ax.loglog(x, [r["l2"] for r in rs], "o-", color=color, label=f"duct, {setting}", **big)
            ax.loglog(x, [r["max"] for r in rs], "^:", color=color, ms=4)
        ps = sorted(
            [r for r in rows if r["part"] == "posts" and not r["is_ref"]], key=lambda r: r["dofs"]
        )
        if ps:
            x = [r[xkey] for r in ps]
            ax.loglog(x, [r["l2"] for r in ps], "s-", color="C3", label="posts vs finest, amg 1e-8")
            ax.loglog(x, [r["max_far"] for r in ps], "v:", color="C3", ms=4)
            for r in ps:
                ax.annotate(
                    f"{r['h_max_um']:g}/{r['h_obstacle_um']:g}",
                    (r[xkey], r["l2"]),
                    fontsize=6,
                    color="C3",
                    xytext=(3, -8),
                    textcoords="offset points",
                )
        if k == 0:
            d = [r for r in rows if r["part"] == "duct" and r["setting"] == "amg rtol 1e-08"]
            if d:
                n0 = min(r["dofs"] for r in d)
                e0 = max(r["l2"] for r in d)
                n = np.array([n0, 30 * n0])
                ax.loglog(n, 0.5 * e0 * (n / n0) ** -1.0, "k--", lw=0.8, label="DOFs^-1 (h^3)")
            ax.set_xlabel("DOFs")
        else:
            ax.set_xlabel("wall time (s): mesh + assemble + solve")
        ax.set_ylabel("relative velocity error: L2 (solid), max (dotted)")
        ax.grid(True, which="major", alpha=0.3)
        ax.legend(fontsize=6, ncol=1)
    sl = meta.get("summary", {}).get("duct_slopes", {}).get("amg rtol 1e-08", {})
    axes[0].set_title(
        f"Velocity error vs DOFs (duct L2 slope vs h: {sl.get('l2_vs_h', float('nan')):.2f})",
        fontsize=10,
    )
    axes[1].set_title("Velocity error vs time", fontsize=10)
    ax = axes[2]
    for lab, color in zip(SHAPES, ("C0", "C1"), strict=True):
        ts = sorted(
            [
                r
                for r in rows
                if r["part"] == "trajectory" and r["setting"] == lab and not r["is_ref"]
            ],
            key=lambda r: r["dofs"],
        )
        if not ts:
            continue
        n = [r["dofs"] for r in ts]
        ax.loglog(
            n,
            [max(r["dy_max_um"], 1e-6) for r in ts],
            "o-",
            color=color,
            label=f"{lab}: max |dy| at the rows and the exit",
        )
        ax.loglog(
            n,
            [max(r["dy_rows_um"], 1e-6) for r in ts],
            "s--",
            color=color,
            ms=4,
            label=f"{lab}: in the rows only",
        )
        for r in ts:
            if r["n_split"]:
                ax.annotate(
                    f"{r['n_split']}/{r['cells']} cells round a post on the other side",
                    (r["dofs"], r["dy_max_um"]),
                    fontsize=6,
                    color=color,
                    xytext=(3, 3),
                    textcoords="offset points",
                )
    ax.axhline(TOL_UM, color="k", lw=0.8, ls="--", label=f"{TOL_UM} um")
    fl = meta.get("posts", {}).get("tracker_floor_um", {})
    if fl:
        ax.axhline(
            max(max(fl.values()), 1e-6),
            color="0.5",
            lw=0.8,
            ls=":",
            label="tracker floor (rtol 1e-7 vs 1e-9)",
        )
    ax.set_xlabel("DOFs of the post-array field")
    ax.set_ylabel("trajectory difference from the finest mesh (um)")
    ax.set_title(
        f"Trajectories through {meta.get('posts', {}).get('n_rows', N_ROWS)} rows, "
        f"{N_CELLS} cells per shape",
        fontsize=10,
    )
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=6)
    stamp(axes[0], doc["machine"])
    q = " (quick)" if meta.get("quick") else ""
    fig.suptitle(
        f"Flow error: P2-P1 Stokes, duct vs series, post array vs finest mesh (its max over "
        f"points >= 0.5 um from walls){q}",
        fontsize=11,
    )
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)
    plt.close(fig)
    return out_png


def measure(quick):
    from flowfem.geometry import straight_channel
    from flowfem.mesh import MeshSizes

    t0 = time.perf_counter()
    # warm up gmsh, the solvers and the field kernels before timing
    dm, _ = _mesh(straight_channel(*DUCT), MeshSizes(h_max=10 * UM))
    for solver, rtol in SOLVERS:
        duct_errors(_solve(dm, solver, rtol))
    rows = run_duct(DUCT_SIZES_QUICK if quick else DUCT_SIZES)
    prows, trows, pmeta = run_posts(POSTS_QUICK if quick else POSTS)
    rows += prows + trows
    meta = {
        "quick": quick,
        "duct_um": [v / UM for v in DUCT],
        "flow_rate_m3_s": Q,
        "direct_max_dofs": DIRECT_MAX,
        "posts": pmeta,
        "track": {"integrator": "dopri5", "rtol": TRACK_RTOL, "cells_per_shape": N_CELLS},
        "run_s": time.perf_counter() - t0,
    }
    meta["summary"] = s = summarize(rows)
    for k, v in s["duct_slopes"].items():
        print(f"duct slopes {k}: " + ", ".join(f"{a_}={b:.2f}" for a_, b in v.items()))
    print(
        f"posts L2 slope vs DOFs {s['posts_l2_vs_dofs']:.2f} "
        f"(far from walls {s['posts_l2_far_vs_dofs']:.2f})"
    )
    for k, v in s["trajectory_by_mesh"].items():
        print(
            f"trajectory {k:>8} ({v['dofs']} DOFs): max |dy| {v['dy_max_um']:.3f} um "
            f"(exit {v['dy_exit_um']:.3f}), "
            f"before a split {v['dy_before_split_um']:.3f} um, "
            f"{v['n_split']} of {v['cells']} cells pass a post on the other side"
        )
    print("tracker floor (um):", pmeta["tracker_floor_um"])
    print(f"coarsest mesh below {TOL_UM} um:", s["coarsest_below_tol"])
    print(f"run {meta['run_s']:.0f} s")
    return rows, meta


def main(argv=None):
    chart_main(__doc__, NAME, measure, plot, argv, quick_help="fewer meshes (about 2 minutes)")


if __name__ == "__main__":
    main()
