"""flowfem.topology builds scikit-fem's mesh entities by integer keys, and
stokes_forms.interpolate evaluates a scalar field without scikit-fem's split: both must give
scikit-fem's own numbers exactly (they replace its code on the solver's path, where the fields
and every cached result depend on the entity numbering)."""

import numpy as np
import pytest
import skfem

from flowfem import topology
from flowfem.stokes_forms import interpolate


def _meshes():
    """A refined unit cube with its tets shuffled, and a mesh whose vertices include unused
    ones and are numbered out of spatial order."""
    rng = np.random.default_rng(4)
    m = skfem.MeshTet().refined(2)
    shuffled = skfem.MeshTet(m.p, m.t[:, rng.permutation(m.t.shape[1])])
    n = m.p.shape[1]
    perm = rng.permutation(n + 3)  # three extra vertices that no tet uses
    p = np.zeros((3, n + 3))
    p[:, perm[:n]] = m.p
    p[:, perm[n:]] = rng.random((3, 3)) + 5.0
    return [shuffled, skfem.MeshTet(p, perm[:n][m.t])]


@pytest.mark.parametrize("mesh", _meshes(), ids=["shuffled", "unused-vertices"])
def test_entities_equal_scikit_fems_value_and_dtype(mesh):
    ref = skfem.MeshTet(mesh.p, mesh.t)  # scikit-fem builds its own on first use
    mine = topology.attach(skfem.MeshTet(mesh.p, mesh.t))
    for name in topology.TOPOLOGY:
        public = name.lstrip("_")
        a, b = getattr(ref, public), getattr(mine, name)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        assert np.array_equal(a, b), name
        # the attached array is the one scikit-fem reads
        assert getattr(mine, public) is b, name


def test_share_gives_the_same_arrays_to_a_copy_and_refuses_other_tets():
    mesh = _meshes()[0]
    topology.attach(mesh)
    copy = topology.share(mesh, skfem.MeshTet(mesh.p * 1e-6, mesh.t).with_boundaries({}))
    assert all(getattr(copy, n) is getattr(mesh, n) for n in topology.TOPOLOGY)
    other = skfem.MeshTet().refined(1)
    with pytest.raises(ValueError, match="different tets"):
        topology.share(mesh, other)


def test_attach_leaves_other_meshes_to_scikit_fem():
    tri = skfem.MeshTri().refined(2)
    assert topology.attach(tri) is tri and not hasattr(tri, "_edges")


def test_the_solvers_mesh_carries_the_device_meshs_topology():
    """The facet, edge and facet-edge maps survive ``with_boundaries`` in the mesh loader."""
    from flowfem.mesh import _to_skfem

    m = skfem.MeshTet().refined(1)
    tris = {"all": m.facets[:, m.boundary_facets()]}
    loaded = _to_skfem(m.p, m.t, tris)
    assert all(hasattr(loaded, n) for n in topology.TOPOLOGY)
    assert np.array_equal(loaded.facets, m.facets)


@pytest.mark.parametrize("kind", ["cell", "facet"])
def test_interpolate_equals_scikit_fems_exactly(kind):
    m = _meshes()[1]
    e = skfem.ElementTetP2()
    if kind == "cell":
        basis = skfem.Basis(m, e, intorder=2)
    else:
        basis = skfem.FacetBasis(m, e, facets=m.boundary_facets(), intorder=2)
    w = np.random.default_rng(2).normal(size=basis.N)
    for a, b in zip(basis.interpolate(w).astuple, interpolate(basis, w).astuple, strict=True):
        assert (a is None and b is None) or np.array_equal(a, b)


def test_interpolate_refuses_a_vector_basis_and_a_wrong_length():
    m = skfem.MeshTet().refined(1)
    vec = skfem.Basis(m, skfem.ElementVector(skfem.ElementTetP2()))
    with pytest.raises(ValueError, match="scalar element"):
        interpolate(vec, np.zeros(vec.N))
    scalar = skfem.Basis(m, skfem.ElementTetP2())
    with pytest.raises(ValueError, match="DOFs"):
        interpolate(scalar, np.zeros(scalar.N + 1))
