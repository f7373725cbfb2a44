"""The generated report: trapping, sorting, the tilt sweep and the critical diameter, side by
side with the paper's claims; every number is read from the JSON files of this run.

Inputs (``--data``): ``trapping.json`` (:mod:`paper_figures.trapping`) and
``sorting_designs.json``, ``sorting_tilt.json``, ``sorting_critical.json``
(:mod:`paper_figures.sorting`). Outputs: ``report.md`` and the charts ``tilt_sweep.png``,
``critical_diameter.png`` next to it.

Usage: ``python -m paper_figures.report [--data outputs/report]``
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from scipy import stats

BETAS = ("beta = 1", "beta = 2", "beta = 4")
DESIGN_NAMES = {
    "posts_circular": "A, circular posts",
    "posts_oval_tilted": "B, ovals tilted 45 deg",
    "posts_oval_rotated": "C, ovals rotated to 67.5 deg",
}


def _ci(d, fmt="{:.3g}"):
    m, lo, hi = d["mean"], d["lo"], d["hi"]
    if m is None or not math.isfinite(m):
        return "n/a"
    if lo is None or not math.isfinite(lo):
        return fmt.format(m)
    return f"{fmt.format(m)} [{fmt.format(lo)}, {fmt.format(hi)}]"


def _pct(x):
    return f"{100 * x:.2g} %"


def trapping_section(t):
    f, a, c = t["feed"], t["aperture"], t["capture"]
    det, br = c["deterministic"], c["brownian"]
    inn = t["inertia"]
    held = np.asarray(det["held_at_um"]) if det["held_at_um"] else np.zeros((0, 3))
    lines = [
        "## Trapping in the U-sieve (Fig. 3)",
        "",
        f"Field: {t['field'].get('dofs', '?')} DOFs ({t['field'].get('tets', '?')} tets); 95 % "
        "intervals (Wilson for fractions, Student t for means).",
        "",
        "| run | cells | trapped | fraction [95 % CI] | time to trap (s) | other outcomes |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in (
        (f"feed, flux-weighted, {f['t_end_s']:g} s", f),
        ("capture streamlines, deterministic, 12 s", det),
        ("capture streamlines, Brownian, 12 s (held: < 1 um net in 0.2 s)", br),
    ):
        other = ", ".join(f"{k} {v}" for k, v in r["status"].items() if k != "deposited")
        lines.append(
            f"| {name} | {r['n']} | {r['trapped']} | {_pct(r['fraction'])} "
            f"[{_pct(r['ci95'][0])}, {_pct(r['ci95'][1])}] | {_ci(r['time_to_trap_s'])} "
            f"| {other} |"
        )
    lines += [
        "",
        f"- The aperture carries {a['flux_fraction']:.2e} of the flow rate: the trapped fraction "
        f"of point tracers in a flux-weighted feed. At the case's concentration cells arrive at "
        f"{a['arrival_rate_per_s']:.3g} /s, so about {a['trapping_rate_point_tracers_per_s']:.2g} "
        "cells/s reach the aperture: one every "
        f"{1 / max(a['trapping_rate_point_tracers_per_s'], 1e-300):.0f} s.",
        f"- The feed's {f['n']} cells are too few to meet that share: "
        f"{f['trapped']} trapped is what it predicts.",
    ]
    if len(held):
        lines.append(
            f"- Held cells sit at x = {held[:, 0].mean():.2f} um (aperture at 0), "
            f"y = {held[:, 1].min():.2f}..{held[:, 1].max():.2f} um (the bar's upstream face at "
            f"y = 1.5 um), z = {held[:, 2].min():.1f}..{held[:, 2].max():.1f} um: a tip in the "
            "slit, the body upstream."
        )
    ly = t["case"].get("wall_thickness_um", 3.0) / 2
    stay = np.asarray(br.get("still_in_device_at_um") or np.zeros((0, 3)), float)
    if len(stay):
        dist = np.hypot(stay[:, 0], stay[:, 1] - ly)
        lines.append(
            f"- With Brownian motion {br['trapped']} of {br['n']} capture cells are held; "
            f"{len(stay)} are still in the chamber at 12 s, {np.median(dist):.2g} um (median) "
            "from the aperture's mouth: diffusion (D ~ 0.3 um^2/s) moves a cell across the "
            "capture tube, a few tenths of a um wide, long before the slow flow in the U "
            "(a few um/s) carries it to the slit."
        )
    od, ii = inn["overdamped"], inn["inertial"]
    diff = inn["max_position_difference_um"]
    diff_far = inn.get("max_approach_difference_um", diff)
    lines += [
        "",
        "### Inertia (the paper's 13-unknown model) against the overdamped default",
        "",
        f"Stokes number tau_p U / L = {inn['stokes_number']:.2g} (tau_p = "
        f"{inn['relaxation_time_s']:.2g} s, L = the sieve's wall thickness). Same "
        f"{od['n']} capture cells:",
        "",
        "| model | trapped | time to trap (s) | steps | wall time (s) |",
        "|---|---|---|---|---|",
        f"| overdamped (DOPRI5) | {od['trapped']}/{od['n']} | {_ci(od['time_to_trap_s'])} | "
        f"{od['steps']} | {od['wall_s']:.2f} |",
        f"| inertial (RODAS4) | {ii['trapped']}/{ii['n']} | {_ci(ii['time_to_trap_s'])} | "
        f"{ii['steps']} | {ii['wall_s']:.2f} |",
        "",
        f"Largest distance between the two models' positions at equal times: {diff_far:.2g} "
        f"um on the approach (more than 5 um above the aperture), {diff:.2g} um overall "
        "(contacts at the sieve amplify small differences).",
        "",
        "Median speed (um/s) approaching the aperture, by distance above its mouth (um):",
        "",
        "| model | "
        + " | ".join(
            f"{a:g}-{b:g}" for a, b in zip(od["bands_um"][:-1], od["bands_um"][1:], strict=True)
        )
        + " |",
        "|---|" + "---|" * (len(od["bands_um"]) - 1),
    ]
    speeds = {}
    for name, r in (("overdamped", od), ("inertial", ii)):
        sp = np.nanmedian(np.asarray(r["median_speed_um_s"], float), axis=0)
        speeds[name] = sp
        lines.append(f"| {name} | " + " | ".join(f"{v:.3g}" for v in sp) + " |")
    rel = float(np.nanmax(np.abs(speeds["inertial"] / speeds["overdamped"] - 1)))
    verdict = (
        f"Not supported. Both models slow down alike (speeds within {100 * rel:.2g} % in every "
        f"band, approach paths within {diff_far:.2g} um): the deceleration is the flow's "
        "(stagnation in front of the sieve), which the overdamped cell follows as closely; at "
        "St ~ 1e-4 inertia relaxes in 1e-7 s."
        if rel < 0.01 and diff_far < 0.1
        else f"Inertia changes the approach (speeds differ by up to {100 * rel:.2g} %, paths "
        f"by {diff_far:.2g} um)."
    )
    lines += ["", f"**Paper's claim (deceleration before the sieve is inertial):** {verdict}", ""]
    return lines


def sorting_section(d):
    lines = [
        "## Sorting in the post arrays (Fig. 4)",
        "",
        "Ensembles with Brownian translation and rotation (Euler-Maruyama), cells started "
        "parallel to the flow across one lateral period at the mid-plane (a period clear of "
        "the side wall). Displacement per row: the lateral position's change over whole shift "
        "periods (1/eps rows) from the second row on; bump fraction: that over the bump "
        "displacement eps x lambda (1 bumping, 0 zigzag). Means with 95 % t intervals.",
        "",
        "| design | cells | displacement per row (um) | bump fraction | lying / standing "
        "collisions per cell |",
        "|---|---|---|---|---|",
    ]
    for name, title in DESIGN_NAMES.items():
        if name not in d:
            continue
        for b in BETAS:
            r = d[name][b]
            ly, st = np.mean(r["lying_episodes"]), np.mean(r["standing_episodes"])
            lines.append(
                f"| {title}, {b} | {r['n']} | {_ci(r['disp_per_row_um'])} | "
                f"{_ci(r['bump_fraction'], '{:.2f}')} | {ly:.1f} / {st:.1f} |"
            )
    lines += ["", "### Side by side with the paper", ""]
    lines += claims(d)
    return lines


def _overlap(a, b):
    return not (a["hi"] < b["lo"] or b["hi"] < a["lo"])


def claims(d):
    out = []
    A = d.get("posts_circular")
    if A:
        bf = [A[b]["bump_fraction"] for b in BETAS]
        none = all(x["hi"] < 0.5 for x in bf if x["hi"] is not None)
        out.append(
            "- **A, circular posts: all shapes slide along the posts, no separation.** "
            + (
                "Agrees: no shape bumps (every bump fraction's upper bound < 0.5)."
                if none
                else "Disagrees: some shape bumps; see the table."
            )
        )
    B = d.get("posts_oval_tilted")
    if B:
        r = B["beta = 4"]
        disp = np.asarray(r["per_cell_disp_um"], float)
        st = np.asarray(r["standing_episodes"])
        ok = np.isfinite(disp)
        verdict = "Cannot be judged: no spread in standing collisions to correlate."
        if ok.sum() > 2 and st[ok].std() > 0:
            rho = float(np.corrcoef(st[ok], disp[ok])[0, 1])
            # a t test of the correlation at 95 %: |rho| > t / sqrt(n - 2 + t^2)
            n = int(ok.sum())
            t95 = float(stats.t.ppf(0.975, n - 2))
            crit = t95 / math.sqrt(n - 2 + t95**2)
            verdict = (
                f"Supported: the more standing collisions, the further a cell moves "
                f"(correlation {rho:.2f} > {crit:.2f}, significant at 95 % for n = {n})."
                if rho > crit
                else f"Not supported: a cell's displacement does not follow its number of "
                f"standing collisions (correlation {rho:.2f}, significant only above "
                f"{crit:.2f} for n = {n})."
            )
        out.append(
            "- **B, tilted ovals: lateral motion only after standing-mode collisions.** "
            f"beta = 4, mean bump fraction {_ci(r['bump_fraction'], '{:.2f}')}. {verdict}"
        )
    C = d.get("posts_oval_rotated")
    if C:
        f4, f2, f1 = (C[b]["disp_per_row_um"] for b in ("beta = 4", "beta = 2", "beta = 1"))
        further = f4["lo"] > max(f2["hi"], f1["hi"])
        out.append(
            "- **C, rotated ovals: beta = 4 displaced further than beta = 2 and 1.** "
            + (
                "Agrees: beta = 4's interval lies above both."
                if further
                else "Not confirmed: beta = 4's displacement per row "
                f"{_ci(f4)} um does not exceed beta = 2's {_ci(f2)} and beta = 1's {_ci(f1)} "
                "beyond their intervals. With a 4 um gap and eps = 0.1 the critical diameter "
                "(Inglis 1.6, Davis 1.9 um; simulated for spheres below) is above the cells' "
                "1 um width: a cell is displaced only while it is turned across the gap, and a "
                "beta = 4 rod, 4 um long, spends most of each gap aligned with the flow."
            )
        )
    return out + [""]


def tilt_section(t, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ang = t["angles_deg"]
    fig, ax = plt.subplots(figsize=(6, 4))
    rows = ["| tilt (deg) | " + " | ".join(BETAS) + " |", "|---|---|---|---|"]
    for b, c in zip(BETAS, ("C0", "C1", "C2"), strict=True):
        m = [t["runs"][f"{a:g}"][b]["disp_per_row_um"] for a in ang]
        y = np.array([x["mean"] for x in m], float)
        lo = np.array([x["lo"] for x in m], float)
        hi = np.array([x["hi"] for x in m], float)
        ax.errorbar(ang, y, yerr=[y - lo, hi - y], color=c, marker="o", capsize=3, label=b)
    for a in ang:
        rows.append(
            f"| {a:g} | "
            + " | ".join(_ci(t["runs"][f"{a:g}"][b]["disp_per_row_um"]) for b in BETAS)
            + " |"
        )
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("oval post tilt (deg, counter-clockwise from the flow)")
    ax.set_ylabel("lateral displacement per row (um)")
    ax.set_title("Tilt sweep: 2:1 ovals, gap 4 um, eps = 0.1")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "tilt_sweep.png", dpi=130)
    plt.close(fig)
    n = t["runs"][f"{ang[0]:g}"][BETAS[0]]["n"]
    return [
        "## Beyond the paper: the oval tilt sweep",
        "",
        f"Deterministic cells ({n} per shape and angle, evenly spaced over one lateral period), "
        "10 rows, coarser meshes (h 3.3 / 2.0 um). Displacement per row (um), mean [95 % CI]:",
        "",
        *rows,
        "",
        "![tilt sweep](tilt_sweep.png)",
        "",
    ]


def _wall_words(c) -> str:
    """What the walls saw in the data ``c`` (its ``wall_shape``; data without it predate the
    true-shape rule: the 32-bead envelope), with the envelope's reach computed."""
    from .lattice_report import envelope_reach

    if c.get("wall_shape", "beads") == "spheroid":
        return "their true spheroid (exact gaps)"
    r = envelope_reach()
    return (
        f"the 32-bead envelope, which reaches only {r:.3f} of a sphere's radius between beads "
        f"(a nominal Dc up to 1/{r:.3f} = {1 / r:.2f}x larger)"
    )


