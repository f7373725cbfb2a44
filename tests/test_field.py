"""Tests of FlowField: exact P2 evaluation, point location, wall queries, files.

Meshes are micrometre-sized (SI metres) so that tolerances are exercised at the scale of use.
A random quadratic polynomial velocity is represented exactly by P2 nodal interpolation, so
values and gradients anywhere must equal the polynomial's up to rounding.
"""

import os

import meshio
import numpy as np
import pytest
from skfem import Basis, ElementTetP1, ElementTetP2, MeshTet

from flowfem.errors import ParameterError
from flowfem.field import FlowField
from flowfem.locate import Locator, face_neighbours
from flowfem.walls import WallIndex

L = np.array([200e-6, 100e-6, 20e-6])  # box size (m)
U = 1e-3  # velocity scale (m/s)
WALLS = {"bottom": (2, 0), "top": (2, 1), "front": (1, 0), "back": (1, 1)}  # name: (axis, side)


def _boundaries(mesh, size):
    tol = 1e-9 * size.max()
    spec = {
        "inlet": lambda x: np.abs(x[0]) < tol,
        "outlet": lambda x: np.abs(x[0] - size[0]) < tol,
    }
    for name, (ax, side) in WALLS.items():
        spec[name] = lambda x, ax=ax, side=side: np.abs(x[ax] - side * size[ax]) < tol
    return mesh.with_boundaries(spec)


def box_mesh(n=(8, 5, 3), perturb=0.1, seed=0):
    """Box ``L`` with interior nodes moved by up to ``perturb`` cells per coordinate."""
    m = MeshTet.init_tensor(*(np.linspace(0, s, k + 1) for s, k in zip(L, n, strict=True)))
    p = m.p.copy()
    h = (L / np.array(n))[:, None]
    inner = np.all((p > 1e-9 * L.max()) & (p < L[:, None] - 1e-9 * L.max()), axis=0)
    rng = np.random.default_rng(seed)
    p[:, inner] += perturb * h * rng.uniform(-1, 1, size=(3, inner.sum()))
    m = MeshTet(p, m.t)
    v = m.p[:, m.t]
    vol = np.einsum(
        "ij,ij->j", np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0], axis=0), v[:, 3] - v[:, 0]
    )
    assert np.all(np.abs(vol) > 0.05 * np.prod(h))  # perturbation kept the tets valid
    return _boundaries(m, L)


def holed_mesh():
    """Box 300 x 300 x 100 um minus a square post [100, 200]^2 um through the full height."""
    s = 100e-6
    m = MeshTet.init_tensor(
        np.linspace(0, 3 * s, 7), np.linspace(0, 3 * s, 7), np.linspace(0, s, 3)
    )
    c = m.p[:, m.t].mean(axis=1)
    hole = (c[0] > s) & (c[0] < 2 * s) & (c[1] > s) & (c[1] < 2 * s)
    m = m.remove_elements(np.flatnonzero(hole))
    tol = 1e-9 * s
    return m.with_boundaries(
        {
            "inlet": lambda x: np.abs(x[0]) < tol,
            "outlet": lambda x: np.abs(x[0] - 3 * s) < tol,
            "post": lambda x: (
                (np.abs(x[0] - 1.5 * s) < 0.5 * s + tol) & (np.abs(x[1] - 1.5 * s) < 0.5 * s + tol)
            ),
            "outer": lambda x: (
                (
                    (np.abs(x[0] - 1.5 * s) > 0.5 * s + tol)
                    | (np.abs(x[1] - 1.5 * s) > 0.5 * s + tol)
                )
                & (np.abs(x[0] - 1.5 * s) < 1.5 * s - tol)
            ),
        }
    )


