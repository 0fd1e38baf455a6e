"""Filters on hand-built assets (one per defect), clean assets, and the real corpus."""

from __future__ import annotations

import numpy as np
import pytest

import rigbench
from rigbench.curation.filters import FilterConfig, filter_asset, run_filters
from rigbench.curation.filters.checks import (
    check_finite,
    check_hierarchy,
    check_joint_count,
    check_names,
    check_skin,
    check_unused_joints,
)
from rigbench.errors import RigbenchError
from rigbench.skeleton import RiggedAsset, Skeleton, SkinWeights

# A unit cube as 8 corners and 12 triangles (outward normals).
_CUBE_V = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) - 0.5
_CUBE_F = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                    [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])


def box(center, size) -> tuple[np.ndarray, np.ndarray]:
    return _CUBE_V * np.asarray(size, float) + np.asarray(center, float), _CUBE_F.copy()


def figure(leaf=(0.0, 0.9, 0.0), names=None, weights=True, extra_leaf_weight=True) -> RiggedAsset:
    """A body box (x in [-0.5, 0.5], y in [0, 1]) and an arm box to its right (x in [1, 2]).

    Skeleton: root -> spine -> head (leaf ``leaf``), spine -> shoulder ->
    elbow -> hand (leaf in the arm box). The spine chain skins the body, the
    arm chain the arm.
    """
    bv, bf = box((0, 0.5, 0), (1, 1, 0.5))
    av, af = box((1.5, 0.8, 0), (1, 0.2, 0.2))
    vertices = np.concatenate([bv, av])
    faces = np.concatenate([bf, af + 8])
    joints = np.array([[0, 0.1, 0], [0, 0.5, 0], leaf, [0.45, 0.8, 0], [1.2, 0.8, 0], [1.9, 0.8, 0]], float)
    parents = [-1, 0, 1, 1, 3, 4]
    names = names or ["root", "spine", "head", "shoulder", "elbow", "hand"]
    skin = None
    if weights:
        vtx = np.arange(16)
        jnt = np.where(vtx < 8, np.where(vertices[:, 1] > 0.5, 2, 1), np.where(vertices[:, 0] > 1.5, 5, 4))
        if not extra_leaf_weight:
            jnt = np.where(jnt == 5, 4, jnt)
        skin = SkinWeights(vtx, jnt, np.ones(16))
    return RiggedAsset("0" * 64, "fig.glb", "gltf", vertices, faces, Skeleton(joints, np.array(parents), names), skin)


def codes(findings, reject=True):
    return [f.code for f in findings if f.reject == reject]


def test_clean_asset_passes():
    assert codes(run_filters(figure())) == []


def test_leaf_outside_the_mesh_is_rejected():
    f = run_filters(figure(leaf=(0.0, 1.6, 0.0)))  # 0.6 above the body of a 2.5-wide asset: 24% off
    assert codes(f) == ["terminal_outside_mesh"]
    assert "'head'" in f[0].detail


def test_leaf_just_outside_within_tolerance_passes():
    assert codes(run_filters(figure(leaf=(0.0, 1.1, 0.0)))) == []  # 0.1 of 2.5 = 4% < 8%
    assert codes(run_filters(figure(leaf=(0.0, 1.3, 0.0)))) == ["terminal_outside_mesh"]  # 12%
    loose = FilterConfig(containment_distance=0.15)
    assert codes(run_filters(figure(leaf=(0.0, 1.3, 0.0)), loose)) == []


def test_pivot_between_two_rigid_parts_it_skins():
    """A leaf that moves two parts equally lies in their union's box, not in either part."""
    lv, lf = box((-1, 0, 0), (0.2, 0.2, 0.2))
    rv, rf = box((1, 0, 0), (0.2, 0.2, 0.2))
    cv, cf = box((0, -1, 0), (0.5, 0.2, 0.5))  # a base the rest of the chain skins
    vertices = np.concatenate([lv, rv, cv])
    faces = np.concatenate([lf, rf + 8, cf + 16])
    sk = Skeleton(np.array([[0, -1, 0], [0, -0.5, 0], [0, 0, 0]], float), np.array([-1, 0, 1]), ["a", "b", "pivot"])
    both = SkinWeights(np.arange(24), np.r_[np.full(16, 2), np.zeros(8, int)], np.ones(24))
    one = SkinWeights(np.arange(24), np.r_[np.full(8, 2), np.full(8, 1), np.zeros(8, int)], np.ones(24))
    config = FilterConfig(min_joints=3)
    for skin, expected in ((both, []), (one, ["terminal_outside_mesh"])):
        a = RiggedAsset("0" * 64, "p.glb", "gltf", vertices, faces, sk, skin)
        assert codes(run_filters(a, config)) == expected


