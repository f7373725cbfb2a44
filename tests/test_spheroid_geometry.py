"""The exact spheroid-wall gaps (tracker.spheroid_geometry) against an independent search.

The reference minimises the wall's own signed distance (tracker.walls, flowfem.walls) over
the spheroid's surface: the best of a 121 x 121 grid in the surface angles, refined by
Nelder-Mead to 1e-13 in the angles. A surface point is feasible, so the reference can only
lie above the exact gap; the refinement brings it within ``REF_TOL`` of it."""

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from flowfem.walls import closest_on_triangle
from tracker import Cells, CellShape
from tracker.quaternion import orientation
from tracker.spheroid_geometry import (
    circle_post_gap,
    ellipse_post_gap,
    plane_gap,
    point_distance,
)
from tracker.spheroid_triangles import face_factor, normal_chord, triangle_gap
from tracker.spheroid_walls import flat_edges
from tracker.walls import EllipticalPost

UM = 1e-6
A, B = 0.5 * UM, 2.0 * UM
TRI = (normal_chord(A, B), face_factor(A, B))  # the triangle gap's wake constants
# Nelder-Mead stops at 1e-13 rad in the angles: the surface moves by < b 1e-13 = 2e-19 m,
# the gap by far less; 1e-14 m leaves room for the round-off of distances of ~1e-6 m
REF_TOL = 1e-14
ROUND = 1e-20  # round-off of distances of ~1e-6 m (a 1e-14 relative), either way


def _frame(e):
    t = np.array([1.0, 0, 0]) if abs(e[0]) < 0.9 else np.array([0, 1.0, 0])
    u = np.cross(e, t)
    u /= np.linalg.norm(u)
    return u, np.cross(u, e)


def _surface(c, e, nu, sg):
    u, w = _frame(e)
    cn = np.cos(nu)
    return (
        c
        + A * (cn * np.cos(sg))[..., None] * u
        + B * np.sin(nu)[..., None] * e
        + A * (cn * np.sin(sg))[..., None] * w
    )


def _reference(c, e, wall_distance):
    """Least of ``wall_distance(points)`` over the spheroid's surface (see the docstring)."""
    nu, sg = np.meshgrid(np.linspace(-np.pi / 2, np.pi / 2, 121), np.linspace(0, 2 * np.pi, 121))
    d = wall_distance(_surface(c, e, nu, sg).reshape(-1, 3))
    k = int(np.argmin(d))
    x0 = np.array([nu.ravel()[k], sg.ravel()[k]])
    res = minimize(
        lambda v: float(wall_distance(_surface(c, e, v[0], v[1])[None])[0]),
        x0,
        method="Nelder-Mead",
        options=dict(xatol=1e-13, fatol=1e-22, maxiter=4000),
    )
    return min(float(res.fun), float(d[k]))


