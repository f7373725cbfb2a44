"""Case studies: one folder per case with a ``case.toml`` (schema: :mod:`cases.schema`).

Bundled: ``sieve_trap`` (paper Fig. 3), ``posts_circular``, ``posts_oval_tilted``,
``posts_oval_rotated`` (paper Fig. 4 A-C), ``lattice_circular``, ``lattice_oval_tilted``,
``lattice_oval_rotated`` (the same designs as infinite lattices: one periodic cell,
:mod:`cases.lattice_case`) and ``drawn_posts`` (a mask drawing). Each case file documents the
dimensions the paper does not give and why the value was chosen.
"""

from .case import Case, GroupRun, case_path, concat_results, load_case

__all__ = ["Case", "GroupRun", "case_path", "concat_results", "load_case"]
