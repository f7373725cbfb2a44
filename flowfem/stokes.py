"""3D Stokes flow in a meshed device: Taylor-Hood P2-P1, inlet by flow rate (fully developed
profile from a 2D Poisson solve on the inlet face) or by pressure drop, no-slip walls,
natural (do-nothing) outlets.

The system is solved in scaled units (lengths in micrometres, mu = 1, pressure p' = p L / mu),
which keeps the velocity and pressure blocks of comparable size (in SI units, with cells of
h ~ 1e-6 m, the stiffness entries scale as mu h ~ 1e-9, the divergence blocks as h^2 ~ 1e-12
and the pressure mass as h^3 ~ 1e-18) and makes the pressure mass matrix the Schur-complement
approximation of :mod:`flowfem.stokes_solvers` without a 1 / mu factor.

Viscosity default 8.88e-4 Pa s (water at 25 C). The paper prints 8.88e-3 kg/(m s), but its
own stiffness figure, du/dt = -1.54e7 u for a sphere of a = 0.5 um, equals 6 pi a mu / m_p
only for mu = 8.88e-4 Pa s; the printed value is a misprint.
"""

from __future__ import annotations

import functools
import logging
import resource
import time
from dataclasses import dataclass, field

import numpy as np
import skfem
from scipy.sparse.csgraph import reverse_cuthill_mckee

from . import stokes_forms as forms
from . import stokes_solvers as solvers
from .errors import GeometryError, ParameterError, check_positive
from .inlet import inlet_profile
from .mesh import DeviceMesh
from .topology import share

log = logging.getLogger(__name__)
MU_WATER = 8.88e-4  # Pa s
L_SOLVER = 1e-6  # solver length unit (m)


@dataclass
class StokesDiagnostics:
    """What a solve did: fluxes per port (m^3/s, positive = out of the domain), mass balance
    ``|Q_in - Q_out| / Q_in``, relative divergence ``||div u|| / ||grad u||``, solver stats."""

    n_dofs: int
    fluxes: dict
    mass_balance: float
    divergence: float
    solver: str
    iterations: int
    residual: float
    residual_history: list = field(repr=False, default_factory=list)
    timings: dict = field(default_factory=dict)
    peak_memory_gb: float = 0.0
    amg: str = ""


@dataclass
class StokesSolution:
    """Velocity (3, Nn) m/s at the P2 DOFs of ``basis`` and pressure (Nv,) Pa at vertices."""

    device: DeviceMesh
    velocity: np.ndarray
    pressure: np.ndarray
    viscosity: float
    diagnostics: StokesDiagnostics
    settings: dict

    @functools.cached_property
    def basis(self) -> skfem.CellBasis:
        """The P2 basis (SI units) of ``velocity``, built on first use: on the sieve's 2x finer
        mesh it takes 10 s, which a solve that only makes its field need not spend."""
        return skfem.Basis(self.device.mesh, skfem.ElementTetP2(), intorder=forms.INTORDER)

    def field(self):
        """The :class:`flowfem.field.FlowField` that evaluates this solution anywhere."""
        from .field import FlowField

        meta = {
            "layout": self.device.layout.describe(),
            "mesh_key": self.device.key,
            "solver": self.settings,
            "viscosity": self.viscosity,
            "mass_balance": self.diagnostics.mass_balance,
        }
        ports = tuple(p.name for p in self.device.layout.ports)
        return FlowField.from_skfem(
            self.device.mesh, self.velocity, self.pressure, ports=ports, metadata=meta
        )

    def __repr__(self):
        d = self.diagnostics
        return (
            f"StokesSolution({self.device.layout.name!r}, {d.n_dofs} DOFs, {d.solver}, "
            f"{d.iterations} it, residual {d.residual:.1e}, mass balance "
            f"{d.mass_balance:.1e})"
        )


def solver_mesh(mesh: skfem.MeshTet) -> skfem.MeshTet:
    """``mesh`` in solver units (``L_SOLVER``), with its boundaries and, shared, its
    facets and edges (:mod:`flowfem.topology`)."""
    return share(mesh, skfem.MeshTet(mesh.p / L_SOLVER, mesh.t).with_boundaries(mesh.boundaries))


