"""Stokes flow against the rectangular-duct series, mass balance on the paper's devices,
and the AMG solver against the direct one."""

import numpy as np
import pytest
from helpers import duct_l2_error, small_sieve

from flowfem.analytic import duct_pressure_gradient, duct_velocity
from flowfem.errors import ParameterError, SolverError
from flowfem.geometry import UM, post_array, straight_channel
from flowfem.mesh import MeshSizes, build_mesh
from flowfem.stokes import MU_WATER, solve_stokes

W, H, L = 80 * UM, 20 * UM, 200 * UM
Q = 0.1e-9 / 60  # 0.1 uL/min


@pytest.fixture(scope="module")
def duct():
    dm = build_mesh(straight_channel(L, W, H))  # default mesh: h_max = H / 4
    return solve_stokes(dm, flow_rate=Q, solver="amg")


def test_duct_against_series(duct):
    sol = duct
    G = duct_pressure_gradient(Q, W, H, MU_WATER)
    field = sol.field()
    # flow rate through the mid cross-section, midpoint rule on a fine grid (the P2 field is
    # piecewise smooth, so the rule converges like its spacing squared: ~1e-5 here)
    ny, nz = 400, 100
    y = (np.arange(ny) + 0.5) * W / ny
    z = (np.arange(nz) + 0.5) * H / nz
    Y, Z = np.meshgrid(y, z)
    pts = np.column_stack([np.full(Y.size, L / 2), Y.ravel(), Z.ravel()])
    q_mid = field.velocity(pts)[:, 0].sum() * (W / ny) * (H / nz)
    assert abs(q_mid / Q - 1) < 1e-3
    # centreline velocity over the middle half of the duct
    xs = np.linspace(L / 4, 3 * L / 4, 21)
    cl = field.velocity(np.column_stack([xs, np.full(21, W / 2), np.full(21, H / 2)]))
    u_max = duct_velocity(W / 2, H / 2, W, H, G, MU_WATER)
    assert np.max(np.abs(cl[:, 0] / u_max - 1)) < 1e-3
    # velocity relative L2 error over the whole duct
    assert duct_l2_error(sol, W, H, Q, MU_WATER) <= 5e-3
    # pressure gradient (least squares over the interior vertices)
    x = sol.device.mesh.p
    m = (x[0] > 0.1 * L) & (x[0] < 0.9 * L)
    slope = np.polyfit(x[0][m], sol.pressure[m], 1)[0]
    assert abs(-slope / G - 1) < 1e-3
    # diagnostics
    d = sol.diagnostics
    assert d.mass_balance < 1e-8 and d.residual < 1e-9 * 1.5
    assert d.fluxes["inlet"] == pytest.approx(-Q, rel=1e-12)


def test_duct_gradient_matches_series(duct):
    G = duct_pressure_gradient(Q, W, H, MU_WATER)
    from flowfem.analytic import duct_velocity_gradient

    rng = np.random.default_rng(1)
    pts = np.column_stack(
        [
            rng.uniform(0.3 * L, 0.7 * L, 2000),
            rng.uniform(0.1 * W, 0.9 * W, 2000),
            rng.uniform(0.1 * H, 0.9 * H, 2000),
        ]
    )
    g = duct.field().gradient(pts)
    dudy, dudz = duct_velocity_gradient(pts[:, 1], pts[:, 2], W, H, G, MU_WATER)
    scale = np.abs(dudz).max()
    # P2 gradients converge as h^2: at h = H/4 the RMS error is ~1 % of the largest shear
    err = np.sqrt(np.mean((g[:, 0, 1] - dudy) ** 2 + (g[:, 0, 2] - dudz) ** 2)) / scale
    assert err < 0.02
    assert np.sqrt(np.mean(g[:, 1:, :] ** 2)) / scale < 0.02


def test_pressure_drop_driven_duct_flow_rate():
    dm = build_mesh(straight_channel(120 * UM, 40 * UM, 20 * UM))
    dp = 10.0
    sol = solve_stokes(dm, pressure_drop=dp)
    G = dp / (120 * UM)
    from flowfem.analytic import duct_flow_rate

    q = duct_flow_rate(40 * UM, 20 * UM, G, MU_WATER)
    assert sol.diagnostics.fluxes["outlet"] == pytest.approx(q, rel=5e-3)
    assert sol.diagnostics.mass_balance < 1e-8


