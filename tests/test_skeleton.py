import numpy as np
import pytest

from rigbench.errors import CyclicHierarchyError, InvalidSkeletonError, NonFiniteError
from rigbench.skeleton import (
    Normalization,
    RiggedAsset,
    Skeleton,
    SkinWeights,
    apply_matrix,
    axis_conversion,
    topological_order,
)


def chain(n=3):
    return Skeleton(np.arange(n * 3, dtype=float).reshape(n, 3), np.arange(-1, n - 1), [f"j{i}" for i in range(n)])


def test_skeleton_invariants_and_bones():
    sk = chain(4)
    assert sk.parents.dtype == np.int32
    assert sk.bones.tolist() == [[0, 1], [1, 2], [2, 3]]
    with pytest.raises(ValueError):
        sk.joints[0, 0] = 5.0  # frozen arrays


@pytest.mark.parametrize(
    "joints, parents, error",
    [
        (np.zeros((2, 3)), [-1, -1], InvalidSkeletonError),  # two roots
        (np.zeros((2, 3)), [1, -1], InvalidSkeletonError),  # root not first / not topological
        (np.zeros((3, 3)), [-1, 2, 1], InvalidSkeletonError),  # parent after child
        (np.array([[0, 0, 0], [np.nan, 0, 0]]), [-1, 0], NonFiniteError),
        (np.zeros((2, 2)), [-1, 0], InvalidSkeletonError),  # shape
        (np.zeros((0, 3)), [], InvalidSkeletonError),  # empty
    ],
)
def test_skeleton_rejects(joints, parents, error):
    with pytest.raises(error):
        Skeleton(joints, np.asarray(parents), [str(i) for i in range(len(parents))])


def test_caller_arrays_stay_writeable():
    j = np.zeros((2, 3))
    Skeleton(j, np.array([-1, 0]), ["a", "b"])
    j[0, 0] = 1.0  # the record copied; the caller's array is untouched


def test_from_parents_sorts_and_detects_cycles():
    joints = np.array([[2, 0, 0], [0, 0, 0], [1, 0, 0]], float)
    sk = Skeleton.from_parents(joints, [2, -1, 1], ["c", "a", "b"])
    assert sk.names == ("a", "b", "c")
    assert sk.parents.tolist() == [-1, 0, 1]
    assert sk.joints[:, 0].tolist() == [0, 1, 2]
    with pytest.raises(CyclicHierarchyError):
        Skeleton.from_parents(np.zeros((3, 3)), [-1, 2, 1], ["a", "b", "c"])
    with pytest.raises(InvalidSkeletonError):
        Skeleton.from_parents(np.zeros((2, 3)), [-1, 5], ["a", "b"])


def test_topological_order_identity_on_sorted():
    assert topological_order(np.array([-1, 0, 0, 1, 3])).tolist() == [0, 1, 2, 3, 4]
    assert topological_order(np.array([3, -1, 1, 1])).tolist() == [1, 2, 3, 0]


def test_normalization_maps_bbox_to_unit_cube():
    verts = np.array([[0, 0, 0], [2, 4, 1], [1, 1, 1]], float)
    asset = RiggedAsset("id", "src", "rignet", verts, np.array([[0, 1, 2]]), chain(2))
    n = asset.normalization
    assert n.center == (1.0, 2.0, 0.5) and n.scale == 4.0
    out = asset.normalized()
    assert np.allclose(out.vertices.min(0), [-0.25, -0.5, -0.125])
    assert np.allclose(out.vertices.max(0), [0.25, 0.5, 0.125])
    assert np.allclose(n.invert(n.apply(verts)), verts)
    assert Normalization.of_points(np.zeros((1, 3))).scale == 1.0


def test_asset_rejects_bad_indices():
    sk = chain(2)
    with pytest.raises(InvalidSkeletonError):
        RiggedAsset("id", "src", "x", np.zeros((3, 3)), np.array([[0, 1, 3]]), sk)
    with pytest.raises(InvalidSkeletonError):
        RiggedAsset("id", "src", "x", np.zeros((3, 3)), np.zeros((0, 3)), sk,
                    skin=SkinWeights([0], [2], [1.0]))


def test_skin_dense_and_sums():
    skin = SkinWeights.from_dense_pairs(np.array([[0, 1], [1, 0]]), np.array([[0.25, 0.75], [1.0, 0.0]]))
    assert len(skin) == 3
    assert skin.dense(2, 2).tolist() == [[0.25, 0.75], [0.0, 1.0]]
    assert skin.per_vertex_sum(2).tolist() == [1.0, 1.0]


def test_axis_conversion():
    z_up_cm = axis_conversion("Z", 0.01)
    assert np.allclose(apply_matrix(z_up_cm, [[0, 0, 100]]), [[0, 1, 0]])  # up stays up
    assert np.allclose(apply_matrix(z_up_cm, [[0, 100, 0]]), [[0, 0, -1]])  # right-handed
    assert np.isclose(np.linalg.det(z_up_cm[:3, :3]), 1e-6)
    assert np.allclose(apply_matrix(axis_conversion("X"), [[1, 0, 0]]), [[0, 1, 0]])
    assert np.isclose(np.linalg.det(axis_conversion("X")[:3, :3]), 1.0)
