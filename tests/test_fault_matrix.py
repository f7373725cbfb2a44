"""Bad input and faults over the public API (issue 8): every case is refused with an error
that names the parameter and says what is allowed, never a silent result.

Geometry, mesh, solver, field, cell, integrator, contact, model-selection and flow cases are
here; case-file cases are in ``tests/test_cases.py`` and CLI cases in ``tests/test_cli.py``.
"""

import numpy as np
import pytest

from flowfem.errors import ParameterError, SolverError
from flowfem.geometry import UM, Circle, Rectangle, post_array, sieve_trap, straight_channel
from flowfem.mesh import MeshSizes, build_mesh
from flowfem.stokes import solve_stokes
from tracker import Cells, CellShape, Deposition, Fluid, Physics, simulate
from tracker.flows import PlanePoiseuille, SimpleShear, Uniform
from tracker.inertia_estimate import inertia_shift
from tracker.selection import select_model
from tracker.stability import explicit_threshold
from tracker.walls import CircularPost, EllipticalPost, PlaneWall, Walls

ONE = Cells.single((0, 0, 0), (1, 0, 0))
SHEAR = SimpleShear(1.0)
FLOOR = Walls(PlaneWall((0, 0, -5e-6), (0, 0, 1)))


def sim(**kw):
    return lambda: simulate(SHEAR, ONE, kw.pop("t_end", 1.0), **kw)


