"""The sections beyond the paper: the oval tilt sweep from ``sorting_tilt.json`` and the
critical diameter of spheres from ``sorting_critical.json``, each with its chart
(``tilt_sweep.png``, ``critical_diameter.png``) written next to the report, and the words for
what the walls saw in the critical-diameter data (true spheroid or 32-bead envelope)."""

from __future__ import annotations

import numpy as np

from .common import BETAS, _ci


def _tilt_geometry(layout: dict, template: str) -> str:
    """``template`` filled from the recorded layout (``{axes}``: the oval's axis ratio,
    ``{gap}``, ``{eps}``); empty when the layout was not recorded."""
    if "post_axes_um" not in layout:
        return ""
    ax = layout["post_axes_um"]
    gap = f", gap {layout['gap_um']:g} um" if "gap_um" in layout else ""
    eps = f", eps = {layout['row_shift']:g}" if "row_shift" in layout else ""
    return template.format(axes=f"{max(ax) / min(ax):.2g}:1", gap=gap, eps=eps)


def tilt_section(t, out):
    """The tilt sweep's lines from ``sorting_tilt.json`` ``t`` (its recorded ``layout`` and
    ``mesh`` describe the array), with its chart written into the folder ``out``."""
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
    ax.set_title("Tilt sweep" + _tilt_geometry(t.get("layout", {}), ": {axes} ovals{gap}{eps}"))
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "tilt_sweep.png", dpi=130)
    plt.close(fig)
    n = t["runs"][f"{ang[0]:g}"][BETAS[0]]["n"]
    lay, mesh = t.get("layout", {}), t.get("mesh", {})
    rows_txt = f"{lay['n_rows']} rows" if "n_rows" in lay else "rows as recorded"
    h = (
        f", mesh h {mesh['h_max_um']:g} / {mesh['h_obstacle_um']:g} um"
        if "h_max_um" in mesh and "h_obstacle_um" in mesh
        else ""
    )
    return [
        "## Beyond the paper: the oval tilt sweep",
        "",
        f"Deterministic cells ({n} per shape and angle, evenly spaced over one lateral period), "
        f"{rows_txt}{h}{_tilt_geometry(lay, ', {axes} ovals{gap}{eps}')}. Displacement per "
        "row (um), mean [95 % CI]:",
        "",
        *rows,
        "",
        "![tilt sweep](tilt_sweep.png)",
        "",
    ]


def _wall_words(c) -> str:
    """What the walls saw in the data ``c`` (its ``wall_shape``; data without it predate the
    true-shape rule: the 32-bead envelope), with the envelope's reach computed."""
    from ..lattice_report import envelope_reach

    if c.get("wall_shape", "beads") == "spheroid":
        return "their true spheroid (exact gaps)"
    r = envelope_reach()
    return (
        f"the 32-bead envelope, which reaches only {r:.3f} of a sphere's radius between beads "
        f"(a nominal Dc up to 1/{r:.3f} = {1 / r:.2f}x larger)"
    )


def critical_section(c, out):
    """The critical-diameter lines from ``sorting_critical.json`` ``c`` (Davis's and
    Inglis's values as recorded from each array's gap and row shift), with its chart written
    into the folder ``out``."""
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
    gaps = sorted({r["gap_um"] for r in c["eps"].values() if "gap_um" in r})
    gap = f" (gap {', '.join(f'{g:g}' for g in gaps)} um)" if gaps else ""
    ax.set_title(f"Spheres in circular posts{gap}: -- Davis, : Inglis")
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
