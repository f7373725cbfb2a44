"""The sorting section (paper Fig. 4, the post arrays) from ``sorting_designs.json``: the
designs' table and the paper's claims A, B and C, each by its rule (95 % intervals; for B the
t test of the correlation of a cell's displacement with its standing collisions), with
Davis's and Inglis's critical diameters set against the cells' width and length."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from .common import BETAS, BUMP_HALF, DESIGN_NAMES, _ci, _fin, _need, design_title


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
