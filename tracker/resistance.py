"""Stokes resistance of a rigid spheroid: the coefficients of the paper's eq. 5, 12 and 14.

Conventions (those of the paper): the body frame has axes x1, x2, x3 with the symmetry axis
along x2 (semi-axis ``b = beta * a``) and the two equal axes x1, x3 (semi-axis ``a``).
``beta > 1`` is a prolate spheroid (rod), ``beta = 1`` a sphere, ``beta < 1`` an oblate one.

The paper's closed forms (eq. 5 and 14) are 0/0 at ``beta = 1`` and are written for
``beta > 1`` only. Here every coefficient is written with ``w = 1 - 1/beta**2`` and

    S(w) = atanh(sqrt(w)) / sqrt(w)      (w > 0, prolate)
    S(w) = atan(sqrt(-w)) / sqrt(-w)     (w < 0, oblate)
    S(w) = sum_k w**k / (2k + 1)         (both, and the form used for |w| < 0.2)

so that the same expressions hold for prolate, spherical and oblate shapes and are smooth
through ``beta = 1``:

    alpha0 = gamma0 = (1 - (1 - w) S) / w     beta0 = 2 (1 - w) (S - 1) / w      (eq. 14)
    K11 = K33 = 16 beta w / ((3w - 1) S + 1)  K22 = 8 beta w / ((1 + w) S - 1)    (eq. 5)

Near ``w = 0`` the numerators' leading terms cancel exactly and each ratio becomes a power
series in ``w`` (see :func:`_series`). ``alpha0``, ``beta0``, ``gamma0`` are Jeffery's
dimensionless ellipsoid integrals ``abc * int_0^inf dl / ((a_i**2 + l) Delta)`` for the axes
x1, x2, x3; ``K_ii`` is Oberbeck's drag in units of ``pi * mu * a`` (eq. 1: ``F_H = pi a mu
K (u_f - u_p)``). Every function accepts scalars or numpy arrays (broadcast together) and
returns floats for scalar input.
"""

from __future__ import annotations

import numpy as np

from flowfem.errors import ParameterError

__all__ = [
    "rotational_resistance",
    "torque_coefficients",
    "torque_prefactors",
    "translational_coefficients",
    "translational_resistance",
]

_W_SERIES = 0.2  # |w| below which the power series is used
_N_TERMS = 32  # 0.2**32 / 65 ~ 7e-25: far below double precision
_K = np.arange(1, _N_TERMS + 1, dtype=float)
# Coefficients of w**(k-1), k = 1.._N_TERMS, of the four series (see the module docstring).
_SERIES = {
    "alpha": 1.0 / (2 * _K - 1) - 1.0 / (2 * _K + 1),
    "beta": 1.0 / (2 * _K + 1),
    "k11": 3.0 / (2 * _K - 1) - 1.0 / (2 * _K + 1),
    "k22": 1.0 / (2 * _K + 1) + 1.0 / (2 * _K - 1),
}