def _poses(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        e = rng.normal(size=3)
        yield rng.normal(size=3) * UM, e / np.linalg.norm(e), rng


def test_plane_gap_is_the_least_signed_distance_of_the_surface():
    for c, e, rng in _poses(40, 1):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        p0 = c - n * rng.uniform(2.1, 3.0) * UM  # the cell in front of the plane
        g = plane_gap(*c, *e, A, B, *p0, *n)[0]
        ref = _reference(c, e, lambda p, p0=p0, n=n: (p - p0) @ n)
        assert -ROUND <= ref - g <= REF_TOL


@pytest.mark.parametrize("post", ["circle", "ellipse"])
def test_post_gaps_are_the_least_signed_distance_of_the_surface(post):
    checked = 0
    for c, e, rng in _poses(60, 2):
        pc = c[:2] + rng.normal(size=2) * 4 * UM
        if post == "circle":
            R = 2.5 * UM
            g = circle_post_gap(*c, *e, A, B, pc[0], pc[1], R)[0]

            def dist(p, pc=pc, R=R):
                return np.hypot(p[:, 0] - pc[0], p[:, 1] - pc[1]) - R

        else:
            ep = EllipticalPost(pc, 3 * UM, 1.2 * UM, angle=rng.uniform(0, np.pi))
            g = ellipse_post_gap(*c, *e, A, B, ep.params())[0]
            dist = ep.signed_distance
        ref = _reference(c, e, dist)
        if ref <= 0.0:  # overlapping poses: the measures differ inside, see the next test
            continue
        checked += 1
        assert -ROUND <= ref - g <= REF_TOL
    assert checked >= 20


def _triangle_distance(V, n):
    def dist(p):
        out = np.empty(len(p))
        for i, (x, y, z) in enumerate(p):
            q = closest_on_triangle(x, y, z, *V[0], *V[1], *V[2])
            out[i] = math.dist((x, y, z), q[:3])
        return out

    return dist


def test_triangle_gap_is_the_distance_from_the_surface_to_the_triangle():
    checked = 0
    for c, e, rng in _poses(60, 3):
        V = c + rng.normal(size=(3, 3)) * 2 * UM
        n = np.cross(V[1] - V[0], V[2] - V[0])
        n /= np.linalg.norm(n)
        if (c - V[0]) @ n < 0:
            n = -n
        g = triangle_gap(V[None], n[None], np.zeros((1, 3), bool), 0, *c, *e, A, B, 1.0, *TRI)[0]
        # disjoint poses only (the surface-to-triangle distance is unsigned)
        uu = rng.random((400, 2))
        uu[uu.sum(1) > 1] = 1 - uu[uu.sum(1) > 1]
        pts = V[0] + uu[:, :1] * (V[1] - V[0]) + uu[:, 1:] * (V[2] - V[0])
        if min(point_distance(*p, *c, *e, A, B)[0] for p in pts) < 0.05 * UM:
            continue
        checked += 1
        ref = _reference(c, e, _triangle_distance(V, n))
        assert -ROUND <= ref - g <= 1e-12  # the triangle distance has a kink: NM stalls sooner
    assert checked >= 20


def test_overlap_within_one_step_is_always_detected():
    """Overlaps of up to one guarded step (tracker.contacts.step_motion): the triangle's gap
    is negative exactly when the triangle enters the spheroid (a dense sample of the
    triangle, signed distance to the spheroid)."""
    from tracker.contacts import step_motion

    lim = step_motion(CellShape(a=A, beta=B / A))
    seen = 0
    for c, e, rng in _poses(300, 4):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        h = math.sqrt(A * A + (B * B - A * A) * (n @ e) ** 2)
        depth = rng.uniform(-lim, lim)
        foot = c - (A * A * n + (B * B - A * A) * (n @ e) * e) / h  # lowest point
        p0 = foot - depth * n  # the plane cuts ``depth`` into the cell (negative: clear)
        u, w = _frame(n)
        off = rng.normal(size=2) * 1.5 * UM
        ctr = p0 + off[0] * u + off[1] * w
        ang = rng.uniform(0, 2 * np.pi) + np.array([0, 2.1, 4.2])
        V = ctr + 1.2 * UM * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * w)
        g = triangle_gap(V[None], n[None], np.zeros((1, 3), bool), 0, *c, *e, A, B, 1.0, *TRI)[0]
        s = np.linspace(0, 1, 60)
        S, T = np.meshgrid(s, s)
        keep = S + T <= 1
        pts = V[0] + S[keep][:, None] * (V[1] - V[0]) + T[keep][:, None] * (V[2] - V[0])
        phi = np.array([point_distance(*p, *c, *e, A, B)[0] for p in pts])
        # a sample of spacing h misses overlaps shallower than the sag h^2 / (2 rho_min),
        # rho_min = a^2 / b the spheroid's least radius of curvature: skip those
        h = max(np.linalg.norm(V[i] - V[j]) for i in range(3) for j in range(3)) / 59
        if abs(g) < h * h / (2 * A * A / B):
            continue
        seen += 1
        assert (g < 0) == (phi.min() < 0)
    assert seen >= 200


def test_gaps_do_not_depend_on_the_spin():
    """Cells spun about their axis have the same axis to round-off, hence the same gaps."""
    rng = np.random.default_rng(5)
    axes = rng.normal(size=(20, 3))
    spins = rng.uniform(0, 2 * np.pi, 20)
    shape = CellShape(a=A, beta=B / A)
    e0 = orientation(Cells(np.zeros((20, 3)), axes, shape).quaternions())
    e1 = orientation(Cells(np.zeros((20, 3)), axes, shape, spins=spins).quaternions())
    np.testing.assert_allclose(e1, e0, atol=1e-15)
    q0 = Cells(np.zeros((20, 3)), axes, shape).quaternions()
    q1 = Cells(np.zeros((20, 3)), axes, shape, spins=spins).quaternions()
    assert np.abs(q1 - q0).max() > 0.1  # the spin did change the quaternions
    for k in range(20):
        pc = rng.normal(size=2) * 3 * UM
        g0 = circle_post_gap(0.0, 0.0, 0.0, *e0[k], A, B, pc[0], pc[1], 2 * UM)[0]
        g1 = circle_post_gap(0.0, 0.0, 0.0, *e1[k], A, B, pc[0], pc[1], 2 * UM)[0]
        assert abs(g1 - g0) <= 1e-15 * UM


def test_flat_edges_flag_only_coplanar_neighbours():
    # a unit square split in two (one flat edge each) and a folded third triangle
    tp = np.array(
        [
            [[0, 0, 0], [1, 0, 0], [1, 1, 0]],
            [[0, 0, 0], [1, 1, 0], [0, 1, 0]],
            [[1, 0, 0], [1, 1, 0], [1.5, 0.5, 0.7]],
        ],
        float,
    )
    tn = np.array([[0, 0, 1.0], [0, 0, 1.0], [0.8, 0, -0.6]])
    flat = flat_edges(tp * UM, tn)
    assert flat.tolist() == [[False, False, True], [True, False, False], [False] * 3]


