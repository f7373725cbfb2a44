"""Fig. 1C: the 32-bead model of an E. coli cell (a = 0.5 um, b = 2 um), from the model itself.

Writes ``fig1c_beads.json`` (bead centres in the body frame, bead radius, semi-axes, bead-union
and ellipsoid volumes with the Monte Carlo error) and plots ``fig1c_beads.png`` from that file:
the beads and the ellipsoid's outline in the x1-x2 and x1-x3 body planes.

Usage: ``python -m paper_figures.fig1c_beads [--out outputs/figures] [--beta 4]``
"""

from __future__ import annotations

import argparse
import json
import math
import os

import numpy as np

from tracker import CellShape
from tracker.beads import BeadModel

UM = 1e-6


def compute(beta=4.0, a=0.5e-6):
    """The figure's data as a JSON-ready dict (lengths in um)."""
    shape = CellShape(a=a, beta=beta)
    bm = BeadModel(shape)
    vol, err = bm.union_volume()
    return {
        "a_um": shape.a / UM,
        "b_um": shape.b / UM,
        "bead_radius_um": bm.bead_radius / UM,
        "rings": bm.n_rings,
        "per_ring": bm.per_ring,
        "beads_um": (bm.body_positions() / UM).tolist(),
        "union_volume_um3": vol / UM**3,
        "union_volume_err_um3": err / UM**3,
        "ellipsoid_volume_um3": 4.0 / 3.0 * math.pi * shape.a**2 * shape.b / UM**3,
    }


def plot(data, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Ellipse

    x = np.asarray(data["beads_um"])
    a, b, r = data["a_um"], data["b_um"], data["bead_radius_um"]
    fig, axes = plt.subplots(1, 2, figsize=(8, 4.2))
    for ax, (i, j, name) in zip(axes, ((0, 1, "x1"), (2, 1, "x3")), strict=True):
        ax.add_patch(Ellipse((0, 0), 2 * a, 2 * b, fill=False, lw=1.5, color="k"))
        for p in x:
            ax.add_patch(Circle((p[i], p[j]), r, alpha=0.35, color="tab:blue"))
        ax.plot(x[:, i], x[:, j], ".", color="tab:blue", ms=3)
        ax.set_aspect("equal")
        ax.set_xlim(-1.4 * a - r, 1.4 * a + r)
        ax.set_ylim(-1.1 * b, 1.1 * b)
        ax.set_xlabel(f"{name} (um)")
        ax.set_ylabel("x2, symmetry axis (um)")
    ratio = data["union_volume_um3"] / data["ellipsoid_volume_um3"]
    fig.suptitle(
        f"Fig. 1C: {data['rings']} x {data['per_ring']} beads, r_b = {r:.3f} um, "
        f"a = {a:g} um, b = {b:g} um\nbead union / ellipsoid volume = {ratio:.2f}",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="outputs/figures")
    ap.add_argument("--beta", type=float, default=4.0)
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    data = compute(args.beta)
    jpath = os.path.join(args.out, "fig1c_beads.json")
    tmp = jpath + ".tmp"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=1)
    os.replace(tmp, jpath)
    with open(jpath) as f:
        plot(json.load(f), os.path.join(args.out, "fig1c_beads.png"))
    print(f"wrote {jpath} and fig1c_beads.png")


if __name__ == "__main__":
    main()
