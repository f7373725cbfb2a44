"""Version, git hash and atomic file writing shared by everything that saves results."""

from __future__ import annotations

import functools
import os
import secrets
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


CODE_PATHS = (":(top)", ":(top,exclude)docs/charts")


@functools.cache
def git_hash() -> str:
    """The source tree's commit (:func:`tree_hash` of this package's tree, once per process)."""
    return tree_hash(Path(__file__).resolve().parent)


def tree_hash(path) -> str:
    """The source tree's commit (with ``-dirty`` if a tracked file outside ``docs/charts/``
    is modified), or ``"unknown"``. The stored chart data are outputs: a chart script that
    runs after another in one tree (``make charts``) still records a clean commit."""
    here = Path(path)
    try:
        h = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5
        )
        if h.returncode != 0:
            return "unknown"
        d = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", *CODE_PATHS],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
        )
        return h.stdout.strip() + ("-dirty" if d.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def atomic_write(path, write, suffix: str = ".tmp") -> Path:
    """Call ``write(tmp_path)`` on a hidden temporary file beside ``path``, then rename it onto
    ``path``: readers never see half a file, and a failed write leaves no file behind. The
    temporary name is unique to the process and the call (two processes may write one cache
    key) and ends in ``suffix``, for writers that pick the format by it (gmsh, meshio).

    Not ``mkstemp``: its files are private (0600); this one gets the umask's permissions.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}{suffix}")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if tmp.exists():
            tmp.unlink()
        raise
    return path


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write`), making its folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write(path, lambda tmp: tmp.write_text(text))


def atomic_savez(path, /, **arrays) -> Path:
    """``np.savez_compressed`` to a temporary file, then rename: readers never see half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)

    def write(tmp):
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)

    return atomic_write(path, write)
