"""Mesh geometry: welding, components, point-to-triangle distances."""

from __future__ import annotations

import numpy as np
import pytest

from rigbench.curation.mesh import (
    component_bboxes,
    mesh_components,
    point_triangle_distance,
    points_surface_distance,
    vertex_areas,
)
from tests.curation.test_filters import box

TRI = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)


@pytest.mark.parametrize(("p", "d"), [
    ((0.2, 0.2, 0.5), 0.5),  # above the interior
    ((-1, 0, 0), 1.0),  # vertex A region
    ((2, -1, 0), np.sqrt(2)),  # vertex B region
    ((0.5, -2, 0), 2.0),  # edge AB
    ((1, 1, 0), np.sqrt(0.5)),  # edge BC
    ((-0.5, 0.5, 1), np.sqrt(1.25)),  # edge AC, off plane
])
def test_point_triangle_distance_regions(p, d):
    got = point_triangle_distance(np.array([p], float), TRI[:1], TRI[1:2], TRI[2:3])
    assert got[0] == pytest.approx(d, abs=1e-12)


def test_point_triangle_distance_matches_dense_sampling():
    rng = np.random.default_rng(0)
    a, b, c, p = (rng.normal(size=(50, 3)) for _ in range(4))
    c[::10] = (a[::10] + b[::10]) / 2  # degenerate (collinear) triangles
    got = point_triangle_distance(p, a, b, c)
    uv = rng.random((20000, 2))
    uv[uv.sum(1) > 1] = 1 - uv[uv.sum(1) > 1]
    for i in range(50):
        q = a[i] + uv[:, :1] * (b[i] - a[i]) + uv[:, 1:] * (c[i] - a[i])
        ref = np.linalg.norm(q - p[i], axis=1).min()
        assert got[i] <= ref + 1e-9 and ref - got[i] < 0.05


def test_components_weld_split_seams():
    v1, f1 = box((0, 0, 0), (1, 1, 1))
    v2, f2 = box((5, 0, 0), (1, 1, 1))
    # Split the first box along a seam: duplicate its vertices for half of its faces.
    v = np.concatenate([v1, v1 + 1e-9, v2])
    f = np.concatenate([f1[:6], f1[6:] + 8, f2 + 16])
    comp, n = mesh_components(v, f, tol=1e-6)
    assert n == 2 and (comp[:16] == 0).all() and (comp[16:] == 1).all()
    lo, hi = component_bboxes(v, comp, n)
    np.testing.assert_allclose(lo[1], [4.5, -0.5, -0.5])
    np.testing.assert_allclose(hi[0], [0.5, 0.5, 0.5])
    comp, n = mesh_components(np.concatenate([v, [[9, 9, 9]]]), f, tol=1e-6)
    assert comp[-1] == -1  # unused vertex: no component


def test_surface_distance_with_tolerance_and_exact():
    v, f = box((0, 0, 0), (1, 1, 1))
    pts = np.array([[0, 0, 0], [0, 0, 2.5], [0.9, 0.9, 0]])
    exact, face = points_surface_distance(pts, v, f)
    np.testing.assert_allclose(exact, [0.5, 2.0, np.hypot(0.4, 0.4)], atol=1e-12)
    assert (face >= 0).all()
    tol, _ = points_surface_distance(pts, v, f, within=0.6)
    assert tol[0] == pytest.approx(0.5) and tol[1] > 0.6 and tol[2] == pytest.approx(np.hypot(0.4, 0.4))


