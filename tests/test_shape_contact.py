"""Wall contact on the cell's true shape (tracker.shape_projection, wall_shape="spheroid").

- Non-penetration: 500 random approaches per wall type (a plane, a circular and an
  elliptical post, the wall triangles of a FEM post array and of a sieve's aperture): the
  cell is put into the wall by up to one guarded step (tracker.contacts.step_motion), in a
  random orientation and spin, and projected; its exact gap (tracker.spheroid_geometry,
  checked against an independent search in test_spheroid_geometry) must be >= -1e-4 a, and
  for FEM walls a sample of its surface must be clear by flowfem's own wall distance.
- Slits within 5 % of the cell's width: a wider cell never passes, at any spin and tilt; a
  narrower one passes when its orientation allows.
- Spin invariance: the trajectory of a cell spun about its own axis is unchanged.
"""

import numpy as np
import pytest
from helpers import small_sieve

from flowfem.errors import ParameterError
from flowfem.geometry import UM, post_array
from flowfem.mesh import MeshSizes, build_mesh
from flowfem.stokes import solve_stokes
from tracker import Cells, CellShape, Physics, simulate
from tracker.contacts import step_motion
from tracker.dynamics import OVERDAMPED, workspace
from tracker.flows import Uniform
from tracker.params import model_vector
from tracker.quaternion import quat_from_orientation, quat_multiply, rotation_matrix
from tracker.shape import Fluid
from tracker.shape_projection import resolve_spheroid, spheroid_rows
from tracker.spheroid_walls import wall_aux
from tracker.wall_projection import contact_workspace
from tracker.walls import CircularPost, EllipticalPost, PlaneWall, Walls

ROD = CellShape(a=0.5 * UM, beta=4.0)
TOL = 1e-4  # contact_tol, in units of a
N_APPROACH = 500


def _state(c, e, spin):
    q = quat_from_orientation(e)
    s = np.array([0.0, np.sin(spin / 2), 0.0, np.cos(spin / 2)])
    return np.concatenate([c, quat_multiply(q, s)])


def _rows(rec, aux, y, shape=ROD):
    """The contact rows of the cell in ``y`` (a fresh workspace, reach 1 um):
    ``(m, least gap, its row, workspace)``."""
    _, ib = workspace()
    ws = contact_workspace(32)
    m, worst, k = spheroid_rows(OVERDAMPED, y, rec, aux, shape.a, shape.b, 1 * UM, ib, ws)
    return m, worst, k, ws


def _gap(rec, aux, y, shape=ROD):
    """The exact least gap of the cell in ``y`` (a fresh workspace, reach 1 um)."""
    m, worst, _, _ = _rows(rec, aux, y, shape)
    return worst if m else np.inf


def _approaches(rec, box, rng, surface_check=None, shape=ROD):
    """``N_APPROACH`` random approaches: a pose clear of the walls by at most one step
    (``step_motion``; with ``surface_check``, its sampled surface in the fluid) is moved by
    one step (a random translation, mostly toward the nearest wall, and rotation, together
    moving no surface point further than a step); those that end in overlap are projected.
    A start is a random pose in ``box`` within 1 um of a wall, moved along its nearest
    wall's normal to a gap drawn uniformly in [0, step] (kept if its gap is then in that
    range: the walls may be curved or several). Returns the least gap after (units of a) and
    the least sampled clearance (or None)."""
    from tracker.steppers import exp_map

    aux = wall_aux(rec)
    P = model_vector(shape, Fluid(), Physics())
    cdrag = np.pi * shape.a * Fluid().viscosity
    lim = step_motion(shape)
    bmax = max(shape.a, shape.b)
    lo, hi = np.asarray(box[0]), np.asarray(box[1])
    after, sampled, tried = [], [], 0
    while len(after) < N_APPROACH:
        tried += 1
        assert tried < 100 * N_APPROACH, "the sampler finds no approaches"
        e = rng.normal(size=3)
        y = _state(lo + rng.random(3) * (hi - lo), e / np.linalg.norm(e), rng.uniform(0, 7))
        m, g0, k, ws = _rows(rec, aux, y, shape)
        if not (m and g0 >= 0.0):
            continue
        y[:3] += (rng.uniform(0.0, lim) - g0) * ws.cb[k, 1:4]
        m, g0, k, ws = _rows(rec, aux, y, shape)
        if not (m and 0.0 <= g0 <= lim):
            continue
        start = y.copy()
        f = rng.uniform(0.0, 1.0)  # the step's share of translation
        d = -ws.cb[k, 1:4] + 0.5 * rng.normal(size=3)
        y[:3] += f * lim * rng.uniform(0.5, 1.0) * d / np.linalg.norm(d)
        th = rng.normal(size=3)
        exp_map(y, (1 - f) * lim / bmax * rng.uniform(0.5, 1.0) * th / np.linalg.norm(th), 3)
        y[3:] /= np.linalg.norm(y[3:])
        if _gap(rec, aux, y, shape) >= -TOL * shape.a:
            continue
        if surface_check is not None and surface_check(start) < 0.0:  # a clear start only
            continue
        _, ib = workspace()
        resolve_spheroid(
            OVERDAMPED,
            y,
            P,
            rec,
            aux,
            TOL * shape.a,
            shape.a,
            shape.b,
            cdrag,
            ib,
            contact_workspace(32),
        )
        after.append(_gap(rec, aux, y, shape) / shape.a)
        if surface_check is not None:
            sampled.append(surface_check(y) / shape.a)
    return min(after), (min(sampled) if sampled else None)


