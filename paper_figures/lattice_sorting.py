"""Sorting in periodic DLD lattices: sphere critical diameters against Davis's and Inglis's
formulas, the Fig. 4 designs over 100 rows with Brownian motion, and the oval-tilt sweep.

**Critical diameters** (``lattice_sorting.json``).
Each grid point is one unit cell of a circular-post lattice (:mod:`flowfem.lattice`: post
diameter 8 um, gap ``G``, row shift ``eps``, height ``H``), solved with periodic faces and the
mean flow along the array axis (:mod:`flowfem.periodic_stokes`), and tracked as the infinite
lattice (:class:`flowfem.lattice_field.LatticeField`). For each of ``n_diameters`` sphere
diameters around Davis's ``Dc = 1.4 G eps^0.48``, ``count`` spheres start evenly over one
lateral period on the cell face upstream of row 0, at mid-height, and are tracked
deterministically (no Brownian motion, gravity or F_PG: the kinematics that the correlations
describe) through ``periods`` shift periods of ``1/eps`` rows, walls on: the walls see the
true spheroid (``--wall-shape beads``: the 32-bead envelope, ``lattice_sorting_beads.json``).

Per sphere, the lateral position is read where it crosses each row's downstream cell
boundary. The first shift period is the lock-in transient: the displacement over each later
period, in units of a whole lateral period ``lambda`` (what a bumping sphere gains in ``1/eps``
rows), is its bump fraction for that period; the data keep every period so the transient can
be seen. A sphere's bump fraction is that over periods 2..``periods``; the simulated
critical diameter is where the mean over the spheres crosses 1/2
(:func:`cases.analysis.critical_diameter`, linear between the bracketing diameters).

**Designs** (``lattice_designs.json``): the bundled cases ``lattice_circular``,
``lattice_oval_tilted`` and ``lattice_oval_rotated`` (Fig. 4 A, B, C as lattices) with
``count`` cells per shape (beta = 1, 2, 4) started across one lateral period, Brownian
translation and rotation on, 100 rows. Per cell the lateral displacement per row over whole
shift periods after the first period (the lock-in,
:func:`cases.analysis.displacement_per_row` with ``first = 1/eps``), its mean with a 95 %
t interval, and the cells' modes: bumping (bump fraction above 0.8), zigzag (below 0.2 in
magnitude) or mixed.

**Tilt** (``lattice_tilt.json``): design B's 2:1 oval at tilts 0-90 degrees, each its own
lattice cell, deterministic cells from evenly spaced starts, 100 rows.

Usage: ``python -m paper_figures.lattice_sorting --out outputs/report [--only critical]
[--preset paper] [--quick] [--wall-shape beads]``
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import numpy as np

from cases.analysis import (
    critical_diameter,
    davis_dc,
    displacement_per_row,
    inglis_dc,
    mean_interval,
    row_crossings,
)
from flowfem.geometry import UM
from flowfem.lattice import circular_post_cell
from flowfem.lattice_field import lattice_field
from flowfem.lattice_mesh import build_lattice_mesh
from flowfem.periodic_stokes import solve_lattice
from flowfem.provenance import git_hash
from tracker import Cells, CellShape, Physics, simulate

from .sorting import brownian_dt

log = logging.getLogger("paper_figures.lattice_sorting")
POST_UM = 8.0
GAPS_UM = (4.0, 8.0)
EPS = (0.05, 0.1, 0.2)
HEIGHT_UM = 10.0
HEIGHT_POINT = {"gap_um": 4.0, "eps": 0.1, "height_um": 20.0}
U0 = 1e-3  # m/s; the deterministic overdamped paths do not depend on it (linear Stokes flow)


def _json(obj) -> str:
    """JSON of the data; numpy scalars and arrays become plain numbers and lists."""

    def plain(o):
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        raise TypeError(f"{type(o).__name__} in the data")

    return json.dumps(obj, indent=1, default=plain)


def lattice_of(gap_um, eps, height_um, *, elements_across_gap, cache_dir=None, speed=U0):
    """The solved lattice of one grid point; the post mesh size is ``G / elements``."""
    cell = circular_post_cell(
        post_diameter=POST_UM * UM, gap=gap_um * UM, row_shift=eps, height=height_um * UM
    )
    h_post = gap_um * UM / elements_across_gap
    t0 = time.perf_counter()
    h_max = min(3 * h_post, height_um * UM / 6)  # as benchmarks/bench_lattice.py, >= 6 over H
    lm = build_lattice_mesh(cell, h_post=h_post, h_max=h_max, cache_dir=cache_dir)
    sol = solve_lattice(lm, mean_velocity=speed, solver="amg", gap_section=False)
    info = {
        "h_post_um": h_post / UM,
        "dofs": int(sol.diagnostics["n_dofs"]),
        "solve_s": time.perf_counter() - t0,
        "K_m2": np.asarray(sol.permeability).tolist(),
        "pure_gradient_angle_deg": float(np.degrees(sol.pure_gradient_angle)),
    }
    return lattice_field(sol), info


def starts(cell, count):
    """``count`` points evenly over one lateral period on the face ``x = -lambda_r/2``."""
    lam = cell.lateral_period
    s = (np.arange(count) + 0.5) / count - 0.5
    y = -0.5 * cell.row_shift * lam + s * lam  # the face runs along a2 from its corner
    return np.column_stack(
        [np.full(count, -cell.row_period / 2), y, np.full(count, cell.height / 2)]
    )


def period_fractions(res, cell, periods):
    """Per sphere and shift period, the lateral displacement over the period in units of
    ``lambda`` (cells, periods), and the height at each period's end (cells, periods, m);
    NaN where a sphere did not finish the period."""
    per = int(round(1 / cell.row_shift))
    rows_x = (np.arange(periods * per + 1) - 0.5) * cell.row_period  # boundaries, row 0 first
    frac = np.full((res.n_cells, periods), np.nan)
    z_end = np.full((res.n_cells, periods), np.nan)
    for c in range(res.n_cells):
        px, py, pz = (res.position[c, :, k] for k in range(3))
        y = row_crossings(px, py, rows_x)
        y[0] = py[0]  # the start lies on the first boundary
        frac[c] = np.diff(y[::per]) / cell.lateral_period
        z_end[c] = row_crossings(px, pz, rows_x)[per::per]
    return frac, z_end


def sphere_runs(
    field, diameters_um, count, periods, *, speed=U0, brownian=False, seed=0, wall_shape="spheroid",
    rtol=1e-6, physics=None, **simulate_kw,
):  # fmt: skip
    """Bump fractions per diameter (list of (cells, periods) arrays) and step counts;
    deterministic (DOPRI5 at ``rtol``), or with Brownian translation and rotation
    (Euler-Maruyama); ``wall_shape``: what the walls see (:func:`tracker.simulate`);
    ``physics`` (default: neither gravity nor the pressure-gradient force) and
    ``simulate_kw`` (e.g. ``contact_tol``) go to :func:`tracker.simulate`."""
    cell = field.cell
    rows = periods * int(round(1 / cell.row_shift))
    tracked = field.tracked(rows + 1)
    out = []
    for k, d in enumerate(diameters_um):
        shape = CellShape(a=d / 2 * UM, beta=1.0)
        x = starts(cell, count)
        cells = Cells(x, np.tile([1.0, 0, 0], (count, 1)), shape, flow_scale=(3 * speed, 1e3))
        noise = (
            dict(brownian=True, dt=brownian_dt(field, shape, wall_shape), seed=[seed, k])
            if brownian
            else dict(rtol=rtol)
        )
        res = simulate(
            tracked,
            cells,
            6 * (rows + 1) * cell.row_period / speed,
            walls="field",
            wall_shape=wall_shape,
            save_every=cell.row_period / speed / 20,
            physics=physics or Physics(gravity=False, pressure_gradient=False),
            **noise,
            **simulate_kw,
        )
        frac, z_end = period_fractions(res, cell, periods)
        out.append(
            {
                "diameter_um": float(d),
                "period_fraction": frac.tolist(),
                "z_end_um": (z_end / UM).tolist(),
                "status": [str(s) for s in res.status_names],
                "steps": int(res.stats["accepted"]),
                "wall_s": float(res.stats["wall_time"]),
            }
        )
        log.info("D %.2f um: bump fraction by period %s", d, np.nanmean(frac, axis=0).round(3))
    return out


def summarise(runs, periods=slice(1, None)):
    """Mean bump fraction over the shift periods ``periods`` (default all after the first)
    per diameter, the mixed count and the simulated Dc."""
    d = [r["diameter_um"] for r in runs]
    mean, mixed, n = [], [], []
    for r in runs:
        f = np.nanmean(np.asarray(r["period_fraction"])[:, periods], axis=1)
        f = f[np.isfinite(f)]
        mean.append(float(f.mean()) if len(f) else float("nan"))
        mixed.append(int(np.sum((f > 0.1) & (f < 0.9))))
        n.append(int(len(f)))
    return {"bump_fraction": mean, "mixed": mixed, "n": n, "dc_sim_um": critical_diameter(d, mean)}


def grid_point(
    gap_um, eps, height_um, *, count, n_diameters, periods, elements, cache_dir, **tracking
):
    """One grid point: its lattice, the diameters (extended until periods 2-3 bracket the
    critical one, or a sphere would not fit the gap), the runs and the critical diameters.
    ``tracking``: ``speed``, ``brownian``, ``seed``, ``wall_shape`` of :func:`sphere_runs`."""
    speed = tracking.get("speed", U0)
    field, info = lattice_of(
        gap_um, eps, height_um, elements_across_gap=elements, cache_dir=cache_dir, speed=speed
    )
    davis = davis_dc(gap_um, eps)
    diameters = np.round(davis * np.linspace(0.55, 1.45, n_diameters), 3)
    diameters = diameters[diameters < min(gap_um, height_um) * 0.95]
    runs = sphere_runs(field, diameters, count, periods, **tracking)
    locked = summarise(runs, slice(1, 3))  # periods 2-3: before spheres leave mid-height
    while not np.isfinite(locked["dc_sim_um"]) and len(runs) < 3 * n_diameters:
        lo = locked["bump_fraction"][0] >= 0.5  # no bracket: extend toward the data's side
        d_new = runs[0]["diameter_um"] * 0.8 if lo else runs[-1]["diameter_um"] * 1.15
        if not lo and d_new >= 0.95 * min(gap_um, height_um):
            break
        new = sphere_runs(field, [round(d_new, 3)], count, periods, **tracking)
        runs = new + runs if lo else runs + new
        locked = summarise(runs, slice(1, 3))
    return {
        "gap_um": gap_um,
        "eps": eps,
        "height_um": height_um,
        "post_um": POST_UM,
        "tracking": {
            "speed_m_s": speed,
            "brownian": bool(tracking.get("brownian", False)),
            "wall_shape": tracking.get("wall_shape", "spheroid"),
        },
        "field": info,
        "count": count,
        "periods": periods,
        "runs": runs,
        "locked": locked,
        "final": summarise(runs, slice(-1, None)),
        "all": summarise(runs),
        "dc_davis_um": davis,
        "dc_inglis_um": inglis_dc(gap_um, eps),
    }


SENSITIVITY_POINT = (4.0, 0.1, 10.0)
SORTING_BEADS = "lattice_sorting_beads.json"  # the grid with the 32-bead wall rule
DESIGN_SPEED = 2.778e-3  # m/s: the finite posts_circular case's mean speed (lattice_circular)


def sensitivity(*, count, n_diameters, periods, elements, cache_dir, wall_shape="spheroid"):
    """Dc at one grid point with one thing changed: a 1.5x finer mesh; Brownian motion at the
    designs' mean speed (diffusion matters only at a finite speed)."""
    g, e, h = SENSITIVITY_POINT
    kw = dict(
        count=count, n_diameters=n_diameters, periods=periods, cache_dir=cache_dir,
        wall_shape=wall_shape,
    )  # fmt: skip
    return {
        "finer mesh": grid_point(g, e, h, elements=1.5 * elements, **kw),
        "brownian": grid_point(
            g, e, h, elements=elements, speed=DESIGN_SPEED, brownian=True, seed=1, **kw
        ),
    }


