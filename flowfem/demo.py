"""End-to-end demo: mesh a small staggered post array, solve Stokes, write the field (npz +
VTU for ParaView) and a figure of the speed at mid-height (PNG).

Run ``python -m flowfem.demo --out outputs/demo`` (``make reproduce`` does).
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import numpy as np

from .geometry import UM, post_array
from .mesh import MeshSizes, build_mesh
from .stokes import solve_stokes

log = logging.getLogger("flowfem.demo")


def speed_figure(field, layout, path, n=(400, 160)):
    """Speed contours at mid-height with the posts drawn, saved to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x0, y0, x1, y1 = layout.bbox()
    X, Y = np.meshgrid(np.linspace(x0, x1, n[0]), np.linspace(y0, y1, n[1]))
    pts = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, layout.height / 2)])
    u = field.velocity(pts)
    speed = np.linalg.norm(u, axis=1).reshape(X.shape)  # NaN outside the fluid
    fig, ax = plt.subplots(figsize=(10, 10 * (y1 - y0) / (x1 - x0) + 1.2))
    cs = ax.contourf(X / UM, Y / UM, speed * 1e6, levels=30, cmap="viridis")
    fig.colorbar(cs, ax=ax, label="speed (um/s)", shrink=0.8)
    sx, sy = np.meshgrid(np.linspace(x0, x1, 60), np.linspace(y0, y1, 24))
    su = u[:, :2].reshape(X.shape + (2,))
    ax.streamplot(
        X / UM,
        Y / UM,
        np.nan_to_num(su[..., 0]),
        np.nan_to_num(su[..., 1]),
        color="w",
        density=1.2,
        linewidth=0.5,
        arrowsize=0.5,
    )
    ax.set_aspect("equal")
    ax.set_xlabel("x (um)")
    ax.set_ylabel("y (um)")
    ax.set_title(f"{layout.name}: speed at mid-height z = {layout.height / 2 / UM:g} um")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="outputs/demo", help="output folder")
    ap.add_argument("--rows", type=int, default=6)
    ap.add_argument("--posts", type=int, default=3)
    ap.add_argument("--h-max", type=float, default=2.5, help="mesh size far from posts (um)")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    logging.basicConfig(
        level=logging.WARNING if a.quiet else logging.INFO,
        format="%(asctime)s %(message)s",
        datefmt="%H:%M:%S",
    )
    logging.getLogger("skfem").setLevel(logging.WARNING)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    layout = post_array(
        post_diameter=8 * UM,
        gap=4 * UM,
        row_shift=0.1,
        n_rows=a.rows,
        n_posts=a.posts,
        height=10 * UM,
        name="demo_posts",
    )
    dm = build_mesh(layout, MeshSizes(h_max=a.h_max * UM))
    log.info("%r", dm)
    sol = solve_stokes(dm, flow_rate=0.1e-9 / 60)
    log.info("%r", sol)
    field = sol.field()
    field.save(out / "field.npz")
    field.to_vtu(out / "field.vtu")
    dm.to_vtu(out / "mesh.vtu")
    speed_figure(field, layout, out / "speed_midplane.png")
    d = sol.diagnostics
    summary = {
        "layout": layout.name,
        "dofs": d.n_dofs,
        "tets": dm.quality.n_elements,
        "min_dihedral_deg": dm.quality.min_dihedral_deg,
        "solver": d.solver,
        "iterations": d.iterations,
        "residual": d.residual,
        "mass_balance": d.mass_balance,
        "fluxes_m3_s": d.fluxes,
        "timings_s": d.timings,
        "wall_s": time.perf_counter() - t0,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    print(
        f"demo: {d.n_dofs} DOFs, mass balance {d.mass_balance:.1e}, outputs in {out}/ "
        "(field.npz, field.vtu, mesh.vtu, speed_midplane.png, summary.json)"
    )


if __name__ == "__main__":
    main()
