"""The rows of an error budget: how a headline number changes when one thing changes.

A budget compares a *base* run with *variants* (a finer mesh, a tighter tolerance, a left-out
term switched on), each on the same cells with the same starts and seeds, so the change is
measured cell by cell. Three kinds of headline number need three kinds of row:

* a **mean over cells** (displacement per row, time to trap): :func:`paired_mean_change`,
  the mean of the per-cell differences with its 95 % t interval;
* a **fraction of cells** (trapped fraction, bump fraction): :func:`outcome_change`, the
  change ``(g - l) / n`` with ``g`` cells gained and ``l`` lost, with the joint interval of
  the two shares' Wilson intervals: a variant that changes no cell's outcome is bounded by
  what ``n`` cells can exclude (0 of 12: 30 %), never by 0;
* a **statistic of all cells** (a critical diameter): :func:`paired_bootstrap`, the base and
  the variant recomputed on the same resampled cells, the 2.5-97.5 % percentiles of their
  difference (:func:`bootstrap_half_width`: the statistic's own interval).

Every row is a dict ``{"diff", "lo", "hi", "resolved", "bound"}``: ``resolved`` when the
interval excludes 0, ``bound`` the interval's larger magnitude (what the term may be, resolved
or not). :func:`dominant` names the row with the largest bound; a fraction's term that changed
no cell's outcome is not ranked (its bound is the sample's resolution, the same for each).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from cases.analysis import mean_interval, wilson_interval

# two intervals at 97.5 % each hold together with >= 95 % (Bonferroni)
Z_JOINT = float(stats.norm.ppf(1 - 0.025 / 2))
TIGHTEN = 10.0  # the tolerance and contact terms tighten by this factor


def default_contact_tol() -> float:
    """:func:`tracker.simulate`'s ``contact_tol`` default, which the contact term tightens."""
    import inspect

    from tracker import simulate

    return float(inspect.signature(simulate).parameters["contact_tol"].default)


def wilson_half_width(k: int, n: int) -> float:
    """The larger half-width of the Wilson 95 % interval of ``k / n``: a fraction's
    statistical term."""
    lo, hi = wilson_interval(k, n)
    return float(max(hi - k / n, k / n - lo))


def run_times(data: dict) -> str:
    """The budget's run-time line: the base and each measured term (s)."""
    parts = [f"base {data['base']['wall_s']:.0f}"]
    parts += [f"{k} {data['terms'][k]['wall_s']:.0f}" for k in data["measured"]]
    return "Run times (s): " + ", ".join(parts) + "."


def row(diff: float, lo: float, hi: float) -> dict:
    """A budget row from a change and its 95 % interval."""
    finite = bool(np.isfinite(lo) and np.isfinite(hi))
    return {
        "diff": float(diff),
        "lo": float(lo),
        "hi": float(hi),
        "resolved": bool(finite and (lo > 0 or hi < 0)),
        "bound": float(max(abs(lo), abs(hi))) if finite else math.inf,
    }


def paired_difference(a, b) -> dict:
    """Mean of ``a - b`` over the cells (the same start and seed in both runs) with its 95 %
    t interval; cells NaN in either run are dropped."""
    m, lo, hi, n = mean_interval(np.asarray(a, float) - np.asarray(b, float))
    return {"diff": m, "lo": lo, "hi": hi, "n": n}


def paired_mean_change(variant, base) -> dict:
    """The row of a mean over cells: :func:`paired_difference` with ``resolved`` and
    ``bound`` (infinite when fewer than 2 cells are finite in both runs)."""
    d = paired_difference(variant, base)
    return row(d["diff"], d["lo"], d["hi"]) | {"n": d["n"]}


