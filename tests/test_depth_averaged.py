"""Depth-averaged Brinkman / Hele-Shaw flow (flowfem.depth_averaged) in a straight channel.

Reference: in a straight channel of width W the Brinkman model's fully developed solution is
exact and one-dimensional,

    U(y) = (G H^2 / 12 mu) (1 - cosh(k (y - W/2)) / cosh(k W / 2)),   k = sqrt(12) / H,

so the FEM solution is compared with it to the discretisation tolerance; the model's own error
(against the exact 3D duct series, flowfem.analytic) is checked separately as the difference
of two analytic results. Discretisation tolerance: Taylor-Hood P2 velocities converge as h^3;
the bound used is twice the P2 interpolation error of the boundary layer,
max |u - I_h u| <= h^3 max|U'''| / (72 sqrt 3) = U_0 (k h)^3 / (72 sqrt 3).
"""

import math

import numpy as np
import pytest

from flowfem.analytic import duct_pressure_gradient, duct_velocity
from flowfem.depth_averaged import solve_depth_averaged
from flowfem.errors import ParameterError
from flowfem.geometry import UM, straight_channel
from flowfem.mesh import MeshSizes

L, W, H, MU, Q = 60 * UM, 40 * UM, 10 * UM, 1e-3, 1e-12
K = math.sqrt(12.0) / H
SIZES = (2 * UM, 1 * UM)


def brinkman_exact(y):
    """Exact Brinkman U(y) for the flow rate Q, and its pressure gradient G."""
    G = Q / (H * H**2 / (12 * MU) * (W - 2 * math.tanh(K * W / 2) / K))
    return G * H**2 / (12 * MU) * (1 - np.cosh(K * (y - W / 2)) / math.cosh(K * W / 2)), G


def tolerance(h):
    return 2 * (K * h) ** 3 / (72 * math.sqrt(3))


@pytest.fixture(scope="module")
def layout():
    return straight_channel(L, W, H)


@pytest.fixture(scope="module")
def brinkman(layout):
    return {
        h: solve_depth_averaged(layout, flow_rate=Q, viscosity=MU, sizes=MeshSizes(h_max=h))
        for h in SIZES
    }


def cross_section_error(field):
    y = np.linspace(0, W, 801)[1:-1]
    U = field.depth_averaged(np.column_stack([np.full_like(y, L / 2), y]))
    ue, _ = brinkman_exact(y)
    return math.sqrt((np.mean((U[:, 0] - ue) ** 2) + np.mean(U[:, 1] ** 2)) / np.mean(ue**2))


def test_brinkman_matches_exact_profile_at_order_three(brinkman):
    errs = [cross_section_error(brinkman[h]) for h in SIZES]
    for h, e in zip(SIZES, errs, strict=True):
        assert e < tolerance(h), (h, e, tolerance(h))
    order = math.log(errs[0] / errs[1]) / math.log(SIZES[0] / SIZES[1])
    assert order > 2.5, errs  # theory 3 (unstructured meshes: sizes halve only roughly)
    fine = brinkman[SIZES[-1]]
    # pressure gradient (the pressure is linear; its error follows the velocity's)
    _, G = brinkman_exact(0.0)
    p = fine.pressure([[L / 4, W / 2], [3 * L / 4, W / 2]])
    assert abs((p[0] - p[1]) / (L / 2) / G - 1) < tolerance(SIZES[-1])
    # discrete mass conservation is exact for Taylor-Hood (the constant is a pressure test)
    assert fine.info["fluxes"]["outlet"] == pytest.approx(Q, rel=1e-9)
    assert fine.info["fluxes"]["inlet"] == pytest.approx(-Q, rel=1e-9)


def test_brinkman_model_error_against_the_3d_duct(brinkman):
    """The reconstructed 3D centre velocity and pressure gradient differ from the exact duct
    series by the model's analytic error (-1.36 % and -1.55 % at W/H = 4), to FEM tolerance."""
    fine, tol = brinkman[SIZES[-1]], tolerance(SIZES[-1])
    ue, Gb = brinkman_exact(np.array([W / 2]))
    Gd = duct_pressure_gradient(Q, W, H, MU)
    ud = duct_velocity(W / 2, H / 2, W, H, Gd, MU)
    model_u, model_G = 1.5 * ue[0] / ud - 1, Gb / Gd - 1
    assert -0.016 < model_u < -0.012 and -0.018 < model_G < -0.013  # analytic, W/H = 4
    assert abs(model_u) > 5 * tol  # the test resolves the model error
    uc = fine.velocity([[L / 2, W / 2, H / 2]])[0]
    assert abs(uc[0] / ud - 1 - model_u) < tol
    p = fine.pressure([[L / 4, W / 2], [3 * L / 4, W / 2]])
    assert abs((p[0] - p[1]) / (L / 2) / Gd - 1 - model_G) < tol


def test_reconstruction_profile_gradient_and_outside(brinkman):
    f = brinkman[SIZES[0]]
    xy = np.array([L / 2, 0.3 * W])
    U = f.depth_averaged(xy[None])[0]
    z = np.array([0.0, 0.2, 0.5, 0.9, 1.0]) * H
    pts = np.column_stack([np.full((len(z), 2), xy), z])
    u = f.velocity(pts)
    np.testing.assert_allclose(u[:, 0], U[0] * 6 * z * (H - z) / H**2, rtol=1e-12, atol=1e-18)
    assert np.all(u[:, 2] == 0)
    # gradient against central differences of the velocity (exact for the quadratic in z)
    x0 = np.array([[0.4 * L, 0.27 * W, 0.3 * H]])
    g = f.gradient(x0)[0]
    d = 1e-9
    fd = np.stack(
        [(f.velocity(x0 + d * e) - f.velocity(x0 - d * e))[0] / (2 * d) for e in np.eye(3)]
    )
    np.testing.assert_allclose(g, fd.T, atol=1e-6 * np.abs(g).max())
    out = f.velocity([[L / 2, W / 2, -1e-9], [L / 2, W + 1e-7, H / 2], [-1e-7, W / 2, H / 2]])
    assert np.all(np.isnan(out))
    assert np.all(np.isnan(f.gradient([[L / 2, W / 2, H + 1e-9]])))