class Quadratic:
    """Random quadratic u(x) = U (a + B xi + xi^T Q_c xi), xi = (x - x0) / L (vectorised)."""

    def __init__(self, seed, x0=L / 2, scale=L):
        rng = np.random.default_rng(seed)
        self.a, self.b = rng.normal(size=3), rng.normal(size=(3, 3))
        q = rng.normal(size=(3, 3, 3))
        self.q = q + q.transpose(0, 2, 1)
        self.x0, self.scale = x0, scale

    def __call__(self, x):  # x (N, 3) -> (N, 3)
        xi = (x - self.x0) / self.scale
        return U * (self.a + xi @ self.b.T + np.einsum("nj,cjk,nk->nc", xi, self.q, xi))

    def grad(self, x):  # (N, 3, 3), [n, i, j] = du_i/dx_j
        xi = (x - self.x0) / self.scale
        g = self.b[None] + 2 * np.einsum("cjk,nk->ncj", self.q, xi)
        return U * g / self.scale


def make_field(mesh, func, seed=1):
    basis = Basis(mesh, ElementTetP2())
    u = func(basis.doflocs.T).T  # (3, Nn): nodal interpolation is exact for quadratics
    p = np.random.default_rng(seed).normal(size=mesh.p.shape[1])
    return FlowField.from_skfem(mesh, u, p, metadata={"case": "test", "seed": np.int64(seed)}), u, p


@pytest.fixture(scope="module")
def box():
    mesh = box_mesh()
    func = Quadratic(3)
    field, u, p = make_field(mesh, func)
    return mesh, func, field, u, p


def random_inside(mesh, n, rng):
    """Uniform random barycentric points in random elements (strictly inside the mesh)."""
    e = rng.integers(0, mesh.t.shape[1], n)
    lam = rng.dirichlet(np.ones(4), n)
    return np.einsum("nk,dkn->nd", lam, mesh.p[:, mesh.t[:, e]])


def rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def test_values_match_skfem_probes_and_quadrature(box):
    mesh, _, field, u, p = box
    rng = np.random.default_rng(10)
    pts = random_inside(mesh, 150, rng)
    probes = Basis(mesh, ElementTetP2()).probes(pts.T)
    ref = np.stack([probes @ u[c] for c in range(3)], axis=1)
    assert rel(field.velocity(pts), ref) < 1e-12
    p1 = Basis(mesh, ElementTetP1()).probes(pts.T) @ p
    assert rel(field.pressure(pts), p1) < 1e-12
    # every quadrature point of the default (order 4) rule, values and gradients
    basis = Basis(mesh, ElementTetP2())
    xq = np.asarray(basis.global_coordinates()).reshape(3, -1).T
    vals, grads, _ = field.evaluate(xq)
    for c in range(3):
        iu = basis.interpolate(u[c])
        assert rel(vals[:, c], np.asarray(iu).ravel()) < 1e-12
        assert rel(grads[:, c, :], iu.grad.reshape(3, -1).T) < 1e-10


def test_gradient_is_exact_for_quadratics(box):
    mesh, func, field, _, _ = box
    pts = random_inside(mesh, 2000, np.random.default_rng(11))
    u, g, e = field.evaluate(pts)
    assert np.all(e >= 0)
    assert rel(u, func(pts)) < 1e-12
    assert rel(g, func.grad(pts)) < 1e-10
    assert rel(field.gradient(pts), func.grad(pts)) < 1e-10


def test_gradient_matches_central_differences_of_generic_p2_field(box):
    mesh = box[0]
    rng = np.random.default_rng(12)
    nn = Basis(mesh, ElementTetP2()).N
    field = FlowField.from_skfem(mesh, U * rng.normal(size=(3, nn)), np.zeros(mesh.p.shape[1]))
    # element centroids: the stencil (1e-4 of the cell size) stays inside the element, where
    # the field is quadratic, so central differences are exact up to rounding
    # (~1e-16 |u| / step, relative ~1e-11 of the gradient scale |u| / h)
    pts = mesh.p[:, mesh.t].mean(axis=1).T
    step = 1e-4 * (L / np.array([8, 5, 3])).min()
    g = field.gradient(pts)
    for j in range(3):
        d = np.zeros(3)
        d[j] = step
        fd = (field.velocity(pts + d) - field.velocity(pts - d)) / (2 * step)
        assert rel(fd, g[:, :, j]) < 1e-7


