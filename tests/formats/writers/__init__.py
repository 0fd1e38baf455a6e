"""Random rigged assets for the writer round-trip tests, and the comparison they share.

``random_asset(seed)``: a random tree of 2..120 joints (parents precede
children), joint positions at a random scale and offset, a mesh of small
triangles around the joints, and 1..9 influences per vertex with weights
that sum to 1; ``random_pose`` gives random local rotations.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from rigbench import RiggedAsset, Skeleton, SkinWeights

__all__ = ["assert_same_asset", "random_asset", "random_pose"]


@lru_cache(maxsize=256)  # records are frozen: every format's test can share one build
def random_asset(seed: int, *, n_joints: int | None = None, n_vertices: int | None = None,
                 max_influences: int = 9) -> RiggedAsset:
    rng = np.random.default_rng(seed)
    j = int(n_joints or rng.integers(2, 121))
    parents = np.array([-1] + [int(rng.integers(0, k)) for k in range(1, j)], np.int32)
    scale = float(10.0 ** rng.uniform(-2, 2))  # 1 cm .. 100 m characters
    joints = np.zeros((j, 3))
    joints[0] = rng.normal(size=3) * scale
    for k in range(1, j):
        joints[k] = joints[parents[k]] + rng.normal(size=3) * scale * 0.2
    names = [f"joint_{k}_{rng.integers(1000)}" for k in range(j)]
    v = int(n_vertices or rng.integers(3, 400))
    around = rng.integers(0, j, size=v)
    vertices = joints[around] + rng.normal(size=(v, 3)) * scale * 0.05
    faces = np.stack([rng.choice(v, 3, replace=False) for _ in range(max(1, v // 2))]).astype(np.int32)
    counts = rng.integers(1, min(max_influences, j) + 1, size=v)
    sv, sj, sw = [], [], []
    for vi, c in enumerate(counts):
        chosen = rng.choice(j, int(c), replace=False)
        w = rng.dirichlet(np.ones(int(c))).astype(np.float32)
        w[-1] = np.float32(1.0) - w[:-1].sum(dtype=np.float32)
        keep = w > 0
        sv.extend([vi] * int(keep.sum()))
        sj.extend(chosen[keep].tolist())
        sw.extend(w[keep].tolist())
    skeleton = Skeleton(joints, parents, tuple(names))
    return RiggedAsset(
        asset_id=f"random-{seed}", source=f"random-{seed}", format="synthetic", vertices=vertices,
        faces=faces, skeleton=skeleton, skin=SkinWeights(np.array(sv), np.array(sj), np.array(sw)),
    )


def random_pose(seed: int, n_joints: int) -> np.ndarray:
    """(J, 3, 3) random proper rotations (uniform over SO(3))."""
    rng = np.random.default_rng(seed + 10_000)
    q = rng.normal(size=(n_joints, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], axis=1)


def assert_same_asset(loaded: RiggedAsset, original: RiggedAsset, *, leaf_names: bool = False) -> None:
    """Names, parents, joints (<= 1e-6 of the extent), mesh counts and positions, weights (<= 1e-5)."""
    a, b = loaded.skeleton, original.skeleton
    names = tuple(n.rpartition("/")[2] for n in a.names) if leaf_names else a.names
    assert names == b.names
    np.testing.assert_array_equal(a.parents, b.parents)
    extent = float(np.ptp(np.vstack([b.joints, original.vertices]), axis=0).max())
    assert np.abs(a.joints - b.joints).max() <= 1e-6 * extent, np.abs(a.joints - b.joints).max() / extent
    assert loaded.vertices.shape == original.vertices.shape
    assert loaded.faces.shape == original.faces.shape
    np.testing.assert_array_equal(loaded.faces, original.faces)
    # Vertices are float32 in every format: 1e-6 of the extent is float32's reach.
    assert np.abs(loaded.vertices - original.vertices).max() <= 1e-6 * extent
    v, n = len(original.vertices), b.n_joints
    dense_a, dense_b = loaded.skin.dense(v, n), original.skin.dense(v, n)
    assert np.abs(dense_a - dense_b).max() <= 1e-5
    # The sparse structure survives too: no influence dropped or invented.
    assert len(loaded.skin) == len(original.skin)
