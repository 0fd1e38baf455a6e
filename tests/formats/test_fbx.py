"""The FBX loader (rigbench/curation/loaders/fbx.py) on the shared corpus and on broken copies of it."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

import rigbench
from rigbench.constants import TOL
from rigbench.errors import CorruptFileError, CyclicHierarchyError, LoadError, NonFiniteError, UnsupportedFormatError
from tests.conftest import CORPUS, goldens

SAUSAGE = "ufbx/maya_game_sausage_7500_ascii.fbx"


def golden(rel: str) -> dict:
    return next(g for g in goldens() if g["corpus_path"] == rel)


def load(rel: str) -> rigbench.RiggedAsset:
    (asset,) = rigbench.load(CORPUS / rel)
    return asset


def joint(asset: rigbench.RiggedAsset, name: str) -> np.ndarray:
    return asset.skeleton.joints[asset.skeleton.names.index(name)]


def assert_matches_golden(asset: rigbench.RiggedAsset, rel: str, atol: float) -> None:
    g = golden(rel)
    for name, pos in g["joints"].items():
        np.testing.assert_allclose(joint(asset, name), pos, atol=atol, err_msg=name)


def test_blender_binary_joints_match_golden(corpus):
    rel = "quaternius-fbx/Fish_Pack_Animated_-_Apr_2018/Fish1.fbx"
    a = load(rel)
    assert a.format == "fbx" and a.skeleton.n_joints >= 8
    assert_matches_golden(a, rel, atol=1e-6)
    # Bone.001_end has no cluster: placed from its local transform under Bone.001.
    assert "Bone.001_end" in a.skeleton.names
    lo, hi = np.asarray(golden(rel)["mesh_bbox"])
    np.testing.assert_allclose(a.vertices.min(0), lo, atol=1e-5)
    np.testing.assert_allclose(a.vertices.max(0), hi, atol=1e-5)


@pytest.mark.parametrize("rel", ["ufbx/max_transformed_skin_6100_ascii.fbx",
                                 "ufbx/max_transformed_skin_7500_binary.fbx"])
def test_z_up_centimetre_file_is_converted(corpus, rel):
    a = load(rel)
    assert any("Z-up" in w for w in a.warnings)
    # TransformLink of Bone001 is at (-25.41, -19.31, 1.51) cm in 3ds Max's Z-up frame.
    np.testing.assert_allclose(joint(a, "Bone001"), [-0.254116, 0.0151082, 0.193058], atol=1e-6)
    assert_matches_golden(a, rel, atol=1e-6)
    # Geometric transform of the mesh node applied: bbox as the golden's.
    lo, hi = np.asarray(golden(rel)["mesh_bbox"])
    np.testing.assert_allclose(a.vertices.min(0), lo, atol=1e-6)
    np.testing.assert_allclose(a.vertices.max(0), hi, atol=1e-6)


def test_unit_scale_factor_metres(corpus):
    a = load("ufbx/blender_279_sausage_7400_binary.fbx")  # UnitScaleFactor 100: 1 unit = 1 m
    assert any("100 cm per unit" in w for w in a.warnings)
    np.testing.assert_allclose(joint(a, "Middle"), [0, 1.9, 0], atol=1e-5)


@pytest.mark.parametrize("rel", [SAUSAGE, "ufbx/maya_game_sausage_7500_binary.fbx",
                                 "ufbx/maya_game_sausage_6100_ascii.fbx", "ufbx/maya_game_sausage_6100_binary.fbx"])
def test_sausage_every_encoding(corpus, rel):
    a = load(rel)
    assert a.vertices.shape == (24, 3)
    assert a.faces.shape == (44, 3)  # 22 quads, fan-triangulated
    assert a.skeleton.names == ("joint1", "joint2", "joint3", "joint4")
    assert a.skeleton.parents.tolist() == [-1, 0, 1, 2]
    assert_matches_golden(a, rel, atol=1e-9)
    # joint4 has no cluster: 1.0737 cm along joint3's bind X axis (which points up).
    np.testing.assert_allclose(joint(a, "joint4"), [0, 0.0215431 + 0.0107370, 0], atol=1e-6)
    sums = a.skin.per_vertex_sum(len(a.vertices))
    np.testing.assert_allclose(sums, 1.0, atol=1e-6)
    # The joint3 cluster's vertices (Indexes 2,3,4,5,20..23) map to joint3 in the final order.
    names = {int(v): a.skeleton.names[j] for v, j in zip(a.skin.vertex, a.skin.joint)}
    assert {names[v] for v in (2, 3, 4, 5, 20, 21, 22, 23)} == {"joint3"}
    # Mesh node scale 1.2333 in Y at bind: the top of the mesh at 2.716 * 1.2333 cm.
    assert a.vertices[:, 1].max() == pytest.approx(0.0335006, abs=1e-6)


def test_weights_sum_to_one(corpus):
    a = load("quaternius-fbx/Woman_Animated_-_Dec_2017/Animated_Woman.fbx")
    sums = a.skin.per_vertex_sum(len(a.vertices))
    assert len(sums) == 954 and np.abs(sums - 1).max() <= TOL.weight_sum


def test_weights_kept_as_written(corpus):
    # Blender writes raw vertex-group weights: Fish1 puts every vertex in Root
    # at 1.0 and more groups on top. The loader reports them; filters judge.
    a = load("quaternius-fbx/Fish_Pack_Animated_-_Apr_2018/Fish1.fbx")
    sums = a.skin.per_vertex_sum(len(a.vertices))
    assert sums.max() == pytest.approx(2.0, abs=1e-3)


def test_several_trees_joined_under_common_ancestor(corpus):
    rel = "quaternius-fbx/Animal_Pack_Vol.2_-_Jul_2017/Dog.fbx"
    a = load(rel)
    assert a.n_trees == 5
    assert a.skeleton.names[0] == "DogArmature" and a.skeleton.parents[0] == -1
    assert any("5 bone trees joined under 'DogArmature'" in w for w in a.warnings)
    assert_matches_golden(a, rel, atol=1e-5)


def test_namespaced_names_kept(corpus):
    a = load("ufbx/maya_slime_7500_binary.fbx")
    assert a.skeleton.names[0] == "Slime_002:bnd_bottom"
    assert any("1 unskinned meshes left out" in w for w in a.warnings)


def test_inherit_modes_and_pivots(corpus):
    for rel in ("ufbx/maya_mixed_inherit_mode_7700_ascii.fbx", "ufbx/maya_advanced_skinned_pivot_7700_ascii.fbx"):
        assert_matches_golden(load(rel), rel, atol=1e-7)


def test_fbx_5000(corpus):
    rel = "ufbx/max7_skin_5000_binary.fbx"
    a = load(rel)
    assert a.skeleton.names == ("Bone01", "Bone02", "Bone03", "Bone04")
    assert_matches_golden(a, rel, atol=1e-6)
    assert a.faces.shape == (576, 3)


def test_no_skin_falls_back_to_rest_pose(corpus):
    a = load("ufbx/maya_character_7500_ascii.fbx")
    b = load("ufbx/maya_character_6100_binary.fbx")
    assert a.vertices.shape == (0, 3) and a.faces.shape == (0, 3) and a.skin is None
    assert any("rest pose" in w for w in a.warnings)
    assert any("vertices empty" in w for w in a.warnings)
    assert a.skeleton.n_joints == 62 and a.skeleton.names[0] == "Character1_Hips"
    # The same character saved by another writer and encoding: the same rest pose.
    assert a.skeleton.names == b.skeleton.names
    np.testing.assert_allclose(a.skeleton.joints, b.skeleton.joints, atol=1e-6)


def test_instanced_skin_used_once(corpus):
    a = load("ufbx/maya_instanced_skin_7700_binary.fbx")
    assert a.vertices.shape == (20, 3)
    assert any("instanced by 2 models" in w for w in a.warnings)
    # Bind from the clusters: joint1's TransformLink is at (4, -2, 0) cm.
    np.testing.assert_allclose(joint(a, "joint1"), [0.04, -0.02, 0], atol=1e-9)


def test_broken_cluster_dropped_with_warning(corpus):
    a = load("ufbx/synthetic_broken_cluster_7500_ascii.fbx")
    assert any("links no bone" in w for w in a.warnings)
    sums = a.skin.per_vertex_sum(len(a.vertices))
    assert (sums[12:20] == 0).all() and np.allclose(np.delete(sums, range(12, 20)), 1)


def test_mesh_frame_disagreement_reported(corpus):
    a = load("ufbx/blender_279_sausage_6100_ascii.fbx")
    assert any("cluster bind frame differs" in w for w in a.warnings)


def test_global_settings_mutations(corpus, tmp_path):
    base = load(SAUSAGE)
    a = rigbench.load(_mutate(tmp_path, 'P: "UnitScaleFactor", "double", "Number", "",1',
                              'P: "UnitScaleFactor", "double", "Number", "",100'))[0]
    np.testing.assert_allclose(a.skeleton.joints, base.skeleton.joints * 100, atol=1e-9)
    b = rigbench.load(_mutate(tmp_path, 'P: "CoordAxisSign", "int", "Integer", "",1',
                              'P: "CoordAxisSign", "int", "Integer", "",-1'))[0]
    assert any("left-handed" in w for w in b.warnings)
    np.testing.assert_allclose(b.vertices, base.vertices * [-1, 1, 1], atol=1e-12)
    np.testing.assert_array_equal(b.faces, base.faces[:, ::-1])


# -- bad input ---------------------------------------------------------------

def _mutate(tmp_path: Path, old: str, new: str) -> Path:
    text = (CORPUS / SAUSAGE).read_text()
    assert old in text
    p = tmp_path / "bad.fbx"
    p.write_text(text.replace(old, new, 1))
    return p


@pytest.mark.parametrize("old,new,error,words", [
    ('C: "OO",2519950487616,2519914550608', 'C: "OO",123456789,2519914550608', CorruptFileError,
     "missing node 123456789"),
    ('C: "OO",2519924281408,0', 'C: "OO",2519924281408,2519866011712', CyclicHierarchyError, "cyclic parent"),
    ("a: 12,13,14,15,16,17,18,19", "a: 12,13,14,15,16,17,18,99", CorruptFileError, "weights vertex 99"),
    ("a: 21,22,3,-3,", "a: 21,22,3,-31,", CorruptFileError, "indexes vertex 30"),
    ("a: 6.12323399573677e-17,1,0,0,-1,6.12323399573677e-17,0,0,0,-0,1,0,-0,1,0,1",
     "a: nan,1,0,0,-1,6.12323399573677e-17,0,0,0,-0,1,0,-0,1,0,1", NonFiniteError, "TransformLink"),
    ('"A",1.07370048859635,0,0', '"A",nan,0,0', NonFiniteError, "'joint4'"),
    ("Indexes: *8 {\n\t\t\ta: 2,3,4,5,20,21,22,23", "Indexes: *7 {\n\t\t\ta: 2,3,4,5,20,21,22",
     CorruptFileError, "7 indexes but 8 weights"),
])
def test_inconsistent_file_raises_typed_error(corpus, tmp_path, old, new, error, words):
    with pytest.raises(error) as info:
        rigbench.load(_mutate(tmp_path, old, new))
    message = str(info.value)
    assert words in message and "\n" not in message and "bad.fbx" in message


@pytest.mark.parametrize("rel", ["ufbx/maya_game_sausage_7500_binary.fbx", SAUSAGE,
                                 "quaternius-fbx/Fish_Pack_Animated_-_Apr_2018/Fish1.fbx"])
def test_truncated_files_fail_fast(corpus, tmp_path, rel):
    data = (CORPUS / rel).read_bytes()
    for k, cut in enumerate(np.linspace(1, len(data) - 1, 10).astype(int)):
        p = tmp_path / f"cut{k}.fbx"
        p.write_bytes(data[:cut])
        start = time.perf_counter()
        try:
            rigbench.load(p)
        except LoadError as err:
            assert "\n" not in str(err)
        else:  # a cut in the trailing footer may leave a complete scene
            assert cut > 0.9 * len(data), f"cut at {cut}/{len(data)} loaded"
        assert time.perf_counter() - start < 1.0


def test_garbage_is_not_fbx(tmp_path):
    p = tmp_path / "noise.fbx"
    p.write_bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    with pytest.raises(UnsupportedFormatError):
        rigbench.load(p)
    p.write_bytes(b"Kaydara FBX Binary  \x00\x1a\x00" + bytes(10))
    with pytest.raises(CorruptFileError):
        rigbench.load(p)
