"""What the walls see: the 32-bead envelope against the true spheroid (issue 15).

Three measurements, written to ``docs/charts/shape_contact.{json,md}`` with the commit:

- ``widths``: the width of E. coli's bead envelope (a = 0.5 um, b = 2 um, r_b = 0.285 um)
  along a fixed direction across its axis as the cell spins about the axis, against the
  spheroid's 2a (support functions);
- ``slit``: rods (beta = 4) and spheres driven by a uniform flow into a slit between two
  circular posts, 5 % narrower and 5 % wider than the cell (2a), 16 cells each in random
  tilts at spins 0, 22.5, 45, 67.5 deg: how many pass, with each wall rule;
- ``convergence``: a rod driven past a circular post (its lateral position; the tip hits
  the post and the rod slides round) and a rod driven tip first into a 0.8 um slit (its
  centre's position: how far the tip enters), as the tolerance falls, DOPRI5 and RODAS4,
  with the bead rule, the spheroid split (projection after each step) and the spheroid with
  constrained rates, all against the constrained rates at rtol 1e-11.

Usage: ``python benchmarks/bench_shape_contact.py [--only widths,slit,convergence]
[--out docs/charts]``
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from flowfem.geometry import UM
from flowfem.provenance import git_hash
from tracker import Cells, CellShape, simulate
from tracker.beads import BeadModel
from tracker.flows import Uniform
from tracker.walls import CircularPost, PlaneWall, Walls

ROD = CellShape(a=0.5 * UM, beta=4.0)
SPHERE = CellShape(a=0.5 * UM, beta=1.0)


SPINS_DEG = tuple(np.arange(0.0, 91.0, 7.5))


def widths(spins_deg=SPINS_DEG):
    """Width (m) of the bead envelope along one fixed direction across the axis (a wall's
    normal, say) as the cell spins about its axis, from its support function; the
    spheroid's is 2a at every spin."""
    bm = BeadModel(ROD)
    body = bm.body_positions()
    out = []
    for s in np.radians(spins_deg):
        n = np.array([np.cos(s), 0.0, np.sin(s)])  # the direction in the spun body frame
        w = (body @ n).max() + (-body @ n).max() + 2 * bm.bead_radius
        out.append(float(w))
    return {
        "spin_deg": [float(v) for v in spins_deg],
        "envelope_width_um": [w / UM for w in out],
        "spheroid_width_um": 2 * ROD.a / UM,
        "bead_radius_um": bm.bead_radius / UM,
    }


def _slit(gap, R=4 * UM):
    yc = gap / 2 + R
    return Walls(
        CircularPost((0, yc), R),
        CircularPost((0, -yc), R),
        PlaneWall((0, yc, 0), (0, -1, 0)),
        PlaneWall((0, -yc, 0), (0, 1, 0)),
    )


