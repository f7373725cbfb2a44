"""The integrator table: one record per method; the driver reads its properties.

Each :class:`Method` says whether the step is adaptive, the order its step-size control uses,
how many new right-hand-side evaluations a step costs, whether it needs the Jacobian, how many
stage rows of scratch it needs, its coefficient record (:mod:`tracker.tableaus`) and its
stepper (:mod:`tracker.steppers`). The driver's trial step (:func:`tracker.driver.trial_step`)
is resolved at compile time from the class of the method's record (:func:`stepper_of`,
:func:`uses_jacobian`): a run compiles the stepper of its own method only (Euler, RK4 and
DOPRI5 share one record class and stepper, and so their compiled kernels). An unknown name is
an error (:func:`method`), never a default.

How to add an integrator
------------------------
Write its stepper with the common signature (``tracker.steppers``), give it a record class
(a ``typing.NamedTuple`` in ``tracker.tableaus``, or reuse one if the stepper is the same),
and add one entry to ``METHODS`` (or call :func:`register_method` from your own code)::

    "heun": Method("heun", adaptive=True, order=2.0, rhs_per_step=1, jacobian=False,
                   stages=2, tableau=lambda: HeunTableau(...), step=heun_step),

``tracker.simulate`` takes ``integrator="heun"`` from then on (``INTEGRATORS`` is this
table's keys). An explicit Runge-Kutta method needs no stepper of its own: its coefficients
in an ``ExplicitRK`` record (``tableaus.explicit_rk``, kind ``WEIGHTED`` or ``FSAL``) with
``step=steppers.explicit_step`` are the whole addition, and it shares the compiled kernels of
Euler, RK4 and DOPRI5.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

from flowfem.errors import ParameterError

from . import steppers, tableaus


class MethodProps(NamedTuple):
    """What the compiled driver reads of a method."""

    adaptive: bool
    order: float
    rhs_per_step: int
    stages: int


@dataclass(frozen=True)
class Method:
    """One integrator of the table (see the module docstring).

    ``real_stability`` is the largest ``dt / tau`` for which the step is stable on
    ``y' = -y / tau`` (where the stability polynomial reaches modulus 1 on the negative real
    axis; ``inf`` for the L-stable Rosenbrock methods). :func:`tracker.simulate` refuses a
    fixed step above it times the fastest relaxation time on the inertial model with
    Brownian motion, where the noise hides a blow-up."""

    name: str
    adaptive: bool
    order: float
    rhs_per_step: int
    jacobian: bool
    stages: int
    tableau: Callable[[], tuple]
    step: Callable
    real_stability: float = math.inf

    def props(self) -> MethodProps:
        return MethodProps(self.adaptive, self.order, self.rhs_per_step, self.stages)

    def __repr__(self):
        kind = "adaptive" if self.adaptive else "fixed step"
        jac = ", Jacobian" if self.jacobian else ""
        return f"Method({self.name!r}, {kind}, order {self.order:g}, {self.rhs_per_step} RHS{jac})"


def _rodas4():
    return tableaus.rosenbrock(tableaus.rodas4())


def _ros_nr():
    return tableaus.rosenbrock(tableaus.ros_nr())


def _new_f(tab) -> int:
    """New RHS evaluations of a Rosenbrock step (stage 1 reuses the step's ``f0``)."""
    return int(tab["new_f"][1:].sum())


_EULER = Method(
    "euler",
    False,
    1.0,
    0,
    False,
    1,
    lambda: tableaus.explicit_rk(tableaus.euler()),
    steppers.explicit_step,
    2.0,
)
# 1 - z + z^2/2 - z^3/6 + z^4/24 = 1 at z = 2.785293563405282 (the real root, numpy.roots)
RK4_REAL_STABILITY = 2.785293563405282
METHODS = {
    "euler": _EULER,
    "euler_maruyama": _EULER,
    "rk4": Method(
        "rk4",
        False,
        4.0,
        3,
        False,
        4,
        lambda: tableaus.explicit_rk(tableaus.rk4()),
        steppers.explicit_step,
        RK4_REAL_STABILITY,
    ),
    "dopri5": Method(
        "dopri5",
        True,
        5.0,
        6,
        False,
        7,
        lambda: tableaus.explicit_rk(tableaus.dopri5()),
        steppers.explicit_step,
    ),
    "rodas4": Method(
        "rodas4",
        True,
        4.0,
        _new_f(tableaus.rodas4()),
        True,
        6,
        _rodas4,
        steppers.rosenbrock_step,
    ),
    "ros_nr": Method(
        "ros_nr",
        True,
        4.0,
        _new_f(tableaus.ros_nr()),
        True,
        4,
        _ros_nr,
        steppers.rosenbrock_step,
    ),
}


def _stepper_table(methods) -> dict:
    """Record class -> stepper; a record class belongs to one stepper, and a method's
    ``stages`` (the rows of scratch the driver allocates) is its table's."""
    table = {}
    for m in methods.values():
        tab = m.tableau()
        s = getattr(tab, "stages", None)  # records without one do not say
        if s is not None and s != m.stages:
            raise ValueError(f"method {m.name!r}: stages = {m.stages}, its table has {s}")
        cls = type(tab)
        if table.setdefault(cls, m.step) is not m.step:
            raise RuntimeError(f"{cls.__name__} is the record of two steppers")
    return table


_STEPPERS = _stepper_table(METHODS)
# record classes whose method needs the Jacobian (prepare_jacobian computes it for them only)
_JACOBIAN = {type(m.tableau()) for m in METHODS.values() if m.jacobian}


def register_method(m: Method, *aliases: str) -> None:
    """Add ``m`` (and its ``aliases``) to the table: what the module docstring's recipe does
    in code. A record class already bound to another stepper is refused."""
    table = _stepper_table({"new": m})
    for cls, step in table.items():
        if _STEPPERS.get(cls, step) is not step:
            raise ValueError(f"{cls.__name__} is already the record of another stepper")
    _STEPPERS.update(table)
    if m.jacobian:
        _JACOBIAN.update(table)
    for name in (m.name, *aliases):
        METHODS[name] = m


def unregister_method(name: str) -> None:
    """Remove a method added by :func:`register_method` (its record's stepper stays bound)."""
    METHODS.pop(name, None)


def method(name) -> Method:
    """The table's entry ``name``; an unknown name raises a ParameterError listing them."""
    if name not in METHODS:
        raise ParameterError("integrator", name, "one of " + ", ".join(METHODS))
    return METHODS[name]


def stepper_of(tab_type):
    """The stepper of a method record's numba type, None for a type no method has: what
    the driver's :func:`tracker.driver.trial_step` compiles in, at compile time."""
    return _STEPPERS.get(getattr(tab_type, "instance_class", None))


def uses_jacobian(tab_type) -> bool:
    """True if the method of a record's numba type needs the Jacobian (its trial step then
    computes one when asked; the others compile no Jacobian code)."""
    return getattr(tab_type, "instance_class", None) in _JACOBIAN
