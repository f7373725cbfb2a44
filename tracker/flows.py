"""Flows the tracker can follow: analytic flows for validation and flowfem's FEM fields.

Every flow has ``velocity(points) -> (N, 3)`` and ``gradient(points) -> (N, 3, 3)`` with
``grad[n, i, j] = du_i/dx_j`` (SI units), the interface of :class:`flowfem.field.FlowField`;
``kernel()`` returns its record of the compiled flow protocol (:mod:`tracker.flow_protocol`),
used inside the integrators. This module registers the records of the analytic flows
(:class:`AnalyticKernel`), of :class:`flowfem.field.FlowField`, of
:class:`flowfem.depth_averaged.DepthAveragedField` and of
:class:`flowfem.lattice_field.LatticeField` (one periodic cell, points wrapped into it).
Any other object with ``velocity`` and ``gradient`` runs through the scipy reference path
of :func:`tracker.simulate` (no walls).

Analytic flows (``kind``):

0. :class:`Quiescent` - u = 0.
1. :class:`Uniform` - u = U.
2. :class:`SimpleShear` - u_x = rate * (y - y0): flow along x, gradient along y, vorticity
   along -z.
3. :class:`PlanePoiseuille` - u_x = 4 U_max z (h - z) / h^2 between plates z = 0 and z = h.
4. :class:`DuctFlow` - the rectangular-duct series of :mod:`flowfem.analytic`, flow along x,
   y in [0, W], z in [0, H].
5. :class:`LinearFlow` - u = A x for a constant traceless A (extension, solid-body rotation,
   any mix): the analytic flow whose fluid acceleration ``Du/Dt = A A x`` is not zero.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from flowfem.analytic import duct_pressure_gradient
from flowfem.errors import ParameterError, check_points, check_positive
from flowfem.field import FemKernel
from flowfem.lattice_field import LatticeKernel, wrap_point
from flowfem.p2eval import locate_eval_kernel
from flowfem.tri_locate import DepthAveragedKernel, depth_averaged_point

from .flow_protocol import register_flow
from .state import FB_G, FB_GB, FB_PTS, FB_UB, FB_UF

N_DUCT_TERMS = 60


class AnalyticKernel(NamedTuple):
    """Flow record of an analytic flow: its ``kind`` (0-5, see above) and parameters."""

    kind: int
    prm: np.ndarray


@njit(cache=True, inline="always")
def analytic_point(kind, prm, x0, x1, x2, out, o):
    """Velocity (``out[o:o+3]``) and gradient (row-major ``out[o+3:o+12]``) of analytic flow
    ``kind`` at ``(x0, x1, x2)``. Returns True if the point is inside the flow's domain."""
    for i in range(12):
        out[o + i] = 0.0
    if kind == 0:
        return True
    if kind == 1:
        out[o], out[o + 1], out[o + 2] = prm[0], prm[1], prm[2]
        return True
    if kind == 2:
        out[o] = prm[0] * (x1 - prm[1])
        out[o + 4] = prm[0]  # G[0, 1]
        return True
    if kind == 3:
        umax, h = prm[0], prm[1]
        out[o] = 4.0 * umax * x2 * (h - x2) / (h * h)
        out[o + 5] = 4.0 * umax * (h - 2.0 * x2) / (h * h)  # G[0, 2]
        return 0.0 <= x2 <= h
    if kind == 4:
        W, H, pre = prm[0], prm[1], prm[2]
        if not (0.0 <= x1 <= W and 0.0 <= x2 <= H):
            return False
        s = 0.0
        sy = 0.0
        sz = 0.0
        for k in range(int(prm[3])):
            n = 2.0 * k + 1.0
            kn = n * np.pi / H
            a = kn * (x1 - W / 2)
            b = n * np.pi * W / (2 * H)
            e = np.exp(abs(a) - b) / (1.0 + np.exp(-2.0 * b))
            ch = e * (1.0 + np.exp(-2.0 * abs(a)))
            sh = np.sign(a) * e * (1.0 - np.exp(-2.0 * abs(a)))
            sn, cs = np.sin(kn * x2), np.cos(kn * x2)
            s += (1.0 - ch) * sn / n**3
            sy += -kn * sh * sn / n**3
            sz += (1.0 - ch) * kn * cs / n**3
        out[o] = pre * s
        out[o + 4] = pre * sy
        out[o + 5] = pre * sz
        return True
    if kind == 5:
        for i in range(3):
            out[o + i] = prm[3 * i] * x0 + prm[3 * i + 1] * x1 + prm[3 * i + 2] * x2
        for i in range(9):
            out[o + 3 + i] = prm[i]
        return True
    return False


