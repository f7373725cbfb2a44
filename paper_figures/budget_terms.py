"""The rows of an error budget: how a headline number changes when one thing changes.

A budget compares a *base* run with *variants* (a finer mesh, a tighter tolerance, a left-out
term switched on), each on the same cells with the same starts and seeds, so the change is
measured cell by cell. Three kinds of headline number need three kinds of row:

* a **mean over cells** (displacement per row, time to trap): :func:`paired_mean_change`,
  the mean of the per-cell differences with its 95 % t interval;
* a **fraction of cells** (trapped fraction, bump fraction): :func:`outcome_change`, the
  change ``(b - c) / n`` with ``b`` cells gained and ``c`` lost, bounded by the Wilson 95 %
  upper limit of the discordant share ``(b + c) / n``: ``|change| <= (b + c) / n`` always, so
  a variant that changes no cell's outcome is bounded by what ``n`` cells can exclude (0 of 12:
  24 %), never by 0;
* a **statistic of all cells** (a critical diameter): :func:`paired_bootstrap`, the base and
  the variant recomputed on the same resampled cells, the 2.5-97.5 % percentiles of their
  difference (:func:`bootstrap_half_width`: the statistic's own interval).

Every row is a dict ``{"diff", "lo", "hi", "resolved", "bound"}``: ``resolved`` when the
interval excludes 0, ``bound`` the interval's larger magnitude (what the term may be, resolved
or not). :func:`dominant` names the row with the largest bound.
"""

from __future__ import annotations

import math

import numpy as np

from cases.analysis import mean_interval, wilson_interval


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

    ``diff`` is ``(b - c) / n`` (``b`` cells with the outcome only in the variant, ``c`` only in
    the base); ``bound`` is the Wilson 95 % upper limit of ``(b + c) / n``, which bounds
    ``|diff|``; the interval is ``[-bound, bound]`` and the change is resolved when every
    discordant cell went one way and their count alone excludes 0 (``b`` or ``c`` is 0 and the
    Wilson lower limit of the other is above 0)."""
    v, s = np.asarray(variant, bool), np.asarray(base, bool)
    if v.shape != s.shape:
        raise ValueError(f"outcome_change: {v.shape} variant cells against {s.shape} base")
    n = int(v.size)
    gained, lost = int(np.sum(v & ~s)), int(np.sum(s & ~v))
    _, hi = wilson_interval(gained + lost, n)
    diff = (gained - lost) / n
    lo_one = wilson_interval(max(gained, lost), n)[0]
    one_way = min(gained, lost) == 0 and lo_one > 0
    out = row(diff, -hi, hi)
    out["resolved"] = bool(one_way)
    return out | {"gained": gained, "lost": lost, "n": n}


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


def dominant(rows: dict) -> str:
    """The name of the row with the largest ``bound``; ``"n/a"`` when no row is bounded."""
    if not any(np.isfinite(r["bound"]) for r in rows.values()):
        return "n/a"
    return max(rows, key=lambda k: rows[k]["bound"])


def cell_text(r: dict, digits: int = 3) -> str:
    """A measured row as table text: ``+0.012 [-0.003, +0.027]`` and whether resolved."""
    tag = "" if r["resolved"] else " (not resolved)"
    return f"{r['diff']:+.{digits}f} [{r['lo']:+.{digits}f}, {r['hi']:+.{digits}f}]{tag}"
