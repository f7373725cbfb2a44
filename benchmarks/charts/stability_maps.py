"""Stability maps (issue 6, part 2): where the tracker's methods fail, measured in one run.

* ``explicit``: Euler and RK4 on the inertial model, the growth of the angular velocity over
  2,000 fixed steps against ``dt / tau_min``, with the linear-stability lines 2 and 2.785, and
  the bisected thresholds for beta = 0.5 .. 8 (:func:`tracker.stability.explicit_threshold`).
* ``contact``: 200 cells (beta = 4) carried onto a circular post: the deepest bead overlap
  (in units of a) and the error of the cells' lateral displacement past the post against
  Euler at h_wall / 200 (the projection's dt -> 0 limit), for fixed steps ``dt / h_wall``
  (``h_wall``: a quarter bead radius at the flow speed, the largest step the wall rule
  accepts) and adaptive tolerances.
* ``weak``: Euler-Maruyama, free rotational diffusion of 20,000 axes against
  ``<p.p0> = exp(-2 D_r t)`` and ``<P2(p.p0)> = exp(-6 D_r t)``, and the mean squared
  displacement against ``2 tr(D) t``, for ``D_r dt`` from 0.4 to 0.0125 (95 % intervals).
* ``limits``: beta -> 0 (disc: K = 32/(3 pi), 16/pi), beta = 1 (sphere, 6) and beta -> inf
  (slender body: 8 beta/(ln 2beta + 1/2), 4 beta/(ln 2beta - 1/2)); Jeffery periods and the
  cost of RODAS4 at rtol 1e-8 from beta = 0.01 to 100; tau_min against beta.

Usage: ``python -m benchmarks.charts.stability_maps [--quick] [--plot-only]``
"""

from __future__ import annotations

import math
import time

import numpy as np

from benchmarks.charts.chartio import chart_main, load_rows, stamp
from tracker import Cells, CellShape, Physics, simulate
from tracker.beads import BeadModel
from tracker.flows import PlanePoiseuille, Quiescent, SimpleShear
from tracker.stability import THEORY, explicit_threshold, fastest_relaxation, growth
from tracker.walls import CircularPost, Walls

NAME = "stability_maps"
UM = 1e-6


def explicit_map(quick):
    rows = []
    shape = CellShape(beta=4.0)
    for method in ("euler", "rk4"):
        for r in np.linspace(1.6, 3.2, 9 if quick else 17):
            g, status = growth(method, shape, r, n_steps=2000)
            rows.append(dict(map="explicit", method=method, ratio=r, growth=g, status=status))
    for beta in (0.5, 1.0, 4.0) if quick else (0.5, 1.0, 2.0, 4.0, 8.0):
        for method in ("euler", "rk4"):
            thr = explicit_threshold(method, CellShape(beta=beta))
            rows.append(
                dict(map="threshold", method=method, beta=beta, ratio=thr, theory=THEORY[method])
            )
            print(f"threshold {method} beta={beta}: {thr:.4f} (theory {THEORY[method]:.4f})")
    return rows


