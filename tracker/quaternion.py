"""Euler parameters (unit quaternions) of the cell's orientation: eq. 4, 15 and 16.

A quaternion is stored as ``q = (eps1, eps2, eps3, eta)``, scalar ``eta`` LAST. ``R(q)`` of
eq. 4 maps global to body coordinates, ``x_body = R @ x_global``: the rows of ``R`` are the
body axes, and the cell's orientation (symmetry axis, body x2) is ``p = R.T @ e2 = R[1, :]``.
With the Hamilton product ``*`` (:func:`quat_multiply`), ``R(p * q) = R(q) @ R(p)``, eq. 15 is
``dq/dt = q * (omega_body, 0) / 2`` and a body-frame rotation ``r`` acts as ``q <- q * r``.

Every operation comes twice: ``nb_<name>``, a numba kernel (``@njit(cache=True)``) on one
quaternion, taking and returning small float64 arrays, callable from numba code, unchecked;
and ``<name>``, the numpy wrapper: it checks its input (raising ``ParameterError``), takes
stacks ``(..., 4)``, ``(..., 3)``, ``(..., 3, 3)`` (broadcast together) and loops the kernel.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from flowfem.errors import ParameterError


@njit(cache=True)
def nb_normalize(q):
    """``q / |q|`` (no check for zero)."""
    return q / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])


@njit(cache=True)
def nb_quat_multiply(p, q):
    """Hamilton product ``p * q`` with the scalar last."""
    return np.array(
        [
            p[3] * q[0] + q[3] * p[0] + p[1] * q[2] - p[2] * q[1],
            p[3] * q[1] + q[3] * p[1] + p[2] * q[0] - p[0] * q[2],
            p[3] * q[2] + q[3] * p[2] + p[0] * q[1] - p[1] * q[0],
            p[3] * q[3] - p[0] * q[0] - p[1] * q[1] - p[2] * q[2],
        ]
    )


@njit(cache=True)
def nb_rotation_matrix(q):
    """Eq. 4, in the homogeneous form that is exactly orthogonal for any ``q != 0``."""
    e1, e2, e3, h = q[0], q[1], q[2], q[3]
    s = 1.0 / (e1 * e1 + e2 * e2 + e3 * e3 + h * h)
    r = np.empty((3, 3))
    r[0, 0] = 1.0 - 2.0 * s * (e2 * e2 + e3 * e3)
    r[0, 1] = 2.0 * s * (e1 * e2 + e3 * h)
    r[0, 2] = 2.0 * s * (e1 * e3 - e2 * h)
    r[1, 0] = 2.0 * s * (e2 * e1 - e3 * h)
    r[1, 1] = 1.0 - 2.0 * s * (e3 * e3 + e1 * e1)
    r[1, 2] = 2.0 * s * (e2 * e3 + e1 * h)
    r[2, 0] = 2.0 * s * (e3 * e1 + e2 * h)
    r[2, 1] = 2.0 * s * (e3 * e2 - e1 * h)
    r[2, 2] = 1.0 - 2.0 * s * (e1 * e1 + e2 * e2)
    return r


@njit(cache=True)
def nb_orientation(q):
    """Orientation ``p = R(q)[1, :]`` (global components of body x2)."""
    return nb_rotation_matrix(q)[1].copy()


@njit(cache=True)
def nb_quat_from_orientation(p):
    """Minimal rotation taking body x2 to ``p`` (``p != 0``, any length); ``eta >= 0``."""
    m = max(abs(p[0]), abs(p[1]), abs(p[2]))  # scale first: no under/overflow
    x, y, z = p[0] / m, p[1] / m, p[2] / m
    n = math.sqrt(x * x + y * y + z * z)
    x, y, z = x / n, y / n, z / n
    rho = math.hypot(x, z)  # sine of the angle from e2 to p (hypot: no underflow)
    c = math.sqrt(2.0 * (1.0 + abs(y)))  # half-angle cos and sin: 1 -+ y = rho^2 / (1 +- y)
    eta, s = (0.5 * c, rho / c) if y >= 0.0 else (rho / c, 0.5 * c)  # (no cancellation)
    mx = max(abs(x), abs(z))  # axis e2 x p = (z, 0, -x), rescaled (x, z may be subnormal)
    if mx > 0.0:
        u, w = z / mx, -x / mx
        r = math.hypot(u, w)
        return np.array([s * u / r, 0.0, s * w / r, eta])
    return np.array([s, 0.0, 0.0, eta])  # p = -e2 (or e2): any axis _|_ e2 will do; take x1


@njit(cache=True)
def nb_quat_from_matrix(r):
    """Shepperd's method: eq. 16 without its ``eta != 0`` restriction; returns ``eta >= 0``.

    ``m = 4 q q^T`` from sums and differences of ``R`` (``4 eta eps1 = a23 - a32`` as in eq. 16a,
    ``4 eps1^2 = 1 + 2 a11 - tr R``, ...); ``q`` is its column with the largest diagonal.
    """
    t = r[0, 0] + r[1, 1] + r[2, 2]
    m = np.empty((4, 4))
    for i in range(3):
        m[i, i] = 1.0 + 2.0 * r[i, i] - t
    m[3, 3] = 1.0 + t
    m[0, 1] = m[1, 0] = r[0, 1] + r[1, 0]
    m[0, 2] = m[2, 0] = r[0, 2] + r[2, 0]
    m[1, 2] = m[2, 1] = r[1, 2] + r[2, 1]
    m[0, 3] = m[3, 0] = r[1, 2] - r[2, 1]
    m[1, 3] = m[3, 1] = r[2, 0] - r[0, 2]
    m[2, 3] = m[3, 2] = r[0, 1] - r[1, 0]
    k = np.argmax(np.array([m[0, 0], m[1, 1], m[2, 2], m[3, 3]]))
    q = m[:, k] / (2.0 * math.sqrt(m[k, k]))
    return nb_normalize(q if q[3] >= 0.0 else -q)


@njit(cache=True)
def nb_quat_from_euler(theta, phi, psi):
    """Z-x-z Euler angles (Fig. 1B) to Euler parameters, as in eq. 16a."""
    ch, sh = math.cos(0.5 * theta), math.sin(0.5 * theta)
    sp, dm = 0.5 * (phi + psi), 0.5 * (phi - psi)
    return np.array([sh * math.cos(dm), sh * math.sin(dm), ch * math.sin(sp), ch * math.cos(sp)])


@njit(cache=True)
def _wrap(x):
    """Angle ``x`` in (-2 pi, 2 pi] brought into (-pi, pi]."""
    return x - 2.0 * math.pi if x > math.pi else (x + 2.0 * math.pi if x <= -math.pi else x)


@njit(cache=True)
def nb_euler_from_quat(q):
    """``(theta, phi, psi)``: theta in [0, pi], phi, psi in (-pi, pi]; lock splits phi +- psi."""
    e1, e2, e3, h = q[0], q[1], q[2], q[3]
    theta = 2.0 * math.atan2(math.sqrt(e1 * e1 + e2 * e2), math.sqrt(h * h + e3 * e3))
    sp = math.atan2(e3, h)  # (phi + psi) / 2
    dm = math.atan2(e2, e1)  # (phi - psi) / 2
    return np.array([theta, _wrap(sp + dm), _wrap(sp - dm)])


@njit(cache=True)
def nb_quat_derivative(q, w):
    """Eq. 15: ``dq/dt`` for body-frame angular velocity ``w``; the same as ``q * (w, 0) / 2``."""
    return 0.5 * nb_quat_multiply(q, np.array([w[0], w[1], w[2], 0.0]))


@njit(cache=True)
def nb_exp_map_update(q, v):
    """``q * exp(v / 2)``: rotate the body by the body-frame rotation vector ``v``."""
    th = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    # sin(th/2)/th, by its series for small th (error < th^6 / 645120)
    s = 0.5 - th * th / 48.0 + th**4 / 3840.0 if th < 1e-3 else math.sin(0.5 * th) / th
    dq = np.array([s * v[0], s * v[1], s * v[2], math.cos(0.5 * th)])
    return nb_normalize(nb_quat_multiply(q, dq))


def _batch(code, n_out):
    """The compiled batch loop of kernel ``code`` (codes 7-9 take [q, v] rows; matrices
    travel flattened). ``code`` is a constant of each loop, so numba prunes the other
    branches: a kernel compiles on its first use (one loop over all ten compiled them all)."""

    @njit(cache=True)
    def loop(xs):
        out = np.empty((xs.shape[0], n_out))
        for i in range(xs.shape[0]):
            x = xs[i]
            if code == 0:
                r = nb_normalize(x)
            elif code == 1:
                r = nb_orientation(x)
            elif code == 2:
                r = nb_quat_from_orientation(x)
            elif code == 3:
                r = nb_euler_from_quat(x)
            elif code == 4:
                r = nb_quat_from_euler(x[0], x[1], x[2])
            elif code == 5:
                r = nb_rotation_matrix(x).ravel()
            elif code == 6:
                r = nb_quat_from_matrix(x.reshape((3, 3)))
            elif code == 7:
                r = nb_quat_multiply(x[:4], x[4:])
            elif code == 8:
                r = nb_quat_derivative(x[:4], x[4:])
            else:
                r = nb_exp_map_update(x[:4], x[4:])
            for j in range(n_out):
                out[i, j] = r[j]
        return out

    return loop


_LOOPS = tuple(_batch(c, n) for c, n in enumerate((4, 3, 4, 3, 4, 9, 4, 4, 4, 4)))


def _vectors(name: str, x, n: int, nonzero: bool = False) -> np.ndarray:
    """``x`` as a C-contiguous float array of shape ``(..., n)``, finite (and nonzero)."""
    shape_msg = f"an array of shape (..., {n})"
    try:
        arr = np.ascontiguousarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, x, shape_msg) from None
    if arr.ndim < 1 or arr.shape[-1] != n:
        raise ParameterError(name, f"array of shape {arr.shape}", shape_msg)
    if not np.all(np.isfinite(arr)):
        raise ParameterError(name, x, f"{shape_msg} of finite numbers")
    m = np.max(np.abs(arr), axis=-1)
    lo, hi = (1e-150, 1e150) if n == 4 else (0.0, np.inf)  # kernels square |q|: no under/overflow
    if nonzero and np.any((m <= lo) | (m >= hi)):
        raise ParameterError(name, x, f"{shape_msg} of nonzero length (max |x_i| in ({lo}, {hi}))")
    return arr


def _unary(code: int, arr: np.ndarray) -> np.ndarray:
    """Kernel ``code`` over the last axis of ``arr``; the loop's own row length comes out."""
    out = _LOOPS[code](arr.reshape(-1, arr.shape[-1]))
    return out.reshape(arr.shape[:-1] + out.shape[-1:])


