"""A 2D depth-averaged flow against the 3D solution: error, speed and where it fails (issue 6).

For the cases ``posts_circular`` and ``sieve_trap`` (default preset) the reference is the
case's 3D Taylor-Hood field (``load_case(name).field()``, cached). Measured side by side in
one run:

* 3D time: the cached fields carry no solve record, so the 3D solve is re-timed on the cached
  mesh (``solve_stokes`` with the case's flow settings: assembly + boundary conditions + AMG
  solve; meshing not counted), unless an info JSON with ``solve_s`` lies beside the field.
  A coarser 3D mesh (in-plane sizes x ``COARSE_3D``) is solved too, as the cheap 3D option.
* 2D: :func:`flowfem.depth_averaged.solve_depth_averaged`, Brinkman at several triangle sizes
  (the 3D preset's ``h_max`` and ``h_obstacle`` times ``FACTORS``) and Hele-Shaw
  (``laplacian=False``) at two; time = assembly + sparse direct solve (the 2D meshing time is
  recorded separately, ``mesh_s``).
* Errors against the 3D reference, at random points in the fluid (points where the reference
  is defined; the few where a 2D field is not, on curved walls, are counted in ``missing``):
  relative L2 over the volume (uniform points in the box), at the mid-plane, and at the
  mid-plane by in-plane distance d to the nearest side wall, post or sieve (from the finest 2D
  mesh's boundary), as the local relative L2 ``sqrt(sum |du|^2 / sum |u|^2)`` per bin of d / H.
  ``floor`` is the best any depth-averaged model with a parabolic profile can do: the 3D
  field's own depth average (8-point Gauss in z), reconstructed as ``U 6 z (H - z) / H^2``.
  For the sieve also the aperture: relative L2 inside the aperture slot and the share of the
  flow through it (:func:`cases.sieve.aperture_flux_fraction`).
* Trajectories (posts): 4 rods (beta = 4) from the case's seeding line (x = 6 um, mid-plane,
  along the flow), overdamped, no walls, no Brownian motion, scipy Radau at rtol 1e-6, through
  the 3D field and the finest Brinkman and Hele-Shaw fields; the lateral position y where each
  cell crosses every post row's x and an exit station 10 um past the array: largest and exit
  difference from the 3D cell, rows where the cell passes a different gap (``n_split``).

Data ``docs/charts/depth_averaged.{json,csv}``, chart ``docs/charts/depth_averaged.png``.

Usage: ``python -m benchmarks.charts.wp_depth_averaged [--quick] [--plot-only] [--out DIR]``
"""

from __future__ import annotations

import gc
import json
import logging
import math
import os
import time
from pathlib import Path

import numpy as np

from benchmarks.charts.chartio import chart_main, load_rows, stamp

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
logging.getLogger("skfem").setLevel(logging.WARNING)

NAME = "depth_averaged"
UM = 1e-6
CASES = ("posts_circular", "sieve_trap")
FACTORS = (2.0, 1.0, 0.6, 0.4)
FACTORS_QUICK = (2.0, 1.0)
HS_FACTORS = (1.0, 0.4)
COARSE_3D = 1.4
BINS_H = (0.0, 0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 5.0)
SEED_Y_UM = (22.5, 24.5, 26.5, 28.5)
RTOL = 1e-6


def _rel_l2(du, u):
    den = float(np.sum(u**2))
    return math.sqrt(float(np.sum(du**2)) / den) if den > 0 else float("nan")


def _sizes(case, factor):
    from cases.build import mesh_sizes
    from flowfem.mesh import MeshSizes

    s = mesh_sizes(case.spec).resolve(case.layout())
    return MeshSizes(h_max=s.h_max * factor, h_obstacle=s.h_obstacle * factor, grading=s.grading)


def _flow(case):
    from cases.build import UL_MIN

    f = case.spec["flow"]
    return f["flow_rate_ul_min"] * UL_MIN, f.get("viscosity_pa_s", 8.88e-4), f["solver_rtol"]