def test_leaf_inside_the_wrong_component_is_rejected():
    # The head chain skins the body box, but the head sits in the middle of the arm box.
    assert codes(run_filters(figure(leaf=(1.5, 0.8, 0.0)))) == ["terminal_outside_mesh"]


def test_unskinned_leaf_uses_the_nearest_component():
    # No weights at all: containment still runs (nearest part), no_skin rejects.
    assert codes(run_filters(figure(weights=False))) == ["no_skin"]
    assert codes(run_filters(figure(leaf=(0, 3.0, 0), weights=False))) == ["no_skin", "terminal_outside_mesh"]


def test_two_roots_and_cycles_in_parents_arrays():
    assert codes(check_hierarchy(np.array([-1, 0, -1, 2]))) == ["multiple_roots"]
    assert codes(check_hierarchy(np.array([-1, 0, 3, 2]), names=list("abcd"))) == ["cyclic_hierarchy"]
    assert "'c', 'd'" in check_hierarchy(np.array([-1, 0, 3, 2]), names=list("abcd"))[0].detail
    assert codes(check_hierarchy(np.array([1, 2, 0]))) == ["cyclic_hierarchy"]  # no root at all
    assert codes(check_hierarchy(np.array([-1, 1]))) == ["cyclic_hierarchy"]  # self loop
    assert codes(check_hierarchy(np.array([-1, 5]))) == ["invalid_skeleton"]
    assert codes(check_hierarchy(np.array([-1, 0, 0, 1]))) == []
    # Deep chains in any order (pointer jumping must reach the root).
    perm = np.random.default_rng(0).permutation(500)
    parents = np.full(500, -1)
    parents[perm[1:]] = perm[:-1]
    assert codes(check_hierarchy(parents)) == []


def test_four_joints_too_few():
    assert codes(check_joint_count(4, 5)) == ["too_few_joints"]
    assert codes(check_joint_count(5, 5)) == []
    assert codes(run_filters(figure(), FilterConfig(min_joints=7))) == ["too_few_joints"]


def test_non_finite():
    j = np.zeros((3, 3))
    j[1, 2] = np.nan
    f = check_finite(j, np.zeros((4, 3)))
    assert codes(f) == ["non_finite"] and "1 joints" in f[0].detail
    assert codes(check_finite(np.zeros((3, 3)), np.array([[np.inf, 0, 0]]))) == ["non_finite"]
    assert check_finite(np.zeros((3, 3)), np.zeros((4, 3))) == []


def test_duplicate_names():
    assert codes(check_names(["a", "b", "a"])) == ["duplicate_joint_names"]
    assert codes(run_filters(figure(names=["r", "s", "h", "x", "x", "hand"]))) == ["duplicate_joint_names"]
    assert check_names(["a", "b"]) == []


def test_skin_weight_sums():
    kw = dict(tol=0.01, min_sum=0.25, max_bad_fraction=0.05)
    v = np.arange(100)
    # Every vertex at 0.9 or 1.5: renormalisable, reported (FBX "Normalize" semantics).
    f = check_skin(100, v, np.where(v % 2, 0.9, 1.5), renormalize=True, **kw)
    assert codes(f) == [] and codes(f, reject=False) == ["unnormalized_skin_weights"]
    # Strict mode rejects the same weights.
    assert codes(check_skin(100, v, np.full(100, 0.9), renormalize=False, **kw)) == ["bad_skin_weights"]
    # 10% of vertices without weight: rejected; 3%: kept.
    w = np.ones(100)
    assert codes(check_skin(100, v[10:], w[10:], renormalize=True, **kw)) == ["bad_skin_weights"]
    assert codes(check_skin(100, v[3:], w[3:], renormalize=True, **kw)) == []
    assert codes(check_skin(100, v, np.full(100, 0.1), renormalize=True, **kw)) == ["bad_skin_weights"]
    assert codes(check_skin(100, None, None, renormalize=True, **kw)) == ["no_skin"]


def test_weights_are_renormalised_in_the_cleaned_asset():
    a = figure()
    a = RiggedAsset(a.asset_id, a.source, a.format, a.vertices, a.faces, a.skeleton,
                    SkinWeights(a.skin.vertex, a.skin.joint, np.full(16, 0.8)))
    res = filter_asset(a)
    assert not res.rejected and "unnormalized_skin_weights" in codes(res.findings, reject=False)
    np.testing.assert_allclose(res.asset.skin.per_vertex_sum(16), 1.0, rtol=1e-6)


