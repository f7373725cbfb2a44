"""Property tests of tracker.quaternion (eq. 4, 15, 16) against independent constructions."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from numba import njit
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from flowfem.errors import ParameterError
from tracker import quaternion as Q

SETTINGS = settings(deadline=None, max_examples=150, suppress_health_check=[HealthCheck.too_slow])
E2 = np.array([0.0, 1.0, 0.0])
unit = st.floats(-1.0, 1.0, allow_nan=False)
SPECIAL_Q = [  # 180-degree rotations (eta = 0), identity, and near-degenerate cases
    (1, 0, 0, 0),
    (0, 1, 0, 0),
    (0, 0, 1, 0),
    (0, 0, 0, 1),
    (0, 0, 0, -1),
    (1, 1, 0, 0),
    (1, -1, 1, 0),
    (1e-9, 0, 0, 1),
    (1, 0, 0, 1e-12),
    (0, 1, 0, 1e-300),
]


@st.composite
def quaternions(draw):
    """Unit quaternions: general, with eta = 0 exactly, or from the special list."""
    kind = draw(st.sampled_from(["general", "eta0", "special"]))
    if kind == "special":
        q = np.array(draw(st.sampled_from(SPECIAL_Q)), float)
    else:
        q = np.array([draw(unit) for _ in range(4)])
        if kind == "eta0":
            q[3] = 0.0
    assume(np.linalg.norm(q) > 1e-3)
    return q / np.linalg.norm(q)


@st.composite
def orientations(draw):
    kind = draw(st.sampled_from(["general", "general", "near_minus_e2", "special"]))
    if kind == "special":
        return np.array(
            draw(st.sampled_from([(0, -1, 0), (0, 1, 0), (1, 0, 0), (0, -3, 0)])), float
        )
    p = np.array([draw(unit) for _ in range(3)])
    if kind == "near_minus_e2":
        p = p * draw(st.sampled_from([1e-6, 1e-10, 1e-15, 1e-200])) - E2
    assume(np.max(np.abs(p)) > 1e-6)
    return p


def eq4(q):
    """Eq. 4 exactly as printed (unit q)."""
    e1, e2, e3, h = q
    return np.array(
        [
            [1 - 2 * (e2**2 + e3**2), 2 * (e1 * e2 + e3 * h), 2 * (e1 * e3 - e2 * h)],
            [2 * (e2 * e1 - e3 * h), 1 - 2 * (e3**2 + e1**2), 2 * (e2 * e3 + e1 * h)],
            [2 * (e3 * e1 + e2 * h), 2 * (e3 * e2 - e1 * h), 1 - 2 * (e1**2 + e2**2)],
        ]
    )


def eq15_matrix(q):
    e1, e2, e3, h = q
    return 0.5 * np.array([[h, -e3, e2], [e3, h, -e1], [-e2, e1, h], [-e1, -e2, -e3]])


def same_rotation(q1, q2, tol=1e-14):
    """q and -q are the same rotation."""
    return min(np.max(np.abs(q1 - q2)), np.max(np.abs(q1 + q2))) <= tol


# ------------------------------------------------------------------------ rotation matrix
@SETTINGS
@given(quaternions())
def test_rotation_matrix(q):
    R = Q.rotation_matrix(q)
    assert np.all(np.isfinite(R))
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=4e-15)
    assert abs(np.linalg.det(R) - 1.0) < 1e-14
    np.testing.assert_allclose(R, eq4(q), atol=4e-15)
    # eq. 4 is the transpose of the active rotation (scipy: scalar last, active)
    np.testing.assert_allclose(R, Rotation.from_quat(q).as_matrix().T, atol=4e-15)
    # scaling q does not change R (homogeneous form); rows of R are the body axes
    np.testing.assert_allclose(Q.rotation_matrix(3.7 * q), R, atol=4e-15)
    np.testing.assert_allclose(Q.orientation(q), R[1], atol=4e-15)
    np.testing.assert_allclose(R @ Q.orientation(q), E2, atol=4e-15)


@SETTINGS
@given(quaternions())
def test_matrix_round_trip(q):
    q2 = Q.quat_from_matrix(Q.rotation_matrix(q))
    assert np.all(np.isfinite(q2)) and q2[3] >= 0.0
    assert abs(np.linalg.norm(q2) - 1.0) < 4e-15
    assert same_rotation(q2, q, 2e-15)
    if abs(q[3]) > 0.1:  # eq. 16a, valid for eta != 0
        a = Q.rotation_matrix(q)
        h = 0.5 * math.sqrt(1 + np.trace(a))
        e = np.array([a[1, 2] - a[2, 1], a[2, 0] - a[0, 2], a[0, 1] - a[1, 0]]) / (4 * h)
        np.testing.assert_allclose(q2, [*e, h], atol=1e-14)


def test_matrix_of_180_degree_rotations():
    """eta = 0 exactly: eq. 16a would divide by zero."""
    for axis in [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, -2, 3), (0, 1, 1e-9)]:
        n = np.array(axis, float) / np.linalg.norm(axis)
        R = Rotation.from_rotvec(math.pi * n).as_matrix().T
        q = Q.quat_from_matrix(R)
        assert same_rotation(q, np.array([*n, 0.0]), 1e-14)
        np.testing.assert_allclose(Q.rotation_matrix(q), R, atol=4e-15)


def test_matrix_random_rotations():
    R = Rotation.random(500, random_state=1).as_matrix()
    q = Q.quat_from_matrix(R)
    np.testing.assert_allclose(Q.rotation_matrix(q), R, atol=1e-14)


# ---------------------------------------------------------------------------- orientation
@SETTINGS
@given(orientations())
def test_orientation_round_trip(p):
    q = Q.quat_from_orientation(p)
    assert np.all(np.isfinite(q)) and abs(np.linalg.norm(q) - 1) < 4e-15
    n = p / np.linalg.norm(p)
    np.testing.assert_allclose(Q.orientation(q), n, atol=4e-15)
    # minimal rotation: the axis is _|_ e2 and the angle is the angle from e2 to p
    assert q[1] == 0.0 and q[3] >= 0.0
    angle = 2 * math.atan2(math.hypot(q[0], q[2]), q[3])
    assert abs(angle - math.atan2(math.hypot(n[0], n[2]), n[1])) < 4e-15
    img = Q.orientation(q)
    q2 = Q.quat_from_orientation(img)
    # near -e2 the minimal rotation's axis is the direction of the transverse part (x, z):
    # it is as precise as those components, and a subnormal one carries fewer than 53 bits
    # (p = (1.1e-318, -1, 2.5e-323): an axis known to ~1e-5, found by hypothesis)
    tiny = np.finfo(float).tiny
    exact = all(c == 0.0 or abs(c) >= tiny for c in (n[0], n[2], img[0], img[2]))
    if exact and (img[0] != 0.0 or img[2] != 0.0 or (n[0] == 0.0 and n[2] == 0.0)):
        assert same_rotation(q2, q, 4e-15)
    else:  # the image lost an underflowing transverse part: at -e2 exactly the minimal
        # rotation's axis (any _|_ e2) is a convention: p = (5e-324, -1, 0) turns about -z,
        # its image (0, -1, 0) about x; both carry e2 to the same direction
        np.testing.assert_allclose(Q.orientation(q2), img, atol=4e-15)


def test_orientation_of_minus_e2():
    q = Q.quat_from_orientation([0.0, -1.0, 0.0])
    assert abs(q[3]) < 1e-16  # eta = 0: a half turn
    np.testing.assert_allclose(Q.orientation(q), [0, -1, 0], atol=1e-16)
    for eps in (1e-8, 1e-12, 1e-17, 1e-300, 2.2e-311):
        p = np.array([eps, -1.0, -eps])
        np.testing.assert_allclose(
            Q.orientation(Q.quat_from_orientation(p)), p / np.linalg.norm(p), atol=1e-16
        )


# ---------------------------------------------------------------------------- Euler angles
def passive_rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])


def passive_rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, s], [0, -s, c]])


angle = st.floats(-math.pi + 1e-3, math.pi - 1e-3)


@SETTINGS
@given(st.floats(1e-3, math.pi - 1e-3), angle, angle)
def test_euler_round_trip(theta, phi, psi):
    q = Q.quat_from_euler(theta, phi, psi)
    # Fig. 1B: phi about global x3, theta about the line of nodes, psi about body x3
    R = passive_rz(psi) @ passive_rx(theta) @ passive_rz(phi)
    np.testing.assert_allclose(Q.rotation_matrix(q), R, atol=4e-15)
    # eq. 16a: eta = 0.5 sqrt((1 + cos theta)(1 + cos(phi + psi)))
    assert (
        abs(abs(q[3]) - 0.5 * math.sqrt((1 + math.cos(theta)) * (1 + math.cos(phi + psi)))) < 1e-8
    )
    np.testing.assert_allclose(Q.euler_from_quat(q), (theta, phi, psi), atol=1e-11)


@SETTINGS
@given(quaternions())
def test_quat_euler_quat(q):
    theta, phi, psi = Q.euler_from_quat(q)
    assert 0.0 <= theta <= math.pi and -math.pi < phi <= math.pi and -math.pi < psi <= math.pi
    q2 = Q.quat_from_euler(theta, phi, psi)
    assert same_rotation(q2, q, 2e-15)


def test_euler_gimbal_lock():
    for theta in (0.0, math.pi):
        q = Q.quat_from_euler(theta, 0.7, -0.2)
        t, f, s = Q.euler_from_quat(q)
        assert abs(t - theta) < 4e-15
        np.testing.assert_allclose(
            Q.rotation_matrix(Q.quat_from_euler(t, f, s)), Q.rotation_matrix(q), atol=4e-15
        )


# ----------------------------------------------------------------------------- kinematics
vec = st.lists(st.floats(-10, 10), min_size=3, max_size=3).map(np.array)


@SETTINGS
@given(quaternions(), vec)
def test_quat_derivative(q, w):
    dq = Q.quat_derivative(q, w)
    np.testing.assert_allclose(dq, eq15_matrix(q) @ w, atol=4e-15)
    assert abs(q @ dq) < 1e-14  # |q| constant to first order
    # = q * (w, 0) / 2 and, for the matrix, dR/dt = -[w x] R (w in the body frame)
    np.testing.assert_allclose(dq, 0.5 * Q.quat_multiply(q, [*w, 0.0]), atol=1e-14)
    h = 1e-6
    dR = (Q.rotation_matrix(q + h * dq) - Q.rotation_matrix(q - h * dq)) / (2 * h)
    W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    np.testing.assert_allclose(
        dR, -W @ Q.rotation_matrix(q), atol=1e-7 * (1 + np.abs(w).max() ** 2)
    )


@settings(deadline=None, max_examples=25)
@given(quaternions(), vec, st.floats(1e-3, 2.0))
def test_exp_map_equals_integrated_eq15(q, w, dt):
    sol = solve_ivp(
        lambda t, y: eq15_matrix(y) @ w, (0, dt), q, method="DOP853", rtol=1e-13, atol=1e-15
    )
    q_ode = sol.y[:, -1]
    q_exp = Q.exp_map_update(q, w * dt)
    np.testing.assert_allclose(q_exp, q_ode, atol=1e-10)
    # the exact update is a body-frame rotation: R(q_new) = R(exp(v)) R(q)
    v = w * dt
    R_step = Rotation.from_rotvec(v).as_matrix().T
    np.testing.assert_allclose(Q.rotation_matrix(q_exp), R_step @ Q.rotation_matrix(q), atol=1e-13)


def test_exp_map_small_angles():
    q = Q.normalize([0.1, -0.3, 0.5, 0.8])
    for th in (0.0, 1e-12, 1e-6, 9.99e-4, 1.001e-3, 0.3):
        v = th * np.array([0.6, 0.0, -0.8])
        ref = Rotation.from_quat(q) * Rotation.from_rotvec(v)
        assert same_rotation(Q.exp_map_update(q, v), ref.as_quat(), 2e-16 * 8)


@SETTINGS
@given(quaternions(), quaternions(), quaternions())
def test_quat_multiply(p, q, r):
    np.testing.assert_allclose(
        Q.rotation_matrix(Q.quat_multiply(p, q)),
        Q.rotation_matrix(q) @ Q.rotation_matrix(p),
        atol=1e-14,
    )
    lhs = Q.quat_multiply(Q.quat_multiply(p, q), r)
    np.testing.assert_allclose(lhs, Q.quat_multiply(p, Q.quat_multiply(q, r)), atol=4e-15)
    np.testing.assert_allclose(Q.quat_multiply(p, [0, 0, 0, 1]), p, atol=0)


# ----------------------------------------------------------------- vectorised and numba use
def test_vectorised_wrappers_match_kernels():
    rng = np.random.default_rng(3)
    qs = Q.normalize(rng.normal(size=(4, 5, 4)))
    ws = rng.normal(size=(5, 3))
    assert Q.rotation_matrix(qs).shape == (4, 5, 3, 3)
    assert Q.quat_derivative(qs, ws).shape == (4, 5, 4)  # broadcast
    assert Q.exp_map_update(qs, ws[0]).shape == (4, 5, 4)
    t, f, s = Q.euler_from_quat(qs)
    assert t.shape == (4, 5)
    assert Q.quat_from_euler(t, f, 0.3).shape == (4, 5, 4)
    for i, j in np.ndindex(4, 5):
        q = qs[i, j]
        np.testing.assert_array_equal(Q.rotation_matrix(qs)[i, j], Q.nb_rotation_matrix(q))
        np.testing.assert_array_equal(
            Q.quat_derivative(qs, ws)[i, j], Q.nb_quat_derivative(q, ws[j])
        )
        np.testing.assert_array_equal(Q.orientation(qs)[i, j], Q.nb_orientation(q))
        np.testing.assert_array_equal(
            Q.quat_from_matrix(Q.rotation_matrix(qs))[i, j],
            Q.nb_quat_from_matrix(Q.nb_rotation_matrix(q)),
        )


@njit
def _spin(q, w, n, dt):
    """A user kernel calling the quaternion kernels from numba code."""
    for _ in range(n):
        q = Q.nb_exp_map_update(q, w * dt)
    return Q.nb_orientation(q), Q.nb_quat_from_orientation(Q.nb_orientation(q))


def test_kernels_callable_from_numba():
    q0 = Q.quat_from_orientation([1.0, 0.0, 0.0])
    w = np.array([0.0, 0.0, 2.0])  # tumbling about body x3
    p, qp = _spin(q0, w, 1000, math.pi / 2000)  # quarter turn about body x3
    np.testing.assert_allclose(p, Q.orientation(Q.exp_map_update(q0, w * math.pi / 2)), atol=1e-13)
    np.testing.assert_allclose(Q.orientation(qp), p, atol=4e-15)


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: Q.rotation_matrix([0, 0, 0, 0]), "q"),
        (lambda: Q.rotation_matrix([0, 0, math.nan, 1]), "q"),
        (lambda: Q.orientation([1, 0, 0]), "q"),
        (lambda: Q.normalize(np.zeros((3, 4))), "q"),
        (lambda: Q.rotation_matrix([0, 0, 1e-200, 0]), "q"),
        (lambda: Q.rotation_matrix([0, 0, 1e200, 0]), "q"),
        (lambda: Q.quat_from_orientation([0, 0, 0]), "p"),
        (lambda: Q.quat_from_orientation([1, math.inf, 0]), "p"),
        (lambda: Q.quat_from_orientation([1, 0]), "p"),
        (lambda: Q.quat_from_matrix(2 * np.eye(3)), "R"),
        (lambda: Q.quat_from_matrix(-np.eye(3)), "R"),
        (lambda: Q.quat_from_matrix(np.eye(2)), "R"),
        (lambda: Q.quat_from_euler(math.nan, 0, 0), "theta"),
        (lambda: Q.quat_from_euler(0, 0, math.inf), "psi"),
        (lambda: Q.quat_derivative([0, 0, 0, 1], [1, math.nan, 0]), "omega_body"),
        (lambda: Q.exp_map_update([0, 0, 0, 0], [1, 0, 0]), "q"),
        (lambda: Q.exp_map_update([0, 0, 0, 1], [1, 0]), "rotvec_body"),
        (lambda: Q.quat_multiply([1, 0, 0], [0, 0, 0, 1]), "p"),
    ],
)
def test_bad_input(call, name):
    with pytest.raises(ParameterError) as e:
        call()
    assert e.value.name == name
