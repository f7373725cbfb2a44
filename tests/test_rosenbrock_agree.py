"""The paper's Rosenbrock method (Numerical-Recipes type, ``ros_nr``) and RODAS4 give the
same trajectories in a FEM post array at tight tolerance (issue 6, acceptance 4)."""

import numpy as np
import pytest

from flowfem.geometry import UM, post_array
from flowfem.mesh import MeshSizes, build_mesh
from flowfem.stokes import solve_stokes
from tracker import Cells, CellShape, Fluid, Physics, simulate


@pytest.fixture(scope="module")
def posts():
    lay = post_array(
        n_rows=2, n_posts=2, height=6 * UM, inlet_length=12 * UM, outlet_length=12 * UM
    )
    return solve_stokes(build_mesh(lay, MeshSizes(h_max=3 * UM)), flow_rate=0.02e-9 / 60).field()


def _run(field, method, rtol, T):
    x = np.array([[4e-6, 12e-6, 3e-6], [4e-6, 11e-6, 2.5e-6], [4e-6, 13e-6, 3.5e-6]])
    cells = Cells(x, np.array([[1.0, 0.2, 0.1]] * 3), CellShape(beta=4.0))
    kw = dict(model="inertial", walls="field", physics=Physics.none(), save_every=T / 50)
    return simulate(field, cells, T, integrator=method, rtol=rtol, **kw)


def _diff(a, b):
    ok = np.isfinite(a.position[..., 0]) & np.isfinite(b.position[..., 0])
    dx = np.linalg.norm(a.position - b.position, axis=2)[ok].max()
    cos = np.clip(np.sum(a.orientation * b.orientation, axis=2)[ok], -1, 1)
    return dx, np.degrees(np.arccos(cos)).max(), ok


def test_ros_nr_and_rodas4_agree_at_tight_tolerance(posts):
    T = 0.01
    runs = {(m, r): _run(posts, m, r, T) for m in ("rodas4", "ros_nr") for r in (1e-6, 1e-9)}
    for r in runs.values():
        assert set(r.status_names) == {"exited"}
    dx6, da6, _ = _diff(runs["rodas4", 1e-6], runs["ros_nr", 1e-6])
    dx9, da9, ok = _diff(runs["rodas4", 1e-9], runs["ros_nr", 1e-9])
    assert ok.sum() >= 30  # states compared (the cells exit after about half the run)
    path = np.nanmax(
        np.linalg.norm(runs["rodas4", 1e-9].position - runs["rodas4", 1e-9].position[:, :1], axis=2)
    )
    # positions: within 10 x rtol of the path length (both errors are tolerance-proportional)
    assert dx9 < 10 * 1e-9 * path, (dx9, path)
    assert dx9 < dx6 / 10  # and they converge together as the tolerance tightens
    # orientations: far below what Brownian rotation does over the run, sqrt(2 D_r T)
    d_r = CellShape(beta=4.0).rotational_diffusivities(Fluid())[0]
    assert da9 < 1e-2 * np.degrees(np.sqrt(2 * d_r * T)), da9
    assert da9 < da6
