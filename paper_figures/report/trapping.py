"""The trapping section (paper Fig. 3, the U-sieve) from ``trapping.json``: the aperture of
the recorded sieve layout, the cell's diffusivity, half-length and relaxation time from the
recorded cell and fluid, the feed's binomial expectation at the aperture's share of the flow,
the held and Brownian cells' positions, and the verdict on the paper's inertial deceleration
(the rule's tolerances ``REL_TOL`` and ``PATH_TOL_UM``)."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from .common import _ci, _fin, _need, _pct

REL_TOL = 0.01  # inertia: the models' speeds agree within this fraction in every band
PATH_TOL_UM = 0.1  # inertia: and their approach paths within this distance (um)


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
    text = f"- With Brownian motion {br['trapped']} of {br['n']} capture cells are held"
    if len(stay):
        dist = np.hypot(stay[:, 0] - ap["x"], stay[:, 1] - ap["y_mouth"])
        text += (
            f"; {len(stay)} are still in the chamber at {br['t_end_s']:g} s, "
            f"{np.median(dist):.2g} um (median) from the aperture's mouth."
        )
    else:
        text += f"; none is still in the chamber at {br['t_end_s']:g} s."
    if br["trapped"] == br["n"]:
        return [text]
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
