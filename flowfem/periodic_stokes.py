"""Periodic Stokes flow in one cell of a DLD post lattice, and the lattice's permeability.

On the cell of :mod:`flowfem.lattice_mesh` we solve

    -mu Lap u + grad p' = f,    div u = 0,

with ``u = 0`` on the post, floor and ceiling, ``u`` and ``p'`` periodic under ``a1`` and
``a2``, and ``f`` (Pa/m) a uniform body force in the plane: minus the mean pressure gradient.
The total pressure is ``p = p' - f . x``.

Periodicity is imposed by tying DOFs (Taylor-Hood P2-P1): DOFs whose locations (vertices and
edge midpoints for P2, vertices for P1) are images of each other under ``a1`` or ``a2`` join
one class (a union-find through connected components, so the four vertical corner edges,
related by ``a1``, ``a2`` and ``a1 +- a2``, become one class). With ``P`` the ``(n_full,
n_classes)`` restriction matrix (one 1 per row), the tied system is ``P^T K P`` for the
velocity-velocity, ``P_p^T B_c P`` for the divergence blocks, and a class holding any wall DOF
is a wall DOF (``u = 0``).

The periodic pressure is fixed only up to a constant (no boundary carries a pressure): one
pressure class is pinned to 0, which removes one divergence equation; that equation is
redundant, since the sum of all of them (test function ``q = 1``) is ``int div u = 0``, which
holds for every periodic ``u`` vanishing on the walls. Afterwards the pressure is shifted to
zero mean, ``int p' dV = 0``.

The solve is linear in ``f``: the two unit forcings ``f = e_x`` and ``f = e_y`` (1 Pa/m) give
``u1``, ``u2`` on the same matrix (one LU factorisation for ``direct``), and any forcing is
``f_x u1 + f_y u2``. The Darcy (superficial) mean velocity

    <u> = (1 / (A_cell H)) int_cell u dV = (K / mu) f

(``A_cell = lambda_r lambda``, post included) defines the permeability ``K`` (2x2, m^2),
symmetric by Onsager reciprocity (the Stokes operator is self-adjoint). A mean velocity ``U``
along the unit vector ``d`` needs ``f = mu K^-1 U d``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import skfem
from scipy.sparse.csgraph import connected_components, reverse_cuthill_mckee

from . import lattice_flux
from . import stokes_forms as forms
from . import stokes_solvers as solvers
from .errors import ParameterError, check_positive
from .lattice_mesh import MATCH_RTOL, PAIRS, LatticeMesh, match_points
from .stokes import L_SOLVER, MU_WATER, solver_mesh
from .topology import share

WALLS = ("post", "floor", "ceiling")
SECTION_PLANES = 11
"""Sections ``x = const`` across the cell: the plane integrals' imbalance is their RMS, and
the conservative fluxes are reported at them (besides the two faces)."""


@skfem.LinearForm
def _unit_load(v, w):
    """``int v dV``: the load of a uniform unit body force per component."""
    return v


def tie_classes(basis: skfem.CellBasis, cell, mesh: skfem.MeshTet, scale: float):
    """Periodic classes of the DOFs of a scalar ``basis`` on ``mesh`` (coordinates in units of
    ``scale`` metres): ``(labels (n,), n_classes)``; DOF ``i`` belongs to class ``labels[i]``.

    Each DOF of ``right`` (``back``) is joined to the DOF of ``left`` (``front``) at
    ``x - a1`` (``x - a2``); chains join the corner edges into one class."""
    locs = basis.doflocs.T
    n = locs.shape[0]
    tol = MATCH_RTOL * max(cell.row_period, cell.lateral_period, cell.height) / scale
    vectors = (cell.a1 / scale, cell.a2 / scale)
    rows, cols = [], []
    for image, source, k in PAIRS:
        di = basis.get_dofs(mesh.boundaries[image]).all()
        ds = basis.get_dofs(mesh.boundaries[source]).all()
        j = match_points(locs[ds], locs[di], vectors[k], tol)
        rows.append(di)
        cols.append(ds[j])
    r, c = np.concatenate(rows), np.concatenate(cols)
    graph = sp.coo_matrix((np.ones(len(r)), (r, c)), shape=(n, n))
    return connected_components(graph, directed=False)[::-1]


def restriction(labels: np.ndarray, n_classes: int) -> sp.csr_matrix:
    """``P`` (n, n_classes) with ``P[i, labels[i]] = 1``: full DOFs from class values."""
    n = len(labels)
    return sp.csr_matrix((np.ones(n), (np.arange(n), labels)), shape=(n, n_classes))


@dataclass
class PeriodicSystem:
    """The tied, condensed Stokes system of a cell in solver units (mu = 1, micrometres).

    ``Pu`` / ``Pp`` restrict to classes; ``free`` are the velocity classes off the walls (RCM
    order), ``pfree`` the pressure classes but the pinned one (RCM order)."""

    system: solvers.CondensedSystem
    Pu: sp.csr_matrix
    Pp: sp.csr_matrix
    free: np.ndarray
    pfree: np.ndarray
    load: np.ndarray  # int phi_i dV per full velocity DOF (um^3)
    Mp: sp.csr_matrix  # full P1 mass (um^3)
    basis_u: skfem.CellBasis
    basis_p: skfem.CellBasis
    smesh: skfem.MeshTet
    n_full: int

    def rhs(self, f_scaled) -> np.ndarray:
        """Right-hand side for a body force ``f_scaled`` (2,) in solver units."""
        lr = self.Pu.T @ self.load
        b_u = [fc * lr[self.free] for fc in (*f_scaled, 0.0)]
        return np.concatenate([*b_u, np.zeros(len(self.pfree))])

    def expand(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Full velocity (3, Nn) and zero-mean pressure (Nv,) from a solution vector."""
        nf = len(self.free)
        ur = np.zeros((3, self.Pu.shape[1]))
        for c in range(3):
            ur[c, self.free] = x[c * nf : (c + 1) * nf]
        pr = np.zeros(self.Pp.shape[1])
        pr[self.pfree] = x[3 * nf :]
        U = np.stack([self.Pu @ ur[c] for c in range(3)])
        p = self.Pp @ pr
        ones = np.ones_like(p)
        p -= (ones @ (self.Mp @ p)) / (ones @ (self.Mp @ ones))
        return U, p


