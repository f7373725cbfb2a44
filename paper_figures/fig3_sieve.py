"""Fig. 3: E. coli cells carried through the U-shaped sieve trap, over the flow that carries them.

The fluid speed at mid-height z = H/2 (filled contours, log scale, mm/s) with its in-plane
streamlines, the chamber, ports and sieve, and time-lapse outlines of the cells: every k-th
saved state of each cell, drawn as the spheroid's outline projected on the xy plane and
coloured by the cell's speed (second colour bar, mm/s) -- the paper's "V indicates velocity
magnitude of both fluid and bacteria". Left: the whole chamber; right: a 40 um x 30 um zoom
on the sieve. Deposited cells (trapped at the aperture) are marked, as are cells still in the
chamber at the end of the run.

The cells are the case's ``sieve_trap`` run (``case.run()``, flux-weighted at the inlet), plus
(unless ``--no-aimed``) two cells started on streamlines that end in the aperture
(:func:`cases.sieve.capture_seeds`), run for 12 s: the paper's "trapping motions". The data
go to ``fig3_sieve.npz`` and ``fig3_sieve.json``; the figure, ``fig3_sieve.png``, is drawn
from the npz alone.

Usage: ``python -m paper_figures.fig3_sieve [--out outputs/figures] [--preset NAME]
[--count 60] [--every 3] [--no-aimed] [--plot-only]``
"""

from __future__ import annotations

import argparse
import collections
import os
import time

import numpy as np

from flowfem.geometry import SieveTrapParams
from paper_figures import drawing
from paper_figures.drawing import MM_S, UM
from tracker.result import STATUS_NAMES

STEM = "fig3_sieve"
ZOOM = (40 * UM, 30 * UM)


def zoom_box(layout):
    """A 40 um x 30 um box (m) around the sieve's U."""
    sieve = layout.params_of(SieveTrapParams)
    xc, yc = sieve.sieve_center
    ym = yc + (sieve.sieve_depth - sieve.wall_thickness) / 2
    return (xc - ZOOM[0] / 2, ym - ZOOM[1] / 2, xc + ZOOM[0] / 2, ym + ZOOM[1] / 2)


def collect(layout, field, runs, *, every=3, aimed=(), meta=None):
    """The figure's arrays and JSON summary.

    Parameters
    ----------
    layout, field
        The case's Layout and FlowField (anything with ``velocity``).
    runs, aimed : dict or sequence of GroupRun
        The case's runs and the extra centreline runs.
    every : int
        Keep every ``every``-th saved state for the time lapse.
    """
    groups = [(g, False) for g in runs.values()] + [(g, True) for g in aimed]
    res = [g.result for g, _ in groups]
    longest = max(res, key=lambda r: len(r.t))  # runs share the save interval, not the end

    def cell(name):
        parts = []
        for r in res:
            a = getattr(r, name)
            if a.ndim >= 2 and a.shape[1] == len(r.t) and len(r.t) < len(longest.t):
                pad = np.full((a.shape[0], len(longest.t) - len(r.t), *a.shape[2:]), np.nan)
                a = np.concatenate([a, pad], axis=1)
            parts.append(a)
        return np.concatenate(parts)

    n_of = [r.n_cells for r in res]
    path = cell("position") / UM
    k = np.arange(0, len(longest.t), every)
    speed = np.linalg.norm(cell("velocity"), axis=-1) / MM_S
    box = zoom_box(layout)
    whole = drawing.speed_grid(field, layout, step=1.0 * UM)
    zoom = drawing.speed_grid(field, layout, box=box, step=0.1 * UM)
    sieve = layout.params_of(SieveTrapParams)
    ap = np.array([sieve.aperture_x, sieve.sieve_center[1]])
    u_ap = field.velocity(np.array([[ap[0], ap[1], layout.height / 2]]))[0]
    arrays = {
        **whole,
        **{"z" + key: v for key, v in zoom.items()},
        **drawing.layout_polygons(layout),
        "t": longest.t,
        "path": path.astype(np.float32),
        "lapse_pos": path[:, k],
        "lapse_ori": cell("orientation")[:, k],
        "lapse_speed": speed[:, k],
        "final_pos": cell("final_position") / UM,
        "final_ori": cell("final_orientation"),
        "status": cell("status"),
        "t_final": cell("t_final"),
        "cell_a": np.repeat([g.shape.a / UM for g, _ in groups], n_of),
        "cell_b": np.repeat([g.shape.b / UM for g, _ in groups], n_of),
        "aimed": np.repeat([a for _, a in groups], n_of),
        "aperture": ap / UM,
        "aperture_width": sieve.aperture_width / UM,
        "zoom_box": np.asarray(box) / UM,
        "height": layout.height / UM,
        "lapse_dt": every * (res[0].t[1] - res[0].t[0]) if len(res[0].t) > 1 else 0.0,
    }
    names = np.array([STATUS_NAMES[int(s)] for s in arrays["status"]])
    summary = {
        **(meta or {}),
        "cells": len(names),
        "status_counts": dict(collections.Counter(names[~arrays["aimed"]].tolist())),
        "aimed_status": names[arrays["aimed"]].tolist(),
        "deposited": int(np.sum(names == "deposited")),
        "lapse_dt_s": float(arrays["lapse_dt"]),
        "aperture_speed_mm_s": float(np.linalg.norm(u_ap) / MM_S),
        "max_fluid_speed_mm_s": float(np.nanmax(whole["speed"])),
        # the slit: centre x, the bar's upstream face y (its mouth), width (um)
        "aperture_um": {
            "x": float(ap[0] / UM),
            "y_mouth": float((sieve.sieve_center[1] + sieve.wall_thickness / 2) / UM),
            "width": float(sieve.aperture_width / UM),
        },
        "wall_s": {g.label + (" (aimed)" if a else ""): g.wall_s for g, a in groups},
    }
    return arrays, summary


