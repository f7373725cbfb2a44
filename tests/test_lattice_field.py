"""The flow of an infinite post lattice from one periodic cell (flowfem.lattice_field), and
cells tracked through it (issue 16)."""

import numpy as np
import pytest

from flowfem.errors import ParameterError
from flowfem.geometry import UM
from flowfem.geometry.shapes import Circle
from flowfem.lattice import LatticeCell, circular_post_cell
from flowfem.lattice_field import LatticeField, lattice_field
from flowfem.lattice_mesh import build_lattice_mesh
from flowfem.periodic_stokes import solve_lattice
from flowfem.walls import WallIndex
from tracker import Cells, CellShape, Physics, simulate
from tracker.flow_protocol import evaluate_record
from tracker.shape_projection import spheroid_gaps

U0 = 200e-6  # mean (superficial) speed, m/s
# Fixed steps (RK4): no error norm, whose relative part rtol |x| would make the adaptive
# methods' steps depend on the distance from the origin, so a path moved by a lattice vector
# is the same path to round-off. dt: 5e-5 s, within the wall rule for every shape here
# (tracker.step_guard.fixed_step_cap; the rod's, 6.25e-8 m at the lattice's largest speed, is
# the least; beyond it the driver would shorten the steps where the cells move fast).
DT = 5e-5
ROWS = 100
TRACK = ROWS + 4  # the second cell of a group starts 3 rows downstream


def _solve(cell, tmp, **sizes):
    lm = build_lattice_mesh(cell, cache_dir=tmp, **sizes)
    return solve_lattice(lm, mean_velocity=U0, solver="amg")


@pytest.fixture(scope="module")
def lattice(tmp_path_factory):
    cell = circular_post_cell(post_diameter=8 * UM, gap=4 * UM, row_shift=0.1, height=10 * UM)
    sol = _solve(cell, tmp_path_factory.mktemp("lattice"), h_post=1.0 * UM, h_max=2.5 * UM)
    return lattice_field(sol, rows=ROWS)


def _face_points(cell, rng, n, face):
    """Points on the cell face ``s1 = 1/2`` (face 1) or ``s2 = 1/2`` (face 2)."""
    s, z = rng.uniform(-0.5, 0.5, n), rng.uniform(0, cell.height, n)
    s1, s2 = (np.full(n, 0.5), s) if face == 1 else (s, np.full(n, 0.5))
    xy = s1[:, None] * cell.a1 + s2[:, None] * cell.a2
    return np.column_stack([xy, z])


@pytest.mark.parametrize("face", [1, 2])
def test_velocity_continuous_across_the_cell_faces(lattice, face):
    """Approached from both sides of a face (two ends of the cell mesh after wrapping), the
    velocity differs by no more than the gradient allows over the distance: the DOFs of the
    two faces are tied, so there is no jump."""
    cell = lattice.cell
    p = _face_points(cell, np.random.default_rng(face), 400, face)
    normal = np.array([1.0, 0, 0]) if face == 1 else np.array([0, 1.0, 0])
    delta = 1e-11
    ua, ub = lattice.velocity(p - delta * normal), lattice.velocity(p + delta * normal)
    ok = np.isfinite(ua[:, 0]) & np.isfinite(ub[:, 0])
    assert ok.sum() > 300
    w_a, off_a = lattice.wrap(p - delta * normal)
    w_b, off_b = lattice.wrap(p + delta * normal)
    assert np.all(np.any(off_a != off_b, axis=1))  # the two sides wrap to opposite faces
    gmax = np.abs(lattice.gradient(p[ok] - delta * normal)).max()
    jump = np.abs(ua[ok] - ub[ok]).max()
    assert jump <= 2 * delta * 3 * gmax + 1e-12 * U0


def test_values_are_periodic_and_the_record_matches(lattice):
    cell = lattice.cell
    rng = np.random.default_rng(3)
    p = np.column_stack(
        [
            rng.uniform(-6, 60, 2000) * UM,
            rng.uniform(-30, 30, 2000) * UM,
            rng.uniform(0, 10, 2000) * UM,
        ]
    )
    u = lattice.velocity(p)
    shift = 7 * cell.a1 - 3 * cell.a2
    u2 = lattice.velocity(p + [shift[0], shift[1], 0.0])
    ok = np.isfinite(u[:, 0])
    assert 0.5 < ok.mean() < 0.9  # the post fills 35 % of the plane
    assert np.array_equal(ok, np.isfinite(u2[:, 0]))
    assert np.abs(u2[ok] - u[ok]).max() <= 1e-12 * U0
    uc, gc, inside = evaluate_record(lattice.kernel(), p)
    assert np.array_equal(inside, ok)
    assert np.abs(uc[ok] - u[ok]).max() <= 1e-12 * U0
    g = lattice.gradient(p)
    assert np.abs(gc[ok] - g[ok]).max() <= 1e-9 * np.abs(g[ok]).max()
    beyond = np.array([[(ROWS - 0.5) * cell.row_period + 1e-9, 0.0, 5 * UM]])
    assert not evaluate_record(lattice.kernel(), beyond)[2][0]
    assert np.isnan(lattice.velocity(beyond)).all()