CASES = [
    # geometry
    ("post_array gap", lambda: post_array(gap=-1 * UM), "gap"),
    ("post_array row_shift", lambda: post_array(row_shift=1.5), "row_shift"),
    ("post_array n_rows", lambda: post_array(n_rows=0), "n_rows"),
    ("sieve aperture", lambda: sieve_trap(aperture_width=100 * UM), "aperture_width"),
    ("channel height", lambda: straight_channel(60 * UM, 10 * UM, 0.0), "height"),
    ("rectangle width", lambda: Rectangle(0, 0, -1, 1), "Rectangle width"),
    ("circle radius", lambda: Circle(0, 0, 0), "Circle radius"),
    # mesh (checked against the layout when meshing)
    ("mesh h_max", lambda: MeshSizes(h_max=-1.0).resolve(straight_channel(6e-5, 1e-5, 1e-5)),
     "h_max"),
    ("mesh grading", lambda: MeshSizes(grading=5.0).resolve(straight_channel(6e-5, 1e-5, 1e-5)),
     "grading"),
    ("mesh layout", lambda: build_mesh("channel"), "layout"),
    # cells and fluid
    ("shape a", lambda: CellShape(a=-1.0), "a"),
    ("shape beta", lambda: CellShape(beta=0.0), "beta"),
    ("shape density", lambda: CellShape(density=-5.0), "density"),
    ("fluid viscosity", lambda: Fluid(viscosity=0.0), "viscosity"),
    ("fluid temperature", lambda: Fluid(temperature=-3.0), "temperature"),
    ("cells orientation", lambda: Cells.single((0, 0, 0), (0, 0, 0)), "orientations"),
    ("cells position", lambda: Cells.single((np.nan, 0, 0), (1, 0, 0)), "positions"),
    ("cells shape", lambda: Cells(np.zeros((2, 3)), np.ones((3, 3)), CellShape()),
     "orientations"),
    # integrator
    ("t_end", sim(t_end=-1.0), "t_end"),
    ("model", sim(model="stokes"), "model"),
    ("integrator", sim(integrator="rk45x"), "integrator"),
    ("rtol", sim(rtol=2.0), "rtol"),
    ("atol", sim(atol=-1.0), "atol"),
    ("dt missing", sim(integrator="rk4"), "dt"),
    ("dt negative", sim(integrator="rk4", dt=-1.0), "dt"),
    ("max_step", sim(max_step=0.0), "max_step"),
    ("max_steps", sim(max_steps=0), "max_steps"),
    ("brownian dt", sim(brownian=True), "dt"),
    ("brownian kind", sim(brownian="spin", dt=1e-3), "brownian"),
    ("save_every", sim(save_every=-1.0), "save_every"),
    ("seed", sim(brownian=True, dt=1e-3, seed="abc"), "seed"),
    ("seed float", sim(brownian=True, dt=1e-3, seed=1.5), "seed"),
    ("physics type", sim(physics="gravity"), "physics"),
    ("fluid type", sim(fluid=1e-3), "fluid"),
    ("flow type", lambda: simulate("shear", ONE, 1.0), "flow"),
    ("cells type", lambda: simulate(SHEAR, [1, 2, 3], 1.0), "cells"),
    ("start outside", lambda: simulate(PlanePoiseuille(h=1e-5), Cells.single((0, 0, 2e-5),
                                                                           (1, 0, 0)), 1.0),
     "cells.positions"),
    ("scipy brownian", sim(integrator="radau", brownian=True, dt=1e-3), "integrator"),
    # scipy's methods see no walls: refused by name, not ignored (issue 14)
    ("scipy walls", sim(integrator="radau", walls=FLOOR), "walls"),
    ("scipy deposition", sim(integrator="lsoda", walls=FLOOR,
                             deposition=Deposition(1e-6, 1e-3)), "walls"),
    ("scipy paper rule", sim(integrator="bdf", model="inertial", walls=FLOOR, contact="paper"),
     "walls"),
    ("contact_tol negative", sim(contact_tol=-1.0, walls=FLOOR), "contact_tol"),
    ("contact_tol scipy", sim(contact_tol=0.0, integrator="radau"), "contact_tol"),
    # contact
    ("contact rule", sim(contact="foo"), "contact"),
    ("paper rule model", sim(contact="paper", walls=FLOOR), "contact"),
    # wall_shape
    ("wall shape name", sim(wall_shape="ellipsoid", walls=FLOOR), "wall_shape"),
    ("paper rule on the spheroid", sim(model="inertial", contact="paper", walls=FLOOR,
                                       wall_shape="spheroid"), "wall_shape"),
    # contact_integration
    ("contact integration name", sim(contact_integration="exact", walls=FLOOR),
     "contact_integration"),
    ("constrained on beads", sim(contact_integration="constrained", walls=FLOOR,
                                 wall_shape="beads"), "contact_integration"),
    ("deposition walls", sim(deposition=Deposition(1e-6, 1e-3)), "deposition"),
    ("deposition type", sim(deposition=3.0, walls=FLOOR), "deposition"),
    ("near_wall walls", sim(physics=Physics(near_wall=True)), "physics.near_wall"),
    ("walls string", sim(walls="fieldx"), "walls"),
    ("walls for analytic", sim(walls="field"), "walls"),
    # the bead rule checks no step's motion (the true shape's sizes such steps by it)
    ("fixed dt past wall rule", lambda: simulate(Uniform((1e-3, 0, 0)), ONE, 1.0,
                                                 integrator="euler", dt=1.0, walls=FLOOR,
                                                 wall_shape="beads"), "dt"),
    ("deposition speed", lambda: Deposition(-1.0, 1e-3), "Deposition speed"),
    ("gravity vector", lambda: Physics(g=(0, 0)), "g"),
    # analytic flows and walls
    ("shear rate", lambda: SimpleShear(0.0), "rate"),
    ("uniform velocity", lambda: Uniform((np.nan, 0, 0)), "U"),
    ("poiseuille height", lambda: PlanePoiseuille(h=-1.0), "h"),
    ("plane normal", lambda: PlaneWall((0, 0, 0), (0, 0, 0)), "normal"),
    ("post radius", lambda: CircularPost((0, 0), -1.0), "radius"),
    ("ellipse axis", lambda: EllipticalPost((0, 0), 1.0, 0.0), "ry"),
    # model selection and stability
    ("selection speed", lambda: select_model(CellShape(), speed=-1.0, length=1e-6, height=1e-5),
     "speed"),
    ("selection tol", lambda: select_model(CellShape(), speed=1.0, length=1e-6, height=1e-5,
                                           tol_um=0.0), "tol_um"),
    ("threshold method", lambda: explicit_threshold("heun"), "method"),
    ("inertia path", lambda: inertia_shift(SHEAR, [0, 1], np.zeros((2, 3)), np.ones((2, 3)),
                                           CellShape()), "t, x, p"),
]  # fmt: skip


