"""Optional near-wall hydrodynamics: the sphere factors against Brenner's exact series, and
a sphere pulled along / towards a wall moving at the free speed divided by them."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flowfem.errors import ParameterError
from tracker import Cells, CellShape, Physics, simulate
from tracker.flows import Quiescent
from tracker.near_wall import brenner_series, f_par, f_perp
from tracker.walls import PlaneWall, Walls

UM = 1e-6
FLOOR = Walls(PlaneWall((0, 0, 0), (0, 0, 1)))


def test_perpendicular_factor_matches_brenner():
    """tracker.near_wall claims the Bevan-Prieve fit is "within 0.71 % of the series for all
    d". Checked on a dense grid over seven decades of gap: the relative error is smooth in
    log d (one extremum, near d ~ 0.06), so 100 points a decade (steps of 2.3 % in d) find
    its maximum to far better than the claim's precision. The claim has two significant
    figures, so the bound is its rounding interval, 0.71 % < 0.715 %. brenner_series is
    converged well beyond that: its terms fall as exp(-2 n alpha) and it keeps
    n < 300 / alpha of them (truncation ~ exp(-600))."""
    d = np.geomspace(1e-4, 1e3, 701)
    err = np.array([f_perp(x) / brenner_series(1.0 + x) - 1.0 for x in d])
    assert np.max(np.abs(err)) < 0.00715, (np.max(np.abs(err)), d[np.argmax(np.abs(err))])
    # both limits to leading order: at contact the fit is 1/d + 3/2 + O(d), the series
    # 1/d + ln(1/d)/5 + 0.97 (Cox & Brenner), a relative difference below d (1 + ln(1/d)/5);
    # far away the fit is 1 + 7/(6 d), the series 1 + 9/(8 d) (method of reflections), a
    # difference (7/6 - 9/8) / d; each bound doubled for the next order
    assert abs(err[0]) <= 2 * d[0] * (1 + np.log(1 / d[0]) / 5), err[0]
    assert abs(err[-1]) <= 2 * (7 / 6 - 9 / 8) / d[-1], err[-1]


def test_parallel_factor_limits():
    assert f_par(1e3) == pytest.approx(1.0 / (1.0 - 9.0 / 16.0 / (1.0 + 1e3)), rel=1e-9)
    assert f_par(1e-4) == pytest.approx(-8.0 / 15.0 * math.log(1e-4) + 0.9588)
    d = np.geomspace(1e-4, 10, 400)  # continuous where the two forms hand over
    f = np.array([f_par(x) for x in d])
    assert np.all(np.abs(np.diff(np.log(f))) < 0.02)


def sphere_run(x0, g, t_end, near_wall, **kw):
    shape = CellShape(beta=1.0)
    cells = Cells.single(x0, (1, 0, 0), shape)
    return shape, simulate(
        Quiescent(),
        cells,
        t_end,
        physics=Physics(pressure_gradient=False, g=g, near_wall=near_wall),
        walls=FLOOR,
        **kw,
    )


def test_sphere_pulled_along_the_floor_is_slowed_by_f_par():
    a = 0.5 * UM
    gap = 0.2 * a
    shape, free = sphere_run((0, 0, a + gap), (2e3, 0, 0), 0.01, False, rtol=1e-8)
    _, near = sphere_run((0, 0, a + gap), (2e3, 0, 0), 0.01, True, rtol=1e-8)
    ratio = free.final_position[0, 0] / near.final_position[0, 0]
    assert ratio == pytest.approx(f_par(0.2), rel=1e-6)
    assert near.final_position[0, 2] == pytest.approx(a + gap, rel=1e-9)


def test_sphere_settling_onto_the_floor_follows_brenner():
    """dh/dt = -v_s / f_perp((h - a)/a): compared with a tight scipy solution of that ODE. The
    factors are frozen over a step, a first-order error: relative to the distance fallen it is
    about dh_step |f'| / (2 f) ~ 2e-4 with steps of 1e-4 s (dh_step ~ 0.35 nm); tested 1e-3."""
    a = 0.5 * UM
    h0 = 3 * a
    g = (0, 0, -2e3)
    shape, res = sphere_run((0, 0, h0), g, 0.02, True, rtol=1e-8, save_every=0.002, max_step=1e-4)
    from tracker.shape import Fluid

    fl = Fluid()
    v_s = (shape.mass - shape.displaced_fluid_mass(fl)) * 2e3 / (6 * math.pi * fl.viscosity * a)
    ref = solve_ivp(
        lambda t, h: [-v_s / f_perp((h[0] - a) / a)],
        (0, res.t[-1]),
        [h0],
        t_eval=res.t,
        rtol=1e-11,
        atol=1e-18,
    )
    z = res.position[0, :, 2]
    assert np.all(np.abs(z - ref.y[0]) <= 1e-3 * (h0 - ref.y[0]) + 1e-12)
    # the free sphere falls v_s t; the ratio lies between the factors at the ends of the path
    _, free = sphere_run((0, 0, h0), g, 0.02, False, rtol=1e-8)
    ratio = (h0 - free.final_position[0, 2]) / (h0 - z[-1])
    assert h0 - free.final_position[0, 2] == pytest.approx(v_s * 0.02, rel=1e-6)
    assert f_perp((h0 - a) / a) < ratio < f_perp((z[-1] - a) / a)


def test_near_wall_needs_walls():
    cells = Cells.single((0, 0, 1 * UM), (1, 0, 0), CellShape())
    with pytest.raises(ParameterError, match="near_wall"):
        simulate(Quiescent(), cells, 1e-3, physics=Physics(near_wall=True))