@njit(cache=True, inline="always")
def analytic_evaluate(rec, fb, ib, x0, x1, x2):
    """The flow protocol's ``evaluate`` for :class:`AnalyticKernel` (no lookup state)."""
    return analytic_point(rec.kind, rec.prm, x0, x1, x2, fb, FB_UF)


@njit(cache=True)
def fem_evaluate(rec, fb, ib, x0, x1, x2):
    """The flow protocol's ``evaluate`` for :class:`flowfem.field.FemKernel`: locate the
    point by a walk from the element in ``ib[0]`` (:mod:`flowfem.locate`), evaluate P2."""
    pts = fb[FB_PTS : FB_PTS + 3].reshape((1, 3))
    pts[0, 0], pts[0, 1], pts[0, 2] = x0, x1, x2
    ub = fb[FB_UB : FB_UB + 3].reshape((1, 3))
    gb = fb[FB_GB : FB_GB + 9].reshape((1, 3, 3))
    yes = np.bool_(True)  # not a literal: the same compiled kernel as FlowField's evaluation
    code = locate_eval_kernel(pts, ib[0:1], yes, rec.loc, yes, yes, ib[4:5], ub, gb, ib[1:4])
    if code != 0 or ib[4] < 0:
        return False
    ib[0] = ib[4]
    for i in range(3):
        fb[FB_UF + i] = fb[FB_UB + i]
    for i in range(9):
        fb[FB_G + i] = fb[FB_GB + i]
    return True


@njit(cache=True, inline="always")
def depth_averaged_evaluate(rec, fb, ib, x0, x1, x2):
    """The flow protocol's ``evaluate`` for :class:`flowfem.tri_locate.DepthAveragedKernel`:
    the triangle search starts at ``ib[0]``."""
    e = depth_averaged_point(rec, ib[0], x0, x1, x2, fb, FB_UF)
    if e < 0:
        return False
    ib[0] = e
    return True


@njit(cache=True, inline="always")
def lattice_evaluate(rec, fb, ib, x0, x1, x2):
    """The flow protocol's ``evaluate`` for :class:`flowfem.lattice_field.LatticeKernel`: the
    point is wrapped into the unit cell and evaluated there (the flow is periodic); outside
    beyond ``x_stop``."""
    if x0 > rec.x_stop:
        return False
    xw, yw = wrap_point(rec.a1x, rec.a1y, rec.a2y, x0, x1)
    return fem_evaluate(rec.cell, fb, ib, xw, yw, x2)


register_flow(AnalyticKernel, analytic_evaluate)
register_flow(FemKernel, fem_evaluate)
register_flow(DepthAveragedKernel, depth_averaged_evaluate)
register_flow(LatticeKernel, lattice_evaluate)


@njit(cache=True)
def _analytic_batch(kind, prm, pts, buf, inside):
    for n in range(pts.shape[0]):
        inside[n] = analytic_point(kind, prm, pts[n, 0], pts[n, 1], pts[n, 2], buf[n], 0)


class AnalyticFlow:
    """Base class: Python evaluation through the same compiled kernel."""

    kind = -1

    def params(self) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def kernel(self) -> AnalyticKernel:
        """The record of the compiled flow protocol."""
        return AnalyticKernel(self.kind, self.params())

    def _eval(self, points):
        pts = np.ascontiguousarray(check_points("points", points))
        buf = np.empty((len(pts), 12))
        inside = np.empty(len(pts), dtype=np.bool_)
        _analytic_batch(self.kind, self.params(), pts, buf, inside)
        u = buf[:, :3].copy()
        G = buf[:, 3:].reshape(-1, 3, 3).copy()
        u[~inside] = np.nan
        G[~inside] = np.nan
        return u, G, inside

    def velocity(self, points):
        return self._eval(points)[0]

    def gradient(self, points):
        return self._eval(points)[1]

    def contains(self, points):
        return self._eval(points)[2]

    def shear_rate(self) -> float:
        """A characteristic shear rate (1/s) for dimensionless numbers."""
        return 0.0


class Quiescent(AnalyticFlow):
    """Fluid at rest."""

    kind = 0

    def params(self):
        return np.zeros(1)


class Uniform(AnalyticFlow):
    """Uniform flow ``u = U`` (m/s)."""

    kind = 1

    def __init__(self, U=(1e-4, 0.0, 0.0)):
        self.U = np.asarray(check_points("U", U)[0])
        if not np.all(np.isfinite(self.U)):
            raise ParameterError("U", tuple(self.U), "3 finite velocity components in m/s")

    def params(self):
        return self.U.copy()


