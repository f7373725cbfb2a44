"""The tracker's dynamics against Jeffery (1922), Stokes drag and relaxation times."""

import math

import numpy as np
import pytest

from tracker import Cells, CellShape, Fluid, Physics, simulate
from tracker.flows import Quiescent, SimpleShear

RATE = 100.0  # 1/s


def jeffery_period(beta, rate=RATE):
    return 2 * math.pi * (beta + 1 / beta) / rate


def orbit_constant(p, beta):
    """Jeffery's orbit constant for u = (rate y, 0, 0): sqrt(px^2 + beta^2 py^2) / (beta pz)
    (conserved by dp/dt = W p + lam (E p - (p.E.p) p), lam = (beta^2 - 1)/(beta^2 + 1))."""
    return np.sqrt(p[..., 0] ** 2 + beta**2 * p[..., 1] ** 2) / (beta * p[..., 2])


@pytest.mark.parametrize("beta", [2.0, 4.0, 0.5])
@pytest.mark.parametrize("integrator", ["dopri5", "rodas4"])
def test_jeffery_period_and_orbit_constant(beta, integrator):
    T = jeffery_period(beta)
    p0 = np.array([1.0, 0.0, 0.0])  # in the shear plane, along the flow
    res = simulate(
        SimpleShear(RATE),
        Cells.single((0, 0, 0), p0, CellShape(beta=beta)),
        T,
        integrator=integrator,
        physics=Physics.none(),
        save_every=T,
    )
    p = res.orientation[0, -1]
    # after one period the axis is back; the angle missed, over the angular speed there
    # (rate / (beta^2 + 1) at the flow direction), is the period error
    dphi = math.atan2(p[1], p[0])
    assert abs(dphi / (RATE / (beta**2 + 1))) / T <= 1e-8
    # an orbit out of the shear plane keeps its orbit constant
    q0 = np.array([0.3, 0.5, 0.8])
    res = simulate(
        SimpleShear(RATE),
        Cells.single((0, 0, 0), q0, CellShape(beta=beta)),
        T,
        integrator=integrator,
        physics=Physics.none(),
        save_every=T / 50,
    )
    C = orbit_constant(res.orientation[0], beta)
    assert np.max(np.abs(C / C[0] - 1)) <= 1e-8
    assert np.max(np.abs(np.linalg.norm(res.quaternion[0], axis=1) - 1)) <= 1e-12


@pytest.mark.parametrize("beta", [4.0, 2.0, 0.5])
def test_time_fraction_aligned_with_flow(beta):
    """Fraction of a shear-plane orbit with the axis nearer the flow than the gradient is
    (2/pi) atan(beta): a flipped strain sign would give (2/pi) atan(1/beta)."""
    T = jeffery_period(beta)
    M = 20000
    res = simulate(
        SimpleShear(RATE),
        Cells.single((0, 0, 0), (1, 0.2, 0), CellShape(beta=beta)),
        T,
        physics=Physics.none(),
        save_every=T / M,
    )
    p = res.orientation[0, :-1]
    frac = np.mean(np.abs(p[:, 0]) > np.abs(p[:, 1]))
    # 4 crossings per period, each located to one sample: |error| <= 4 / M
    assert abs(frac - 2 / math.pi * math.atan(beta)) <= 4 / M


def perrin_rotational_friction(a, b, mu):
    """Perrin (1934) rotational friction of a prolate spheroid (equatorial a, polar b > a):
    (transverse, axial), written independently of tracker.resistance."""
    e2 = b * b - a * a
    S = 2 / math.sqrt(e2) * math.log((b + math.sqrt(e2)) / a)
    axial = 32 * math.pi * mu * e2 * a * a / (3 * (2 * b - a * a * S))
    transverse = 32 * math.pi * mu * (b**4 - a**4) / (3 * ((2 * b * b - a * a) * S - 2 * b))
    return transverse, axial


