import meshio
import numpy as np
import pytest
from helpers import small_sieve

from flowfem.errors import GeometryError, ParameterError
from flowfem.geometry import (
    UM,
    Circle,
    Layout,
    Obstacle,
    Port,
    Rectangle,
    post_array,
    straight_channel,
)
from flowfem.mesh import MeshSizes, build_mesh


def test_channel_boundaries_and_quality(tmp_path):
    dm = build_mesh(straight_channel(60 * UM, 30 * UM, 10 * UM), cache_dir=tmp_path)
    m = dm.mesh
    assert set(m.boundaries) == {"inlet", "outlet", "wall", "floor", "ceiling"}
    mid = {k: m.p[:, m.facets[:, v]].mean(axis=(1, 2)) for k, v in m.boundaries.items()}
    X = {k: m.p[:, m.facets[:, v]] for k, v in m.boundaries.items()}
    assert np.allclose(X["inlet"][0], 0.0) and np.allclose(X["outlet"][0], 60 * UM)
    assert np.allclose(X["floor"][2], 0.0) and np.allclose(X["ceiling"][2], 10 * UM)
    w = X["wall"][1]
    assert np.all(np.isclose(w, 0.0) | np.isclose(w, 30 * UM))
    assert mid["inlet"][1] == pytest.approx(15 * UM, rel=1e-2)
    # mesh volume equals the box volume (the tets tile the domain)
    P = m.p[:, m.t]
    vol = (
        np.abs(
            np.einsum(
                "ij,ij->j",
                np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0], axis=0),
                P[:, 3] - P[:, 0],
            )
        ).sum()
        / 6
    )
    assert vol == pytest.approx(60 * 30 * 10 * UM**3, rel=1e-12)
    q = dm.quality
    assert q.n_elements == m.t.shape[1] and q.min_dihedral_deg > 5.0
    # gmsh edges average about 1.3x the target size in 3D
    assert 0.7 * dm.sizes.h_max <= q.h_mean <= 1.5 * dm.sizes.h_max


def test_cache_hit_and_msh_file(tmp_path):
    lay = post_array(n_rows=2, n_posts=2, height=8 * UM)
    a = build_mesh(lay, cache_dir=tmp_path)
    b = build_mesh(lay, cache_dir=tmp_path)
    assert not a.from_cache and b.from_cache and a.key == b.key
    np.testing.assert_array_equal(a.mesh.t, b.mesh.t)
    np.testing.assert_array_equal(a.mesh.p, b.mesh.p)
    for k in a.mesh.boundaries:
        np.testing.assert_array_equal(a.mesh.boundaries[k], b.mesh.boundaries[k])
    c = build_mesh(lay, cache_dir=tmp_path, force=True)
    assert not c.from_cache
    # the .msh opens in meshio (and gmsh) with the physical groups
    m = meshio.read(a.msh_path)
    assert "tetra" in m.cells_dict and len(m.cells_dict["tetra"]) == a.quality.n_elements
    names = set(m.field_data)
    assert {"inlet", "outlet", "post", "floor", "ceiling", "fluid"} <= names
    # a different size gives a different key
    d = build_mesh(lay, MeshSizes(h_max=3 * UM), cache_dir=tmp_path)
    assert d.key != a.key


def test_post_array_groups_and_gap_resolution(tmp_path):
    lay = post_array(n_rows=2, n_posts=3, height=8 * UM)
    dm = build_mesh(lay, cache_dir=tmp_path)
    assert "post" in dm.mesh.boundaries
    m = dm.mesh
    # post facets lie on the post circles
    X = m.p[:, m.facets[:, m.boundaries["post"]]].mean(axis=1)  # facet centroids (3, F)
    cs = np.array([(o.shape.cx, o.shape.cy) for o in lay.obstacles if isinstance(o.shape, Circle)])
    d = np.min(np.hypot(X[0][:, None] - cs[:, 0], X[1][:, None] - cs[:, 1]), axis=1)
    near = d < 6 * UM  # facets of the free-standing posts (others belong to wall bumps)
    assert near.sum() > 100
    assert np.all(np.abs(d[near] - 4 * UM) < 0.05 * 4 * UM)
    # the edges on the posts follow h_obstacle (<= gap/4): the size field is h_obstacle on
    # the post surfaces, and gmsh's surface mesher keeps every edge's length relative to the
    # local size within [1/sqrt(2), sqrt(2)] (it splits longer edges and collapses shorter
    # ones); 1 % more below for chords of the curved surface. Without the refinement these
    # edges would be h_max = 2.9 h_obstacle.
    h = dm.sizes.h_obstacle
    assert h <= lay.params["gap"] / 4
    tri = m.p[:, m.facets[:, m.boundaries["post"]][:, near]]  # (3, 3 corners, F)
    edges = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=0).ravel()
    assert edges.max() <= np.sqrt(2) * h, edges.max() / h
    assert edges.min() >= 0.99 * h / np.sqrt(2), edges.min() / h