def test_points_on_vertices_edges_faces_and_boundary(box):
    mesh, func, field, _, _ = box
    rng = np.random.default_rng(13)
    v = mesh.p.T
    edges = 0.5 * (v[mesh.edges[0]] + v[mesh.edges[1]])
    fv = v[mesh.facets.T]  # (F, 3, 3): every face, shared or on the boundary
    lam = rng.dirichlet(np.ones(3), len(fv))
    faces = np.einsum("fk,fkd->fd", lam, fv)
    pts = np.concatenate([v, edges, faces])
    u, g, e = field.evaluate(pts)
    assert np.all(e >= 0)
    # the located element contains the point (barycentric >= -1e-10)
    x = v[mesh.t.T[e]]
    jac = np.transpose(x[:, 1:] - x[:, :1], (0, 2, 1))
    l123 = np.linalg.solve(jac, (pts - x[:, 0])[..., None])[..., 0]
    assert np.all(l123 >= -1e-10) and np.all(l123.sum(axis=1) <= 1 + 1e-10)
    assert rel(u, func(pts)) < 1e-12
    assert rel(g, func.grad(pts)) < 1e-10


def test_outside_points_are_flagged_in_mixed_batch(box):
    mesh, func, field, _, _ = box
    rng = np.random.default_rng(14)
    inside = random_inside(mesh, 50, rng)
    eps = 1e-6 * L
    outside = np.array(
        [
            [-eps[0], L[1] / 2, L[2] / 2],  # just beyond the inlet plane
            [L[0] / 2, L[1] + eps[1], L[2] / 2],
            [L[0] / 2, L[1] / 2, -eps[2]],
            [2 * L[0], 0, 0],  # far away
            [-1.0, -1.0, -1.0],
        ]
    )
    near_in = np.array([[eps[0], L[1] / 2, L[2] / 2], [L[0] / 2, L[1] / 2, L[2] - eps[2]]])
    pts = np.concatenate([inside[:25], outside, inside[25:], near_in])
    out = np.zeros(len(pts), dtype=bool)
    out[25 : 25 + len(outside)] = True
    u, g, e = field.evaluate(pts)
    assert np.array_equal(e < 0, out)
    assert np.all(np.isnan(u[out])) and np.all(np.isnan(g[out]))
    assert np.all(np.isnan(field.pressure(pts)[out]))
    assert np.array_equal(field.contains(pts), ~out)
    assert rel(u[~out], func(pts[~out])) < 1e-12
    assert np.array_equal(field.locate(pts, guess=np.zeros(len(pts), dtype=int)), e)


def test_warm_started_walk_equals_global_search(box):
    mesh, _, field, _, _ = box
    rng = np.random.default_rng(15)
    pts = random_inside(mesh, 3000, rng)
    e0 = field.locate(pts)
    moved = pts + 0.02 * L.min() * rng.normal(size=pts.shape)
    before = field.locate_stats
    e_walk = field.locate(moved, guess=e0)
    after = field.locate_stats
    assert np.array_equal(e_walk, field.locate(moved))
    assert after["walk"] - before["walk"] > 0.9 * len(pts)
    # arbitrary (wrong, far away) guesses still give the exact answer via the fallback
    bad = rng.integers(0, field.n_elements, len(pts))
    assert np.array_equal(field.locate(moved, guess=bad), field.locate(moved))
    u1, g1, e1 = field.evaluate(moved, guess=e0)
    u2, g2, e2 = field.evaluate(moved)
    assert np.array_equal(e1, e2)
    assert np.array_equal(u1, u2, equal_nan=True) and np.array_equal(g1, g2, equal_nan=True)


def test_non_convex_mesh_walk_falls_back_to_bins():
    mesh = holed_mesh()
    s = 100e-6
    func = Quadratic(4, x0=np.array([1.5 * s, 1.5 * s, 0.5 * s]), scale=np.array([3 * s] * 3))
    field, _, _ = make_field(mesh, func)
    rng = np.random.default_rng(16)
    n = 200
    start = np.column_stack(
        [rng.uniform(1.2, 1.8, n) * s, np.full(n, 2.5 * s), rng.uniform(0.1, 0.9, n) * s]
    )
    target = start.copy()
    target[:, 1] = 0.5 * s  # straight across the post: a walk must leave the mesh
    guess = field.locate(start)
    before = field.locate_stats
    e = field.locate(target, guess=guess)
    after = field.locate_stats
    assert np.all(e >= 0) and np.array_equal(e, field.locate(target))
    assert after["bins"] - before["bins"] == n  # every point needed the fallback
    u, g, _ = field.evaluate(target, guess=guess)
    assert rel(u, func(target)) < 1e-12 and rel(g, func.grad(target)) < 1e-10
    in_post = target.copy()
    in_post[:, 1] = 1.5 * s
    assert np.all(field.locate(in_post, guess=guess) == -1)
    assert np.all(np.isnan(field.velocity(in_post, elements=guess)))