def _check_array(name: str, value) -> np.ndarray:
    """Return ``value`` as a float array after checking that every entry is finite and > 0."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a finite number > 0 (or an array of them)") from None
    if arr.size == 0 or not np.all(np.isfinite(arr)) or not np.all(arr > 0.0):
        bad = arr if arr.ndim == 0 else arr[~(np.isfinite(arr) & (arr > 0.0))][:3]
        shown = value if arr.ndim == 0 else f"array containing {bad.tolist()}"
        raise ParameterError(name, shown, "a finite number > 0 (or an array of them)")
    return arr


def _series(key: str, w: np.ndarray) -> np.ndarray:
    """Horner evaluation of ``sum_k c_k w**(k-1)`` for the series named ``key``."""
    out = np.zeros_like(w)
    for c in _SERIES[key][::-1]:
        out = out * w + c
    return out


def _coefficients(beta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(alpha0, beta0, K11, K22)`` for an array of aspect ratios (already checked)."""
    shape = beta.shape
    bb = beta.ravel()
    alpha0, beta0, k11, k22 = (np.empty_like(bb) for _ in range(4))
    # w = 1 - 1/beta^2 written without cancellation or overflow.
    w = (1.0 - 1.0 / bb) * (1.0 + 1.0 / bb)
    near = np.abs(w) < _W_SERIES
    pro = ~near & (bb > 1.0)
    obl = ~near & (bb < 1.0)

    if near.any():  # power series in w, exact through the sphere
        wn, bn = w[near], bb[near]
        alpha0[near] = _series("alpha", wn)
        beta0[near] = 2.0 * (1.0 - wn) * _series("beta", wn)
        k11[near] = 16.0 * bn / _series("k11", wn)
        k22[near] = 8.0 * bn / _series("k22", wn)

    if pro.any():  # S = atanh(e)/e with e = sqrt(w); atanh(e) = acosh(beta) exactly
        wp, bp = w[pro], bb[pro]
        t = 1.0 / bp**2  # = 1 - w
        s = np.arccosh(bp) / np.sqrt(wp)
        alpha0[pro] = (1.0 - t * s) / wp
        beta0[pro] = 2.0 * t * (s - 1.0) / wp
        k11[pro] = 16.0 * bp * wp / ((3.0 * wp - 1.0) * s + 1.0)
        k22[pro] = 8.0 * bp * wp / ((1.0 + wp) * s - 1.0)

    if obl.any():  # S = atan(sqrt(-w))/sqrt(-w) = beta acos(beta)/sqrt(1 - beta^2)
        bo = bb[obl]
        om = (1.0 - bo) * (1.0 + bo)  # 1 - beta^2 = -w beta^2
        s = bo * np.arctan2(np.sqrt(om), bo) / np.sqrt(om)
        b2 = bo**2
        # The w-forms multiplied through by beta^2 (no overflow as beta -> 0).
        alpha0[obl] = (s - b2) / om
        beta0[obl] = 2.0 * (1.0 - s) / om
        k11[obl] = 16.0 * bo * om / ((3.0 - 2.0 * b2) * s - b2)
        k22[obl] = 8.0 * bo * om / (b2 + (1.0 - 2.0 * b2) * s)

    return tuple(x.reshape(shape) for x in (alpha0, beta0, k11, k22))


def _out(x: np.ndarray):
    """Return a Python float for 0-d arrays, the array otherwise."""
    return float(x) if np.ndim(x) == 0 else x


def translational_coefficients(beta):
    """Dimensionless translational drag coefficients ``(K11, K22)`` of eq. 5.

    ``F_H = pi a mu K (u_f - u_p)`` (eq. 1) with ``K = diag(K11, K22, K33)`` in the body frame
    and ``K33 = K11``. These are Oberbeck's drag of a spheroid in units of ``pi * mu * a``,
    valid for every ``beta > 0``; both equal 6 for a sphere.

    Parameters
    ----------
    beta : float or array_like
        Aspect ratio ``b / a`` (> 0).

    Returns
    -------
    K11, K22 : float or numpy.ndarray
        Drag coefficient for motion along an equal axis (x1 or x3) and along the symmetry
        axis x2.

    Raises
    ------
    ParameterError
        If ``beta`` is not finite and positive.
    """
    _, _, k11, k22 = _coefficients(_check_array("beta", beta))
    return _out(k11), _out(k22)


def torque_coefficients(beta):
    """Dimensionless ellipsoid integrals ``(alpha0, beta0, gamma0)`` of eq. 14.

    ``alpha0 = gamma0`` belong to the equal axes x1, x3 and ``beta0`` to the symmetry axis
    x2; ``alpha0 + beta0 + gamma0 = 2`` and each is 2/3 for a sphere.

    Parameters
    ----------
    beta : float or array_like
        Aspect ratio ``b / a`` (> 0).

    Returns
    -------
    alpha0, beta0, gamma0 : float or numpy.ndarray

    Raises
    ------
    ParameterError
        If ``beta`` is not finite and positive.
    """
    alpha0, beta0, _, _ = _coefficients(_check_array("beta", beta))
    return _out(alpha0), _out(beta0), _out(alpha0.copy())


