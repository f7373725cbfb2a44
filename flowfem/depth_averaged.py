"""Depth-averaged (2D) Stokes flow in a 2.5D device: Brinkman and Hele-Shaw (Darcy) models.

With the velocity assumed parabolic across the height H, ``u = U(x, y) 6 z (H - z) / H^2``
(z from the floor), depth-averaging Stokes flow gives for the depth-averaged velocity ``U``
and pressure ``P`` the Brinkman-type equations (Gondret, Rakotomalala, Rabaud, Salin and
Watzky, *Phys. Fluids* 9, 1841 (1997)) and, without the in-plane viscous term, Hele-Shaw flow
(H. S. Hele-Shaw, *Nature* 58, 34 (1898))::

    -mu Lap U + (12 mu / H^2) U + grad P = 0,   div U = 0        (Brinkman, ``laplacian=True``)
    U = -(H^2 / 12 mu) grad P,   -div((H^2 / 12 mu) grad P) = 0   (Hele-Shaw, ``laplacian=False``)

Brinkman: Taylor-Hood P2-P1 triangles, no-slip on side walls and obstacles, the inlet profile
imposed, natural (do-nothing) outlets. In a straight channel of width W its flow rate at a
given pressure gradient is ``1 - 2 tanh(kW/2)/(kW)``, ``k = sqrt(12)/H``, of the Hele-Shaw
value, against ``1 - 0.630 H/W`` for the exact 3D duct: a few 0.01 H / W. Hele-Shaw: a P2
pressure Poisson problem, the inflow as a normal flux on the inlet, zero normal flux on walls,
P = 0 on outlets. It cannot satisfy no-slip on side walls or posts (only the normal velocity
vanishes there): the fluid slips along them.

Inlet profile along the port (``inlet``): ``"developed"`` (default) the model's own fully
developed profile, ``1 - cosh(k (s - L/2)) / cosh(k L/2)`` for Brinkman, uniform for
Hele-Shaw; ``"parabolic"``; ``"uniform"``; scaled so that ``H int U.n ds`` is the flow rate.

:class:`DepthAveragedField` evaluates the reconstructed 3D field with the interface of
:class:`flowfem.field.FlowField` (``velocity``, ``gradient``; NaN outside the fluid), and
gives the compiled tracker its record (``kernel()``, :mod:`flowfem.tri_locate`), so that
:func:`tracker.simulate` follows it with any integrator, with analytic walls for contacts.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
import skfem
from scipy.sparse.linalg import spsolve
from skfem.helpers import dot, grad

from .errors import ParameterError, check_choice, check_points, check_positive
from .inlet import port_normal
from .mesh import MeshSizes
from .stokes import L_SOLVER, MU_WATER, _port_rates

INLETS = ("developed", "parabolic", "uniform")


@skfem.BilinearForm
def brinkman(u, v, w):
    """Scalar Brinkman operator ``grad u . grad v + k^2 u v`` (per velocity component)."""
    return dot(grad(u), grad(v)) + w.k2 * u * v


def divergence(c: int):
    """``q d u / d x_c``: P2 trial ``u``, P1 test ``q``."""
    return skfem.BilinearForm(lambda u, q, w: q * grad(u)[c])


@skfem.BilinearForm
def darcy(p, q, w):
    """Hele-Shaw pressure operator ``(H^2 / 12) grad p . grad q`` (mu = 1)."""
    return w.c * dot(grad(p), grad(q))


@skfem.LinearForm
def inflow(q, w):
    """Inflow flux density ``g q`` on the inlet facets."""
    return w.g * q


def _profile(kind, s, length, height, laplacian):
    """Unnormalised inlet profile at arc length ``s`` (same units as ``length``)."""
    if kind == "uniform" or (kind == "developed" and not laplacian):
        return np.ones_like(s)
    if kind == "parabolic":
        return s * (length - s)
    k = np.sqrt(12.0) / height
    return 1.0 - np.cosh(k * (s - length / 2)) / np.cosh(k * length / 2)


class DepthAveragedField:
    """A depth-averaged solution, evaluated as the 3D field ``u = U(x, y) 6 z (H - z) / H^2``.

    Built by :func:`solve_depth_averaged`. Values are exact for the finite-element field
    (Brinkman: the P2 velocity; Hele-Shaw: the L2 projection onto continuous P2 of
    ``-(H^2 / 12 mu) grad P``, whose raw form jumps across edges, where trajectories stick).
    In Python, points are located with matplotlib's trapezoid map; a velocity + gradient call
    for one point costs ~70 us, batches ~1.3 us per point. ``kernel()`` gives the compiled
    tracker its record (:mod:`flowfem.tri_locate`: a binned exact triangle search).
    ``grad[n, i, j] = du_i/dx_j`` with the ``d/dz`` column; ``u_z = 0``. The field has no
    wall triangles: give :func:`tracker.simulate` analytic walls (:mod:`tracker.walls`) for
    contacts; a cell that leaves the fluid, through a port or a wall, stops as ``outside``.

    Attributes
    ----------
    mesh : skfem.MeshTri
        The triangle mesh (m) with its boundary groups.
    height : float
        H (m).
    info : dict
        Model, DOFs, timings (s), port fluxes (m^3/s, positive out), mass balance.
    """

    def __init__(self, mesh, coeffs, height, info):
        from matplotlib.tri import TrapezoidMapTriFinder, Triangulation

        self.mesh, self.height, self.info = mesh, float(height), info
        self._centre, self._size = _geometry(mesh)
        self._c = coeffs  # (E, 3, 6): U_x, U_y, P in monomials of the local scaled coordinates
        self._last = None
        self._find = TrapezoidMapTriFinder(Triangulation(mesh.p[0], mesh.p[1], mesh.t.T))

    def kernel(self):
        """The record of the tracker's compiled flow protocol (:mod:`tracker.flow_protocol`):
        a :class:`flowfem.tri_locate.DepthAveragedKernel`, built on first use and kept."""
        if getattr(self, "_kernel", None) is None:
            from .tri_locate import DepthAveragedKernel, triangle_grid

            p, t = np.asarray(self.mesh.p, float), np.asarray(self.mesh.t, np.int64)
            self._kernel = DepthAveragedKernel(
                np.ascontiguousarray(self._c[:, :2, :]),
                np.ascontiguousarray(self._centre),
                np.ascontiguousarray(self._size),
                *triangle_grid(p, t),
                self.height,
            )
        return self._kernel

    def _eval(self, xy, rows):
        """``(N, len(rows), 3)``: value, d/dx, d/dy of the rows (U_x, U_y, P) at ``xy``.

        The last few-point result is kept: the tracker asks for the velocity, then the
        gradient, at the same point."""
        key = (xy.tobytes(), tuple(rows))
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        e = self._find(xy[:, 0], xy[:, 1])
        ok = e >= 0
        out = np.full((len(xy), len(rows), 3), np.nan)
        ee = e[ok]
        s = self._size[ee]
        X, Y = ((xy[ok] - self._centre[ee]) / s[:, None]).T
        c = self._c[ee][:, rows]
        m = np.zeros((3, 6, len(ee)))
        m[0, 0], m[0, 1], m[0, 2], m[0, 3], m[0, 4], m[0, 5] = 1.0, X, Y, X * X, X * Y, Y * Y
        m[1, 1], m[1, 3], m[1, 4] = 1.0 / s, 2 * X / s, Y / s
        m[2, 2], m[2, 4], m[2, 5] = 1.0 / s, X / s, 2 * Y / s
        out[ok] = np.einsum("erk,dke->erd", c, m)
        if len(xy) <= 4:
            self._last = (key, out)
        return out

    def depth_averaged(self, xy, gradient=False):
        """``U`` (N, 2) at planar points (m/s); with ``gradient``, also ``dU_i/dx_j`` (N, 2, 2)."""
        out = self._eval(check_points("xy", xy, dim=2), [0, 1]).copy()
        return (out[:, :, 0], out[:, :, 1:]) if gradient else out[:, :, 0]

    def _profile(self, z):
        H = self.height
        inside = (z >= 0.0) & (z <= H)
        f = np.where(inside, 6.0 * z * (H - z) / H**2, np.nan)
        return f, 6.0 * (H - 2.0 * z) / H**2

    def velocity(self, points):
        """Velocity (m/s) ``(N, 3)``; NaN outside the fluid."""
        pts = check_points("points", points)
        f, _ = self._profile(pts[:, 2])
        u = np.zeros((len(pts), 3))
        u[:, :2] = self._eval(pts[:, :2], [0, 1])[:, :, 0] * f[:, None]
        u[~np.isfinite(u[:, 0])] = np.nan
        return u

    def gradient(self, points):
        """Velocity gradient ``grad[n, i, j] = du_i/dx_j`` (1/s) ``(N, 3, 3)``; NaN outside."""
        pts = check_points("points", points)
        f, df = self._profile(pts[:, 2])
        v = self._eval(pts[:, :2], [0, 1])
        g = np.zeros((len(pts), 3, 3))
        g[:, :2, :2] = v[:, :, 1:] * f[:, None, None]
        g[:, :2, 2] = v[:, :, 0] * df[:, None]
        g[~np.isfinite(g[:, 0, 0])] = np.nan
        return g

    def pressure(self, points):
        """Pressure (Pa) ``(N,)`` at planar or 3D points (it does not vary with z)."""
        pts = np.atleast_2d(np.asarray(points, float))
        return self._eval(check_points("points", pts[:, :2], dim=2), [2])[:, 0, 0].copy()


def _coefficients(basis, values):
    """Per-element monomial coefficients ``(E, R, 6)`` of P2 fields ``values`` (R, Ndofs)."""
    X = basis.doflocs[:, basis.element_dofs]  # (2, 6, E) node coordinates
    centre, size = _geometry(basis.mesh)
    x, y = (X - centre.T[:, None, :]) / size
    M = np.stack([np.ones_like(x), x, y, x * x, x * y, y * y], axis=-1).transpose(1, 0, 2)
    rhs = np.stack([v[basis.element_dofs].T for v in values], axis=-1)  # (E, 6, R)
    return np.linalg.solve(M, rhs).transpose(0, 2, 1)


def _geometry(mesh):
    """Element centroids ``(E, 2)`` and sizes ``sqrt(2 area)`` ``(E,)``."""
    V = mesh.p[:, mesh.t]  # (2, 3, E)
    a, b = V[:, 1] - V[:, 0], V[:, 2] - V[:, 0]
    return V.mean(axis=1).T, np.sqrt(np.abs(a[0] * b[1] - a[1] * b[0]))


def _p1_to_p2(basis, p):
    """P2 node values of the P1 field ``p`` (vertex values; edge nodes are the midpoints)."""
    m = basis.mesh
    out = np.concatenate([p, 0.5 * (p[m.facets[0]] + p[m.facets[1]])])
    mid = 0.5 * (m.p[:, m.facets[0]] + m.p[:, m.facets[1]])
    if out.shape != (basis.N,) or not np.allclose(basis.doflocs, np.hstack([m.p, mid])):
        raise RuntimeError("unexpected P2 DOF numbering (vertices, then facets)")
    return out


def _arc(port, x):
    """Arc length (um) along ``port`` of points ``x`` (2, ...) in um."""
    p0, p1 = np.asarray(port.p0) / L_SOLVER, np.asarray(port.p1) / L_SOLVER
    d = (p1 - p0) / np.linalg.norm(p1 - p0)
    return np.einsum("i,i...->...", d, x - p0.reshape(2, *([1] * (x.ndim - 1))))


def solve_depth_averaged(
    layout,
    *,
    flow_rate,
    viscosity: float = MU_WATER,
    height: float | None = None,
    laplacian: bool = True,
    inlet: str = "developed",
    sizes: MeshSizes | None = None,
    mesh: skfem.MeshTri | None = None,
) -> DepthAveragedField:
    """Solve the depth-averaged Brinkman (or Hele-Shaw) model on the planar layout.

    Parameters
    ----------
    layout : flowfem.geometry.Layout
        The device (its planar fluid region).
    flow_rate : float or dict
        Volumetric flow rate (m^3/s) into the inlet (or ``{inlet: rate}``).
    viscosity : float
        Dynamic viscosity mu (Pa s).
    height : float, optional
        Channel height H (m); default ``layout.height``.
    laplacian : bool
        True: Brinkman (no-slip on side walls); False: Hele-Shaw, which slips along them.
    inlet : {"developed", "parabolic", "uniform"}
        Inlet profile along the port (see the module docstring).
    sizes, mesh : MeshSizes or skfem.MeshTri, optional
        Triangle sizes for :func:`flowfem.mesh2d.build_mesh_2d`, or a mesh from it (m).

    Returns
    -------
    DepthAveragedField
        ``info["timings"]``: ``mesh_s`` (gmsh), ``assemble_s``, ``solve_s`` (SuperLU with
        COLAMD: 0.2 s at 3.4e4 and 3.8 s at 1.0e5 DOFs on a post array; for Hele-Shaw with the
        velocity projection), ``total_s``.
    """
    from .mesh2d import build_mesh_2d

    H = check_positive("height", layout.height if height is None else height, unit="m")
    mu = check_positive("viscosity", viscosity, unit="Pa s")
    inlet = check_choice("inlet", inlet, INLETS)
    if not isinstance(laplacian, (bool, np.bool_)):
        raise ParameterError("laplacian", laplacian, "True (Brinkman) or False (Hele-Shaw)")
    rates = _port_rates(layout, flow_rate)
    t0 = time.perf_counter()
    mesh = build_mesh_2d(layout, sizes) if mesh is None else mesh
    t_mesh = time.perf_counter() - t0
    ports = {p.name: p for p in layout.ports}
    walls = np.concatenate([f for k, f in mesh.boundaries.items() if k not in ports])
    # solver units: lengths in um, mu = 1, pressure p' = p L / mu (as flowfem.stokes)
    sm = skfem.MeshTri(mesh.p / L_SOLVER, mesh.t).with_boundaries(mesh.boundaries)
    Hs = H / L_SOLVER
    b2 = skfem.Basis(sm, skfem.ElementTriP2(), intorder=4)
    n = b2.N
    fbs = {k: skfem.FacetBasis(sm, b2.elem, facets=sm.boundaries[k], intorder=4) for k in ports}
    integral = skfem.Functional(lambda w: w.f)

    def profile(name, x):
        return _profile(inlet, _arc(ports[name], x), ports[name].length / L_SOLVER, Hs, laplacian)

    t1 = time.perf_counter()
    if laplacian:
        bp = b2.with_element(skfem.ElementTriP1())
        A = brinkman.assemble(b2, k2=12.0 / Hs**2)
        B = [divergence(c).assemble(b2, bp) for c in range(2)]
        Z = sp.csr_matrix((n, n))
        K = sp.bmat([[A, Z, -B[0].T], [Z, A, -B[1].T], [-B[0], -B[1], None]], format="csr")
        x = np.zeros(K.shape[0])
        fixed = [b2.get_dofs(walls).all()]
        for name, q in rates.items():
            dofs = b2.get_dofs(sm.boundaries[name]).all()
            g = np.zeros(n)
            g[dofs] = profile(name, b2.doflocs[:, dofs])
            total = integral.assemble(fbs[name], f=np.asarray(fbs[name].interpolate(g)))
            g *= q / H / L_SOLVER / total  # the P2 interpolant carries exactly Q / H
            nrm = port_normal(ports[name], layout)
            x[dofs], x[n + dofs] = g[dofs] * nrm[0], g[dofs] * nrm[1]
            fixed.append(dofs)
        x[fixed[0]] = x[n + fixed[0]] = 0.0  # no-slip wins at the port's corners
        D = np.unique(np.concatenate(fixed))
        t_asm = time.perf_counter() - t1
        x = skfem.solve(*skfem.condense(K, x=x, D=np.concatenate([D, n + D])), solver=spsolve)
        t_solve = time.perf_counter() - t1 - t_asm
        values = [x[:n], x[n : 2 * n], _p1_to_p2(b2, x[2 * n :])]
    else:
        A = darcy.assemble(b2, c=Hs**2 / 12.0)
        f = np.zeros(n)
        for name, q in rates.items():
            fb = fbs[name]
            g = profile(name, np.asarray(fb.global_coordinates()))
            f += inflow.assemble(fb, g=g * q / H / L_SOLVER / integral.assemble(fb, f=g))
        out = np.concatenate([b2.get_dofs(sm.boundaries[p.name]).all() for p in layout.outlets])
        t_asm = time.perf_counter() - t1
        P = skfem.solve(*skfem.condense(A, f, D=out), solver=spsolve)
        # U = -(H^2/12) grad P is discontinuous across edges, where trajectories can stick
        # (opposing velocities on either side): L2-project it onto the continuous P2 space.
        gp = b2.interpolate(P).grad
        values = [b2.project(-(Hs**2) / 12.0 * gp[c]) for c in range(2)] + [P]
        t_solve = time.perf_counter() - t1 - t_asm

    coeffs = _coefficients(b2, values)

    def normal_velocity(fb):
        return sum(np.asarray(fb.interpolate(values[c])) * fb.normals[c] for c in range(2))

    coeffs[:, 2] *= mu / L_SOLVER  # pressure to Pa
    fluxes = {
        k: H * L_SOLVER * integral.assemble(fb, f=normal_velocity(fb)) for k, fb in fbs.items()
    }
    q_in = -sum(fluxes[p.name] for p in layout.inlets)
    q_out = sum(fluxes[p.name] for p in layout.outlets)
    info = {
        "model": "brinkman" if laplacian else "hele-shaw",
        "inlet": inlet,
        "height": H,
        "triangles": int(sm.t.shape[1]),
        "dofs": int(2 * n + sm.p.shape[1] if laplacian else n),
        "timings": {"mesh_s": t_mesh, "assemble_s": t_asm, "solve_s": t_solve},
        "fluxes": {k: float(v) for k, v in fluxes.items()},
        "mass_balance": float(abs(q_in - q_out) / abs(q_in)),
    }
    fld = DepthAveragedField(mesh, coeffs, H, info)
    info["timings"]["total_s"] = time.perf_counter() - t0
    return fld