def solve_3d(case, sizes, *, cached_mesh):
    """Solve on the case's cached mesh (or mesh ``sizes`` afresh); timings in seconds."""
    from flowfem.mesh import build_mesh
    from flowfem.stokes import solve_stokes

    q, mu, rtol = _flow(case)
    t0 = time.perf_counter()
    dm = build_mesh(case.layout(), sizes, use_cache=cached_mesh, write_msh=False)
    t_mesh = time.perf_counter() - t0
    sol = solve_stokes(dm, flow_rate=q, viscosity=mu, rtol=rtol)
    d = sol.diagnostics
    info = {"mesh_s": None if cached_mesh else t_mesh, "solve_s": d.timings["total_s"]}
    info |= {"dofs": d.n_dofs, "iterations": d.iterations, "tets": dm.quality.n_elements}
    return sol.field(), info


def planar_wall_distance(mesh, ports, xy, spacing=0.02 * UM):
    """In-plane distance (m) from ``xy`` to the mesh's wall edges (all but ports), to within
    ``spacing`` / 2, and the nearest group's name."""
    from scipy.spatial import cKDTree

    pts, names = [], []
    for name, f in mesh.boundaries.items():
        if name in ports:
            continue
        a, b = mesh.p[:, mesh.facets[0, f]].T, mesh.p[:, mesh.facets[1, f]].T
        n = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / spacing)).astype(int)
        t = np.concatenate([np.arange(k + 1) / k for k in n])
        i = np.repeat(np.arange(len(n)), n + 1)
        pts.append(a[i] + t[:, None] * (b - a)[i])
        names += [name] * len(t)
    d, k = cKDTree(np.vstack(pts)).query(xy)
    return d, np.asarray(names)[k]


def depth_average_floor(field, pts, H):
    """The 3D field's depth average at the points' (x, y), reconstructed as a parabola."""
    zg, wg = np.polynomial.legendre.leggauss(8)
    zg, wg = (zg + 1) * H / 2, wg / 2
    xy = np.repeat(pts[:, :2], len(zg), axis=0)
    col = np.column_stack([xy, np.tile(zg, len(pts))])
    u = field.velocity(col).reshape(len(pts), len(zg), 3)
    U = np.einsum("nkc,k->nc", u, wg)
    z = pts[:, 2]
    out = U * (6 * z * (H - z) / H**2)[:, None]
    out[:, 2] = 0.0
    return out


def sample(case, ref, n_vol, n_mid, rng):
    lay = case.layout()
    x0, y0, x1, y1 = lay.bbox()
    H = lay.height
    vol = np.column_stack(
        [rng.uniform(x0, x1, n_vol), rng.uniform(y0, y1, n_vol), rng.uniform(0, H, n_vol)]
    )
    mid = np.column_stack([rng.uniform(x0, x1, n_mid), rng.uniform(y0, y1, n_mid)])
    mid = np.column_stack([mid, np.full(n_mid, H / 2)])
    out = {}
    for key, p in (("vol", vol), ("mid", mid)):
        u = ref.velocity(p)
        ok = np.all(np.isfinite(u), axis=1)
        out[key] = (p[ok], u[ok])
    pa = None
    from flowfem.geometry import SieveTrapParams

    if isinstance(lay.spec, SieveTrapParams):
        from cases.sieve import aperture

        ap = aperture(lay)
        m = 4000
        pa = np.column_stack(
            [
                ap["x"] + rng.uniform(-0.45, 0.45, m) * ap["width"],
                rng.uniform(ap["y_exit"], ap["y_mouth"], m),
                rng.uniform(0, H, m),
            ]
        )
        out["aperture"] = (pa, ref.velocity(pa))
    return out


def errors(case, model, fld, samples, dist, info):
    """One row of errors of ``fld`` against the reference samples, and its distance rows."""
    lay = case.layout()
    H = lay.height
    row = {"kind": "setting", "case": case.name, **info, "model": model}
    miss = 0
    for key in ("vol", "mid"):
        p, u = samples[key]
        v = fld.velocity(p) if hasattr(fld, "velocity") else fld(p)
        ok = np.all(np.isfinite(v), axis=1) & np.all(np.isfinite(u), axis=1)
        miss += int((~ok).sum())
        du = v[ok] - u[ok]
        row[f"l2_{key}"] = _rel_l2(du, u[ok])
        if key == "vol":
            row["max_rel"] = float(np.abs(du).max() / np.abs(u[ok]).max())
        else:
            d = dist[ok]
            row["l2_near"] = _rel_l2(du[d < H / 2], u[ok][d < H / 2])
            row["l2_far"] = _rel_l2(du[d > H], u[ok][d > H])
            dist_rows = []
            for lo, hi in zip(BINS_H[:-1], BINS_H[1:], strict=True):
                sel = (d >= lo * H) & (d < hi * H)
                if sel.sum() >= 20:
                    dist_rows.append(
                        {
                            "kind": "distance",
                            "case": case.name,
                            "label": info["label"],
                            "model": model,
                            "d_lo_H": lo,
                            "d_hi_H": hi,
                            "n": int(sel.sum()),
                            "l2_local": _rel_l2(du[sel], u[ok][sel]),
                        }
                    )
    row["missing"] = miss
    if "aperture" in samples:
        from cases.sieve import aperture_flux_fraction

        p, u = samples["aperture"]
        v = fld.velocity(p) if hasattr(fld, "velocity") else fld(p)
        ok = np.all(np.isfinite(v), axis=1) & np.all(np.isfinite(u), axis=1)
        row["l2_aperture"] = _rel_l2(v[ok] - u[ok], u[ok])
        if hasattr(fld, "velocity"):
            row["aperture_flux_share"] = aperture_flux_fraction(fld, lay)
    return row, dist_rows