def _rotate_towards(e, rng, angle):
    """``e`` turned by ``angle`` about a random axis normal to it."""
    u = np.cross(e, rng.normal(size=3))
    u /= np.linalg.norm(u)
    return np.cos(angle) * e + np.sin(angle) * u


def test_a_triangle_yields_no_row_before_the_cell_has_moved_past_its_wake_bound():
    """The wake bound of spheroid_triangles: after any motion of bound ``delta < w - reach``
    (``|dx| + lever |e' - e|``, as in shape_projection.shape_motion_bound) the triangle's gap
    is still above ``reach``. Triangles of all sizes and tilts around the cell, motions just
    below the bound split at random between translation and turning."""
    reach = 0.2 * A
    lever = (B * B - A * A) / B
    rng = np.random.default_rng(11)
    moved = far = 0
    for _ in range(400):
        c = np.zeros(3)
        e = rng.normal(size=3)
        e /= np.linalg.norm(e)
        V = rng.normal(size=(3, 3)) * rng.uniform(0.5, 4.0) * UM + rng.normal(size=3) * 2 * UM
        n = np.cross(V[1] - V[0], V[2] - V[0])
        n /= np.linalg.norm(n)
        if rng.random() < 0.5:
            n = -n
        flat = rng.random((1, 3)) < 0.3
        g, *_, w = triangle_gap(V[None], n[None], flat, 0, *c, *e, A, B, reach, *TRI)
        if w - reach <= 1e-3 * UM:
            continue
        far += 1
        for _ in range(20):
            delta = (w - reach) * (1.0 - 1e-9) * rng.uniform(0.5, 1.0) ** 0.2
            split = rng.random()
            dx = rng.normal(size=3)
            dx *= split * delta / np.linalg.norm(dx)
            chord = min((1 - split) * delta / lever, 2.0)  # |e' - e|
            e2 = _rotate_towards(e, rng, 2.0 * np.arcsin(chord / 2.0))
            g2 = triangle_gap(V[None], n[None], flat, 0, *(c + dx), *e2, A, B, reach, *TRI)[0]
            assert g2 > reach
            moved += 1
    assert far >= 150 and moved >= 3000


def test_the_wake_bound_is_not_vacuous():
    """A triangle in front of the cell sleeps for at least its plane's gap, whether the
    contact point falls inside it (face case: exactly the gap) or beside it (edges)."""
    rng = np.random.default_rng(12)
    for k in range(60):
        e = rng.normal(size=3)
        e /= np.linalg.norm(e)
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        h = math.sqrt(A * A + (B * B - A * A) * (n @ e) ** 2)
        foot = -(A * A * n + (B * B - A * A) * (n @ e) * e) / h  # the lowest point along -n
        dist = rng.uniform(0.0, 2.0) * UM
        u, v = _frame(n)
        shift = 0.0 if k % 2 == 0 else rng.uniform(4.0, 8.0) * UM  # beside the contact point
        ctr = foot - dist * n + shift * u
        V = ctr + 3 * UM * np.array([u, -0.5 * u + 0.9 * v, -0.5 * u - 0.9 * v])
        g, *_, w = triangle_gap(V[None], n[None], np.zeros((1, 3), bool), 0, *np.zeros(3),
                                *e, A, B, 0.2 * A, *TRI)  # fmt: skip
        assert w >= dist - 1e-12 * UM
        if shift == 0.0:  # face case, or the plane bound beyond reach: w is the gap
            assert w == pytest.approx(dist, abs=1e-12 * UM)
            assert g == (w if dist <= 0.2 * A else np.inf)


def test_the_edge_bound_never_exceeds_the_edge_gap():
    """spheroid_triangles.edge_bound (capsule and the spheroid's norm) is a lower bound on
    the least signed distance over the segment, and within reach of it near the cell."""
    from tracker.spheroid_triangles import edge_bound, edge_gap

    rng = np.random.default_rng(13)
    near = 0
    for shape in ((A, B), (B, A), (A, A * 1.001)):  # prolate, oblate, near-sphere
        a, b = shape
        for _ in range(2000):
            e = rng.normal(size=3)
            e /= np.linalg.norm(e)
            p = rng.normal(size=3) * 2 * UM
            q = p + rng.normal(size=3) * rng.uniform(0.1, 3.0) * UM
            half = max(b - a, 0.0)
            g = edge_gap(*p, *q, 0.0, 0.0, 0.0, *e, a, b)[0]
            lb = edge_bound(*p, *q, 0.0, 0.0, 0.0, *e, a, b, *(-half * e), *(half * e))
            assert lb <= g + 1e-15 * UM
            if 0.0 < g < 0.3 * UM:
                near += 1
                assert lb >= 0.2 * g  # not vacuous: rho - 1 >= g / b_max near the surface
    assert near >= 100
