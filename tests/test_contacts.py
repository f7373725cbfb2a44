"""Cells against walls: no penetration, settling to lying, standing/lying modes, bumping."""

import math
import zlib

import numpy as np
import pytest

from tracker import Cells, CellShape, Physics, simulate
from tracker.beads import BeadModel
from tracker.flows import Quiescent, Uniform
from tracker.shape_projection import spheroid_gaps
from tracker.walls import CircularPost, EllipticalPost, PlaneWall, Walls

UM = 1e-6
U = 1e-3  # m/s


def bead_gaps(res, shape, walls):
    """Signed gap (bead-surface to wall) of every bead at every saved state (m)."""
    g = BeadModel(shape).wall_gaps(res.position, res.quaternion, walls)
    return g[np.all(np.isfinite(g), axis=-1)]


def approaches(wall_name, n, rng):
    """n cells 0.5-3 um (surface) from the wall, moving towards it with random axes."""
    if wall_name == "plane":
        walls = Walls(PlaneWall((0, 0, 0), (0, 0, 1)))
        x = (
            np.column_stack(
                [rng.uniform(-5, 5, n), rng.uniform(-5, 5, n), rng.uniform(3.0, 5.5, n)]
            )
            * UM
        )
        flow = Uniform((0.3 * U, 0.0, -U))
    elif wall_name == "circle":
        walls = Walls(CircularPost((0, 0), 4 * UM))
        x = (
            np.column_stack([rng.uniform(-11, -7, n), rng.uniform(-4, 4, n), rng.uniform(0, 10, n)])
            * UM
        )
        flow = Uniform((U, 0.0, 0.0))
    else:
        walls = Walls(EllipticalPost((0, 0), 5 * UM, 2.5 * UM, 0.6))
        x = (
            np.column_stack([rng.uniform(-12, -8, n), rng.uniform(-4, 4, n), rng.uniform(0, 10, n)])
            * UM
        )
        flow = Uniform((U, 0.0, 0.0))
    return walls, flow, x, rng.normal(size=(n, 3))


@pytest.mark.parametrize("rule", ["beads", "spheroid"])
@pytest.mark.parametrize("model", ["overdamped", "inertial"])
@pytest.mark.parametrize("beta", [0.5, 1.0, 2.0, 4.0])
@pytest.mark.parametrize("wall_name", ["plane", "circle", "ellipse"])
def test_no_penetration(wall_name, beta, model, rule):
    """12 overdamped combinations x 780 + 12 inertial x 60 = 10,080 >= 1e4 seeded approaches
    per wall rule; the gaps of what the walls see (the beads, or the exact spheroid) are
    checked after every other step (overdamped) or every 1 % of the run."""
    # a fixed seed per combination (hash() of a str changes between processes)
    rng = np.random.default_rng([zlib.crc32(f"{wall_name}{beta}{model}".encode())])
    n = 780 if model == "overdamped" else 60  # the inertial model's steps are ~20x dearer
    walls, flow, x, p = approaches(wall_name, n, rng)
    shape = CellShape(beta=beta)
    t_end = 12 * UM / U
    kw = dict(physics=Physics.none(), walls=walls, wall_shape=rule)
    if model == "overdamped":
        res = simulate(
            flow,
            Cells(x, p, shape),
            t_end,
            integrator="euler",
            dt=t_end / 400,
            save_every=t_end / 200,
            **kw,
        )
    else:
        res = simulate(
            flow,
            Cells(x, p, shape),
            t_end,
            model="inertial",
            rtol=1e-6,
            save_every=t_end / 100,
            **kw,
        )
    assert np.all(res.status == 1)
    if rule == "beads":
        gaps = bead_gaps(res, shape, walls)
    else:
        gaps = spheroid_gaps(res.position, res.quaternion, walls, shape)
        gaps = gaps[np.isfinite(gaps)]
    assert gaps.min() >= -1e-3 * shape.a
    assert res.stats["contact_steps_lying"] + res.stats["contact_steps_standing"] > 0


def test_settling_cell_ends_lying_on_the_floor():
    shape = CellShape(beta=4.0)
    walls = Walls(PlaneWall((0, 0, 0), (0, 0, 1)))
    p0 = (math.cos(math.radians(30)), 0.0, -math.sin(math.radians(30)))
    cells = Cells.single((0, 0, 4 * UM), p0, shape)
    res = simulate(
        Quiescent(),
        cells,
        0.5,
        integrator="euler",
        dt=1e-4,
        physics=Physics(g=(0, 0, -2000.0)),
        walls=walls,
    )
    p = res.final_orientation[0]
    assert abs(math.degrees(math.asin(abs(p[2])))) < 1.0
    # it rests on its beads: the centre stands between r_b + a' cos(45) cos(11.25) (two beads
    # of a ring at +-45 degrees below) and a (one bead straight down), a' = a - r_b
    bm = BeadModel(shape)
    low = bm.bead_radius + (shape.a - bm.bead_radius) * math.cos(math.pi / 4) * math.cos(
        math.radians(11.25)
    )
    assert low * (1 - 1e-3) <= res.final_position[0, 2] <= shape.a * (1 + 1e-3)


