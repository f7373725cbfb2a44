"""Mesh and solve (or find in the cache) every field ``make reproduce``'s figures and
statistics use: the sieve (Fig. 3, trapping), the finite post arrays (Fig. 4's paths and
movies) and the lattice cells of the sorting statistics (the three designs, the oval's tilts).

``make reproduce`` runs this beside the figures that need no field (Fig. 1C, Fig. 2), so the
Stokes solves and the compilation of the tracker's kernels share the two cores. The finer
fields of the mesh check are solved by :mod:`paper_figures.mesh_check`.

Usage: ``python -m paper_figures.fields [--preset paper]``
"""

from __future__ import annotations

import argparse
import logging
import time

from cases import load_case
from paper_figures.lattice_sorting import LATTICE_DESIGNS, TILT_ANGLES, tilt_case
from paper_figures.sorting import DESIGNS

log = logging.getLogger("paper_figures.fields")


def reproduce_cases(preset) -> list:
    """The cases whose fields ``make reproduce`` uses."""
    names = ("sieve_trap", *DESIGNS, *LATTICE_DESIGNS)
    return [load_case(n, preset) for n in names] + [tilt_case(preset, a) for a in TILT_ANGLES]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--preset", default=None)
    ap.add_argument("--force", action="store_true", help="rebuild even if cached")
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s", datefmt="%H:%M:%S")
    logging.getLogger("skfem").setLevel(logging.WARNING)
    logging.getLogger("flowfem").setLevel(logging.WARNING)
    t0 = time.perf_counter()
    cases = reproduce_cases(a.preset)
    for i, case in enumerate(cases, 1):
        cf = case.field(force=a.force)  # no clearance voxels: only the bead rule reads them
        log.info("field %d of %d: %r", i, len(cases), cf)
    log.info("%d fields in %.0f s", len(cases), time.perf_counter() - t0)


if __name__ == "__main__":
    main()