def critical_section(c, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    D = c["diameters_um"]
    fig, ax = plt.subplots(figsize=(6, 4))
    rows = [
        "| eps | rows | simulated Dc (um) | Davis (um) | Inglis (um) |",
        "|---|---|---|---|---|",
    ]
    for (eps, r), col in zip(c["eps"].items(), ("C0", "C3"), strict=False):
        ax.plot(D, r["bump_fraction"], "o-", color=col, label=f"eps = {eps}")
        ax.axvline(r["dc_davis_um"], color=col, ls="--", lw=0.8)
        ax.axvline(r["dc_inglis_um"], color=col, ls=":", lw=0.8)
        rows.append(
            f"| {eps} | {r['rows']} | {r['dc_sim_um']:.2f} | {r['dc_davis_um']:.2f} | "
            f"{r['dc_inglis_um']:.2f} |"
        )
    ax.axhline(0.5, color="k", lw=0.5)
    ax.set_xlabel("sphere diameter (um)")
    ax.set_ylabel("bump fraction (1 bump, 0 zigzag)")
    ax.set_title("Spheres in circular posts (gap 4 um): -- Davis, : Inglis")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "critical_diameter.png", dpi=130)
    plt.close(fig)
    return [
        "## Beyond the paper: critical diameter of spheres",
        "",
        "Spheres (deterministic, evenly spaced starts) in circular-post arrays with the "
        "Fig. 4A geometry; Dc where the mean bump fraction crosses 1/2. Davis: Dc = 1.4 G "
        "eps^0.48 (fit to experiments); Inglis: first flux lane of a parabolic gap profile.",
        "",
        *rows,
        "",
        "Our cells follow the fluid velocity at their centres and touch posts through "
        + _wall_words(c)
        + ", with no hydrodynamic interaction with the posts: Inglis's steric picture. "
        "Other reasons our Dc can differ from Inglis's: the 3D gap profile at mid-height is "
        "not the parabola of the model; a start high in a period needs a row or two to lock "
        "on (bump fractions between 0 and 1 near Dc). Ratios, simulated over Davis / over "
        "Inglis: "
        + ", ".join(
            f"eps {e}: {r['dc_sim_um'] / r['dc_davis_um']:.2f} / "
            f"{r['dc_sim_um'] / r['dc_inglis_um']:.2f}"
            for e, r in c["eps"].items()
        )
        + ".",
        "",
        "![critical diameter](critical_diameter.png)",
        "",
    ]