def periodic_system(lmesh: LatticeMesh) -> PeriodicSystem:
    """Assemble, tie and condense the periodic Stokes system of ``lmesh``."""
    mesh, cell = lmesh.mesh, lmesh.cell
    smesh = solver_mesh(mesh)
    blocks = forms.assemble(smesh)
    bu, bp = blocks.basis_u, blocks.basis_p
    lab_u, nu = tie_classes(bu, cell, smesh, L_SOLVER)
    lab_p, npc = tie_classes(bp, cell, smesh, L_SOLVER)
    Pu, Pp = restriction(lab_u, nu), restriction(lab_p, npc)
    wall_facets = np.concatenate([smesh.boundaries[g] for g in WALLS])
    wall = np.unique(lab_u[bu.get_dofs(wall_facets).all()])
    free = np.setdiff1d(np.arange(nu), wall)
    A = (Pu.T @ blocks.A @ Pu).tocsr()
    free = free[reverse_cuthill_mckee(A[free][:, free].tocsr(), symmetric_mode=True)]
    Mp_r = (Pp.T @ blocks.Mp @ Pp).tocsr()
    pfree = np.arange(npc - 1)  # pin the last pressure class (see the module docstring)
    pfree = pfree[reverse_cuthill_mckee(Mp_r[pfree][:, pfree].tocsr(), symmetric_mode=True)]
    B = [(Pp.T @ b @ Pu).tocsr()[pfree][:, free].tocsr() for b in blocks.B]
    system = solvers.CondensedSystem(A[free][:, free].tocsr(), B, Mp_r[pfree][:, pfree].tocsr())
    load = _unit_load.assemble(bu)
    return PeriodicSystem(
        system, Pu, Pp, free, pfree, load, blocks.Mp, bu, bp, smesh, blocks.n_dofs
    )


