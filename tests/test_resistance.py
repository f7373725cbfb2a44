"""Tests of tracker.resistance and tracker.shape against independent calculations.

The reference is a direct numerical quadrature of the ellipsoid integrals (Jeffery 1922;
Oberbeck 1876) with two different substitutions, checked against each other, against the
sphere's exact values and against Carlson's symmetric elliptic integrals.
"""

import dataclasses
import math
import warnings

import numpy as np
import pytest
from scipy.constants import Boltzmann
from scipy.integrate import IntegrationWarning, quad
from scipy.special import elliprd, elliprf

from flowfem.errors import ParameterError
from tracker.resistance import (
    rotational_resistance,
    torque_coefficients,
    torque_prefactors,
    translational_coefficients,
    translational_resistance,
)
from tracker.shape import CellShape, Fluid

EPSREL = 2e-14  # quadpack's floor is 50 machine epsilons
QUAD_OK = 1e-13  # largest relative error estimate accepted from quad


# ---------------------------------------------------------------- independent quadrature
def _quad(f, lo, hi, points=None):
    with warnings.catch_warnings():  # "roundoff detected" near the floor: check the estimate
        warnings.simplefilter("ignore", IntegrationWarning)
        val, err = quad(f, lo, hi, points=points, epsabs=0.0, epsrel=EPSREL, limit=400)
    assert err <= QUAD_OK * abs(val)
    return val


def integrals_tan(axes):
    """``(chi, alpha_1, alpha_2, alpha_3)``, dimensional, with ``l = c tan^2(t)``, t in [0, pi/2].

    ``chi = int_0^inf dl / Delta``, ``alpha_i = int_0^inf dl / ((a_i^2 + l) Delta)``. The
    integrand is written without tan/cos singularities; breakpoints at ``l = a_i^2``.
    """
    s2 = np.asarray(axes, float) ** 2
    c = s2.max()
    pts = sorted({math.atan(math.sqrt(x / c)) for x in s2})

    def f(t, i):
        sn, cs = math.sin(t), math.cos(t)
        g = s2 * cs * cs + c * sn * sn  # (a_i^2 + l) cos^2 t
        v = 2.0 * c * sn / math.sqrt(g[0] * g[1] * g[2])
        return v if i < 0 else v * cs * cs / g[i]

    return np.array([_quad(lambda t, i=i: f(t, i), 0.0, math.pi / 2, pts) for i in (-1, 0, 1, 2)])


def integrals_split(axes):
    """The same integrals as three finite pieces: ``[0, m]`` in l, ``[m, M]`` in ``log l`` and
    ``[M, inf)`` with ``l = M / u^2``, where ``m, M`` are the smallest and largest ``a_i^2``."""
    s2 = np.asarray(axes, float) ** 2
    m, M = s2.min(), s2.max()

    def f(lam, i):
        v = 1.0 / math.sqrt((s2[0] + lam) * (s2[1] + lam) * (s2[2] + lam))
        return v if i < 0 else v / (s2[i] + lam)

    out = []
    for i in (-1, 0, 1, 2):
        v = _quad(lambda x, i=i: f(x, i), 0.0, m)
        if M > m:
            v += _quad(lambda s, i=i: f(m * math.exp(s), i) * m * math.exp(s), 0.0, math.log(M / m))
        v += _quad(lambda u, i=i: f(M / u**2, i) * 2.0 * M / u**3 if u > 0 else 0.0, 0.0, 1.0)
        out.append(v)
    return np.array(out)


def integrals_carlson(axes):
    s2 = np.asarray(axes, float) ** 2
    x, y, z = s2
    return np.array(
        [
            2 * elliprf(x, y, z),
            2 / 3 * elliprd(y, z, x),
            2 / 3 * elliprd(x, z, y),
            2 / 3 * elliprd(x, y, z),
        ]
    )


def reference(beta, a=1.0, mu=1.0):
    """Oberbeck drag, Jeffery's integrals and rotational resistances of the spheroid (a, b, a)."""
    axes = np.array([a, beta * a, a])
    chi, *al = integrals_tan(axes)
    s2 = axes**2
    abc = axes.prod()
    drag = [16 * math.pi * mu / (chi + s2[i] * al[i]) for i in range(3)]
    rot = []
    for j, k in ((1, 2), (0, 2), (0, 1)):  # about x1, x2, x3
        rot.append(16 * math.pi * mu * (s2[j] + s2[k]) / (3 * (s2[j] * al[j] + s2[k] * al[k])))
    return {
        "K11": drag[0] / (math.pi * mu * a),
        "K22": drag[1] / (math.pi * mu * a),
        "K33": drag[2] / (math.pi * mu * a),
        "alpha0": abc * al[0],
        "beta0": abc * al[1],
        "gamma0": abc * al[2],
        "C_perp": rot[0],
        "C_par": rot[1],
        "C_3": rot[2],
    }