def test_amg_equals_direct():
    dm = build_mesh(straight_channel(100 * UM, 40 * UM, 20 * UM), MeshSizes(h_max=6 * UM))
    d = solve_stokes(dm, flow_rate=Q, solver="direct")
    a = solve_stokes(dm, flow_rate=Q, solver="amg", rtol=1e-10)
    assert a.diagnostics.solver == "amg" and d.diagnostics.solver == "direct"
    rel = np.abs(a.velocity - d.velocity).max() / np.abs(d.velocity).max()
    assert rel < 1e-8
    relp = np.abs(a.pressure - d.pressure).max() / np.abs(d.pressure).max()
    assert relp < 1e-8


@pytest.mark.parametrize(
    "layout",
    [
        post_array(n_rows=2, n_posts=2, height=6 * UM),
        post_array(
            post_diameter=None,
            post_axes=(10 * UM, 5 * UM),
            post_angle=0.6,
            n_rows=2,
            n_posts=2,
            height=6 * UM,
        ),
        small_sieve(),
    ],
    ids=["posts_circular", "posts_oval", "sieve"],
)
def test_mass_balance_on_devices(layout):
    dm = build_mesh(layout, MeshSizes(h_max=4 * UM))
    sol = solve_stokes(dm, flow_rate=Q, solver="amg")
    assert sol.diagnostics.mass_balance <= 1e-8
    # no-slip: velocity is exactly zero on every wall DOF
    walls = np.concatenate([dm.mesh.boundaries[g] for g in dm.wall_groups])
    assert np.all(sol.velocity[:, sol.basis.get_dofs(walls).all()] == 0.0)


def test_unconverged_solve_raises_with_history():
    dm = build_mesh(straight_channel(100 * UM, 40 * UM, 20 * UM), MeshSizes(h_max=6 * UM))
    with pytest.raises(SolverError) as err:
        solve_stokes(dm, flow_rate=Q, solver="amg", maxiter=5, rtol=1e-12)
    assert len(err.value.residuals) == 5
    assert "maxiter" in str(err.value)


@pytest.mark.parametrize(
    "kw, name",
    [
        ({"flow_rate": Q, "solver": "cholesky"}, "solver"),
        ({"flow_rate": -Q}, "flow_rate"),
        ({}, "flow_rate / pressure_drop"),
        ({"flow_rate": Q, "pressure_drop": 1.0}, "flow_rate / pressure_drop"),
        ({"flow_rate": Q, "viscosity": 0.0}, "viscosity"),
        ({"flow_rate": {"nozzle": Q}}, "flow_rate"),
        ({"flow_rate": Q, "rtol": 2.0}, "rtol"),
        ({"flow_rate": Q, "maxiter": 0}, "maxiter"),
        ({"pressure_drop": float("nan")}, "pressure_drop"),
    ],
)
def test_bad_solver_input(kw, name):
    dm = build_mesh(straight_channel(60 * UM, 20 * UM, 10 * UM))
    with pytest.raises(ParameterError) as err:
        solve_stokes(dm, **kw)
    assert name in str(err.value) and "must be" in str(err.value)


def test_non_device_rejected():
    with pytest.raises(ParameterError, match="device"):
        solve_stokes("mesh.msh", flow_rate=Q)


def test_p2_convergence_order():
    """L2 error against the exact duct solution falls like h^3 (P2 velocity)."""
    Wd, Hd, Ld = 30 * UM, 15 * UM, 30 * UM
    h_eff, err = [], []
    for h in (7.5, 5.0, 3.75, 2.5):
        dm = build_mesh(straight_channel(Ld, Wd, Hd), MeshSizes(h_max=h * UM))
        sol = solve_stokes(dm, flow_rate=1e-12)
        h_eff.append((Ld * Wd * Hd / dm.quality.n_elements) ** (1 / 3))
        err.append(duct_l2_error(sol, Wd, Hd, 1e-12, MU_WATER))
    rate = np.polyfit(np.log(h_eff), np.log(err), 1)[0]
    assert rate >= 2.8
    assert np.all(np.diff(err) < 0)


def test_vector_vcycle_methods():
    """Both hierarchies approximate A^-1 (a V-cycle reduces the error); a bad name is refused."""
    import scipy.sparse as sp

    from flowfem.amg import VectorVCycle

    n = 2000
    A = sp.diags([-np.ones(n - 1), 2.0 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1]).tocsr()
    R = np.random.default_rng(0).standard_normal((3, n))
    for method in ("rs", "sa"):
        Z = VectorVCycle(A, method=method)(R)
        assert Z.shape == (3, n)
        assert np.linalg.norm(R - (A @ Z.T).T) < 0.5 * np.linalg.norm(R)
    with pytest.raises(ParameterError, match=r"method = 'ml': must be one of 'rs', 'sa'"):
        VectorVCycle(A, method="ml")
