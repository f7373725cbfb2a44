"""Trapping in the U-sieve (paper Fig. 3), as JSON for the report (:mod:`paper_figures.report`).

* ``feed``: the case as written, cells seeded flux-weighted over the inlet: the trapped
  fraction of a real feed (with a Wilson interval) and where the others went.
* ``aperture``: the share of the flow rate through the aperture (the trapped fraction of
  point tracers) and the trapping rate it implies at the case's concentration.
* ``capture``: cells started on streamlines that end in the aperture
  (:func:`cases.sieve.capture_seeds`), deterministic and with Brownian motion: the fraction
  held, the time to trap and where they are held.
* ``inertia``: the same capture cells with the paper's inertial model (13 unknowns,
  RODAS4) against the default overdamped one: outcome, time to trap, and the speed as the
  cells approach the sieve (the paper ascribes their deceleration to inertia).

Usage: ``python -m paper_figures.trapping --out outputs/report [--preset paper]``
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import numpy as np

from cases import concat_results, load_case
from cases.analysis import mean_interval, wilson_interval
from cases.build import UL_MIN
from cases.sieve import aperture, aperture_flux_fraction, capture_seeds
from flowfem.geometry import UM, SieveTrapParams
from paper_figures.sorting import brownian_dt
from tracker import Cells, Deposition, Fluid, simulate
from tracker.shape_projection import REACH

log = logging.getLogger("paper_figures.trapping")
APPROACH_UM = 5.0  # the approach: both cells more than this above the aperture's mouth (um)
# a Brownian cell is held within this fraction of the contact rows' reach of a wall: a cell the
# flow presses against the sieve sits a few nm off it with a tail of tens of nm (its gap falls
# off like D / v_n), while a free cell diffuses out of it within milliseconds
HELD_GAP = 0.9


def cell_record(shape, fluid=None):
    """The cell and the fluid the runs used, for the report's derived numbers (diffusivity,
    relaxation time): ``({"a_um", "beta", "density_kg_m3"}, {"viscosity_pa_s",
    "density_kg_m3", "temperature_k"})``; ``fluid`` None is the tracker's default."""
    fluid = fluid or Fluid()
    cell = {"a_um": shape.a / UM, "beta": shape.beta, "density_kg_m3": shape.density}
    return cell, {
        "viscosity_pa_s": fluid.viscosity,
        "density_kg_m3": fluid.density,
        "temperature_k": fluid.temperature,
    }


def brownian_hold(case, lay, shape):
    """The held rule of Brownian cells at the sieve's aperture, and its description:
    ``(Deposition, str)``. Within ``HELD_GAP`` of the contact rows' reach of a wall (the kicks
    lift a cell pressed against the sieve off contact most steps), in the case's aperture
    region, with a net displacement below 1 um over 0.2 s (free diffusion: ~0.35 um rms; the
    drift inside the U ~0.2 um)."""
    gap = HELD_GAP * REACH * min(shape.a, shape.b)
    dep = Deposition(speed=5e-6, duration=0.2, region=case.deposition(lay).region, contact_gap=gap)
    return dep, f"within {gap / UM:.2g} um of a wall, net displacement < 1 um over 0.2 s"


def each_alone(fld, xs, ps, shape, T, seed=None, **kw):
    """Every cell on its own: each meets the empty sieve (cells released together on one
    capture streamline would arrive together; a real feed spaces them minutes apart). Cell
    ``i`` is seeded ``[seed, i]``."""
    parts = [
        simulate(
            fld,
            Cells(xs[i : i + 1], ps[i : i + 1], shape),
            T,
            seed=None if seed is None else [seed, i],
            **kw,
        )
        for i in range(len(xs))
    ]
    return concat_results(parts)


def brownian_kwargs(case, lay, fld, shape, kw, dt=None):
    """The capture cells' Brownian settings over the case's ``kw``: Euler-Maruyama at
    :func:`paper_figures.sorting.brownian_dt` (or ``dt``), saves every 2 ms and the held rule
    of :func:`brownian_hold` (the case's 10 ms / 1 um/s rule sits below the diffusive jitter of
    a held cell, sqrt(2 D t) ~ 0.08 um in 10 ms); ``(kwargs, held rule text)``."""
    dep_b, held_rule = brownian_hold(case, lay, shape)
    kb = kw | {
        "brownian": True,
        "integrator": "euler_maruyama",
        "dt": brownian_dt(fld, shape) if dt is None else dt,
        "save_every": 2e-3,
        "deposition": dep_b,
    }
    return kb, held_rule


def held_summary(res, t_end):
    dep = res.status_names == np.array("deposited")
    k, n = int(dep.sum()), res.n_cells
    lo, hi = wilson_interval(k, n)
    tt = mean_interval(res.t_final[dep])
    pos = res.final_position[dep] / UM
    left = res.status_names == np.array("done")  # still in the device at t_end
    return {
        "n": n,
        "trapped": k,
        "fraction": k / n,
        "ci95": [lo, hi],
        "status": {
            s: int(v)
            for s, v in zip(*np.unique(res.status_names, return_counts=True), strict=False)
        },
        "time_to_trap_s": {"mean": tt[0], "lo": tt[1], "hi": tt[2], "n": tt[3]},
        "held_at_um": pos.tolist(),
        "still_in_device_at_um": (res.final_position[left] / UM).tolist(),
        "t_end_s": t_end,
        "steps": int(res.stats["accepted"]),
        "wall_s": float(res.stats["wall_time"]),
    }