def compute(preset=None, count=None, every=3, aimed=2):
    """Run the ``sieve_trap`` case and ``aimed`` capture-streamline cells; see :func:`collect`."""
    from cases import load_case

    case = load_case("sieve_trap", preset=preset)
    cf = case.field()
    t0 = time.perf_counter()
    runs = case.run(count=count, progress=False)
    extra = []
    if aimed:
        # cells started on streamlines that end in the aperture (cases.sieve.capture_seeds),
        # each on its own (an empty sieve) and long enough to be held (~4 s in the U)
        from cases.sieve import capture_seeds

        xs = capture_seeds(cf.field, cf.layout, aimed, np.random.default_rng(2)) / UM
        for x, y, z in xs:
            line = {"mode": "line", "x_um": x, "y_um": [y, y], "z_um": z, "count": 1}
            c2 = case.with_overrides({"seeding": line, "track": {"t_end_s": 12.0}})
            extra.extend(c2.run(progress=False).values())
    meta = {"case": case.name, "preset": case.preset, "digest": case.digest()}
    meta["run_s"] = time.perf_counter() - t0
    return collect(cf.layout, cf.field, runs, every=every, aimed=extra, meta=meta)


SHOWN = {"exited": "left by the outlet", "done": "still in the chamber at t_end"}


def _spaced(xy, gap):
    """Indices of the points of a path, each at least ``gap`` from the last one kept."""
    keep, last = [], None
    for i, p in enumerate(xy):
        if last is None or np.hypot(*(p - last)) >= gap:
            keep.append(i)
            last = p
    return np.array(keep, int)


def _cells(ax, d, sel, norm, gap=0.0):
    """Time-lapse outlines of the cells ``sel`` (black under the colour), an outline left out
    when closer than ``gap`` (um) to the last one drawn; returns the LineCollection."""
    from matplotlib.collections import LineCollection

    segs, vals = [], []
    for i in np.nonzero(sel)[0]:
        ok = np.isfinite(d["lapse_pos"][i, :, 0]) & np.isfinite(d["lapse_speed"][i])
        k = np.nonzero(ok)[0]
        k = k[_spaced(d["lapse_pos"][i, k, :2], gap)]
        a, b = d["cell_a"][i], d["cell_b"][i]
        segs.append(drawing.outline_xy(d["lapse_pos"][i, k], d["lapse_ori"][i, k], a, b))
        vals.append(d["lapse_speed"][i, k])
    segs = np.concatenate(segs)
    ax.add_collection(LineCollection(segs, colors="k", lw=1.6, zorder=5))
    lc = LineCollection(segs, cmap=drawing.CELL_CMAP, norm=norm, lw=0.8, zorder=5)
    lc.set_array(np.clip(np.concatenate(vals), norm.vmin, norm.vmax))
    ax.add_collection(lc)
    return lc


