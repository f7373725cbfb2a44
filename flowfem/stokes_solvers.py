"""Linear solvers for the condensed Stokes saddle-point system.

``direct``: scipy's sparse LU (SuperLU) on the assembled system; for small systems only: on
the duct of docs/speed_accuracy.md (section 4) it is already 5-15x slower than ``amg`` at
1.5e4-2.8e4 DOFs (6 s at 2.8e4, docs/charts/flow_error.json), and its time and memory grow
much faster with size (``benchmarks/bench_stokes.py`` measures both).

``amg``: GMRES (:mod:`flowfem.krylov`), right-preconditioned so that its residuals are the true
residuals, with the block upper-triangular preconditioner

    P = [[diag(A, A, A), -B^T], [0, -M_p]]

where ``A^-1`` is one classical (Ruge-Stuben) AMG V-cycle of the scalar P2 stiffness, applied
to the three velocity components at once (:class:`flowfem.amg.VectorVCycle`, the block
structure of the vector Laplacian), and the Schur complement ``-B A^-1 B^T`` is replaced by the
diagonal of the pressure mass matrix (spectrally equivalent for Stokes with mu = 1; Elman,
Silvester & Wathen, *Finite Elements and Fast Iterative Solvers*, ch. 4).

These two choices are fixed, not options: on a 6.4e4-DOF duct at rtol 1e-8 they took 69 GMRES
iterations, against 77 with a smoothed-aggregation V-cycle, 90 with the lumped pressure mass
and 73 with the exact one (a sparse LU solve at every application).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .amg import VectorVCycle
from .errors import ParameterError, SolverError, check_int, check_range
from .krylov import gmres_right

SOLVERS = ("auto", "direct", "amg")
AUTO_DIRECT_MAX_DOFS = 30_000


@dataclass
class SolveReport:
    solver: str
    iterations: int
    residual: float
    residual_history: list = field(default_factory=list)
    setup_s: float = 0.0
    solve_s: float = 0.0
    amg: str = ""


class CondensedSystem:
    """``K_II x = b`` for free velocity DOFs ``I`` (same set for all components) and pressure."""

    def __init__(self, A_II, B_I, Mp):
        self.A = A_II.tocsr()
        self.B = [b.tocsr() for b in B_I]
        self.BT = [b.T.tocsr() for b in self.B]
        self.Mp = Mp
        self.n = self.A.shape[0]
        self.m = Mp.shape[0]
        self.shape = (3 * self.n + self.m, 3 * self.n + self.m)

    def matvec(self, x):
        n = self.n
        U = x[: 3 * n].reshape(3, n)
        p = x[3 * n :]
        out = np.empty_like(x)
        AU = (self.A @ U.T).T
        for c in range(3):
            out[c * n : (c + 1) * n] = AU[c] - self.BT[c] @ p
        out[3 * n :] = -sum(self.B[c] @ U[c] for c in range(3))
        return out

    def assembled(self) -> sp.csc_matrix:
        A, B = self.A, self.B
        Z = None
        return sp.bmat(
            [[A, Z, Z, -B[0].T], [Z, A, Z, -B[1].T], [Z, Z, A, -B[2].T], [-B[0], -B[1], -B[2], Z]],
            format="csc",
        )


def solve_direct(system: CondensedSystem, b: np.ndarray) -> tuple[np.ndarray, SolveReport]:
    t0 = time.perf_counter()
    K = system.assembled()
    x = spla.spsolve(K, b)
    t1 = time.perf_counter()
    res = float(np.linalg.norm(b - K @ x) / max(np.linalg.norm(b), 1e-300))
    if not np.all(np.isfinite(x)):
        raise SolverError(
            "direct solve produced non-finite values (singular system?)",
            [res],
            {"solver": "direct"},
        )
    return x, SolveReport("direct", 1, res, [res], 0.0, t1 - t0)


def solve_amg(
    system: CondensedSystem,
    b: np.ndarray,
    *,
    rtol: float,
    maxiter: int,
    restart: int,
    progress=None,
) -> tuple[np.ndarray, SolveReport]:
    t0 = time.perf_counter()
    vcycle = VectorVCycle(system.A)
    mp_diag = system.Mp.diagonal()
    n = system.n
    setup = time.perf_counter() - t0

    def apply_pinv(r):
        z = np.empty_like(r)
        zp = -r[3 * n :] / mp_diag
        z[3 * n :] = zp
        ru = r[: 3 * n].reshape(3, n) + np.stack([system.BT[c] @ zp for c in range(3)])
        z[: 3 * n] = vcycle(ru).ravel()
        return z

    hist: list[float] = []
    bnorm = max(np.linalg.norm(b), 1e-300)

    def cb(it, rel):
        if progress is not None and it % 20 == 0:
            progress(it, rel)

    x, hist, converged = gmres_right(
        system.matvec, apply_pinv, b, rtol=rtol, maxiter=maxiter, restart=restart, callback=cb
    )
    t1 = time.perf_counter()
    res = float(np.linalg.norm(b - system.matvec(x)) / bnorm)
    info_d = {"solver": "amg", "rtol": rtol, "maxiter": maxiter, "restart": restart}
    if not np.all(np.isfinite(x)):
        raise SolverError("AMG-GMRES produced non-finite values (singular system?)", hist, info_d)
    if not converged or res > 1.5 * rtol:
        raise SolverError(
            f"AMG-GMRES did not reach rtol={rtol:g} in {maxiter} iterations (true relative "
            f"residual {res:.2e}); raise maxiter or check the boundary conditions",
            hist,
            info_d,
        )
    return x, SolveReport("amg", len(hist), res, hist, setup, t1 - t0 - setup, amg=repr(vcycle))


def solve(
    system: CondensedSystem,
    b: np.ndarray,
    *,
    solver: str = "auto",
    rtol: float = 1e-8,
    maxiter: int = 2000,
    restart: int = 200,
    progress=None,
):
    """Solve the condensed system with ``solver`` in ``SOLVERS``."""
    if solver not in SOLVERS:
        raise ParameterError("solver", solver, "one of " + ", ".join(map(repr, SOLVERS)))
    rtol = check_range("rtol", rtol, 0.0, 1.0, lo_open=True, hi_open=True)
    maxiter = check_int("maxiter", maxiter, 1)
    restart = check_int("restart", restart, 1)
    if solver == "auto":
        solver = "direct" if system.shape[0] <= AUTO_DIRECT_MAX_DOFS else "amg"
    if solver == "direct":
        return solve_direct(system, b)
    return solve_amg(system, b, rtol=rtol, maxiter=maxiter, restart=restart, progress=progress)
