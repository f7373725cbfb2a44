"""Statistics of case runs: confidence intervals, trapping, lateral displacement per post row,
and the deterministic-lateral-displacement (DLD) critical diameter correlations.

Critical diameter of a DLD array of gap ``G`` and row shift ``eps``:

* Inglis et al. (2006) Lab Chip 6:655: a particle bumps when its radius exceeds the width
  ``w`` of the first flux lane next to a post, the lane carrying the fraction ``eps`` of the
  gap's flow under a parabolic profile: ``(w/G)^2 (3 - 2 w/G) = eps``, ``Dc = 2 w``.
* Davis (2006), in Inglis et al.: the empirical fit ``Dc = 1.4 G eps^0.48``.

Reference numbers (the two formulas evaluated by hand): G = 10 um, eps = 0.1: Inglis
3.916 um, Davis 4.636 um.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize, stats

from flowfem.errors import check_range
from flowfem.geometry import PostArrayParams

from .lattice_case import DldLatticeParams

Z95 = 1.959963984540054


def status_counts(res) -> dict[str, int]:
    """``{status name: number of cells}`` of a :class:`tracker.Result`."""
    names, counts = np.unique(res.status_names, return_counts=True)
    return {str(k): int(v) for k, v in zip(names, counts, strict=True)}


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion ``k / n``."""
    if n <= 0:
        return (math.nan, math.nan)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (0.0 if k == 0 else max(0.0, c - h), 1.0 if k == n else min(1.0, c + h))


def mean_interval(x, level: float = 0.95) -> tuple[float, float, float, int]:
    """Mean, lower and upper Student-t confidence bounds, and the sample size."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    n = len(x)
    if n == 0:
        return (math.nan, math.nan, math.nan, 0)
    m = float(x.mean())
    if n == 1:
        return (m, math.nan, math.nan, 1)
    h = stats.t.ppf(0.5 + level / 2, n - 1) * x.std(ddof=1) / math.sqrt(n)
    return (m, m - h, m + h, n)


def inglis_dc(gap: float, eps: float) -> float:
    """Inglis et al. (2006) critical diameter (same unit as ``gap``)."""
    eps = check_range("eps", eps, 0.0, 1.0, lo_open=True, hi_open=True)
    s = optimize.brentq(lambda s: s * s * (3 - 2 * s) - eps, 0.0, 0.5)
    return 2 * s * gap


def davis_dc(gap: float, eps: float) -> float:
    """Davis's empirical critical diameter ``1.4 G eps^0.48``."""
    eps = check_range("eps", eps, 0.0, 1.0, lo_open=True, hi_open=True)
    return 1.4 * gap * eps**0.48


def row_crossings(x_path: np.ndarray, y_path: np.ndarray, row_x: np.ndarray) -> np.ndarray:
    """Lateral position y where a path first crosses each row's x (NaN where it does not)."""
    out = np.full(len(row_x), np.nan)
    ok = np.isfinite(x_path) & np.isfinite(y_path)
    x, y = x_path[ok], y_path[ok]
    if len(x) < 2:
        return out
    for i, xr in enumerate(row_x):
        j = np.nonzero((x[:-1] < xr) & (x[1:] >= xr))[0]
        if len(j):
            k = j[0]
            f = (xr - x[k]) / (x[k + 1] - x[k])
            out[i] = y[k] + f * (y[k + 1] - y[k])
    return out


ROW_RECORDS = (PostArrayParams, DldLatticeParams)
"""Parameter records with post rows: ``row_starts()`` (x of each row's upstream cell
boundary, m), ``row_shift``, ``lateral_period``, ``row_period``, ``n_rows``, ``bump``."""


def row_record(layout) -> PostArrayParams | DldLatticeParams | None:
    """The post-row record of ``layout`` (a record of :data:`ROW_RECORDS`, or a layout whose
    ``spec`` is one), else None."""
    if isinstance(layout, ROW_RECORDS):
        return layout
    spec = getattr(layout, "spec", None)
    return spec if isinstance(spec, ROW_RECORDS) else None


def post_rows(layout) -> PostArrayParams | DldLatticeParams:
    """The post-row record of ``layout``: a :class:`~flowfem.geometry.Layout` built by
    :func:`~flowfem.geometry.post_array` or a :class:`cases.lattice_case.LatticeLayout`, or
    their :class:`~flowfem.geometry.PostArrayParams` /
    :class:`~cases.lattice_case.DldLatticeParams`; anything else is refused, naming the
    layout."""
    rows = row_record(layout)
    return rows if rows is not None else layout.params_of(PostArrayParams)


def displacement_per_row(res, layout, first: int = 1) -> np.ndarray:
    """Per cell: mean lateral displacement per post row (m); ``layout`` a post array's or a
    lattice's layout or its record (:func:`post_rows`).

    Measured over whole shift periods ``P = 1/eps`` rows, from the crossing of row
    ``first`` (skipping the entry transient) to the last crossing a whole number of periods
    later: a bumping cell gains ``eps * lambda`` per row, a zigzagging one exactly nothing
    over a period (its lateral position is a sawtooth of period P). Without a whole period
    (or with a non-integer 1/eps), the least-squares slope through the crossings. NaN where
    a cell crossed fewer than 3 rows.
    """
    rows = post_rows(layout)
    row_x = rows.row_starts()  # each row's upstream cell boundary
    inv = 1.0 / rows.row_shift
    period = int(round(inv)) if abs(inv - round(inv)) < 1e-6 else 0
    out = np.full(res.n_cells, np.nan)
    for c in range(res.n_cells):
        y = row_crossings(res.position[c, :, 0], res.position[c, :, 1], row_x)
        k = np.nonzero(np.isfinite(y))[0]
        k = k[k >= first]
        if len(k) < 3:
            continue
        if period and k[-1] - k[0] >= period:
            n = (k[-1] - k[0]) // period * period
            if np.isfinite(y[k[0] + n]):
                out[c] = (y[k[0] + n] - y[k[0]]) / n
                continue
        out[c] = np.polyfit(k, y[k], 1)[0]
    return out


def bump_fraction(disp_per_row: np.ndarray, layout) -> np.ndarray:
    """Displacement per row in units of the bump displacement ``eps * lateral_period``
    (1: bumping, 0: zigzag); ``layout`` as in :func:`displacement_per_row`."""
    return disp_per_row / post_rows(layout).bump


def critical_diameter(diameters, bump_frac) -> float:
    """Smallest diameter at which the mean bump fraction reaches 1/2 (linear interpolation
    between the two bracketing diameters); NaN if no bracket."""
    d = np.asarray(diameters, float)
    f = np.asarray(bump_frac, float)
    order = np.argsort(d)
    d, f = d[order], f[order]
    for i in range(len(d) - 1):
        if f[i] < 0.5 <= f[i + 1]:
            return float(d[i] + (0.5 - f[i]) * (d[i + 1] - d[i]) / (f[i + 1] - f[i]))
    return math.nan