def test_wall_distance_and_normal_exact_on_box(box):
    _, _, field, _, _ = box
    assert set(field.wall_names) == set(WALLS)
    rng = np.random.default_rng(17)
    pts = rng.uniform(0, 1, size=(4000, 3)) * L
    dist = np.column_stack(
        [pts[:, ax] if side == 0 else L[ax] - pts[:, ax] for ax, side in WALLS.values()]
    )
    srt = np.sort(dist, axis=1)
    ok = srt[:, 1] - srt[:, 0] > 1e-9 * L.max()  # skip near-ties between walls
    d, nrm, w = field.wall_distance(pts[ok])
    np.testing.assert_allclose(d, srt[ok, 0], rtol=0, atol=1e-12 * L.max())
    nearest = np.argmin(dist[ok], axis=1)
    names = list(WALLS)
    assert [field.wall_names[i] for i in w] == [names[k] for k in nearest]
    expect = np.zeros((ok.sum(), 3))
    for k, (ax, side) in enumerate(WALLS.values()):
        expect[nearest == k, ax] = 1.0 if side == 0 else -1.0
    np.testing.assert_allclose(nrm, expect, rtol=0, atol=1e-12)
    ds, ns, _ = field.wall_distance(pts[ok], signed=True)
    assert np.array_equal(ds, d) and np.array_equal(ns, nrm)


def test_signed_wall_distance_outside_box(box):
    _, _, field, _, _ = box
    rng = np.random.default_rng(18)
    n = 100
    x = rng.uniform(0.1, 0.9, n) * L[0]
    dy, dz = rng.uniform(0.01, 0.3, n) * L[1], rng.uniform(0.01, 0.3, n) * L[2]
    below = np.column_stack([x, rng.uniform(0.2, 0.8, n) * L[1], -dz])  # under the bottom face
    corner = np.column_stack([x, -dy, -dz])  # outside the edge y = z = 0
    d, nrm, w = field.wall_distance(np.concatenate([below, corner]), signed=True)
    np.testing.assert_allclose(d[:n], -dz, rtol=1e-12)
    np.testing.assert_allclose(nrm[:n], np.tile([0, 0, 1.0], (n, 1)), atol=1e-12)
    np.testing.assert_allclose(d[n:], -np.hypot(dy, dz), rtol=1e-12)
    expect = np.column_stack([np.zeros(n), dy, dz]) / np.hypot(dy, dz)[:, None]
    np.testing.assert_allclose(nrm[n:], expect, atol=1e-12)  # toward the fluid
    du, nu, _ = field.wall_distance(corner)
    np.testing.assert_allclose(du, np.hypot(dy, dz), rtol=1e-12)
    np.testing.assert_allclose(nu, -expect, atol=1e-12)  # unsigned: gradient of distance
    assert field.wall_names[w[0]] == "bottom"


def test_wall_distance_around_post_corner():
    mesh = holed_mesh()
    s = 100e-6
    field, _, _ = make_field(mesh, Quadratic(5))
    assert set(field.wall_names) == {"post", "outer"}
    rng = np.random.default_rng(19)
    # near the post's vertical edge at (2s, 2s): closest point on the edge, radial normal
    r = rng.uniform(0.05, 0.3, 50) * s
    phi = rng.uniform(0.1, 0.4, 50) * np.pi
    pts = np.column_stack(
        [2 * s + r * np.cos(phi), 2 * s + r * np.sin(phi), rng.uniform(0.4, 0.6, 50) * s]
    )
    d, nrm, w = field.wall_distance(pts)
    np.testing.assert_allclose(d, r, rtol=1e-12)
    np.testing.assert_allclose(nrm[:, :2], np.column_stack([np.cos(phi), np.sin(phi)]), atol=1e-12)
    assert np.all(np.abs(nrm[:, 2]) < 1e-12)
    assert all(field.wall_names[i] == "post" for i in w)
    # a point inside the post is outside the mesh: negative signed distance
    ds, _, _ = field.wall_distance([[1.5 * s, 1.9 * s, 0.5 * s]], signed=True)
    np.testing.assert_allclose(ds, [-0.1 * s], rtol=1e-12)


