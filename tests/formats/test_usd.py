"""Tests of the USD loader on hand-written stages (exact expected values) and the corpus."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

import rigbench
from rigbench.errors import (
    CorruptFileError,
    CyclicHierarchyError,
    EmptyAssetError,
    InvalidSkeletonError,
    LoadError,
    UnsupportedFormatError,
)
from rigbench.formats.usd.rig import fan_triangulate, joint_parents, sparse_influences
from tests.conftest import CORPUS

pxr = pytest.importorskip("pxr")

# ---------------------------------------------------------------- builders

JOINTS = ["Hips", "Hips/Spine", "Hips/Spine/Head"]
# Skeleton-space bind translations (Z-up, cm) and the matching joint-local rest ones.
BIND = [(0, 0, 100), (0, 0, 150), (0, 0, 180)]
REST = [(0, 0, 100), (0, 0, 50), (0, 0, 30)]


def _matrices(translations) -> str:
    return "[" + ", ".join(f"((1,0,0,0),(0,1,0,0),(0,0,1,0),({x},{y},{z},1))" for x, y, z in translations) + "]"


def stage_text(joints=JOINTS, bind=True, rest=True, extra="") -> str:
    """A Z-up, centimetre stage: one skeleton moved by its prim's transform,
    one skinned mesh (a quad and a triangle, weights through a reordered
    ``skel:joints`` subset) and one unskinned mesh."""
    tokens = ", ".join(f'"{j}"' for j in joints)
    return f"""#usda 1.0
(
    metersPerUnit = 0.01
    upAxis = "Z"
)