def test_hele_shaw_is_plug_flow_that_slips_on_side_walls(layout):
    f = solve_depth_averaged(
        layout, flow_rate=Q, viscosity=MU, laplacian=False, sizes=MeshSizes(h_max=4 * UM)
    )
    y = np.array([1e-3, 0.25, 0.5, 0.999]) * W
    U = f.depth_averaged(np.column_stack([np.full_like(y, L / 2), y]))
    # exact in P2: the pressure is linear, U = Q / (H W) everywhere, also at the side walls
    np.testing.assert_allclose(U[:, 0], Q / (H * W), rtol=1e-9)
    p = f.pressure([[L / 4, W / 2], [3 * L / 4, W / 2]])
    assert (p[0] - p[1]) / (L / 2) == pytest.approx(12 * MU * Q / (H**3 * W), rel=1e-9)


def test_bad_input_names_the_parameter(layout):
    cases = [
        ({"height": -1e-6}, "height"),
        ({"height": 0.0}, "height"),
        ({"inlet": "plug"}, "inlet"),
        ({"laplacian": "no"}, "laplacian"),
        ({"viscosity": 0.0}, "viscosity"),
        ({"flow_rate": -1e-12}, "flow_rate"),
    ]
    for kw, name in cases:
        args = {"flow_rate": Q} | kw
        with pytest.raises(ParameterError) as e:
            solve_depth_averaged(layout, **args)
        assert e.value.name == name and name in str(e.value)


def _channel_cells(n, seed):
    from tracker import Cells, CellShape

    rng = np.random.default_rng(seed)
    x = np.column_stack(
        [rng.uniform(5, 15, n) * UM, rng.uniform(8, 32, n) * UM, rng.uniform(2, 8, n) * UM]
    )
    return Cells(x, rng.normal(size=(n, 3)), CellShape(beta=3.0))


def test_compiled_tracker_follows_the_field_as_the_scipy_reference(brinkman):
    """Same ODE, same field: the compiled path (its own triangle search and scalar P2
    evaluation) and the scipy path (trapezoid map, vectorised evaluation) give the same
    field to round-off (checked below), so their trajectories differ only by the
    integrators' errors: the positions agree to a few rtol of the distance travelled, and
    the difference shrinks as the tolerance is tightened (the velocity gradient jumps across
    element faces, where the orientation's error is larger than rtol but still converges)."""
    from tracker import simulate

    field = brinkman[SIZES[0]]
    cells = _channel_cells(4, 1)
    diff = {}
    for rtol in (1e-7, 1e-9):
        kw = dict(rtol=rtol, save_every=1e-3)
        fast = simulate(field, cells, 0.01, integrator="dopri5", **kw)
        ref = simulate(field, cells, 0.01, integrator="radau", **kw)
        assert fast.status_names == ref.status_names == ["done"] * 4
        diff[rtol] = (
            np.abs(fast.position - ref.position).max(),
            np.abs(fast.quaternion - ref.quaternion).max(),
        )
    travelled = np.linalg.norm(ref.position[:, -1] - ref.position[:, 0], axis=1).max()
    assert travelled > 10 * UM  # the cells did move through the field
    assert diff[1e-9][0] < 1e-6 * travelled
    assert diff[1e-9][0] < diff[1e-7][0] and diff[1e-9][1] < diff[1e-7][1]
    # the record is exact where the Python path is: same velocity at random points
    from tracker.flow_protocol import evaluate_record

    pts = np.random.default_rng(2).uniform(0, 1, (200, 3)) * [L, W, H]
    u, G, ok = evaluate_record(field.kernel(), pts)
    assert ok.all()
    np.testing.assert_allclose(u, field.velocity(pts), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(G, field.gradient(pts), rtol=1e-12, atol=1e-9)


def test_compiled_tracker_in_the_field_with_walls(brinkman):
    """Walls with a depth-averaged field: heavy rods settle on the floor of the channel and
    stay out of the floor, ceiling and side walls (exact gaps >= -contact_tol a)."""
    from tracker import Physics, simulate
    from tracker.walls import PlaneWall, Walls

    field = brinkman[SIZES[0]]
    walls = Walls(
        PlaneWall((0, 0, 0), (0, 0, 1), name="floor"),
        PlaneWall((0, 0, H), (0, 0, -1), name="ceiling"),
        PlaneWall((0, 0, 0), (0, 1, 0), name="side0"),
        PlaneWall((0, W, 0), (0, -1, 0), name="side1"),
    )
    cells = _channel_cells(6, 5)
    res = simulate(
        field,
        cells,
        0.01,
        rtol=1e-6,
        walls=walls,
        physics=Physics(g=(0, 0, -1e5)),  # settling at ~1 mm/s: every rod reaches the floor
        save_every=5e-4,
    )
    assert set(res.status_names) <= {"done", "outside"}
    assert res.stats["contact_steps_lying"] + res.stats["contact_steps_standing"] > 0
    from tracker.shape_projection import spheroid_gaps

    g = spheroid_gaps(res.position, res.quaternion, walls, cells.shape)
    assert np.nanmin(g) >= -1e-4 * cells.shape.a - 1e-15  # what the walls see: the spheroid
