"""Weak forms and assembly of Taylor-Hood P2-P1 Stokes in scalar blocks.

The viscous term is the vector Laplacian ``mu grad u : grad v`` (its natural boundary
condition is the "do-nothing" outlet, exact for fully developed flow). The vector Laplacian
is block diagonal, ``diag(A, A, A)`` with one scalar P2 stiffness matrix ``A``, so we assemble
``A`` once and three scalar divergence blocks ``B_c = (q, d phi / d x_c)``, 3x cheaper than a
vector assembly, and the AMG hierarchy is built for ``A`` alone (the 3x3 block structure).

Quadrature order 2 integrates these forms exactly on affine tetrahedra (the integrands are
products of degree <= 2) with 4 points per tetrahedron instead of scikit-fem's default 11 for
P2: the assembly is about 1.5x faster (1.4 s against 0.95 s on a 200 x 80 x 20 um duct meshed
at h_max = 4 um).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import skfem
from skfem.element import DiscreteField, ElementComposite, ElementVector
from skfem.helpers import dot, grad

INTORDER = 2


@skfem.BilinearForm
def laplace(u, v, w):
    """Scalar stiffness ``grad u . grad v`` (per velocity component)."""
    return dot(grad(u), grad(v))


def _divergence_component(c: int):
    @skfem.BilinearForm
    def div_c(u, q, w):
        """``q * d u / d x_c`` with P2 trial ``u`` and P1 test ``q``."""
        return q * grad(u)[c]

    return div_c


@skfem.BilinearForm
def mass(p, q, w):
    """P1 pressure mass ``p q``."""
    return p * q


@dataclass
class StokesBlocks:
    """Scalar blocks of the Stokes system on a mesh in solver units (mu = 1)."""

    A: sp.csr_matrix  # (Nn, Nn) scalar P2 stiffness
    B: list  # three (Np, Nn) divergence blocks
    Mp: sp.csr_matrix  # (Np, Np) P1 mass
    basis_u: skfem.CellBasis
    basis_p: skfem.CellBasis

    @property
    def n_velocity(self) -> int:
        return self.A.shape[0]

    @property
    def n_pressure(self) -> int:
        return self.Mp.shape[0]

    @property
    def n_dofs(self) -> int:
        return 3 * self.n_velocity + self.n_pressure


def assemble(mesh: skfem.MeshTet) -> StokesBlocks:
    """Assemble the scalar blocks on ``mesh`` (coordinates already scaled to solver units)."""
    bu = skfem.Basis(mesh, skfem.ElementTetP2(), intorder=INTORDER)
    bp = bu.with_element(skfem.ElementTetP1())
    A = laplace.assemble(bu).tocsr()
    B = [_divergence_component(c).assemble(bu, bp).tocsr() for c in range(3)]
    Mp = mass.assemble(bp).tocsr()
    return StokesBlocks(A, B, Mp, bu, bp)


def facet_basis(basis: skfem.CellBasis, facets) -> skfem.FacetBasis:
    """A facet basis of ``basis``'s element and quadrature order on ``facets``, sharing its
    DOF numbering (``Dofs``) instead of building it again."""
    return skfem.FacetBasis(
        basis.mesh, basis.elem, facets=facets, intorder=INTORDER, dofs=basis.dofs
    )


def interpolate(basis: skfem.AbstractBasis, w: np.ndarray) -> DiscreteField:
    """``basis.interpolate(w)`` for a basis of a scalar element: ``sum_i w[dofs_i] phi_i`` at the
    quadrature points, the same products summed in the same order, so the same numbers.

    scikit-fem's own first splits ``w`` into components, which for a scalar element is a
    ``numpy.unique`` over every element's DOFs whose result it then leaves unused: 25 s of the
    sieve's 2x finer field (ten calls on 922850 tets)."""
    if isinstance(basis.elem, (ElementVector, ElementComposite)):
        raise ValueError("interpolate: a scalar element's basis, not " + type(basis.elem).__name__)
    if w.shape[0] != basis.N:
        raise ValueError(f"interpolate: {w.shape[0]} values for a basis of {basis.N} DOFs")
    ref = basis.basis[0][0].astuple

    def combination(n):
        out = 0.0 * np.einsum("...,...j->...j", w[basis.element_dofs[0]], basis.basis[0][0].get(n))
        for i in range(basis.Nbfun):
            out += np.einsum("...,...j->...j", w[basis.element_dofs[i]], basis.basis[i][0].get(n))
        return out

    return DiscreteField(*[None if r is None else combination(n) for n, r in enumerate(ref)])


def facet_integral(basis_facet: skfem.FacetBasis, values: np.ndarray, vector: bool) -> float:
    """``int u . n ds`` (vector, ``values`` (3, Nn)) or ``int u ds`` (scalar) over the facets."""
    if vector:

        @skfem.Functional
        def flux(w):
            return w["ux"] * w.n[0] + w["uy"] * w.n[1] + w["uz"] * w.n[2]

        return float(
            flux.assemble(
                basis_facet,
                ux=interpolate(basis_facet, values[0]),
                uy=interpolate(basis_facet, values[1]),
                uz=interpolate(basis_facet, values[2]),
            )
        )

    @skfem.Functional
    def total(w):
        return w["u"]

    return float(total.assemble(basis_facet, u=interpolate(basis_facet, values)))


def divergence_norm(basis_u: skfem.CellBasis, U: np.ndarray) -> tuple[float, float]:
    """``(||div u||_L2, ||grad u||_L2)`` of the P2 field with components ``U`` (3, Nn)."""
    g = [interpolate(basis_u, U[c]).grad for c in range(3)]

    @skfem.Functional
    def div2(w):
        return (g[0][0] + g[1][1] + g[2][2]) ** 2

    @skfem.Functional
    def grad2(w):
        return sum(g[c][j] ** 2 for c in range(3) for j in range(3))

    return float(np.sqrt(div2.assemble(basis_u))), float(np.sqrt(grad2.assemble(basis_u)))
