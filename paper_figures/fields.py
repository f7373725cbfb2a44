"""Mesh and solve (or find in the cache) every field the figures and the report use.

``make reproduce`` runs this beside the figures that need no field (Fig. 1C, Fig. 2), so the
Stokes solves and the compilation of the tracker's kernels share the two cores.

Usage: ``python -m paper_figures.fields [--preset paper]``
"""

from __future__ import annotations

import argparse
import logging
import time

from paper_figures.sorting import all_cases

log = logging.getLogger("paper_figures.fields")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--preset", default=None)
    ap.add_argument("--force", action="store_true", help="rebuild even if cached")
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s", datefmt="%H:%M:%S")
    logging.getLogger("skfem").setLevel(logging.WARNING)
    logging.getLogger("flowfem").setLevel(logging.WARNING)
    t0 = time.perf_counter()
    cases = all_cases(a.preset)
    for i, case in enumerate(cases, 1):
        cf = case.field(force=a.force)
        log.info("field %d of %d: %r", i, len(cases), cf)
    log.info("%d fields in %.0f s", len(cases), time.perf_counter() - t0)


if __name__ == "__main__":
    main()
