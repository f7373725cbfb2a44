"""Fig. 4 A-C: motion streams of rod-shaped cells (beta = 1, 2, 4) through three post arrays.

For each design -- A circular posts (``posts_circular``), B oval posts tilted along the array
diagonal (``posts_oval_tilted``), C oval posts rotated further (``posts_oval_rotated``) -- a
top view: the fluid speed at mid-height z = 5 um (filled contours, mm/s), the posts, the
paths of the beta = 1, 2 and 4 cells (one colour each) and arrows from the cell's centre
along its in-plane orientation every N saves; and a side view: x against height z (0-10 um)
with arrows along (p_x, p_z), and below it the angle between the cell's axis and the flow
(+x) against x. The legend gives each group's bump fraction: the mean lateral displacement
per post row over the row shift (1: bumping mode, 0: zigzag).

Each design's data go to ``fig4_<case>.npz`` and ``.json`` (the movies reuse the npz); the
figures -- ``fig4_<case>.png`` per design and ``fig4_posts.png`` with rows A, B, C -- are
drawn from the npz files alone.

Usage: ``python -m paper_figures.fig4_posts [--out outputs/figures] [--preset NAME]
[--arrow-every 8] [--plot-only]``
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from flowfem.geometry import PostArrayParams
from paper_figures import drawing
from paper_figures.drawing import MM_S, UM
from tracker.result import STATUS_NAMES

CASES = ("posts_circular", "posts_oval_tilted", "posts_oval_rotated")
COLOURS = ("white", "#ff9f1c", "#ff2bd6")  # beta = 1, 2, 4: white, orange, magenta


def collect(layout, field, runs, meta=None):
    """The arrays and JSON summary of one design from its Layout, FlowField and GroupRuns."""
    from cases.analysis import bump_fraction, displacement_per_row

    posts = layout.params_of(PostArrayParams)
    gs = list(runs.values())
    cat = lambda f: np.concatenate([f(g) for g in gs])  # noqa: E731
    rep = lambda f: np.concatenate([[f(g)] * g.result.n_cells for g in gs])  # noqa: E731
    bump = cat(lambda g: bump_fraction(displacement_per_row(g.result, layout), layout))
    arrays = {
        **drawing.speed_grid(field, layout, step=0.5 * UM),
        **drawing.layout_polygons(layout),
        "t": gs[0].result.t,
        "pos": cat(lambda g: g.result.position) / UM,
        "ori": cat(lambda g: g.result.orientation),
        "cell_speed": cat(lambda g: np.linalg.norm(g.result.velocity, axis=-1)) / MM_S,
        "status": cat(lambda g: g.result.status),
        "bump": bump,
        "group": rep(lambda g: gs.index(g)),
        "cell_a": rep(lambda g: g.shape.a / UM),
        "cell_b": rep(lambda g: g.shape.b / UM),
        "labels": np.array([g.label for g in gs]),
        "betas": np.array([g.shape.beta for g in gs]),
        "height": layout.height / UM,
        "title": np.array((meta or {}).get("title", layout.name)),
    }
    summary = {
        **(meta or {}),
        "groups": {
            g.label: {
                "status": [STATUS_NAMES[int(s)] for s in g.result.status],
                "bump_fraction": [float(b) for b in bump[arrays["group"] == i]],
                "y_start_um": (g.result.position[:, 0, 1] / UM).tolist(),
                "y_end_um": (g.result.final_position[:, 1] / UM).tolist(),
                "wall_s": g.wall_s,
            }
            for i, g in enumerate(gs)
        },
        "lateral_period_um": posts.lateral_period / UM,
        "post_angle_deg": float(np.degrees(posts.post_angle)),
        "row_shift": posts.row_shift,
    }
    return arrays, summary


def compute(name, preset=None):
    """Field and runs of the case ``name``; see :func:`collect`."""
    from cases import load_case

    case = load_case(name, preset=preset)
    cf = case.field()
    t0 = time.perf_counter()
    runs = case.run(progress=False)
    spec = case.spec["case"]
    what = spec.get("description", name).split(":")[0]
    meta = {
        "case": name,
        "figure": spec.get("figure", ""),
        "title": f"{spec.get('figure', '')} {what}",
    }
    meta |= {"preset": case.preset, "digest": case.digest(), "run_s": time.perf_counter() - t0}
    return collect(cf.layout, cf.field, runs, meta)


def _label(d, g):
    b = d["bump"][d["group"] == g]
    return (
        f"{d['labels'][g]} (bump {np.nanmean(b):.2f})"
        if np.isfinite(b).any()
        else str(d["labels"][g])
    )


def draw_design(fig, spec, d, arrow_every=8, letter=""):
    """Top view, side view and angle panel of one design into the SubplotSpec ``spec``."""
    sub = spec.subgridspec(
        2, 2, width_ratios=(2.7, 1), height_ratios=(1, 1), wspace=0.2, hspace=0.75
    )
    top, side, ang = (
        fig.add_subplot(sub[:, 0]),
        fig.add_subplot(sub[0, 1]),
        fig.add_subplot(sub[1, 1]),
    )
    cs = drawing.draw_speed(top, d["x"], d["y"], d["speed"])
    drawing.draw_layout(top, d, lw=0.8)
    k = slice(0, None, arrow_every)
    for i in range(len(d["status"])):
        g, p, o = d["group"][i], d["pos"][i], d["ori"][i]
        c = COLOURS[g % len(COLOURS)]
        kw = {"color": c, "label": _label(d, g) if i == np.argmax(d["group"] == g) else None}
        top.plot(p[:, 0], p[:, 1], lw=1.1, zorder=5, **kw)
        top.quiver(
            *p[k, :2].T,
            *o[k, :2].T,
            color=c,
            angles="xy",
            scale_units="xy",
            scale=1 / 3.5,
            width=0.0018,
            headwidth=3.5,
            zorder=6,
        )
        side.plot(p[:, 0], p[:, 2], lw=0.8, color=c)
        side.quiver(
            p[k, 0],
            p[k, 2],
            o[k, 0],
            o[k, 2],
            color=c,
            angles="uv",
            scale_units="inches",
            scale=5,
            width=0.005,
            headwidth=3,
            pivot="tail",
            zorder=3,
        )
        if d["betas"][g] > 1:  # a sphere's axis carries no information
            ang.plot(
                p[:, 0], np.degrees(np.arccos(np.clip(np.abs(o[:, 0]), 0, 1))), lw=0.7, color=c
            )
    top.set_aspect("equal")
    top.set_xlim(d["x"][0], d["x"][-1])
    top.set_ylim(d["y"][0], d["y"][-1])
    top.set_xlabel("x (um)  (flow along +x)")
    top.set_ylabel("y (um)")
    top.set_title(
        f"{letter}{d['title']}: top view, z = {d['height'] / 2:g} um", fontsize=9, loc="left"
    )
    top.legend(
        fontsize=8,
        loc="lower right",
        bbox_to_anchor=(1.0, 1.0),
        ncol=3,
        frameon=False,
        borderaxespad=0.1,
        handlelength=1.5,
        labelcolor="k",
        facecolor="0.3",
    )
    for line in top.get_legend().get_lines():
        line.set_path_effects([matplotlib_stroke()])
    ticks = np.linspace(0, cs.levels[-1], 5).round(1)
    fig.colorbar(cs, ax=top, label="fluid speed (mm/s)", fraction=0.025, pad=0.01, ticks=ticks)
    for ax in (side, ang):
        ax.set_facecolor("0.3")
        ax.set_xlim(d["x"][0], d["x"][-1])
        ax.set_xlabel("x (um)", labelpad=1)
    side.set_ylim(0, d["height"])
    side.set_ylabel("z (um)")
    side.set_title(f"side view, arrows (p_x, p_z) every {arrow_every} saves", fontsize=9)
    ang.set_ylim(0, 90)
    ang.set_yticks([0, 45, 90])
    ang.set_ylabel("axis to flow (deg)", fontsize=8)
    ang.set_title("angle between the cell axis and +x (beta > 1)", fontsize=9)
    return top, side, ang


def matplotlib_stroke():
    """A black outline for light legend lines."""
    from matplotlib import patheffects

    return patheffects.withStroke(linewidth=2.5, foreground="k")


def plot(npzs, png, arrow_every=8):
    """Draw ``png`` with one row per data file of ``npzs``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h = 3.4 * len(npzs) + 0.9
    fig = plt.figure(figsize=(17, h))
    gs = fig.add_gridspec(
        len(npzs), 1, hspace=0.9 / 3.4, left=0.045, right=0.99, top=1 - 0.6 / h, bottom=0.45 / h
    )
    for r, path in enumerate(npzs):
        draw_design(
            fig, gs[r], dict(np.load(path)), arrow_every, "ABC"[r] + "   " if len(npzs) > 1 else ""
        )
    fig.suptitle(
        "Fig. 4: motion streams of cells of aspect ratio beta = 1, 2, 4 (a = 0.5 um) in post arrays"
    )
    fig.savefig(png, dpi=130)
    plt.close(fig)
    return png


def main(argv=None):
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--out", default="outputs/figures")
    ap.add_argument("--preset", default=None, help="case preset (default: 'default')")
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=CASES)
    ap.add_argument("--arrow-every", type=int, default=8, help="orientation arrows every N saves")
    ap.add_argument("--plot-only", action="store_true", help="replot from the existing data")
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    t0 = time.perf_counter()
    done = []
    for name in a.cases:
        stem = os.path.join(a.out, f"fig4_{name}")
        if not a.plot_only:
            drawing.save_data(stem, *compute(name, a.preset))
        plot([stem + ".npz"], stem + ".png", a.arrow_every)
        done.append(stem + ".npz")
        print(f"wrote {stem}.png ({time.perf_counter() - t0:.1f} s)")
    if len(done) > 1:
        plot(done, os.path.join(a.out, "fig4_posts.png"), a.arrow_every)
        print(f"wrote {os.path.join(a.out, 'fig4_posts.png')} ({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