def _surface_points(y, shape=ROD, n=24):
    nu, sg = np.meshgrid(np.linspace(-np.pi / 2, np.pi / 2, n), np.linspace(0, 2 * np.pi, n))
    body = np.stack(
        [
            shape.a * np.cos(nu) * np.cos(sg),
            shape.b * np.sin(nu),
            shape.a * np.cos(nu) * np.sin(sg),
        ],
        -1,
    ).reshape(-1, 3)
    return y[:3] + body @ rotation_matrix(y[3:7])


@pytest.mark.parametrize("wall", ["plane", "circle", "ellipse"])
def test_no_approach_penetrates_an_analytic_wall(wall):
    walls = {
        "plane": PlaneWall((0, 0, 0), (0.3, 0.2, 1.0)),
        "circle": CircularPost((0, 0), 4 * UM),
        "ellipse": EllipticalPost((0, 0), 5 * UM, 2 * UM, angle=0.4),
    }[wall]
    box = {
        "plane": ((-3 * UM, -3 * UM, -2 * UM), (3 * UM, 3 * UM, 2 * UM)),
        "circle": ((-7 * UM, -7 * UM, 0), (7 * UM, 7 * UM, 1e-9)),
        "ellipse": ((-8 * UM, -8 * UM, 0), (8 * UM, 8 * UM, 1e-9)),
    }[wall]
    worst, _ = _approaches(walls.kernel(), box, np.random.default_rng(1))
    assert worst >= -TOL


@pytest.fixture(scope="module")
def fem_fields():
    posts = post_array(
        n_rows=2, n_posts=2, height=6 * UM, inlet_length=12 * UM, outlet_length=12 * UM
    )
    sieve = small_sieve()
    out = {}
    for name, lay in (("posts", posts), ("sieve", sieve)):
        field = solve_stokes(build_mesh(lay, MeshSizes(h_max=4 * UM)), flow_rate=2e-13).field()
        out[name] = (lay, field)
    return out


@pytest.mark.parametrize("name", ["posts", "sieve"])
def test_no_approach_penetrates_fem_wall_triangles(fem_fields, name):
    lay, field = fem_fields[name]
    if name == "posts":
        cx, cy = lay.params["centres"][0]
        r = max(lay.params["post_radii"])
        box = ((cx - r - 2 * UM, cy - r - 2 * UM, 0), (cx + r + 2 * UM, cy + r + 2 * UM, 6 * UM))
    else:
        xa = lay.params["sieve_center"][0] + lay.params["aperture_offset"]
        ya = lay.params["sieve_center"][1]
        box = ((xa - 4 * UM, ya - 4 * UM, 0), (xa + 4 * UM, ya + 4 * UM, 10 * UM))

    def clearance(y):
        d, _, _ = field.wall_distance(_surface_points(y), signed=True)
        return d.min()

    worst, sampled = _approaches(field.wall_kernel(), box, np.random.default_rng(2), clearance)
    assert worst >= -TOL
    assert sampled >= -TOL  # a sample's least clearance is never below the true gap


