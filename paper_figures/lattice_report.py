"""The report's lattice sections, written from the data of :mod:`paper_figures.lattice_sorting`.

Every number below is read from ``lattice_sorting.json`` (and ``lattice_sorting_beads.json``),
``lattice_designs.json`` or ``lattice_tilt.json``, or computed here (the bead envelope's
reach); every verdict follows a rule stated next to it:

* a simulated critical diameter is **within** the target when ``|Dc / Davis - 1| <= 0.15``;
* spheres **left mid-height** when, at the end of a shift period, the mean distance of a
  diameter's spheres from the mid-plane exceeds ``DRIFT_UM``;
* a design's mean displacement per row is **distinguishable from zero** when its 95 %
  interval excludes 0.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

TARGET = 0.15
DRIFT_UM = 1.0
BETAS = ("beta = 1", "beta = 2", "beta = 4")
TITLES = {
    "lattice_circular": "A (circles)",
    "lattice_oval_tilted": "B (ovals at 45 deg)",
    "lattice_oval_rotated": "C (ovals at 67.5 deg)",
}


def _fmt(x, f="{:.2f}"):
    return "n/a" if x is None or not math.isfinite(x) else f.format(x)


def _ci(d, f="{:.3f}"):
    return f"{_fmt(d['mean'], f)} [{_fmt(d['lo'], f)}, {_fmt(d['hi'], f)}]"


def _span(values) -> str:
    lo, hi = min(values), max(values)
    return f"{lo}" if lo == hi else f"{lo}-{hi}"


def _within(dc, davis):
    return math.isfinite(dc) and abs(dc / davis - 1) <= TARGET


def drift(point) -> tuple[int, float]:
    """``(first period, distance um)``: the first shift period at whose end some diameter's
    spheres are on average more than ``DRIFT_UM`` from mid-height, and that distance; ``(0,
    nan)`` if none."""
    mid = point["height_um"] / 2
    periods = point["periods"]
    for p in range(periods):
        worst = 0.0
        for r in point["runs"]:
            z = np.asarray(r["z_end_um"], float)[:, p]
            z = z[np.isfinite(z)]
            if len(z):
                worst = max(worst, float(np.mean(np.abs(z - mid))))
        if worst > DRIFT_UM:
            return p + 1, worst
    return 0, math.nan


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, out: Path, name: str) -> str:
    """Lay out, write ``out/name`` and close ``fig``; its name for the markdown."""
    fig.tight_layout()
    fig.savefig(out / name, dpi=120)
    _plt().close(fig)
    return name


def critical_figure(data, out: Path) -> str:
    plt = _plt()
    pts = data["grid"]
    fig, axes = plt.subplots(1, len(pts), figsize=(2.6 * len(pts), 3.2), sharey=True)
    for ax, p in zip(np.atleast_1d(axes), pts, strict=True):
        d = [r["diameter_um"] for r in p["runs"]]
        ax.plot(d, p["locked"]["bump_fraction"], "o-", label="periods 2-3")
        ax.plot(d, p["final"]["bump_fraction"], "s--", label="last period")
        ax.axvline(p["dc_davis_um"], color="k", ls="--", lw=0.8)
        ax.axvline(p["dc_inglis_um"], color="k", ls=":", lw=0.8)
        ax.axhline(0.5, color="0.5", lw=0.5)
        ax.set_title(f"G {p['gap_um']:g}, eps {p['eps']:g}, H {p['height_um']:g}", fontsize=8)
        ax.set_xlabel("sphere diameter (um)")
    np.atleast_1d(axes)[0].set_ylabel("bump fraction")
    np.atleast_1d(axes)[0].legend(fontsize=7)
    return _save(fig, out, "lattice_critical_diameter.png")


def critical_section(data, out: Path) -> list[str]:
    fig = critical_figure(data, out)
    s = data["settings"]
    rows = [
        "| G (um) | eps | H (um) | Dc periods 2-3 (um) | Dc last period (um) | Davis (um) | "
        f"Inglis (um) | within {TARGET:.0%} of Davis (periods 2-3) | spheres left mid-height |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    n_within = 0
    for p in data["grid"]:
        dc, dcf = p["locked"]["dc_sim_um"], p["final"]["dc_sim_um"]
        ok = _within(dc, p["dc_davis_um"])
        n_within += ok
        first, dist = drift(p)
        left = f"from period {first} ({dist:.1f} um)" if first else "no"
        rows.append(
            f"| {p['gap_um']:g} | {p['eps']:g} | {p['height_um']:g} | {_fmt(dc)} | {_fmt(dcf)} "
            f"| {p['dc_davis_um']:.2f} | {p['dc_inglis_um']:.2f} | {'yes' if ok else 'no'} "
            f"| {left} |"
        )
    n = len(data["grid"])
    sens = sensitivity_lines(data)
    cells = sorted({c for p in data["grid"] for c in p["locked"]["n"]})
    return [
        "## Lattices: critical diameter of spheres",
        "",
        f"Each grid point is one periodic unit cell (8 um circular posts), solved with the "
        f"mean flow along the array and tracked as the infinite lattice. "
        f"{s['n_diameters']} or more diameters around Davis's value, {_span(cells)} spheres "
        "per diameter started over one lateral period at mid-height, "
        f"deterministic (no Brownian motion, gravity or F_PG), walls on, {s['periods']} shift "
        f"periods of 1/eps rows; the first period is the lock-in and is not counted. Mesh: "
        f"{s['elements']:g} post elements across the gap. Dc: where the mean bump fraction "
        "crosses 1/2. Rule: within the target when |Dc / Davis - 1| <= "
        f"{TARGET:.2f}; spheres left mid-height when a diameter's mean distance from it "
        f"exceeds {DRIFT_UM:g} um at a period's end.",
        "",
        *rows,
        "",
        f"{n_within} of {n} grid points are within the target (periods 2-3).",
        "",
        *sens,
        f"![lattice critical diameter]({fig})",
        "",
    ]


def envelope_reach(beta=1.0) -> float:
    """Least support function of the 32-bead envelope over all directions, in units of the
    cell's semi-axis a (a sphere of ``beta = 1``): how small the walls' sphere is."""
    from tracker import CellShape
    from tracker.beads import BeadModel

    bm = BeadModel(CellShape(a=1.0, beta=beta))
    body = bm.body_positions()
    rng = np.random.default_rng(0)
    n = rng.normal(size=(20000, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    return float((body @ n.T).max(axis=0).min() + bm.bead_radius)


def rules_section(data, beads) -> list[str]:
    """The critical diameter with the walls seeing the true spheroid (``data``) beside the
    32-bead envelope (``beads``), per grid point; the change is explained by the envelope's
    reach, computed here."""
    key = ("gap_um", "eps", "height_um")
    by = {tuple(p[k] for k in key): p for p in beads["grid"]}
    rows = [
        "| G (um) | eps | H (um) | Dc spheroid (um) | Dc beads (um) | spheroid / beads "
        "| spheroid / Davis | beads / Davis |",
        "|---|---|---|---|---|---|---|---|",
    ]
    ratios, within = [], [0, 0]
    for p in data["grid"]:
        b = by.get(tuple(p[k] for k in key))
        if b is None:
            continue
        ds, db, dv = p["locked"]["dc_sim_um"], b["locked"]["dc_sim_um"], p["dc_davis_um"]
        r = ds / db if math.isfinite(ds) and math.isfinite(db) else math.nan
        ratios.append(r)
        within[0] += _within(ds, dv)
        within[1] += _within(db, dv)
        rows.append(
            f"| {p['gap_um']:g} | {p['eps']:g} | {p['height_um']:g} | {_fmt(ds)} | {_fmt(db)} "
            f"| {_fmt(r, '{:.3f}')} | {_fmt(ds / dv, '{:.3f}')} | {_fmt(db / dv, '{:.3f}')} |"
        )
    reach = envelope_reach()
    fin = [r for r in ratios if math.isfinite(r)]
    mean = float(np.mean(fin)) if fin else math.nan
    direction = "smaller" if mean < 1 else "larger"
    # the rule: the envelope's reach predicts spheroid / beads ~ reach (< 1); the text says
    # whether the data agree with that direction
    why = (
        f"Why: the envelope of a sphere's 32 beads reaches only {reach:.3f} of its radius in "
        "the directions between beads, so to the walls a bead sphere of diameter D is a "
        f"sphere of diameter down to {reach:.3f} D and a larger one is needed to bump; the "
        "true sphere bumps at its own size."
        if mean < 1
        else f"The envelope's reach ({reach:.3f} of the radius) predicts a smaller Dc with the "
        "spheroid; the data do not show it, so something else dominates."
    )
    return [
        "### What the walls see: the spheroid against the 32-bead envelope",
        "",
        f"Data: `lattice_sorting.json` (commit {data.get('commit', '?')}, the walls see the "
        f"spheroid) and `lattice_sorting_beads.json` (commit {beads.get('commit', '?')}, the "
        "bead envelope), same lattices, spheres and starts (periods 2-3).",
        "",
        *rows,
        "",
        f"Within {TARGET:.0%} of Davis: {within[0]} of {len(ratios)} points with the spheroid, "
        f"{within[1]} with the beads. The spheroid's Dc is on average {mean:.3f} x the beads' "
        f"({direction}). {why}",
        "",
    ]


def sensitivity_lines(data) -> list[str]:
    """Dc at the sensitivity point with one thing changed, beside the grid's own value."""
    sens = data.get("sensitivity")
    if not sens:
        return []
    any_p = next(iter(sens.values()))
    key = (any_p["gap_um"], any_p["eps"], any_p["height_um"])
    base = next((p for p in data["grid"] if (p["gap_um"], p["eps"], p["height_um"]) == key), None)
    if base is None:
        return []
    ref = base["locked"]["dc_sim_um"]
    lines = [
        f"Sensitivity at G {key[0]:g} um, eps {key[1]:g}, H {key[2]:g} um (Dc from periods 2-3; "
        f"the grid's value {_fmt(ref)} um):",
        "",
        "| change | Dc (um) | change of Dc |",
        "|---|---|---|",
    ]
    for name, p in sens.items():
        dc = p["locked"]["dc_sim_um"]
        rel = dc / ref - 1 if math.isfinite(dc) and math.isfinite(ref) else math.nan
        what = name
        if name == "brownian":
            what = f"Brownian motion at {p['tracking']['speed_m_s'] * 1e3:.2f} mm/s"
        elif name == "finer mesh":
            what = f"finer mesh ({p['field']['h_post_um']:.2f} um at the post)"
        lines.append(f"| {what} | {_fmt(dc)} | {_fmt(100 * rel, '{:+.1f}')} % |")
    return lines + [""]