class _Floor:
    """The 3D field's depth average, reconstructed with the parabola (not a solver)."""

    def __init__(self, ref, H):
        self.ref, self.H = ref, H

    def __call__(self, p):
        return depth_average_floor(self.ref, p, self.H)


def stations(layout):
    from flowfem.geometry import PostArrayParams

    posts = layout.params_of(PostArrayParams)
    x_end = posts.inlet_length + posts.n_rows * posts.row_period + 10 * UM
    return np.append(posts.row_centres(), x_end)


def crossings(pos, xs):
    """y where a trajectory (T, 3) first reaches each x in ``xs`` (NaN if it never does)."""
    ok = np.all(np.isfinite(pos), axis=1)
    p = pos[ok]
    out = np.full(len(xs), np.nan)
    for k, x in enumerate(xs):
        i = np.flatnonzero(p[:, 0] >= x)
        if len(i) and i[0] > 0:
            a, b = p[i[0] - 1], p[i[0]]
            out[k] = a[1] + (x - a[0]) / (b[0] - a[0]) * (b[1] - a[1])
    return out


def run_trajectories(case, fields, n_cells):
    from tracker import Cells, CellShape, Physics, simulate

    lay = case.layout()
    from flowfem.geometry import PostArrayParams

    posts = lay.params_of(PostArrayParams)
    xs = stations(lay)
    x_out = lay.bbox()[2]
    lam, shift = posts.lateral_period, posts.row_offsets()
    ys = np.array(SEED_Y_UM[:n_cells]) * UM
    x0 = np.column_stack([np.full(len(ys), 6 * UM), ys, np.full(len(ys), lay.height / 2)])
    cells = Cells(x0, np.tile([1.0, 0.0, 0.0], (len(ys), 1)), CellShape(a=0.5 * UM, beta=4.0))
    phys = Physics(pressure_gradient=False, gravity=False)
    ycross, rows = {}, []
    for label, fld in fields.items():
        t0 = time.perf_counter()
        r = simulate(fld, cells, 0.25, integrator="radau", rtol=RTOL, save_every=2e-4, physics=phys)
        wall = time.perf_counter() - t0
        ycross[label] = np.array([crossings(r.position[c], xs) for c in range(len(ys))])
        # "outlet" if the cell reached the outlet, else where it left the fluid (a post: no
        # walls, so a centre that grazes a post can cross it) or "inside" at t_end
        x_end = r.final_position[:, 0]
        ycross[label + ":status"] = [
            "outlet"
            if x > x_out - 1 * UM
            else ("inside" if st == "done" else f"left at x={x / UM:.0f} um")
            for x, st in zip(x_end, r.status_names, strict=True)
        ]
        ycross[label + ":wall"] = wall
        ycross[label + ":rhs"] = r.stats["rhs_evals"]
    ref = ycross["3D"]
    curves = {"x_um": (xs / UM).tolist(), "y0_um": (ys / UM).tolist(), "dy_um": {}}
    for label in fields:
        if label != "3D":
            dy = (ycross[label] - ref) / UM
            curves["dy_um"][label] = [[None if np.isnan(v) else float(v) for v in c] for c in dy]
    for label in fields:
        if label == "3D":
            continue
        y = ycross[label]
        for c in range(len(ys)):
            both = np.isfinite(y[c]) & np.isfinite(ref[c])
            gap = lambda v: np.floor((v[: len(shift)] - shift - lam / 2) / lam)  # noqa: E731
            gb = np.isfinite(y[c, :-1]) & np.isfinite(ref[c, :-1])
            split = int(np.sum(gap(y[c])[gb] != gap(ref[c])[gb]))
            dy = np.abs(y[c] - ref[c])[both]
            rows.append(
                {
                    "kind": "trajectory",
                    "case": case.name,
                    "model": label,
                    "y0_um": ys[c] / UM,
                    "stations_both": int(both.sum()),
                    "dy_max_um": float(dy.max() / UM) if len(dy) else float("nan"),
                    "dy_exit_um": float(abs(y[c, -1] - ref[c, -1]) / UM),
                    "y_exit_3d_um": float(ref[c, -1] / UM),
                    "y_exit_2d_um": float(y[c, -1] / UM),
                    "n_split": split,
                    "status_3d": ycross["3D:status"][c],
                    "status_2d": ycross[label + ":status"][c],
                    "track_wall_s_2d": ycross[label + ":wall"] / len(ys),
                    "track_wall_s_3d": ycross["3D:wall"] / len(ys),
                }
            )
    return rows, curves


