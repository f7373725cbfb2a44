"""Algebraic multigrid for the velocity block: one scalar hierarchy, three components.

The vector Laplacian is ``diag(A, A, A)``; a single pyamg hierarchy of the scalar ``A`` serves
all three components. :class:`VectorVCycle` runs one V-cycle on the three right-hand sides at
once, stored as ``(n, 3)`` rows: grid transfers and residuals are sparse-times-block products,
and the Gauss-Seidel sweeps (one forward before, one backward after the coarse correction, so
the cycle is a symmetric operator) are a numba kernel that reads each matrix row once for all
three components. The V-cycle is memory-bound, so this is about 2.5x faster than three pyamg
cycles; it also skips pyamg's per-call residual norms.
"""

from __future__ import annotations

import time

import numba
import numpy as np

AMG_METHODS = ("rs", "sa")


@numba.njit(cache=True)
def _gauss_seidel_block(indptr, indices, data, X, B, forward):
    """One Gauss-Seidel sweep on ``A X = B`` for the 3 columns of ``X`` (n, 3), in place."""
    n = X.shape[0]
    for step in range(n):
        i = step if forward else n - 1 - step
        diag = 0.0
        s0 = B[i, 0]
        s1 = B[i, 1]
        s2 = B[i, 2]
        for jj in range(indptr[i], indptr[i + 1]):
            j = indices[jj]
            a = data[jj]
            if j == i:
                diag += a
            else:
                s0 -= a * X[j, 0]
                s1 -= a * X[j, 1]
                s2 -= a * X[j, 2]
        X[i, 0] = s0 / diag
        X[i, 1] = s1 / diag
        X[i, 2] = s2 / diag


class VectorVCycle:
    """``Z = VectorVCycle(A)(R)`` approximates ``A^-1 R`` for ``R`` of shape ``(3, n)``.

    Parameters
    ----------
    A : scipy.sparse matrix
        Scalar SPD matrix (the P2 stiffness restricted to free DOFs).
    method : {"rs", "sa"}
        Ruge-Stuben (classical, strength theta 0.5; what :func:`flowfem.stokes_solvers.solve_amg`
        uses) or smoothed aggregation. Classical AMG coarsens P2 Laplacians less aggressively
        than SA's default and needs fewer Krylov iterations: 69 against 77 GMRES iterations
        for the Stokes solve of a 6.4e4-DOF duct at rtol 1e-8.
    max_coarse : int
        Size of the coarsest level (solved with a pseudo-inverse).
    """

    def __init__(self, A, *, method: str = "rs", max_coarse: int = 500):
        import pyamg

        t0 = time.perf_counter()
        smoother = dict(
            presmoother=("gauss_seidel", {"sweep": "forward"}),
            postsmoother=("gauss_seidel", {"sweep": "backward"}),
        )
        if method == "rs":
            self.ml = pyamg.ruge_stuben_solver(
                A.tocsr(), max_coarse=max_coarse, strength=("classical", {"theta": 0.5}), **smoother
            )
        elif method == "sa":
            self.ml = pyamg.smoothed_aggregation_solver(
                A.tocsr(), symmetry="symmetric", max_coarse=max_coarse, **smoother
            )
        else:
            from .errors import ParameterError

            raise ParameterError("method", method, "one of " + ", ".join(map(repr, AMG_METHODS)))
        self.method = method
        self.setup_s = time.perf_counter() - t0
        self.levels = self.ml.levels
        for lev in self.levels:
            lev.A = lev.A.tocsr()
            lev.A.sum_duplicates()
            if hasattr(lev, "P"):
                lev.P, lev.R = lev.P.tocsr(), lev.R.tocsr()

    def __repr__(self):
        sizes = " > ".join(str(lv.A.shape[0]) for lv in self.levels)
        return (
            f"VectorVCycle({self.method}, levels {sizes}, operator complexity "
            f"{self.ml.operator_complexity():.2f}, setup {self.setup_s:.2f} s)"
        )

    def _cycle(self, lvl: int, X: np.ndarray, B: np.ndarray) -> None:
        """One V-cycle from level ``lvl`` on ``(n_lvl, 3)`` blocks, updating ``X`` in place."""
        lev = self.levels[lvl]
        A = lev.A
        _gauss_seidel_block(A.indptr, A.indices, A.data, X, B, True)
        res = B - A @ X
        bc = lev.R @ res
        if lvl == len(self.levels) - 2:
            xc = np.ascontiguousarray(self.ml.coarse_solver(self.levels[-1].A, bc))
        else:
            xc = np.zeros_like(bc)
            self._cycle(lvl + 1, xc, bc)
        X += lev.P @ xc
        _gauss_seidel_block(A.indptr, A.indices, A.data, X, B, False)

    def __call__(self, R: np.ndarray) -> np.ndarray:
        """Apply one V-cycle to ``R`` of shape ``(3, n)``; return ``(3, n)``."""
        Bt = np.ascontiguousarray(np.asarray(R, dtype=float).T)
        if len(self.levels) == 1:
            return np.ascontiguousarray(self.ml.coarse_solver(self.levels[0].A, Bt).T)
        X = np.zeros_like(Bt)
        self._cycle(0, X, Bt)
        return X.T