@dataclass
class LatticeSolution:
    """Periodic flow in a lattice cell (SI units).

    ``velocity`` (3, Nn) m/s at the DOFs of the scalar P2 basis of ``lattice_mesh.mesh``,
    ``pressure`` (Nv,) Pa the periodic part ``p'`` (zero mean; the total pressure is
    ``p' - forcing . x``), ``unit_velocity`` (2, 3, Nn) the responses to ``f = e_x``, ``e_y``
    (m/s per Pa/m), ``permeability`` K (2, 2) m^2, ``pure_gradient_angle`` the flow angle of
    ``f = e_x`` (rad), ``forcing`` f (2,) Pa/m, ``mean_velocity`` the measured <u> (2,) m/s,
    ``direction_error`` the angle from ``direction`` to it (rad)."""

    cell: object
    lattice_mesh: LatticeMesh
    viscosity: float
    permeability: np.ndarray
    pure_gradient_angle: float
    forcing: np.ndarray
    mean_velocity: np.ndarray
    direction: np.ndarray
    direction_error: float
    velocity: np.ndarray
    pressure: np.ndarray
    unit_velocity: np.ndarray = field(repr=False)
    unit_pressure: np.ndarray = field(repr=False)
    diagnostics: dict = field(default_factory=dict)

    @property
    def symmetry_error(self) -> float:
        """``|K_xy - K_yx| / ||K||``."""
        K = self.permeability
        return float(abs(K[0, 1] - K[1, 0]) / np.linalg.norm(K))

    def field(self):
        """The :class:`flowfem.field.FlowField` of the cell: walls ``post``, ``floor``,
        ``ceiling`` only (the periodic faces are neither walls nor ports:
        ``metadata["ports"]`` is empty), ``metadata["lattice"]`` the cell and its flow."""
        from .field import FlowField

        mesh = self.lattice_mesh.mesh
        groups = {g: mesh.boundaries[g] for g in WALLS}
        walls = share(mesh, skfem.MeshTet(mesh.p, mesh.t).with_boundaries(groups))
        meta = {
            "mesh_key": self.lattice_mesh.key,
            "viscosity": self.viscosity,
            "lattice": {
                **self.cell.as_dict(),
                "permeability": self.permeability.tolist(),
                "pure_gradient_angle": self.pure_gradient_angle,
                "forcing": self.forcing.tolist(),
                "mean_velocity": self.mean_velocity.tolist(),
            },
        }
        return FlowField.from_skfem(walls, self.velocity, self.pressure, ports=(), metadata=meta)

    def __repr__(self):
        K = self.permeability
        return (
            f"LatticeSolution(K = [[{K[0, 0]:.4g}, {K[0, 1]:.4g}], [{K[1, 0]:.4g}, "
            f"{K[1, 1]:.4g}]] m^2, pure-gradient angle {math.degrees(self.pure_gradient_angle):.3f}"
            f" deg, forcing {self.forcing} Pa/m, {self.diagnostics.get('n_dofs')} DOFs)"
        )


def darcy_velocity(ps: PeriodicSystem, cell, U: np.ndarray) -> np.ndarray:
    """Darcy mean ``<u> = int u dV / (A_cell H)`` (2,) of the full velocity ``U`` (3, Nn)."""
    vol = cell.area * cell.height / L_SOLVER**3
    return (U[:2] @ ps.load) / vol


def face_fluxes(ps: PeriodicSystem, U: np.ndarray) -> dict:
    """Outward flux ``int u . n dS`` (m^3/s) through each boundary group."""
    out = {}
    for name, facets in ps.smesh.boundaries.items():
        fb = forms.facet_basis(ps.basis_u, facets)
        out[name] = forms.facet_integral(fb, U, vector=True) * L_SOLVER**2
    return out


def _conservative(ps: PeriodicSystem, cell, vertices: np.ndarray, U: np.ndarray, q_left) -> dict:
    """The conservative fluxes of ``U`` (m^3/s) through the sections of both families and
    their largest imbalance (see :func:`solve_lattice`'s diagnostics)."""
    b = lattice_flux.flux_moments(ps.basis_u, ps.basis_p, U) * L_SOLVER**2
    s1, s2 = cell.fractional(vertices)
    levels = lattice_flux.section_levels(SECTION_PLANES)
    f1 = lattice_flux.conservative_fluxes(b, s1, levels)
    f2 = lattice_flux.conservative_fluxes(b, s2, levels)
    spread = max(np.ptp(f1), np.ptp(f2)) / abs(f1[0])
    return {
        "conservative_fluxes": f1.tolist(),
        "conservative_flux_imbalance": float(spread),
        "conservative_face_difference": float(f1[0] / q_left - 1),
    }


