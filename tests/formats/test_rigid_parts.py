"""Rigid parts: meshes parented to a bone with no skin load with weight 1 on that bone (flag ``rigid_parts``).

Each format gets a file with two meshes hung on two joints and its skinned
twin (the same meshes skinned with weight 1 to the same joints): both must
load to the same joints, vertices and weights. Mixed files keep both kinds.
"""

from __future__ import annotations

import numpy as np

import rigbench
from rigbench.formats.fbx import write as fbx_write
from rigbench.formats.fbx.encode import Id, Node, ObjName, encode_binary
from rigbench.skeleton import RiggedAsset, Skeleton, SkinWeights
from tests.formats.test_gltf import Gltf, translate

ARM = np.array([[-0.2, 0.0, 0.0], [0.2, 0.0, 0.0], [0.2, 1.0, 0.0], [-0.2, 1.0, 0.0]])
FACES = np.array([[0, 1, 2], [0, 2, 3]])
JOINTS = np.array([[0.0, 0.5, 0.0], [0.0, 1.5, 0.0]])  # hip, then knee one unit above


def dense(asset: RiggedAsset) -> np.ndarray:
    w = np.zeros((len(asset.vertices), asset.skeleton.n_joints))
    np.add.at(w, (asset.skin.vertex, asset.skin.joint), asset.skin.weight)
    return w


def assert_twins(rigid: RiggedAsset, skinned: RiggedAsset) -> None:
    assert rigid.skeleton.names == skinned.skeleton.names
    np.testing.assert_allclose(rigid.skeleton.joints, skinned.skeleton.joints, atol=1e-9)
    np.testing.assert_array_equal(rigid.skeleton.parents, skinned.skeleton.parents)
    np.testing.assert_allclose(rigid.vertices, skinned.vertices, atol=1e-9)
    np.testing.assert_array_equal(rigid.faces, skinned.faces)
    np.testing.assert_array_equal(dense(rigid), dense(skinned))
    assert any(w.startswith("rigid_parts: 2 ") for w in rigid.warnings), rigid.warnings
    assert not any(w.startswith("rigid_parts") for w in skinned.warnings)


# ---------------------------------------------------------------- glTF


def mesh(g: Gltf, positions, joints=None) -> int:
    attrs = {"POSITION": g.accessor(positions, 5126, "VEC3")}
    if joints is not None:
        attrs["JOINTS_0"] = g.accessor(np.pad(np.asarray(joints)[:, None], ((0, 0), (0, 3))), 5123, "VEC4")
        attrs["WEIGHTS_0"] = g.accessor(np.tile([1.0, 0, 0, 0], (len(positions), 1)), 5126, "VEC4")
    indices = g.accessor(FACES.ravel(), 5125, "SCALAR")
    g.doc["meshes"].append({"primitives": [{"attributes": attrs, "indices": indices}]})
    return len(g.doc["meshes"]) - 1


def gltf_rigid() -> Gltf:
    """hip -> knee, each carrying one arm mesh node; no skin."""
    g = Gltf()
    g.node(name="hip", translation=list(JOINTS[0]), children=[1, 2])
    g.node(name="knee", translation=[0, 1, 0], children=[3])
    g.node(name="thigh_part", mesh=mesh(g, ARM))
    g.node(name="shin_part", mesh=mesh(g, ARM))
    g.doc["scenes"][0]["nodes"] = [0]
    return g


def gltf_skinned() -> Gltf:
    """The twin: the same two arms in world space, skinned with weight 1 to hip and knee."""
    g = Gltf()
    g.node(name="hip", translation=list(JOINTS[0]), children=[1])
    g.node(name="knee", translation=[0, 1, 0])
    both = np.vstack([ARM + JOINTS[0], ARM + JOINTS[1]])
    attrs = {"POSITION": g.accessor(both, 5126, "VEC3"),
             "JOINTS_0": g.accessor(np.pad(np.repeat([0, 1], 4)[:, None], ((0, 0), (0, 3))), 5123, "VEC4"),
             "WEIGHTS_0": g.accessor(np.tile([1.0, 0, 0, 0], (8, 1)), 5126, "VEC4")}
    faces = np.vstack([FACES, FACES + 4])
    indices = g.accessor(faces.ravel(), 5125, "SCALAR")
    g.doc["meshes"].append({"primitives": [{"attributes": attrs, "indices": indices}]})
    skin = g.skin([0, 1], np.stack([np.linalg.inv(translate(*JOINTS[0])), np.linalg.inv(translate(*JOINTS[1]))]))
    g.node(name="body", mesh=0, skin=skin)
    g.doc["scenes"][0]["nodes"] = [0, 2]
    return g


