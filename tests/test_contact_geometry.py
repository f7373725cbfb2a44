"""tracker.spheroid_plane: exact spheroid-plane gap and the paper's eq. 17 contact test."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flowfem.errors import ParameterError
from tracker import spheroid_plane as C
from tracker.quaternion import quat_from_orientation, rotation_matrix

SETTINGS = settings(deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow])
UM = 1e-6
EZ = np.array([0.0, 0.0, 1.0])


def name_of(call):
    with pytest.raises(ParameterError) as info:
        call()
    return info.value.name


def surface(center, p, a, b, n_theta=400, n_phi=400):
    """Dense sampling of the spheroid's surface; body x2 (semi-axis b) along p via eq. 4's R."""
    th, ph = np.meshgrid(np.linspace(0, np.pi, n_theta), np.linspace(0, 2 * np.pi, n_phi))
    body = np.stack([a * np.sin(th) * np.cos(ph), b * np.cos(th), a * np.sin(th) * np.sin(ph)])
    R = rotation_matrix(quat_from_orientation(p))
    return center + np.einsum("ji,jk->ki", R, body.reshape(3, -1))  # x_global = R^T x_body


def tilted(angle_from_wall_deg, azimuth=0.3):
    """Unit orientation making ``angle_from_wall_deg`` with the plane z = 0."""
    e, az = math.radians(angle_from_wall_deg), azimuth
    return np.array([math.cos(e) * math.cos(az), math.cos(e) * math.sin(az), math.sin(e)])


vec = st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 0.1)


@SETTINGS
@given(p=vec, n=vec, beta=st.floats(0.3, 5.0), a=st.floats(0.2, 2.0), h=st.floats(-1, 6))
def test_gap_exact_against_dense_surface_sampling(p, n, beta, a, h):
    a, b = a * UM, a * beta * UM
    n_w = np.array(n) / np.linalg.norm(n)
    q = np.array([1.0, -2.0, 0.5]) * UM
    center = q + h * UM * n_w + np.cross(n_w, [0.3, 0.1, 0.7]) * UM  # offset along the plane
    gap, point = C.spheroid_plane_gap(center, p, a, b, q, n_w)
    brute = np.min((surface(center, p, a, b) - q) @ n_w)
    assert gap <= brute + 1e-12 * UM  # the exact gap is the minimum...
    assert brute - gap <= 1e-4 * max(a, b)  # ...which the dense sampling approaches
    # exactness: the point is on the surface, at height gap, with surface normal -n_w there
    pu = np.array(p) / np.linalg.norm(p)
    A = a * a * np.eye(3) + (b * b - a * a) * np.outer(pu, pu)
    r = point - center
    assert math.isclose(r @ np.linalg.solve(A, r), 1.0, rel_tol=1e-12)
    assert math.isclose((point - q) @ n_w, gap, abs_tol=1e-12 * UM)
    g = np.linalg.solve(A, r)
    np.testing.assert_allclose(g / np.linalg.norm(g), -n_w, atol=1e-12)


def test_sphere_flat_and_upright_cases():
    rng = np.random.default_rng(1)
    a, h = 0.5 * UM, 1.3 * UM
    q, center = np.zeros(3), np.array([0.0, 0.0, h])
    for p in rng.normal(size=(20, 3)):  # sphere: h - a for every orientation
        assert math.isclose(C.spheroid_plane_gap(center, p, a, a, q, EZ)[0], h - a, rel_tol=1e-14)
    b = 4 * a
    gap, point = C.spheroid_plane_gap(center, [1, 1, 0], a, b, q, EZ)  # lying flat
    assert math.isclose(gap, h - a, rel_tol=1e-14)
    np.testing.assert_allclose(point, [0, 0, h - a], atol=1e-20)
    gap, point = C.spheroid_plane_gap(center, [0, 0, -1], a, b, q, EZ)  # standing upright
    assert math.isclose(gap, h - b, rel_tol=1e-14)
    np.testing.assert_allclose(point, [0, 0, h - b], atol=1e-20)
    # the paper's example: parallel to the wall with a < h_p < b -> no contact either way
    assert not C.paper_contact([0, 0, 1.2 * a], [1, 0, 0], a, b, q, EZ).in_contact
    assert C.paper_contact([0, 0, 0.9 * a], [1, 0, 0], a, b, q, EZ).in_contact


def test_modes_tip_first_standing_side_on_lying():
    a, b, q = 0.5 * UM, 2 * UM, np.zeros(3)
    for deg, mode in [(90, "standing"), (60, "standing"), (30, "standing"), (20, "standing"),
                      (8, "lying"), (2, "lying"), (0, "lying")]:  # fmt: skip
        p = tilted(deg)
        h = C.spheroid_plane_gap([0, 0, 0], p, a, b, q, EZ)[0]  # touching: centre at -gap
        res = C.paper_contact([0, 0, -h * 0.999], p, a, b, q, EZ)
        assert res.in_contact and res.mode == mode, (deg, res)
    # the boundary: b |n.p| / S = cos(mode_angle), i.e. |n.p| = a cos / sqrt(b^2 sin^2 + a^2 cos^2)
    for ang in (20.0, 45.0, 70.0):
        ca, sa = math.cos(math.radians(ang)), math.sin(math.radians(ang))
        c_star = a * ca / math.hypot(b * sa, a * ca)
        e = math.degrees(math.asin(c_star))
        lo, hi = (C.paper_contact([0, 0, b], tilted(e + s), a, b, q, EZ, mode_angle=ang, codes=True)
                  for s in (-1e-6, 1e-6))  # fmt: skip
        assert lo.mode == C.LYING and hi.mode == C.STANDING
    # a sphere: the geometric 45 degrees
    assert C.paper_contact([0, 0, 1], tilted(44.9), 1.0, 1.0, q, EZ).mode == "lying"
    assert C.paper_contact([0, 0, 1], tilted(45.1), 1.0, 1.0, q, EZ).mode == "standing"


def test_eq17_against_exact_test():
    a, q = 1.0, np.zeros(3)
    for beta in (0.5, 2.0, 4.0):
        b = beta
        res_exact, res_flat = [], []
        for deg in np.linspace(0, 90, 91):
            p = tilted(deg)
            s = -C.spheroid_plane_gap([0, 0, 0], p, a, b, q, EZ)[0]  # support: exact h_c
            r = C.paper_contact([0, 0, 0.5], p, a, b, q, EZ)
            rn = C.paper_contact([0, 0, 0.5], p, a, b, q, EZ, direction="normal")
            assert r.h_c >= s * (1 - 1e-14)  # eq. 17 never misses a contact...
            res_exact.append(rn.h_c / s - 1)
            res_flat.append(r.h_c / s - 1)
        assert np.max(np.abs(res_exact)) < 1e-14  # n_c = -n_w: h_c is the support function
        assert abs(res_flat[0]) < 1e-14 and abs(res_flat[-1]) < 1e-14  # flat, upright: exact
        assert max(res_flat) > 0.01  # tilted: eq. 17 overestimates the reach
    # the disagreement fraction, printed for the report
    rng = np.random.default_rng(2024)
    assert C.eq17_agreement(20000, rng, 1.0) == 0.0  # a sphere: both tests agree exactly
    assert C.eq17_disagreement_expected(1.0) == 0.0
    assert C.eq17_agreement(20000, rng, 4.0, direction="normal") == 0.0
    n = 200_000
    for beta in (2.0, 4.0):
        f = C.eq17_agreement(n, rng, beta)
        expect = C.eq17_disagreement_expected(beta)
        sigma = math.sqrt(expect * (1 - expect) / n)
        print(f"eq.17 vs exact, beta = {beta:g}: disagree {f:.4f} (expected {expect:.4f})")
        assert abs(f - expect) < 5 * sigma
    # the quadrature against an independent trapezoid rule over paper_contact's own h_c
    c = np.linspace(0, 1, 20001)
    p = np.column_stack([np.sqrt(1 - c * c), np.zeros_like(c), c])
    hc = C.paper_contact(np.zeros((len(c), 3)), p, 1.0, 4.0, q, EZ).h_c
    band = hc - np.sqrt(1 + 15 * c * c)
    trap = np.sum((band[1:] + band[:-1]) / 2 * np.diff(c)) / 4.0
    assert math.isclose(trap, C.eq17_disagreement_expected(4.0), rel_tol=1e-6)


def test_vectorised_and_numba_kernels_agree():
    rng = np.random.default_rng(3)
    m, a, b = 300, 0.5 * UM, 2 * UM
    centers = rng.uniform(-1, 1, (m, 3)) * 3 * UM
    ps = rng.normal(size=(m, 3))
    ns = rng.normal(size=(m, 3))
    q = np.array([0.0, 0.0, -UM])  # one plane point broadcast to all
    gap, point = C.spheroid_plane_gap(centers, ps, a, b, q, ns)
    res = C.paper_contact(centers, ps, a, b, q, ns, codes=True)
    assert gap.shape == (m,) and point.shape == (m, 3) and res.mode.shape == (m,)
    assert res.in_contact.dtype == bool and set(res.mode) <= {C.LYING, C.STANDING}
    ex, g2 = C.exact_contact(centers, ps, a, b, q, ns)
    assert np.array_equal(ex, gap <= 0) and np.array_equal(g2, gap)
    pu = ps / np.linalg.norm(ps, axis=1)[:, None]
    nu = ns / np.linalg.norm(ns, axis=1)[:, None]
    for i in range(0, m, 7):
        one = C.spheroid_plane_gap(centers[i], ps[i], a, b, q, ns[i])
        assert isinstance(one[0], float) and math.isclose(one[0], gap[i], abs_tol=1e-20)
        k = C.nb_spheroid_plane_gap(*centers[i], *pu[i], a, b, *q, *nu[i])
        assert math.isclose(k[0], gap[i], rel_tol=1e-12, abs_tol=1e-20)
        np.testing.assert_allclose(k[1:], point[i], rtol=0, atol=1e-20)
        kc = C.nb_paper_contact(*centers[i], *pu[i], a, b, *q, *nu[i], False, math.sqrt(0.5))
        assert kc[0] == res.in_contact[i] and kc[3] == res.mode[i]
        assert math.isclose(kc[2], res.h_c[i], rel_tol=1e-12)
        single = C.paper_contact(centers[i], ps[i], a, b, q, ns[i])
        assert isinstance(single.mode, str) and isinstance(single.in_contact, bool)


def test_bad_input_names_the_parameter():
    args = dict(center=[0, 0, 1], p=[1, 0, 0], a=0.5, b=2.0, plane_point=[0, 0, 0], n_w=EZ)

    def call(fn=C.spheroid_plane_gap, **kw):
        return lambda: fn(**{**args, **kw})

    assert name_of(call(a=0.0)) == "a"
    assert name_of(call(b=-1.0)) == "b"
    assert name_of(call(C.paper_contact, b=math.nan)) == "b"
    assert name_of(call(n_w=[0, 0, 0])) == "n_w"
    assert name_of(call(C.paper_contact, p=[0, 0, 0])) == "p"
    assert name_of(call(center=[0, 1])) == "center"
    assert name_of(call(plane_point=[0, np.inf, 0])) == "plane_point"
    assert name_of(call(C.paper_contact, mode_angle=90)) == "mode_angle"
    assert name_of(call(C.paper_contact, direction="up")) == "direction"
    rng = np.random.default_rng(0)
    assert name_of(lambda: C.eq17_agreement(0, rng)) == "n"
    assert name_of(lambda: C.eq17_agreement(10, 42)) == "rng"
    assert name_of(lambda: C.eq17_agreement(10, rng, beta=0)) == "beta"
