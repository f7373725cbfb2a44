"""Periodic lattice cell: periodic mesh (flowfem.lattice_mesh) and periodic Stokes
(flowfem.periodic_stokes).

Tolerances: ties and symmetry are exact up to round-off (1e-9 of the cell for coordinates,
which gmsh copies by the affine map; 1e-12 for values shared by construction or combined
linearly); mesh-dependent quantities are compared with the change between two meshes
(h and about 0.7 h), the estimate of the discretisation error of the coarser one.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import skfem

from flowfem.errors import ParameterError
from flowfem.geometry.shapes import Circle, Ellipse
from flowfem.lattice import LatticeCell, circular_post_cell
from flowfem.lattice_flux import plane_flux
from flowfem.lattice_mesh import MATCH_RTOL, build_lattice_mesh, periodic_vertex_pairs
from flowfem.periodic_stokes import solve_lattice, tie_classes

H = 10e-6
DLD = circular_post_cell(post_diameter=8e-6, gap=4e-6, row_shift=0.1, height=H)
# triangular (hexagonal) lattice: 6-fold symmetric, so K is isotropic for a circular post
LAM = 12e-6
HEX = LatticeCell(LAM * math.sqrt(3) / 2, LAM, 0.5, H, Circle(0.0, 0.0, 4e-6))
# eps = 1/2 makes the lattice mirror-symmetric in x and y: an untilted post gives K_xy = 0,
# so a K_xy here comes from the post's 30 degree tilt alone
TILTED = LatticeCell(16e-6, 16e-6, 0.5, H, Ellipse(0.0, 0.0, 5e-6, 2.5e-6, math.radians(30)))


def mesh(cell, h_post, cache):
    return build_lattice_mesh(cell, h_max=2 * h_post, h_post=h_post, cache_dir=cache)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("lattice")


@pytest.fixture(scope="module")
def dld(cache):
    """The DLD cell, coarse, solved directly (ties and symmetry at round-off)."""
    return solve_lattice(mesh(DLD, 1.6e-6, cache), solver="direct")


def test_periodic_mesh_vertices_match(cache):
    lm = mesh(DLD, 1.6e-6, cache)
    m = lm.mesh
    assert set(m.boundaries) == {"post", "floor", "ceiling", "left", "right", "front", "back"}
    pairs = periodic_vertex_pairs(DLD, m)
    size = max(DLD.row_period, DLD.lateral_period, DLD.height)
    for face, a in (("right", DLD.a1), ("back", DLD.a2)):
        img, src = pairs[face].T
        assert len(np.unique(src)) == len(src) == len(np.unique(m.facets[:, m.boundaries[face]]))
        off = m.p[:, img] - m.p[:, src]
        off[:2] -= a[:, None]
        assert np.abs(off).max() <= MATCH_RTOL * size
    # the right face's triangles are the left face's, translated (periodic meshing)
    assert len(m.boundaries["right"]) == len(m.boundaries["left"])
    assert len(m.boundaries["back"]) == len(m.boundaries["front"])


def test_corner_edges_form_one_class(dld):
    """The four vertical corner edges are images under a1, a2, a1 +- a2: one class per
    DOF height (union-find through the two face pairs)."""
    m = dld.lattice_mesh.mesh
    bu = skfem.Basis(m, skfem.ElementTetP2())
    labels, _ = tie_classes(bu, DLD, m, 1.0)
    s1, s2 = DLD.fractional(bu.doflocs[:2].T)
    corner = (np.abs(np.abs(s1) - 0.5) < 1e-9) & (np.abs(np.abs(s2) - 0.5) < 1e-9)
    assert corner.any()
    z = np.round(bu.doflocs[2, corner] / H, 9)
    for level in np.unique(z):
        assert len(np.unique(labels[corner][z == level])) == 1
    assert np.sum(corner) == 4 * len(np.unique(z))


def test_velocity_tied_and_field_periodic(dld):
    m = dld.lattice_mesh.mesh
    bu = skfem.Basis(m, skfem.ElementTetP2())
    labels, _ = tie_classes(bu, DLD, m, 1.0)
    for image, source in (("right", "left"), ("back", "front")):
        di = bu.get_dofs(m.boundaries[image]).all()
        ds = bu.get_dofs(m.boundaries[source]).all()
        # every image DOF shares its class (hence its value) with a source DOF
        assert set(labels[di]) <= set(labels[ds])
    by_class = {}
    for i, c in enumerate(labels):
        by_class.setdefault(c, []).append(i)
    for members in by_class.values():
        v = dld.velocity[:, members]
        assert np.array_equal(v, np.repeat(v[:, :1], len(members), axis=1))
    # the field at random points of the left face and at their images on the right face
    fld = dld.field()
    rng = np.random.default_rng(1)
    tris = m.p[:, m.facets[:, m.boundaries["left"]]]  # (3, 3, T)
    w = rng.dirichlet(np.ones(3), size=tris.shape[2])
    pts = np.einsum("ckt,tk->tc", tris, w)
    img = pts.copy()
    img[:, :2] += DLD.a1
    u0, u1 = fld.velocity(pts), fld.velocity(img)
    assert np.all(np.isfinite(u0)) and np.all(np.isfinite(u1))
    assert np.abs(u0 - u1).max() <= 1e-12 * np.abs(dld.velocity).max()
    assert fld.metadata["ports"] == {}
    assert set(fld.wall_names) == {"post", "floor", "ceiling"}
    assert fld.metadata["lattice"]["row_shift"] == DLD.row_shift


def test_section_flux_integrator(dld):
    """The exact cut-plane integral, taken next to the left face, reproduces the face flux
    (they differ by int div u over a slab 1e-9 of the cell thick); away from it the
    Taylor-Hood imbalance is finite but small (below 2 % on this coarse mesh)."""
    m = dld.lattice_mesh.mesh
    q_left = -dld.diagnostics["fluxes"]["left"]
    x = -DLD.row_period * (0.5 - 1e-9)
    assert plane_flux(dld.field(), m.p.T, m.t.T, x) == pytest.approx(q_left, rel=1e-6)
    assert 0 < dld.diagnostics["section_flux_imbalance_rms"] < 2e-2


def test_conservative_flux_balances_to_the_solver_residual(dld, cache):
    """Issue 16's flux balance: the conservative fluxes through the faces and through every
    gap section agree to round-off for a direct solve, and to below the solver's rtol for
    AMG-GMRES (they differ by sums of the continuity equations' residuals, which GMRES
    bounds by rtol times the right-hand side), while the plane integrals over the same
    sections differ at the Taylor-Hood discretisation level. The conservative face flux
    itself agrees with the face's plane integral to that level too."""
    d = dld.diagnostics
    assert len(d["conservative_fluxes"]) == 11 + 2
    assert d["conservative_flux_imbalance"] < 1e-12
    assert d["section_flux_imbalance_rms"] > 1e3 * 1e-8  # the planes do not balance
    assert 0 < abs(d["conservative_face_difference"]) < 2e-2
    rtol = 1e-8
    amg = solve_lattice(mesh(DLD, 1.6e-6, cache), solver="amg", rtol=rtol, gap_section=False)
    assert amg.diagnostics["conservative_flux_imbalance"] < rtol
    q = np.asarray(d["conservative_fluxes"])
    assert np.allclose(amg.diagnostics["conservative_fluxes"], q, rtol=10 * rtol, atol=0)