def contact_map(quick):
    rows = []
    U = 1e-3
    shape = CellShape(beta=4.0)
    walls = Walls(CircularPost((0, 0), 4 * UM))
    rng = np.random.default_rng(7)
    n = 60 if quick else 200
    x = (
        np.column_stack([rng.uniform(-11, -7, n), rng.uniform(-3, 3, n), rng.uniform(0, 10, n)])
        * UM
    )
    p = rng.normal(size=(n, 3))
    cells = Cells(x, p, shape)
    T = 20 * UM / U
    # plane Poiseuille across the 10 um height: the cells turn as they go (Euler != RK4)
    flow = PlanePoiseuille(u_max=U, h=10 * UM)
    # the bead rule (its step limit, a quarter bead radius, is what the map is drawn against)
    kw = dict(physics=Physics.none(), walls=walls, save_every=T / 50, wall_shape="beads")
    bm = BeadModel(shape)
    h_wall = 0.25 * bm.bead_radius / U
    # the reference is the dt -> 0 end of the projection's splitting: Euler at h_wall / 200
    # (the adaptive methods' steps near walls are capped by the bead-motion rule, so rtol
    # does not reach their contact error)
    dt_ref = (T / 50) / math.ceil((T / 50) / (h_wall / 200))
    ref = simulate(flow, cells, T, integrator="euler", dt=dt_ref, **kw)

    def record(method, setting, value, res, wall):
        gaps = bm.wall_gaps(res.position, res.quaternion, walls)
        dy = np.abs(res.position[:, -1, 1] - ref.position[:, -1, 1]) / UM
        rows.append(
            dict(
                map="contact",
                method=method,
                setting=setting,
                value=value,
                min_gap_a=float(np.nanmin(gaps)) / shape.a,
                lateral_err_um=float(np.nanmax(dy)),
                wall_s=wall,
                status="+".join(sorted(set(res.status_names))),
            )
        )
        r = rows[-1]
        print(
            f"contact {method} {setting}={value:.3g}: gap {r['min_gap_a']:.2e} a, "
            f"lateral error {r['lateral_err_um']:.2e} um, {wall:.2f} s"
        )

    fr = (1.0, 0.5, 0.25, 0.1) if quick else (1.0, 0.5, 0.25, 0.1, 0.05, 0.02)
    for method in ("euler", "rk4"):
        for f in fr:
            dt = f * h_wall
            dt = (T / 50) / math.ceil((T / 50) / dt)  # a whole number of steps per save
            t0 = time.perf_counter()
            res = simulate(flow, cells, T, integrator=method, dt=dt, **kw)
            record(method, "dt_over_h_wall", dt / h_wall, res, time.perf_counter() - t0)
    for method in ("rodas4", "ros_nr", "dopri5"):
        for rtol in (1e-2, 1e-4, 1e-6, 1e-8, 1e-10):
            t0 = time.perf_counter()
            res = simulate(flow, cells, T, integrator=method, rtol=rtol, **kw)
            record(method, "rtol", rtol, res, time.perf_counter() - t0)
    try:  # past the wall rule's step: refused with the limit named
        simulate(flow, cells, T, integrator="euler", dt=2 * h_wall, **kw)
        refused = "accepted"
    except Exception as e:  # noqa: BLE001
        refused = str(e)
    rows.append(dict(map="contact_refused", value=2.0, status=refused))
    return rows


def weak_map(quick):
    rows = []
    shape = CellShape(beta=4.0)
    Dr = float(shape.rotational_diffusivities()[0])
    D = shape.diffusivities()
    n = 5000 if quick else 20000
    T = 0.5 / Dr
    cells = Cells(np.zeros((n, 3)), np.tile([1.0, 0.0, 0.0], (n, 1)), shape)
    for f in (0.4, 0.2, 0.1, 0.05, 0.025) if quick else (0.4, 0.2, 0.1, 0.05, 0.025, 0.0125):
        dt = T / round(T / (f / Dr))
        res = simulate(
            Quiescent(),
            cells,
            T,
            brownian=True,
            dt=dt,
            save_every=T,
            seed=11,
            physics=Physics.none(),
        )
        c = res.orientation[:, -1, 0]  # p . p0
        P2 = 1.5 * c**2 - 0.5
        r2 = np.sum((res.position[:, -1] - res.position[:, 0]) ** 2, axis=1)
        row = dict(map="weak", dr_dt=Dr * dt, n=n, t_s=T)
        for key, val, exact in (
            ("p1", c, math.exp(-2 * Dr * T)),
            ("p2", P2, math.exp(-6 * Dr * T)),
            ("msd", r2 / (2 * D.sum() * T), 1.0),
        ):
            m, s = float(val.mean()), float(val.std(ddof=1) / math.sqrt(n))
            row |= {f"{key}_bias": m - exact, f"{key}_ci": 1.96 * s}
        rows.append(row)
        print(
            f"weak D_r dt={Dr * dt:.4f}: <p.p0> bias {row['p1_bias']:+.4f} +- {row['p1_ci']:.4f}, "
            f"<P2> {row['p2_bias']:+.4f} +- {row['p2_ci']:.4f}, MSD/2trD t - 1 "
            f"{row['msd_bias']:+.4f} +- {row['msd_ci']:.4f}"
        )
    return rows