def designs_figure(d, out: Path) -> str:
    """Per design and shape, the histogram of the cells' bump fractions."""
    plt = _plt()
    names = [n for n in TITLES if n in d]
    fig, axes = plt.subplots(1, len(names), figsize=(3.2 * len(names), 3.0), sharey=True)
    for ax, name in zip(np.atleast_1d(axes), names, strict=True):
        for b in BETAS:
            r = d[name][b]
            e = np.asarray(r["hist_edges"])
            ax.step(e[:-1], r["hist"], where="post", label=b)
        ax.set_title(TITLES[name], fontsize=9)
        ax.set_xlabel("bump fraction (1 bump, 0 zigzag)")
    np.atleast_1d(axes)[0].set_ylabel("cells")
    np.atleast_1d(axes)[0].legend(fontsize=7)
    return _save(fig, out, "lattice_designs.png")


def tilt_figure(t, out: Path) -> str:
    """Displacement per row against the oval's tilt, with the 95 % intervals."""
    plt = _plt()
    ang = t["angles_deg"]
    fig, ax = plt.subplots(figsize=(5, 3.4))
    for b in BETAS:
        m = [t["runs"][f"{a:g}"][b]["disp_per_row_um"] for a in ang]
        y = np.array([x["mean"] for x in m], float)
        lo = np.array([x["lo"] for x in m], float)
        hi = np.array([x["hi"] for x in m], float)
        ax.errorbar(ang, y, yerr=[y - lo, hi - y], marker="o", capsize=3, label=b)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("oval tilt (deg)")
    ax.set_ylabel("displacement per row (um)")
    ax.legend(fontsize=7)
    return _save(fig, out, "lattice_tilt.png")