@pytest.mark.parametrize("name", ["posts", "sieve"])
def test_a_cell_s_triangle_list_finds_the_rows_a_fresh_query_finds(fem_fields, name):
    """Queries that skip triangles by their wake bound (tracker.spheroid_walls, one
    workspace along a walk of small random moves and turns near the walls) return exactly
    the rows of a fresh query at every pose: the same number, gaps and normals."""
    from tracker.steppers import exp_map

    lay, field = fem_fields[name]
    rec = field.wall_kernel()
    aux = wall_aux(rec)
    rng = np.random.default_rng(7)
    reach = 0.2 * ROD.a
    lim = step_motion(ROD)
    bmax = max(ROD.a, ROD.b)
    compared = skipped_any = 0
    for _ in range(12):
        while True:  # a start near a wall
            e = rng.normal(size=3)
            lo, hi = np.array(lay.bbox()[:2] + (0.0,)), np.array(lay.bbox()[2:] + (lay.height,))
            y = _state(lo + rng.random(3) * (hi - lo), e / np.linalg.norm(e), rng.uniform(0, 7))
            if 0.0 <= _gap(rec, aux, y) <= 2 * reach:
                break
        _, ib = workspace()
        ws = contact_workspace(32)
        for _ in range(150):
            d = rng.normal(size=3)
            f = rng.random()
            y[:3] += f * 0.3 * lim * d / np.linalg.norm(d)
            th = rng.normal(size=3)
            exp_map(y, (1 - f) * 0.3 * lim / bmax * th / np.linalg.norm(th), 3)
            y[3:] /= np.linalg.norm(y[3:])
            m, _, _ = spheroid_rows(OVERDAMPED, y, rec, aux, ROD.a, ROD.b, reach, ib, ws)
            rows = ws.cb[:m].copy()
            _, ib2 = workspace()
            fresh = contact_workspace(32)
            m2, _, _ = spheroid_rows(OVERDAMPED, y, rec, aux, ROD.a, ROD.b, reach, ib2, fresh)
            assert m == m2
            a_, b_ = rows[np.argsort(rows[:, 0])], fresh.cb[:m2][np.argsort(fresh.cb[:m2, 0])]
            np.testing.assert_array_equal(a_[:, :4], b_[:, :4])
            compared += m
            n = max(ws.sn[0], 0)  # the next query will skip some listed triangles
            skipped_any += bool((ws.swake[:n] - ws.st[0] > reach).any())
    assert compared >= 300 and skipped_any > 0


def _slit(gap, R=4 * UM):
    """Two circular posts ``gap`` apart across y, and two planes through their centres
    that leave the slit as the only way downstream (x > 0)."""
    yc = gap / 2 + R
    return Walls(
        CircularPost((0, yc), R),
        CircularPost((0, -yc), R),
        PlaneWall((0, yc, 0), (0, -1, 0)),
        PlaneWall((0, -yc, 0), (0, 1, 0)),
    )


def _through(shape, gap, axes, spins, t_end=0.12, **kw):
    rng = np.random.default_rng(3)
    n = len(axes)
    x = np.column_stack([np.full(n, -6 * UM), rng.uniform(-0.3, 0.3, n) * UM, np.zeros(n)])
    res = simulate(
        Uniform((1e-4, 0, 0)),
        Cells(x, axes, shape, spins=spins),
        t_end,
        rtol=1e-6,
        walls=_slit(gap),
        **kw,
    )
    assert set(res.status_names) == {"done"}
    return res.final_position[:, 0]


