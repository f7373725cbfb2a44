"""Movies 1-3 (the paper's ESI): cells of beta = 1, 2, 4 moving through the three post arrays.

One animated GIF per Fig. 4 design (``movie_<case>.gif``; also ``.mp4`` when ffmpeg is
found): the top view of the fluid speed at mid-height (mm/s) with the posts, and each cell's
current outline -- the spheroid projected on the xy plane, filled in its group's colour --
with the path it has travelled so far. Built from ``fig4_<case>.npz`` (written by
:mod:`paper_figures.fig4_posts`, which is run first where the file is missing).

Usage: ``python -m paper_figures.movies [--out outputs/figures] [--preset NAME]
[--max-frames 120] [--fps 15] [--dpi 80]``
"""

from __future__ import annotations

import argparse
import os
import shutil
import time

import numpy as np

from paper_figures import drawing, fig4_posts


def frame_indices(pos, max_frames=120):
    """Save indices to show: evenly spread up to the last save with a cell still moving."""
    alive = np.isfinite(pos[..., 0]).any(axis=0)
    last = int(np.nonzero(alive)[0].max()) if alive.any() else 0
    return np.unique(np.linspace(0, last, min(max_frames, last + 1)).round().astype(int))


def _blit_writer():
    """A PillowWriter that takes each frame from the canvas as blitted, without a redraw."""
    from matplotlib.animation import PillowWriter
    from PIL import Image

    class BlitPillowWriter(PillowWriter):
        def grab_frame(self, **savefig_kwargs):
            rgba = np.asarray(self.fig.canvas.buffer_rgba())
            self._frames.append(Image.fromarray(rgba[..., :3].copy()))

    return BlitPillowWriter


def make_movie(npz, stem, *, max_frames=120, dpi=80, fps=15, width=13.0):
    """Write ``stem.gif`` (and ``stem.mp4`` with ffmpeg) from a fig4 data file.

    The static picture (speed, posts, axes) is drawn once; each frame restores it and draws
    the cells, their trails and the clock on it (blitting).

    Returns
    -------
    list of str
        The files written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FFMpegWriter
    from matplotlib.collections import PolyCollection
    from matplotlib.lines import Line2D

    d = dict(np.load(npz))
    x, y, pos, ori = d["x"], d["y"], d["pos"], d["ori"]
    fig, ax = plt.subplots(figsize=(width, width * np.ptp(y) / np.ptp(x) + 1.0), dpi=dpi)
    # 24 colour bands, as in the figure's contours: few colours keep the GIF small
    cmap = matplotlib.colormaps[drawing.FLUID_CMAP].resampled(24).with_extremes(bad="0.6")
    vmax = float(np.nanmax(d["speed"]))
    im = ax.imshow(
        d["speed"],
        extent=(x[0], x[-1], y[0], y[-1]),
        origin="lower",
        cmap=cmap,
        vmin=0,
        vmax=vmax,
        interpolation="nearest",
    )
    drawing.draw_layout(ax, d, lw=0.6)
    colours = [fig4_posts.COLOURS[g % len(fig4_posts.COLOURS)] for g in d["group"]]
    trails = [
        ax.plot([], [], color=c, lw=0.8, alpha=0.8, zorder=5, animated=True)[0] for c in colours
    ]
    cells = PolyCollection(
        [], facecolors=colours, edgecolors="k", linewidths=0.5, zorder=6, animated=True
    )
    ax.add_collection(cells)
    ax.set(xlim=(x[0], x[-1]), ylim=(y[0], y[-1]), aspect="equal", xlabel="x (um)", ylabel="y (um)")
    fig.colorbar(
        im,
        ax=ax,
        label=f"|u| at z = {d['height'] / 2:g} um (mm/s)",
        fraction=0.03,
        pad=0.01,
        shrink=0.8,
    )
    handles = [
        Line2D([], [], ls="", marker="o", mfc=fig4_posts.COLOURS[g], mec="k", label=str(lab))
        for g, lab in enumerate(d["labels"])
    ]
    ax.legend(
        handles=handles, loc="lower left", bbox_to_anchor=(0, 1), ncol=3, fontsize=8, frameon=False
    )
    clock = ax.text(1.0, 1.02, "", transform=ax.transAxes, ha="right", fontsize=9, animated=True)
    fig.tight_layout()
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)

    def update(k):
        segs = []
        for i, line in enumerate(trails):
            line.set_data(pos[i, : k + 1, 0], pos[i, : k + 1, 1])
            alive = np.isfinite(pos[i, k, 0])
            segs.append(
                drawing.outline_xy(pos[i, k], ori[i, k], d["cell_a"][i], d["cell_b"][i], n=25)
                if alive
                else np.zeros((0, 2))
            )
        cells.set_verts(segs)
        clock.set_text(f"{d['title']}   t = {1e3 * d['t'][k]:5.1f} ms")
        fig.canvas.restore_region(background)
        for artist in (*trails, cells, clock):
            ax.draw_artist(artist)

    out = [stem + ".gif"]
    writers = [(_blit_writer()(fps=fps), out[0], dpi)]
    if shutil.which("ffmpeg"):
        out.append(stem + ".mp4")
        writers.append((FFMpegWriter(fps=fps), out[1], 2 * dpi))
    for w, path, wdpi in writers:
        if path.endswith(".mp4"):  # ffmpeg takes full redraws (savefig) that must show the cells
            for artist in (*trails, cells, clock):
                artist.set_animated(False)
        w.setup(fig, path, dpi=wdpi)
        for k in frame_indices(pos, max_frames):
            update(k)
            w.grab_frame()
        w.finish()
    plt.close(fig)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--out", default="outputs/figures")
    ap.add_argument("--preset", default=None, help="case preset, where fig4 data must be computed")
    ap.add_argument("--cases", nargs="+", default=list(fig4_posts.CASES), choices=fig4_posts.CASES)
    ap.add_argument("--max-frames", type=int, default=120)
    ap.add_argument("--fps", type=int, default=15)
    ap.add_argument("--dpi", type=int, default=80)
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    for name in a.cases:
        t0 = time.perf_counter()
        stem = os.path.join(a.out, f"fig4_{name}")
        if not os.path.exists(stem + ".npz"):
            drawing.save_data(stem, *fig4_posts.compute(name, a.preset))
        paths = make_movie(
            stem + ".npz",
            os.path.join(a.out, f"movie_{name}"),
            max_frames=a.max_frames,
            dpi=a.dpi,
            fps=a.fps,
        )
        print(f"wrote {', '.join(paths)} in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