def _binary(code: int, qname: str, q, vname: str, v, nv: int) -> np.ndarray:
    qa = _vectors(qname, q, 4, nonzero=True)
    va = _vectors(vname, v, nv)
    lead = np.broadcast_shapes(qa.shape[:-1], va.shape[:-1])
    qf = np.broadcast_to(qa, lead + (4,)).reshape(-1, 4)
    vf = np.broadcast_to(va, lead + (nv,)).reshape(-1, nv)
    return _LOOPS[code](np.concatenate([qf, vf], axis=1)).reshape(lead + (4,))


def normalize(q) -> np.ndarray:
    """Unit quaternion ``q / |q|``; ``q`` of shape ``(..., 4)``, nonzero."""
    return _unary(0, _vectors("q", q, 4, nonzero=True))


def quat_multiply(p, q) -> np.ndarray:
    """Hamilton product ``p * q`` (scalar last); ``R(p * q) = R(q) @ R(p)`` with eq. 4's R."""
    return _binary(7, "p", p, "q", q, 4)


def rotation_matrix(q) -> np.ndarray:
    """Eq. 4: the matrix ``R(q)``, ``x_body = R @ x_global``, shape ``(..., 3, 3)``.

    Written as ``R = ((eta^2 - |eps|^2) I + 2 eps eps^T - 2 eta [eps x]) / |q|^2``, which is
    eq. 4 for a unit ``q`` and exactly orthogonal (det 1) for any nonzero ``q``.
    """
    return _unary(5, _vectors("q", q, 4, nonzero=True)).reshape(np.shape(q)[:-1] + (3, 3))