def test_box_prefilter_matches_the_kdtree_path(monkeypatch):
    # Within the tolerance, the face-box prefilter must give the KD-tree's floats and faces exactly
    # (the containment verdicts and the distances in their details must not move).
    from rigbench.curation import mesh
    from rigbench.curation.mesh import _kdtree_surface_distance

    rng = np.random.default_rng(7)
    for trial in range(30):
        nv = int(rng.integers(4, 300))
        v = rng.normal(size=(nv, 3))
        f = rng.integers(0, nv, (int(rng.integers(1, 500)), 3))
        f[:5, 2] = f[:5, 1]  # degenerate triangles too
        pts = np.concatenate([v[rng.integers(0, nv, 5)], rng.normal(size=(15, 3)) * 1.5])
        within = float(rng.choice([0.05, 0.3, 1.0]))
        got = points_surface_distance(pts, v, f, within=within)
        monkeypatch.setattr(mesh, "BRUTE_FORCE_PAIRS", 0)  # the KD-tree itself
        want = _kdtree_surface_distance(pts, v, f, within)
        monkeypatch.undo()
        assert (want[0] <= within).any() and (want[0] > within).any()
        # Points beyond the tolerance go to the KD-tree path themselves: the lower bounds match too.
        assert got[0].tobytes() == want[0].tobytes() and np.array_equal(got[1], want[1]), trial



@pytest.mark.parametrize("within", [None, 0.02, 0.5])
def test_brute_force_fallback_is_the_kdtree_bit_for_bit(monkeypatch, within):
    # A few points on a small mesh try every vertex (no scipy import): the same floats and faces.
    from rigbench.curation import mesh

    rng = np.random.default_rng(11)
    for trial in range(40):
        nv = int(rng.integers(4, 2000))
        v = rng.normal(size=(nv, 3)) * rng.uniform(0.1, 10)
        f = rng.integers(0, nv, (int(rng.integers(1, 3000)), 3))
        pts = rng.normal(size=(int(rng.integers(1, 25)), 3)) * rng.uniform(0.1, 20)
        brute = mesh._kdtree_surface_distance(pts, v, f, within)
        monkeypatch.setattr(mesh, "BRUTE_FORCE_PAIRS", 0)
        tree = mesh._kdtree_surface_distance(pts, v, f, within)
        monkeypatch.undo()
        assert brute[0].tobytes() == tree[0].tobytes() and np.array_equal(brute[1], tree[1]), trial


def test_vertex_areas_sum_to_surface_area():
    v, f = box((0, 0, 0), (1, 2, 3))
    assert vertex_areas(v, f).sum() == pytest.approx(2 * (2 + 3 + 6))


def test_edge_components_match_scipy_and_fall_back():
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from rigbench.curation.mesh import _edge_components

    rng = np.random.default_rng(0)
    for trial in range(40):
        n = int(rng.integers(1, 400))
        m = int(rng.integers(0, 2 * n))
        u, v = rng.integers(0, n, m), rng.integers(0, n, m)
        g = coo_matrix((np.ones(m, np.int8), (u, v)), shape=(n, n))
        want = connected_components(g, directed=False)[1]
        for rounds in (64, 1):  # 1 round: most graphs take the scipy fallback
            got = _edge_components(n, u, v, max_rounds=rounds)
            # The same partition: a one-to-one map between the two labelings.
            pairs = np.unique(np.stack([want, got]), axis=1)
            assert len(np.unique(pairs[0])) == len(np.unique(pairs[1])) == pairs.shape[1], trial


def test_cross_rows_is_np_cross_bit_for_bit():
    from rigbench.curation.mesh import cross_rows

    rng = np.random.default_rng(1)
    x, y = rng.normal(size=(500, 3)) * 1e3, rng.normal(size=(500, 3))
    assert cross_rows(x, y).tobytes() == np.cross(x, y).tobytes()


def test_row_norms_are_the_floats_of_np_linalg_norm_along_rows():
    from rigbench.curation.mesh import row_norms

    rng = np.random.default_rng(7)
    x = rng.normal(size=(50000, 3)) * 10.0 ** rng.uniform(-6, 6, size=(50000, 1))
    assert row_norms(x).tobytes() == np.linalg.norm(x, axis=1).tobytes()
    assert row_norms(np.zeros((0, 3))).shape == (0,)