def outcome_change(variant, base) -> dict:
    """The row of a fraction of cells: per-cell outcomes (bool) of the variant and the base.

    ``diff = g / n - l / n``, with ``g`` cells that have the outcome only in the variant and
    ``l`` only in the base. Its interval joins the two shares' Wilson intervals, each at
    97.5 % (``Z_JOINT``), so that both hold together with at least 95 %: ``[lo(g) - hi(l),
    hi(g) - lo(l)]``. An unchanged outcome (``g = l = 0``) is bounded by what ``n`` cells can
    exclude (12 cells: 30 %), never by 0; a change is resolved only when enough cells moved
    one way (of 12 or of 16 cells, at least 8 gained and none lost: the joint interval is
    conservative)."""
    v, s = np.asarray(variant, bool), np.asarray(base, bool)
    if v.shape != s.shape:
        raise ValueError(f"outcome_change: {v.shape} variant cells against {s.shape} base")
    n = int(v.size)
    gained, lost = int(np.sum(v & ~s)), int(np.sum(s & ~v))
    g_lo, g_hi = wilson_interval(gained, n, Z_JOINT)
    l_lo, l_hi = wilson_interval(lost, n, Z_JOINT)
    return row((gained - lost) / n, g_lo - l_hi, g_hi - l_lo) | {
        "gained": gained,
        "lost": lost,
        "n": n,
    }


def paired_bootstrap(base, variant, n_cells: int, *, n_boot=2000, seed=0) -> dict:
    """The row of a statistic of all cells.

    ``base(idx)`` and ``variant(idx)`` evaluate the statistic on the cells ``idx`` (indices
    into the same cells, in the same order, for both runs). Each resample draws ``n_cells``
    indices with replacement and evaluates both on them; the row is the difference on all
    cells with the 2.5-97.5 % percentiles of the resampled differences (resamples where either
    is NaN are dropped; none left, or NaN on all cells: an infinite bound)."""
    rng = np.random.default_rng(seed)
    every = np.arange(n_cells)
    d = np.empty(n_boot)
    for k in range(n_boot):
        i = rng.integers(0, n_cells, n_cells)
        d[k] = variant(i) - base(i)
    d = d[np.isfinite(d)]
    full = variant(every) - base(every)
    if not len(d) or not np.isfinite(full):
        return row(full, math.nan, math.nan) | {"resamples": int(len(d))}
    lo, hi = np.percentile(d, [2.5, 97.5])
    return row(full, lo, hi) | {"resamples": int(len(d))}


def bootstrap_half_width(statistic, n_cells: int, *, n_boot=2000, seed=0) -> float:
    """The statistical term of a statistic of all cells (``statistic(idx)`` as in
    :func:`paired_bootstrap`): the larger distance from its value on all cells to the 2.5 or
    97.5 % percentile of its resamples (infinite when no resample is finite)."""
    rng = np.random.default_rng(seed)
    v = np.array([statistic(rng.integers(0, n_cells, n_cells)) for _ in range(n_boot)])
    v = v[np.isfinite(v)]
    full = statistic(np.arange(n_cells))
    if not len(v) or not np.isfinite(full):
        return math.inf
    lo, hi = np.percentile(v, [2.5, 97.5])
    return float(max(hi - full, full - lo))


def unchanged(r: dict) -> bool:
    """An :func:`outcome_change` row in which no cell's outcome changed: its bound is the
    sample's resolution, the same for every such term, not the term's effect."""
    return r.get("gained") == 0 and r.get("lost") == 0


def dominant(rows: dict) -> str:
    """The name of the row with the largest ``bound``, :func:`unchanged` rows not ranked;
    ``"n/a"`` when no ranked row is bounded."""
    ranked = {k: r for k, r in rows.items() if not unchanged(r)}
    if not any(np.isfinite(r["bound"]) for r in ranked.values()):
        return "n/a"
    return max(ranked, key=lambda k: ranked[k]["bound"])


def cell_text(r: dict, digits: int = 3) -> str:
    """A measured row as table text: ``+0.012 [-0.003, +0.027]`` and whether resolved."""
    tag = "" if r["resolved"] else " (not resolved)"
    return f"{r['diff']:+.{digits}f} [{r['lo']:+.{digits}f}, {r['hi']:+.{digits}f}]{tag}"