def orientation(q) -> np.ndarray:
    """The cell's orientation ``p = R(q).T @ e2 = R(q)[1, :]`` (unit, global frame)."""
    return _unary(1, _vectors("q", q, 4, nonzero=True))


def quat_from_orientation(p) -> np.ndarray:
    """A unit quaternion whose body x2 axis points along ``p`` (``orientation(q) = p/|p|``).

    The minimal rotation from e2 to ``p`` (axis ``e2 x p``: ``eps2 = 0``, ``eta >= 0``) by
    half-angle formulas free of cancellation; for ``p = -e2`` (``eta = 0``) the axis is x1.
    """
    return _unary(2, _vectors("p", p, 3, nonzero=True))


def quat_from_matrix(R) -> np.ndarray:
    """Eq. 16 done robustly (Shepperd 1978): the unit quaternion, ``eta >= 0``, of ``R``.

    Pivots on the largest of ``eta^2, eps_i^2``: accurate for every rotation, 180-degree ones
    (``eta = 0``, where eq. 16a divides by 0) included. ``R`` (..., 3, 3): rotations to 1e-6.
    """
    if np.shape(R)[-2:] != (3, 3):
        raise ParameterError("R", f"array of shape {np.shape(R)}", "an array of shape (..., 3, 3)")
    ra = _vectors("R", np.reshape(R, np.shape(R)[:-2] + (9,)), 9).reshape(np.shape(R))
    gram = np.einsum("...ki,...kj->...ij", ra, ra) - np.eye(3)
    if not (np.all(np.abs(gram) <= 1e-6) and np.all(np.linalg.det(ra) > 0.0)):
        raise ParameterError("R", R, "a rotation matrix (R^T R = I, det R = 1)")
    return _unary(6, ra.reshape(ra.shape[:-2] + (9,)))