def test_gap_below_minimum_mesh_size():
    lay = post_array(n_rows=2, n_posts=2, gap=2 * UM)
    with pytest.raises(GeometryError, match="h_min"):
        build_mesh(lay, MeshSizes(h_min=2.5 * UM, h_max=3 * UM), use_cache=False)


def test_missing_port():
    lay = Layout(
        Rectangle(0, 0, 50 * UM, 20 * UM),
        10 * UM,
        inlets=(Port("inlet", (0, 0), (0, 20 * UM)),),
        outlets=(Port("outlet", (40 * UM, 0), (40 * UM, 20 * UM)),),
    )  # not on boundary
    with pytest.raises(GeometryError, match="outlet"):
        build_mesh(lay, use_cache=False)


def test_obstacles_closing_the_channel():
    lay = Layout(
        Rectangle(0, 0, 50 * UM, 20 * UM),
        10 * UM,
        inlets=(Port("inlet", (0, 0), (0, 20 * UM)),),
        outlets=(Port("outlet", (50 * UM, 0), (50 * UM, 20 * UM)),),
        obstacles=(Obstacle(Rectangle(20 * UM, -1 * UM, 25 * UM, 21 * UM), "dam"),),
    )
    with pytest.raises(GeometryError, match="fluid path"):
        build_mesh(lay, use_cache=False)


@pytest.mark.parametrize(
    "kw, name",
    [
        ({"h_max": -1.0}, "h_max"),
        ({"h_min": 0.0}, "h_min"),
        ({"grading": 5.0}, "grading"),
        ({"h_min": 3 * UM, "h_max": 2 * UM}, "h_min"),
    ],
)
def test_bad_mesh_sizes(kw, name):
    with pytest.raises(ParameterError, match=name):
        MeshSizes(**kw).resolve(straight_channel(50 * UM, 20 * UM, 10 * UM))


def test_build_mesh_rejects_non_layout():
    with pytest.raises(ParameterError, match="layout"):
        build_mesh(Circle(0, 0, 1.0))


def _mean_edge_in_box(mesh, x, y):
    P = mesh.p[:, mesh.t]
    c = P.mean(axis=1)
    sel = (c[0] > x[0]) & (c[0] < x[1]) & (c[1] > y[0]) & (c[1] < y[1])
    edges = [
        np.linalg.norm(P[:, i, sel] - P[:, j, sel], axis=0)
        for i in range(4)
        for j in range(i + 1, 4)
    ]
    return float(np.mean(edges)), int(sel.sum())


def test_default_sizes_put_four_elements_across_the_gap(tmp_path):
    lay = post_array(n_rows=2, n_posts=2, height=8 * UM)  # G = 4 um, posts 8 um
    dm = build_mesh(lay, cache_dir=tmp_path)
    cx, cy = lay.params["centres"][0]
    G = lay.params["gap"]
    h, n = _mean_edge_in_box(
        dm.mesh, (cx - 0.5 * UM, cx + 0.5 * UM), (cy + 4 * UM, cy + 4 * UM + G)
    )
    assert n > 20 and G / h >= 4.0
    lay = small_sieve()
    dm = build_mesh(lay, MeshSizes(h_max=4 * UM), cache_dir=tmp_path)
    xc, yc = lay.params["sieve_center"]
    g = lay.params["aperture_width"]
    h, n = _mean_edge_in_box(dm.mesh, (xc - g / 2, xc + g / 2), (yc - 1 * UM, yc + 1 * UM))
    assert n > 20 and g / h >= 4.0