def figures_section(figs: Path):
    """The figures against the paper's descriptions: the numbers from the figure scripts'
    JSON, the visual reading written once by the developers (what is seen in the PNGs)."""
    lines = ["## The figures against the paper's descriptions", ""]
    f3 = figs / "fig3_sieve.json"
    if f3.exists():
        d = json.loads(f3.read_text())
        lines += [
            "Fig. 3 (`fig3_sieve.png`): "
            f"{d['cells']} cells, outcomes {d['status_counts']} for the feed, "
            f"{d['aimed_status']} for the cells on streamlines into the aperture; fluid speed "
            f"{d['max_fluid_speed_mm_s']:.3g} mm/s at most, {d['aperture_speed_mm_s']:.2g} mm/s "
            "at the aperture.",
            "",
            "- Matches: outlines are spaced widely in the inlet and outlet channels and densely "
            'in the chamber ("longer intervals ... at both the entrance and exit"); cells '
            "slow down sharply as they approach the sieve, and inside the U the flow is three "
            "orders of magnitude slower than at the inlet; cells entering the U turn until "
            "they lie nearly parallel to the sieve's bar (\"almost parallel to the stagnation "
            "plane\"); cells on the aperture's streamlines are held with a tip in the slit.",
            "- Differs: the paper's two trapping motions look like part of an ordinary feed; "
            "here no cell of the flux-weighted feed is trapped, because the single 0.8 um slit "
            "carries only the share of the flow given in the trapping section. The slowest "
            "region is inside the U, below the line between the arms' tips where the paper "
            "places the stagnation point.",
            "",
        ]
    groups = {}
    for name in DESIGN_NAMES:
        p = figs / f"fig4_{name}.json"
        if p.exists():
            groups[name] = json.loads(p.read_text())["groups"]
    if groups:
        lines.append("Fig. 4 (`fig4_posts.png`), bump fraction of the motion streams drawn:")
        lines.append("")
        for name, g in groups.items():
            txt = ", ".join(
                f"{b}: {np.nanmean(np.asarray(g[b]['bump_fraction'], float)):.2f}"
                for b in BETAS
                if b in g
            )
            lines.append(f"- {DESIGN_NAMES[name]}: {txt}")
        mean = {
            (n, b): float(np.nanmean(np.asarray(g[b]["bump_fraction"], float)))
            for n, g in groups.items()
            for b in BETAS
            if b in g
        }
        bumped = sorted(f"{DESIGN_NAMES[n]} {b}" for (n, b), v in mean.items() if v > 0.5)
        c4 = mean.get(("posts_oval_rotated", "beta = 4"), float("nan"))
        c_others = [mean.get(("posts_oval_rotated", b), float("nan")) for b in BETAS[:2]]
        lines += [
            "",
            "- Seen in every panel: the cells stay in the mid-plane (flat side views) and turn "
            "at every post (the angle to the flow swings between 0 and 90 degrees).",
            "- Streams displaced more than half the bump displacement: "
            + (", ".join(bumped) if bumped else "none")
            + ". The paper: none in A, some after standing collisions in B, beta = 4 most "
            "in C.",
            "- C: beta = 4 "
            + (
                "is displaced further than beta = 1 and 2, as in the paper."
                if c4 > max(c_others)
                else "is not displaced further than beta = 1 and 2: the paper's result is not "
                "reproduced at this gap and row shift (see the sorting section and the "
                "critical diameter)."
            ),
            "",
        ]
    return lines


