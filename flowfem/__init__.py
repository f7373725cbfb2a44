"""Stokes flow in 2.5D microfluidic devices: geometry, meshes, Taylor-Hood solves, fields.

Importing the package installs :mod:`flowfem.numba_inliner` (a compile-time fix for numba's
inliner) before any of the project's kernels is compiled.
"""

from . import numba_inliner

numba_inliner.apply()
