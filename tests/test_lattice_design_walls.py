"""A lattice's designed walls (tracker.lattice_walls, ``walls="design"``): the closed-form
post and its images against the mesh's triangles, and fixed steps above the device's motion
bound sized by the motion rule (issue 16, acceptance 5)."""

import numpy as np
import pytest

from flowfem.errors import ParameterError
from flowfem.geometry import UM
from flowfem.geometry.shapes import Polygon
from flowfem.lattice import LatticeCell, circular_post_cell
from flowfem.lattice_field import lattice_field
from flowfem.lattice_mesh import build_lattice_mesh
from flowfem.periodic_stokes import solve_lattice
from tracker import Cells, CellShape, Physics, simulate
from tracker.contacts import step_motion
from tracker.lattice_walls import DesignWalls
from tracker.shape_projection import REACH, spheroid_gaps
from tracker.step_guard import device_speeds, fixed_step_cap

U0 = 200e-6  # mean speed (m/s)
ROD = CellShape(a=0.5 * UM, beta=4.0)
R_POST = 4 * UM


@pytest.fixture(scope="module")
def lattice(tmp_path_factory):
    cell = circular_post_cell(post_diameter=2 * R_POST, gap=4 * UM, row_shift=0.1, height=10 * UM)
    lm = build_lattice_mesh(
        cell, cache_dir=tmp_path_factory.mktemp("lat"), h_post=1.0 * UM, h_max=2.5 * UM
    )
    return lattice_field(solve_lattice(lm, mean_velocity=U0, solver="amg"), rows=12)


def _sagitta(lattice):
    """The largest distance between a post facet and the circle, ``c^2 / (8 R)`` with ``c``
    the longest chord a facet spans in the plane (its vertices lie on the circle; a vertical
    facet projects onto the chord between the two farthest apart)."""
    tp = lattice.cell_field.wall_kernel_args[0]
    post = np.abs(tp[:, :, 2] - tp[:, :1, 2]).max(axis=1) > 0  # the vertical (post) facets
    xy = tp[post][:, :, :2]
    c = np.linalg.norm(xy[:, [1, 2, 0]] - xy, axis=2).max()
    return c * c / (8 * R_POST)


def _points(cell, rng, n, margin=0.0):
    s = rng.uniform(-0.5, 0.5, (n, 2))
    xy = s[:, :1] * cell.a1 + s[:, 1:] * cell.a2
    shift = rng.integers(-40, 40, (n, 1)) * cell.a1 + rng.integers(-40, 40, (n, 1)) * cell.a2
    z = rng.uniform(margin, cell.height - margin, n)
    return np.column_stack([xy + shift, z])


def test_the_design_distance_is_the_circles_and_the_mesh_within_its_sagitta(lattice):
    """Points anywhere in the unfolded plane: the designed walls' distance is the least of
    the exact distances to the nearest post image (25 searched), floor and ceiling; the mesh's
    lies above it (its facets are chords inside the circle) by at most the sagitta."""
    cell = lattice.cell
    p = _points(cell, np.random.default_rng(3), 4000)
    d, nrm, _ = DesignWalls(lattice).wall_distance(p, signed=True)
    w, _ = cell.wrap(p)
    c = np.array([i * cell.a1 + j * cell.a2 for i in range(-2, 3) for j in range(-2, 3)])
    dc = np.hypot(w[:, None, 0] - c[None, :, 0], w[:, None, 1] - c[None, :, 1]).min(1) - R_POST
    exact = np.minimum(dc, np.minimum(w[:, 2], cell.height - w[:, 2]))
    np.testing.assert_allclose(d, exact, rtol=0, atol=1e-18)
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, rtol=1e-15)
    fluid = lattice.contains(p) & (d > 0)
    d_mesh = lattice.wall_distance(p[fluid], signed=True)[0]
    gap = d_mesh - d[fluid]
    assert gap.min() >= -1e-18 and gap.max() <= _sagitta(lattice) + 1e-18