def limits_map(quick):
    from tracker.resistance import translational_coefficients

    rows = []
    betas = np.logspace(-3, 3, 61)
    k11, k22 = translational_coefficients(betas)
    for b, a1, a2 in zip(betas, k11, k22, strict=True):
        if b < 1:
            l1, l2 = 32 / (3 * math.pi), 16 / math.pi
        else:
            L = math.log(2 * b)
            l1, l2 = 8 * b / (L + 0.5), 4 * b / (L - 0.5) if L > 0.5 else math.nan
        rows.append(
            dict(
                map="resistance",
                beta=float(b),
                k11=float(a1),
                k22=float(a2),
                k11_limit=l1,
                k22_limit=l2,
            )
        )
    eps = np.array([1e-12, 1e-9, 1e-6, 1e-4, 1e-3, 1e-2])
    for e in eps:  # continuity through the sphere: the series branch against 6 + O(beta - 1)
        for b in (1 - e, 1 + e):
            a1, a2 = translational_coefficients(b)
            rows.append(
                dict(map="sphere", beta=float(b), dev11=float(a1) - 6.0, dev22=float(a2) - 6.0)
            )
    rate = 100.0
    for b in (0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0)[:: 2 if quick else 1]:
        shape = CellShape(beta=b)
        Tj = 2 * math.pi * (b + 1 / b) / rate
        p0 = np.array([[1.0, 0.0, 0.0]]) if b >= 1 else np.array([[0.0, 1.0, 0.0]])
        for model in ("overdamped", "inertial"):
            t0 = time.perf_counter()
            res = simulate(
                SimpleShear(rate),
                Cells(np.zeros((1, 3)), p0, shape),
                Tj,
                model=model,
                rtol=1e-8,
                integrator="rodas4",
                save_every=Tj,
                physics=Physics.none(),
            )
            wall = time.perf_counter() - t0
            p = res.orientation[0, -1]
            err = math.degrees(math.atan2(np.linalg.norm(np.cross(p, p0[0])), abs(p @ p0[0])))
            rows.append(
                dict(
                    map="jeffery",
                    beta=b,
                    model=model,
                    err_deg=err,
                    steps=res.stats["accepted"],
                    wall_s=wall,
                    tau_min_s=fastest_relaxation(shape),
                    status=res.status_names[0],
                )
            )
            print(
                f"jeffery beta={b:g} {model}: one period misses {err:.2e} deg, "
                f"{res.stats['accepted']} steps, tau_min {fastest_relaxation(shape):.2e} s"
            )
    return rows


