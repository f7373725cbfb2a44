"""The compiled flow protocol: what a flow implements to run in the compiled tracker.

A flow that the compiled integrators can follow (with walls, Brownian motion, deposition and
ensembles) has a method ``kernel()`` returning a **flow record**: a ``typing.NamedTuple`` of
numpy arrays and numbers (whatever its evaluation needs, read-only by convention), whose
class is registered here with one compiled function::

    evaluate(rec, fb, ib, x0, x1, x2) -> bool

It writes the fluid velocity at the point ``(x0, x1, x2)`` (m) into ``fb[FB_UF:FB_UF+3]``
(m/s) and its gradient ``du_i/dx_j`` row-major into ``fb[FB_G:FB_G+9]`` (1/s), and returns
False if the point is outside the flow's domain (the cell then leaves: status ``outside``,
or ``exited`` through a port). ``ib[0]`` is the warm-start hint, kept per cell between calls
(for a mesh: the element found last, -1 at the start); ``ib[1:4]`` may hold lookup counters;
``fb[0:FB_UF]`` is scratch. Indices are those of :mod:`tracker.dynamics`.

The integrators call :func:`flow_eval`, which numba resolves at compile time from the
record's class: each flow compiles only its own evaluation, and nothing is looked up at run
time. Walls are a second, separate protocol (:mod:`tracker.wall_protocol`).

How to add a flow
-----------------
1. Define its record, e.g. ``class MyKernel(NamedTuple): a: np.ndarray; b: float``.
2. Write ``@njit(cache=True) def my_evaluate(rec, fb, ib, x0, x1, x2)`` as above.
3. ``register_flow(MyKernel, my_evaluate)`` at import of the flow's module, and give the
   flow class ``def kernel(self): return MyKernel(...)``. :func:`evaluate_record` evaluates
   a record at points from Python: compare it with the flow's ``velocity``/``gradient``.
   The Python interface (``velocity(points)``, ``gradient(points)``) is used by the
   post-processing and the scipy reference path; the compiled tracker uses only the record.

Records registered here: :class:`tracker.flows.AnalyticKernel` (the analytic flows),
:class:`flowfem.field.FemKernel` (:class:`~flowfem.field.FlowField`: P2 tetrahedra, element
walk from the hint) and :class:`flowfem.depth_averaged.DepthAveragedKernel` (P2 triangles
with the parabolic profile across the height).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numba.extending import overload

from .state import FB_SIZE, FB_UF, IB_SIZE

_EVALUATE: dict[type, object] = {}


def register_flow(record_class: type, evaluate) -> None:
    """Register the compiled ``evaluate(rec, fb, ib, x0, x1, x2) -> bool`` of a flow record
    class (a ``typing.NamedTuple``); see the module docstring."""
    if not (isinstance(record_class, type) and hasattr(record_class, "_fields")):
        raise TypeError(f"a flow record is a NamedTuple class, not {record_class!r}")
    _EVALUATE[record_class] = evaluate


def is_flow_record(rec) -> bool:
    return type(rec) in _EVALUATE


def flow_eval(rec, fb, ib, x0, x1, x2):  # pragma: no cover - replaced in compiled code
    """Compiled dispatch to the registered ``evaluate`` of ``rec``'s class."""
    raise NotImplementedError("flow_eval is called from compiled code only")


@overload(flow_eval, jit_options={"cache": True}, inline="always")
def _flow_eval(rec, fb, ib, x0, x1, x2):
    impl = _EVALUATE.get(getattr(rec, "instance_class", None))
    if impl is None:
        return None

    def call(rec, fb, ib, x0, x1, x2):
        return impl(rec, fb, ib, x0, x1, x2)

    return call


@njit(cache=True)
def _record_batch(rec, pts, buf, inside):
    fb = np.zeros(FB_SIZE)
    ib = np.zeros(IB_SIZE, np.int64)
    ib[0] = -1
    for n in range(pts.shape[0]):
        inside[n] = flow_eval(rec, fb, ib, pts[n, 0], pts[n, 1], pts[n, 2])
        if inside[n]:
            buf[n, :] = fb[FB_UF : FB_UF + 12]


def evaluate_record(rec, points):
    """``(u (N, 3), grad (N, 3, 3), inside (N,))`` of the flow record ``rec`` at ``points``
    (m) through its compiled ``evaluate``, one warm-started walk along the points; NaN
    outside."""
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
    buf = np.full((len(pts), 12), np.nan)
    inside = np.zeros(len(pts), np.bool_)
    _record_batch(rec, pts, buf, inside)
    return buf[:, :3].copy(), buf[:, 3:].reshape(-1, 3, 3).copy(), inside
