"""The generated report: trapping, sorting, the tilt sweep and the critical diameter, side by
side with the paper's claims; every number is read from the JSON files of this run or computed
here from them.

Inputs (``--data``): ``trapping.json`` (:mod:`paper_figures.trapping`) and
``sorting_designs.json``, ``sorting_tilt.json``, ``sorting_critical.json``
(:mod:`paper_figures.sorting`); with ``--figures``, the figure scripts' ``fig3_sieve.json``
/ ``.npz`` and ``fig4_<case>.json`` / ``.npz``. Outputs: ``report.md`` and the charts
``tilt_sweep.png``, ``critical_diameter.png`` next to it.

Derived numbers: the diffusivity and relaxation time from the recorded cell and fluid
(:class:`tracker.CellShape`, :class:`tracker.Fluid`), the aperture from the recorded layout
(:func:`cases.sieve.aperture`), Davis's and Inglis's critical diameters from a layout's gap
and row shift (:func:`cases.analysis.davis_dc`, :func:`cases.analysis.inglis_dc`). Every
verdict follows a rule stated next to it in the text:

* the feed's trapped count is **what the aperture's share predicts** when it lies in the
  central 95 % range of a binomial of the feed's cells at that share;
* diffusion **can move a capture cell off its streamline** when its rms displacement
  ``sqrt(2 D t)`` over the time ``t`` the flow takes across the last band above the mouth
  exceeds the slit's half-width;
* a held cell has **a tip in the slit** when its centre is within half the aperture width
  of the slit's axis and less than its half-length ``b`` upstream of the bar's face;
* the paper's inertial deceleration is **not supported** when the two models' median speeds
  agree within ``REL_TOL`` in every band and their approach paths within ``PATH_TOL_UM``;
* Fig. 3: outlines are **spaced more widely away from the sieve** when the cells' median
  step between outlines outside the zoom exceeds that inside; cells **lie nearly parallel
  to the bar** when the median angle of their axes to it at their closest approach to the
  aperture is below ``PARALLEL_DEG``; the feed **traps cells** when any is deposited; the
  cells on the aperture's streamlines are **held as in the paper** when every one is, with
  **a tip in the slit** when its lower tip is below the bar's face within half the
  aperture width of the slit's axis;
* Fig. 4: the cells **stay in the mid-plane** when no centre leaves it by more than the
  cell's semi-minor axis ``a``; a stream is **displaced** when its mean bump fraction
  exceeds ``BUMP_HALF``; C's beta = 4 is **displaced further** when its mean bump fraction
  exceeds both others';
* sorting: the verdicts of :func:`claims` (95 % intervals; a correlation's t test).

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
    "posts_oval_tilted": "B, ovals tilted",
    "posts_oval_rotated": "C, ovals rotated",
}
REL_TOL = 0.01  # inertia: the models' speeds agree within this fraction in every band
PATH_TOL_UM = 0.1  # inertia: and their approach paths within this distance (um)
PARALLEL_DEG = 20.0  # Fig. 3: "nearly parallel" to the bar below this angle
BUMP_HALF = 0.5  # Fig. 4: a stream displaced more than half the bump displacement


def design_title(name: str, angle_deg: float | None = None) -> str:
    """The design's name in the text, with its ovals' recorded angle (deg) when given."""
    title = DESIGN_NAMES[name]
    if angle_deg is None or name == "posts_circular":
        return title
    return f"{title} to {angle_deg:g} deg"


def _need(d, keys, where):
    """Raise a ValueError naming ``where`` and the keys of ``keys`` that ``d`` lacks."""
    if not isinstance(d, dict):
        raise ValueError(f"{where}: expected a JSON object, got {type(d).__name__}")
    missing = [k for k in keys if k not in d]
    if missing:
        raise ValueError(f"{where}: missing {missing} (rerun the script that writes it)")


def _fin(x) -> bool:
    return x is not None and math.isfinite(x)


def _ci(d, fmt="{:.3g}"):
    m, lo, hi = d["mean"], d["lo"], d["hi"]
    if not _fin(m):
        return "n/a"
    if not _fin(lo):
        return fmt.format(m)
    return f"{fmt.format(m)} [{fmt.format(lo)}, {fmt.format(hi)}]"


def _pct(x):
    return f"{100 * x:.2g} %"


def sieve_aperture(case_layout: dict) -> dict:
    """The aperture of the recorded sieve layout (the case's ``[layout]`` table) in um:
    ``x``, ``y_mouth`` (the bar's upstream face), ``width``, ``thickness``; built with the
    project's own layout builder and :func:`cases.sieve.aperture`."""
    from cases.build import make_layout
    from cases.sieve import aperture

    if case_layout.get("builder") != "sieve_trap":
        raise ValueError(f"trapping.json 'case': a sieve_trap layout, got {case_layout!r}")
    lay = make_layout({"layout": case_layout, "case": {"name": "sieve_trap"}})
    return {k: v / 1e-6 for k, v in aperture(lay).items()}


def cell_scales(cell: dict, fluid: dict) -> dict:
    """From the recorded cell and fluid: the orientation-averaged translational diffusivity
    ``D_um2_s`` (mean of :meth:`tracker.CellShape.diffusivities`), the half-length ``b_um``
    and the longest relaxation time ``tau_s``."""
    from tracker import CellShape, Fluid

    shape = CellShape(a=cell["a_um"] * 1e-6, beta=cell["beta"], density=cell["density_kg_m3"])
    f = Fluid(
        viscosity=fluid["viscosity_pa_s"],
        density=fluid["density_kg_m3"],
        temperature=fluid["temperature_k"],
    )
    return {
        "D_um2_s": float(np.mean(shape.diffusivities(f))) / 1e-12,
        "b_um": shape.b / 1e-6,
        "tau_s": float(shape.translational_relaxation_times(f).max()),
    }


def feed_expectation(n: int, share: float) -> tuple[float, int, int]:
    """``(mean, lo, hi)``: the trapped count of a feed of ``n`` cells that each enter the
    aperture with probability ``share``, and the central 95 % range of that binomial."""
    if n < 1 or not 0 <= share <= 1:
        raise ValueError(f"feed of {n} cells at share {share}: need n >= 1, 0 <= share <= 1")
    lo, hi = stats.binom.ppf([0.025, 0.975], n, share)
    return n * share, int(lo), int(hi)


def _trapping_table(t):
    f, c = t["feed"], t["capture"]
    det, br = c["deterministic"], c["brownian"]
    held = br.get("held_rule")
    lines = [
        "| run | cells | trapped | fraction [95 % CI] | time to trap (s) | other outcomes |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in (
        (f"feed, flux-weighted, {f['t_end_s']:g} s", f),
        (f"capture streamlines, deterministic, {det['t_end_s']:g} s", det),
        (f"capture streamlines, Brownian, {br['t_end_s']:g} s"
         + (f" (held: {held})" if held else ""), br),
    ):  # fmt: skip
        other = ", ".join(f"{k} {v}" for k, v in r["status"].items() if k != "deposited")
        lines.append(
            f"| {name} | {r['n']} | {r['trapped']} | {_pct(r['fraction'])} "
            f"[{_pct(r['ci95'][0])}, {_pct(r['ci95'][1])}] | {_ci(r['time_to_trap_s'])} "
            f"| {other} |"
        )
    return lines


def _feed_lines(t):
    f, a = t["feed"], t["aperture"]
    share, rate = a["flux_fraction"], a["trapping_rate_point_tracers_per_s"]
    mean, lo, hi = feed_expectation(f["n"], share)
    k = f["trapped"]
    if k < lo:
        verdict = "below that range: fewer than the aperture's share predicts"
    elif k > hi:
        verdict = "above that range: more than the aperture's share predicts"
    else:
        verdict = "within that range: what the aperture's share predicts"
    every = f"one every {1 / rate:.3g} s" if rate > 0 else "none"
    return [
        f"- The aperture carries {share:.2e} of the flow rate: the trapped fraction of point "
        f"tracers in a flux-weighted feed. At the case's concentration cells arrive at "
        f"{a['arrival_rate_per_s']:.3g} /s, so about {rate:.2g} cells/s reach the aperture: "
        f"{every}.",
        f"- At that share the feed's {f['n']} cells would trap {mean:.2g} on average (central "
        f"95 % range of the binomial: {lo} to {hi}; rule: the count is what the share predicts "
        f"when it lies in that range). {k} trapped: {verdict}.",
    ]


def _held_lines(t, ap, sc):
    det = t["capture"]["deterministic"]
    held = np.asarray(det["held_at_um"], float).reshape(-1, 3)
    if not len(held):
        return []
    up = held[:, 1] - ap["y_mouth"]
    text = (
        f"- Held cells sit at x = {held[:, 0].mean():.2f} um (the slit's axis at x = "
        f"{ap['x']:.2f} um), y = {held[:, 1].min():.2f}..{held[:, 1].max():.2f} um (the bar's "
        f"upstream face at y = {ap['y_mouth']:.2f} um: {up.min():.2f}..{up.max():.2f} um "
        f"upstream of it), z = {held[:, 2].min():.1f}..{held[:, 2].max():.1f} um."
    )
    if sc is not None:
        tip = (np.abs(held[:, 0] - ap["x"]) < ap["width"] / 2) & (up >= 0) & (up < sc["b_um"])
        text += (
            f" {int(tip.sum())} of {len(held)} have a tip in the slit (rule: the centre within "
            f"{ap['width'] / 2:.2f} um of the slit's axis and less than the half-length "
            f"b = {sc['b_um']:.2g} um upstream of the face)."
        )
    return [text]


def _brownian_lines(t, ap, sc):
    br = t["capture"]["brownian"]
    stay = np.asarray(br.get("still_in_device_at_um") or [], float).reshape(-1, 3)
    if not len(stay):
        return []
    dist = np.hypot(stay[:, 0] - ap["x"], stay[:, 1] - ap["y_mouth"])
    text = (
        f"- With Brownian motion {br['trapped']} of {br['n']} capture cells are held; "
        f"{len(stay)} are still in the chamber at {br['t_end_s']:g} s, {np.median(dist):.2g} um "
        "(median) from the aperture's mouth."
    )
    od = t["inertia"]["overdamped"]
    bands = od["bands_um"]
    v = float(np.nanmedian(np.asarray(od["median_speed_um_s"], float)[:, -1]))
    if sc is None or not _fin(v) or v <= 0:
        return [text + " (No cell record or approach speed in the data: diffusion not judged.)"]
    span = bands[-2] - bands[-1]
    t_cross = span / v
    rms = math.sqrt(2 * sc["D_um2_s"] * t_cross)
    off = rms > ap["width"] / 2
    text += (
        f" The flow carries a cell across the last band ({bands[-2]:g}-{bands[-1]:g} um above "
        f"the mouth, median speed {v:.3g} um/s) in {t_cross:.2g} s, over which diffusion (D = "
        f"{sc['D_um2_s']:.2g} um^2/s, orientation-averaged, from the cell's shape and the fluid) "
        f"moves it sqrt(2 D t) = {rms:.2g} um rms, "
        + (
            "more than the slit's half-width "
            f"({ap['width'] / 2:.2g} um): diffusion can move it off its capture streamline "
            "before the slit"
            if off
            else f"less than the slit's half-width ({ap['width'] / 2:.2g} um): diffusion across "
            "the last band does not explain the cells that are not held"
        )
        + " (rule: it can when the rms displacement exceeds the half-width)."
    )
    return [text]


def _speed_rows(od, ii):
    bands = od["bands_um"]
    lines = [
        "| model | "
        + " | ".join(f"{a:g}-{b:g}" for a, b in zip(bands[:-1], bands[1:], strict=True))
        + " |",
        "|---|" + "---|" * (len(bands) - 1),
    ]
    speeds = {}
    for name, r in (("overdamped", od), ("inertial", ii)):
        sp = np.nanmedian(np.asarray(r["median_speed_um_s"], float), axis=0)
        speeds[name] = sp
        lines.append(f"| {name} | " + " | ".join(f"{v:.3g}" for v in sp) + " |")
    return lines, speeds


def inertia_verdict(speeds, diff_far, stokes, tau) -> str:
    """The verdict on the paper's inertial deceleration from the two models' band speeds
    ``speeds`` (``{"overdamped": ..., "inertial": ...}``, um/s) and the approach paths'
    largest distance ``diff_far`` (um): not supported when the speeds agree within
    ``REL_TOL`` in every band and the paths within ``PATH_TOL_UM``."""
    od, ii = speeds["overdamped"], speeds["inertial"]
    ok = np.isfinite(od) & np.isfinite(ii) & (od != 0)
    rule = (
        f"(rule: not supported when the speeds agree within {100 * REL_TOL:g} % in every band "
        f"and the approach paths within {PATH_TOL_UM:g} um)"
    )
    if not ok.any():
        return f"Cannot be judged: no band has a speed from both models {rule}."
    rel = float(np.max(np.abs(ii[ok] / od[ok] - 1)))
    if rel < REL_TOL and diff_far < PATH_TOL_UM:
        fin = od[np.isfinite(od)]
        return (
            f"Not supported {rule}. Both models slow down alike (the overdamped median speed "
            f"falls from {fin[0]:.3g} to {fin[-1]:.3g} um/s; speeds within {100 * rel:.2g} % "
            f"in every band, approach paths within {diff_far:.2g} um): the deceleration is the "
            f"flow's, which the overdamped cell follows as closely; at St = {stokes:.2g} "
            f"inertia relaxes in tau_p = {tau:.2g} s."
        )
    return (
        f"Inertia changes the approach {rule}: speeds differ by up to {100 * rel:.2g} %, paths "
        f"by {diff_far:.2g} um."
    )


def _inertia_lines(t):
    inn = t["inertia"]
    od, ii = inn["overdamped"], inn["inertial"]
    diff = inn["max_position_difference_um"]
    diff_far = inn.get("max_approach_difference_um", diff)
    above = inn.get("approach_above_um")
    where = (
        f"more than {above:g} um above the aperture"
        if above is not None
        else "as paper_figures.trapping defines it; the threshold is not in this data"
    )
    rows, speeds = _speed_rows(od, ii)
    verdict = inertia_verdict(speeds, diff_far, inn["stokes_number"], inn["relaxation_time_s"])
    return [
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
        f"um on the approach ({where}), {diff:.2g} um overall "
        "(contacts at the sieve amplify small differences).",
        "",
        "Median speed (um/s) approaching the aperture, by distance above its mouth (um):",
        "",
        *rows,
        "",
        f"**Paper's claim (deceleration before the sieve is inertial):** {verdict}",
        "",
    ]


def trapping_section(t):
    """The trapping section's markdown lines.

    Parameters
    ----------
    t : dict
        ``trapping.json`` (:func:`paper_figures.trapping.compute`); its ``cell`` and
        ``fluid`` records (newer files) give the diffusivity and the half-length.

    Returns
    -------
    list of str
        The lines; every number read from ``t`` or computed from it, every verdict with
        its rule.

    Raises
    ------
    ValueError
        When ``t`` lacks a part the section needs, or its layout is not a sieve.
    """
    _need(t, ("field", "feed", "aperture", "capture", "inertia", "case"), "trapping.json")
    ap = sieve_aperture(t["case"])
    sc = cell_scales(t["cell"], t["fluid"]) if "cell" in t and "fluid" in t else None
    return [
        "## Trapping in the U-sieve (Fig. 3)",
        "",
        f"Field: {t['field'].get('dofs', '?')} DOFs ({t['field'].get('tets', '?')} tets); 95 % "
        "intervals (Wilson for fractions, Student t for means).",
        "",
        *_trapping_table(t),
        "",
        *_feed_lines(t),
        *_held_lines(t, ap, sc),
        *_brownian_lines(t, ap, sc),
        *_inertia_lines(t),
    ]


def sorting_section(d):
    """The sorting section's lines from ``sorting_designs.json`` ``d``: the table and the
    paper's claims (:func:`claims`); a ValueError names a missing group or key."""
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
    for name in DESIGN_NAMES:
        if name not in d:
            continue
        title = design_title(name, d[name].get("layout", {}).get("post_angle_deg"))
        for b in BETAS:
            _need(d[name], (b,), f"sorting_designs.json {name!r}")
            r = d[name][b]
            _need(r, ("n", "disp_per_row_um", "bump_fraction", "lying_episodes"), name + b)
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


def _claim_a(A):
    bf = [A[b]["bump_fraction"] for b in BETAS if b in A]
    rule = f"(rule: agrees when every shape's bump fraction has its upper bound < {BUMP_HALF:g})"
    if not bf or not all(_fin(x["hi"]) for x in bf):
        verdict = f"Cannot be judged: a bump fraction without an interval {rule}."
    elif all(x["hi"] < BUMP_HALF for x in bf):
        verdict = f"Agrees: no shape bumps {rule}."
    else:
        verdict = f"Disagrees: some shape bumps {rule}; see the table."
    return "- **A, circular posts: all shapes slide along the posts, no separation.** " + verdict


def standing_correlation(disp, standing) -> tuple[float, float, int] | None:
    """``(rho, critical rho, n)``: the correlation of per-cell displacement with the number
    of standing collisions and the value it must exceed to be significant at 95 % (a t test:
    ``t / sqrt(n - 2 + t^2)``); None when there is nothing to correlate."""
    disp = np.asarray(disp, float)
    st = np.asarray(standing, float)
    ok = np.isfinite(disp)
    if ok.sum() <= 2 or st[ok].std() == 0 or disp[ok].std() == 0:
        return None
    n = int(ok.sum())
    rho = float(np.corrcoef(st[ok], disp[ok])[0, 1])
    t95 = float(stats.t.ppf(0.975, n - 2))
    return rho, t95 / math.sqrt(n - 2 + t95**2), n


def _claim_b(B):
    r = B["beta = 4"]
    c = standing_correlation(r["per_cell_disp_um"], r["standing_episodes"])
    rule = (
        "rule: supported when the correlation of a cell's displacement with its number of "
        "standing collisions exceeds t / sqrt(n - 2 + t^2), t the 97.5 % Student t of n - 2"
    )
    if c is None:
        verdict = f"Cannot be judged: no spread in standing collisions or displacements ({rule})."
    else:
        rho, crit, n = c
        verdict = (
            f"Supported: the more standing collisions, the further a cell moves "
            f"(correlation {rho:.2f} > {crit:.2f}, significant at 95 % for n = {n}; {rule})."
            if rho > crit
            else f"Not supported: a cell's displacement does not follow its number of "
            f"standing collisions (correlation {rho:.2f}, significant only above "
            f"{crit:.2f} for n = {n}; {rule})."
        )
    return (
        "- **B, tilted ovals: lateral motion only after standing-mode collisions.** "
        f"beta = 4, mean bump fraction {_ci(r['bump_fraction'], '{:.2f}')}. {verdict}"
    )


def steric_lines(layout: dict, group: dict) -> str:
    """Davis's and Inglis's critical diameters from the recorded ``layout``'s gap and row
    shift, against the recorded cell's width ``2a`` and length ``2b`` (``group``'s ``a_um``,
    ``beta``; omitted when not recorded)."""
    from cases.analysis import davis_dc, inglis_dc

    if "gap_um" not in layout or "row_shift" not in layout:
        return ""
    g, eps = layout["gap_um"], layout["row_shift"]
    dv, ig = davis_dc(g, eps), inglis_dc(g, eps)
    text = (
        f" With a {g:g} um gap and eps = {eps:g} the critical diameter is Inglis {ig:.2f}, "
        f"Davis {dv:.2f} um (simulated for spheres below)"
    )
    if "a_um" not in group or "beta" not in group:
        return text + "."
    w, length = 2 * group["a_um"], 2 * group["a_um"] * group["beta"]
    lo, hi = min(dv, ig), max(dv, ig)

    def rel(x):
        return "below both" if x < lo else "above both" if x > hi else "between them"

    return text + (
        f"; the cells' width 2a = {w:.2g} um is {rel(w)}, the beta = {group['beta']:g} "
        f"length 2b = {length:.2g} um {rel(length)} (the steric picture: a cell bumps when "
        "the size it presents across the gap exceeds Dc)."
    )


def _claim_c(C):
    f4, f2, f1 = (C[b]["disp_per_row_um"] for b in ("beta = 4", "beta = 2", "beta = 1"))
    head = "- **C, rotated ovals: beta = 4 displaced further than beta = 2 and 1.** "
    rule = "(rule: agrees when beta = 4's 95 % interval lies above both others')"
    if not all(_fin(x) for x in (f4["lo"], f2["hi"], f1["hi"])):
        return head + f"Cannot be judged: a displacement without an interval {rule}."
    if f4["lo"] > max(f2["hi"], f1["hi"]):
        return head + f"Agrees: beta = 4's interval lies above both {rule}."
    return (
        head
        + f"Not confirmed {rule}: beta = 4's displacement per row {_ci(f4)} um does not exceed "
        f"beta = 2's {_ci(f2)} and beta = 1's {_ci(f1)} beyond their intervals."
        + steric_lines(C.get("layout", {}), C["beta = 4"])
    )


def claims(d):
    """The paper's Fig. 4 claims against the designs' data ``d``, each verdict by its
    stated rule."""
    out = []
    if d.get("posts_circular"):
        out.append(_claim_a(d["posts_circular"]))
    if d.get("posts_oval_tilted"):
        out.append(_claim_b(d["posts_oval_tilted"]))
    if d.get("posts_oval_rotated"):
        out.append(_claim_c(d["posts_oval_rotated"]))
    return out + [""]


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
    from .lattice_report import envelope_reach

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


def _load_npz(path: Path) -> dict | None:
    return dict(np.load(path)) if path.exists() else None


def _angle_to_x_deg(o) -> np.ndarray:
    """The in-plane angle (deg, 0-90) between the axes ``o`` (..., 3) and the x axis."""
    o = np.asarray(o, float)
    return np.degrees(np.arctan2(np.abs(o[..., 1]), np.abs(o[..., 0])))


def fig3_outlines(z: dict) -> dict:
    """From the Fig. 3 arrays ``z`` (:func:`paper_figures.fig3_sieve.collect`): the feed
    cells' median step between outlines (um) outside and inside the zoom on the sieve,
    ``step_out`` / ``step_in``, and the median angle (deg) of the cells' axes to the bar (x)
    at their closest approach to the aperture, over the cells whose closest approach lies in
    the zoom (``angle``, ``n_angle``; the feed cells only, as for the steps)."""
    pos, speed = np.asarray(z["lapse_pos"], float), np.asarray(z["lapse_speed"], float)
    x0, y0, x1, y1 = np.asarray(z["zoom_box"], float)
    feed = ~np.asarray(z["aimed"], bool)
    step = speed * 1e3 * float(z["lapse_dt"])  # mm/s x s -> um
    inside = (pos[..., 0] >= x0) & (pos[..., 0] <= x1) & (pos[..., 1] >= y0) & (pos[..., 1] <= y1)
    ok = np.isfinite(step) & feed[:, None]

    def med(m):
        return float(np.median(step[m])) if m.any() else math.nan

    ap = np.asarray(z["aperture"], float)
    d = np.hypot(pos[..., 0] - ap[0], pos[..., 1] - ap[1])
    d = np.where(np.isfinite(d), d, np.inf)
    k = np.argmin(d, axis=1)
    rows = np.arange(len(pos))
    near = inside[rows, k] & np.isfinite(d[rows, k]) & feed
    ang = _angle_to_x_deg(np.asarray(z["lapse_ori"], float)[rows, k])[near]
    return {
        "step_out": med(ok & ~inside),
        "step_in": med(ok & inside),
        "angle": float(np.median(ang)) if len(ang) else math.nan,
        "n_angle": int(len(ang)),
    }


def held_tips(z: dict, mouth_y: float) -> tuple[int, int]:
    """``(with a tip in the slit, held)`` among the deposited aimed cells of the Fig. 3
    arrays ``z``: a tip in the slit when the lower tip (centre -+ b p) is below the bar's
    face ``mouth_y`` (um) and within half the aperture width of the slit's axis."""
    held = np.asarray(z["aimed"], bool) & (np.asarray(z["status"]) == _status_code("deposited"))
    c = np.asarray(z["final_pos"], float)[held]
    p = np.asarray(z["final_ori"], float)[held]
    b = np.asarray(z["cell_b"], float)[held][:, None]
    tips = np.stack([c + b * p, c - b * p])
    low = tips[np.argmin(tips[..., 1], axis=0), np.arange(len(c))]
    x_ap, w = float(np.asarray(z["aperture"])[0]), float(z["aperture_width"])
    inside = (low[:, 1] < mouth_y) & (np.abs(low[:, 0] - x_ap) < w / 2)
    return int(inside.sum()), int(held.sum())


def _status_code(name: str) -> int:
    from tracker.result import STATUS_NAMES

    return next(k for k, v in STATUS_NAMES.items() if v == name)


def _fig3_verdicts(d, z):
    """``(matches, differs)``: the Fig. 3 comparisons with the paper, each by its rule."""
    matches, differs = [], []
    if z is not None:
        o = fig3_outlines(z)
        if _fin(o["step_out"]) and _fin(o["step_in"]):
            txt = (
                f"the feed cells move a median {o['step_out']:.2g} um between outlines away "
                f"from the sieve and {o['step_in']:.2g} um in the zoom on it (rule: spaced "
                "more widely away from the sieve when the first exceeds the second; the "
                'paper: "longer intervals ... at both the entrance and exit")'
            )
            (matches if o["step_out"] > o["step_in"] else differs).append(txt)
        if o["n_angle"]:
            txt = (
                f"at their closest approach to the aperture the axes of {o['n_angle']} cells "
                f"make a median {o['angle']:.0f} deg with the bar (rule: nearly parallel below "
                f'{PARALLEL_DEG:g} deg; the paper: "almost parallel to the stagnation plane")'
            )
            (matches if o["angle"] < PARALLEL_DEG else differs).append(txt)
        ap = d.get("aperture_um")
        if ap is not None:
            tip, held = held_tips(z, ap["y_mouth"])
            if held:
                txt = (
                    f"{tip} of the {held} held cells on the aperture's streamlines have a tip "
                    f"in the slit (rule: the lower tip below the bar's face y = "
                    f"{ap['y_mouth']:g} um, within {ap['width'] / 2:g} um of the slit's axis)"
                )
                (matches if tip == held else differs).append(txt)
    aimed = d["aimed_status"]
    held_aimed = sum(s == "deposited" for s in aimed)
    if aimed:
        txt = (
            f"{held_aimed} of the {len(aimed)} cells on the aperture's streamlines are held "
            "(deposited; rule: as the paper when every one is)"
        )
        (matches if held_aimed == len(aimed) else differs).append(txt)
    k, n = d["status_counts"].get("deposited", 0), sum(d["status_counts"].values())
    txt = (
        f"{k} of the feed's {n} cells are trapped (rule: the paper's trapping motions are "
        "part of an ordinary feed when any feed cell is deposited)"
    )
    if not k:
        txt += "; the share of the flow the slit carries is in the trapping section"
    (matches if k else differs).append(txt)
    return matches, differs


def _fig3_lines(figs: Path):
    p = figs / "fig3_sieve.json"
    if not p.exists():
        return []
    d = json.loads(p.read_text())
    where = str(p)
    _need(d, ("cells", "status_counts", "aimed_status", "max_fluid_speed_mm_s"), where)
    _need(d, ("aperture_speed_mm_s",), where)
    vmax, vap = d["max_fluid_speed_mm_s"], d["aperture_speed_mm_s"]
    ratio = f" ({vmax / vap:.2g} times slower at the aperture)" if vap > 0 else ""
    matches, differs = _fig3_verdicts(d, _load_npz(figs / "fig3_sieve.npz"))
    lines = [
        "Fig. 3 (`fig3_sieve.png`): "
        f"{d['cells']} cells, outcomes {d['status_counts']} for the feed, "
        f"{d['aimed_status']} for the cells on streamlines into the aperture; fluid speed "
        f"{vmax:.3g} mm/s at most, {vap:.2g} mm/s at the aperture{ratio}.",
        "",
    ]
    if matches:
        lines.append("- Matches: " + "; ".join(matches) + ".")
    if differs:
        lines.append("- Differs: " + "; ".join(differs) + ".")
    return lines + [""]


def fig4_motion(z: dict) -> dict:
    """From one design's Fig. 4 arrays ``z``: the largest distance of a centre from the
    mid-plane (um) against the smallest semi-minor axis ``a``, and the 5th and 95th
    percentiles of the angle (deg) between a rod's axis (beta > 1) and the flow."""
    pos = np.asarray(z["pos"], float)
    dz = np.abs(pos[..., 2] - float(z["height"]) / 2)
    dz_cell = np.array([np.nanmax(r) if np.isfinite(r).any() else np.nan for r in dz])
    a = np.asarray(z["cell_a"], float)
    rod = np.asarray(z["betas"], float)[np.asarray(z["group"], int)] > 1
    o = np.asarray(z["ori"], float)[rod]
    ang = np.degrees(np.arccos(np.clip(np.abs(o[..., 0]), 0, 1)))
    ang = ang[np.isfinite(ang)]
    ok = np.isfinite(dz_cell)
    return {
        "dz_max": float(np.max(dz_cell[ok])) if ok.any() else math.nan,
        "in_plane": bool(ok.any() and np.all(dz_cell[ok] <= a[ok])),
        "a_min": float(a.min()),
        "angle_p5": float(np.percentile(ang, 5)) if len(ang) else math.nan,
        "angle_p95": float(np.percentile(ang, 95)) if len(ang) else math.nan,
    }


def _fig4_motion_lines(figs: Path, names, angles) -> list[str]:
    out = []
    for name in names:
        z = _load_npz(figs / f"fig4_{name}.npz")
        if z is None:
            continue
        m = fig4_motion(z)
        stay = "stay in the mid-plane" if m["in_plane"] else "leave the mid-plane"
        title = design_title(name, angles.get(name))
        out.append(
            f"- {title}: the cells {stay} (centres at most {m['dz_max']:.2g} um "
            f"from it; rule: they stay when no centre leaves it by more than the cell's a, "
            f"{m['a_min']:g} um here); the rods' axes make {m['angle_p5']:.0f}-"
            f"{m['angle_p95']:.0f} deg with the flow (5th-95th percentile)."
        )
    return out


def _fig4_lines(figs: Path):
    groups, angles = {}, {}
    for name in DESIGN_NAMES:
        p = figs / f"fig4_{name}.json"
        if p.exists():
            d = json.loads(p.read_text())
            _need(d, ("groups",), str(p))
            groups[name] = d["groups"]
            angles[name] = d.get("post_angle_deg")
    if not groups:
        return []
    lines = ["Fig. 4 (`fig4_posts.png`), bump fraction of the motion streams drawn:", ""]
    mean = {
        (n, b): float(np.nanmean(np.asarray(g[b]["bump_fraction"], float)))
        for n, g in groups.items()
        for b in BETAS
        if b in g and np.isfinite(np.asarray(g[b]["bump_fraction"], float)).any()
    }
    for name, g in groups.items():
        txt = ", ".join(
            f"{b}: {mean[(name, b)]:.2f}" if (name, b) in mean else f"{b}: n/a"
            for b in BETAS
            if b in g
        )
        lines.append(f"- {design_title(name, angles[name])}: {txt}")
    bumped = sorted(
        f"{design_title(n, angles[n])} {b}" for (n, b), v in mean.items() if v > BUMP_HALF
    )
    return lines + [
        "",
        *_fig4_motion_lines(figs, groups, angles),
        f"- Streams displaced more than {BUMP_HALF:g} of the bump displacement: "
        + (", ".join(bumped) if bumped else "none")
        + ". The paper: none in A, some after standing collisions in B, beta = 4 most in C.",
        *_fig4_c_line(mean, "posts_oval_rotated" in groups),
        "",
    ]


def _fig4_c_line(mean, shown) -> list[str]:
    """Design C's streams: beta = 4 against beta = 1 and 2 (their mean bump fractions)."""
    if not shown:
        return []
    c4 = mean.get(("posts_oval_rotated", "beta = 4"), math.nan)
    c_others = [mean.get(("posts_oval_rotated", b), math.nan) for b in BETAS[:2]]
    if not (_fin(c4) and all(_fin(x) for x in c_others)):
        c_txt = "cannot be compared with beta = 1 and 2 (a stream without a bump fraction)."
    elif c4 > max(c_others):
        c_txt = "is displaced further than beta = 1 and 2, as in the paper."
    else:
        c_txt = (
            "is not displaced further than beta = 1 and 2: the paper's result is not "
            "reproduced at this gap and row shift (see the sorting section and the critical "
            "diameter)."
        )
    return ["- C (rule: beta = 4's mean bump fraction above both others'): beta = 4 " + c_txt]


def figures_section(figs: Path):
    """The figures against the paper's descriptions: every number and verdict computed from
    the figure scripts' JSON and npz data, each verdict by the rule stated with it."""
    return ["## The figures against the paper's descriptions", "", *_fig3_lines(figs)] + (
        _fig4_lines(figs)
    )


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
    """Write ``data/report.md`` from the JSON files in ``data`` (and the figure scripts'
    data in ``figs``); return its path. FileNotFoundError when ``data`` holds none."""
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