def computed(beta, a=1.0, mu=1.0):
    """The module's values, keyed as in :func:`reference`, and ``(C_perp, C_par)``."""
    k11, k22 = translational_coefficients(beta)
    al, be, ga = torque_coefficients(beta)
    got = {"K11": k11, "K22": k22, "K33": k11, "alpha0": al, "beta0": be, "gamma0": ga}
    return got, rotational_resistance(a, beta, mu)


THRESH = [1 / math.sqrt(0.8), 1 / math.sqrt(1.2)]  # |w| = 0.2, where the series takes over
BETAS = sorted(
    list(np.logspace(-2, 2, 41))
    + [1 - 1e-9, 1 + 1e-9, 1 - 1e-6, 1 + 1e-6, 1.0, 1e-3, 1e3]
    + [t * (1 + s) for t in THRESH for s in (-1e-12, 1e-12)]
)


def test_quadrature_is_accurate():
    """The two substitutions agree, match Carlson's forms and the sphere's exact values."""
    for axes in [(1.0, 1.0, 1.0), (2.0, 2.0, 2.0), (1.0, 3.0, 1.0), (1.0, 0.05, 1.0), (1, 2, 3)]:
        t, s, c = integrals_tan(axes), integrals_split(axes), integrals_carlson(axes)
        np.testing.assert_allclose(t, s, rtol=1e-14)
        np.testing.assert_allclose(t, c, rtol=1e-14)
        if len(set(axes)) == 1:
            r = axes[0]
            np.testing.assert_allclose(t, [2 / r, *(3 * [2 / (3 * r**3)])], rtol=1e-15)
        # the identity sum_i alpha_i = 2 / abc holds for the quadrature too
        assert abs(np.prod(axes) * t[1:].sum() - 2.0) < 1e-14


def test_coefficients_match_quadrature():
    worst = 0.0
    for beta in BETAS:
        ref = reference(beta)
        got, (cp, cpar) = computed(beta)
        p1, p2, p3 = torque_prefactors(1.0, beta, 1.0)
        got["C_perp"], got["C_par"], got["C_3"] = cp, cpar, p3 * (1 + beta**2)
        assert math.isclose(p1 * (1 + beta**2), cp, rel_tol=1e-15)
        assert math.isclose(p2, cpar, rel_tol=1e-15)
        for key, val in got.items():
            err = abs(val / ref[key] - 1.0)
            worst = max(worst, err)
            assert err <= 1e-12, (beta, key, val, ref[key])
    print(f"largest relative error vs quadrature: {worst:.2e}")


def test_dimensional_scaling():
    a, mu, beta = 0.7e-6, 8.88e-4, 3.3
    ref = reference(beta, a, mu)
    cp, cpar = rotational_resistance(a, beta, mu)
    x1, x2 = translational_resistance(a, beta, mu)
    assert math.isclose(cp, ref["C_perp"], rel_tol=1e-12)
    assert math.isclose(cpar, ref["C_par"], rel_tol=1e-12)
    assert math.isclose(x1, math.pi * mu * a * ref["K11"], rel_tol=1e-12)
    assert math.isclose(x2, math.pi * mu * a * ref["K22"], rel_tol=1e-12)


def test_sum_rule_and_sphere():
    b = np.logspace(-4, 4, 201)
    al, be, ga = torque_coefficients(b)
    np.testing.assert_allclose(al + be + ga, 2.0, rtol=0, atol=2e-15)
    np.testing.assert_array_equal(al, ga)
    assert translational_coefficients(1.0) == (6.0, 6.0)
    for v in torque_coefficients(1.0):
        assert math.isclose(v, 2 / 3, rel_tol=1e-15)
    a, mu = 0.5e-6, 1e-3
    for c in rotational_resistance(a, 1.0, mu):
        assert math.isclose(c, 8 * math.pi * mu * a**3, rel_tol=1e-15)
    p = torque_prefactors(a, 1.0, mu)
    np.testing.assert_allclose(p, np.array([4, 8, 4]) * math.pi * mu * a**3, rtol=1e-15)


def test_smooth_through_sphere():
    """No NaN near 1; the change at 1 +- d is about slope * d; no jump where the series switches."""
    for d in (1e-9, 1e-6):
        for beta in (1 - d, 1 + d):
            k, (cp, cpar) = computed(beta)
            for key, ref in (("K11", 6.0), ("K22", 6.0), ("alpha0", 2 / 3), ("beta0", 2 / 3)):
                assert np.isfinite(k[key])
                assert abs(k[key] / ref - 1) < 2 * d  # slopes d ln f / d beta are all < 2
    # centred difference slopes agree at two step sizes (smooth, no kink at beta = 1)
    for f in (lambda b: translational_coefficients(b)[0], lambda b: torque_coefficients(b)[1]):
        s1 = (f(1 + 1e-4) - f(1 - 1e-4)) / 2e-4
        s2 = (f(1 + 1e-2) - f(1 - 1e-2)) / 2e-2
        assert abs(s1 / s2 - 1) < 1e-3
    for t in THRESH:
        lo = np.array(computed(t * (1 - 1e-15))[0]["K22"])
        hi = np.array(computed(t * (1 + 1e-15))[0]["K22"])
        assert abs(hi / lo - 1) < 1e-14


