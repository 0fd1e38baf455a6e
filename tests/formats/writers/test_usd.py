"""rigbench/curation/writers/usd.py: USD round trips, UsdSkel validity, the saved pose, joint paths."""

from __future__ import annotations

import numpy as np
import pytest

import rigbench
from rigbench.formats.pose import pose_world
from rigbench.formats.usd.write import joint_paths

from . import assert_same_asset, random_asset, random_pose

pxr = pytest.importorskip("pxr")


@pytest.mark.parametrize("suffixes", [(".usda",), (".usdc", ".usd")])
def test_round_trip_over_random_assets(tmp_path, suffixes):
    for seed in range(50):
        asset = random_asset(seed)
        pose = random_pose(seed, asset.skeleton.n_joints) if seed % 2 else None
        path = tmp_path / f"a{seed}{suffixes[seed // 2 % len(suffixes)]}"  # posed and not in each suffix
        rigbench.save(asset, path, pose=pose)
        (loaded,) = rigbench.load(path)
        assert_same_asset(loaded, asset, leaf_names=True)
        assert not loaded.warnings, loaded.warnings  # upAxis, metersPerUnit, bindTransforms all authored


def test_encodings(tmp_path):
    asset = random_asset(2)
    rigbench.save(asset, tmp_path / "a.usd")
    rigbench.save(asset, tmp_path / "b.usd", encoding="ascii")
    rigbench.save(asset, tmp_path / "c.usda")
    assert (tmp_path / "a.usd").read_bytes()[:8] == b"PXR-USDC"
    assert (tmp_path / "b.usd").read_bytes()[:5] == b"#usda"
    assert (tmp_path / "c.usda").read_bytes()[:5] == b"#usda"


@pytest.mark.parametrize("suffix", [".usda", ".usdc"])
def test_stage_passes_usdskel(tmp_path, suffix):
    from pxr import Usd, UsdGeom, UsdSkel

    asset = random_asset(5, n_joints=30, n_vertices=200)
    pose = random_pose(5, 30)
    path = tmp_path / f"a{suffix}"
    rigbench.save(asset, path, pose=pose)
    stage = Usd.Stage.Open(str(path))
    assert stage.HasAuthoredMetadata(UsdGeom.Tokens.upAxis) and UsdGeom.GetStageUpAxis(stage) == "Y"
    assert UsdGeom.StageHasAuthoredMetersPerUnit(stage) and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    root = UsdSkel.Root(stage.GetPrimAtPath("/Rig"))
    cache = UsdSkel.Cache()
    assert cache.Populate(root, Usd.PrimDefaultPredicate)
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/Rig/Skeleton"))
    query = cache.GetSkelQuery(skel)
    assert query, "skeleton query is invalid"
    ok, why = query.GetTopology().Validate()
    assert ok, why
    assert query.HasBindPose() and query.HasRestPose() and not query.GetAnimQuery()
    bind = np.array(skel.GetBindTransformsAttr().Get())
    np.testing.assert_allclose(bind[:, 3, :3], asset.skeleton.joints)
    # With no animation the skeleton poses at its rest transforms: the saved current pose.
    posed = np.array(query.ComputeJointSkelTransforms(Usd.TimeCode.Default()))
    np.testing.assert_allclose(np.swapaxes(posed, 1, 2), pose_world(asset.skeleton, pose), atol=1e-9 * 100)
    assert list(skel.GetJointNamesAttr().Get()) == list(asset.skeleton.names)
    (binding,) = cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)
    (target,) = binding.GetSkinningTargets()
    assert target and target.HasJointInfluences()
    assert target.GetNumInfluencesPerComponent() == max(np.bincount(asset.skin.vertex))
    points = np.array(UsdGeom.Mesh(target.GetPrim()).GetPointsAttr().Get())
    # UsdSkel's own skinning of the saved pose equals linear blend skinning by
    # our convention: sum_k w_k W_k inv(B_k) p, with B_k the bind matrices.
    xforms = query.ComputeSkinningTransforms(Usd.TimeCode.Default())
    skinned = pxr.Vt.Vec3fArray.FromNumpy(points.astype(np.float32))
    assert target.ComputeSkinnedPoints(xforms, skinned, Usd.TimeCode.Default())
    world = pose_world(asset.skeleton, pose)
    world[:, :3, 3] -= np.einsum("kij,kj->ki", world[:, :3, :3], asset.skeleton.joints)  # W inv(B)
    dense = asset.skin.dense(len(points), 30).astype(np.float64)
    ours = np.einsum("vk,kij,vj->vi", dense, world[:, :3, :3], points) + dense @ world[:, :3, 3]
    np.testing.assert_allclose(np.array(skinned), ours, atol=1e-5 * np.ptp(points))


def test_joint_paths_are_identifiers_unique_among_siblings():
    parents = np.array([-1, 0, 0, 1, 0])
    paths = joint_paths(("Hips", "Spine 1", "Spine 1", "9mm", "a/b.c"), parents)
    assert paths == ["Hips", "Hips/Spine_1", "Hips/Spine_1_1", "Hips/Spine_1/_9mm", "Hips/a_b_c"]
    assert all(pxr.Sdf.Path.IsValidIdentifier(p.rpartition("/")[2]) for p in paths)


def test_odd_names_survive_as_paths_and_joint_names(tmp_path):
    from dataclasses import replace

    asset = random_asset(9, n_joints=4)
    names = ("root bone", "dup", "dup", "ünï")
    asset = replace(asset, skeleton=replace(asset.skeleton, names=names))
    parents = asset.skeleton.parents
    path = tmp_path / "odd.usda"
    rigbench.save(asset, path)
    (loaded,) = rigbench.load(path)
    assert loaded.skeleton.names == tuple(joint_paths(names, parents))
    np.testing.assert_allclose(loaded.skeleton.joints, asset.skeleton.joints)


def test_stage_passes_pxr_validators(tmp_path):
    usd_validation = pytest.importorskip("pxr.UsdValidation")  # usd-core >= 24.11
    from pxr import Usd

    validators = usd_validation.ValidationRegistry().GetOrLoadAllValidators()
    names = {v.GetMetadata().name for v in validators}
    assert "usdSkelValidators:SkelBindingApiValidator" in names
    asset = random_asset(12, n_joints=25)
    for suffix in (".usda", ".usdc"):
        path = tmp_path / f"a{suffix}"
        rigbench.save(asset, path, pose=random_pose(12, 25))
        errors = usd_validation.ValidationContext(validators).Validate(Usd.Stage.Open(str(path)))
        assert not errors, [f"{e.GetName()}: {e.GetMessage()}" for e in errors]