def designs_section(d, out: Path | None = None) -> list[str]:
    rows = [
        "| design | shape | cells | displacement per row (um) | bumping / zigzag / mixed "
        "| distinguishable from 0 |",
        "|---|---|---|---|---|---|",
    ]
    for name, title in TITLES.items():
        if name not in d:
            continue
        for b in BETAS:
            r = d[name][b]
            m = r["modes"]
            x = r["disp_per_row_um"]
            nz = math.isfinite(x["lo"]) and (x["lo"] > 0 or x["hi"] < 0)
            rows.append(
                f"| {title} | {b} | {r['n']} | {_ci(x)} | {m['bumping']} / {m['zigzag']} / "
                f"{m['mixed']} | {'yes' if nz else 'no'} |"
            )
    first = {d[n][b]["first_row"] for n in TITLES if n in d for b in BETAS}
    return [
        "## Lattices: the Fig. 4 designs over 100 rows",
        "",
        f"The three designs as infinite lattices, {d['count']} cells per shape with Brownian "
        "translation and rotation (Euler-Maruyama), walls on. Displacement per row over whole "
        f"shift periods from row {min(first)} on (the first period is the lock-in), mean with "
        "its 95 % t interval; modes from the per-cell bump fraction f: bumping f > 0.8, zigzag "
        "|f| < 0.2, mixed otherwise.",
        "",
        *rows,
        "",
        *([f"![lattice designs]({designs_figure(d, out)})", ""] if out is not None else []),
    ]