def test_tip_first_stands_and_tilts_side_on_lies():
    shape = CellShape(beta=4.0)
    walls = Walls(PlaneWall((0, 0, 0), (0, 0, 1)))
    tilt = math.radians(5)
    cells = Cells.single((0, 0, 3 * UM), (math.sin(tilt), 0, -math.cos(tilt)), shape)
    res = simulate(
        Uniform((0, 0, -U)),
        cells,
        0.02,
        integrator="euler",
        dt=2e-5,
        physics=Physics.none(),
        walls=walls,
    )
    assert res.stats["contact_steps_standing"] > 0
    p = res.final_orientation[0]
    assert math.acos(abs(p[2])) > 3 * tilt  # the wall's push on the tip turned it over
    # the live per-save record: moving before it reaches the wall, then standing
    c = res.contact[0]
    assert c[0] == 0 and c[1] == 0 and 2 in c
    first = int(np.argmax(c > 0))
    tip_gap = res.position[0, first - 1, 2] - shape.b
    assert 0 < tip_gap < 2 * U * (res.t[1] - res.t[0])  # it touched in the following interval
    side = Cells.single((0, 0, 1.5 * UM), (1, 0, 0.02), shape)
    res = simulate(
        Uniform((U, 0, -0.2 * U)),
        side,
        0.01,
        integrator="euler",
        dt=2e-5,
        physics=Physics.none(),
        walls=walls,
    )
    assert res.stats["contact_steps_lying"] > 0 and res.stats["contact_steps_standing"] == 0
    assert set(np.unique(res.contact)) <= {0, 1} and res.in_contact[0, -1]


def test_sphere_bumps_around_a_post_by_its_radius():
    R = 4 * UM
    shape = CellShape(beta=1.0)
    walls = Walls(CircularPost((0, 0), R))
    y0 = np.array([0.5, 1.5, 2.5]) * UM  # streamlines that would hit the post
    x = np.column_stack([np.full(3, -10 * UM), y0, np.full(3, 5 * UM)])
    res = simulate(
        Uniform((U, 0, 0)),
        Cells(x, np.tile([1.0, 0, 0], (3, 1)), shape),
        0.02,
        integrator="euler",
        dt=2e-5,
        physics=Physics.none(),
        walls=walls,
    )
    y_final = res.final_position[:, 1]
    offset = y_final - R  # distance of the centre's new streamline from the post's side
    # the bead union reaches the sphere's surface along the bead directions only
    assert np.all((offset > 0.8 * shape.a) & (offset < 1.02 * shape.a)), offset / shape.a


def test_cell_is_trapped_in_a_constriction_narrower_than_itself():
    """Two posts leave a 0.6 um gap (the cell is 1 um thick): the cell stops there and is
    deposited; without the rule it stays held (status done) at the same place."""
    from tracker import Deposition

    R = 4 * UM
    walls = Walls(CircularPost((0, -R - 0.3 * UM), R), CircularPost((0, R + 0.3 * UM), R))
    shape = CellShape(beta=2.0)
    cells = Cells.single((-8 * UM, 0.0, 5 * UM), (1, 0, 0), shape)
    kw = dict(integrator="euler", dt=1e-5, physics=Physics.none(), walls=walls)
    res = simulate(
        Uniform((U, 0, 0)), cells, 0.05, deposition=Deposition(speed=1e-5, duration=2e-3), **kw
    )
    assert res.status_names == ["deposited"]
    x_dep = res.final_position[0]
    assert x_dep[0] < -0.5 * UM and res.t_final[0] < 0.05  # held upstream of the gap
    held = simulate(Uniform((U, 0, 0)), cells, 0.05, **kw)
    assert held.status_names == ["done"]
    # it wedges a little further (the bead union is not the smooth ellipsoid), then stops:
    # over the last 10 % of the run it moves less than 1 % of what the flow would carry it
    assert held.final_position[0, 0] < 0 and np.linalg.norm(held.final_position[0] - x_dep) < (
        0.5 * UM
    )
    x = held.position[0, :, 0]
    assert abs(x[-1] - x[-11]) < 0.01 * U * 0.005


