"""Fig. 2: the three contact situations, standing, no contact and lying, from real model runs.

Three cells approach the floor in a uniform flow with the default wall rule, the walls seeing
the true spheroid (:mod:`tracker.shape_projection`): one tip first (it registers ``standing``
and tilts), one parallel to the floor but above it (no contact), one side-on (``lying``). The
script saves the states at which each situation is first recorded in ``res.contact``
(``fig2_contacts.json``: centre, quaternion, axis, mode, the spheroid's exact gap and the
32-bead envelope's least gap) and draws the cells' outlines and beads (the paper's Fig. 1C
model, which the walls no longer see) in the x-z plane from that file
(``fig2_contacts.png``).

Usage: ``python -m paper_figures.fig2_contacts [--out outputs/figures]``
"""

from __future__ import annotations

import argparse
import json
import math
import os

import numpy as np

from tracker import Cells, CellShape, Physics, simulate
from tracker.beads import BeadModel
from tracker.flows import Uniform
from tracker.result import CONTACT_NAMES
from tracker.shape_projection import spheroid_gaps
from tracker.walls import PlaneWall, Walls

UM = 1e-6
U = 1e-3  # m/s


def compute(beta=4.0):
    shape = CellShape(beta=beta)
    floor = Walls(PlaneWall((0, 0, 0), (0, 0, 1)))
    tilt = math.radians(20)
    runs = {
        "standing": ((0, 0, 3 * UM), (math.sin(tilt), 0, -math.cos(tilt)), (0.3 * U, 0, -U), 2),
        "no contact": ((0, 0, 1.2 * UM), (1, 0, 0), (U, 0, 0), 0),
        "lying": ((0, 0, 1.5 * UM), (1, 0, 0.05), (U, 0, -0.3 * U), 1),
    }
    bm = BeadModel(shape)
    out = {"a_um": shape.a / UM, "b_um": shape.b / UM, "bead_radius_um": bm.bead_radius / UM}
    cases = []
    for name, (x0, p0, u, want) in runs.items():
        res = simulate(
            Uniform(u),
            Cells.single(x0, p0, shape),
            0.01,
            integrator="euler",
            dt=2e-5,
            save_every=1e-4,
            physics=Physics.none(),
            walls=floor,
        )
        c = res.contact[0]
        k = int(np.argmax(c == want)) if want else len(res.t) - 1
        if c[k] != want:
            raise RuntimeError(f"{name}: mode {want} never recorded; modes seen {set(c)}")
        x, q = res.position[0, k], res.quaternion[0, k]
        gaps = floor.signed_distance(bm.world_positions(x, q)) - bm.bead_radius
        cases.append(
            {
                "name": name,
                "mode": CONTACT_NAMES[int(c[k])],
                "t_s": float(res.t[k]),
                "centre_um": (x / UM).tolist(),
                "quaternion": q.tolist(),
                "axis": res.orientation[0, k].tolist(),
                "min_bead_gap_um": float(gaps.min() / UM),
                "gap_um": float(spheroid_gaps(x, q, floor, shape) / UM),
                "beads_um": (bm.world_positions(x, q) / UM).tolist(),
            }
        )
    out["cases"] = cases
    return out


def plot(data, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    a, b, r = data["a_um"], data["b_um"], data["bead_radius_um"]
    fig, axes = plt.subplots(1, 3, figsize=(10, 4.0), sharey=True)
    th = np.linspace(0, 2 * np.pi, 200)
    for ax, c in zip(axes, data["cases"], strict=True):
        x = np.asarray(c["centre_um"])
        p = np.asarray(c["axis"])
        # outline: the ellipse cut by the x-z plane through the centre (axis nearly in it)
        e = np.array([p[0], p[2]]) / max(np.hypot(p[0], p[2]), 1e-12)
        f = np.array([-e[1], e[0]])
        ax.plot(
            x[0] + b * np.cos(th) * e[0] + a * np.sin(th) * f[0],
            x[2] + b * np.cos(th) * e[1] + a * np.sin(th) * f[1],
            "k-",
            lw=1.2,
        )
        for bead in np.asarray(c["beads_um"]):
            ax.add_patch(Circle((bead[0], bead[2]), r, alpha=0.25, color="tab:blue"))
        ax.axhspan(-1, 0, color="0.75")
        ax.set_aspect("equal")
        ax.set_xlim(x[0] - 2.6, x[0] + 2.6)
        ax.set_ylim(-0.5, 4.0)
        ax.set_xlabel("x (um)")
        ax.set_title(
            f"{c['name']}: mode {c['mode']!r}\ngap {c['gap_um']:.3f} um "
            f"(bead envelope {c['min_bead_gap_um']:.3f} um)",
            fontsize=9,
        )
    axes[0].set_ylabel("z, height above the wall (um)")
    fig.suptitle("Fig. 2: contact situations recorded by the model (wall shaded)", fontsize=10)
    fig.tight_layout(rect=(0.01, 0.02, 1.0, 0.97))
    fig.savefig(path, dpi=150)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="outputs/figures")
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    data = compute()
    jpath = os.path.join(args.out, "fig2_contacts.json")
    with open(jpath + ".tmp", "w") as f:
        json.dump(data, f, indent=1)
    os.replace(jpath + ".tmp", jpath)
    with open(jpath) as f:
        plot(json.load(f), os.path.join(args.out, "fig2_contacts.png"))
    print(f"wrote {jpath} and fig2_contacts.png")


if __name__ == "__main__":
    main()