def approach_speed(res, ap, y_from=30 * UM):
    """Median speed (um/s) of each cell in bands of distance above the aperture's mouth."""
    edges = np.array([30, 20, 15, 10, 5, 2]) * UM
    out = []
    for c in range(res.n_cells):
        y = res.position[c, :, 1] - ap["y_mouth"]
        s = np.linalg.norm(res.velocity[c], axis=1)
        row = []
        for hi, lo in zip(edges[:-1], edges[1:], strict=False):
            m = (y < hi) & (y >= lo) & np.isfinite(s)
            row.append(float(np.median(s[m]) / UM) if m.any() else float("nan"))
        out.append(row)
    return {"bands_um": (edges / UM).tolist(), "median_speed_um_s": out}


def compute(preset=None, n_capture=12, n_inertial=3, seed=2):
    case = load_case("sieve_trap", preset)
    cf = case.field()
    lay, fld = cf.layout, cf.field
    shape = case.shapes()[0][1]
    out = {"field": cf.info | {"cached": cf.from_cache}, "case": case.spec["layout"]}
    out["cell"], out["fluid"] = cell_record(shape)  # simulate() below is given no fluid
    t0 = time.perf_counter()
    feed = case.run()["E. coli"].result
    out["feed"] = held_summary(feed, case.spec["track"]["t_end_s"])
    out["feed"]["run_s"] = time.perf_counter() - t0
    frac = aperture_flux_fraction(fld, lay)
    q = case.spec["flow"]["flow_rate_ul_min"] * UL_MIN
    c = case.spec["seeding"].get("concentration_cfu_ml", 2e7) * 1e6  # per m^3
    out["aperture"] = {
        "flux_fraction": frac,
        "arrival_rate_per_s": c * q,
        "trapping_rate_point_tracers_per_s": c * q * frac,
    }
    log.info(
        "feed: %d of %d trapped; aperture carries %.2e of the flow",
        out["feed"]["trapped"],
        out["feed"]["n"],
        frac,
    )
    x = capture_seeds(fld, lay, n_capture, np.random.default_rng(seed))
    p = np.tile([0.0, -1.0, 0.0], (len(x), 1))
    kw = case.track_kwargs(lay)
    T = 12.0

    def each(xs, ps, T, seed=None, **kw):
        return each_alone(fld, xs, ps, shape, T, seed=seed, **kw)

    det = each(x, p, T, **kw)
    out["capture"] = {"deterministic": held_summary(det, T)}
    U, _ = Cells.single(x[0], p[0], shape).flow_scales(fld)
    kb, held_rule = brownian_kwargs(case, lay, fld, shape, kw)
    br = each(x, p, T, seed=seed, **kb)
    out["capture"]["brownian"] = held_summary(br, T)
    out["capture"]["brownian"]["dt_s"] = kb["dt"]
    out["capture"]["brownian"]["held_rule"] = held_rule
    log.info(
        "capture: %d / %d held (deterministic), %d / %d (Brownian)",
        out["capture"]["deterministic"]["trapped"],
        n_capture,
        out["capture"]["brownian"]["trapped"],
        n_capture,
    )
    ap = aperture(lay)
    xi = x[:n_inertial]
    pi = p[:n_inertial]
    od = each(xi, pi, T, **kw)
    ki = kw | {"model": "inertial", "integrator": "rodas4"}
    inn = each(xi, pi, T, **ki)
    both = np.isfinite(od.position[..., 0]) & np.isfinite(inn.position[..., 0])
    dx = np.linalg.norm(od.position - inn.position, axis=2)
    # the approach: both cells more than 5 um above the aperture's mouth (contacts at the
    # sieve amplify any difference, so the approach is where inertia would show)
    y_far = ap["y_mouth"] + APPROACH_UM * UM
    far = both & (np.minimum(od.position[..., 1], inn.position[..., 1]) > y_far)
    out["inertia"] = {
        "overdamped": held_summary(od, T) | approach_speed(od, ap),
        "inertial": held_summary(inn, T) | approach_speed(inn, ap),
        "max_position_difference_um": float(np.max(np.where(both, dx, 0)) / UM),
        "max_approach_difference_um": float(np.max(np.where(far, dx, 0)) / UM),
        "approach_above_um": APPROACH_UM,
        # tau_p U / L with the flow's speed scale U and the sieve wall thickness L
        "relaxation_time_s": float(shape.translational_relaxation_times().max()),
        "stokes_number": float(
            shape.translational_relaxation_times().max()
            * U
            / lay.params_of(SieveTrapParams).wall_thickness
        ),
    }
    log.info(
        "inertia: max position difference %.3g um", out["inertia"]["max_position_difference_um"]
    )
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="outputs/report")
    ap.add_argument("--preset", default=None)
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s", datefmt="%H:%M:%S")
    logging.getLogger("skfem").setLevel(logging.WARNING)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    data = compute(a.preset)
    data["wall_s"] = time.perf_counter() - t0
    data["preset"] = a.preset or "default"
    (out / "trapping.json").write_text(json.dumps(data, indent=1, default=float))
    log.info("trapping: %.0f s", data["wall_s"])


if __name__ == "__main__":
    main()