def test_single_point_calls(box):
    mesh, func, field, _, _ = box
    x = random_inside(mesh, 1, np.random.default_rng(20))[0]
    u, g, e = field.evaluate(x)
    assert u.shape == (1, 3) and g.shape == (1, 3, 3) and e.shape == (1,)
    u2, _, e2 = field.evaluate(x + 1e-9, guess=int(e[0]))
    assert e2[0] == field.locate(x + 1e-9)[0]
    assert rel(u2, func((x + 1e-9)[None])) < 1e-12
    assert np.array_equal(field.velocity(x), u)


def test_save_load_roundtrip(box, tmp_path):
    mesh, _, field, _, _ = box
    path = tmp_path / "field.npz"
    field.save(path)
    assert os.listdir(tmp_path) == ["field.npz"]  # no temporary file left behind
    back = FlowField.load(path)
    for k, v in field.arrays().items():
        assert np.array_equal(np.asarray(back.arrays()[k]), np.asarray(v)), k
    assert back.wall_names == field.wall_names
    assert back.metadata == field.metadata
    assert back.metadata["case"] == "test" and back.metadata["seed"] == 1
    prov = back.metadata["provenance"]
    assert set(prov) >= {"version", "git_commit", "created"}
    pts = random_inside(mesh, 100, np.random.default_rng(21))
    for a, b in zip(field.evaluate(pts), back.evaluate(pts), strict=True):
        assert np.array_equal(a, b)
    assert np.array_equal(field.wall_distance(pts)[0], back.wall_distance(pts)[0])
    assert "FlowField(" in repr(back) and "bottom" in repr(back)


def test_to_vtu_roundtrip(box, tmp_path):
    mesh, _, field, u, p = box
    path = tmp_path / "field.vtu"
    field.to_vtu(path)
    assert os.listdir(tmp_path) == ["field.vtu"]
    m = meshio.read(path)
    assert [c.type for c in m.cells] == ["tetra10"]
    conn = m.cells[0].data
    assert conn.shape == (mesh.t.shape[1], 10)
    x = m.points[conn]
    for k, (a, b) in enumerate(((0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3))):
        np.testing.assert_allclose(x[:, 4 + k], 0.5 * (x[:, a] + x[:, b]), atol=1e-15 * L.max())
    d = x[:, 1:4] - x[:, :1]
    assert np.all(np.einsum("ij,ij->i", np.cross(d[:, 0], d[:, 1]), d[:, 2]) > 0)
    # P2 nodes are the scikit-fem DOFs: point data equals the DOF values
    doflocs = Basis(mesh, ElementTetP2()).doflocs.T
    np.testing.assert_allclose(m.points, doflocs, rtol=0, atol=1e-14 * L.max())
    np.testing.assert_array_equal(m.point_data["velocity"], u.T)
    np.testing.assert_allclose(m.point_data["speed"], np.linalg.norm(u, axis=0), rtol=1e-15)
    pn = m.point_data["pressure"]
    np.testing.assert_array_equal(pn[: mesh.p.shape[1]], p)
    np.testing.assert_allclose(pn[conn[:, 6]], 0.5 * (pn[conn[:, 2]] + pn[conn[:, 0]]), rtol=1e-14)
    np.testing.assert_allclose(field.pressure(x[:, 6]), pn[conn[:, 6]], rtol=1e-12, atol=1e-14)


