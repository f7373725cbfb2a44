"""Errors raised by flowfem, and small validators that name the parameter and its valid range.

Every check raises :class:`ParameterError` (a ``ValueError``) whose message has the form
``"<name> = <value>: must be <allowed>"`` so that a user can see at once which argument is
wrong and what would be accepted.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


class ParameterError(ValueError):
    """A parameter is outside its valid range.

    Attributes
    ----------
    name : str
        The parameter's name as the user wrote it (e.g. ``"height"``).
    value : object
        The rejected value.
    allowed : str
        Human-readable description of the valid range.
    """

    def __init__(self, name: str, value: object, allowed: str, hint: str = ""):
        self.name = name
        self.value = value
        self.allowed = allowed
        msg = f"{name} = {value!r}: must be {allowed}"
        if hint:
            msg += f" ({hint})"
        super().__init__(msg)


class GeometryError(ParameterError):
    """A layout is invalid as a whole (obstacles close the channel, a port is missing, ...)."""


class SolverError(RuntimeError):
    """A linear solve did not converge or produced a non-finite result.

    Attributes
    ----------
    residuals : numpy.ndarray
        Relative residual history (one entry per iteration).
    info : dict
        Solver name, tolerance, iterations and any other diagnostics.
    """

    def __init__(self, message: str, residuals: Sequence[float] = (), info: dict | None = None):
        self.residuals = np.asarray(residuals, dtype=float)
        self.info = dict(info or {})
        tail = ""
        if len(self.residuals):
            tail = f" after {len(self.residuals)} iterations; last relative residuals " + ", ".join(
                f"{r:.2e}" for r in self.residuals[-5:]
            )
        super().__init__(message + tail)


def check_positive(name: str, value: float, *, unit: str = "") -> float:
    """Return ``float(value)`` if it is finite and > 0, else raise :class:`ParameterError`."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(
            name, value, f"a positive number{(' in ' + unit) if unit else ''}"
        ) from None
    if not math.isfinite(v) or v <= 0.0:
        raise ParameterError(name, value, f"a finite number > 0{(' ' + unit) if unit else ''}")
    return v


def check_range(
    name: str,
    value: float,
    lo: float,
    hi: float,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    unit: str = "",
) -> float:
    """Return ``float(value)`` if it lies in the interval, else raise :class:`ParameterError`."""
    lb = "(" if lo_open else "["
    rb = ")" if hi_open else "]"
    allowed = f"in {lb}{lo:g}, {hi:g}{rb}{(' ' + unit) if unit else ''}"
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, allowed) from None
    ok = math.isfinite(v) and (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not ok:
        raise ParameterError(name, value, allowed)
    return v


def check_int(name: str, value: int, lo: int, hi: int | None = None) -> int:
    """Return ``int(value)`` if it is an integer in ``[lo, hi]``."""
    allowed = f"an integer >= {lo}" if hi is None else f"an integer in [{lo}, {hi}]"
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ParameterError(name, value, allowed)
    if value < lo or (hi is not None and value > hi):
        raise ParameterError(name, value, allowed)
    return int(value)


def check_choice(name: str, value: str, choices: Sequence[str]) -> str:
    """Return ``value`` if it is one of ``choices``."""
    if value not in choices:
        raise ParameterError(name, value, "one of " + ", ".join(repr(c) for c in choices))
    return value


def check_points(name: str, points, dim: int = 3) -> np.ndarray:
    """Return points as a float ``(N, dim)`` array; one point ``(dim,)`` becomes ``(1, dim)``."""
    arr = np.asarray(points, dtype=float)
    if arr.ndim == 1 and arr.shape[0] == dim:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise ParameterError(name, f"array of shape {np.shape(points)}", f"of shape (N, {dim})")
    return arr