def test_spheroid_gaps_bracket_the_meshs_and_repeat_under_lattice_translations(lattice):
    """Rods near the posts: the designed post contains the mesh's (its vertices lie on the
    circle), so the exact spheroid gap to it is below the mesh's and above it less the
    sagitta; a pose moved by lattice vectors (image posts, far rows) has the same gap."""
    cell = lattice.cell
    rng = np.random.default_rng(7)
    n = 20000
    X = _points(cell, rng, n, margin=2.5 * UM)
    w, _ = cell.wrap(X)
    near = np.abs(np.hypot(w[:, 0], w[:, 1]) - R_POST - 1.2 * UM) < 1.0 * UM
    X = X[near]
    Q = rng.normal(size=(len(X), 4))
    Q /= np.linalg.norm(Q, axis=1)[:, None]
    reach = REACH * ROD.a
    g_design = spheroid_gaps(X, Q, DesignWalls(lattice), ROD, reach=reach)
    g_mesh = spheroid_gaps(X, Q, lattice, ROD, reach=reach)
    both = np.isfinite(g_design) & np.isfinite(g_mesh) & (g_design >= 0) & (g_mesh < reach)
    assert both.sum() > 200
    diff = g_mesh[both] - g_design[both]
    assert diff.min() >= -1e-15 and diff.max() <= _sagitta(lattice) + 1e-15
    moved = X + np.r_[17 * cell.a1 - 9 * cell.a2, 0.0]
    g_moved = spheroid_gaps(moved, Q, DesignWalls(lattice), ROD, reach=reach)
    fin = np.isfinite(g_design)
    assert np.array_equal(fin, np.isfinite(g_moved))
    np.testing.assert_allclose(g_moved[fin], g_design[fin], rtol=0, atol=1e-17)


def test_brownian_rods_with_steps_above_the_bound_keep_out_and_are_shortened(lattice):
    """Brownian rods through 10 rows with the designed walls and a fixed step 10x the
    device's motion bound (simulate accepts it with the true-shape rule): no saved pose
    overlaps a wall by more than the contact tolerance, and the steps were shortened where the
    rods moved fast: every accepted step moved the centre by at most ``step_motion``, so the
    steps are at least the saved path's length over it, far more than t / dt."""
    lim = step_motion(ROD)
    U, _ = device_speeds(lattice)
    dt = 10 * fixed_step_cap(ROD, lim, U, 0.0)
    row = lattice.cell.row_period
    x0 = np.array([[-0.5 * row, y * UM, 5 * UM] for y in (1.0, 4.0, 7.0, 10.0)])
    cells = Cells(x0, np.tile([1.0, 0.0, 0.0], (4, 1)), ROD, flow_scale=(3 * U0, 400.0))
    t_end = 10 * row / U0
    res = simulate(
        lattice.tracked(10), cells, t_end, brownian=True, dt=dt, walls="design", seed=4,
        save_every=row / U0 / 200, physics=Physics(gravity=False, pressure_gradient=False),
    )  # fmt: skip
    assert res.status_names == ["exited"] * 4
    g = spheroid_gaps(res.position, res.quaternion, DesignWalls(lattice), ROD)
    assert np.nanmin(g) >= -1e-4 * ROD.a * (1 + 1e-9)
    path = np.nansum(np.linalg.norm(np.diff(res.position, axis=1), axis=2))
    accepted = res.stats["accepted"]
    assert accepted >= path / lim
    assert accepted > 3 * 4 * res.t_final.mean() / dt


def test_what_the_design_walls_cannot_honour_is_refused_by_name(lattice, tmp_path):
    cells = Cells([[-6 * UM, 4 * UM, 5 * UM]], [[1.0, 0, 0]], ROD)
    long_rod = Cells([[-6 * UM, 4 * UM, 5 * UM]], [[1.0, 0, 0]], CellShape(a=0.5 * UM, beta=24))
    with pytest.raises(ParameterError, match="walls.*eight neighbouring"):
        simulate(lattice, long_rod, 1e-3, walls="design")
    with pytest.raises(ParameterError, match="walls.*LatticeField"):
        simulate(lattice.cell_field, cells, 1e-3, walls="design")
    tri = Polygon(((-3 * UM, -3 * UM), (3 * UM, -3 * UM), (0.0, 3 * UM)))
    cell = LatticeCell(12 * UM, 12 * UM, 0.1, 10 * UM, tri)
    with pytest.raises(ParameterError, match="walls.*Polygon"):
        DesignWalls(lattice_field(solve_lattice(
            build_lattice_mesh(cell, cache_dir=tmp_path, h_post=1.5 * UM, h_max=3 * UM),
            mean_velocity=U0, solver="amg",
        )))  # fmt: skip
    # the bead rule checks no step's motion: a fixed step beyond its bound is refused
    lim = step_motion(ROD, "beads")
    with pytest.raises(ParameterError, match="dt"):
        simulate(
            lattice, cells, 1e-3, integrator="rk4", dt=100 * lim / U0, walls="design",
            wall_shape="beads",
        )  # fmt: skip