class SimpleShear(AnalyticFlow):
    """Simple shear ``u_x = rate * (y - y0)`` (rate in 1/s)."""

    kind = 2

    def __init__(self, rate=100.0, y0=0.0):
        if not np.isfinite(rate) or rate == 0.0:
            raise ParameterError("rate", rate, "a finite non-zero shear rate in 1/s")
        self.rate, self.y0 = float(rate), float(y0)

    def params(self):
        return np.array([self.rate, self.y0])

    def shear_rate(self):
        return abs(self.rate)


class PlanePoiseuille(AnalyticFlow):
    """Pressure-driven flow between plates z = 0 and z = h: ``u_x = 4 U_max z (h - z)/h^2``."""

    kind = 3

    def __init__(self, u_max=1e-3, h=20e-6):
        self.u_max = float(u_max)
        self.h = check_positive("h", h, unit="m")

    def params(self):
        return np.array([self.u_max, self.h])

    def shear_rate(self):
        return 4 * abs(self.u_max) / self.h

    def wall_distance(self, points, signed=False):
        """Distance to the nearer plate, inward normal, wall index (0 floor, 1 ceiling)."""
        z = check_points("points", points)[:, 2]
        lower = z <= self.h / 2
        d = np.where(lower, z, self.h - z)
        n = np.zeros((len(z), 3))
        n[:, 2] = np.where(lower, 1.0, -1.0)
        return (d if signed else np.abs(d)), n, np.where(lower, 0, 1)

    wall_names = ("floor", "ceiling")


class DuctFlow(AnalyticFlow):
    """Fully developed flow through a rectangular duct (flow rate in m^3/s, viscosity Pa s)."""

    kind = 4

    def __init__(
        self,
        flow_rate=1.667e-12,
        width=80e-6,
        height=20e-6,
        viscosity=8.88e-4,
        n_terms=N_DUCT_TERMS,
    ):
        self.W = check_positive("width", width, unit="m")
        self.H = check_positive("height", height, unit="m")
        self.mu = check_positive("viscosity", viscosity, unit="Pa s")
        self.Q = float(flow_rate)
        self.G = duct_pressure_gradient(self.Q, self.W, self.H, self.mu)
        self.n_terms = int(n_terms)

    def params(self):
        pre = 4 * self.H**2 * self.G / (np.pi**3 * self.mu)
        return np.array([self.W, self.H, pre, float(self.n_terms)])

    def shear_rate(self):
        return 6 * abs(self.Q) / (self.W * self.H**2)


class LinearFlow(AnalyticFlow):
    """Linear flow ``u = A x`` with a constant gradient ``A[i, j] = du_i/dx_j`` (1/s).

    A Stokes flow for any traceless ``A`` (the pressure is constant). Unlike the
    unidirectional flows its fluid acceleration ``Du/Dt = (grad u) u = A A x`` is not zero,
    so it tests the fluid-inertia terms: :meth:`solid_body_rotation` (``Du/Dt`` centripetal,
    heavy cells spiral outward) and :meth:`extension`.
    """

    kind = 5

    def __init__(self, A):
        A = np.asarray(A, dtype=float)
        if A.shape != (3, 3) or not np.all(np.isfinite(A)):
            raise ParameterError("A", A.tolist(), "a finite 3x3 velocity gradient in 1/s")
        scale = float(np.abs(A).max())
        if scale == 0.0 or abs(np.trace(A)) > 1e-12 * scale:
            raise ParameterError(
                "A", A.tolist(), "non-zero and traceless (|trace| <= 1e-12 max|A|: incompressible)"
            )
        self.A = A

    @classmethod
    def solid_body_rotation(cls, omega):
        """Rotation about z at ``omega`` rad/s: ``u = omega (-y, x, 0)``."""
        w = float(omega)
        return cls([[0.0, -w, 0.0], [w, 0.0, 0.0], [0.0, 0.0, 0.0]])

    @classmethod
    def extension(cls, rate):
        """Planar extension ``u = rate (x, -y, 0)``."""
        e = float(rate)
        return cls([[e, 0.0, 0.0], [0.0, -e, 0.0], [0.0, 0.0, 0.0]])

    def params(self):
        return self.A.ravel().copy()

    def shear_rate(self):
        return float(np.linalg.norm(self.A, 2))


def kernel_of(flow):
    """The flow's record of the compiled flow protocol, or None for a Python-only flow."""
    from .flow_protocol import is_flow_record

    rec = flow.kernel() if callable(getattr(flow, "kernel", None)) else None
    return rec if is_flow_record(rec) else None