def test_bad_input_names_the_parameter(box, tmp_path):
    mesh, _, field, u, p = box

    def name_of(call):
        with pytest.raises(ParameterError) as info:
            call()
        return info.value.name

    assert name_of(lambda: field.velocity(np.zeros((4, 2)))) == "points"
    assert name_of(lambda: field.evaluate([[0, 0, np.nan]])) == "points"
    assert name_of(lambda: field.wall_distance([[np.inf, 0, 0]])) == "points"
    assert name_of(lambda: field.locate(np.zeros((3, 3)), guess=[0, 1])) == "guess"
    assert name_of(lambda: field.locate(np.zeros((2, 3)), guess=[0, 10**9])) == "guess"
    assert name_of(lambda: field.velocity(np.zeros((1, 3)), elements=[0.5])) == "elements"
    assert name_of(lambda: field.pressure(np.zeros((1, 3)), elements=[-2])) == "elements"
    assert name_of(lambda: FlowField.from_skfem(mesh, u.T, p)) == "velocity"
    bad = u.copy()
    bad[1, 3] = np.nan
    assert name_of(lambda: FlowField.from_skfem(mesh, bad, p)) == "velocity"
    assert name_of(lambda: FlowField.from_skfem(mesh, u, p[:-1])) == "pressure"
    assert name_of(lambda: FlowField.from_skfem("mesh", u, p)) == "mesh"
    assert name_of(lambda: FlowField.from_skfem(mesh, u, p, metadata={"f": object()})) == "metadata"
    a = field.arrays()
    kw = {k: a[k] for k in ("vertices", "tets", "elem_nodes", "node_velocity", "vertex_pressure")}
    tri = mesh.facets[:, np.flatnonzero(mesh.f2t[1] >= 0)[:1]].T  # an interior face
    assert name_of(lambda: FlowField(**kw, wall_facets=tri)) == "wall_facets"
    swapped = a["elem_nodes"].copy()
    swapped[:, [4, 5]] = swapped[:, [5, 4]]
    assert name_of(lambda: FlowField(**(kw | {"elem_nodes": swapped}))) == "elem_nodes"
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    assert name_of(lambda: FlowField.load(tmp_path / "other.npz")) == "path"


def test_walk_from_either_side_of_a_shared_face_stays_put(box):
    mesh, _, field, _, _ = box
    inner = np.flatnonzero(mesh.f2t[1] >= 0)
    lam = np.random.default_rng(22).dirichlet(np.ones(3), len(inner))
    pts = np.einsum("fk,kdf->fd", lam, mesh.p[:, mesh.facets[:, inner]].transpose(1, 0, 2))
    for side in (0, 1):
        guess = mesh.f2t[side, inner]
        before = field.locate_stats["walk"]
        assert np.array_equal(field.locate(pts, guess=guess), guess)
        assert field.locate_stats["walk"] - before == len(inner)


def test_bin_grid_resolution_does_not_change_answers(box):
    mesh, _, field, _, _ = box
    v, t = mesh.p.T, mesh.t.T
    rng = np.random.default_rng(23)
    pts = np.concatenate([v, random_inside(mesh, 500, rng), rng.uniform(-0.1, 1.1, (500, 3)) * L])
    ref = field.locate(pts)
    for per_bin in (0.02, 1000.0):  # ~50 bins per element .. one bin for everything
        loc = Locator(v, t, per_bin=per_bin)
        e = loc.locate(pts)
        assert np.array_equal(e >= 0, ref >= 0)
        ins = ref >= 0
        same = e[ins] == ref[ins]
        assert same[len(v) :].all()  # random points: a unique element
        # vertices belong to several elements: any one that contains the vertex is right
        x = v[t[e[ins][~same]]]
        jac = np.transpose(x[:, 1:] - x[:, :1], (0, 2, 1))
        lam = np.linalg.solve(jac, (pts[ins][~same] - x[:, 0])[..., None])[..., 0]
        assert np.all(lam >= -1e-10) and np.all(lam.sum(axis=1) <= 1 + 1e-10)