def test_onsager_symmetry_and_conservation(dld):
    """K is symmetric (Stokes is self-adjoint) to round-off for a direct solve; the tied faces
    carry opposite fluxes and the boundary fluxes sum to zero (u = 0 on walls)."""
    assert dld.symmetry_error < 1e-10
    d = dld.diagnostics
    assert abs(d["left_right_mismatch"]) < 1e-12
    assert abs(d["front_back_mismatch"]) < 1e-12
    assert abs(d["flux_sum"]) < 1e-12
    # a sheared (eps = 0.1) lattice is anisotropic even with a circular post
    assert dld.pure_gradient_angle > 0


@pytest.mark.parametrize("angle_deg", [0.0, 20.0])
def test_mean_flow_along_requested_direction(cache, angle_deg):
    d = (math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg)))
    s = solve_lattice(mesh(TILTED, 1.6e-6, cache), mean_velocity=50e-6, direction=d, solver="amg")
    assert abs(s.direction_error) < 1e-6
    u = s.mean_velocity
    assert abs(math.atan2(u[1], u[0]) - math.radians(angle_deg)) < 1e-6
    assert np.linalg.norm(u) == pytest.approx(50e-6, rel=1e-6)


def _two_meshes(cell, cache):
    return [solve_lattice(mesh(cell, hp, cache), solver="amg") for hp in (1.6e-6, 1.1e-6)]