def _port_rates(layout, flow_rate) -> dict:
    if isinstance(flow_rate, dict):
        unknown = set(flow_rate) - {p.name for p in layout.inlets}
        if unknown:
            raise ParameterError(
                "flow_rate",
                sorted(unknown),
                "keys naming inlets: " + ", ".join(p.name for p in layout.inlets),
            )
        rates = {
            k: check_positive(f"flow_rate[{k!r}]", v, unit="m^3/s") for k, v in flow_rate.items()
        }
        missing = [p.name for p in layout.inlets if p.name not in rates]
        if missing:
            raise ParameterError(
                "flow_rate", flow_rate, f"a rate for every inlet (missing {missing})"
            )
        return rates
    q = check_positive("flow_rate", flow_rate, unit="m^3/s")
    if len(layout.inlets) != 1:
        raise ParameterError("flow_rate", q, "a dict {inlet name: rate} for several inlets")
    return {layout.inlets[0].name: q}


def solve_stokes(
    device: DeviceMesh,
    *,
    flow_rate: float | dict | None = None,
    pressure_drop: float | None = None,
    viscosity: float = MU_WATER,
    solver: str = "auto",
    rtol: float = 1e-9,
    maxiter: int = 2000,
    restart: int = 200,
) -> StokesSolution:
    """Solve Stokes flow in ``device``.

    Parameters
    ----------
    device : DeviceMesh
        From :func:`flowfem.mesh.build_mesh`.
    flow_rate : float or dict, optional
        Volumetric flow rate (m^3/s) into the inlet (or ``{inlet: rate}``), imposed as a fully
        developed profile. 0.1 uL/min = 1.667e-12 m^3/s.
    pressure_drop : float, optional
        Inlet pressure (Pa) over the outlets (which are at 0 Pa); give this or ``flow_rate``.
    viscosity : float
        Dynamic viscosity (Pa s); default water, 8.88e-4.
    solver : {"auto", "direct", "amg"}
        ``direct`` is sparse LU, ``amg`` GMRES with a block preconditioner built on a classical
        (Ruge-Stuben) AMG V-cycle (:mod:`flowfem.stokes_solvers`); ``auto`` takes ``direct``
        up to 30,000 unknowns after the Dirichlet DOFs are eliminated, ``amg`` above.
    rtol, maxiter, restart : float, int, int
        GMRES relative residual tolerance (true residual), maximum iterations, restart length
        (``amg``). At 1e-9 the velocity agrees with a direct solve to about 5e-9 relative.
    """
    if not isinstance(device, DeviceMesh):
        raise ParameterError("device", type(device).__name__, "a DeviceMesh from build_mesh")
    if (flow_rate is None) == (pressure_drop is None):
        raise ParameterError(
            "flow_rate / pressure_drop", (flow_rate, pressure_drop), "exactly one of them given"
        )
    mu = check_positive("viscosity", viscosity, unit="Pa s")
    if solver not in solvers.SOLVERS:
        raise ParameterError("solver", solver, "one of " + ", ".join(map(repr, solvers.SOLVERS)))
    layout, mesh = device.layout, device.mesh
    for p in layout.ports:
        if p.name not in mesh.boundaries or len(mesh.boundaries[p.name]) == 0:
            raise GeometryError(f"port {p.name!r}", "no facets", "a port with mesh facets")
    t0 = time.perf_counter()
    smesh = solver_mesh(mesh)
    blocks = forms.assemble(smesh)
    t_asm = time.perf_counter() - t0
    bu = blocks.basis_u
    n = blocks.n_velocity
    U = np.zeros((3, n))
    wall_facets = np.concatenate([smesh.boundaries[g] for g in device.wall_groups])
    fixed = [bu.get_dofs(wall_facets).all()]
    rhs_u = np.zeros((3, n))
    if flow_rate is not None:
        for name, q in _port_rates(layout, flow_rate).items():
            port = next(p for p in layout.inlets if p.name == name)
            dofs, normal, w = inlet_profile(smesh, bu, port, layout)
            U[:, dofs] = (q / L_SOLVER**2) * w[None, :] * normal[:, None]
            fixed.append(dofs)
    else:
        dp = float(pressure_drop)
        if not np.isfinite(dp) or dp == 0.0:
            raise ParameterError("pressure_drop", pressure_drop, "a finite non-zero pressure (Pa)")
        for port in layout.inlets:
            fb = forms.facet_basis(bu, smesh.boundaries[port.name])

            for c in range(3):
                # -p_in n (n outward) on the inlet: rhs = -p' int v n_c ds
                rhs_u[c] -= (
                    dp * L_SOLVER / mu * skfem.LinearForm(lambda v, w, c=c: v * w.n[c]).assemble(fb)
                )
    D = np.unique(np.concatenate(fixed))
    free = np.setdiff1d(np.arange(n), D)
    # Reverse Cuthill-McKee orderings: the Krylov solve is memory-bound, and banded
    # matrices make the Gauss-Seidel sweeps and products 1.5x faster (benchmarks).
    free = free[reverse_cuthill_mckee(blocks.A[free][:, free].tocsr(), symmetric_mode=True)]
    pperm = reverse_cuthill_mckee(blocks.Mp, symmetric_mode=True)
    A_rows = blocks.A[free]
    A_II = A_rows[:, free].tocsr()
    A_ID = A_rows[:, D].tocsr()
    B_I = [b[pperm][:, free].tocsr() for b in blocks.B]
    B_D = [b[pperm][:, D].tocsr() for b in blocks.B]
    Mp = blocks.Mp[pperm][:, pperm].tocsr()
    b_u = np.concatenate([rhs_u[c][free] - A_ID @ U[c, D] for c in range(3)])
    b_p = sum(B_D[c] @ U[c, D] for c in range(3))
    system = solvers.CondensedSystem(A_II, B_I, Mp)
    b = np.concatenate([b_u, b_p])
    t_bc = time.perf_counter() - t0 - t_asm
    log.info(
        "Stokes %s: %d DOFs (%d free), assembled in %.1f s",
        layout.name,
        blocks.n_dofs,
        system.shape[0],
        t_asm,
    )

    from .progress import bar

    with bar(maxiter, f"Stokes {layout.name}", "iteration") as pb:

        def progress(it, r):
            log.info("  GMRES iteration %d: relative residual %.2e", it, r)
            pb.update(it - pb.n)
            pb.set_postfix(residual=f"{r:.1e}", refresh=False)

        x, rep = solvers.solve(
            system,
            b,
            solver=solver,
            rtol=rtol,
            maxiter=maxiter,
            restart=restart,
            progress=progress,
        )
    nf = len(free)
    for c in range(3):
        U[c, free] = x[c * nf : (c + 1) * nf]
    p_scaled = np.empty(blocks.n_pressure)
    p_scaled[pperm] = x[3 * nf :]
    t_solve = time.perf_counter() - t0 - t_asm - t_bc
    # diagnostics (in solver units; fluxes converted to m^3/s)
    fluxes = {}
    for port in layout.ports:
        fb = forms.facet_basis(bu, smesh.boundaries[port.name])
        fluxes[port.name] = forms.facet_integral(fb, U, vector=True) * L_SOLVER**2
    q_in = -sum(fluxes[p.name] for p in layout.inlets)
    q_out = sum(fluxes[p.name] for p in layout.outlets)
    div, gnorm = forms.divergence_norm(bu, U)
    timings = {
        "assemble_s": t_asm,
        "boundary_s": t_bc,
        "solve_s": t_solve,
        "amg_setup_s": rep.setup_s,
        "total_s": time.perf_counter() - t0,
    }
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2
    diag = StokesDiagnostics(
        n_dofs=blocks.n_dofs,
        fluxes=fluxes,
        mass_balance=abs(q_in - q_out) / abs(q_in) if q_in != 0 else float("nan"),
        divergence=div / gnorm if gnorm > 0 else 0.0,
        solver=rep.solver,
        iterations=rep.iterations,
        residual=rep.residual,
        residual_history=rep.residual_history,
        timings=timings,
        peak_memory_gb=peak,
        amg=rep.amg,
    )
    log.info(
        "Stokes %s: %s, %d iterations, residual %.1e, mass balance %.1e, %.1f s",
        layout.name,
        rep.solver,
        rep.iterations,
        rep.residual,
        diag.mass_balance,
        timings["total_s"],
    )
    settings = {
        "solver": rep.solver,
        "rtol": rtol,
        "maxiter": maxiter,
        "restart": restart,
        "flow_rate": flow_rate,
        "pressure_drop": pressure_drop,
    }
    return StokesSolution(device, U, p_scaled * mu / L_SOLVER, mu, diag, settings)
