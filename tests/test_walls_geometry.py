"""tracker.walls: exact signed distances and inward normals of analytic walls."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numba import njit
from scipy.optimize import minimize_scalar

from flowfem.errors import ParameterError
from tracker import walls as W

SETTINGS = settings(deadline=None, max_examples=120, suppress_health_check=[HealthCheck.too_slow])
UM = 1e-6


def name_of(call):
    with pytest.raises(ParameterError) as info:
        call()
    return info.value.name


def brute_ellipse(u, v, rx, ry, n=20000):
    """Distance to the ellipse by dense sampling, polished by a bounded 1-D minimisation."""
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    d2 = (rx * np.cos(t) - u) ** 2 + (ry * np.sin(t) - v) ** 2
    best = np.inf
    for i in np.argsort(d2)[:4]:  # polish the few best samples (ties: symmetric feet)
        f = lambda s: (rx * np.cos(s) - u) ** 2 + (ry * np.sin(s) - v) ** 2  # noqa: E731
        h = 2 * np.pi / n
        res = minimize_scalar(f, bounds=(t[i] - h, t[i] + h), method="bounded",
                              options={"xatol": 1e-13})  # fmt: skip
        best = min(best, res.fun, d2[i])
    return math.sqrt(best)


def check_ellipse_point(u, v, rx, ry):
    d, nu, nv = W.ellipse_distance_2d(u, v, rx, ry)
    scale = max(rx, ry, abs(u), abs(v))
    inside = (u / rx) ** 2 + (v / ry) ** 2 < 1.0
    ref = brute_ellipse(u, v, rx, ry)
    assert abs(abs(d) - ref) <= 1e-9 * scale, (d, ref)
    if abs((u / rx) ** 2 + (v / ry) ** 2 - 1.0) > 1e-9:
        assert (d < 0) == inside
    assert math.isclose(math.hypot(nu, nv), 1.0, abs_tol=1e-14)
    fu, fv = u - d * nu, v - d * nv  # the foot of the closest point lies on the ellipse...
    assert abs((fu / rx) ** 2 + (fv / ry) ** 2 - 1.0) < 1e-11
    g = np.array([fu / rx**2, fv / ry**2])  # ...and the normal there is the outward normal
    np.testing.assert_allclose([nu, nv], g / np.linalg.norm(g), atol=1e-10)


axis = st.floats(0.05, 20.0)
coord = st.floats(-30.0, 30.0, allow_nan=False)


@SETTINGS
@given(rx=axis, ry=axis, u=coord, v=coord, shrink=st.sampled_from([1.0, 0.1, 1e-3, 0.0]))
def test_ellipse_distance_exact_against_brute_force(rx, ry, u, v, shrink):
    """Random points, also pulled to the axes and the centre (``shrink`` scales one coord)."""
    check_ellipse_point(u, v * shrink, rx, ry)
    check_ellipse_point(u * shrink, v, rx, ry)


@pytest.mark.parametrize(
    "rx, ry", [(2.0, 1.0), (1.0, 3.0), (1.0, 1.0), (5.0, 0.2), (1.0, 1 + 1e-9)]
)
def test_ellipse_special_points(rx, ry):
    e0, e1 = max(rx, ry), min(rx, ry)
    d, _, _ = W.ellipse_distance_2d(0.0, 0.0, rx, ry)
    assert d == -e1  # the centre: the minor semi-axis
    special = [(0, 0), (0.3 * rx, 0), (0, 0.3 * ry), (2 * rx, 0), (0, 2 * ry), (rx, 0), (0, ry),
               (-0.7 * rx, 0), (0, -0.9 * ry), (1e-300, 1e-300), (0.99 * rx, 1e-12)]  # fmt: skip
    for u, v in special:
        check_ellipse_point(u, v, rx, ry)
    assert W.ellipse_distance_2d(3 * rx, 0.0, rx, ry)[:2] == (2 * rx, 1.0)
    if e0 > e1 * 1.01:  # inside the evolute on the major axis: the foot leaves the axis
        long_u = rx > ry
        d, nu, nv = W.ellipse_distance_2d(0.1 * rx if long_u else 0, 0 if long_u else 0.1 * ry,
                                          rx, ry)  # fmt: skip
        assert abs(nu) > 0 and abs(nv) > 0 and -e1 < d < 0


def test_elliptical_post_rotated_and_translated():
    rng = np.random.default_rng(1)
    c, rx, ry, ang = np.array([3.0, -2.0]) * UM, 4 * UM, 1.5 * UM, 0.7
    post = W.EllipticalPost(c, rx, ry, ang)
    pts = np.column_stack([rng.uniform(-8, 14, 300) * UM, rng.uniform(-12, 8, 300) * UM,
                           rng.uniform(-5, 5, 300) * UM])  # fmt: skip
    d, n, idx = post.wall_distance(pts, signed=True)
    rel = pts[:, :2] - c
    u = math.cos(ang) * rel[:, 0] + math.sin(ang) * rel[:, 1]
    v = -math.sin(ang) * rel[:, 0] + math.cos(ang) * rel[:, 1]
    for k in range(0, 300, 5):
        assert abs(abs(d[k]) - brute_ellipse(u[k], v[k], rx, ry)) < 1e-9 * rx
    assert np.all((d < 0) == ((u / rx) ** 2 + (v / ry) ** 2 < 1)) and np.all(idx == 0)
    assert np.all(n[:, 2] == 0) and np.allclose(np.linalg.norm(n, axis=1), 1, atol=1e-14)
    # the normal is the gradient of the signed distance (central differences)
    h = 1e-4 * UM
    for ax in range(2):
        e = np.zeros(3)
        e[ax] = h
        fd = (post.signed_distance(pts + e) - post.signed_distance(pts - e)) / (2 * h)
        ok = np.abs(d) > 0.05 * UM
        np.testing.assert_allclose(fd[ok], n[ok, ax], atol=1e-5)


def test_plane_and_circular_post():
    rng = np.random.default_rng(2)
    pts = rng.normal(size=(500, 3)) * 10 * UM
    nrm = np.array([1.0, -2.0, 0.5])
    plane = W.PlaneWall([0, 0, 1 * UM], nrm)
    u = nrm / np.linalg.norm(nrm)
    np.testing.assert_allclose(plane.signed_distance(pts), (pts - [0, 0, UM]) @ u, atol=1e-20)
    np.testing.assert_array_equal(plane.normal(pts), np.tile(u, (500, 1)))
    post = W.CircularPost([1 * UM, 2 * UM], 3 * UM)
    rel = pts[:, :2] - [UM, 2 * UM]
    r = np.hypot(rel[:, 0], rel[:, 1])
    np.testing.assert_allclose(post.signed_distance(pts), r - 3 * UM, rtol=1e-14, atol=1e-21)
    np.testing.assert_allclose(post.normal(pts)[:, :2], rel / r[:, None], atol=1e-14)
    assert post.signed_distance([UM, 2 * UM, 5.0])[0] == -3 * UM  # on the axis
    # an elliptical post with rx = ry is the circular post
    same = W.EllipticalPost([1 * UM, 2 * UM], 3 * UM, 3 * UM, 0.3)
    np.testing.assert_allclose(same.signed_distance(pts), post.signed_distance(pts), atol=1e-20)


def test_union_picks_nearest_and_matches_flowfield_interface():
    rng = np.random.default_rng(3)
    parts = [W.PlaneWall([0, 0, 0], [0, 0, 1], name="floor"),
             W.PlaneWall([0, 0, 10 * UM], [0, 0, -1], name="ceiling"),
             W.CircularPost([0, 0], 4 * UM, name="post"),
             W.EllipticalPost([15 * UM, 5 * UM], 5 * UM, 2 * UM, -0.4, name="oval")]  # fmt: skip
    walls = W.Walls(parts[0], W.Walls(*parts[1:]))  # nested unions flatten
    assert walls.wall_names == ("floor", "ceiling", "post", "oval")
    pts = np.column_stack([rng.uniform(-20, 30, 2000) * UM, rng.uniform(-15, 20, 2000) * UM,
                           rng.uniform(-1, 11, 2000) * UM])  # fmt: skip
    each = np.column_stack([w.signed_distance(pts) for w in parts])
    d, n, idx = walls.wall_distance(pts, signed=True)
    assert d.shape == (2000,) and n.shape == (2000, 3) and idx.shape == (2000,)
    assert np.issubdtype(idx.dtype, np.integer)
    srt = np.sort(each, axis=1)
    ok = srt[:, 1] - srt[:, 0] > 1e-12
    np.testing.assert_array_equal(d, each.min(axis=1))
    np.testing.assert_array_equal(idx[ok], np.argmin(each[ok], axis=1))
    for k, w in enumerate(parts):
        sel = idx == k
        np.testing.assert_array_equal(n[sel], w.normal(pts[sel]))
    du, nu, iu = walls.wall_distance(pts)
    np.testing.assert_array_equal(du, np.abs(d))
    assert np.array_equal(nu, n) and np.array_equal(iu, idx)
    one = walls.wall_distance([1 * UM, 8 * UM, 3 * UM])  # one point: FlowField's (1, ...) shapes
    assert one[0].shape == (1,) and one[1].shape == (1, 3) and one[2].shape == (1,)
    assert walls.wall_names[one[2][0]] == "floor" and math.isclose(one[0][0], 3 * UM)


@njit
def _compiled_call(kinds, params, pts):
    out = np.empty((pts.shape[0], 5))
    for j in range(pts.shape[0]):
        d, a, b, c, i = W.wall_point(kinds, params, pts[j, 0], pts[j, 1], pts[j, 2])
        out[j, 0], out[j, 1], out[j, 2], out[j, 3], out[j, 4] = d, a, b, c, i
    return out


def test_kernels_callable_from_numba():
    walls = W.Walls(W.PlaneWall([0, 0, 0], [0, 0, 1]), W.CircularPost([0, 0], 1.0),
                    W.EllipticalPost([4, 0], 1.0, 0.5, 1.0))  # fmt: skip
    kinds, params = walls.kernel()
    assert kinds.dtype == np.int64 and params.shape == (3, W.N_PARAMS)
    assert list(kinds) == [W.KIND_PLANE, W.KIND_CIRCLE, W.KIND_ELLIPSE]
    pts = np.random.default_rng(4).normal(size=(100, 3)) * 3
    out = _compiled_call(kinds, params, pts)
    d, n, idx = walls.wall_distance(pts, signed=True)
    np.testing.assert_array_equal(out[:, 0], d)
    np.testing.assert_array_equal(out[:, 1:4], n)
    np.testing.assert_array_equal(out[:, 4], idx)
    assert W.wall_point(kinds[:0], params[:0], 0.0, 0.0, 0.0)[4] == -1


def test_bad_input_names_the_parameter():
    assert name_of(lambda: W.CircularPost([0, 0], 0.0)) == "radius"
    assert name_of(lambda: W.CircularPost([0, 0, 0], 1.0)) == "center_xy"
    assert name_of(lambda: W.EllipticalPost([0, 0], -1.0, 1.0)) == "rx"
    assert name_of(lambda: W.EllipticalPost([0, 0], 1.0, np.nan)) == "ry"
    assert name_of(lambda: W.EllipticalPost([0, 0], 1.0, 1.0, np.inf)) == "angle"
    assert name_of(lambda: W.PlaneWall([0, 0, 0], [0, 0, 0])) == "normal"
    assert name_of(lambda: W.PlaneWall([0, 0, np.nan], [0, 0, 1])) == "point"
    assert name_of(lambda: W.PlaneWall("abc", [0, 0, 1])) == "point"
    assert name_of(lambda: W.Walls()) == "walls"
    assert name_of(lambda: W.Walls(3.0)) == "walls"
    post = W.CircularPost([0, 0], 1.0)
    assert name_of(lambda: post.wall_distance(np.zeros((4, 2)))) == "points"
    assert name_of(lambda: post.signed_distance([[0, np.inf, 0]])) == "points"