def compute(
    out_dir, *, count=16, n_diameters=9, periods=6, elements=6.7, quick=False, wall_shape="spheroid"
):
    """The whole grid (and the height point), written to ``out_dir/lattice_sorting.json``
    (the walls seeing the true spheroid) or ``lattice_sorting_beads.json`` (the 32-bead
    envelope, ``wall_shape="beads"``)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cache = None  # the meshes go to the default cache (flowfem.mesh.default_cache_dir)
    points = [(g, e, HEIGHT_UM) for g in GAPS_UM for e in EPS]
    points.append((HEIGHT_POINT["gap_um"], HEIGHT_POINT["eps"], HEIGHT_POINT["height_um"]))
    if quick:
        points = points[:1]
    t0 = time.perf_counter()
    settings = dict(
        count=count, n_diameters=n_diameters, periods=periods, elements=elements,
        wall_shape=wall_shape,
    )  # fmt: skip
    data = {"commit": git_hash(), "grid": [], "settings": settings}
    for g, e, h in points:
        p = grid_point(
            g, e, h, count=count, n_diameters=n_diameters, periods=periods,
            elements=elements, cache_dir=cache, wall_shape=wall_shape,
        )  # fmt: skip
        data["grid"].append(p)
        log.info(
            "G %g um, eps %g, H %g um: Dc %.3f um (Davis %.3f, Inglis %.3f)",
            g, e, h, p["locked"]["dc_sim_um"], p["dc_davis_um"], p["dc_inglis_um"],
        )  # fmt: skip
    if not quick:
        data["sensitivity"] = sensitivity(
            count=count, n_diameters=n_diameters, periods=periods, elements=elements,
            cache_dir=cache, wall_shape=wall_shape,
        )  # fmt: skip
    data["wall_s"] = time.perf_counter() - t0
    path = out_dir / ("lattice_sorting.json" if wall_shape == "spheroid" else SORTING_BEADS)
    path.write_text(_json(data))
    return data


LATTICE_DESIGNS = ("lattice_circular", "lattice_oval_tilted", "lattice_oval_rotated")
TILT_ANGLES = (0.0, 22.5, 45.0, 67.5, 90.0)
MODES = {"bumping": (0.8, np.inf), "zigzag": (-0.2, 0.2)}


def modes(frac) -> dict:
    """Cells per mode from per-cell bump fractions (NaN: did not cross enough rows)."""
    f = np.asarray(frac, float)
    ok = np.isfinite(f)
    bump = ok & (f > MODES["bumping"][0])
    zig = ok & (np.abs(f) < MODES["zigzag"][1])
    return {"bumping": int(bump.sum()), "zigzag": int(zig.sum()),
            "mixed": int((ok & ~bump & ~zig).sum()), "unfinished": int((~ok).sum())}  # fmt: skip


def group_summary(res, layout):
    """Displacement per row after the lock-in period, its interval, the modes and the
    histogram of per-cell bump fractions."""
    spec = layout.spec
    first = int(round(1 / spec.row_shift))
    d = displacement_per_row(res, spec, first=first)
    f = d / spec.bump
    m, lo, hi, n = mean_interval(d / UM)
    hist, edges = np.histogram(f[np.isfinite(f)], bins=np.linspace(-0.5, 1.5, 21))
    return {
        "n": int(res.n_cells),
        "status": {str(k): int(v) for k, v in zip(*np.unique(res.status_names, return_counts=True), strict=True)},  # noqa: E501
        "first_row": first,
        "disp_per_row_um": {"mean": m, "lo": lo, "hi": hi, "n": n},
        "bump_fraction": (f).tolist(),
        "modes": modes(f),
        "hist": hist.tolist(),
        "hist_edges": edges.tolist(),
        "steps": int(res.stats["accepted"]),
        "wall_s": float(res.stats["wall_time"]),
    }  # fmt: skip


def designs(preset, count, seed=1):
    """The three Fig. 4 designs as lattices, ``count`` Brownian cells per shape."""
    from cases import load_case

    out = {"commit": git_hash(), "preset": preset, "count": count}
    t0 = time.perf_counter()
    for name in LATTICE_DESIGNS:
        case = load_case(name, preset, {"seeding": {"seed": seed}})
        cf = case.field()
        runs = case.run(count=count, progress=False)
        out[name] = {"layout": case.spec["layout"], "field": _field_info(cf)}
        for label, g in runs.items():
            out[name][label] = group_summary(g.result, cf.layout)
            log.info("%s %s: %s um/row, %s", name, label, out[name][label]["disp_per_row_um"],
                     out[name][label]["modes"])  # fmt: skip
    out["wall_s"] = time.perf_counter() - t0
    return out


def _field_info(cf):
    keep = ("dofs", "solve_s", "permeability", "pure_gradient_angle_deg", "tets")
    return {k: v for k, v in cf.info.items() if k in keep} | {"cached": cf.from_cache}


def tilt_case(preset, angle_deg):
    """Design B's lattice case with its oval at ``angle_deg``, deterministic cells."""
    from cases import load_case

    over = {"layout": {"post_angle_deg": float(angle_deg)}, "track": {"brownian": False}}
    return load_case("lattice_oval_tilted", preset, over)


