"""Surface sampling: area weighting, determinism, normals, degenerate meshes."""

from __future__ import annotations

import numpy as np
import pytest

from rigbench.curation.sampling import sample_surface, seed_for
from rigbench.errors import DegenerateMeshError

# Two triangles in the z=0 plane: a big one (area 2) and a small one (area 0.5), far apart.
V = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0], [10, 0, 0], [11, 0, 0], [10, 1, 0]], float)
F = np.array([[0, 1, 2], [3, 4, 5]])


def test_shapes_dtypes_and_points_on_triangles():
    p, n = sample_surface(V, F, n=4000, seed=1)
    assert p.shape == n.shape == (4000, 3) and p.dtype == n.dtype == np.float32
    big = p[:, 0] < 5
    # Points lie inside their triangle: x, y >= 0 and x + y <= 2 (big) / (x-10) + y <= 1 (small).
    assert (p[big, 0] + p[big, 1] <= 2 + 1e-5).all() and (p[:, 1] >= -1e-6).all()
    assert ((p[~big, 0] - 10) + p[~big, 1] <= 1 + 1e-5).all()
    # Area-weighted: 2 / 2.5 = 80% on the big triangle (binomial sd ~0.6%).
    assert abs(big.mean() - 0.8) < 0.025
    np.testing.assert_allclose(n, np.tile([0, 0, 1], (4000, 1)))


def test_uniform_within_a_triangle():
    p, _ = sample_surface(V[:3], F[:1], n=20000, seed=3)
    # Centroid of the triangle (0,0),(2,0),(0,2) is (2/3, 2/3).
    np.testing.assert_allclose(p[:, :2].mean(axis=0), [2 / 3, 2 / 3], atol=0.02)


def test_deterministic_and_seeded():
    a = sample_surface(V, F, n=100, seed=7)
    b = sample_surface(V, F, n=100, seed=7)
    c = sample_surface(V, F, n=100, seed=8)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])
    # Pinned values: a change of generator or algorithm must be deliberate.
    p, _ = sample_surface(V, F, n=2, seed=0)
    np.testing.assert_allclose(p, PINNED, atol=1e-6)


# sample_surface(V, F, n=2, seed=0) as first computed (PCG64 doubles are the
# same on every platform, so this holds everywhere).
PINNED = np.array([[0.081947, 0.033055, 0.0], [0.37346, 0.174489, 0.0]])


def test_zero_area_faces_never_sampled():
    v = np.concatenate([V[:3], [[5, 5, 5]]])
    f = np.array([[3, 3, 3], [0, 1, 2], [0, 0, 1]])  # zero-area faces first and last
    p, n = sample_surface(v, f, n=1000, seed=0)
    assert (p[:, 2] == 0).all() and np.allclose(np.linalg.norm(n, axis=1), 1)


@pytest.mark.parametrize(("v", "f"), [(V, np.zeros((0, 3), int)), (V[:3] * [1, 0, 0], F[:1])])
def test_degenerate_meshes_raise_a_typed_error(v, f):
    with pytest.raises(DegenerateMeshError) as err:
        sample_surface(v, f, n=10)
    assert err.value.code == "degenerate_mesh"


def test_seed_from_asset_id():
    assert seed_for("00000000000a" + "f" * 52) == 10
    assert seed_for("ff" * 32, salt=1) == 2**48


def _reference(v: np.ndarray, f: np.ndarray, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The textbook form of sample_surface (unsorted search, boolean folding, per-pick gathers)."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    cross = np.cross(b - a, c - a)
    area = 0.5 * np.sqrt(np.einsum("ij,ij->i", cross, cross))
    cum = np.cumsum(area)
    rng = np.random.Generator(np.random.PCG64(seed))
    tri = np.minimum(np.searchsorted(cum, rng.random(n) * cum[-1], side="right"), len(f) - 1)
    uv = rng.random((n, 2))
    fold = uv.sum(axis=1) > 1
    uv[fold] = 1.0 - uv[fold]
    a, b, c = a[tri], b[tri], c[tri]
    points = a + (b - a) * uv[:, :1] + (c - a) * uv[:, 1:]
    return points.astype(np.float32), (cross[tri] / (2.0 * area[tri])[:, None]).astype(np.float32)


def test_fast_path_is_bit_identical_to_the_reference():
    # Shards must not change bytes when the sampler is optimised.
    rng = np.random.default_rng(5)
    for seed in range(12):
        nv = int(rng.integers(3, 2000))
        v = rng.normal(size=(nv, 3))
        f = rng.integers(0, nv, (int(rng.integers(1, 3000)), 3))
        f[: len(f) // 3, 2] = f[: len(f) // 3, 0]  # zero-area faces too
        for n in (1, 9, 8192):
            got, want = sample_surface(v, f, n=n, seed=seed), _reference(v, f, n, seed)
            assert got[0].tobytes() == want[0].tobytes() and got[1].tobytes() == want[1].tobytes()


def test_pick_faces_is_searchsorted():
    from rigbench.curation.sampling import _pick_faces

    rng = np.random.default_rng(3)
    for trial in range(200):
        area = rng.random(int(rng.integers(1, 400))) ** 3
        area[rng.random(len(area)) < 0.3] = 0.0  # runs of equal cumulative values
        cum = np.cumsum(area)
        if not cum[-1] > 0:
            continue
        pick = rng.random(int(rng.integers(0, 900))) * cum[-1]
        pick[: len(pick) // 4] = rng.choice(cum, len(pick) // 4)  # draws exactly on a boundary
        assert np.array_equal(_pick_faces(cum, pick), np.searchsorted(cum, pick, side="right")), trial
    # Long runs of tiny faces in one bucket: the bounded stepping hands the rest to bisection.
    area = np.r_[np.ones(50), np.full(3000, 1e-9), np.zeros(40), np.ones(50)]
    cum = np.cumsum(area)
    pick = np.r_[rng.random(5000) * cum[-1], cum[45:3200:7]]
    for rounds in (0, 1, 6):
        assert np.array_equal(_pick_faces(cum, pick, rounds), np.searchsorted(cum, pick, side="right"))


def test_given_triangle_terms_change_nothing():
    from rigbench.curation.mesh import triangle_terms

    rng = np.random.default_rng(4)
    v, f = rng.normal(size=(50, 3)), rng.integers(0, 50, (80, 3))
    a = sample_surface(v, f, n=500, seed=2)
    b = sample_surface(v, f, n=500, seed=2, terms=triangle_terms(v, f))
    assert a[0].tobytes() == b[0].tobytes() and a[1].tobytes() == b[1].tobytes()
