"""The report's shared pieces: the shapes (``BETAS``), the post designs' names in the text
(``DESIGN_NAMES``, :func:`design_title`), the bump-fraction threshold ``BUMP_HALF`` of the
sorting claims and Fig. 4, and the small helpers every section uses: the check that a JSON
record has its keys (:func:`_need`), a finite test, the formats of a mean with its 95 %
interval and of a percentage, and the loader of a figure script's ``.npz`` arrays."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

BETAS = ("beta = 1", "beta = 2", "beta = 4")
DESIGN_NAMES = {
    "posts_circular": "A, circular posts",
    "posts_oval_tilted": "B, ovals tilted",
    "posts_oval_rotated": "C, ovals rotated",
}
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


def _load_npz(path: Path) -> dict | None:
    return dict(np.load(path)) if path.exists() else None