def _solve_unit_forcings(ps, solver, rtol, maxiter, restart):
    """Solve for ``f_scaled = e_x`` and ``e_y``; return the solution vectors and reports."""
    b = np.column_stack([ps.rhs((1.0, 0.0)), ps.rhs((0.0, 1.0))])
    if solver == "auto":
        solver = "direct" if ps.system.shape[0] <= solvers.AUTO_DIRECT_MAX_DOFS else "amg"
    kw = dict(solver=solver, rtol=rtol, maxiter=maxiter, restart=restart)
    if solver == "direct":  # one factorisation, both right-hand sides
        x, rep = solvers.solve(ps.system, b, **kw)
        return [x[:, 0], x[:, 1]], [rep]
    out = [solvers.solve(ps.system, b[:, k], **kw) for k in range(2)]
    return [o[0] for o in out], [o[1] for o in out]


def _direction(direction) -> np.ndarray:
    d = np.asarray(direction, dtype=float).reshape(-1)
    if d.shape != (2,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0.0:
        raise ParameterError("direction", direction, "a finite non-zero 2-vector (x, y)")
    return d / np.linalg.norm(d)


def _angle_between(d: np.ndarray, v: np.ndarray) -> float:
    return float(math.atan2(d[0] * v[1] - d[1] * v[0], d @ v))


def solve_lattice(
    lmesh: LatticeMesh,
    *,
    viscosity: float = MU_WATER,
    mean_velocity: float = 100e-6,
    direction=(1.0, 0.0),
    solver: str = "auto",
    rtol: float = 1e-8,
    maxiter: int = 2000,
    restart: int = 200,
    gap_section: bool = True,
) -> LatticeSolution:
    """Periodic Stokes flow through a lattice cell with a prescribed mean velocity.

    Parameters
    ----------
    lmesh : LatticeMesh
        From :func:`flowfem.lattice_mesh.build_lattice_mesh`.
    viscosity : float
        Dynamic viscosity mu (Pa s); default water at 25 C.
    mean_velocity : float
        Superficial (Darcy) mean speed ``U = |<u>|`` (m/s), > 0.
    direction : 2-vector
        Direction ``d`` of the mean flow in the plane (normalised here); default the array
        axis x.
    solver : {"auto", "direct", "amg"}
        As in :func:`flowfem.stokes_solvers.solve`; ``direct`` factorises once for both
        forcings, ``amg`` runs GMRES once per forcing.
    rtol, maxiter, restart : float, int, int
        GMRES settings (``amg``).
    gap_section : bool
        Also integrate the flux over the planes ``x = const`` (the plane ``x = 0`` runs from
        the post to its lateral image); see ``diagnostics["gap_flux_imbalance"]``.

    Returns
    -------
    LatticeSolution
        ``diagnostics``: ``n_dofs`` (full), ``n_free`` (condensed unknowns), solver, iterations,
        residuals, timings (s), ``fluxes`` (outward, m^3/s, per face for the solution),
        ``flux_sum`` (all faces, relative to the left-face flux);
        ``conservative_fluxes`` the conservative (variational) fluxes of
        :mod:`flowfem.lattice_flux` (m^3/s) through the left face's section, ``SECTION_PLANES``
        sections ``x = const`` across the cell (each through the post and one gap) and the
        right face's, and ``conservative_flux_imbalance`` the largest difference among them
        and among the lateral sections (constant ``s2``), relative to the first: zero up to
        the solver's residual (direct: round-off; AMG: below its rtol; both tested);
        ``conservative_face_difference`` the left face's conservative flux against its plane
        integral, relative (a discretisation error). With ``gap_section``: ``gap_flux`` and
        ``gap_flux_imbalance = (Q_gap - Q_left) / Q_left`` for the plane integral through
        ``x = 0`` with ``Q_left`` the plane integral over ``left``: zero for an exactly
        divergence-free field, ``int_{x<0} div u dV`` for Taylor-Hood (which conserves mass
        only against P1 test functions); ``section_flux_imbalance_rms`` the RMS of that over
        ``SECTION_PLANES`` sections ``x = const`` spread across the cell (the single plane
        ``x = 0`` changes sign from mesh to mesh; the RMS falls about as h^3: 5.2e-3, 2.5e-3,
        3.6e-4, 2.4e-4 at ``h_post`` = 1.6, 1.1, 0.8, 0.55 um on the D = 8 um, G = 4 um,
        eps = 0.1 cell).
    """
    if not isinstance(lmesh, LatticeMesh):
        raise ParameterError("lmesh", type(lmesh).__name__, "a LatticeMesh from build_lattice_mesh")
    mu = check_positive("viscosity", viscosity, unit="Pa s")
    U0 = check_positive("mean_velocity", mean_velocity, unit="m/s")
    d = _direction(direction)
    if solver not in solvers.SOLVERS:
        raise ParameterError("solver", solver, "one of " + ", ".join(map(repr, solvers.SOLVERS)))
    cell = lmesh.cell
    t0 = time.perf_counter()
    ps = periodic_system(lmesh)
    t_asm = time.perf_counter() - t0
    xs, reps = _solve_unit_forcings(ps, solver, rtol, maxiter, restart)
    t_solve = time.perf_counter() - t0 - t_asm
    # f_scaled = f L^2 / mu; velocity in m/s; p_SI = p' mu / L. For f = 1 Pa/m: u = x L^2/mu.
    units = [ps.expand(x) for x in xs]
    uvel = np.stack([u for u, _ in units]) * (L_SOLVER**2 / mu)
    upres = np.stack([p for _, p in units]) * L_SOLVER
    K = mu * np.column_stack([darcy_velocity(ps, cell, uvel[k]) for k in range(2)])
    forcing = mu * np.linalg.solve(K, U0 * d)
    vel = forcing[0] * uvel[0] + forcing[1] * uvel[1]
    pres = forcing[0] * upres[0] + forcing[1] * upres[1]
    umean = darcy_velocity(ps, cell, vel)
    fluxes = face_fluxes(ps, vel)
    q_left = -fluxes["left"]
    diag = {
        "n_dofs": ps.n_full,
        "n_free": ps.system.shape[0],
        "solver": reps[0].solver,
        "iterations": [r.iterations for r in reps],
        "residuals": [r.residual for r in reps],
        "amg_setup_s": [r.setup_s for r in reps],
        "timings": {"assemble_tie_s": t_asm, "solve_s": t_solve},
        "fluxes": fluxes,
        "flux_sum": sum(fluxes.values()) / q_left,
        "left_right_mismatch": (fluxes["left"] + fluxes["right"]) / q_left,
        "front_back_mismatch": (fluxes["front"] + fluxes["back"]) / q_left,
        **_conservative(ps, cell, lmesh.mesh.p.T, vel, q_left),
    }
    sol = LatticeSolution(
        cell,
        lmesh,
        mu,
        K,
        float(math.atan2(K[1, 0], K[0, 0])),
        forcing,
        umean,
        d,
        _angle_between(d, umean),
        vel,
        pres,
        uvel,
        upres,
        diag,
    )
    if gap_section:
        t1 = time.perf_counter()
        fobj = sol.field()
        verts, tets = lmesh.mesh.p.T, lmesh.mesh.t.T
        q_gap = lattice_flux.plane_flux(fobj, verts, tets, 0.0)
        diag["gap_flux"] = q_gap
        diag["gap_flux_imbalance"] = (q_gap - q_left) / q_left
        planes = lattice_flux.section_levels(SECTION_PLANES)[1:-1] * cell.row_period
        imb = [lattice_flux.plane_flux(fobj, verts, tets, x) / q_left - 1 for x in planes]
        diag["section_flux_imbalance_rms"] = float(np.sqrt(np.mean(np.square(imb))))
        diag["timings"]["gap_flux_s"] = time.perf_counter() - t1
    diag["timings"]["total_s"] = time.perf_counter() - t0
    return sol
