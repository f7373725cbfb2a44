"""The integrator table (tracker.methods): one record per method, unknown names refused, and
a new method added by one table entry and one stepper (the module docstring's recipe)."""

import dataclasses
from typing import NamedTuple

import numpy as np
import pytest
from numba import njit
from numba.core.caching import Cache

from flowfem.errors import ParameterError
from tracker import Cells, CellShape, simulate
from tracker import methods as M
from tracker.dynamics import rhs
from tracker.flows import SimpleShear


class Heun(NamedTuple):
    """Record of the explicit trapezoidal rule (Heun), order 2."""

    order: float


@njit
def heun_step(tab, model, t, y, f0, h, J, y1, yi, err, K, P, flow, fb, ib):
    """y1 = y + h/2 (f(y) + f(y + h f(y))), one new RHS evaluation."""
    n = y.shape[0]
    for i in range(n):
        yi[i] = y[i] + h * f0[i]
    status = rhs(model, t + h, yi, K[0], P, flow, fb, ib)
    for i in range(n):
        y1[i] = y[i] + 0.5 * h * (f0[i] + K[0, i])
    return status


@pytest.fixture
def heun(monkeypatch):
    """Heun's method in the table, with numba's on-disk cache writes off while it is there:
    the cache index of a kernel compiled for ``Heun`` would pickle this test module's types,
    and every later process loading that index (a CLI run, a benchmark) would fail to import
    ``test_methods``. What compiles meanwhile is compiled again when next needed."""
    monkeypatch.setattr(Cache, "save_overload", lambda self, sig, data: None)
    m = M.Method("heun", False, 2.0, 1, False, 1, lambda: Heun(2.0), heun_step)
    M.register_method(m)
    yield m
    M.unregister_method("heun")


def test_every_method_has_one_record_and_stepper():
    for name, m in M.METHODS.items():
        assert M.method(name) is m
        assert M._STEPPERS[type(m.tableau())] is m.step
        assert m.tableau().order == m.order
        assert m.adaptive == (m.name in ("dopri5", "rodas4", "ros_nr"))
    assert "adaptive, order 5" in repr(M.METHODS["dopri5"])


def test_an_unknown_method_is_refused_by_name():
    with pytest.raises(ParameterError, match="integrator = 'heun'.*dopri5"):
        M.method("heun")
    cells = Cells.single((0, 0, 0), (1, 0, 0), CellShape())
    with pytest.raises(ParameterError, match="integrator = 'heun'"):
        simulate(SimpleShear(100.0), cells, 0.01, integrator="heun", dt=1e-4)
    with pytest.raises(RuntimeError, match="record of two steppers"):
        rk4 = M.METHODS["rk4"]
        wrong = dataclasses.replace(M.METHODS["rodas4"], tableau=rk4.tableau, stages=rk4.stages)
        M._stepper_table({"a": M.METHODS["euler"], "b": wrong})
    short = dataclasses.replace(M.METHODS["rk4"], name="rk4_short", stages=3)
    with pytest.raises(ValueError, match="'rk4_short': stages = 3, its table has 4"):
        M.register_method(short)
    assert "rk4_short" not in M.METHODS


P0 = np.array([[1.0, 0.3, 0.2], [0.2, 1.0, -0.4]])
CELLS = Cells(np.zeros((2, 3)), P0, CellShape(beta=3.0))
FLOW, T_END = SimpleShear(100.0), 0.05


@pytest.fixture(scope="module")
def shear_ref():
    """The orientation at ``T_END`` in simple shear from DOPRI5 at rtol 1e-12."""
    res = simulate(FLOW, CELLS, T_END, integrator="dopri5", rtol=1e-12, save_every=T_END)
    return res.orientation[:, -1]


def _order_ratio(name, ref):
    """The orientation error of integrator ``name`` against ``ref`` at dt = 2e-4 over the
    error at dt = 1e-4 (4 for order 2), checking each run's step and RHS counts: per cell the
    initial rate, then per step the stepper's one and the driver's one."""
    err = []
    for dt in (2e-4, 1e-4):
        res = simulate(FLOW, CELLS, T_END, integrator=name, dt=dt, save_every=T_END)
        steps = res.stats["accepted"] // 2
        assert res.settings["integrator"] == name and steps == round(T_END / dt)
        assert res.stats["rhs_evals"] == 2 * (1 + 2 * steps)
        err.append(np.abs(res.orientation[:, -1] - ref).max())
    return err[0] / err[1]


def test_a_method_added_by_its_table_entry_and_stepper_runs_at_its_order(heun, shear_ref):
    """Heun's method through the table: the orientation error in simple shear (against
    DOPRI5 at rtol 1e-12) falls by 4x when the step halves (order 2)."""
    assert 3.6 < _order_ratio("heun", shear_ref) < 4.4


def test_an_explicit_method_is_its_table_alone_and_shares_the_compiled_kernel(shear_ref):
    """Heun's method as an ``ExplicitRK`` table, without a stepper of its own: it runs at
    order 2 (the error falls by 4x when the step halves), on the kernel an RK4 run in the
    same flow compiled (``integrate_batch`` gains no specialisation)."""
    from tracker import driver, steppers, tableaus

    simulate(FLOW, CELLS, T_END, integrator="rk4", dt=1e-3, save_every=T_END)
    compiled = len(driver.integrate_batch.overloads)
    table = dict(
        kind=tableaus.WEIGHTED,
        a=np.array([[0.0, 0.0], [1.0, 0.0]]),
        c=np.array([0.0, 1.0]),
        w=np.array([1.0, 1.0]),
        div=2.0,
        order=2.0,
    )
    m = M.Method(
        "heun_table",
        False,
        2.0,
        1,
        False,
        2,
        lambda: tableaus.explicit_rk(table),
        steppers.explicit_step,
    )
    M.register_method(m)
    try:
        ratio = _order_ratio("heun_table", shear_ref)
    finally:
        M.unregister_method("heun_table")
    assert 3.6 < ratio < 4.4
    assert len(driver.integrate_batch.overloads) == compiled
