"""Coefficient tables of the integrators.

Explicit methods (``ExplicitRK``, one record class for all, stepped by
:func:`tracker.steppers.explicit_step`): explicit Euler, classical RK4 and Dormand-Prince
5(4) with FSAL (:func:`euler`, :func:`rk4`, :func:`dopri5`; ``explicit_rk`` makes the record).

Rosenbrock methods in the form of Hairer & Wanner (*Solving ODEs II*, sec. IV.7) as coded by
Sandu et al. (KPP): with ``G = I/(h gamma) - J``,

    G k_i = f(t + alpha_i h, y + sum_j a_ij k_j) + sum_j (c_ij / h) k_j,
    y_new = y + sum_j m_j k_j,        err = sum_j e_j k_j.

``RODAS4`` (Hairer & Wanner, 6 stages, order 4(3), L-stable, stiffly accurate). ``ROS_NR``:
the Kaps-Rentrop form with Shampine's (1982) parameters used by Numerical Recipes' ``stiff``
(4 stages, 3 function evaluations, order 4(3); its stability function tends to 1/3 at
infinity, so it is A-stable but not L-stable). ``new_f[i]`` = 0 reuses the previous stage's
function value.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# ExplicitRK.kind: how the step forms the new solution
EULER = 0  # explicit Euler with the exact exponential map of the quaternion (no stages)
WEIGHTED = 1  # y + h / div * sum_j w_j k_j (a fixed-step method)
FSAL = 2  # the last stage is the new solution; err = h sum_j e_j k_j (an embedded pair)


class ExplicitRK(NamedTuple):
    """Explicit Runge-Kutta method: its ``kind`` (above), coefficients ``coef`` (s + 3, s):
    rows 0..s-1 the stage matrix ``a``, row s the stage times ``c``, row s + 1 the weights
    ``w`` with their common divisor ``div`` (``WEIGHTED``), row s + 2 the error weights
    ``e = b - bh`` (``FSAL``); and its order. One record class for every explicit method:
    one compiled stepper (:func:`tracker.steppers.explicit_step`) serves them all, so runs
    that differ only in the explicit method share their compiled kernels. One array, not
    four: the driver's trial step receives the record at every step, and each array in it
    costs reference counting there."""

    kind: int
    coef: np.ndarray
    div: float
    order: float

    @property
    def stages(self) -> int:
        """The stage count ``s`` (Python side only: compiled code reads ``coef``)."""
        return self.coef.shape[1]


class Rosenbrock(NamedTuple):
    """Rosenbrock method in the form above: ``a``, ``c`` (s, s), ``m``, ``e``, ``alpha``,
    ``new_f`` (s,), ``gamma``, ``order``, ``stages`` (s)."""

    a: np.ndarray
    c: np.ndarray
    m: np.ndarray
    e: np.ndarray
    alpha: np.ndarray
    new_f: np.ndarray
    gamma: float
    order: float
    stages: int


def _lower(rows, s):
    M = np.zeros((s, s))
    for i, row in enumerate(rows, start=1):
        M[i, : len(row)] = row
    return M


def rodas4():
    s = 6
    a = _lower(
        [
            [1.544],
            [0.9466785280815826, 0.2557011698983284],
            [3.314825187068521, 2.896124015972201, 0.9986419139977817],
            [1.221224509226641, 6.019134481288629, 12.53708332932087, -0.687886036105895],
            [1.221224509226641, 6.019134481288629, 12.53708332932087, -0.687886036105895, 1.0],
        ],
        s,
    )
    c = _lower(
        [
            [-5.6688],
            [-2.430093356833875, -0.2063599157091915],
            [-0.1073529058151375, -9.594562251023355, -20.47028614809616],
            [7.496443313967647, -10.24680431464352, -33.99990352819905, 11.7089089320616],
            [
                8.083246795921522,
                -7.981132988064893,
                -31.52159432874371,
                16.31930543123136,
                -6.058818238834054,
            ],
        ],
        s,
    )
    m = np.array(
        [1.221224509226641, 6.019134481288629, 12.53708332932087, -0.687886036105895, 1.0, 1.0]
    )
    e = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    alpha = np.array([0.0, 0.386, 0.21, 0.63, 1.0, 1.0])
    return dict(s=s, gamma=0.25, a=a, c=c, m=m, e=e, alpha=alpha, new_f=np.ones(s), order=4.0)


def ros_nr():
    s = 4
    a = _lower([[2.0], [48 / 25, 6 / 25], [48 / 25, 6 / 25, 0.0]], s)
    c = _lower([[-8.0], [372 / 25, 12 / 5], [-112 / 125, -54 / 125, -2 / 5]], s)
    m = np.array([19 / 9, 1 / 2, 25 / 108, 125 / 108])
    e = np.array([17 / 54, 7 / 36, 0.0, 125 / 108])
    alpha = np.array([0.0, 1.0, 3 / 5, 3 / 5])
    return dict(
        s=s,
        gamma=0.5,
        a=a,
        c=c,
        m=m,
        e=e,
        alpha=alpha,
        new_f=np.array([1.0, 1.0, 1.0, 0.0]),
        order=4.0,
    )


def dopri5():
    """Dormand & Prince (1980) 5(4) with FSAL; ``b`` 5th order, ``bh`` 4th order."""
    a = _lower(
        [
            [1 / 5],
            [3 / 40, 9 / 40],
            [44 / 45, -56 / 15, 32 / 9],
            [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
            [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
            [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
        ],
        7,
    )
    b = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0])
    bh = np.array([5179 / 57600, 0.0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40])
    c = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
    return dict(kind=FSAL, a=a, c=c, b=b, e=b - bh, order=5.0)


def rosenbrock(tab) -> Rosenbrock:
    """The compiled stepper's record of a Rosenbrock table (:func:`rodas4`, :func:`ros_nr`)."""
    keys = ("a", "c", "m", "e", "alpha", "new_f")
    return Rosenbrock(
        *(tab[k] for k in keys), float(tab["gamma"]), float(tab["order"]), int(tab["s"])
    )


def euler():
    """Explicit Euler: no stages beyond the step's own rate."""
    return dict(kind=EULER, a=np.zeros((1, 1)), c=np.zeros(1), order=1.0)


def rk4():
    """Classical Runge-Kutta: ``y + h/6 (k1 + 2 k2 + 2 k3 + k4)``."""
    a = _lower([[0.5], [0.0, 0.5], [0.0, 0.0, 1.0]], 4)
    return dict(
        kind=WEIGHTED,
        a=a,
        c=np.array([0.0, 0.5, 0.5, 1.0]),
        w=np.array([1.0, 2.0, 2.0, 1.0]),
        div=6.0,
        order=4.0,
    )


def explicit_rk(tab) -> ExplicitRK:
    """The compiled stepper's record of an explicit table (:func:`euler`, :func:`rk4`,
    :func:`dopri5`); weights and error weights a table does not use are zeros."""
    a = np.asarray(tab["a"], dtype=float)
    s = a.shape[0]
    coef = np.zeros((s + 3, s))
    coef[:s] = a
    coef[s] = tab["c"]
    coef[s + 1] = tab.get("w", 0.0)
    coef[s + 2] = tab.get("e", 0.0)
    return ExplicitRK(int(tab["kind"]), coef, float(tab.get("div", 1.0)), float(tab["order"]))