def quat_from_euler(theta, phi, psi) -> np.ndarray:
    """Euler parameters of the z-x-z Euler angles of Fig. 1B (eq. 16a; Goldstein's convention).

    ``R = Rz(psi) @ Rx(theta) @ Rz(phi)``, passive ``Rz(a) = [[c, s, 0], [-s, c, 0], [0, 0, 1]]``,
    ``Rx(a) = [[1, 0, 0], [0, c, s], [0, -s, c]]``: phi about global x3, theta about the line of
    nodes, psi about body x3; ``eta = cos(theta/2) cos((phi+psi)/2)``, ``eps1 = sin(theta/2)
    cos((phi-psi)/2)``, ``eps2 = sin(theta/2) sin((phi-psi)/2)``, ``eps3 = cos(theta/2)
    sin((phi+psi)/2)``. Radians, broadcast together; returns shape ``(..., 4)``.
    """
    angles = [np.asarray(x, dtype=float) for x in (theta, phi, psi)]
    for name, x in zip(("theta", "phi", "psi"), angles, strict=True):
        if not np.all(np.isfinite(x)):
            raise ParameterError(name, x, "a finite angle in radians")
    return _unary(4, np.ascontiguousarray(np.stack(np.broadcast_arrays(*angles), axis=-1)))


def euler_from_quat(q):
    """Z-x-z Euler angles ``(theta, phi, psi)`` of ``q`` (inverse of :func:`quat_from_euler`).

    ``theta`` in [0, pi], ``phi`` and ``psi`` in (-pi, pi]. At gimbal lock (``theta = 0``
    or ``pi``) only ``phi + psi`` or ``phi - psi`` is defined; it is split evenly. Returns
    three floats, or three arrays of shape ``q.shape[:-1]``.
    """
    out = _unary(3, _vectors("q", q, 4, nonzero=True))
    return tuple(float(v) for v in out) if out.ndim == 1 else tuple(np.moveaxis(out, -1, 0))


def quat_derivative(q, omega_body) -> np.ndarray:
    """Eq. 15: ``dq/dt`` for the body-frame angular velocity ``omega_body`` (rad/s).

    ``dq/dt = 0.5 [[eta, -e3, e2], [e3, eta, -e1], [-e2, e1, eta], [-e1, -e2, -e3]] @ omega``,
    i.e. ``q * (omega, 0) / 2``; it keeps ``q . dq/dt = 0`` exactly. ``q`` is not normalised.
    """
    return _binary(8, "q", q, "omega_body", omega_body, 3)


def exp_map_update(q, rotvec_body) -> np.ndarray:
    """Rotate the body by the body-frame rotation vector ``rotvec_body`` (rad): ``q * exp``.

    Returns the unit ``q * (sin(|v|/2) v/|v|, cos(|v|/2))``: the exact solution of eq. 15 over
    ``dt`` for constant body ``omega`` with ``rotvec_body = omega * dt``; R -> R(exp) @ R(q).
    """
    return _binary(9, "q", q, "rotvec_body", rotvec_body, 3)