def plot(npz, png, shown=15):
    """Draw ``png`` from the data file ``npz`` of :func:`main`.

    The whole-chamber panel shows the outlines of ``shown`` of the seeded cells (and of every
    aimed, deposited or still moving cell), the zoom those of all; paths are drawn for all.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    d = dict(np.load(npz))
    st, aimed = d["status"], d["aimed"].astype(bool)
    dep, done = st == 6, st == 1
    n_seeded = int((~aimed).sum())
    some = np.zeros(len(st), bool)
    some[np.nonzero(~aimed)[0][:: max(1, -(-n_seeded // shown))]] = True
    some |= aimed | dep | done
    fig = plt.figure(figsize=(13, 9))
    gs = fig.add_gridspec(4, 2, width_ratios=(1, 1.35), height_ratios=(6, 0.22, 0.22, 1.6))
    gs.update(left=0.06, right=0.98, top=0.93, bottom=0.06, wspace=0.15, hspace=0.6)
    axes = [fig.add_subplot(gs[:, 0]), fig.add_subplot(gs[0, 1])]
    vmax = float(np.nanmax(d["speed"]))
    norm = drawing.speed_norm(vmax, vmin=vmax * 1e-4)
    panels = ((axes[0], "", 1.5, some, 2.0), (axes[1], "z", 1.3, np.ones_like(some), 0.5))
    for ax, pre, dens, sel, gap in panels:
        ux, uy = d[pre + "ux"], d[pre + "uy"]
        grid = (d[pre + "x"], d[pre + "y"], d[pre + "speed"], ux, uy)
        cs = drawing.draw_speed(ax, *grid, norm=norm, density=dens, stream=(0.45, 0.45, 0.45, 0.8))
        drawing.draw_layout(ax, d)
        for i in range(len(st)):
            ls = (0, (3, 2)) if aimed[i] else "-"
            ax.plot(*d["path"][i, :, :2].T, ls=ls, color="k", lw=0.5, alpha=0.6, zorder=4)
        lc = _cells(ax, d, sel, norm, gap)
        f = d["final_pos"]
        ax.plot(f[dep, 0], f[dep, 1], "X", ms=12, mfc="r", mec="w", zorder=7)
        ax.plot(f[done, 0], f[done, 1], "o", ms=8, mfc="none", mec="k", mew=1.5, zorder=7)
        ax.set_aspect("equal")
        ax.set_xlabel("x (um)")
        ax.set_ylabel("y (um)")
    x0, y0, x1, y1 = d["zoom_box"]
    axes[0].set_xlim(d["x"][0], d["x"][-1])
    axes[0].set_ylim(d["y"][0], d["y"][-1])
    axes[0].add_patch(
        plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="k", lw=1.2, zorder=8)
    )
    ytop = d["y"][-1]
    arrow = {"arrowstyle": "-|>", "lw": 1.5, "color": "k"}
    axes[0].annotate("flow", (28, ytop - 35), (28, ytop - 8), ha="center", arrowprops=arrow)
    axes[1].set_xlim(x0, x1)
    axes[1].set_ylim(y0, y1)
    axes[1].plot(*d["aperture"], "+", color="r", ms=16, mew=1.5, zorder=6)
    counts = collections.Counter(STATUS_NAMES[int(s)] for s in st[~aimed])
    axes[0].set_title(
        f"whole chamber at z = {d['height'] / 2:g} um\n{n_seeded} cells seeded at the inlet: "
        + ", ".join(f"{v} {SHOWN.get(k, k)}" for k, v in sorted(counts.items())),
        fontsize=9,
    )
    axes[1].set_title(
        f"zoom on the sieve; red +: the {d['aperture_width']:g} um aperture", fontsize=9
    )
    for r, m, lab in ((1, cs, "fluid speed |u| at mid-height"), (2, lc, "cell speed |V|")):
        cb = fig.colorbar(m, cax=fig.add_subplot(gs[r, 1]), orientation="horizontal")
        cb.set_label(lab + " (mm/s, log scale)", fontsize=9)
        cb.set_ticks([t for t in 10.0 ** np.arange(-4, 3) if norm.vmin <= t <= vmax])
    key = lambda label, **kw: Line2D([], [], label=label, **kw)  # noqa: E731
    every = f"cell outline every {1e3 * d['lapse_dt']:.3g} ms, if 2 um (zoom: 0.5 um) from the last"
    handles = [
        key(every, color="orange"),
        key(f"(outlines of {int(some.sum())} of the {len(st)} cells in the whole chamber)", ls=""),
        key("cell path (flux-weighted seeding at the inlet)", color="k", lw=0.6),
        key("cell started on a streamline into the aperture", color="k", ls=(0, (3, 2)), lw=0.6),
        key(f"deposited at the aperture ({dep.sum()})", ls="", marker="X", mfc="r", mec="k"),
        key(f"still moving at t_end ({done.sum()})", ls="", marker="o", mfc="none", mec="k"),
    ]
    if not aimed.any():
        handles.pop(2)
    leg = fig.add_subplot(gs[3, 1])
    leg.axis("off")
    leg.legend(handles=handles, loc="center", fontsize=8, frameon=False)
    fig.suptitle(
        "Fig. 3: E. coli (a = 0.5 um, b = 2 um) in the U-sieve trap, 0.1 uL/min; "
        "V: speed of the fluid and of the cells"
    )
    fig.savefig(png, dpi=140)
    plt.close(fig)
    return png


def main(argv=None):
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--out", default="outputs/figures")
    ap.add_argument("--preset", default=None, help="case preset (default: 'default')")
    ap.add_argument("--count", type=int, default=None, help="cells seeded at the inlet (case: 60)")
    ap.add_argument("--every", type=int, default=3, help="time-lapse: every k-th saved state")
    ap.add_argument(
        "--aimed",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also release 2 cells on streamlines that end in the aperture (12 s runs)",
    )
    ap.add_argument("--plot-only", action="store_true", help="replot from the existing data")
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    stem = os.path.join(a.out, STEM)
    t0 = time.perf_counter()
    if not a.plot_only:
        arrays, summary = compute(a.preset, a.count, a.every, 2 if a.aimed else 0)
        drawing.save_data(stem, arrays, summary)
    plot(stem + ".npz", stem + ".png")
    print(f"wrote {stem}.png from {stem}.npz in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