def plot(jpath, png):
    import matplotlib.pyplot as plt

    doc = load_rows(jpath)
    R = doc["rows"]
    fig, ax = plt.subplots(2, 3, figsize=(15, 8.5))
    a = ax[0, 0]
    for m, c in (("euler", "C7"), ("rk4", "C5")):
        pts = [r for r in R if r["map"] == "explicit" and r["method"] == m]
        a.semilogy(
            [r["ratio"] for r in pts], [min(r["growth"], 1e30) for r in pts], "o-", color=c, label=m
        )
        a.axvline(THEORY[m], color=c, ls="--", lw=0.8)
        thr = [r["ratio"] for r in R if r["map"] == "threshold" and r["method"] == m]
        a.plot(thr, [1e25] * len(thr), "|", color=c, ms=12)
    a.set_xlabel("dt / tau_min")
    a.set_ylabel("max |omega| / shear rate after 2000 steps")
    a.set_title(
        "explicit methods, inertial model\n(dashed: theory; ticks: bisected, beta 0.5-8)",
        fontsize=9,
    )
    a.legend(fontsize=7)
    stamp(a, doc["machine"])
    a = ax[0, 1]
    for m, c in (
        ("euler", "C7"),
        ("rk4", "C5"),
        ("rodas4", "C0"),
        ("ros_nr", "C1"),
        ("dopri5", "C2"),
    ):
        pts = [r for r in R if r["map"] == "contact" and r["method"] == m]
        if not pts:
            continue
        a.loglog(
            [r["wall_s"] for r in pts],
            [max(r["lateral_err_um"], 1e-9) for r in pts],
            "o-",
            color=c,
            label=m,
        )
    a.set_xlabel("wall time (s), 200 cells")
    a.set_ylabel("lateral displacement error past the post (um)")
    a.set_title("contact: accuracy against cost", fontsize=9)
    a.legend(fontsize=7)
    a = ax[0, 2]
    for m, c in (("euler", "C7"), ("rk4", "C5")):
        pts = [r for r in R if r["map"] == "contact" and r["method"] == m]
        a.semilogx([r["value"] for r in pts], [r["min_gap_a"] for r in pts], "o-", color=c, label=m)
    a.axhline(-1e-4, color="k", ls=":", lw=0.8, label="contact_tol (1e-4 a)")
    a.axvline(1.0, color="r", ls="--", lw=0.8, label="refused beyond (h_wall)")
    a.set_ylim(-2e-4, 5e-5)
    a.set_xlabel("dt / h_wall")
    a.set_ylabel("deepest bead overlap (units of a)")
    a.set_title("contact: penetration against step", fontsize=9)
    a.legend(fontsize=7)
    a = ax[1, 0]
    W = [r for r in R if r["map"] == "weak"]
    for key, c, lab in (
        ("p1", "C0", "<p.p0>"),
        ("p2", "C1", "<P2>"),
        ("msd", "C2", "MSD/(2 tr D t)"),
    ):
        a.errorbar(
            [r["dr_dt"] for r in W],
            [r[f"{key}_bias"] for r in W],
            yerr=[r[f"{key}_ci"] for r in W],
            fmt="o-",
            color=c,
            label=lab,
            capsize=2,
        )
    a.axhline(0, color="k", lw=0.6)
    a.set_xscale("log")
    a.set_xticks([r["dr_dt"] for r in W], [f"{r['dr_dt']:.3g}" for r in W])
    a.minorticks_off()
    a.set_xlabel("D_r dt")
    a.set_ylabel("bias against exact (95 % CI)")
    a.set_title("weak convergence, Euler-Maruyama", fontsize=9)
    a.legend(fontsize=7)
    a = ax[1, 1]
    S = [r for r in R if r["map"] == "resistance"]
    b = np.array([r["beta"] for r in S])
    a.semilogx(b, [r["k11"] / r["k11_limit"] for r in S], "-", label="K11 / limit")
    a.semilogx(b, [r["k22"] / r["k22_limit"] for r in S], "-", label="K22 / limit")
    a.axvline(1.0, color="k", ls=":", lw=0.8)
    a.set_ylim(0.5, 1.5)
    a.set_xlabel("beta")
    a.set_ylabel("drag / asymptotic form")
    a.set_title("limits: disc (beta<1), slender body (beta>1)", fontsize=9)
    a.legend(fontsize=7)
    a = ax[1, 2]
    for model, c in (("overdamped", "C0"), ("inertial", "C3")):
        J = [r for r in R if r["map"] == "jeffery" and r["model"] == model]
        a.loglog(
            [r["beta"] for r in J],
            [r["steps"] for r in J],
            "o-",
            color=c,
            label=f"RODAS4 steps/period, {model}",
        )
    a.set_xlabel("beta")
    a.set_ylabel("steps per Jeffery period (rtol 1e-8)")
    a2 = a.twinx()
    J = [r for r in R if r["map"] == "jeffery" and r["model"] == "inertial"]
    a2.loglog([r["beta"] for r in J], [r["tau_min_s"] for r in J], "k--", label="tau_min (s)")
    a2.set_ylabel("tau_min (s)")
    a.legend(fontsize=7, loc="upper center")
    a2.legend(fontsize=7, loc="lower center")
    a.set_title("limits: cost against beta", fontsize=9)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return png


def measure(quick):
    rows = []
    for fn in (explicit_map, contact_map, weak_map, limits_map):
        rows += fn(quick)
    return rows, {}


def main(argv=None):
    chart_main(__doc__, NAME, measure, plot, argv)


if __name__ == "__main__":
    main()