def slit(n=16):
    rng = np.random.default_rng(4)
    axes = rng.normal(size=(n, 3))
    spins = np.tile(np.radians([0.0, 22.5, 45.0, 67.5]), n // 4)
    x = np.column_stack([np.full(n, -6 * UM), rng.uniform(-0.3, 0.3, n) * UM, np.zeros(n)])
    rows = []
    for name, shape in (("rod", ROD), ("sphere", SPHERE)):
        for rel in (0.95, 1.05):
            for rule in ("beads", "spheroid"):
                res = simulate(
                    Uniform((1e-4, 0, 0)),
                    Cells(x, axes, shape, spins=spins),
                    0.12,
                    rtol=1e-6,
                    walls=_slit(rel * 2 * shape.a),
                    wall_shape=rule,
                )
                rows.append(
                    dict(
                        cell=name,
                        slit_over_width=rel,
                        rule=rule,
                        passed=int((res.final_position[:, 0] > 0).sum()),
                        cells=n,
                    )
                )
                print(rows[-1])
    return rows


MODES = (  # (label, wall_shape, contact_integration)
    ("beads", "beads", "split"),
    ("spheroid split", "spheroid", "split"),
    ("spheroid constrained", "spheroid", "constrained"),
)


def _past_post(rtol, shape, ci, integrator):
    """A rod driven past a circular post: its lateral position after 0.16 s (m)."""
    cells = Cells([[-8 * UM, 0.6 * UM, 0.0]], [[0.9, 0.3, 0.3]], ROD)
    res = simulate(
        Uniform((1e-4, 0, 0)),
        cells,
        0.16,
        rtol=rtol,
        integrator=integrator,
        walls=Walls(CircularPost((0, 0), 3 * UM)),
        wall_shape=shape,
        contact_integration=ci,
        save_every=0.16,
    )
    return float(res.final_position[0, 1]), int(res.stats["accepted"])


def _into_aperture(rtol, shape, ci, integrator):
    """A rod driven tip first, tilted, into a 0.8 um slit: its centre's x after 0.1 s (m),
    how far the tip entered."""
    cells = Cells([[-4 * UM, 0.1 * UM, 0.0]], [[0.95, 0.25, 0.2]], ROD)
    res = simulate(
        Uniform((1e-4, 0, 0)),
        cells,
        0.1,
        rtol=rtol,
        integrator=integrator,
        walls=_slit(0.8 * UM),
        wall_shape=shape,
        contact_integration=ci,
        save_every=0.1,
    )
    return float(res.final_position[0, 0]), int(res.stats["accepted"])


SCENES = {"past post: lateral y": _past_post, "into 0.8 um slit: centre x": _into_aperture}


def convergence(rtols=(1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8), ref=1e-11):
    """Every mode and tolerance against one reference per scene and integrator: the
    constrained rates at ``ref``."""
    rows = []
    for scene, run in SCENES.items():
        for integ in ("dopri5", "rodas4"):
            y_ref, _ = run(ref, "spheroid", "constrained", integ)
            for label, shape, ci in MODES:
                for r in rtols:
                    t0 = time.perf_counter()
                    y, steps = run(r, shape, ci, integ)
                    rows.append(
                        dict(
                            scene=scene,
                            integrator=integ,
                            mode=label,
                            rtol=r,
                            error_um=abs(y - y_ref) / UM,
                            value_um=y / UM,
                            reference_um=y_ref / UM,
                            steps=steps,
                            wall_s=time.perf_counter() - t0,
                        )
                    )
                    print(rows[-1])
    return rows


def markdown(data) -> str:
    out = [f"# What the walls see (commit {data['commit']})", ""]
    if "widths" in data:
        w = data["widths"]
        out += [
            f"Bead envelope (r_b = {w['bead_radius_um']:.3f} um) against the spheroid's "
            f"width {w['spheroid_width_um']:.3f} um:",
            "",
            "| spin (deg) | envelope's width along a fixed direction (um) |",
            "|---|---|",
        ]
        out += [
            f"| {s:g} | {v:.3f} |"
            for s, v in zip(w["spin_deg"], w["envelope_width_um"], strict=True)
        ]
        out.append("")
    if "slit" in data:
        out += ["| cell | slit / width | rule | passed |", "|---|---|---|---|"]
        out += [
            f"| {r['cell']} | {r['slit_over_width']:.2f} | {r['rule']} | "
            f"{r['passed']} of {r['cells']} |"
            for r in data["slit"]
        ]
        out.append("")
    if "convergence" in data:
        out += [
            "Convergence: |value - reference| (um), the reference the constrained rates at "
            "rtol 1e-11 (steps in brackets)",
            "",
            "| scene | integrator | mode | " + " | ".join(f"{r:g}" for r in data["rtols"]) + " |",
            "|---|---|---|" + "---|" * len(data["rtols"]),
        ]
        keys = []
        for r in data["convergence"]:
            k = (r["scene"], r["integrator"], r["mode"])
            if k not in keys:
                keys.append(k)
        for k in keys:
            cells = [
                f"{r['error_um']:.1e} ({r['steps']})"
                for r in data["convergence"]
                if (r["scene"], r["integrator"], r["mode"]) == k
            ]
            out.append(f"| {k[0]} | {k[1]} | {k[2]} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--only", default="widths,slit,convergence")
    ap.add_argument("--out", default="docs/charts")
    a = ap.parse_args(argv)
    parts = a.only.split(",")
    data = {"commit": git_hash()}
    if "widths" in parts:
        data["widths"] = widths()
    if "slit" in parts:
        data["slit"] = slit()
    if "convergence" in parts:
        data["rtols"] = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8]
        data["convergence"] = convergence(tuple(data["rtols"]))
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "shape_contact.json").write_text(json.dumps(data, indent=1))
    (out / "shape_contact.md").write_text(markdown(data))
    print(markdown(data))


if __name__ == "__main__":
    main()