def test_slender_body_limit():
    for beta in (1e3, 1e4):
        k11, k22 = translational_coefficients(beta)
        L, e = math.log(2 * beta), 1 / beta**2
        # leading slender-body forms (for a spheroid they are exact to O(1/beta^2))
        assert abs(k22 / (8 * beta / (2 * L - 1)) - 1) < 2 * e
        assert abs(k11 / (16 * beta / (2 * L + 1)) - 1) < 2 * e
        # next order in 1/beta^2
        assert abs(k22 / (8 * beta * (1 - e) / (2 * L - 1 - e / 2)) - 1) < 1e-12
        assert abs(k11 / (16 * beta * (1 - e) / (2 * L + 1 - e * (2 * L + 0.5))) - 1) < 1e-12
        cp, _ = rotational_resistance(1.0, beta, 1.0)
        assert abs(cp / (16 * math.pi * beta**3 / (3 * (2 * L - 1))) - 1) < 10 * L * e


def test_disc_limit():
    for beta in (1e-8, 1e-12):
        k11, k22 = translational_coefficients(beta)
        assert abs(k11 / (32 / (3 * math.pi)) - 1) < beta * 1.01  # edgewise, 32/3 mu a U
        assert abs(k22 / (16 / math.pi) - 1) < beta  # broadside, 16 mu a U
        for c in rotational_resistance(1.0, beta, 1.0):
            assert abs(c / (32 / 3) - 1) < 2 * beta  # 32/3 mu a^3 about any axis


def test_reference_numbers():
    np.testing.assert_allclose(translational_coefficients(2.0), (8.273394, 7.223646), atol=1e-6)
    np.testing.assert_allclose(translational_coefficients(4.0), (12.338991, 9.587657), atol=1e-6)
    np.testing.assert_allclose(translational_coefficients(0.5), (4.756245, 5.431832), atol=1e-6)
    np.testing.assert_allclose(torque_coefficients(2.0)[:2], (0.826436, 0.347128), atol=1e-6)
    np.testing.assert_allclose(torque_coefficients(4.0)[:2], (0.924593, 0.150814), atol=1e-6)


def perrin_koenig(a_sym, b_eq, mu):
    """Rotational friction of a spheroid (Perrin 1934, as corrected by Koenig 1975).

    ``a_sym`` is the semi-axis of symmetry, ``b_eq`` the equatorial one. Returns
    ``(about an equatorial axis, about the symmetry axis)``.
    """
    d = a_sym**2 - b_eq**2
    if d > 0:
        S = 2 / math.sqrt(d) * math.log((a_sym + math.sqrt(d)) / b_eq)
    else:
        S = 2 / math.sqrt(-d) * math.atan(math.sqrt(-d) / a_sym)
    f_eq = 32 * math.pi / 3 * mu * (a_sym**4 - b_eq**4) / ((2 * a_sym**2 - b_eq**2) * S - 2 * a_sym)
    f_ax = 32 * math.pi / 3 * mu * d * b_eq**2 / (2 * a_sym - b_eq**2 * S)
    return f_eq, f_ax


def test_rotational_vs_perrin():
    a, mu = 0.5e-6, 1e-3
    for beta in list(np.logspace(-1.7, -0.1, 9)) + list(np.logspace(0.1, 1.7, 9)):
        ref = perrin_koenig(beta * a, a, mu)
        np.testing.assert_allclose(rotational_resistance(a, beta, mu), ref, rtol=1e-12)
    kT = Boltzmann * 298.15
    dr = [kT / c for c in perrin_koenig(2 * a, a, mu)]
    np.testing.assert_allclose(dr, (0.435, 0.812), atol=5e-4)
    cell = CellShape(a=a, beta=2.0)
    d = cell.rotational_diffusivities(Fluid(viscosity=mu, temperature=298.15))
    np.testing.assert_allclose(d, (dr[0], dr[1], dr[0]), rtol=1e-12)