def test_wall_distance_sees_the_neighbours_posts(tmp_path):
    """An off-centre post: near the cell's left face the nearest wall is the image of the
    post of the cell on the left. The lattice's distances equal a brute-force search over the
    5 x 5 images of the cell's wall triangles, and the analytic distance to the circle within
    the polygon's chord error."""
    r, cx = 3 * UM, 2 * UM
    cell = LatticeCell(12 * UM, 12 * UM, 0.1, 8 * UM, Circle(cx, 0.0, r))
    sol = _solve(cell, tmp_path, h_post=1.0 * UM, h_max=2.5 * UM)
    lat = lattice_field(sol)
    rng = np.random.default_rng(5)
    n = 3000
    p = np.column_stack(
        [rng.uniform(-6, 6, n) * UM, rng.uniform(-20, 20, n) * UM, rng.uniform(2, 6, n) * UM]
    )
    d, nrm, _ = lat.wall_distance(p, signed=True)
    tp, tn = sol.field().wall_kernel_args[:2]
    images = [i * cell.a1 + j * cell.a2 for i in range(-2, 3) for j in range(-2, 3)]
    big = WallIndex.from_triangles(
        np.concatenate([tp + [s[0], s[1], 0.0] for s in images]), np.tile(tn, (len(images), 1))
    )
    w, _ = cell.wrap(p)
    d_ref = big.query(np.ascontiguousarray(w))[0]
    assert np.abs(np.abs(d) - d_ref).max() <= 1e-15
    # analytic: the nearest circle image, floor, ceiling
    c = np.array([[cx + s[0], s[1]] for s in images])
    dc = np.min(np.hypot(w[:, None, 0] - c[None, :, 0], w[:, None, 1] - c[None, :, 1]), axis=1) - r
    d_exact = np.minimum(dc, np.minimum(w[:, 2], cell.height - w[:, 2]))
    h_edge = np.linalg.norm(tp[:, 1] - tp[:, 0], axis=1).max()
    sagitta = h_edge**2 / (8 * r)
    assert np.abs(d - d_exact).max() <= sagitta
    image_nearer = dc < np.hypot(w[:, 0] - cx, w[:, 1]) - r - 0.5 * UM
    assert image_nearer.sum() > 100  # the check covers points whose nearest post is an image


def test_bad_input_is_named(lattice):
    with pytest.raises(ParameterError, match="rows"):
        lattice.tracked(0)
    with pytest.raises(ParameterError, match="cell"):
        LatticeField(lattice.cell_field, "cell")
    tall = LatticeCell(12 * UM, 12 * UM, 0.1, 30 * UM, Circle(0, 0, 4 * UM))
    with pytest.raises(ParameterError, match="height"):
        LatticeField(lattice.cell_field, tall)


def _gaps(res, shape, lattice):
    """Exact gaps of the saved states to the lattice's walls (what the walls see: the
    spheroid), the cell's own post and its neighbours' images."""
    g = spheroid_gaps(res.position, res.quaternion, lattice, shape)
    return g[np.isfinite(g)]


@pytest.fixture(scope="module")
def tracked(lattice):
    """A big sphere (bumps), a small one (zigzags) and a rod, 100 rows, walls on."""
    out = {}
    row = lattice.cell.row_period
    for label, shape, y in (
        ("big", CellShape(a=1.5 * UM, beta=1.0), -2.0 * UM),
        ("small", CellShape(a=0.4 * UM, beta=1.0), -3.0 * UM),
        ("rod", CellShape(a=0.5 * UM, beta=4.0), 4.0 * UM),
    ):
        x0 = np.array([[-0.5 * row, y, 5 * UM], [-0.5 * row + 3 * row, y + 7 * UM, 5 * UM]])
        cells = Cells(x0, np.tile([1.0, 0.0, 0.0], (2, 1)), shape, flow_scale=(3 * U0, 400.0))
        res = simulate(
            lattice.tracked(TRACK),
            cells,
            ROWS * row / U0 * 3,
            integrator="rk4",
            dt=DT,
            walls="field",
            save_every=row / U0 / 20,
            physics=Physics(gravity=False, pressure_gradient=False),
        )
        out[label] = (shape, res)
    return out


