"""Benchmark of the cell tracker: work-precision of the integrators and throughput.

(a) Work-precision: a beta = 4 cell over 10 Jeffery periods in simple shear (100 1/s),
    with the default physics (drag, F_PG, buoyant gravity along -z: the cell settles at
    ~6e-8 m/s, and its orientation-dependent drift across the shear moves it along x), the
    orientation and position error at t_end against
    - the analytic Jeffery solution ``p(t) = exp(A t) p0 / |exp(A t) p0|``, ``A = W + lam E``
      (exact for the overdamped model) and the position from the analytic p(t) by DOP853 at
      rtol 1e-13, for the overdamped model (dopri5 at several tolerances, rk4 at several
      fixed steps);
    - RODAS4 at rtol = atol = 1e-13 for the inertial model (RODAS4, ROS_NR, scipy's Radau and
      LSODA at several tolerances; scipy's RK45 is stability-limited by the ~1e-8 s inertial
      relaxation, so it runs over a short window and its cost is extrapolated).
    Wall times are the best of ``--repeat`` calls after a warm-up call (numba compilation
    excluded).
(b) Throughput in cell-steps per second (accepted steps summed over cells / wall time) for
    N = 1, 100, 1e4 cells in analytic shear (overdamped; euler and rk4 with a fixed dt, and
    dopri5), and
    for N = 1, 100 in a flowfem FEM field of a straight channel.

Targets printed next to the measurements: overdamped >= 3e6 cell-steps/s per core at N = 1e4
in shear; RODAS4 over 10 Jeffery periods of a beta = 4 cell at rtol 1e-6 in <= 30 ms.

Run with one thread (the kernels are serial: the numbers are per core)::

    NUMBA_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/bench_tracker.py [--quick]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numba  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

from tracker import Cells, CellShape, Fluid, Physics, simulate  # noqa: E402
from tracker.flows import SimpleShear  # noqa: E402

RATE = 100.0  # shear rate (1/s)
SHAPE = CellShape(a=0.5e-6, beta=4.0)
T_JEFFERY = 2 * math.pi * (SHAPE.beta + 1 / SHAPE.beta) / RATE
X0 = np.array([0.0, 5e-6, 0.0])  # u_f = 5e-4 m/s there
P0 = np.array([1.0, 2.0, 0.5]) / np.linalg.norm([1.0, 2.0, 0.5])  # off the shear plane
PHYSICS = Physics()  # drag, F_PG (m_f Du/Dt) and buoyant gravity along -z
FLUID = Fluid()
TARGET_STEPS_PER_S = 3e6
TARGET_RODAS_S = 30e-3


# ------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------
def machine_info() -> str:
    cpu = platform.processor() or "?"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        ncpu = len(os.sched_getaffinity(0))
    except AttributeError:
        ncpu = os.cpu_count()
    try:
        load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        load = "?"
    return "\n".join(
        [
            f"machine : {platform.machine()}, {cpu}, {ncpu} usable cores, load {load}",
            f"system  : {platform.system()} {platform.release()}",
            f"python  : {platform.python_version()}, numpy {np.__version__}, "
            f"scipy {scipy.__version__}, numba {numba.__version__}",
            f"threads : NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS')}, "
            f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}",
        ]
    )


def best_of(fn, repeat: int):
    """Warm-up call, then the best wall time of ``repeat`` calls and the last result."""
    res = fn()
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = fn()
        best = min(best, time.perf_counter() - t0)
    return best, res


def table(title: str, header: list[str], rows: list[list[str]]) -> None:
    w = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    print(f"\n{title}")
    print("  ".join(h.rjust(w[i]) for i, h in enumerate(header)))
    print("  ".join("-" * x for x in w))
    for r in rows:
        print("  ".join(c.rjust(w[i]) for i, c in enumerate(r)))


def jeffery_reference(t: float) -> tuple[np.ndarray, np.ndarray]:
    """Orientation and position of the overdamped cell at ``t``, independently of the tracker.

    Orientation: Jeffery's equation ``dp/dt = A p - (p.A p) p``, ``A = W + lam E``, is solved
    exactly by ``p = exp(A t) p0 / |exp(A t) p0|``. Position: the cell moves with the fluid
    plus its buoyant settling ``M(p) F``, ``M = (I - pp)/zeta_perp + pp/zeta_par``
    (``zeta = pi mu a K``, the tracker's F_PG = m_f (grad u) u_f vanishes in simple shear), a
    linear ODE driven by the analytic p(t), integrated by DOP853 at rtol 1e-13.
    """
    G = np.zeros((3, 3))
    G[0, 1] = RATE
    lam = (SHAPE.beta**2 - 1) / (SHAPE.beta**2 + 1)
    A = 0.5 * (G - G.T) + lam * 0.5 * (G + G.T)
    w, V = np.linalg.eig(A)  # exp(A t) = V exp(w t) V^-1 (A has distinct eigenvalues)
    c0 = np.linalg.solve(V, P0)

    def p_of(s):
        p = (V @ (np.exp(w * s) * c0)).real
        return p / np.linalg.norm(p)

    zeta = SHAPE.translational_resistance(FLUID)  # (perp, par, perp)
    F = (SHAPE.mass - SHAPE.displaced_fluid_mass(FLUID)) * np.asarray(PHYSICS.g)

    def vel(s, x):
        p = p_of(s)
        Fp = p * (p @ F)
        return G @ x + (F - Fp) / zeta[0] + Fp / zeta[1]

    sol = solve_ivp(vel, (0.0, t), X0, method="DOP853", rtol=1e-13, atol=1e-20)
    return p_of(t), sol.y[:, -1]


def run_one(model, integrator, t_end, rtol=None, dt=None):
    kw = {} if rtol is None else dict(rtol=rtol, atol=rtol)
    # scipy's finite-difference Jacobians and rk45's unstable trial steps overflow harmlessly
    with np.errstate(over="ignore", invalid="ignore"):
        return simulate(
            SimpleShear(RATE),
            Cells.single(X0, P0, SHAPE),
            t_end,
            model=model,
            integrator=integrator,
            dt=dt,
            save_every=t_end,
            physics=PHYSICS,
            fluid=FLUID,
            **kw,
        )


def errors(res, p_ref, x_ref):
    p = res.orientation[0, -1]
    x = res.position[0, -1]
    return float(np.linalg.norm(p - p_ref)), float(np.linalg.norm(x - x_ref) / SHAPE.a)


# ------------------------------------------------------------------------------------------
# (a) work-precision
# ------------------------------------------------------------------------------------------
def work_precision(quick: bool, repeat: int) -> float:
    periods = 10
    t_end = periods * T_JEFFERY
    p_an, x_an = jeffery_reference(t_end)
    print(
        f"\n(a) work-precision: beta = {SHAPE.beta:g}, a = {SHAPE.a * 1e6:g} um, shear "
        f"{RATE:g} 1/s, {periods} Jeffery periods (t_end = {t_end:.4f} s), p0 = "
        f"{np.round(P0, 4).tolist()}, x0 = {(X0 * 1e6).tolist()} um; "
        f"drag, F_PG and gravity along -z (the cell settles at ~6e-8 m/s and drifts across "
        f"the shear with its orientation); best of {repeat} after a warm-up"
    )
    tr, tt = SHAPE.translational_relaxation_times(), SHAPE.rotational_relaxation_times()
    print(
        f"    inertial relaxation times: translation {tr.min():.2e} s, rotation "
        f"{tt.min():.2e} s (spin about the axis), {tt.max():.2e} s (tumbling)"
    )
    ref = run_one("inertial", "rodas4", t_end, rtol=1e-13)
    p_ref, x_ref = ref.orientation[0, -1], ref.position[0, -1]
    d_model = errors(ref, p_an, x_an)
    check = run_one("inertial", "ros_nr", t_end, rtol=1e-13)  # independent tableau
    d_ref = errors(check, p_ref, x_ref)
    print(
        f"    inertial reference: rodas4 at rtol 1e-13 ({ref.stats['accepted']} steps); "
        f"ros_nr at 1e-13 agrees to |dp| = {d_ref[0]:.1e}, |dx|/a = {d_ref[1]:.1e}; distance "
        f"from the overdamped Jeffery solution (the effect of inertia): "
        f"|dp| = {d_model[0]:.2e}, |dx|/a = {d_model[1]:.2e}"
    )
    rows = []
    rodas_1e6 = math.nan

    def add(model, name, setting, res, wall, p_r, x_r, note=""):
        ep, ex = errors(res, p_r, x_r)
        s = res.stats
        scipy_run = name in ("radau", "lsoda", "rk45")  # solve_ivp reports no step counts
        rows.append(
            [
                model,
                name,
                setting,
                f"{ep:.2e}",
                f"{ex:.2e}",
                f"{wall * 1e3:.2f}",
                "n/a" if scipy_run else f"{s['accepted']}",
                "n/a" if scipy_run else f"{s['rejected']}",
                f"{s['rhs_evals']}",
                f"{s['jacobians']}",
                note,
            ]
        )

    tols = (1e-4, 1e-6, 1e-8) if quick else (1e-3, 1e-4, 1e-6, 1e-8, 1e-10)
    scipy_tols = (1e-4, 1e-6) if quick else (1e-4, 1e-6, 1e-8)
    scipy_repeat = 1 if quick else min(repeat, 2)
    for name in ("rodas4", "ros_nr"):
        for tol in tols:
            wall, res = best_of(lambda n=name, r=tol: run_one("inertial", n, t_end, rtol=r), repeat)
            add("inertial", name, f"rtol {tol:.0e}", res, wall, p_ref, x_ref)
    for name in ("radau", "lsoda"):
        for tol in scipy_tols:
            wall, res = best_of(
                lambda n=name, r=tol: run_one("inertial", n, t_end, rtol=r), scipy_repeat
            )
            add("inertial", name, f"rtol {tol:.0e}", res, wall, p_ref, x_ref)
    # rk45: explicit, limited by the stiffest relaxation: a short window, extrapolated
    t_win = 2e-4 if quick else 1e-3
    for tol in scipy_tols[:1] if quick else scipy_tols[:2]:
        t0 = time.perf_counter()
        res = run_one("inertial", "rk45", t_win, rtol=tol)
        wall = time.perf_counter() - t0
        f = t_end / t_win
        s = res.stats
        rows.append(
            [
                "inertial",
                "rk45",
                f"rtol {tol:.0e}",
                "-",
                "-",
                f"{wall * f * 1e3:.3g}",
                "n/a",
                "n/a",
                f"{s['rhs_evals'] * f:.3g}",
                "0",
                f"extrapolated x{f:.0f} from t = {t_win:g} s",
            ]
        )
    # the target: RODAS4 at rtol 1e-6 (atol default = rtol), best of 5
    rodas_1e6, _ = best_of(lambda: run_one("inertial", "rodas4", t_end, rtol=1e-6), 5)
    for tol in (1e-4, 1e-6, 1e-8) if quick else (1e-4, 1e-6, 1e-8, 1e-10, 1e-12):
        wall, res = best_of(lambda r=tol: run_one("overdamped", "dopri5", t_end, rtol=r), repeat)
        add("overdamped", "dopri5", f"rtol {tol:.0e}", res, wall, p_an, x_an)
    for div in (25, 100, 400) if quick else (25, 50, 100, 200, 400, 800):
        dt = T_JEFFERY / div
        wall, res = best_of(lambda d=dt: run_one("overdamped", "rk4", t_end, dt=d), repeat)
        add("overdamped", "rk4", f"dt T/{div}", res, wall, p_an, x_an)
    table(
        "errors at t_end: |p - p_ref| (orientation), |x - x_ref| / a (position); inertial "
        "against rodas4 1e-13, overdamped against the analytic Jeffery orientation "
        "(position by quadrature)",
        [
            "model",
            "method",
            "setting",
            "err p",
            "err x/a",
            "wall ms",
            "steps",
            "rej",
            "RHS",
            "jac",
            "note",
        ],
        rows,
    )
    ok = rodas_1e6 <= TARGET_RODAS_S
    print(
        f"\n    target: RODAS4, rtol 1e-6, 10 Jeffery periods, best of 5: "
        f"{rodas_1e6 * 1e3:.2f} ms (target <= {TARGET_RODAS_S * 1e3:.0f} ms) "
        f"{'MET' if ok else 'NOT MET'}"
    )
    return rodas_1e6


# ------------------------------------------------------------------------------------------
# (b) throughput
# ------------------------------------------------------------------------------------------
def shear_cells(n: int, seed: int = 0) -> Cells:
    rng = np.random.default_rng(seed)
    x = np.zeros((n, 3))
    x[:, 1] = rng.uniform(-10e-6, 10e-6, n)
    p = rng.normal(size=(n, 3))
    return Cells(x, p, SHAPE)


def fem_field():
    from flowfem.geometry import UM, straight_channel
    from flowfem.mesh import build_mesh
    from flowfem.stokes import solve_stokes

    t0 = time.perf_counter()
    mesh = build_mesh(straight_channel(200 * UM, 80 * UM, 20 * UM))
    field = solve_stokes(mesh, flow_rate=1.67e-12).field()
    return field, time.perf_counter() - t0, mesh.mesh.t.shape[1]


def fem_cells(n: int, seed: int = 0) -> Cells:
    rng = np.random.default_rng(seed)
    lo, hi = np.array([20e-6, 10e-6, 3e-6]), np.array([60e-6, 70e-6, 17e-6])
    return Cells(lo + (hi - lo) * rng.random((n, 3)), rng.normal(size=(n, 3)), SHAPE)


def throughput(quick: bool, repeat: int) -> float:
    dt = 1e-3  # s: T_Jeffery / 267
    dt_fem = 1e-4
    work = 5e5 if quick else 2e6  # cell-steps per shear measurement (>= 50 steps per cell)
    field, t_build, n_tets = fem_field()
    shear = SimpleShear(RATE)

    # fixed cost of one simulate() call (set-up, compiled call, result assembly): one step
    overhead = {}
    for flow_name, flow, cells, h in (
        ("shear", shear, shear_cells(1), dt),
        ("FEM", field, fem_cells(1), dt_fem),
    ):

        def one_step(flow=flow, cells=cells, h=h):
            return simulate(flow, cells, h, integrator="rk4", dt=h, save_every=h)

        overhead[flow_name] = best_of(one_step, repeat)[0]

    cases = []
    for n in (1, 100, 10_000):
        t_end = max(50, int(work / n)) * dt
        cases.append(("shear", shear, shear_cells(n), t_end, dt))
    for n in (1, 100):
        # cells start at x <= 60 um and stay inside: x <= 60 um + t_end * 1.9 mm/s < 200 um
        cases.append(("FEM", field, fem_cells(n), 0.01 if quick else 0.05, dt_fem))
    rows = []
    best_rate = {}
    for flow_name, flow, cells, t_end, h in cases:
        n = cells.n
        methods = (
            ("euler", dict(dt=h)),  # the Euler-Maruyama scheme without its noise
            ("rk4", dict(dt=h)),
            ("dopri5", dict(rtol=1e-6, atol=1e-6)),
        )
        for name, kw in methods:

            def go(flow=flow, name=name, kw=kw, cells=cells, t_end=t_end):
                return simulate(
                    flow,
                    cells,
                    t_end,
                    integrator=name,
                    save_every=t_end,
                    physics=Physics.none(),
                    **kw,
                )

            wall, res = best_of(go, 1 if n == 10_000 else repeat)
            s = res.stats
            rate = s["accepted"] / wall
            net = s["accepted"] / max(wall - overhead[flow_name], 1e-9)
            best_rate[(flow_name, name, n)] = rate
            note = "" if res.ok else res.summary().splitlines()[0]
            if flow_name == "shear" and n == 10_000:
                note = f">= {TARGET_STEPS_PER_S:.0e} " + (
                    "MET" if rate >= TARGET_STEPS_PER_S else "NOT MET"
                )
            rows.append(
                [
                    flow_name,
                    name,
                    f"{n}",
                    f"{t_end:g}",
                    f"{s['accepted']}",
                    f"{s['rhs_evals'] / s['accepted']:.2f}",
                    f"{wall:.4f}",
                    f"{rate:.3g}",
                    f"{net:.3g}",
                    f"{s['rhs_evals'] / wall:.3g}",
                    note,
                ]
            )
    print(
        f"\n(b) throughput, overdamped model, random orientations, drag only; shear "
        f"{RATE:g} 1/s, y in [-10, 10] um, rk4 dt = {dt:g} s; FEM: straight channel "
        f"200 x 80 x 20 um, {n_tets} P2 tets, 1.67e-12 m^3/s (built and solved in "
        f"{t_build:.1f} s), rk4 dt = {dt_fem:g} s; dopri5 at rtol = atol = 1e-6; best of "
        f"{repeat} (1 at N = 1e4) after a warm-up"
    )
    print(
        "    fixed cost of one simulate() call (one rk4 step, N = 1): "
        + ", ".join(f"{k} {v * 1e3:.2f} ms" for k, v in overhead.items())
    )
    table(
        "cell-steps/s = accepted steps summed over cells / wall time of simulate(); 'net' "
        "leaves out the fixed cost per call",
        [
            "flow",
            "method",
            "N",
            "t_end s",
            "steps",
            "RHS/step",
            "wall s",
            "cell-steps/s",
            "net",
            "RHS/s",
            "target / status",
        ],
        rows,
    )
    return best_rate[("shear", "rk4", 10_000)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer settings, shorter runs")
    ap.add_argument("--repeat", type=int, default=None, help="timed calls per setting")
    ap.add_argument("--skip-precision", action="store_true", help="only the throughput part")
    ap.add_argument("--skip-throughput", action="store_true", help="only the precision part")
    args = ap.parse_args(argv)
    repeat = args.repeat or (2 if args.quick else 5)
    print("bench_tracker" + (" (--quick)" if args.quick else ""))
    print(machine_info())
    t0 = time.perf_counter()
    if not args.skip_precision:
        work_precision(args.quick, repeat)
    if not args.skip_throughput:
        throughput(args.quick, repeat)
    print(f"\ntotal {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
