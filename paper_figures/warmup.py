"""Compile the tracker's kernels for FEM fields on a small channel and for lattice fields on
a coarse lattice cell (seconds of meshing and solving), so that ``make reproduce`` can do it
on one core while the other solves the cases' fields (:mod:`paper_figures.fields`). numba
keeps the compiled kernels on disk; the figure scripts then load them.

Usage: ``python -m paper_figures.warmup``
"""

from __future__ import annotations

import time

import numpy as np

from cases import load_case
from flowfem.geometry import UM, straight_channel
from flowfem.mesh import MeshSizes, build_mesh
from flowfem.stokes import solve_stokes
from tracker import Cells, CellShape, Deposition, Physics, simulate


def main():
    t0 = time.perf_counter()
    lay = straight_channel(30 * UM, 8 * UM, 6 * UM, name="warmup_channel")
    field = solve_stokes(build_mesh(lay, MeshSizes(h_max=3 * UM)), flow_rate=1e-13).field()
    cells = Cells(np.array([[5e-6, 4e-6, 3e-6]]), np.array([[1.0, 0, 0]]), CellShape(beta=4.0))
    kw = dict(walls="field", physics=Physics.none(), deposition=Deposition())
    simulate(field, cells, 1e-3, rtol=1e-5, **kw)
    # the lattice designs (Brownian, Euler-Maruyama) and the tilt sweep's and the mesh
    # check's deterministic probes (Dormand-Prince), on a coarse cell of design A
    coarse = {"layout": {"rows": 2}, "mesh": {"h_max_um": 2.5, "h_obstacle_um": 1.25}}
    case = load_case("lattice_circular", overrides=coarse | {"track": {"t_end_s": 2e-3}})
    case.run(groups=["beta = 4"], count=1, progress=False, dt=2e-6)  # below its wall cap
    det = dict(integrator="dopri5", dt=None, rtol=1e-6, brownian=False)
    case.run(groups=["beta = 4"], count=1, progress=False, **det)
    print(f"tracker kernels for FEM and lattice fields ready in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
