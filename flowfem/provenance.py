"""Version, git hash and atomic file writing shared by everything that saves results."""

from __future__ import annotations

import functools
import os
import subprocess
from pathlib import Path

import numpy as np


@functools.cache
def package_version() -> str:
    try:
        from importlib.metadata import version

        return version("bactosim")
    except Exception:  # noqa: BLE001 - not installed: running from a source tree
        return "unknown"


@functools.cache
def git_hash() -> str:
    """The source tree's commit (with ``-dirty`` if modified), or ``"unknown"``."""
    here = Path(__file__).resolve().parent
    try:
        h = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5
        )
        if h.returncode != 0:
            return "unknown"
        d = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
        )
        return h.stdout.strip() + ("-dirty" if d.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def atomic_savez(path, **arrays) -> Path:
    """``np.savez_compressed`` to a temporary file, then rename: readers never see half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    os.replace(tmp, path)
    return path
