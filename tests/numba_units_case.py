"""Units and their callers for ``tests/test_numba_units.py``, in a module of their own so a
fresh process can import them (a cached caller finds its units by module and name)."""

import functools

import numpy as np
from numba import njit, types

from flowfem.numba_units import Unit, unit


@unit
def weighted(a, w):
    """sum(a) * w and len(a); raises on a negative sum (an exception crosses the call)."""
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i]
    if s * w < 0.0:
        raise ValueError("negative weighted sum")
    return s * w, a.shape[0]


def _scale_float(x, k):
    return x * k


def _scale_array(x, k):
    out = np.empty_like(x)
    for i in range(x.shape[0]):
        out[i] = x[i] * k
    return out


def _resolve_scale(x, k):
    if isinstance(x, types.Float):
        return _scale_float
    if isinstance(x, types.Array) and x.ndim == 1:
        return _scale_array
    return None


scale = Unit("scale", __name__, _resolve_scale)


@njit(cache=True, inline="always")
def _square(x):
    return x * x


@functools.cache
def _plus_one_of(f):
    def impl(x):
        return f(x) + 1.0

    return impl


# a closure over a compiled function: numba's own cache key of it differs in every process
shifted_square = Unit("shifted_square", __name__, lambda x: _plus_one_of(_square))


@njit(cache=True)
def caller(a, w):
    s, n = weighted(a, w)
    return s + n


@njit(cache=True)
def scales(x, k):
    """The two resolutions of one unit in one caller."""
    return scale(x[0], k) + scale(x, k).sum()


@njit(cache=True)
def closure_caller(x):
    return shifted_square(x)


@njit(cache=True)
def bad_call(x):
    return scale((x, x), 2.0)


def _mean(a):
    return a.sum() / a.shape[0]


# declared return types: a cold compile goes to the second process (flowfem.numba_offload)
mean = Unit("mean", __name__, lambda a: _mean, returns=types.float64)
mean_misdeclared = Unit("mean_misdeclared", __name__, lambda a: _mean, returns=types.int64)


@njit(cache=True)
def offload_caller(a):
    return mean(a) * 2.0


@njit(cache=True)
def misdeclared_caller(a):
    return mean_misdeclared(a)


@unit(returns=types.float64, lazy=True)
def lazy_double(x):
    return 2.0 * x


@njit(cache=True)
def lazy_caller(x, use):
    if use:
        return lazy_double(x)
    return x


def _half(x):
    return 0.5 * x


# compiled when the outermost compilation ends (while the second process may be busy)
deferred_half = Unit("deferred_half", __name__, lambda x: _half, returns=types.float64, defer=True)


@njit(cache=True)
def deferred_caller(x):
    return deferred_half(x) + 1.0