def tilt(preset, count, angles=TILT_ANGLES):
    """Design B's oval at each tilt: its own lattice cell, deterministic cells."""

    out = {"commit": git_hash(), "preset": preset, "count": count}
    out |= {"angles_deg": list(angles), "runs": {}}
    t0 = time.perf_counter()
    for ang in angles:
        case = tilt_case(preset, ang)
        cf = case.field()
        runs = case.run(count=count, progress=False, integrator="dopri5", dt=None, rtol=1e-6)
        row = {"field": _field_info(cf)}
        for label, g in runs.items():
            row[label] = group_summary(g.result, cf.layout)
        out["runs"][f"{ang:g}"] = row
        log.info(
            "tilt %g deg: %s",
            ang,
            {k: v["disp_per_row_um"]["mean"] for k, v in row.items() if k != "field"},
        )
    out["wall_s"] = time.perf_counter() - t0
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="outputs/report")
    ap.add_argument("--only", choices=("critical", "designs", "tilt"), nargs="+")
    ap.add_argument("--preset", default=None)
    ap.add_argument("--quick", action="store_true", help="the first grid point only")
    ap.add_argument("--count", type=int, default=16, help="spheres per diameter")
    ap.add_argument("--cells", type=int, default=32, help="cells per shape (designs, tilt)")
    ap.add_argument("--elements", type=float, default=6.7, help="elements across the gap")
    ap.add_argument(
        "--wall-shape",
        choices=("spheroid", "beads"),
        default="spheroid",
        help="what the walls see in the critical-diameter grid",
    )
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    parts = args.only or ("critical", "designs", "tilt")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if "critical" in parts:
        compute(
            out,
            count=args.count,
            elements=args.elements,
            quick=args.quick,
            wall_shape=args.wall_shape,
        )
    if "designs" in parts:
        d = designs(args.preset, args.cells)
        (out / "lattice_designs.json").write_text(_json(d))
    if "tilt" in parts:
        t = tilt(args.preset, max(args.cells // 4, 4))
        (out / "lattice_tilt.json").write_text(_json(t))


if __name__ == "__main__":
    main()