def test_array_input():
    b = np.array([[0.3, 1.0], [1 + 1e-7, 17.0]])
    k11, k22 = translational_coefficients(b)
    al, be, ga = torque_coefficients(b)
    assert k11.shape == b.shape and al.shape == b.shape
    for idx in np.ndindex(b.shape):
        assert (k11[idx], k22[idx]) == translational_coefficients(float(b[idx]))
        assert be[idx] == torque_coefficients(float(b[idx]))[1]
    cp, cpar = rotational_resistance(np.array([1e-6, 2e-6]), 2.0, 1e-3)
    assert math.isclose(cp[1] / cp[0], 8.0, rel_tol=1e-14)
    assert isinstance(translational_coefficients(2.0)[0], float)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "x", [1.0, -2.0], [1.0, math.nan]])
def test_bad_beta(bad):
    for f in (translational_coefficients, torque_coefficients):
        with pytest.raises(ParameterError) as e:
            f(bad)
        assert e.value.name == "beta" and "> 0" in str(e.value)
    with pytest.raises(ParameterError, match="beta"):
        rotational_resistance(1.0, bad, 1.0)


@pytest.mark.parametrize("name", ["a", "mu"])
@pytest.mark.parametrize("bad", [0.0, -1e-6, math.nan])
def test_bad_dimensional(name, bad):
    kw = {"a": 1e-6, "beta": 2.0, "mu": 1e-3, name: bad}
    for f in (rotational_resistance, torque_prefactors, translational_resistance):
        with pytest.raises(ParameterError) as e:
            f(**kw)
        assert e.value.name == name


# ---------------------------------------------------------------------------- shape.py
def test_cell_shape_properties():
    c = CellShape.ecoli()
    assert (c.a, c.b, c.beta, c.density) == (0.5e-6, 2e-6, 4.0, 1040.0)
    assert math.isclose(c.volume, 4 / 3 * math.pi * 0.5e-6 * 0.5e-6 * 2e-6, rel_tol=1e-15)
    assert math.isclose(c.mass, 1040 * c.volume, rel_tol=1e-15)
    assert math.isclose(c.displaced_fluid_mass(), 997.5 * c.volume, rel_tol=1e-15)
    # eq. 11 = the solid ellipsoid's m (a_j^2 + a_k^2) / 5
    np.testing.assert_allclose(
        c.inertia, c.mass / 5 * np.array([c.a**2 + c.b**2, 2 * c.a**2, c.a**2 + c.b**2]), rtol=1e-15
    )
    f = Fluid()
    k11, k22 = translational_coefficients(4.0)
    xi = math.pi * c.a * f.viscosity * np.array([k11, k22, k11])
    np.testing.assert_allclose(c.translational_resistance(f), xi, rtol=1e-15)
    np.testing.assert_allclose(c.diffusivities(f), Boltzmann * 298.15 / xi, rtol=1e-15)
    np.testing.assert_allclose(c.translational_relaxation_times(f), c.mass / xi, rtol=1e-15)
    cr = c.rotational_resistance(f)
    np.testing.assert_allclose(c.rotational_relaxation_times(f), c.inertia / cr, rtol=1e-15)
    np.testing.assert_allclose(c.torque_prefactors(f)[[0, 1]] * [17, 1], cr[[0, 1]], rtol=1e-14)
    # NOTES.md: spin about the symmetry axis ~2.7e-8 s, translation ~1.3e-7..1.6e-7 s
    assert 2.6e-8 < c.rotational_relaxation_times(f)[1] < 2.8e-8
    assert np.all(
        (1.2e-7 < c.translational_relaxation_times(f))
        & (c.translational_relaxation_times(f) < 1.7e-7)
    )


def test_fluid_viscosity_matches_paper_stiffness():
    """The paper's du/dt = -1.54e7 u (beta = 1) fixes mu = 8.88e-4 Pa s."""
    sphere = CellShape(beta=1.0)
    rate = 1 / sphere.translational_relaxation_times(Fluid())
    np.testing.assert_allclose(rate, 1.54e7, rtol=5e-3)
    rate_printed = 1 / sphere.translational_relaxation_times(Fluid(viscosity=8.88e-3))
    assert rate_printed[0] > 1.5e8


def test_shape_validation_and_frozen():
    for kw, name in [
        ({"a": 0.0}, "a"),
        ({"a": -1e-6}, "a"),
        ({"beta": math.nan}, "beta"),
        ({"beta": 0.0}, "beta"),
        ({"density": -1.0}, "density"),
    ]:
        with pytest.raises(ParameterError) as e:
            CellShape(**kw)
        assert e.value.name == name
    for kw, name in [
        ({"viscosity": 0.0}, "viscosity"),
        ({"temperature": -3.0}, "temperature"),
        ({"density": math.inf}, "density"),
    ]:
        with pytest.raises(ParameterError) as e:
            Fluid(**kw)
        assert e.value.name == name
    with pytest.raises(dataclasses.FrozenInstanceError):
        CellShape().a = 1.0
    assert isinstance(CellShape(a=1, beta=2).a, float)