def run_case(name, quick, rng):
    from cases import load_case
    from flowfem.depth_averaged import solve_depth_averaged
    from flowfem.mesh2d import build_mesh_2d

    case = load_case(name)
    lay = case.layout()
    H = lay.height
    cf = case.field()
    ref = cf.field
    q, mu, _ = _flow(case)
    info_json = Path(cf.info.get("path", "")).with_suffix(".json")
    rec = json.loads(info_json.read_text()) if info_json.is_file() else {}
    if "solve_s" in rec:
        t3 = {"solve_s": rec["solve_s"], "dofs": rec.get("dofs"), "source": "cached info json"}
    elif quick:
        t3 = {"solve_s": None, "source": "not timed (--quick)"}
    else:
        _, t3 = solve_3d(case, _sizes(case, 1.0), cached_mesh=True)
        t3["source"] = "re-timed in this run on the cached mesh"
        gc.collect()
    print(f"{name}: 3D reference {ref.n_elements} tets, solve {t3['solve_s']} s ({t3['source']})")
    samples = sample(case, ref, 6000 if quick else 20000, 6000 if quick else 20000, rng)
    factors = FACTORS_QUICK if quick else FACTORS
    finest = build_mesh_2d(lay, _sizes(case, min(factors)))
    ports = [p.name for p in lay.ports]
    dist, _ = planar_wall_distance(finest, ports, samples["mid"][0][:, :2])
    rows, drows = [], []
    base = {"label": "3D reference", "h_factor": 1.0, **t3}
    r, _ = errors(case, "3d", ref, samples, dist, base)
    r |= {k: 0.0 for k in ("l2_vol", "l2_mid", "max_rel", "l2_near", "l2_far")}
    rows.append(r)
    if "aperture_flux_share" in r:
        print(f"  3D aperture share {r['aperture_flux_share']:.2e}")
    r, d = errors(case, "floor", _Floor(ref, H), samples, dist, {"label": "3D depth average"})
    rows.append(r)
    drows += d
    fields = {}
    settings = [(True, f) for f in factors] + [(False, f) for f in HS_FACTORS if f in factors]
    for lap, f in settings:
        sz = _sizes(case, f)
        fld = solve_depth_averaged(lay, flow_rate=q, viscosity=mu, laplacian=lap, sizes=sz)
        tm = fld.info["timings"]
        model = "brinkman" if lap else "hele-shaw"
        info = {
            "label": f"{model} x{f:g}",
            "h_factor": f,
            "h_max_um": sz.h_max / UM,
            "h_obstacle_um": sz.h_obstacle / UM,
            "dofs": fld.info["dofs"],
            "triangles": fld.info["triangles"],
            "mesh_s": tm["mesh_s"],
            "solve_s": tm["assemble_s"] + tm["solve_s"],
            "mass_balance": fld.info["mass_balance"],
        }
        r, d = errors(case, model, fld, samples, dist, info)
        rows.append(r)
        drows += d
        ap = f", aperture share {r['aperture_flux_share']:.2e}" if "l2_aperture" in r else ""
        print(
            f"  {info['label']:>16}: {info['dofs']:>7} DOFs, {info['solve_s']:6.2f} s, "
            f"L2 vol {r['l2_vol']:.3f}, mid {r['l2_mid']:.3f}, far {r['l2_far']:.3f}{ap}"
        )
        if f == min(factors):
            fields[model] = fld
    if not quick:
        c3, info = solve_3d(case, _sizes(case, COARSE_3D), cached_mesh=False)
        info |= {"label": f"3D x{COARSE_3D:g}", "h_factor": COARSE_3D}
        r, d = errors(case, "3d-coarse", c3, samples, dist, info)
        rows.append(r)
        print(
            f"  {info['label']:>16}: {info['dofs']:>7} DOFs, {info['solve_s']:6.2f} s "
            f"(mesh {info['mesh_s']:.1f} s), L2 vol {r['l2_vol']:.3f}, mid {r['l2_mid']:.3f}, "
            f"far {r['l2_far']:.3f}"
        )
        drows += d
        # is the 3D profile's departure from the parabola resolved? the same floor, coarse mesh
        s3 = {k: (p, c3.velocity(p)) for k, (p, _) in samples.items()}
        info = {"label": f"3D x{COARSE_3D:g} depth average"}
        r, _ = errors(case, "floor-coarse", _Floor(c3, H), s3, dist, info)
        rows.append(r)
        print(f"  floor: {rows[1]['l2_vol']:.3f} (reference mesh), {r['l2_vol']:.3f} (coarse)")
        del c3, s3
        gc.collect()
    trows, curves = [], None
    if name == "posts_circular":
        n = 2 if quick else len(SEED_Y_UM)
        trows, curves = run_trajectories(case, {"3D": ref, **fields}, n)
    return rows + drows + trows, curves


