"""Brownian motion of the tracker (eq. 8-9 and rotational diffusion): statistics and seeds.

Every tolerance is a multiple of the sampling error of the statistic it tests (3 sigma), and
every sample size is chosen from the deviation the test must detect (see :func:`sample_size`)
rather than from what the code printed. The references are independent of the tracker:

- translational diffusivities ``D_i = k_B T / (pi mu a K_ii)`` from the drag coefficients K11,
  K22 below (independent quadrature of Oberbeck's integrals, from the reference notes that
  accompany the paper; the numbers are stated here);
- for a rigid body diffusing about its body axes with rotational diffusivities ``D_r,i``, each
  body axis decorrelates as ``<e_i(t) . e_i(0)> = exp(-(D_r,j + D_r,k) t)`` (j, k the other two
  axes), so the symmetry axis (body x2) as ``exp(-2 D_perp t)`` and body x1 as
  ``exp(-(D_perp + D_par) t)``; the rotational diffusivities are checked against the values
  of those notes for beta = 2 (stated below).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.constants import Boltzmann

from tracker import Cells, CellShape, Fluid, Physics, simulate
from tracker.flows import Quiescent
from tracker.quaternion import rotation_matrix

Z_ALPHA = 3.0  # acceptance band: 3 sigma (two-sided false alarm 0.27 % per check)
Z_POWER = 3.09  # power 0.999 against the smallest deviation each test is designed to detect

SHAPE = CellShape(a=0.5e-6, beta=4.0)
FLUID = Fluid()
# reference drag coefficients at beta = 4 (the notes' quadrature) (units of pi mu a)
K11_BETA4, K22_BETA4 = 12.338991, 9.587657


def sample_size(sd: float, delta: float) -> int:
    """Samples so that a mean of per-sample standard deviation ``sd`` off by ``delta`` falls
    outside the ``Z_ALPHA`` band with probability ``Phi(Z_POWER)`` (0.999)."""
    return math.ceil((sd * (Z_ALPHA + Z_POWER) / delta) ** 2)


def random_directions(n: int, seed: int) -> np.ndarray:
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


# ------------------------------------------------------------------------------------------
# (a) translational diffusion in the body frame
# ------------------------------------------------------------------------------------------
# MSD_i / (2 D_i t) estimates 1 with a per-cell standard deviation sqrt(2) (chi^2 with one
# degree of freedom). The smallest wrong implementation to catch is a displacement applied in
# the global instead of the body frame: averaged over random orientations it turns D_1 into
# (2 D_1 + D_2) / 3, i.e. MSD_1 / (2 D_1 t) = 1.096 (and 0.852 on the symmetry axis), so the
# test is sized for a deviation of 0.09. Mixing up D_1 and D_2 (a 29 % effect) or a wrong
# factor of 2 in the variance are far larger.
MSD_DELTA = 0.09
N_MSD = sample_size(math.sqrt(2.0), MSD_DELTA)  # 9,158 cells
DT_MSD = 1e-3
STEPS_MSD = 4


@pytest.fixture(scope="module")
def translation_run():
    pos0 = np.zeros((N_MSD, 3))
    p0 = random_directions(N_MSD, seed=11)
    res = simulate(
        Quiescent(),
        Cells(pos0, p0, SHAPE),
        STEPS_MSD * DT_MSD,
        brownian="translation",
        dt=DT_MSD,
        seed=2024,
        save_every=DT_MSD,
        physics=Physics.none(),
        fluid=FLUID,
    )
    return res, pos0


def test_reference_diffusivities():
    kT = Boltzmann * FLUID.temperature
    D_ref = kT / (math.pi * FLUID.viscosity * SHAPE.a * np.array([K11_BETA4, K22_BETA4, K11_BETA4]))
    np.testing.assert_allclose(SHAPE.diffusivities(FLUID), D_ref, rtol=1e-6)
    # the notes' values: beta = 2, a = 0.5 um, 1 mPa s, 298.15 K -> 0.435 (transverse),
    # 0.812 (axial) 1/s
    Dr = CellShape(a=0.5e-6, beta=2.0).rotational_diffusivities(Fluid(viscosity=1e-3))
    np.testing.assert_allclose(Dr, [0.435, 0.812, 0.435], atol=6e-4)


def test_translation_only_keeps_orientation_and_status(translation_run):
    res, _ = translation_run
    assert np.all(res.status == 1), res.summary()
    assert res.stats["accepted"] == N_MSD * STEPS_MSD
    # rotation off and no flow: the quaternion does not change beyond the renormalisation's
    # rounding (one ulp per step)
    q0 = np.repeat(res.quaternion[:, :1], len(res.t), 1)
    np.testing.assert_allclose(res.quaternion, q0, rtol=0, atol=STEPS_MSD * 4e-16)


def _body_displacements(res, pos0, k):
    R = rotation_matrix(res.quaternion[:, 0])  # rows: body axes in global coordinates
    np.testing.assert_allclose(R[:, 1, :], res.orientation[:, 0], atol=1e-12)
    d = res.position[:, k] - pos0
    return np.einsum("nij,nj->ni", R, d)


@pytest.mark.parametrize("k", [1, STEPS_MSD])
def test_body_frame_msd(translation_run, k):
    res, pos0 = translation_run
    t = res.t[k]
    assert t == pytest.approx(k * DT_MSD, rel=1e-12)
    db = _body_displacements(res, pos0, k)
    D = SHAPE.diffusivities(FLUID)
    ratio = db**2 / (2.0 * D * t)  # (N, 3), each column has mean 1 and variance 2
    mean = ratio.mean(axis=0)
    sigma = math.sqrt(2.0 / N_MSD)  # var of the sample mean of d^2 = 2 (2 D t)^2 / N
    assert np.all(np.abs(mean - 1.0) < Z_ALPHA * sigma), (mean, sigma)
    # the sample variance agrees with the Gaussian value that sigma assumed: for chi^2_1 the
    # 4th central moment is 60, so var(sample variance) = (60 - 2^2) / N
    sd_var = math.sqrt(56.0 / N_MSD)
    assert np.all(np.abs(ratio.var(axis=0) - 2.0) < Z_ALPHA * sd_var), ratio.var(axis=0)


def test_body_frame_cross_covariances(translation_run):
    res, pos0 = translation_run
    t = res.t[STEPS_MSD]
    z = _body_displacements(res, pos0, STEPS_MSD) / np.sqrt(2.0 * SHAPE.diffusivities(FLUID) * t)
    sigma = 1.0 / math.sqrt(N_MSD)  # product of independent unit normals: variance 1
    for i, j in ((0, 1), (0, 2), (1, 2)):
        c = np.mean(z[:, i] * z[:, j])
        assert abs(c) < Z_ALPHA * sigma, (i, j, c, sigma)
    # the global displacement is not isotropic per cell: the body frame matters (sanity check
    # that the projection above is not trivially satisfied by any isotropic noise)
    assert SHAPE.diffusivities(FLUID)[1] / SHAPE.diffusivities(FLUID)[0] > 1.2


# ------------------------------------------------------------------------------------------
# (b) rotational diffusion
# ------------------------------------------------------------------------------------------
# Per-step bias of the exponential-map scheme. One step rotates the body by a body-frame
# vector theta with independent components of variance s_k^2 = 2 D_r,k dt; body axis i moves
# to e_i' with  e_i' . e_i = cos(phi) + (theta_i / phi)^2 (1 - cos(phi)),  phi = |theta|.
# With s = theta_j^2 + theta_k^2 this is 1 - s/2 + s phi^2 / 24 + O(theta^6), so
#   c_i = E[e_i' . e_i] = 1 - S/2 + Q/24,  S = s_j^2 + s_k^2,
#   Q = E[s phi^2] = 3 s_j^4 + 3 s_k^4 + 2 s_j^2 s_k^2 + S s_i^2.
# The conditional mean of e_i' is c_i e_i (odd moments of theta vanish), so after n steps
# <e_i(n dt) . e_i(0)> = c_i^n exactly, and ln c_i = -(D_j + D_k) dt + b_i with
#   b_i = Q/24 - S^2/8 + O(dt^3):
# the relative bias of the correlation at time t is n b_i = (t/dt) b_i, first order in dt.
# (For the symmetry axis: b_2 = dt^2 D_perp (D_par - 2 D_perp) / 3.) The test asserts that this
# bias stays below a tenth of its 3-sigma band.
def step_bias(Dr: np.ndarray, dt: float, axis: int) -> float:
    s2 = 2.0 * Dr * dt
    j, k = [m for m in range(3) if m != axis]
    S = s2[j] + s2[k]
    Q = 3 * s2[j] ** 2 + 3 * s2[k] ** 2 + 2 * s2[j] * s2[k] + S * s2[axis]
    return Q / 24.0 - S**2 / 8.0


# The per-cell sd of a correlation e_i(t) . e_i(0) is 1/sqrt(3) = 0.577 once the axis is
# uniformly distributed and less before (0.455 at t = 4 s for the symmetry axis: variance
# (1 + 2 exp(-6 D t))/3 - exp(-4 D t)); size with 0.58. The smallest wrong implementation
# to catch is a variance off by a factor 2 on one of the two transverse axes (sqrt(D dt) for
# sqrt(2 D dt)): the rate is then off by 25 %, exp(-2 D t) by > 0.04 at t >= 1 s. Size for 0.04.
ROT_DELTA = 0.04
N_ROT = sample_size(0.58, ROT_DELTA)  # 7,798 cells
DT_ROT = 0.02  # D_par dt = 0.01, D_perp dt = 0.002: see the bias check
T_ROT = (0.5, 1.0, 2.0, 4.0)


@pytest.fixture(scope="module")
def rotation_run():
    pos0 = np.random.default_rng(3).uniform(-1e-5, 1e-5, (N_ROT, 3))
    res = simulate(
        Quiescent(),
        Cells(pos0, random_directions(N_ROT, seed=5), SHAPE),
        T_ROT[-1],
        brownian="rotation",
        dt=DT_ROT,
        seed=77,
        save_every=0.5,
        physics=Physics.none(),
        fluid=FLUID,
    )
    return res, pos0


def test_rotation_only_keeps_positions(rotation_run):
    res, pos0 = rotation_run
    assert np.all(res.status == 1), res.summary()
    np.testing.assert_array_equal(res.position, np.repeat(pos0[:, None], len(res.t), 1))
    np.testing.assert_allclose(np.linalg.norm(res.quaternion, axis=-1), 1.0, atol=1e-12)


def _check_autocorrelation(res, axis, rate, Dr):
    R0 = rotation_matrix(res.quaternion[:, 0])
    for t in T_ROT:
        k = int(np.argmin(np.abs(res.t - t)))
        assert res.t[k] == pytest.approx(t, rel=1e-12)
        Rt = rotation_matrix(res.quaternion[:, k])
        c = np.einsum("nj,nj->n", Rt[:, axis], R0[:, axis])
        expected = math.exp(-rate * t)
        sigma = c.std(ddof=1) / math.sqrt(len(c))
        bias = expected * abs(t / DT_ROT * step_bias(Dr, DT_ROT, axis))
        assert bias < 0.1 * Z_ALPHA * sigma, (t, bias, sigma)
        assert abs(c.mean() - expected) < Z_ALPHA * sigma, (axis, t, c.mean(), expected, sigma)


def test_symmetry_axis_autocorrelation(rotation_run):
    res, _ = rotation_run
    Dr = SHAPE.rotational_diffusivities(FLUID)
    assert Dr[0] == Dr[2] and Dr[1] > 4 * Dr[0]  # beta = 4: spin about x2 is the fastest
    # the saved orientation is body x2
    np.testing.assert_allclose(
        res.orientation[:, -1], rotation_matrix(res.quaternion[:, -1])[:, 1], atol=1e-12
    )
    _check_autocorrelation(res, 1, 2.0 * Dr[0], Dr)  # exp(-2 D_perp t)


def test_equatorial_axis_autocorrelation(rotation_run):
    """Body x1 decorrelates at D_perp + D_par: checks the spin about the symmetry axis."""
    res, _ = rotation_run
    Dr = SHAPE.rotational_diffusivities(FLUID)
    _check_autocorrelation(res, 0, Dr[0] + Dr[1], Dr)


def test_rotation_bias_formula_against_exact_step():
    """The bias expansion of ``step_bias`` against a quadrature of one exponential-map step
    at a large step (D dt ~ 0.05), where the O(dt^2) term is resolvable."""
    Dr = np.array([0.1, 0.5, 0.1])
    dt = 0.1
    s = np.sqrt(2 * Dr * dt)
    x, wq = np.polynomial.hermite_e.hermegauss(40)  # probabilists' Gauss-Hermite
    wq = wq / wq.sum()
    th = np.stack(np.meshgrid(x * s[0], x * s[1], x * s[2], indexing="ij"), -1)
    w3 = wq[:, None, None] * wq[None, :, None] * wq[None, None, :]
    phi = np.linalg.norm(th, axis=-1)
    for axis in range(3):
        n2 = th[..., axis] ** 2 / phi**2
        c = np.sum(w3 * (np.cos(phi) + n2 * (1 - np.cos(phi))))
        j, k = [m for m in range(3) if m != axis]
        exact_bias = math.log(c) + (Dr[j] + Dr[k]) * dt
        assert exact_bias == pytest.approx(step_bias(Dr, dt, axis), rel=0.1), axis


# ------------------------------------------------------------------------------------------
# (c) reproducibility
# ------------------------------------------------------------------------------------------
def _small_run(seed, n=4, same_orientation=False):
    p = np.tile([0.3, 0.9, 0.1], (n, 1)) if same_orientation else random_directions(n, seed=1)
    cells = Cells(np.zeros((n, 3)), p, SHAPE)
    return simulate(
        Quiescent(),
        cells,
        0.05,
        brownian=True,
        dt=1e-2,
        seed=seed,
        save_every=1e-2,
        physics=Physics.none(),
    )


def _same(a, b):
    return np.array_equal(a.position, b.position) and np.array_equal(a.quaternion, b.quaternion)


def test_same_seed_same_trajectories():
    a, b = _small_run(123), _small_run(123)
    assert _same(a, b)
    assert np.all(np.isfinite(a.position)) and np.any(a.position[:, -1] != 0.0)


def test_different_seeds_differ_for_every_cell():
    a, b = _small_run(123), _small_run(124)
    for c in range(a.n_cells):
        assert not np.array_equal(a.position[c, -1], b.position[c, -1])
        assert not np.array_equal(a.quaternion[c, -1], b.quaternion[c, -1])


def test_cells_have_independent_streams():
    """Identical cells from one seed: every cell must still get its own noise."""
    a = _small_run(5, n=6, same_orientation=True)
    for arr in (a.position[:, -1], a.quaternion[:, -1]):
        assert len({tuple(row) for row in arr}) == a.n_cells


def test_generator_seed():
    a = _small_run(np.random.default_rng(99))
    b = _small_run(np.random.default_rng(99))
    c = _small_run(np.random.default_rng(100))
    assert _same(a, b)
    assert not _same(a, c)
    # a Generator is consumed like any numpy random source: the next run differs
    g = np.random.default_rng(99)
    first, second = _small_run(g), _small_run(g)
    assert _same(first, a) and not _same(first, second)


def test_unseeded_runs_differ():
    assert not _same(_small_run(None), _small_run(None))