def tilt_section(t, out: Path | None = None) -> list[str]:
    ang = t["angles_deg"]
    rows = ["| tilt (deg) | " + " | ".join(BETAS) + " |", "|---|---|---|---|"]
    for a in ang:
        r = t["runs"][f"{a:g}"]
        rows.append(f"| {a:g} | " + " | ".join(_ci(r[b]["disp_per_row_um"]) for b in BETAS) + " |")
    return [
        "## Lattices: the oval tilt sweep",
        "",
        f"Design B's 2:1 oval at each tilt, each its own periodic cell; {t['count']} "
        "deterministic cells per shape over one lateral period, 100 rows. Displacement per row "
        "(um) after the lock-in period, mean [95 % t interval]:",
        "",
        *rows,
        "",
        *([f"![lattice tilt]({tilt_figure(t, out)})", ""] if out is not None else []),
    ]


def _rule_of(d) -> str:
    """The wall rule a data file was computed with: its settings' ``wall_shape``; files
    without one predate the true-shape rule (the walls saw the 32-bead envelope)."""
    shape = (d.get("settings") or {}).get("wall_shape")
    if shape == "spheroid":
        return "the true spheroid"
    if shape == "beads":
        return "the 32-bead envelope"
    return "the 32-bead envelope (the data predate the true-shape rule)"


def build(data: Path, out: Path) -> Path:
    """The lattice sections alone, from the JSON files in ``data``, into ``out`` (markdown;
    its figure beside it)."""
    import json

    parts = ["# DLD lattices: the report's sections, generated from the stored data", ""]
    loaders = (
        ("lattice_sorting", lambda d: critical_section(d, out.parent)),
        ("lattice_designs", lambda d: designs_section(d, out.parent)),
        ("lattice_tilt", lambda d: tilt_section(d, out.parent)),
    )
    for name, section in loaders:
        p = data / f"{name}.json"
        if p.exists():
            d = json.loads(p.read_text())
            parts += [
                f"Data: `{p.name}` (commit {d.get('commit', 'not recorded')}; walls: "
                f"{_rule_of(d)}).",
                "",
            ]
            parts += section(d)
            beads = data / "lattice_sorting_beads.json"
            if name == "lattice_sorting" and beads.exists():
                parts += rules_section(d, json.loads(beads.read_text()))
    out.write_text("\n".join(parts))
    return out


def main(argv=None):
    import argparse

    ap = argparse.ArgumentParser(description=build.__doc__)
    ap.add_argument("--data", default="docs/charts")
    ap.add_argument("--out", default="docs/charts/lattice_report.md")
    a = ap.parse_args(argv)
    print(f"wrote {build(Path(a.data), Path(a.out))}")


if __name__ == "__main__":
    main()
