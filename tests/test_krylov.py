"""flowfem.krylov.gmres_right: its Arnoldi residual estimates are the true residuals, it
restarts, and it stops on breakdown and at maxiter."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from flowfem.krylov import gmres_right


def _convection_diffusion(n=30, peclet=20.0):
    """A non-symmetric 2D five-point operator (upwind convection), ``n^2`` unknowns."""
    h = 1.0 / (n + 1)
    main = np.full(n, 2.0 + peclet * h)
    lower = np.full(n - 1, -1.0 - peclet * h)
    T = sp.diags([lower, main, np.full(n - 1, -1.0)], [-1, 0, 1])
    eye = sp.identity(n)
    return (sp.kron(eye, T) + sp.kron(T, eye)).tocsc()


@pytest.fixture(scope="module")
def problem():
    K = _convection_diffusion()
    b = np.random.default_rng(3).normal(size=K.shape[0])
    ilu = spla.spilu(K, drop_tol=1e-2, fill_factor=2)  # a fixed linear preconditioner
    return K, b, ilu.solve


def test_solution_matches_a_direct_solve(problem):
    K, b, psolve = problem
    x, hist, ok = gmres_right(lambda v: K @ v, psolve, b, rtol=1e-10, maxiter=200, restart=100)
    exact = spla.spsolve(K, b)
    assert ok and hist[-1] <= 1e-10
    assert np.linalg.norm(b - K @ x) / np.linalg.norm(b) <= 1e-10
    # forward error within the residual times the condition number's bound
    cond = np.linalg.cond(K.toarray())
    assert np.linalg.norm(x - exact) / np.linalg.norm(exact) <= 1e-10 * cond


def test_every_residual_estimate_is_the_true_residual(problem):
    """The Arnoldi estimate after k iterations equals ``||b - K x_k||`` of a run stopped at
    k: it holds only if the basis stays orthogonal and the Hessenberg matrix is the
    projection's."""
    K, b, psolve = problem
    mv = lambda v: K @ v  # noqa: E731
    _, hist, _ = gmres_right(mv, psolve, b, rtol=1e-12, maxiter=60, restart=60)
    bn = np.linalg.norm(b)
    for k in (1, 2, 5, 12, 25, len(hist) - 1):
        xk, hk, _ = gmres_right(mv, psolve, b, rtol=1e-14, maxiter=k, restart=60)
        true = np.linalg.norm(b - K @ xk) / bn
        assert len(hk) == k
        assert abs(hist[k - 1] - true) <= 1e-9 * true + 1e-15, (k, hist[k - 1], true)
    assert all(a >= c * (1 - 1e-12) for a, c in zip(hist, hist[1:], strict=False))


def test_restarts_converge(problem):
    K, b, psolve = problem
    x, hist, ok = gmres_right(lambda v: K @ v, psolve, b, rtol=1e-9, maxiter=300, restart=4)
    assert ok and np.linalg.norm(b - K @ x) / np.linalg.norm(b) <= 1e-9
    assert len(hist) > 4  # it did restart


def test_breakdown_on_an_exact_krylov_space_and_zero_rhs():
    K = sp.diags([2.0, 2.0, 3.0, 3.0]).tocsr()  # two eigenvalues: exact after 2 iterations
    b = np.array([1.0, -1.0, 2.0, 0.5])
    mv, ident = (lambda v: K @ v), (lambda v: v)
    x, hist, ok = gmres_right(mv, ident, b, rtol=1e-14, maxiter=50, restart=50)
    assert ok and len(hist) == 2 and np.allclose(K @ x, b, rtol=0, atol=1e-14)
    x0, h0, ok0 = gmres_right(mv, ident, np.zeros(4), rtol=1e-8, maxiter=5, restart=5)
    assert ok0 and not x0.any() and h0 == [0.0]


def test_maxiter_reached_reports_not_converged(problem):
    K, b, psolve = problem
    x, hist, ok = gmres_right(lambda v: K @ v, lambda v: v, b, rtol=1e-12, maxiter=3, restart=50)
    assert not ok and len(hist) == 3
    assert np.linalg.norm(b - K @ x) / np.linalg.norm(b) == pytest.approx(hist[-1], rel=1e-9)
