"""Measured stability limits of the explicit integrators on the inertial model.

The inertial model's fastest mode is the relaxation of the spin about the symmetry axis,
``d omega_2/dt = -omega_2 / tau_spin`` (eq. 10-12; ``tau_spin ~ 2.7e-8 s`` for E. coli),
faster than the translational relaxation (``~1.3e-7 s``). On ``y' = -y/tau`` explicit Euler is
stable for ``dt/tau <= 2`` and classical RK4 for ``dt/tau <= 2.785`` (where its stability
polynomial ``1 - z + z^2/2 - z^3/6 + z^4/24`` reaches modulus 1 on the negative real axis).

:func:`explicit_threshold` finds the measured limit by bisection on ``dt / tau_min``: a run
of ``n_steps`` fixed steps in simple shear is unstable if it ends non-finite or its angular
velocity grows past ``blowup`` times the stable value.
"""

from __future__ import annotations

import math

import numpy as np

from flowfem.errors import ParameterError

from .cells import Cells
from .flows import SimpleShear
from .methods import METHODS
from .params import Physics
from .shape import CellShape
from .simulate import simulate

THEORY = {m: METHODS[m].real_stability for m in ("euler", "rk4")}


def fastest_relaxation(shape: CellShape) -> float:
    """``tau_min`` (s): the shortest translational or rotational relaxation time."""
    return float(
        min(shape.translational_relaxation_times().min(), shape.rotational_relaxation_times().min())
    )


def growth(
    method: str, shape: CellShape, ratio: float, n_steps: int = 20_000, shear: float = 100.0
) -> tuple[float, str]:
    """``(max |omega| / max(shear, 1), status)`` after ``n_steps`` fixed steps of
    ``dt = ratio * tau_min`` on the inertial model in simple shear, from an axis out of the
    shear plane (which excites the spin); ``inf`` when the run ends non-finite."""
    tau = fastest_relaxation(shape)
    dt = ratio * tau
    cells = Cells(np.zeros((1, 3)), np.array([[1.0, 0.3, 0.2]]), shape)
    T = n_steps * dt
    res = simulate(
        SimpleShear(shear),
        cells,
        T,
        model="inertial",
        integrator=method,
        dt=dt,
        save_every=T / 4,
        physics=Physics.none(),
    )
    w = np.abs(res.angular_velocity[0])
    g = float(w.max()) / max(shear, 1.0) if np.all(np.isfinite(w)) else math.inf
    return g, res.status_names[0]


def _stable(method, shape, ratio, n_steps, shear, blowup):
    g, status = growth(method, shape, ratio, n_steps, shear)
    return status == "done" and g < blowup


def explicit_threshold(
    method: str,
    shape: CellShape | None = None,
    *,
    n_steps: int = 20_000,
    shear: float = 100.0,
    lo: float = 1.0,
    hi: float = 4.0,
    rtol: float = 1e-3,
    blowup: float = 1e3,
) -> float:
    """Largest stable ``dt / tau_min`` of ``method`` ("euler" or "rk4"), by bisection to
    ``rtol`` (relative)."""
    if method not in THEORY:
        raise ParameterError("method", method, f"one of {sorted(THEORY)}")
    shape = shape or CellShape(beta=4.0)
    if not _stable(method, shape, lo, n_steps, shear, blowup):
        raise ParameterError("lo", lo, "a stable dt / tau_min (the bisection's lower end)")
    if _stable(method, shape, hi, n_steps, shear, blowup):
        raise ParameterError("hi", hi, "an unstable dt / tau_min (the bisection's upper end)")
    while (hi - lo) > rtol * lo:
        mid = math.sqrt(lo * hi)
        if _stable(method, shape, mid, n_steps, shear, blowup):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
