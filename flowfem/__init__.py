"""Stokes flow in 2.5D microfluidic devices: geometry, meshes, Taylor-Hood solves, fields.

Importing the package installs two compile-time fixes for numba, :mod:`flowfem.numba_inliner`
(the inliner's copies) and :mod:`flowfem.numba_flags` (the compiler flags' hash and
comparison), before any of the project's kernels is compiled.
"""

from . import numba_flags, numba_inliner

numba_inliner.apply()
numba_flags.apply()
