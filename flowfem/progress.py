"""Progress bars for long work (meshing, Stokes solves, ensembles), with one quiet switch.

Bars are tqdm bars on stderr. They show on a terminal and stay silent in logs, pipes and CI
(tqdm's ``disable=None``). ``BACTOSIM_QUIET=1`` (the CLI's ``-q``) turns them off
everywhere. Messages go through :mod:`logging`; the bars only show where the work stands.
"""

from __future__ import annotations

import os
import sys


def quiet() -> bool:
    """Whether progress bars are off (``BACTOSIM_QUIET`` set to anything but ``0``/empty)."""
    return os.environ.get("BACTOSIM_QUIET", "") not in ("", "0")


def bar(total: int | None, desc: str, unit: str = "it", enabled: bool = True):
    """A tqdm bar (a no-op bar when quiet, disabled or not on a terminal)."""
    from tqdm.auto import tqdm

    disable = True if (quiet() or not enabled) else None
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, leave=False, disable=disable)