def plot(jpath, out_png):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    doc = load_rows(jpath)
    rows, meta = doc["rows"], doc["meta"]
    fig, axes = plt.subplots(1, 3, figsize=(17, 5.4), gridspec_kw={"width_ratios": [1.1, 1.1, 0.9]})
    colors = {"posts_circular": "C0", "sieve_trap": "C3"}
    settings = [r for r in rows if r["kind"] == "setting"]
    ax = axes[0]
    for case, col in colors.items():
        rs = [r for r in settings if r["case"] == case]
        b = [r for r in rs if r["model"] == "brinkman"]
        fac = ", x".join(f"{r['h_factor']:g}" for r in b)
        ax.loglog(
            [r["solve_s"] for r in b],
            [r["l2_vol"] for r in b],
            "o-",
            color=col,
            label=f"{case}: Brinkman 2D, sizes x{fac} of 3D",
        )
        for r in b:
            ax.annotate(
                f"{r['dofs'] / 1e3:.0f}k",
                (r["solve_s"], r["l2_vol"]),
                fontsize=6,
                color=col,
                xytext=(2, -9),
                textcoords="offset points",
            )
        hs = [r for r in rs if r["model"] == "hele-shaw"]
        ax.loglog(
            [r["solve_s"] for r in hs],
            [r["l2_vol"] for r in hs],
            "s--",
            color=col,
            mfc="none",
            label=f"{case}: Hele-Shaw 2D",
        )
        for r in [r for r in rs if r["model"] == "3d-coarse"]:
            ax.loglog(
                [r["solve_s"]],
                [r["l2_vol"]],
                "^",
                color=col,
                ms=9,
                label=f"{case}: 3D, sizes x{r['h_factor']:g} ({r['dofs'] / 1e3:.0f}k DOFs)",
            )
        for r in [r for r in rs if r["model"] == "3d" and r.get("solve_s")]:
            ax.axvline(r["solve_s"], color=col, lw=1.0, ls=":")
            ax.annotate(
                f"{case} 3D reference: {r['solve_s']:.0f} s",
                (r["solve_s"], 0.03),
                color=col,
                fontsize=6.5,
                xycoords=("data", "axes fraction"),
                rotation=90,
                ha="right",
                va="bottom",
            )
        for r in [r for r in rs if r["model"] == "floor"]:
            ax.axhline(r["l2_vol"], color=col, lw=0.8, ls="-.")
            ax.annotate(
                "3D field's own depth average (best parabolic model)",
                (0.01, r["l2_vol"]),
                color=col,
                fontsize=6,
                xycoords=("axes fraction", "data"),
                va="bottom",
            )
    ys = [r["l2_vol"] for r in settings if r["l2_vol"] > 0]
    ax.set_ylim(min(ys) / 1.6, max(ys) * 1.8)
    ax.set_xlabel("solve time (s): assembly + linear solve (meshing not counted)")
    ax.set_ylabel("relative L2 velocity error over the volume, vs the 3D reference")
    ax.set_title("(a) error vs wall time", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6, loc="upper right", framealpha=0.9)
    ax = axes[1]
    styles = {"brinkman": "o-", "hele-shaw": "s--", "floor": "-.", "3d-coarse": ":"}
    for case, col in colors.items():
        ds = [r for r in rows if r["case"] == case and r["kind"] == "distance"]
        hf = {r["label"]: r.get("h_factor") or 0.0 for r in settings if r["case"] == case}
        pick = {}
        for r in sorted(ds, key=lambda r: hf.get(r["label"], 0.0)):
            pick.setdefault(r["model"], r["label"])  # the finest of each model
        for model, lab in pick.items():
            rr = [r for r in ds if r["label"] == lab]
            x = [0.5 * (r["d_lo_H"] + r["d_hi_H"]) for r in rr]
            ax.loglog(
                x,
                [r["l2_local"] for r in rr],
                styles.get(model, ":"),
                color=col,
                mfc="none",
                ms=4,
                label=f"{case}: {lab}",
            )
    ax.axvline(1.0, color="k", lw=0.6, ls=":")
    ax.set_xlabel("in-plane distance to the nearest side wall / post / sieve, d / H")
    ax.set_ylabel("local relative L2 error at the mid-plane, vs the 3D reference")
    ax.set_title("(b) error vs distance to the wall (mid-plane)", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6, loc="lower left", framealpha=0.9)
    ax = axes[2]
    tr = meta.get("trajectory")
    if tr:
        x = np.array(tr["x_um"])
        for k, (model, dys) in enumerate(tr["dy_um"].items()):
            for c, dy in enumerate(dys):
                d = np.abs(np.array([np.nan if v is None else v for v in dy], float))
                ax.semilogy(
                    x,
                    np.maximum(d, 1e-3),
                    ("o-", "s--")[k % 2],
                    color=f"C{c}",
                    ms=3,
                    mfc="none",
                    label=f"{model}, y0 = {tr['y0_um'][c]:g} um",
                )
        ax.set_xlabel("x of the post row (um); last point: exit station")
        ax.set_ylabel("|y_2D - y_3D| where the cell crosses x (um)")
        ax.set_title(
            f"(c) rods (beta = 4) through posts_circular, Radau rtol {RTOL:g}", fontsize=10
        )
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6, ncol=2)
    stamp(axes[0], doc["machine"])
    q = " (quick)" if meta.get("quick") else ""
    fig.suptitle(
        f"Depth-averaged 2D flow (Brinkman, Hele-Shaw) against the 3D P2-P1 solution{q}",
        fontsize=11,
    )
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)
    plt.close(fig)
    return out_png