def test_cells_cross_100_rows_without_jumps(lattice, tracked):
    lattice = lattice.tracked(TRACK)  # as tracked
    for label, (shape, res) in tracked.items():
        assert list(res.status_names) == ["exited", "exited"], label
        assert res.exit_port == ["outlet", "outlet"]
        for c in range(2):
            ok = np.isfinite(res.position[c, :, 0])
            x = res.position[c, ok]
            rows = lattice.rows_crossed(x)
            assert rows.max() - rows.min() >= ROWS
            # positions are unfolded: consecutive saves move no further than the fastest cell
            dt = res.t[1] - res.t[0]
            vmax = np.linalg.norm(res.velocity[c, ok], axis=1).max()
            assert np.linalg.norm(np.diff(x, axis=0), axis=1).max() <= vmax * dt * 1.01
            # the fluid velocity along the path is Lipschitz across every wrap of the cell
            u = lattice.velocity(x)
            wraps = np.flatnonzero(np.any(np.diff(lattice.wrap(x)[1], axis=0) != 0, axis=1))
            assert len(wraps) >= ROWS
            # (a Lipschitz bound: the largest gradient seen along the path, with a factor 2
            # for the sampling; the face test above is the sharp check of the tying)
            lip = np.linalg.norm(lattice.gradient(x), axis=(1, 2)).max()
            du = np.linalg.norm(u[wraps + 1] - u[wraps], axis=1)
            dx = np.linalg.norm(x[wraps + 1] - x[wraps], axis=1)
            assert np.all(du <= 2 * lip * dx)
        assert _gaps(res, shape, lattice).min() >= -1e-4 * shape.a  # contact_tol
    assert tracked["big"][1].stats["contact_steps_lying"] > 0  # the big sphere rides the posts


def test_bumping_and_zigzag_modes(lattice, tracked):
    """Davis's critical diameter is 1.85 um here (G = 4 um, eps = 0.1): a 3 um sphere bumps
    (one eps lambda per row), a 0.8 um sphere zigzags (no net displacement over whole
    shift periods)."""
    cell = lattice.cell
    for label, want in (("big", 1.0), ("small", 0.0)):
        res = tracked[label][1]
        for c in range(2):
            ok = np.isfinite(res.position[c, :, 0])
            x = res.position[c, ok]
            s1 = x[:, 0] / cell.row_period
            # whole shift periods (10 rows) after the first period (lock-in)
            a = np.argmax(s1 >= 10.5 + (3 if c else 0))
            b = np.argmax(s1 >= 90.5)
            frac = lattice.bump_fraction(x[a : a + 1], x[b : b + 1])[0]
            assert abs(frac - want) < 0.05, (label, c, frac)


def test_a_lattice_translation_gives_the_same_path(lattice, tracked):
    """The big sphere started again one lattice vector ``2 a1 + a2`` away follows the same
    path moved by that vector, through its contacts with posts that are now wrapped from
    other cells, to round-off: at most (steps x machine epsilon x |x|)."""
    cell = lattice.cell
    shape, res = tracked["big"]
    shift = np.r_[2 * cell.a1 + cell.a2, 0.0]
    cells = Cells(
        res.position[0, :1] + shift, np.array([[1.0, 0.0, 0.0]]), shape, flow_scale=(3 * U0, 400.0)
    )
    again = simulate(
        lattice.tracked(TRACK),
        cells,
        res.t[-1],
        integrator="rk4",
        dt=DT,
        walls="field",
        save_every=res.t[1] - res.t[0],
        physics=Physics(gravity=False, pressure_gradient=False),
    )
    assert again.stats["contact_steps_lying"] > 0
    a = res.position[0]
    b = again.position[0] - shift
    ok = np.isfinite(a[:, 0]) & np.isfinite(b[:, 0])
    assert ok.sum() > 0.9 * np.isfinite(a[:, 0]).sum()
    steps = again.stats["accepted"]
    assert np.abs(a[ok] - b[ok]).max() <= steps * np.finfo(float).eps * np.abs(a[ok]).max()


def test_the_cell_opens_in_paraview_with_the_lattice_wall_distance(lattice, tmp_path):
    import meshio

    lattice.to_vtu(tmp_path / "cell.vtu")
    m = meshio.read(tmp_path / "cell.vtu")
    assert m.cells[0].type == "tetra10"
    d = lattice.wall_distance(m.points)[0]
    assert np.allclose(m.point_data["wall_distance"], d, rtol=1e-6, atol=0)
    own = lattice.cell_field.wall_distance(m.points)[0]
    assert np.any(own > d + 0.1 * UM)  # near the faces the neighbours' posts are nearer
