"""Checkpoints of ensembles and sweeps: every finished chunk on disk, so a killed run resumes.

A checkpoint folder holds ``manifest.json`` (what the run is: case digests, parameters,
cells, chunk size, seed, tracking time and overrides) and one ``v<variant>_g<group>_<lo>_<hi>
.npz`` per finished chunk (its cells' final states). Every file is written to a temporary
name and renamed, so a reader (or a resumed run) never sees half a file; a run killed with
SIGKILL loses at most the chunks in flight. A resumed run reads the finished chunks, tracks
the others and gives results identical to an uninterrupted run (cell ``i``'s trajectory
depends only on the seed, its group and ``i``: :mod:`cases.ensemble`).

A folder whose manifest differs from the run's is refused: results of two different runs are
never mixed.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from flowfem.errors import ParameterError
from flowfem.provenance import atomic_savez, atomic_write_text

ARRAYS = ("final_position", "status", "t_final", "disp_per_row")
SCALARS = ("lo", "hi", "accepted", "rejected", "compute_s")


def _manifest(variants, n_cells, chunk, overrides) -> dict:
    """What identifies a run (see the module docstring); ``variants``: the run's
    :class:`cases.ensemble.Variant` records."""
    return {
        "variants": [
            {
                "case": v.case.name,
                "digest": v.case.digest(),
                "params": {k: repr(x) for k, x in v.params.items()},
            }
            for v in variants
        ],
        "seeds": [int(v.plan.seed) for v in variants],
        "t_end": [float(v.plan.t_end) for v in variants],
        "groups": [[g.label for g in v.plan.groups] for v in variants],
        "n_cells": int(n_cells),
        "chunk": int(chunk),
        "overrides": {k: repr(v) for k, v in sorted(overrides.items())},
    }


class Checkpoint:
    """A run's checkpoint folder (created if missing; its manifest checked if present)."""

    def __init__(self, path, manifest: dict):
        self.path = Path(path)
        if self.path.exists() and not self.path.is_dir():
            raise ParameterError("checkpoint", str(self.path), "a folder (or a new path)")
        self.path.mkdir(parents=True, exist_ok=True)
        mpath = self.path / "manifest.json"
        text = json.dumps(manifest, indent=1, sort_keys=True)
        if mpath.exists():
            old = json.loads(mpath.read_text())
            if old != json.loads(text):
                diff = sorted(k for k in manifest if old.get(k) != json.loads(text)[k])
                raise ParameterError(
                    "checkpoint",
                    str(self.path),
                    f"the folder of this same run (its manifest differs in {diff}); "
                    "use a new folder",
                )
        else:
            atomic_write_text(mpath, text)

    def _file(self, i, j, lo, hi) -> Path:
        return self.path / f"v{i}_g{j}_{lo}_{hi}.npz"

    def save(self, i, j, part: dict) -> None:
        """Write one finished chunk (:func:`cases.ensemble._track`'s output)."""
        arrays = {k: np.asarray(part[k]) for k in ARRAYS}
        arrays |= {k: np.asarray(part[k]) for k in SCALARS}
        arrays["exit_port"] = np.array(["" if p is None else p for p in part["exit_port"]])
        atomic_savez(self._file(i, j, part["lo"], part["hi"]), **arrays)

    def load(self, i, j, lo, hi) -> dict | None:
        """A finished chunk, or None if it is not on disk."""
        f = self._file(i, j, lo, hi)
        if not f.exists():
            return None
        with np.load(f) as z:
            part = {k: z[k] for k in ARRAYS}
            part |= {k: z[k].item() for k in SCALARS}
            part["exit_port"] = [p or None for p in z["exit_port"].tolist()]
        return part