def SkelRoot "Char"
{{
    def Skeleton "Skel" (prepend apiSchemas = ["SkelBindingAPI"])
    {{
        uniform token[] joints = [{tokens}]
        {"uniform matrix4d[] bindTransforms = " + _matrices(BIND) if bind else ""}
        {"uniform matrix4d[] restTransforms = " + _matrices(REST) if rest else ""}
        double3 xformOp:translate = (10, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }}

    def Mesh "Body" (prepend apiSchemas = ["SkelBindingAPI"])
    {{
        point3f[] points = [(0,0,0), (10,0,0), (10,10,0), (0,10,0), (5,5,10)]
        int[] faceVertexCounts = [4, 3]
        int[] faceVertexIndices = [0, 1, 2, 3, 0, 1, 4]
        rel skel:skeleton = </Char/Skel>
        uniform token[] skel:joints = ["Hips/Spine", "Hips"]
        int[] primvars:skel:jointIndices = [0,1, 0,1, 0,1, 0,1, 0,1] (
            interpolation = "vertex"
            elementSize = 2
        )
        float[] primvars:skel:jointWeights = [0.75,0.25, 0.5,0.5, 1,0, 0.25,0.75, 1,0] (
            interpolation = "vertex"
            elementSize = 2
        )
        matrix4d primvars:skel:geomBindTransform = ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,100,1))
        # The mesh prim's own transform is not part of the bind pose (UsdSkel).
        double3 xformOp:translate = (999, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }}

    def Mesh "Prop"
    {{
        point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
    }}
}}
{extra}
"""


def write(tmp: Path, name: str, text: str) -> Path:
    p = tmp / name
    p.write_text(text)
    return p


def to_crate(src: Path, dst: Path) -> Path:
    from pxr import Sdf

    assert Sdf.Layer.FindOrOpen(str(src)).Export(str(dst))
    assert dst.read_bytes().startswith(b"PXR-USDC")
    return dst


def to_usdz(src: Path, dst: Path) -> Path:
    from pxr import Sdf, UsdUtils

    assert UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(src)), str(dst))
    return dst


def canonical(points) -> np.ndarray:
    """Z-up centimetres -> Y-up metres: (x, y, z) -> (x, z, -y) / 100."""
    p = np.asarray(points, dtype=np.float64)
    return np.stack([p[:, 0], p[:, 2], -p[:, 1]], axis=1) * 0.01


EXPECTED_JOINTS = canonical([(10, 0, 100), (10, 0, 150), (10, 0, 180)])  # bind + skeleton prim's (10, 0, 0)
_OFFSET = np.array([10, 0, 100])  # skeleton prim (10, 0, 0) + geomBindTransform (0, 0, 100)
EXPECTED_VERTICES = canonical(np.array([(0, 0, 0), (10, 0, 0), (10, 10, 0), (0, 10, 0), (5, 5, 10)]) + _OFFSET)

# ---------------------------------------------------------------- values


def test_zup_centimetre_stage_loads_to_yup_metres(tmp_path):
    (asset,) = rigbench.load(write(tmp_path, "char.usda", stage_text()))
    sk = asset.skeleton
    assert sk.names == tuple(JOINTS)
    assert sk.parents.tolist() == [-1, 0, 1]
    np.testing.assert_allclose(sk.joints, EXPECTED_JOINTS, atol=1e-12)
    np.testing.assert_allclose(asset.vertices, EXPECTED_VERTICES, atol=1e-9)
    assert asset.faces.tolist() == [[0, 1, 2], [0, 2, 3], [0, 1, 4]]
    # skel:joints = [Spine, Hips]: local 0 -> Spine (1), local 1 -> Hips (0); zero weights dropped.
    got = sorted(zip(asset.skin.vertex.tolist(), asset.skin.joint.tolist(), asset.skin.weight.tolist()))
    assert got == [(0, 0, 0.25), (0, 1, 0.75), (1, 0, 0.5), (1, 1, 0.5), (2, 1, 1.0),
                   (3, 0, 0.75), (3, 1, 0.25), (4, 1, 1.0)]
    assert asset.n_trees == 1
    assert any("Z-up" in w for w in asset.warnings)
    assert any("1 unskinned mesh" in w for w in asset.warnings)


def test_crate_and_usdz_load_the_same_as_text(tmp_path):
    text = write(tmp_path, "char.usda", stage_text())
    for path in (to_crate(text, tmp_path / "char.usdc"), to_usdz(tmp_path / "char.usdc", tmp_path / "char.usdz")):
        (asset,) = rigbench.load(path)
        np.testing.assert_allclose(asset.skeleton.joints, EXPECTED_JOINTS, atol=1e-12)
        np.testing.assert_allclose(asset.vertices, EXPECTED_VERTICES, atol=1e-9)


def test_unauthored_meters_per_unit_is_centimetres(tmp_path):
    text = stage_text().replace("    metersPerUnit = 0.01\n", "")
    (asset,) = rigbench.load(write(tmp_path, "cm.usda", text))
    np.testing.assert_allclose(asset.skeleton.joints, EXPECTED_JOINTS, atol=1e-12)
    assert any("metersPerUnit not authored" in w for w in asset.warnings)


def test_rest_transforms_fallback_warns(tmp_path):
    (asset,) = rigbench.load(write(tmp_path, "rest.usda", stage_text(bind=False)))
    np.testing.assert_allclose(asset.skeleton.joints, EXPECTED_JOINTS, atol=1e-12)
    assert any("restTransforms" in w for w in asset.warnings)


def test_no_bind_or_rest_transforms_is_typed_error(tmp_path):
    with pytest.raises(CorruptFileError, match="bindTransforms"):
        rigbench.load(write(tmp_path, "bare.usda", stage_text(bind=False, rest=False)))


@pytest.mark.parametrize(
    ("joints", "error", "offender"),
    [
        (["Hips", "Hips/Spine", "Hips/Spine"], InvalidSkeletonError, "Hips/Spine"),
        (["Hips", "Hips/Spine", "Hips/Spine/.."], CyclicHierarchyError, "Hips/Spine/.."),
        (["Hips", "/Hips/Spine", "Hips/Spine/Head"], InvalidSkeletonError, "/Hips/Spine"),
        (["Hips", "Hips//Spine", "Hips/Spine/Head"], InvalidSkeletonError, "Hips//Spine"),
    ],
)
def test_bad_joint_paths_are_typed_errors(tmp_path, joints, error, offender):
    with pytest.raises(error) as info:
        rigbench.load(write(tmp_path, "bad.usda", stage_text(joints=joints)))
    assert repr(offender) in str(info.value)
    assert "bad.usda" in str(info.value)


def test_children_before_parents_are_reordered(tmp_path):
    text = stage_text(joints=["Hips/Spine", "Hips", "Hips/Spine/Head"])
    (asset,) = rigbench.load(write(tmp_path, "order.usda", text))
    assert asset.skeleton.names == ("Hips", "Hips/Spine", "Hips/Spine/Head")
    assert asset.skeleton.parents.tolist() == [-1, 0, 1]
    # Bind rows stay with their token: Hips/Spine carries BIND[0] now.
    np.testing.assert_allclose(asset.skeleton.joints[1], EXPECTED_JOINTS[0], atol=1e-12)
    assert any("reordered" in w for w in asset.warnings)


def test_missing_parent_path_makes_a_root_and_trees_are_joined(tmp_path):
    # "Hips/Spine" is missing: "Hips/Spine/Head" is a second root, joined under the Skeleton prim.
    text = stage_text(joints=["Hips", "Hips/Chest", "Hips/Spine/Head"])
    (asset,) = rigbench.load(write(tmp_path, "trees.usda", text))
    sk = asset.skeleton
    assert asset.n_trees == 2
    assert sk.names[0] == "Skel"
    np.testing.assert_allclose(sk.joints[0], canonical([(10, 0, 0)])[0], atol=1e-12)
    assert sorted(sk.names[k] for k in np.flatnonzero(sk.parents == 0)) == ["Hips", "Hips/Spine/Head"]
    assert any("2 bone trees" in w for w in asset.warnings)
    # Skin joint indices follow the reordering: local "Hips" weights land on the joint named Hips;
    # those of "Hips/Spine", which this skeleton lacks, are dropped with a warning.
    assert set(asset.skin.joint[asset.skin.vertex == 3].tolist()) == {sk.names.index("Hips")}
    assert any("dropped 5 influence(s) of joints not in" in w for w in asset.warnings)


SECOND = """
def SkelRoot "Other"
{{
    def Skeleton "Skel"
    {{
        uniform token[] joints = [{tokens}]
        uniform matrix4d[] bindTransforms = {bind}
    }}
}}
"""


def test_separate_skeletons_join_under_synthetic_root(tmp_path):
    extra = SECOND.format(tokens='"Tail", "Tail/Tip"', bind=_matrices([(0, 50, 0), (0, 80, 0)]))
    (asset,) = rigbench.load(write(tmp_path, "two.usda", stage_text(extra=extra)))
    sk = asset.skeleton
    assert asset.n_trees == 2 and sk.names[0] == "__root__"
    np.testing.assert_allclose(sk.joints[0], 0)
    np.testing.assert_allclose(sk.joints[sk.names.index("Tail/Tip")], canonical([(0, 80, 0)])[0], atol=1e-12)
    assert len(asset.vertices) == 5


def test_skeletons_sharing_joints_merge_into_one_tree(tmp_path):
    # Same joint paths at the same world places (the second has no prim offset, so shift by hand).
    shared = [(10, 0, 100), (10, 0, 150)]
    extra = SECOND.format(tokens='"Hips", "Hips/Spine"', bind=_matrices(shared))
    (asset,) = rigbench.load(write(tmp_path, "shared.usda", stage_text(extra=extra)))
    assert asset.n_trees == 1
    assert asset.skeleton.names == tuple(JOINTS)
    assert any("2 skeletons merged into 3 joints" in w for w in asset.warnings)


def test_skeleton_without_mesh_loads_empty(corpus):
    (asset,) = rigbench.load(corpus / "openusd" / "testUsdImagingGLSkeleton__skeleton.usda")
    assert asset.skeleton.n_joints == 66
    assert asset.vertices.shape == (0, 3) and asset.faces.shape == (0, 3) and asset.skin is None
    assert any("skeleton only" in w for w in asset.warnings)


def test_stage_without_skeleton_is_empty_asset(tmp_path):
    text = '#usda 1.0\ndef Mesh "M"\n{\n    point3f[] points = [(0,0,0)]\n}\n'
    with pytest.raises(EmptyAssetError, match="no UsdSkel Skeleton"):
        rigbench.load(write(tmp_path, "mesh.usda", text))


def test_bad_skin_primvars_are_typed_errors(tmp_path):
    short = stage_text().replace("[0,1, 0,1, 0,1, 0,1, 0,1]", "[0,1, 0,1]")
    with pytest.raises(CorruptFileError, match="jointIndices has 4"):
        rigbench.load(write(tmp_path, "short.usda", short))
    far = stage_text().replace("[0,1, 0,1, 0,1, 0,1, 0,1]", "[0,1, 0,1, 7,1, 0,1, 0,1]")
    with pytest.raises(CorruptFileError, match="jointIndices value 7"):
        rigbench.load(write(tmp_path, "far.usda", far))


def test_rewritten_file_is_read_again_while_old_stage_is_alive(tmp_path):
    from pxr import Usd

    path = write(tmp_path, "same.usda", stage_text())
    held = Usd.Stage.Open(str(path))  # keeps the old layer in pxr's registry
    path.write_text(stage_text(joints=["A", "A/B", "A/B/C"]))
    (asset,) = rigbench.load(path)
    assert asset.skeleton.names == ("A", "A/B", "A/B/C")
    del held


# ---------------------------------------------------------------- bad input


def _cases(tmp: Path) -> list[Path]:
    text = write(tmp, "src.usda", stage_text())
    crate = to_crate(text, tmp / "src.usdc")
    usdz = to_usdz(crate, tmp / "src.usdz")
    rng = np.random.default_rng(0)
    cases = []
    for src in (text, crate, usdz):
        data = src.read_bytes()
        for k, cut in enumerate([1, 8, 16, 64, *np.linspace(100, len(data) - 10, 8).astype(int)]):
            p = tmp / f"cut{k}{src.suffix}"
            p.write_bytes(data[:cut])
            cases.append(p)
        for k, head in enumerate([b"", data[:16]]):
            p = tmp / f"random{k}{src.suffix}"
            p.write_bytes(head + rng.integers(0, 256, 3000, dtype=np.uint8).tobytes())
            cases.append(p)
    # A sound zip around a truncated crate layer.
    crate_cut = tmp / "inner.usdc"
    crate_cut.write_bytes(crate.read_bytes()[: len(crate.read_bytes()) // 2])
    import zipfile

    with zipfile.ZipFile(tmp / "cutinner.usdz", "w", zipfile.ZIP_STORED) as z:
        z.write(crate_cut, "inner.usdc")
    cases.append(tmp / "cutinner.usdz")
    return cases


def test_truncated_and_random_files_fail_typed_and_fast(tmp_path, capfd):
    for path in _cases(tmp_path):
        start = time.perf_counter()
        try:
            rigbench.load(path)
        except (CorruptFileError, UnsupportedFormatError, EmptyAssetError) as err:
            assert str(err).startswith(str(path)) and "\n" not in str(err)
        else:
            pytest.fail(f"{path.name} loaded")
        assert time.perf_counter() - start < 1.0, path.name
    out, err = capfd.readouterr()
    assert out == "" and err == "", "pxr diagnostics leaked to the terminal"


def test_wrong_magic_is_unsupported_format(tmp_path):
    for name, data in [("a.usdc", b"#usda 1.0\n"), ("a.usda", b"PXR-USDC" + bytes(80)), ("a.usdz", b"#usda 1.0\n"),
                       ("a.usd", b"glTF\x02\x00\x00\x00")]:
        path = tmp_path / name
        path.write_bytes(data)
        with pytest.raises(UnsupportedFormatError):
            rigbench.load(path)


def test_pxr_warnings_become_asset_warnings_not_stderr(tmp_path, capfd):
    # "Bone.001" is not a valid SdfPath: pxr warns while it builds its topology.
    text = stage_text(joints=["Hips", "Hips/Spine", "Bone.001"])
    (asset,) = rigbench.load(write(tmp_path, "warn.usda", text))
    assert capfd.readouterr().err == ""
    assert any(w.startswith("pxr reported 1 diagnostic(s)") and "Bone.001" in w for w in asset.warnings)
    assert asset.n_trees == 2  # "Bone.001" has no parent joint: a second root


def test_only_time_sampled_transform_uses_earliest_sample(tmp_path):
    # At default time a transform with samples only would read as the identity.
    sampled = "double3 xformOp:translate.timeSamples = {5: (10, 0, 0), 9: (70, 0, 0)}"
    text = stage_text().replace("double3 xformOp:translate = (10, 0, 0)", sampled)
    (asset,) = rigbench.load(write(tmp_path, "sampled.usda", text))
    np.testing.assert_allclose(asset.skeleton.joints, EXPECTED_JOINTS, atol=1e-12)


# ---------------------------------------------------------------- corpus


def _golden(rel: str) -> dict:
    for line in (CORPUS / "goldens.jsonl").read_text().splitlines():
        g = json.loads(line)
        if g["corpus_path"] == rel:
            return g
    raise KeyError(rel)


# The usd-wg conversions give each model's root a different turn about the
# vertical axis than the Khronos GLBs' node transforms do (the USD oracle in
# goldens.jsonl agrees with our reading): RiggedFigure 0, CesiumMan -90 and
# RiggedSimple 180 degrees. Up to that turn the bind poses are the same.
TWINS = [("RiggedSimple", 180), ("RiggedFigure", 0), ("CesiumMan", -90)]


@pytest.mark.parametrize(("name", "turn"), TWINS)
def test_usdz_joints_match_glb_twin(corpus, name, turn):
    (asset,) = rigbench.load(corpus / "usd-wg" / f"{name}.usdz")
    glb = _golden(f"khronos/{name}.glb")
    c, s = np.cos(np.radians(turn)), np.sin(np.radians(turn))
    turn_y = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    theirs = np.asarray(list(glb["joints"].values())) @ turn_y.T
    ours = asset.skeleton.joints
    assert len(ours) == len(theirs)
    extent = float(np.ptp(np.asarray(glb["mesh_bbox"]), axis=0).max())
    dist = np.linalg.norm(ours[:, None] - theirs[None], axis=2)
    assert dist.min(1).max() < 1e-5 * extent  # every joint has its twin
    assert sorted(dist.argmin(1).tolist()) == list(range(len(theirs)))  # one to one
    # Parents agree through the matching.
    names = list(glb["joints"])
    twin = dist.argmin(1)
    for k, p in enumerate(asset.skeleton.parents):
        expected = glb["parents"][names[twin[k]]]
        assert (None if p < 0 else names[twin[p]]) == expected


def test_corpus_usd_files_load_quickly(corpus):
    paths = sorted((corpus / "openusd").glob("*.usda")) + sorted((corpus / "usd-wg").glob("*.usdz"))
    rigbench.load(paths[0])  # pxr's import and plugin registration
    for path in paths:
        start = time.perf_counter()
        (asset,) = rigbench.load(path)
        assert time.perf_counter() - start < 1.0, path.name
        assert asset.format == "usd"


# ---------------------------------------------------------------- pure helpers


def test_fan_triangulate_and_degenerate_faces():
    tris, dropped = fan_triangulate(np.array([5, 2, 3]), np.array([0, 1, 2, 3, 4, 0, 1, 2, 3, 4]), 5, "m")
    assert tris.tolist() == [[0, 1, 2], [0, 2, 3], [0, 3, 4], [2, 3, 4]]
    assert dropped == 1
    with pytest.raises(CorruptFileError, match="sum to 4"):
        fan_triangulate(np.array([4]), np.array([0, 1, 2]), 3, "m")
    with pytest.raises(CorruptFileError, match="index 9"):
        fan_triangulate(np.array([3]), np.array([0, 1, 9]), 3, "m")


def test_constant_influences_apply_to_every_point():
    v, j, w, unknown = sparse_influences(np.array([1, 0]), np.array([0.5, 0.5]), 2, True, 3, np.array([4, -1]), "m")
    assert v.tolist() == [0, 1, 2] and j.tolist() == [4] * 3 and w.tolist() == [0.5] * 3
    assert unknown == 3  # joint 1 of the prim's order is not in the skeleton


def test_joint_parents_from_paths():
    parents, ordered = joint_parents(["A", "A/B", "A/B/C", "D/E", "A/F"], "s")
    assert parents.tolist() == [-1, 0, 1, -1, 0] and ordered
    with pytest.raises(LoadError, match="empty path"):
        joint_parents(["A", ""], "s")