def measure(quick):
    t0 = time.perf_counter()
    rng = np.random.default_rng(6)
    rows = []
    curves = None
    for name in CASES:
        r, c = run_case(name, quick, rng)
        rows += r
        curves = c or curves
        gc.collect()
    meta = {
        "quick": quick,
        "cases": CASES,
        "preset": "default",
        "factors": FACTORS_QUICK if quick else FACTORS,
        "hele_shaw_factors": HS_FACTORS,
        "coarse_3d_factor": COARSE_3D,
        "bins_d_over_H": BINS_H,
        "track": {"integrator": "radau", "rtol": RTOL, "beta": 4.0, "walls": None},
        "trajectory": curves,
        "run_s": time.perf_counter() - t0,
    }
    for r in rows:
        if r["kind"] == "trajectory":
            print(
                f"  {r['model']:>9} y0 {r['y0_um']:.1f} um: max |dy| {r['dy_max_um']:.2f} "
                f"um, exit {r['dy_exit_um']:.2f} um, {r['n_split']} rows other gap, "
                f"status 3D {r['status_3d']} / 2D {r['status_2d']}"
            )
    print(f"run {meta['run_s']:.0f} s")
    return rows, meta


def main(argv=None):
    chart_main(
        __doc__, NAME, measure, plot, argv, quick_help="fewer settings, no 3D solves (~1 min)"
    )


if __name__ == "__main__":
    main()