@pytest.mark.parametrize("beta", [2.0, 4.0])
def test_inertial_spin_up_times_match_perrin(beta):
    """Started at rest, omega relaxes to Jeffery's value with tau = I / C (eq. 10-12):
    wrong torque denominators change tau although Jeffery periods stay right."""
    shape, fluid = CellShape(beta=beta), Fluid()
    c_t, c_a = perrin_rotational_friction(shape.a, shape.b, fluid.viscosity)
    I11, I22 = shape.inertia[0], shape.inertia[1]
    for p0, comp, C, I in (((1, 0, 0), 2, c_t, I11), ((0, 0, 1), 1, c_a, I22)):
        tau = I / C
        res = simulate(
            SimpleShear(RATE),
            Cells.single((0, 0, 0), p0, shape),
            tau,
            model="inertial",
            physics=Physics.none(),
            save_every=tau,
        )
        om = res.angular_velocity[0, -1, comp]
        # quasi-steady target: Jeffery's rate (-rate/(beta^2+1) in-plane, -rate/2 spin)
        target = -RATE / (beta**2 + 1) if comp == 2 else -RATE / 2
        assert om / target == pytest.approx(1 - math.exp(-1), rel=1e-4)


def test_inertia_effect_scales_with_stokes_number():
    beta = 4.0
    shape = CellShape(beta=beta)
    tau_p = shape.translational_relaxation_times().max()
    diffs, sts = [], []
    for rate in (1e2, 1e3, 1e4):
        T = jeffery_period(beta, rate)
        cells = Cells.single((0, 0, 0), (0.3, 0.5, 0.8), shape)
        kw = dict(t_end=T, physics=Physics.none(), save_every=T, integrator="rodas4", rtol=1e-11)
        a = simulate(SimpleShear(rate), cells, model="inertial", **kw)
        b = simulate(SimpleShear(rate), cells, model="overdamped", **kw)
        diffs.append(np.linalg.norm(a.orientation[0, -1] - b.orientation[0, -1]))
        sts.append(tau_p * rate)
    slope = np.polyfit(np.log(sts), np.log(diffs), 1)[0]
    assert slope == pytest.approx(1.0, abs=0.1)
    assert max(d / s for d, s in zip(diffs, sts, strict=True)) < 10.0


def test_sphere_settling_terminal_velocity_and_relaxation():
    shape, fluid = CellShape(beta=1.0), Fluid()
    g = 9.80665
    drag = 6 * math.pi * fluid.viscosity * shape.a
    v_t = (shape.mass - shape.displaced_fluid_mass(fluid)) * g / drag
    tau = shape.mass / drag
    assert 1 / tau == pytest.approx(1.54e7, rel=5e-3)  # the paper's stiffness figure
    cells = Cells(np.zeros((1, 3)), np.array([[0, 0, 1.0]]), shape, velocities=np.zeros((1, 3)))
    # the transient itself is the quantity of interest: keep u_p in the error norm
    res = simulate(Quiescent(), cells, 20 * tau, model="inertial", save_every=tau, error_fast=True)
    vz = res.velocity[0, :, 2]
    assert vz[1] / -v_t == pytest.approx(1 - math.exp(-1), rel=1e-6)
    assert vz[-1] / -v_t == pytest.approx(1.0, rel=1e-8)


@pytest.mark.parametrize("axis, which", [((0, 0, 1), "K22"), ((1, 0, 0), "K11")])
def test_rod_under_constant_force(axis, which):
    """Overdamped rod pulled by buoyant gravity along / across its axis: F / (pi a mu K)."""
    shape, fluid = CellShape(beta=4.0), Fluid()
    K = shape.drag_coefficients
    k = K[1] if which == "K22" else K[0]
    F = (shape.mass - shape.displaced_fluid_mass(fluid)) * 9.80665
    v = F / (math.pi * shape.a * fluid.viscosity * k)
    res = simulate(Quiescent(), Cells.single((0, 0, 0), axis, shape), 1.0, save_every=0.5)
    assert res.velocity[0, -1, 2] == pytest.approx(-v, rel=1e-12)
    assert res.position[0, -1, 2] == pytest.approx(-v * 1.0, rel=1e-12)