def test_wall_search_is_exact_for_any_bin_size():
    """A rotated cube (walls not aligned with the bins), points inside and outside."""
    s = 60e-6
    mesh = MeshTet.init_tensor(*(np.linspace(0, s, 7),) * 3)
    rot, _ = np.linalg.qr(np.random.default_rng(24).normal(size=(3, 3)))
    mesh = MeshTet(rot @ mesh.p, mesh.t)
    mesh = mesh.with_boundaries({"wall": lambda x: np.ones(x.shape[1], dtype=bool)})
    nn = Basis(mesh, ElementTetP2()).N
    field = FlowField.from_skfem(mesh, np.zeros((3, nn)), np.zeros(mesh.p.shape[1]), ports=())
    rng = np.random.default_rng(25)
    loc = rng.uniform(-0.5, 1.5, size=(3000, 3)) * s  # cube-frame coordinates
    pts = loc @ rot.T
    inside = np.all((loc > 0) & (loc < s), axis=1)
    q = np.clip(loc, 0, s)
    d_face = np.minimum(loc, s - loc)
    d_in = d_face.min(axis=1)
    expect_d = np.where(inside, d_in, np.linalg.norm(loc - q, axis=1))
    # normals (cube frame): inside, the inward normal of the nearest face; outside, the face
    # normal (inward) when one coordinate is clipped, else (x - q) / d (edge or vertex)
    k = np.argmin(d_face, axis=1)
    n_in = np.zeros_like(loc)
    n_in[np.arange(len(loc)), k] = np.where(loc[np.arange(len(loc)), k] < s / 2, 1.0, -1.0)
    out_dir = (loc - q) / np.linalg.norm(loc - q, axis=1, keepdims=True).clip(1e-300)
    n_clipped = (loc != q).sum(axis=1)
    expect_n = np.where(inside[:, None], n_in, np.where(n_clipped[:, None] == 1, -out_dir, out_dir))
    ok = ~inside | (np.sort(d_face, axis=1)[:, 1] - d_in > 1e-9 * s)  # no ties between faces
    a = field.arrays()
    neigh = face_neighbours(a["tets"])
    brute = WallIndex(a["vertices"], a["tets"], neigh, a["wall_facets"], cell=10 * s)
    fine = WallIndex(a["vertices"], a["tets"], neigh, a["wall_facets"], cell=s / 40)
    assert np.prod(brute.grid[2]) == 1 and np.prod(fine.grid[2]) > 4000
    d, nrm, _ = field.wall_distance(pts)
    for d2, n2, _, _ in (idx.query(pts) for idx in (brute, fine)):
        np.testing.assert_allclose(d2, d, rtol=0, atol=1e-12 * s)
        np.testing.assert_allclose(n2[ok], nrm[ok], rtol=0, atol=1e-12)
    np.testing.assert_allclose(d, expect_d, rtol=0, atol=1e-12 * s)
    np.testing.assert_allclose((nrm @ rot)[ok], expect_n[ok], rtol=0, atol=1e-10)


def test_field_owns_its_arrays_and_needs_walls_for_wall_queries(box):
    mesh, func, field, u, p = box
    bare = MeshTet(mesh.p, mesh.t)  # no boundaries: no walls
    uu = u.copy()
    f2 = FlowField.from_skfem(bare, uu, p)
    x = random_inside(mesh, 20, np.random.default_rng(26))
    before = f2.velocity(x)
    uu[:] = 0.0  # the caller's array changes; the field keeps its copy
    assert np.array_equal(f2.velocity(x), before) and rel(before, func(x)) < 1e-12
    assert f2.wall_names == ()
    with pytest.raises(ParameterError) as info:
        f2.wall_distance(x)
    assert info.value.name == "wall_facets"
    with pytest.raises(ValueError):
        f2.arrays()["node_velocity"][0, 0] = 1.0  # read-only views


def test_stored_clearance_voxels_are_the_built_ones_bit_for_bit(box, tmp_path):
    """A field read back from its file with the stored clearance voxels has the arrays the
    first process built, so a tracker run in it takes the same culling decisions."""
    _, _, field, _, _ = box
    path = tmp_path / "field.npz"
    field.save(path)
    built = field.wall_clearance_args
    field.save_clearance(tmp_path / "field.clearance.npz")
    again = FlowField.load(path)
    assert not again.load_clearance(tmp_path / "missing.npz")
    assert again.load_clearance(tmp_path / "field.clearance.npz")
    for a, b in zip(built, again.wall_clearance_args, strict=True):
        assert a.dtype == b.dtype and np.array_equal(a, b)