@pytest.mark.parametrize("fn, name", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_refused_naming_the_parameter(fn, name):
    with pytest.raises(ParameterError) as e:
        fn()
    assert e.value.name.startswith(name), (e.value.name, str(e.value))
    assert "must be" in str(e.value)


# simulate's keywords that take any value: nothing to refuse
ANY_VALUE = {"error_fast": "a switch: any truthy value turns it on"}


def test_every_simulate_keyword_has_a_refusal_case():
    """Each argument of :func:`tracker.simulate` is refused by name when it is wrong: the
    matrix holds a case naming it (or it takes any value, with the reason in ANY_VALUE)."""
    import inspect

    named = {c[2] for c in CASES}
    missing = [
        p for p in inspect.signature(simulate).parameters if p not in named and p not in ANY_VALUE
    ]
    assert not missing, f"simulate arguments with no refusal case: {missing}"


@pytest.fixture(scope="module")
def channel():
    return build_mesh(straight_channel(40 * UM, 10 * UM, 8 * UM), MeshSizes(h_max=4 * UM),
                      use_cache=False, write_msh=False)  # fmt: skip


def test_solver_faults_are_errors_not_results(channel):
    # no flow rate and no pressure drop, or both
    with pytest.raises(ParameterError, match="flow_rate"):
        solve_stokes(channel)
    with pytest.raises(ParameterError):
        solve_stokes(channel, flow_rate=1e-12, pressure_drop=1.0)
    with pytest.raises(ParameterError, match="solver"):
        solve_stokes(channel, flow_rate=1e-12, solver="cg")
    # AMG stopped long before convergence: an error with its residual history, not a field
    with pytest.raises(SolverError) as e:
        solve_stokes(channel, flow_rate=1e-12, solver="amg", rtol=1e-12, maxiter=2)
    assert len(e.value.residuals) >= 1 and "maxiter" in str(e.value)


def test_nan_in_a_field_is_refused(channel, tmp_path):
    from flowfem.field import FlowField

    f = solve_stokes(channel, flow_rate=1e-12, solver="direct").field()
    path = f.save(tmp_path / "field.npz") or tmp_path / "field.npz"
    data = dict(np.load(path, allow_pickle=False))
    key = next(k for k in data if "velocity" in k)
    data[key] = data[key].copy()
    data[key].flat[7] = np.nan
    np.savez(tmp_path / "bad.npz", **data)
    with pytest.raises(ParameterError, match="non-finite"):
        FlowField.load(tmp_path / "bad.npz")


def test_layouts_without_an_outlet_or_with_a_closed_channel_are_refused():
    """Singular Stokes systems are refused before any solve: no outlet (no pressure datum
    and no way out), or obstacles that cut the inlet off from the outlet."""
    import dataclasses

    from flowfem.errors import GeometryError
    from flowfem.geometry import Obstacle

    lay = straight_channel(40 * UM, 10 * UM, 8 * UM)
    with pytest.raises(GeometryError, match="outlet"):
        dataclasses.replace(lay, outlets=())
    wall = Obstacle(Rectangle(15 * UM, -1 * UM, 20 * UM, 11 * UM), "post")  # spans the width
    closed = dataclasses.replace(lay, obstacles=(wall,))
    with pytest.raises(GeometryError) as e:
        build_mesh(closed, MeshSizes(h_max=4 * UM), use_cache=False, write_msh=False)
    assert e.value.name == "obstacles" and "fluid path" in str(e.value)
