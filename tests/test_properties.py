"""Property tests (issue 8): random valid layouts mesh and solve or raise a clear error;
random positions, orientations and shapes never produce NaN; contact never lets a cell
through a wall."""

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from flowfem.errors import ParameterError
from flowfem.geometry import UM, post_array
from flowfem.mesh import MeshSizes, build_mesh
from flowfem.stokes import solve_stokes
from tracker import Cells, CellShape, Physics, simulate
from tracker.contacts import step_motion
from tracker.flows import PlanePoiseuille, SimpleShear, Uniform
from tracker.shape_projection import spheroid_gaps
from tracker.walls import CircularPost, PlaneWall, Walls

SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow])


@settings(max_examples=4, **SETTINGS)
@given(
    gap=st.floats(3.0, 8.0),
    diameter=st.floats(4.0, 12.0),
    shift=st.floats(0.05, 0.5),
    rows=st.integers(1, 3),
)
def test_random_post_arrays_mesh_and_solve_or_refuse_clearly(gap, diameter, shift, rows):
    """Four drawn arrays mesh and solve with their mass balanced; a drawn array that is refused
    must name its parameter, and is not one of the four (``assume``): if hypothesis finds
    hardly any array that is not refused, its filter health check fails the test."""
    try:
        layout = post_array(
            post_diameter=diameter * UM, gap=gap * UM, row_shift=shift, n_rows=rows, n_posts=2,
            inlet_length=10 * UM, outlet_length=10 * UM,
        )  # fmt: skip
        dm = build_mesh(layout, MeshSizes(h_max=4 * UM, h_obstacle=gap / 2 * UM),
                        use_cache=False, write_msh=False)  # fmt: skip
    except ParameterError as e:  # a clear refusal names its parameter
        assert e.name and "must be" in str(e)
        assume(False)
    _solves_with_mass_balance(dm)


RTOL = 1e-8


def _solves_with_mass_balance(dm):
    """The solve is finite and what enters leaves: the discrete continuity equations include
    the test function q = 1 (P1 pressure, natural outlet), so the net boundary flux vanishes
    to the solver's tolerance (measured 0.1-0.4 rtol on three post arrays)."""
    sol = solve_stokes(dm, flow_rate=1e-12, solver="amg", rtol=RTOL)
    assert np.all(np.isfinite(sol.velocity))
    assert abs(sol.diagnostics.mass_balance) < 10 * RTOL


def test_a_typical_post_array_is_not_refused_and_balances_its_mass():
    """A typical array, fixed rather than drawn, may not be refused and must balance its mass."""
    layout = post_array(
        post_diameter=8 * UM, gap=4 * UM, row_shift=0.1, n_rows=2, n_posts=2,
        inlet_length=10 * UM, outlet_length=10 * UM,
    )  # fmt: skip
    dm = build_mesh(layout, MeshSizes(h_max=4 * UM, h_obstacle=2 * UM), use_cache=False,
                    write_msh=False)  # fmt: skip
    _solves_with_mass_balance(dm)


@settings(max_examples=15, **SETTINGS)
@given(
    beta=st.floats(0.2, 10.0),
    model=st.sampled_from(["overdamped", "inertial"]),
    seed=st.integers(0, 2**31 - 1),
)
def test_random_cells_never_give_nan(beta, model, seed):
    rng = np.random.default_rng(seed)
    n = 16
    x = np.column_stack([rng.uniform(-5, 5, n), rng.uniform(-5, 5, n), rng.uniform(1, 9, n)])
    p = rng.normal(size=(n, 3))
    flow = PlanePoiseuille(u_max=1e-3, h=10 * UM) if seed % 2 else SimpleShear(300.0)
    res = simulate(flow, Cells(x * UM, p, CellShape(beta=beta)), 5e-3, model=model,
                   rtol=1e-6, save_every=1e-3)  # fmt: skip
    assert set(res.status_names) == {"done"}
    assert np.all(np.isfinite(res.position)) and np.all(np.isfinite(res.quaternion))
    assert np.allclose(np.linalg.norm(res.quaternion, axis=-1), 1.0, atol=1e-12)


@settings(max_examples=10, **SETTINGS)
@given(
    beta=st.floats(0.3, 6.0),
    wall=st.sampled_from(["plane", "post"]),
    integrator=st.sampled_from(["euler", "dopri5", "rodas4"]),
    seed=st.integers(0, 2**31 - 1),
)
def test_contact_never_lets_a_cell_through_a_wall(beta, wall, integrator, seed):
    rng = np.random.default_rng(seed)
    n = 24
    shape = CellShape(beta=beta)
    U = 1e-3
    if wall == "plane":
        walls = Walls(PlaneWall((0, 0, 0), (0, 0, 1)))
        x = np.column_stack([rng.uniform(-5, 5, n), rng.uniform(-5, 5, n),
                             rng.uniform(shape.b + 0.5e-6 / UM, 6, n)])  # fmt: skip
        flow = Uniform((0.3 * U, 0.0, -U))
    else:
        walls = Walls(CircularPost((0, 0), 4 * UM))
        x = np.column_stack([rng.uniform(-12, -9, n), rng.uniform(-4, 4, n),
                             rng.uniform(0, 10, n)])  # fmt: skip
        flow = Uniform((U, 0.0, 0.0))
    cells = Cells(x * UM, rng.normal(size=(n, 3)), shape)
    T = 10 * UM / U
    kw = dict(physics=Physics.none(), walls=walls, save_every=T / 100, integrator=integrator)
    if integrator == "euler":  # the largest step the wall rule allows, with a margin
        kw["dt"] = 0.8 * step_motion(shape) / (1.1 * U)
    res = simulate(flow, cells, T, **kw)
    gaps = spheroid_gaps(res.position, res.quaternion, walls, shape)  # what walls see
    assert np.all(np.isfinite(gaps) | np.isinf(gaps))  # inf: no wall within reach
    assert np.min(gaps) >= -1e-3 * shape.a  # the projection's tolerance is 1e-4 a
