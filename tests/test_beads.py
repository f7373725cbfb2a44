"""The 32-bead model (Fig. 1C) and the spring contact of eq. 7."""

import math

import numpy as np
import pytest

from flowfem.errors import ParameterError
from tracker import CellShape
from tracker.beads import BeadModel, spring_contact
from tracker.quaternion import quat_from_orientation


def test_paper_cell_has_32_beads_inside_the_ellipsoid():
    bm = BeadModel(CellShape(a=0.5e-6, beta=4.0))
    assert bm.n_beads == 32 and bm.bead_radius == pytest.approx(0.285e-6)
    x = bm.body_positions()
    a, b = 0.5e-6, 2e-6
    inside = (x[:, 0] ** 2 + x[:, 2] ** 2) / a**2 + x[:, 1] ** 2 / b**2
    assert np.all(inside < 1.0)
    assert len(np.unique(np.round(x / 1e-9), axis=0)) == 32  # no duplicate beads
    # symmetric about the centre: the centre of mass of the beads is the cell's centre
    assert np.allclose(x.mean(axis=0), 0.0, atol=1e-15)


@pytest.mark.parametrize("beta", [0.5, 1.0, 2.0, 4.0])
def test_bead_union_volume_is_reported_against_the_ellipsoid(beta):
    shape = CellShape(a=0.5e-6, beta=beta)
    vol, err = BeadModel(shape).union_volume(n=200_000)
    ratio = vol / shape.volume
    # the inset beads fill most of the cell but cannot fill its tips exactly: the union is
    # between 40 % and 120 % of the ellipsoid (reported in the closing note)
    assert err / vol < 0.01
    assert 0.4 < ratio < 1.2, ratio


def test_spring_forces_are_equal_and_opposite_and_conserve_angular_momentum():
    rng = np.random.default_rng(3)
    bm = BeadModel(CellShape(beta=4.0))
    for _ in range(50):
        ca = rng.normal(size=3) * 0.2e-6
        cb = ca + rng.normal(size=3) * 0.8e-6
        qa = quat_from_orientation(rng.normal(size=3))
        qb = quat_from_orientation(rng.normal(size=3))
        xa, xb = bm.world_positions(ca, qa), bm.world_positions(cb, qb)
        r = bm.bead_radius
        Fa, Ta, na, _ = spring_contact(xa, r, xb, r, bm.stiffness, ca)
        Fb, Tb, nb, _ = spring_contact(xb, r, xa, r, bm.stiffness, cb)
        assert na == nb
        scale = bm.stiffness * r
        np.testing.assert_allclose(Fa + Fb, 0.0, atol=1e-12 * scale)
        # angular momentum about the origin: T_a + c_a x F_a + T_b + c_b x F_b = 0
        L = Ta + np.cross(ca, Fa) + Tb + np.cross(cb, Fb)
        np.testing.assert_allclose(L, 0.0, atol=1e-12 * scale * 1e-6)


def test_spring_force_magnitude_for_two_touching_beads():
    r, k = 0.285e-6, 3.2e-4
    xa = np.array([[0.0, 0.0, 0.0]])
    xb = np.array([[0.5e-6, 0.0, 0.0]])  # overlap 2r - 0.5 um = 0.07 um
    F, T, n, worst = spring_contact(xa, r, xb, r, k, np.zeros(3))
    assert n == 1 and worst == pytest.approx(0.07e-6)
    np.testing.assert_allclose(F, [-k * 0.07e-6, 0, 0], rtol=1e-12)
    np.testing.assert_allclose(T, 0.0, atol=1e-30)
    F, T, n, _ = spring_contact(xa, r, xb + [1e-6, 0, 0], r, k, np.zeros(3))
    assert n == 0 and np.all(F == 0)


@pytest.mark.parametrize(
    "kw, name",
    [
        ({"stiffness": -1.0}, "stiffness"),
        ({"bead_radius": 0.6e-6}, "bead_radius"),
        ({"bead_radius": 0.0}, "bead_radius"),
        ({"n_rings": 0}, "n_rings"),
    ],
)
def test_bad_bead_input(kw, name):
    with pytest.raises(ParameterError) as e:
        BeadModel(CellShape(), **kw)
    assert name in str(e.value) and "must be" in str(e.value)


def test_bead_radius_scales_with_the_cell():
    assert BeadModel(CellShape(a=1e-6, beta=2.0)).bead_radius == pytest.approx(0.57e-6)
    assert BeadModel(CellShape(a=1e-6, beta=0.5)).bead_radius == pytest.approx(0.285e-6)
    assert math.isclose(BeadModel(CellShape()).bead_radius, 0.285e-6)
