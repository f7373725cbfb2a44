"""Contacts with a FEM field's own walls: posts, floor and ceiling of a meshed post array."""

import numpy as np
import pytest

from flowfem.geometry import UM, post_array
from flowfem.mesh import MeshSizes, build_mesh
from flowfem.stokes import solve_stokes
from tracker import Cells, CellShape, Physics, simulate
from tracker.beads import BeadModel
from tracker.quaternion import rotation_matrix
from tracker.shape_projection import spheroid_gaps


@pytest.fixture(scope="module")
def posts_field():
    lay = post_array(
        n_rows=2, n_posts=2, height=6 * UM, inlet_length=12 * UM, outlet_length=12 * UM
    )
    return lay, solve_stokes(
        build_mesh(lay, MeshSizes(h_max=3 * UM)), flow_rate=0.02e-9 / 60
    ).field()


@pytest.mark.parametrize("rule", ["beads", "spheroid"])
def test_cells_never_enter_posts_or_floor(posts_field, rule):
    """What the walls see stays out of them: every bead (bead rule), or the spheroid (the
    exact gap, and a sample of its surface by flowfem's own wall distance)."""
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
        wall_shape=rule,
        save_every=2.5e-4,
        physics=Physics(g=(0, 0, -200.0)),
    )
    assert set(res.status_names) <= {"done", "exited"}
    assert res.stats["contact_steps_lying"] + res.stats["contact_steps_standing"] > 0
    bm = BeadModel(shape)
    ok = np.isfinite(res.position[..., 0])
    X, Q = res.position[ok], res.quaternion[ok]
    L = lay.bbox()[2]
    if rule == "beads":
        body, r = bm.body_positions(), bm.bead_radius
    else:  # a 12 x 12 sample of the surface (its clearance is >= the exact gap)
        nu, sg = np.meshgrid(np.linspace(-np.pi / 2, np.pi / 2, 12), np.linspace(0, 2 * np.pi, 12))
        body = np.stack(
            [
                shape.a * np.cos(nu) * np.cos(sg),
                shape.b * np.sin(nu),
                shape.a * np.cos(nu) * np.sin(sg),
            ],
            -1,
        ).reshape(-1, 3)
        r = 0.0
        inside = (X[:, 0] > shape.b) & (X[:, 0] < L - shape.b)
        g = spheroid_gaps(X[inside], Q[inside], field, shape)
        assert np.nanmin(g) >= -1e-3 * shape.a
    pts = X[:, None, :] + np.einsum("kj,nji->nki", body, rotation_matrix(Q))
    pts = pts.reshape(-1, 3)
    pts = pts[(pts[:, 0] > 0) & (pts[:, 0] < L)]  # beyond the ports is not a wall
    d, _, _ = field.wall_distance(pts, signed=True)
    assert d.min() - r >= -1e-3 * shape.a


def test_exit_status_names_the_port(posts_field):
    """Cells carried through the array leave through the outlet: status ``exited`` with the
    port named; a cell sinking through the floor without walls is ``outside`` (not a port)."""
    lay, field = posts_field
    _, _, L, W = lay.bbox()
    x = np.array([[4 * UM, 0.5 * W, 3 * UM], [4 * UM, 0.5 * W + 2 * UM, 3 * UM]])
    cells = Cells(x, np.array([[1.0, 0, 0], [0, 1.0, 0]]), CellShape(beta=2.0))
    u_mean = 0.02e-9 / 60 / (W * lay.height)
    res = simulate(field, cells, 20 * L / u_mean, rtol=1e-5, walls="field", physics=Physics.none())
    assert res.status_names == ["exited", "exited"]
    assert res.exit_port == ["outlet", "outlet"]
    assert np.all(res.final_position[:, 0] > L - 2 * UM)
    sink = simulate(
        field, cells, 20 * L / u_mean, rtol=1e-5, physics=Physics(g=(0, 0, -1e6))
    )  # no walls: nothing stops it, it leaves through the floor
    assert sink.status_names == ["outside", "outside"] and sink.exit_port == [None, None]
    assert np.all(sink.final_position[:, 2] < 0.5 * UM)


def test_clearance_voxels_bound_the_wall_distance(posts_field):
    """The voxel bound that lets the wall projection skip exact queries never exceeds the
    exact signed distance (else a bead could be skipped while touching a wall)."""
    from flowfem.clearance import clearance_bound

    lay, field = posts_field
    vox, lo, invh = field.wall_clearance_args
    hi_, lo_ = field.bounds[1], field.bounds[0]
    rng = np.random.default_rng(3)
    x = lo_ + rng.random((4000, 3)) * (hi_ - lo_)
    d, _, _ = field.wall_distance(x, signed=True)
    lb = np.array([clearance_bound(vox, lo, invh, *p) for p in x])
    assert np.all(lb <= d + 1e-15)
    inside = d > 0
    assert np.mean(lb[inside] > 0) > 0.3  # and it is informative


def test_only_the_bead_rule_builds_the_clearance_voxels():
    """The spheroid rule never reads the voxels, so a run with it builds none (a one-voxel
    grid that knows nothing stands in); the bead rule builds them on first use."""
    lay = post_array(n_rows=1, n_posts=1, height=6 * UM, inlet_length=8 * UM, outlet_length=8 * UM)
    field = solve_stokes(build_mesh(lay, MeshSizes(h_max=3 * UM)), flow_rate=0.02e-9 / 60).field()
    cells = Cells.single(
        [4 * UM, 0.5 * lay.params["lateral_period"], 3 * UM], [1, 0, 0], CellShape()
    )
    assert field.wall_kernel(voxels=False).vox.shape == (1, 1, 1)
    simulate(field, cells, 0.002, walls="field", wall_shape="spheroid")
    assert field.wall_kernel(voxels=False).vox.shape == (1, 1, 1)
    simulate(field, cells, 0.002, walls="field", wall_shape="beads")
    assert field.wall_kernel(voxels=False).vox.size > 1  # built by the bead run, then kept
