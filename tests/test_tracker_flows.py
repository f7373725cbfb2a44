"""The tracker in analytic flows, in a flowfem FEM field, and through scipy's backends."""

import math

import numpy as np
import pytest

from flowfem.errors import ParameterError
from flowfem.geometry import UM, straight_channel
from flowfem.mesh import build_mesh
from flowfem.stokes import solve_stokes
from tracker import Cells, CellShape, Physics, simulate
from tracker.flows import DuctFlow, PlanePoiseuille, SimpleShear

W, H, L, Q = 80 * UM, 20 * UM, 200 * UM, 0.1e-9 / 60


class PythonOnlyFlow:
    """A flow known only through velocity/gradient (no compiled kernel)."""

    def __init__(self, inner):
        self.inner = inner

    def velocity(self, points):
        return self.inner.velocity(points)

    def gradient(self, points):
        return self.inner.gradient(points)


@pytest.fixture(scope="module")
def duct_field():
    return solve_stokes(build_mesh(straight_channel(L, W, H)), flow_rate=Q).field()


def test_fem_field_trajectory_matches_duct_series(duct_field):
    """Through the FEM duct (default mesh: velocity L2 error 0.3 %, gradient RMS error ~1 %)
    a rod follows the series solution's trajectory to the field's accuracy."""
    shape = CellShape(beta=2.0)
    x0 = np.array([[20 * UM, 30 * UM, 6 * UM], [20 * UM, 55 * UM, 12 * UM]])
    p0 = np.array([[1.0, 0.3, 0.2], [0.2, 1.0, -0.4]])
    cells = Cells(x0, p0, shape)
    kw = dict(t_end=0.08, physics=Physics.none(), rtol=1e-8, save_every=0.01)
    fem = simulate(duct_field, cells, **kw)
    ana = simulate(DuctFlow(Q, W, H), cells, **kw)
    assert np.all(fem.status == 1) and np.all(ana.status == 1)
    travel = np.linalg.norm(ana.position[:, -1] - x0, axis=1)
    assert np.all(travel > 50 * UM)
    dx = np.linalg.norm(fem.position[:, -1] - ana.position[:, -1], axis=1)
    assert np.all(dx / travel < 5e-3)
    ang = np.arccos(np.clip(np.sum(fem.orientation[:, -1] * ana.orientation[:, -1], axis=1), -1, 1))
    turned = np.arccos(
        np.clip(
            np.sum(ana.orientation[:, -1] * p0 / np.linalg.norm(p0, axis=1, keepdims=True), axis=1),
            -1,
            1,
        )
    )
    assert np.all(ang <= 0.05 * turned + 1e-3)


@pytest.mark.parametrize(
    "kw",
    [
        {},
        # the inertial model's steps collapsed against the outlet ('step_underflow' at the
        # sieve case's outlet): a collapse against the boundary is an exit
        {"model": "inertial", "walls": "field", "physics": Physics()},
    ],
)
def test_cell_leaving_the_field_is_flagged(duct_field, kw):
    """A cell carried to the outlet stops with status 'exited' (port named) and keeps its
    trajectory."""
    cells = Cells.single((150 * UM, 40 * UM, 10 * UM), (1, 0, 0), CellShape())
    kw = {"physics": Physics.none()} | kw
    res = simulate(duct_field, cells, 1.0, rtol=1e-6, save_every=0.01, **kw)
    assert res.status_names == ["exited"] and res.exit_port == ["outlet"]
    assert res.final_position[0, 0] > 195 * UM  # its last point inside, at the outlet
    assert 0 < res.t_final[0] < 1.0
    assert "left through a port" in res.summary()


@pytest.mark.parametrize("method", ["radau", "lsoda", "bdf"])
def test_scipy_backends_agree_with_rodas4(method):
    shape = CellShape(beta=4.0)
    T = 2 * math.pi * (4 + 0.25) / 100.0
    cells = Cells.single((0, 0, 0), (0.3, 0.5, 0.8), shape)
    kw = dict(t_end=T / 4, model="inertial", physics=Physics.none(), save_every=T / 4)
    ref = simulate(SimpleShear(100.0), cells, integrator="rodas4", rtol=1e-10, **kw)
    got = simulate(SimpleShear(100.0), cells, integrator=method, rtol=1e-8, **kw)
    assert got.status[0] == 1
    # LSODA/BDF lose ~1 rad over 10 periods at 1e-4 (measured when the references were
    # chosen); at 1e-8 over a quarter period they agree to ~1e-5
    assert np.linalg.norm(got.orientation[0, -1] - ref.orientation[0, -1]) < 1e-4


def test_generic_flow_objects_use_scipy():
    flow = PythonOnlyFlow(PlanePoiseuille(1e-3, 20e-6))
    cells = Cells.single((0, 0, 5e-6), (1, 0, 0), CellShape())
    res = simulate(flow, cells, 0.01, integrator="radau", physics=Physics.none(), rtol=1e-8)
    ref = simulate(PlanePoiseuille(1e-3, 20e-6), cells, 0.01, physics=Physics.none())
    assert np.allclose(res.position[0, -1], ref.position[0, -1], rtol=1e-6, atol=1e-12)
    with pytest.raises(ParameterError, match="integrator"):
        simulate(flow, cells, 0.01, integrator="dopri5")
