import numpy as np
import pytest

import rigbench
from rigbench.errors import CorruptFileError, CyclicHierarchyError, EmptyAssetError, InvalidSkeletonError
from rigbench.formats.rignet import save_rignet
from rigbench.skeleton import RiggedAsset, Skeleton, SkinWeights
from rigbench.synth.sample import sample_asset


def random_asset(rng, n_joints=30, n_verts=200):
    parents = np.array([-1] + [int(rng.integers(0, k)) for k in range(1, n_joints)])
    joints = rng.normal(size=(n_joints, 3)) * rng.uniform(0.01, 100)
    names = [f"j {k}" if k % 7 == 3 else f"joint_{k}" for k in range(n_joints)]  # some with spaces
    verts = rng.normal(size=(n_verts, 3))
    faces = rng.integers(0, n_verts, size=(n_verts, 3))
    v = np.repeat(np.arange(n_verts), 2)
    j = rng.integers(0, n_joints, size=2 * n_verts)
    w = rng.uniform(0.1, 1, size=2 * n_verts)
    return RiggedAsset("x", "x", "rignet", verts, faces, Skeleton(joints, parents, names),
                       skin=SkinWeights(v, j, w))


@pytest.mark.parametrize("seed", range(5))
def test_round_trip_exact(tmp_path, seed):
    asset = random_asset(np.random.default_rng(seed))
    obj, rig = save_rignet(asset, tmp_path / f"a{seed}.obj")
    assert rig.name == f"a{seed}_rig.txt"
    for entry in (obj, rig):
        (back,) = rigbench.load(entry)
        assert back.format == "rignet"
        assert back.skeleton.parents.tolist() == asset.skeleton.parents.tolist()
        assert [n.replace(" ", "_") for n in asset.skeleton.names] == list(back.skeleton.names)
        assert np.abs(back.skeleton.joints - asset.skeleton.joints).max() <= 1e-6 * np.abs(asset.skeleton.joints).max()
        assert np.array_equal(back.vertices, asset.vertices)
        assert np.array_equal(back.faces, asset.faces)
        # Weights: same dense matrix (repeated pairs summed on both sides).
        n = len(asset.vertices), asset.skeleton.n_joints
        assert np.allclose(back.skin.dense(*n), asset.skin.dense(*n), atol=1e-6)
    ids = {rigbench.load(obj)[0].asset_id, rigbench.load(rig)[0].asset_id}
    assert len(ids) == 1  # both files name the same asset


def test_duplicate_names_made_unique(tmp_path):
    a = sample_asset()
    sk = Skeleton(a.skeleton.joints, a.skeleton.parents, ["bone"] * a.skeleton.n_joints)
    obj, _ = save_rignet(RiggedAsset("s", "s", "rignet", a.vertices, a.faces, sk, skin=a.skin), tmp_path / "d.obj")
    names = rigbench.load(obj)[0].skeleton.names
    assert len(set(names)) == len(names) and names[:3] == ("bone", "bone_1", "bone_2")


def write(tmp_path, rig, obj="v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"):
    (tmp_path / "m.obj").write_text(obj)
    (tmp_path / "m_rig.txt").write_text(rig)
    return tmp_path / "m_rig.txt"


def test_forest_is_joined_and_flagged(tmp_path):
    path = write(tmp_path, "joints a 0 0 0\njoints b 0 1 0\njoints c 2 0 0\nroot a\nhier a b\n")
    (asset,) = rigbench.load(path)
    assert asset.n_trees == 2
    assert asset.skeleton.names[0] == "__root__"
    assert any("2 joint trees" in w for w in asset.warnings)


@pytest.mark.parametrize(
    "rig, error, needle",
    [
        ("joints a 0 0 0\njoints b 0 1 0\nhier a b\nhier b a\n", CyclicHierarchyError, "cycle"),
        ("joints a 0 0 0\njoints a 0 1 0\n", InvalidSkeletonError, "duplicate joint name"),
        ("joints a 0 0 0\nhier a zz\n", CorruptFileError, "unknown joint 'zz'"),
        ("joints a 0 0 0\nskin 9 a 1\n", CorruptFileError, "skin vertex 9 out of range"),
        ("joints a 0 0 nan_x\n", CorruptFileError, "bad rig file"),
        ("joints a 0 0 nan\n", InvalidSkeletonError, "non-finite"),
        ("bogus line\n", CorruptFileError, "unknown record 'bogus'"),
        ("\n", EmptyAssetError, "no joints"),
    ],
)
def test_bad_rig_files(tmp_path, rig, error, needle):
    path = write(tmp_path, rig)
    with pytest.raises(error, match=needle) as info:
        rigbench.load(path)
    assert str(path) in str(info.value)


def test_bad_obj_and_missing_rig(tmp_path):
    path = write(tmp_path, "joints a 0 0 0\n", obj="v 0 0 0\nf 1 2 3\n")
    with pytest.raises(CorruptFileError, match=r"m\.obj: bad OBJ"):
        rigbench.load(path)
    (tmp_path / "lonely.obj").write_text("v 0 0 0\n")
    with pytest.raises(EmptyAssetError, match=r"no rig file lonely_rig\.txt"):
        rigbench.load(tmp_path / "lonely.obj")
    (tmp_path / "bin_rig.txt").write_bytes(b"\x00\x01\xff")
    with pytest.raises(CorruptFileError, match="binary data"):
        rigbench.load(tmp_path / "bin_rig.txt")


def test_rig_without_obj_is_skeleton_only(tmp_path):
    (tmp_path / "s_rig.txt").write_text("joints a 0 0 0\njoints b 0 1 0\nroot a\nhier a b\nskin 0 a 1\n")
    (asset,) = rigbench.load(tmp_path / "s_rig.txt")
    assert len(asset.vertices) == 0 and asset.skin is None
    assert "skeleton only" in asset.warnings[0]
