"""Right-preconditioned restarted GMRES with classical Gram-Schmidt, in numpy.

Right preconditioning keeps the monitored residual equal to the true residual ``b - K x``;
the Arnoldi basis is a dense ``(restart + 1, n)`` array so each orthogonalisation is two BLAS
matrix-vector products instead of a Python loop over basis vectors. A second pass runs when
the first one cancels more than 30 % of the vector (Kahan's "twice is enough" test; CGS2 is as
stable as modified Gram-Schmidt, Giraud et al. 2005).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla


def gmres_right(matvec, psolve, b, *, rtol, maxiter, restart, callback=None):
    """Solve ``K x = b`` with ``K = matvec`` and right preconditioner ``psolve ~ K^-1``.

    Returns ``(x, history, converged)`` where ``history`` holds ``||b - K x_k|| / ||b||``
    after every iteration (from the Arnoldi relation, checked against the true residual at
    each restart).
    """
    n = b.shape[0]
    bnorm = float(np.linalg.norm(b))
    x = np.zeros(n)
    history: list[float] = []
    if bnorm == 0.0:
        return x, [0.0], True
    m = max(1, min(restart, maxiter))
    V = np.empty((m + 1, n))
    Z = np.empty((m, n))
    r = b.copy()
    total = 0
    while total < maxiter:
        beta = float(np.linalg.norm(r))
        if beta / bnorm <= rtol:
            return x, history, True
        V[0] = r / beta
        Hm = np.zeros((m + 1, m))
        g = np.zeros(m + 1)
        g[0] = beta
        k_used = 0
        for k in range(m):
            Z[k] = psolve(V[k])
            w = matvec(Z[k])
            w0 = float(np.linalg.norm(w))
            h = V[: k + 1] @ w
            w -= V[: k + 1].T @ h
            hn = float(np.linalg.norm(w))
            if hn < 0.7 * w0:  # "twice is enough": re-orthogonalise only on cancellation
                h2 = V[: k + 1] @ w
                w -= V[: k + 1].T @ h2
                h += h2
                hn = float(np.linalg.norm(w))
            Hm[: k + 1, k] = h
            Hm[k + 1, k] = hn
            if hn > 0:
                V[k + 1] = w / hn
            k_used = k + 1
            total += 1
            # least-squares residual of the small Hessenberg problem
            y, res, *_ = sla.lstsq(Hm[: k + 2, : k + 1], g[: k + 2], lapack_driver="gelsy")
            rr = float(np.linalg.norm(Hm[: k + 2, : k + 1] @ y - g[: k + 2]))
            history.append(rr / bnorm)
            if callback is not None:
                callback(total, rr / bnorm)
            if rr / bnorm <= rtol or hn == 0.0 or total >= maxiter:
                break
        x += Z[:k_used].T @ y
        r = b - matvec(x)
        if float(np.linalg.norm(r)) / bnorm <= rtol:
            history[-1] = float(np.linalg.norm(r)) / bnorm
            return x, history, True
    return x, history, False
