"""The figures against the paper's descriptions: from the figure scripts' ``fig3_sieve``
and ``fig4_<case>`` JSON and npz data, the Fig. 3 outlines' spacing, the cells' angle to the
bar (``PARALLEL_DEG``) and the held cells' tips in the slit, and the Fig. 4 cells' distance
from the mid-plane, their axes' angle to the flow and the streams' bump fractions, each
verdict by the rule stated with it."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .common import BETAS, BUMP_HALF, DESIGN_NAMES, _fin, _load_npz, _need, design_title

PARALLEL_DEG = 20.0  # Fig. 3: "nearly parallel" to the bar below this angle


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