def test_a_cell_wider_than_a_slit_never_passes_it_at_any_spin_or_tilt():
    rng = np.random.default_rng(4)
    n = 16
    axes = rng.normal(size=(n, 3))
    spins = np.tile(np.radians([0.0, 22.5, 45.0, 67.5]), n // 4)
    for shape in (ROD, CellShape(a=0.5 * UM, beta=1.0)):
        x = _through(shape, 0.95 * 2 * shape.a, axes, spins)
        assert x.max() < 0.0  # no centre reached the slit's narrowest section
        # the 32-bead envelope (0.87-0.94 um wide) slips through: the old rule fails here
        assert _through(shape, 0.95 * 2 * shape.a, axes, spins, wall_shape="beads").max() > 0


def test_a_narrower_cell_passes_when_its_orientation_allows():
    n = 8
    spins = np.radians(np.linspace(0, 90, n))
    rod = _through(ROD, 1.05 * 2 * ROD.a, np.tile([1.0, 0, 0], (n, 1)), spins)
    sphere = _through(
        CellShape(a=0.5 * UM, beta=1.0),
        1.05 * 1 * UM,
        np.random.default_rng(5).normal(size=(n, 3)),
        spins,
    )
    assert rod.min() > 4 * UM and sphere.min() > 4 * UM


@pytest.mark.parametrize("integrator", ["rk4", "dopri5"])
def test_spinning_a_cell_about_its_axis_does_not_change_its_path(integrator):
    """Deterministic, with walls: a rod driven along a slit's post into contact."""
    axes = np.tile([0.6, 0.7, 0.2], (3, 1))
    x = np.tile([-6 * UM, 1.0 * UM, 0.0], (3, 1))
    kw = dict(dt=2e-4) if integrator == "rk4" else dict(rtol=1e-12)
    out = []
    for spin in (0.0, 0.7, 2.1):
        res = simulate(
            Uniform((1e-4, 0, 0)),
            Cells(x[:1], axes[:1], ROD, spins=[spin]),
            0.1,
            integrator=integrator,
            walls=_slit(1.3 * UM),
            save_every=0.01,
            **kw,
        )
        assert res.stats["contact_steps_lying"] + res.stats["contact_steps_standing"] > 0
        out.append((res.position[0], res.orientation[0]))
    scale = np.abs(out[0][0]).max()
    for pos, ori in out[1:]:
        assert np.abs(pos - out[0][0]).max() <= 1e-9 * scale
        assert np.abs(ori - out[0][1]).max() <= 1e-9


def test_the_fixed_step_guard_sees_the_whole_device_and_the_rotation(fem_fields):
    """A linear field ``u = A x`` on the post array's P2 nodes (interpolated exactly):
    the device's largest gradient is ``|A|_F`` at every point, its largest speed that of the
    farthest node; a fixed step beyond the cap is sized by the motion rule (the bead rule
    refuses it), and a turning rod's fixed steps are shortened where they would carry it into
    a wall (tracker.step_guard)."""
    from flowfem.field import FlowField
    from tracker.step_guard import device_speeds, fixed_step_cap, turning_speed

    _, field = fem_fields["posts"]
    arr = field.arrays()
    V, T, N = arr["vertices"], arr["tets"], arr["elem_nodes"]
    X = np.zeros((int(N.max()) + 1, 3))
    X[N[:, :4]] = V[T]
    for m, (p, q) in enumerate(((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))):
        X[N[:, 4 + m]] = 0.5 * (V[T[:, p]] + V[T[:, q]])
    A = np.array([[10.0, -40.0, 5.0], [70.0, -10.0, 0.0], [0.0, 20.0, 0.0]])
    lin = FlowField(
        V,
        T,
        N,
        X @ A.T,
        np.zeros(len(V)),
        wall_facets=arr["wall_facets"],
        wall_groups=arr["wall_groups"],
        wall_names=arr["wall_names"],
    )
    U, G = device_speeds(lin)
    assert U == pytest.approx(np.linalg.norm(X @ A.T, axis=1).max(), rel=1e-15)
    assert G == pytest.approx(np.linalg.norm(A), rel=1e-9)
    lim = step_motion(ROD)
    lam = (ROD.beta**2 - 1) / (ROD.beta**2 + 1)
    lever = (ROD.b**2 - ROD.a**2) / ROD.b
    assert turning_speed(ROD, G) == pytest.approx(lever * (1 + lam) * G)
    sphere = CellShape(a=0.5 * UM, beta=1.0)  # a turning sphere moves no surface
    assert turning_speed(sphere, G) == 0.0
    assert fixed_step_cap(ROD, lim, U, G) == pytest.approx(lim / U)
    # beyond it the true-shape rule sizes the steps by their motion (the driver checks every
    # step's; tests/test_lattice_design_walls.py), the bead rule, which does not, refuses it
    cells = Cells([[20 * UM, 12 * UM, 3 * UM]], [[1.0, 0, 0]], ROD)
    h = fixed_step_cap(ROD, lim, U, G)
    simulate(lin, cells, 10 * h, integrator="rk4", dt=3 * h, walls="field")
    with pytest.raises(ParameterError, match="dt"):
        simulate(lin, cells, 99 * h, integrator="rk4", dt=50 * h, walls="field", wall_shape="beads")
    simulate(
        field,
        cells,
        1e-4,
        integrator="rk4",
        dt=0.99 * fixed_step_cap(ROD, lim, *device_speeds(field)),
        walls="field",
    )


def test_constrained_rates_make_the_contact_error_follow_the_tolerance():
    """A rod driven past a post (its tip hits the post, it slides round): with the
    constrained rates the lateral position converges as rtol falls (the frozen rows' error
    estimate holds the step), the split projection keeps the motion rule's step whatever
    rtol (for comparison; docs/charts/shape_contact.md charts both)."""
    walls = Walls(CircularPost((0, 0), 3 * UM))
    cells = Cells([[-8 * UM, 0.6 * UM, 0.0]], [[0.9, 0.3, 0.3]], ROD)

    def y(rtol, ci):
        res = simulate(
            Uniform((1e-4, 0, 0)), cells, 0.16, rtol=rtol, walls=walls,
            contact_integration=ci, save_every=0.16,
        )  # fmt: skip
        return res.final_position[0, 1], res.stats["accepted"]

    ref, _ = y(1e-10, "constrained")
    e4, e6, e8 = (abs(y(r, "constrained")[0] - ref) for r in (1e-4, 1e-6, 1e-8))
    # once the error estimate holds the step (below rtol ~1e-5 here; above, the motion rule
    # does) the error is O(h), h ~ rtol^(1/2): a factor 10 per two decades; the reference's
    # own error (rtol 1e-10) is ~ e8 / 10
    assert e6 < e4 and e8 < e6 / 3
    assert e8 < 1e-3 * UM  # issue 15's target at rtol 1e-8
    split = {y(r, "split") for r in (1e-4, 1e-6)}
    assert len(split) == 1  # the split rule's step is the motion rule's, whatever rtol