def test_gltf_rigid_parts_load_like_their_skinned_twin(tmp_path):
    rigid = rigbench.load(gltf_rigid().write_glb(tmp_path / "rigid.glb"))[0]
    skinned = rigbench.load(gltf_skinned().write_glb(tmp_path / "skinned.glb"))[0]
    assert_twins(rigid, skinned)


def test_gltf_rigid_parts_of_a_skinned_file_follow_the_bind_pose(tmp_path):
    # Mixed: the skinned twin plus a prop hung on the knee, the scene posed (knee turned):
    # the prop is carried back to the knee's bind pose like the skinned mesh.
    g = gltf_skinned()
    g.doc["nodes"][1]["rotation"] = [0, 0, 0.7071068, 0.7071068]
    g.doc["nodes"][1]["children"] = [3]
    g.node(name="prop", mesh=mesh(g, ARM))
    asset = rigbench.load(g.write_glb(tmp_path / "mixed.glb"))[0]
    assert len(asset.vertices) == 12
    np.testing.assert_allclose(asset.vertices[8:], ARM + JOINTS[1], atol=1e-6)
    w = dense(asset)
    assert w[:4, 0].tolist() == [1] * 4 and w[4:, 1].tolist() == [1] * 8
    assert any(x.startswith("rigid_parts: 1 ") for x in asset.warnings)


def test_gltf_top_level_mesh_without_skin_is_still_no_skin(tmp_path):
    g = Gltf()
    g.node(name="lonely", mesh=mesh(g, ARM))
    g.doc["scenes"][0]["nodes"] = [0]
    try:
        rigbench.load(g.write_glb(tmp_path / "lonely.glb"))
    except rigbench.RigbenchError as err:
        assert err.code == "no_skin" or "no skin" in str(err)
    else:
        raise AssertionError("a mesh with no bone loaded as an asset")


# ---------------------------------------------------------------- FBX


def twin_asset() -> RiggedAsset:
    sk = Skeleton.from_parents(JOINTS, np.array([-1, 0]), ["hip", "knee"])
    verts = np.vstack([ARM + JOINTS[0], ARM + JOINTS[1]])
    skin = SkinWeights(np.arange(8), np.repeat([0, 1], 4), np.ones(8, np.float32))
    return RiggedAsset("x", "x", "fbx", verts, np.vstack([FACES, FACES + 4]), sk, skin)


def fbx_rigid_bytes() -> bytes:
    """The FBX writer's scene of the twin with the skin taken out and one mesh Model under each bone."""
    asset = twin_asset()
    objects, conns, counts = fbx_write._scene(asset, np.tile(np.eye(3), (2, 1, 1)))
    bones = {o.props[1].name: o.props[0] for o in objects if o.name == "Model" and o.props[2] == "LimbNode"}
    keep_kinds = {"Model": {"LimbNode"}, "NodeAttribute": {"LimbNode"}}
    dropped = {o.props[0] for o in objects if o.name in ("Geometry", "Deformer", "Pose")
               or (o.name in keep_kinds and o.props[2] not in keep_kinds[o.name])}
    objects = [o for o in objects if o.props[0] not in dropped]
    conns = [c for c in conns if c.props[1] not in dropped and c.props[2] not in dropped]
    for k, bone in enumerate(["hip", "knee"]):
        model_id, geom_id = Id(5_000_000 + 2 * k), Id(5_000_001 + 2 * k)
        objects.append(fbx_write._model(model_id, f"part{k}", "Mesh", (0, 0, 0), (0, 0, 0)))
        geom = Node("Geometry", [geom_id, ObjName("Geometry", f"part{k}"), "Mesh"])
        geom.add("Vertices", ARM.reshape(-1).astype(np.float64))  # bone-local: bones are unrotated
        pvi = FACES.astype(np.int32).copy()
        pvi[:, 2] = ~pvi[:, 2]
        geom.add("PolygonVertexIndex", pvi.reshape(-1))
        objects.append(geom)
        conns.append(Node("C", ["OO", geom_id, model_id]))
        conns.append(Node("C", ["OO", model_id, bones[bone]]))
    counts.update(Model=4, Geometry=2, Deformer=0, Pose=0)
    top = [*fbx_write._header(True), fbx_write._definitions(counts), Node("Objects", [], objects),
           Node("Connections", [], conns), Node("Takes", [], [Node("Current", [""])])]
    return encode_binary(top)


def test_fbx_rigid_parts_load_like_their_skinned_twin(tmp_path):
    (tmp_path / "skinned.fbx").write_bytes(fbx_write.encode(twin_asset(), np.tile(np.eye(3), (2, 1, 1))))
    (tmp_path / "rigid.fbx").write_bytes(fbx_rigid_bytes())
    skinned = rigbench.load(tmp_path / "skinned.fbx")[0]
    rigid = rigbench.load(tmp_path / "rigid.fbx")[0]
    assert_twins(rigid, skinned)