def _lattice_parts(sources, data):
    from . import lattice_report as lr

    parts = []
    if "lattice_sorting" in sources:
        parts += lr.critical_section(sources["lattice_sorting"], data)
        if "lattice_sorting_beads" in sources:
            parts += lr.rules_section(sources["lattice_sorting"], sources["lattice_sorting_beads"])
    if "lattice_designs" in sources:
        parts += lr.designs_section(sources["lattice_designs"], data)
    if "lattice_tilt" in sources:
        parts += lr.tilt_section(sources["lattice_tilt"], data)
    return parts


def build(data: Path, figs: Path | None = None) -> Path:
    parts = ["# Report: the paper's cases, reproduced and extended", ""]
    sources = {}
    names = ("trapping", "sorting_designs", "sorting_tilt", "sorting_critical")
    names += ("lattice_sorting", "lattice_sorting_beads", "lattice_designs", "lattice_tilt")
    for name in names:
        p = data / f"{name}.json"
        if p.exists():
            sources[name] = json.loads(p.read_text())
    if not sources:
        raise FileNotFoundError(f"no report data in {data}: run paper_figures.trapping/sorting")
    pre = {s.get("preset") or "default" for s in sources.values()}
    wall = {k: v.get("wall_s", float("nan")) for k, v in sources.items()}
    parts += [
        f"Preset: {', '.join(sorted(pre))}. Compute time per part (s): "
        + ", ".join(f"{k} {v:.0f}" for k, v in wall.items()),
        "",
    ]
    if "trapping" in sources:
        parts += trapping_section(sources["trapping"])
    if "sorting_designs" in sources:
        parts += sorting_section(sources["sorting_designs"])
    if "sorting_tilt" in sources:
        parts += tilt_section(sources["sorting_tilt"], data)
    if "sorting_critical" in sources:
        parts += critical_section(sources["sorting_critical"], data)
    parts += _lattice_parts(sources, data)
    if figs is not None and figs.exists():
        parts += figures_section(figs)
    out = data / "report.md"
    out.write_text("\n".join(parts))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--data", default="outputs/report")
    ap.add_argument("--figures", default="outputs/figures", help="the figure scripts' output")
    a = ap.parse_args(argv)
    print(f"wrote {build(Path(a.data), Path(a.figures))}")


if __name__ == "__main__":
    main()