def test_hexagonal_lattice_isotropic(cache):
    """Isotropy is exact for the continuous problem; the discrete anisotropy must be below the
    discretisation error, estimated by the change of K between the two meshes."""
    coarse, fine = _two_meshes(HEX, cache)
    K = fine.permeability
    change = np.abs(fine.permeability - coarse.permeability).max() / K[0, 0]
    anisotropy = max(abs(K[0, 0] - K[1, 1]), abs(K[0, 1]) + abs(K[1, 0])) / K[0, 0]
    assert anisotropy < change


def test_tilted_ellipse_anisotropic(cache):
    coarse, fine = _two_meshes(TILTED, cache)
    K = fine.permeability
    change = np.abs(fine.permeability - coarse.permeability).max() / K[0, 0]
    assert abs(K[0, 1]) / K[0, 0] > 10 * change
    assert abs(fine.pure_gradient_angle) > 10 * change
    f = fine.forcing
    # the imposed mean flow is along x, but the forcing it needs is not
    assert abs(f[1] / f[0]) > 10 * change
    assert abs(fine.direction_error) < 1e-6


def test_permeability_bounded_by_plane_poiseuille(cache):
    """Minimum dissipation: for a given forcing, Stokes flow maximises
    ``2 f . int u - mu int |grad u|^2`` (maximum ``f . int u``) over divergence-free fields
    vanishing on the walls, and a larger post shrinks that set. So K_xx decreases with the
    post and is below the post-free value H^2 / 12 (plane Poiseuille, which P2 represents
    exactly in z). The gaps between the values are far beyond the mesh error (~1 %)."""
    k = []
    for r in (1e-6, 2e-6, 5e-6):
        cell = LatticeCell(20e-6, 20e-6, 0.5, H, Circle(0.0, 0.0, r))
        lm = build_lattice_mesh(cell, h_max=2.5e-6, h_post=min(r / 1.5, 1.6e-6), cache_dir=cache)
        k.append(solve_lattice(lm, solver="amg").permeability[0, 0])
    assert H**2 / 12 > 1.05 * k[0] and k[0] > 1.05 * k[1] and k[1] > 1.05 * k[2]


def test_bad_inputs(dld):
    lm = dld.lattice_mesh
    with pytest.raises(ParameterError, match="mean_velocity"):
        solve_lattice(lm, mean_velocity=0.0)
    with pytest.raises(ParameterError, match="mean_velocity"):
        solve_lattice(lm, mean_velocity=-1e-6)
    with pytest.raises(ParameterError, match="direction"):
        solve_lattice(lm, direction=(0.0, 0.0))
    with pytest.raises(ParameterError, match="solver"):
        solve_lattice(lm, solver="cg")
    with pytest.raises(ParameterError, match="h_post"):
        build_lattice_mesh(DLD, h_max=1e-6, h_post=2e-6)
