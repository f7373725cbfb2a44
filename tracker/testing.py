"""Flows made to fail, for tests of the tracker's failure statuses (``nonfinite``,
``step_underflow``): records of the compiled flow protocol (:mod:`tracker.flow_protocol`).

They live in the package, not in a test module, because numba's on-disk cache of the driver
(``cache=True``) pickles the record classes it was compiled for into one index per function:
a class a later process cannot import (a test module's) would make that index, and every
cached driver in it, fail to load there (``ModuleNotFoundError`` from numba's cache).

- ``kind 0``, a point sink, ``u = -k x / |x|^3``: a cell on its way in reaches the origin in
  the finite time ``T = |x0|^3 / (3 k)``, where the speed diverges;
- ``kind 1``, uniform ``u = (k, 0, 0)`` (``k`` a speed) with NaN from ``x = x_nan`` on (a
  corrupt field).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from .flow_protocol import register_flow
from .state import FB_G, FB_UF


class StatusFlowKernel(NamedTuple):
    kind: int
    k: float  # sink strength (m^3/s) or speed U (m/s)
    x_nan: float


@njit(cache=True)
def status_point(kind, k, x_nan, x0, x1, x2, out, o):
    for i in range(12):
        out[o + i] = 0.0
    if kind == 0:
        r2 = x0 * x0 + x1 * x1 + x2 * x2
        r = math.sqrt(r2)
        r3 = r2 * r
        x = (x0, x1, x2)
        for i in range(3):
            out[o + i] = -k * x[i] / r3
            for j in range(3):
                d = 1.0 if i == j else 0.0
                out[o + 3 + 3 * i + j] = -k * (d / r3 - 3.0 * x[i] * x[j] / (r3 * r2))
    elif x0 < x_nan:
        out[o] = k
    else:
        for i in range(12):
            out[o + i] = np.nan
    return True


@njit(cache=True)
def status_evaluate(rec, fb, ib, x0, x1, x2):
    buf = np.empty(12)
    status_point(rec.kind, rec.k, rec.x_nan, x0, x1, x2, buf, 0)
    for i in range(3):
        fb[FB_UF + i] = buf[i]
    for i in range(9):
        fb[FB_G + i] = buf[3 + i]
    return True


register_flow(StatusFlowKernel, status_evaluate)


class StatusFlow:
    """Python side of :class:`StatusFlowKernel` (``velocity``/``gradient`` at points)."""

    def __init__(self, kind, k, x_nan=np.inf):
        self.rec = StatusFlowKernel(kind, float(k), float(x_nan))

    def kernel(self):
        return self.rec

    def _eval(self, points):
        pts = np.atleast_2d(np.asarray(points, float))
        out = np.empty((len(pts), 12))
        for n, p in enumerate(pts):
            status_point(*self.rec, p[0], p[1], p[2], out[n], 0)
        return out

    def velocity(self, points):
        return self._eval(points)[:, :3]

    def gradient(self, points):
        return self._eval(points)[:, 3:].reshape(-1, 3, 3)