@pytest.mark.parametrize("kw, name", [({"speed": 0.0}, "speed"), ({"duration": -1.0}, "duration")])
def test_bad_deposition_thresholds(kw, name):
    from flowfem.errors import ParameterError
    from tracker import Deposition

    with pytest.raises(ParameterError) as e:
        Deposition(**kw)
    assert name in str(e.value) and "must be" in str(e.value)


def test_second_cell_stops_behind_a_deposited_one():
    """The first cell is deposited in the constriction; the second meets it through the bead
    springs (eq. 7) and stops behind it, overlapping no more than the springs' equilibrium
    under the drag that pushes it (F = pi a mu K U over the touching pairs)."""
    from tracker import Deposition
    from tracker.beads import BeadModel, spring_contact
    from tracker.quaternion import quat_from_orientation

    R = 4 * UM
    walls = Walls(CircularPost((0, -R - 0.3 * UM), R), CircularPost((0, R + 0.3 * UM), R))
    shape = CellShape(beta=2.0)
    x = np.array([[-8 * UM, 0.0, 5 * UM], [-16 * UM, 0.2 * UM, 5 * UM]])
    cells = Cells(x, np.array([[1.0, 0, 0], [1.0, 0.05, 0]]), shape)
    res = simulate(
        Uniform((U, 0, 0)),
        cells,
        0.08,
        integrator="euler",
        dt=1e-5,
        physics=Physics.none(),
        walls=walls,
        deposition=Deposition(speed=1e-5, duration=2e-3),
    )
    assert res.status_names[0] == "deposited"
    assert res.status_names[1] in ("deposited", "done")
    assert res.final_position[1, 0] < res.final_position[0, 0] - shape.b  # behind it
    bm = BeadModel(shape)
    xa = bm.world_positions(res.final_position[1], quat_from_orientation(res.final_orientation[1]))
    xb = bm.world_positions(res.final_position[0], quat_from_orientation(res.final_orientation[0]))
    _, _, pairs, worst = spring_contact(
        xa, bm.bead_radius, xb, bm.bead_radius, bm.stiffness, res.final_position[1]
    )
    assert pairs >= 1  # they touch
    drag = math.pi * shape.a * 8.88e-4 * shape.drag_coefficients[1] * U
    assert worst <= drag / bm.stiffness * 1.05


def test_paper_rule_eq18_22_on_a_flat_wall():
    """The paper's rule (contact="paper", inertial model): on a flat wall every overlapping
    bead shares the wall normal, so the eq. 21 shift by 1.5 x the deepest overlap clears all
    of them: no saved state overlaps. A tip driven into the wall registers standing."""
    rng = np.random.default_rng(11)
    walls, flow, x, p = approaches("plane", 40, rng)
    shape = CellShape(beta=4.0)
    t_end = 12 * UM / U
    res = simulate(
        flow,
        Cells(x, p, shape),
        t_end,
        model="inertial",
        rtol=1e-6,
        save_every=t_end / 100,
        physics=Physics.none(),
        walls=walls,
        contact="paper",
    )
    assert np.all(res.status == 1)
    assert bead_gaps(res, shape, walls).min() >= -1e-9 * shape.a
    assert res.stats["contact_steps_standing"] > 0 and res.stats["contact_steps_lying"] > 0
    # the cells end on the wall, not above it: eq. 20 removed their inward velocity only
    assert np.all(res.final_position[:, 2] < shape.b + 0.1 * UM)


