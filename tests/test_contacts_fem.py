"""Contacts with a FEM field's own walls: posts, floor and ceiling of a meshed post array."""

import numpy as np
import pytest

from flowfem.geometry import UM, post_array
from flowfem.mesh import MeshSizes, build_mesh
from flowfem.stokes import solve_stokes
from tracker import Cells, CellShape, Physics, simulate
from tracker.beads import BeadModel
from tracker.quaternion import rotation_matrix


@pytest.fixture(scope="module")
def posts_field():
    lay = post_array(
        n_rows=2, n_posts=2, height=6 * UM, inlet_length=12 * UM, outlet_length=12 * UM
    )
    return lay, solve_stokes(
        build_mesh(lay, MeshSizes(h_max=3 * UM)), flow_rate=0.02e-9 / 60
    ).field()


def test_cells_never_enter_posts_or_floor(posts_field):
    lay, field = posts_field
    rng = np.random.default_rng(7)
    n = 24
    shape = CellShape(beta=4.0)
    W = lay.params["n_posts"] * lay.params["lateral_period"]
    x = np.column_stack(
        [
            rng.uniform(3, 8, n) * UM,
            rng.uniform(3 * UM, W - 3 * UM, n),
            rng.uniform(1.5, 4.5, n) * UM,
        ]
    )
    cells = Cells(x, rng.normal(size=(n, 3)), shape)
    res = simulate(
        field,
        cells,
        0.05,
        rtol=1e-5,
        walls="field",
        save_every=2.5e-4,
        physics=Physics(g=(0, 0, -200.0)),
    )
    assert set(res.status_names) <= {"done", "outside"}
    assert res.stats["contact_steps_lying"] + res.stats["contact_steps_standing"] > 0
    bm = BeadModel(shape)
    body = bm.body_positions()
    ok = np.isfinite(res.position[..., 0])
    X, Q = res.position[ok], res.quaternion[ok]
    beads = X[:, None, :] + np.einsum("kj,nji->nki", body, rotation_matrix(Q))
    beads = beads.reshape(-1, 3)
    L = lay.bbox()[2]
    beads = beads[(beads[:, 0] > 0) & (beads[:, 0] < L)]  # beyond the ports is not a wall
    d, _, _ = field.wall_distance(beads, signed=True)
    assert d.min() - bm.bead_radius >= -1e-3 * shape.a