def test_unused_joints_reported_and_optionally_removed():
    f = check_unused_joints(4, np.array([0, 1]), np.array([1.0, 1.0]), list("abcd"))
    assert codes(f, reject=False) == ["unused_joints"] and "'c', 'd'" in f[0].detail
    a = figure(extra_leaf_weight=False)  # the hand (a bone tail) skins nothing
    res = filter_asset(a)
    assert codes(res.findings) == [] and "unused_joints" in codes(res.findings, reject=False)
    assert res.asset.skeleton.n_joints == 6  # tails stay by default
    res = filter_asset(a, FilterConfig(remove_unused_joints=True))
    # Only the hand goes: root and shoulder skin nothing either but link skinned joints.
    assert res.asset.skeleton.names == ("root", "spine", "head", "shoulder", "elbow")


def test_control_bones_are_dropped_before_the_checks():
    # A pole target far outside the mesh, unskinned, hanging off the branching spine.
    a = figure()
    sk = a.skeleton
    joints = np.concatenate([sk.joints, [[0, 0.5, 5.0]]])
    skel = Skeleton(joints, np.append(sk.parents, 1), (*sk.names, "PoleTarget.L"))
    b = RiggedAsset(a.asset_id, a.source, a.format, a.vertices, a.faces, skel, a.skin)
    res = filter_asset(b)
    assert not res.rejected and res.asset.skeleton.n_joints == 6
    assert "control_bones_dropped" in codes(res.findings, reject=False)
    assert codes(run_filters(b, FilterConfig(drop_control_bones=False))) == ["terminal_outside_mesh"]


def test_unskinned_extra_tree_is_dropped_and_the_join_root_with_it():
    a = figure()
    sk = a.skeleton
    # Join root (index 0) over the figure and a free IK bone pair.
    joints = np.concatenate([[[0, 0, 0]], sk.joints, [[3, 0, 0], [3, 0.2, 0]]])
    parents = np.concatenate([[-1], np.where(sk.parents < 0, 0, sk.parents + 1), [0, 7]])
    skel = Skeleton(joints, parents, ("Armature", *sk.names, "IK", "IK_end"))
    skin = SkinWeights(a.skin.vertex, a.skin.joint + 1, a.skin.weight)
    b = RiggedAsset(a.asset_id, a.source, a.format, a.vertices, a.faces, skel, skin, n_trees=2)
    res = filter_asset(b)
    assert not res.rejected, res.findings
    assert res.asset.n_trees == 1 and res.asset.skeleton.names == sk.names
    np.testing.assert_array_equal(res.asset.skin.joint, a.skin.joint)
    # The same extra tree skinning one vertex is a real second skeleton.
    skin2 = SkinWeights(np.append(skin.vertex, 0), np.append(skin.joint, 7), np.append(skin.weight, 0.0) + 0.5)
    c = RiggedAsset(a.asset_id, a.source, a.format, a.vertices, a.faces, skel, skin2, n_trees=2)
    assert "multiple_roots" in codes(run_filters(c))


def test_no_mesh():
    sk = figure().skeleton
    a = RiggedAsset("0" * 64, "x.fbx", "fbx", np.zeros((0, 3)), np.zeros((0, 3), int), sk)
    assert codes(run_filters(a)) == ["no_mesh"]


def test_corpus_single_skeleton_files_are_accepted(corpus):
    """Every Quaternius / Khronos file with one skeleton of >= 5 joints passes."""
    checked = 0
    for path in sorted([*corpus.glob("quaternius-*/**/*.*"), *corpus.glob("khronos/*.glb")]):
        if path.suffix.lower() not in (".fbx", ".glb"):
            continue
        try:
            (asset,) = rigbench.load(path)
        except RigbenchError:
            continue
        res = filter_asset(asset)
        if asset.n_trees == 1 and res.asset.skeleton.n_joints >= 5:
            assert not res.rejected, (path.name, res.findings)
            checked += 1
    assert checked >= 40


@pytest.mark.parametrize(("name", "code"), [
    ("quaternius-fbx/Animals_Pack_-_Oct_2016/Red_Fox.fbx", "multiple_roots"),  # legs are separate skinned trees
    ("ufbx/maya_character_7500_ascii.fbx", "no_mesh"),
    ("ufbx/synthetic_broken_cluster_7500_ascii.fbx", "too_few_joints"),
])
def test_corpus_rejections(corpus, name, code):
    (asset,) = rigbench.load(corpus / name)
    assert filter_asset(asset).reason == code


def test_corpus_ik_trees_are_dropped(corpus):
    (asset,) = rigbench.load(corpus / "quaternius-fbx/Animal_Pack_Vol.2_-_Jul_2017/Dog.fbx")
    assert asset.n_trees == 5
    res = filter_asset(asset)
    assert not res.rejected and res.asset.n_trees == 1 and res.asset.skeleton.n_joints == 26
    assert not any(n.startswith("IK") for n in res.asset.skeleton.names)
