"""rigbench/curation/writers/fbx.py and fbx_encode.py: FBX 7400 binary and ASCII round trips,
the file's structure, compressed arrays and the saved pose."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest

import rigbench
from rigbench.formats.fbx.binary import parse_binary
from rigbench.formats.fbx.encode import Id, Node, ObjName, encode_ascii, encode_binary
from rigbench.formats.fbx.read import parse_document
from rigbench.formats.fbx.scene import build_scene, node_transform
from rigbench.formats.fbx.transform import local_matrices, world_matrices
from rigbench.formats.pose import pose_world

from . import assert_same_asset, random_asset, random_pose


@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_round_trip_over_random_assets(tmp_path, encoding):
    for seed in range(50):
        asset = random_asset(seed)
        pose = random_pose(seed, asset.skeleton.n_joints) if seed % 2 else None
        path = tmp_path / f"a{seed}.fbx"
        rigbench.save(asset, path, pose=pose, encoding=encoding)
        (loaded,) = rigbench.load(path)
        assert_same_asset(loaded, asset)
        assert loaded.format == "fbx"


@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_structure_is_what_the_sdk_writes(tmp_path, encoding):
    asset = random_asset(4, n_joints=12, n_vertices=100)
    path = tmp_path / "a.fbx"
    rigbench.save(asset, path, encoding=encoding)
    data = path.read_bytes()
    assert data.startswith(b"Kaydara FBX Binary  \x00\x1a\x00" if encoding == "binary" else b"; FBX 7.4.0 project file")
    doc = parse_document(data)
    assert doc.version == 7400 and doc.binary == (encoding == "binary")
    top = [n.name for n in doc.root.children]
    for name in ("FBXHeaderExtension", "GlobalSettings", "Documents", "References", "Definitions", "Objects",
                 "Connections"):
        assert name in top
    assert b"Takes" in data  # (the loader skips it unread)
    if encoding == "binary":
        assert top[1:4] == ["FileId", "CreationTime", "Creator"]
    scene = build_scene(doc)
    assert scene.settings["UpAxis"] == [1] and scene.settings["UnitScaleFactor"] == [100.0]
    kinds: dict[tuple[str, str], int] = {}
    for obj in scene.objects.values():
        kinds[(obj.cls, obj.subtype)] = kinds.get((obj.cls, obj.subtype), 0) + 1
    assert kinds == {("Model", "Mesh"): 1, ("Model", "LimbNode"): 12, ("NodeAttribute", "LimbNode"): 12,
                     ("Geometry", "Mesh"): 1, ("Deformer", "Skin"): 1, ("Deformer", "Cluster"): 12,
                     ("Pose", "BindPose"): 1}
    defs = doc.root.find("Definitions")
    counts = {ot.props[0]: ot.find("Count").props[0] for ot in defs.find_all("ObjectType")}
    assert counts["Model"] == 13 and counts["Deformer"] == 13 and defs.find("Count").props[0] == sum(counts.values())
    pose = next(o for o in scene.objects.values() if o.cls == "Pose")
    assert pose.node.find("NbPoseNodes").props[0] == 13 == len(list(pose.node.find_all("PoseNode")))
    geom = next(o for o in scene.objects.values() if o.cls == "Geometry")
    pvi = geom.node.child_array("PolygonVertexIndex", np.int64)
    assert len(pvi) == 3 * len(asset.faces) and (pvi[2::3] < 0).all() and (pvi[0::3] >= 0).all()


def test_binary_arrays_are_zlib_compressed_when_large(tmp_path):
    asset = random_asset(6, n_joints=20, n_vertices=300)
    path = tmp_path / "a.fbx"
    rigbench.save(asset, path)
    data = path.read_bytes()
    at = data.index(b"\x08Vertices") + 9
    code, count, encoding, nbytes = data[at:at + 1], *struct.unpack_from("<III", data, at + 1)
    assert (code, count, encoding) == (b"d", 3 * 300, 1)
    raw = zlib.decompress(data[at + 13:at + 13 + nbytes])
    np.testing.assert_array_equal(np.frombuffer(raw, "<f8").reshape(-1, 3), asset.vertices)
    # Small arrays (a cluster's 16-value matrices: 128 bytes) stay raw.
    at = data.index(b"\x06Matrix") + 7
    assert struct.unpack_from("<III", data, at + 1) == (16, 0, 128)


def test_saved_models_carry_the_pose_and_clusters_the_bind_pose(tmp_path):
    asset = random_asset(8, n_joints=50)
    pose = random_pose(8, 50)
    for encoding in ("binary", "ascii"):
        path = tmp_path / f"posed_{encoding}.fbx"
        rigbench.save(asset, path, pose=pose, encoding=encoding)
        scene = build_scene(parse_document(path.read_bytes()))
        models = [o for o in scene.objects.values() if o.cls == "Model"][1:]  # the mesh Model first
        nts = [node_transform(m) for m in models]
        local, rot = local_matrices(nts)
        world = world_matrices(local, asset.skeleton.parents, np.zeros(50, np.int64), np.ones((50, 3)), rot)
        expected = pose_world(asset.skeleton, pose)
        np.testing.assert_allclose(world, expected, atol=1e-9 * np.abs(expected).max())
        (loaded,) = rigbench.load(path)
        np.testing.assert_allclose(loaded.skeleton.joints, asset.skeleton.joints, rtol=0, atol=0)


def test_skeleton_without_mesh_keeps_its_bind_pose(tmp_path):
    from dataclasses import replace

    asset = random_asset(3, n_joints=10)
    bare = replace(asset, vertices=np.zeros((0, 3)), faces=np.zeros((0, 3), np.int32), skin=None)
    for suffix in (".fbx", ".glb", ".usda"):
        path = tmp_path / f"bare{suffix}"
        rigbench.save(bare, path, pose=random_pose(3, 10))
        (loaded,) = rigbench.load(path)
        assert len(loaded.vertices) == 0
        extent = np.ptp(asset.skeleton.joints, axis=0).max()
        assert np.abs(loaded.skeleton.joints - asset.skeleton.joints).max() <= 1e-6 * extent


def test_encoders_spell_every_property_type():
    node = Node("Objects", [], [
        Node("Model", [Id(2**40), ObjName("Model", 'say "hi"'), "LimbNode", 7, 1.5, True, b"\x01\x02"]),
        Node("A", [np.arange(3, dtype=np.int32)]), Node("B", [np.array([0.1, 1e-300])]),
        Node("Empty"),
    ])
    tree = parse_binary(encode_binary([node]), lazy=False).root.find("Objects")
    m = tree.find("Model").props
    assert m == [2**40, 'Model::say "hi"', "LimbNode", 7, 1.5, True, b"\x01\x02"]
    np.testing.assert_array_equal(tree.find("A").array(np.int64), [0, 1, 2])
    np.testing.assert_array_equal(tree.find("B").array(), [0.1, 1e-300])
    text = encode_ascii([Node("Objects", [], node.children[:3]), Node("Connections")])
    ascii_tree = parse_document(b"; FBX 7.4.0 project file\n" + text).root.find("Objects")
    assert ascii_tree.find("Model").props[:5] == [2**40, 'Model::say "hi"', "LimbNode", 7, 1.5]
    np.testing.assert_array_equal(ascii_tree.find("B").array(), [0.1, 1e-300])
    with pytest.raises(TypeError):
        encode_binary([Node("X", [object()])])