@pytest.mark.parametrize("deg", [30.0, 45.0])
def test_paper_rule_eq22_adds_rotational_energy(deg):
    """Eq. 22 spins the cell up by the impulse ``m_p U_b n_w`` that eq. 20 spends on removing
    the normal velocity, acting at the contact point ``r_c``: the rotational energy it adds,
    ``m_p^2 U_b^2 L . I^-1 L / 2`` (``L`` the body-frame ``r_c x n_w``), is not paid for by the
    ``m_p U_b^2 / 2`` it removes. A beta = 4 rod falling tip-first at 30 / 45 deg onto a plane
    (no drag, no flow: its orientation is fixed until the contact) gains energy: the ratio
    is the impulse's, read from the bead geometry, to the one-step rotational decay after
    the contact (dt / tau_r = 0.002; 1 % allowed)."""
    from tracker.beads import rotation_matrix

    shape = CellShape(beta=4.0)
    th = math.radians(deg)
    p = np.array([math.cos(th), 0.0, -math.sin(th)])
    zc = math.hypot(shape.b * math.sin(th), shape.a * math.cos(th)) + 0.15 * UM
    V, dt = 0.1, 1e-10
    cells = Cells(np.array([[0.0, 0.0, zc]]), p[None], shape, velocities=np.array([[0, 0, -V]]))
    res = simulate(
        Quiescent(),
        cells,
        40000 * dt,
        model="inertial",
        integrator="rk4",
        dt=dt,
        save_every=dt,
        physics=Physics(drag=False, pressure_gradient=False, gravity=False),
        walls=Walls(PlaneWall((0, 0, 0), (0, 0, 1))),
        contact="paper",
    )
    w, I = res.angular_velocity[0], shape.inertia
    e_rot = 0.5 * (I[0] * w[:, 0] ** 2 + I[1] * w[:, 1] ** 2 + I[0] * w[:, 2] ** 2)
    k = int(np.argmax(e_rot > 0))
    assert k > 0 and res.velocity[0, k, 2] == 0.0  # eq. 20 removed the normal velocity
    measured = e_rot[k] / (0.5 * shape.mass * V**2)
    # the impulse's ratio m_p L . I^-1 L from the bead that touches first (lowest)
    bm = BeadModel(shape)
    q = cells.quaternions()[0]
    world = bm.world_positions((0.0, 0.0, zc), q)
    j = int(np.argmin(world[:, 2]))
    n = np.array([0.0, 0.0, 1.0])
    rc = world[j] - np.array([0.0, 0.0, zc]) - bm.bead_radius * n
    L = rotation_matrix(q) @ np.cross(rc, n)  # world = body @ R: body = R world
    theory = shape.mass * (L[0] ** 2 / I[0] + L[1] ** 2 / I[1] + L[2] ** 2 / I[0])
    assert measured == pytest.approx(theory, rel=0.01)
    assert measured > 1.0  # more energy added than removed


def test_paper_rule_needs_the_inertial_model():
    from flowfem.errors import ParameterError

    cells = Cells.single((0, 0, 3 * UM), (1, 0, 0), CellShape(beta=2.0))
    walls = Walls(PlaneWall((0, 0, 0), (0, 0, 1)))
    with pytest.raises(ParameterError, match="contact = 'paper'.*inertial"):
        simulate(Uniform((U, 0, 0)), cells, 1e-3, walls=walls, contact="paper")
    with pytest.raises(ParameterError, match="contact = 'exact'.*'projection' or 'paper'"):
        simulate(Uniform((U, 0, 0)), cells, 1e-3, walls=walls, contact="exact")


def test_deposition_region_limits_where_cells_are_deposited():
    """The same constriction: a region around it deposits the cell, a region elsewhere does
    not (the cell stays held, status done); a malformed region is refused."""
    from flowfem.errors import ParameterError
    from tracker import Deposition

    R = 4 * UM
    walls = Walls(CircularPost((0, -R - 0.3 * UM), R), CircularPost((0, R + 0.3 * UM), R))
    cells = Cells.single((-8 * UM, 0.0, 5 * UM), (1, 0, 0), CellShape(beta=2.0))
    kw = dict(integrator="euler", dt=1e-5, physics=Physics.none(), walls=walls)
    here = ((-3 * UM, -1 * UM, 0.0), (1 * UM, 1 * UM, 10 * UM))
    there = ((-12 * UM, -1 * UM, 0.0), (-6 * UM, 1 * UM, 10 * UM))
    a = simulate(
        Uniform((U, 0, 0)), cells, 0.05, deposition=Deposition(1e-5, 2e-3, region=here), **kw
    )
    b = simulate(
        Uniform((U, 0, 0)), cells, 0.05, deposition=Deposition(1e-5, 2e-3, region=there), **kw
    )
    assert a.status_names == ["deposited"] and b.status_names == ["done"]
    assert abs(b.final_position[0, 0] - a.final_position[0, 0]) < 0.5 * UM  # held there too
    with pytest.raises(ParameterError, match="Deposition region"):
        Deposition(region=((0, 0, 0), (0, 1e-6, 1e-6)))


def test_a_fresh_contact_workspace_starts_every_bead_at_a_query():
    """The net-motion bound of a bead is g0 - |x - p0| with g0 = -inf before its first query:
    p0 must hold no NaN (np.empty could), or the bound is NaN and the bead is never checked
    again (a once-seen penetration of 17 a in test_no_penetration, order-dependent)."""
    from tracker.wall_projection import contact_workspace

    ws = contact_workspace(32)
    g0, p0 = ws.g0, ws.p0
    net = g0 - np.sqrt((p0**2).sum(axis=1))
    assert np.all(net == -np.inf)