def _dimensional(a, beta, mu):
    a = _check_array("a", a)
    beta = _check_array("beta", beta)
    mu = _check_array("mu", mu)
    a, beta, mu = np.broadcast_arrays(a, beta, mu)
    return a, beta, mu, _coefficients(beta)


def translational_resistance(a, beta, mu):
    """Translational resistances ``(pi mu a K11, pi mu a K22)`` in N s/m (eq. 1 and 5).

    Parameters
    ----------
    a : float or array_like
        Equatorial semi-axis in m (> 0).
    beta : float or array_like
        Aspect ratio ``b / a`` (> 0).
    mu : float or array_like
        Dynamic viscosity in Pa s (> 0).

    Returns
    -------
    xi_1, xi_2 : float or numpy.ndarray
        Drag per unit velocity along an equal axis and along the symmetry axis.
    """
    a, beta, mu, (_, _, k11, k22) = _dimensional(a, beta, mu)
    f = np.pi * mu * a
    return _out(f * k11), _out(f * k22)


def torque_prefactors(a, beta, mu):
    """The prefactors ``(P1, P2, P3)`` of eq. 12a-c in N m s.

    ``P1 = 16 pi mu a^3 beta / (3 (beta^2 beta0 + gamma0))``,
    ``P2 = 32 pi mu a^3 beta / (3 (gamma0 + alpha0))``,
    ``P3 = 16 pi mu a^3 beta / (3 (beta^2 beta0 + alpha0))``, so that eq. 12 reads
    ``T1 = P1 [(beta^2 - 1) d1 + (beta^2 + 1)(w1_f - w1_p)]``, ``T2 = P2 (w2_f - w2_p)``,
    ``T3 = P3 [(1 - beta^2) d3 + (1 + beta^2)(w3_f - w3_p)]``. ``P1 = P3`` since
    ``alpha0 = gamma0``.

    Parameters
    ----------
    a : float or array_like
        Equatorial semi-axis in m (> 0).
    beta : float or array_like
        Aspect ratio ``b / a`` (> 0).
    mu : float or array_like
        Dynamic viscosity in Pa s (> 0).

    Returns
    -------
    P1, P2, P3 : float or numpy.ndarray
    """
    a, beta, mu, (alpha0, beta0, _, _) = _dimensional(a, beta, mu)
    gamma0 = alpha0
    c = np.pi * mu * a**3 * beta / 3.0
    p1 = 16.0 * c / (beta**2 * beta0 + gamma0)
    p2 = 32.0 * c / (gamma0 + alpha0)
    p3 = 16.0 * c / (beta**2 * beta0 + alpha0)
    return _out(p1), _out(p2), _out(p3)


def rotational_resistance(a, beta, mu):
    """Rotational resistances ``(C_perp, C_par)`` in N m s from eq. 12.

    ``C_perp = 16 pi mu a^3 beta (beta^2 + 1) / (3 (beta^2 beta0 + gamma0))`` is the torque per
    unit relative angular velocity about an equal axis (x1 or x3, "transverse" tumbling) and
    ``C_par = 32 pi mu a^3 beta / (3 (gamma0 + alpha0))`` that about the symmetry axis x2
    (spin). Both are ``8 pi mu a^3`` for a sphere. These are Jeffery's (1922) resistances.

    Parameters
    ----------
    a : float or array_like
        Equatorial semi-axis in m (> 0).
    beta : float or array_like
        Aspect ratio ``b / a`` (> 0).
    mu : float or array_like
        Dynamic viscosity in Pa s (> 0).

    Returns
    -------
    C_perp, C_par : float or numpy.ndarray
    """
    p1, p2, _ = torque_prefactors(a, beta, mu)
    beta = np.asarray(beta, dtype=float)
    return _out((beta**2 + 1.0) * np.asarray(p1)), _out(np.asarray(p2))
