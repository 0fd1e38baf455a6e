"""Tests of the glTF loader on hand-built files (exact expected values) and the corpus."""

from __future__ import annotations

import base64
import json
import struct
import time
from pathlib import Path

import numpy as np
import pytest

import rigbench
from rigbench.constants import TOL
from rigbench.errors import (
    CorruptFileError,
    EmptyAssetError,
    LoadError,
    UnsupportedFeatureError,
    UnsupportedFormatError,
)
from rigbench.formats.gltf.mesh import triangles

# ---------------------------------------------------------------- builders


class Gltf:
    """A tiny glTF writer: arrays go into one buffer, JSON is assembled by hand."""

    def __init__(self) -> None:
        self.bin = bytearray()
        self.doc: dict = {"asset": {"version": "2.0"}, "nodes": [], "meshes": [], "skins": [],
                          "accessors": [], "bufferViews": [], "scenes": [{"nodes": [0]}]}

    def view(self, raw: bytes) -> int:
        self.bin.extend(b"\0" * (-len(self.bin) % 4))
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": len(self.bin), "byteLength": len(raw)})
        self.bin.extend(raw)
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, array, ctype: int, kind: str, **extra) -> int:
        dtype = {5121: "u1", 5123: "<u2", 5125: "<u4", 5126: "<f4"}[ctype]
        a = np.asarray(array).astype(dtype)
        if kind == "MAT4":  # glTF stores matrices column-major
            a = a.transpose(0, 2, 1)
        count = len(a)
        acc = {"bufferView": self.view(a.tobytes()), "componentType": ctype, "count": count, "type": kind}
        self.doc["accessors"].append({**acc, **extra})
        return len(self.doc["accessors"]) - 1

    def node(self, **fields) -> int:
        self.doc["nodes"].append(fields)
        return len(self.doc["nodes"]) - 1

    def skinned_mesh(self, positions, joints, weights, faces, ctype_w: int = 5126, **extra) -> int:
        attrs = {
            "POSITION": self.accessor(positions, 5126, "VEC3"),
            "JOINTS_0": self.accessor(joints, 5123, "VEC4"),
            "WEIGHTS_0": self.accessor(weights, ctype_w, "VEC4", **({"normalized": True} if ctype_w != 5126 else {})),
        }
        attrs.update(extra)
        prim = {"attributes": attrs, "indices": self.accessor(np.ravel(faces), 5125, "SCALAR")}
        self.doc["meshes"].append({"primitives": [prim]})
        return len(self.doc["meshes"]) - 1

    def skin(self, joints: list[int], ibms=None) -> int:
        skin = {"joints": joints}
        if ibms is not None:
            skin["inverseBindMatrices"] = self.accessor(ibms, 5126, "MAT4")
        self.doc["skins"].append(skin)
        return len(self.doc["skins"]) - 1

    def gltf_json(self) -> dict:
        uri = "data:application/octet-stream;base64," + base64.b64encode(bytes(self.bin)).decode()
        return {**self.doc, "buffers": [{"byteLength": len(self.bin), "uri": uri}]}

    def write_gltf(self, path: Path) -> Path:
        path.write_text(json.dumps(self.gltf_json()))
        return path

    def write_glb(self, path: Path) -> Path:
        doc = {**self.doc, "buffers": [{"byteLength": len(self.bin)}]}
        path.write_bytes(glb_bytes(doc, bytes(self.bin)))
        return path


def glb_bytes(doc: dict, binary: bytes) -> bytes:
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    binary += b"\0" * (-len(binary) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(binary), 0x004E4942) + binary
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


def split_glb(data: bytes) -> tuple[dict, bytes]:
    n = struct.unpack_from("<I", data, 12)[0]
    m = struct.unpack_from("<I", data, 20 + n)[0]
    return json.loads(data[20 : 20 + n]), data[28 + n : 28 + n + m]


def translate(x: float, y: float, z: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = x, y, z
    return m


QUAD = np.array([[-0.2, 0.0, 0.0], [0.2, 0.0, 0.0], [0.2, 1.0, 0.0], [-0.2, 1.0, 0.0]])
QUAD_FACES = [[0, 1, 2], [0, 2, 3]]
QUAD_JOINTS = [[0, 0, 0, 0], [0, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0]]
QUAD_WEIGHTS = [[1, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0]]


def two_joint(mesh_node: dict, ibms, posed: bool = False, weights=QUAD_WEIGHTS, **mesh_kw) -> Gltf:
    """Root node 0 = joint 'hip' at the origin, child 'knee' one unit up, mesh node 2."""
    g = Gltf()
    g.node(name="hip", children=[1])
    g.node(name="knee", translation=[0, 1, 0], **({"rotation": [0, 0, 0.7071068, 0.7071068]} if posed else {}))
    g.doc["scenes"][0]["nodes"] = [0, 2]
    mesh = g.skinned_mesh(QUAD, QUAD_JOINTS, weights, QUAD_FACES, **mesh_kw)
    skin = g.skin([0, 1], ibms)
    g.node(name="body", mesh=mesh, skin=skin, **mesh_node)
    return g


def load_one(path: Path) -> rigbench.RiggedAsset:
    t = time.perf_counter()
    assets = rigbench.load(path)
    assert time.perf_counter() - t < 1.0
    assert len(assets) == 1
    return assets[0]


def joints_by_name(asset: rigbench.RiggedAsset) -> dict[str, np.ndarray]:
    return dict(zip(asset.skeleton.names, asset.skeleton.joints))


# -------------------------------------------------------------- bind pose


def test_mesh_node_transform_places_bind_frame(tmp_path):
    # IBMs put the knee at y = 0.5 in the mesh-data frame; the mesh node
    # (translate x 5, scale 2) maps that frame to the scene: knee (5, 1, 0).
    ibms = [np.eye(4), translate(0, -0.5, 0)]
    g = two_joint({"translation": [5, 0, 0], "scale": [2, 2, 2]}, ibms)
    a = load_one(g.write_gltf(tmp_path / "a.gltf"))
    j = joints_by_name(a)
    np.testing.assert_allclose(j["hip"], [5, 0, 0], atol=1e-6)
    np.testing.assert_allclose(j["knee"], [5, 1, 0], atol=1e-6)
    np.testing.assert_allclose(a.vertices[2], [5.4, 2, 0], atol=1e-6)
    assert a.skeleton.parents.tolist() == [-1, 0]
    assert any("mesh node's world transform" in w for w in a.warnings)


def test_ibms_in_scene_space_ignore_mesh_node(tmp_path):
    # IBMs are the inverse current world matrices (saved in bind pose, scene
    # space); the mesh node's transform must then be left out.
    ibms = [np.eye(4), translate(0, -1, 0)]
    g = two_joint({"translation": [5, 0, 0], "scale": [2, 2, 2]}, ibms)
    a = load_one(g.write_glb(tmp_path / "a.glb"))
    j = joints_by_name(a)
    np.testing.assert_allclose(j["knee"], [0, 1, 0], atol=1e-6)
    np.testing.assert_allclose(a.vertices[2], [0.2, 1, 0], atol=1e-6)
    assert any("ignored" in w for w in a.warnings)


def test_posed_file_gives_bind_not_current_pose(tmp_path):
    # The knee is rotated 90 degrees in the scene, and a child 'foot' one unit
    # along it is at (-1, 1, 0) now but at (0, 2, 0) in the bind pose.
    g = two_joint({}, [np.eye(4), translate(0, -1, 0), translate(0, -2, 0)], posed=True)
    g.doc["nodes"][1]["children"] = [g.node(name="foot", translation=[0, 1, 0])]
    g.doc["skins"][0]["joints"] = [0, 1, 3]
    a = load_one(g.write_gltf(tmp_path / "a.gltf"))
    j = joints_by_name(a)
    np.testing.assert_allclose(j["foot"], [0, 2, 0], atol=1e-6)
    assert a.skeleton.parents.tolist() == [-1, 0, 1]


def test_missing_ibms_use_current_pose(tmp_path):
    g = two_joint({"translation": [5, 0, 0]}, None, posed=True)
    a = load_one(g.write_gltf(tmp_path / "a.gltf"))
    np.testing.assert_allclose(joints_by_name(a)["knee"], [0, 1, 0], atol=1e-6)
    # Identity IBMs skin the top vertices (weight 1 on the knee) by its world
    # matrix: (0.2, 1, 0) rotated 90 degrees about z, then up one unit.
    np.testing.assert_allclose(a.vertices[2], [-1, 1.2, 0], atol=1e-6)
    assert any("no inverseBindMatrices" in w for w in a.warnings)


def test_skin_indices_follow_sorted_skeleton(tmp_path):
    # Skin joints listed child first: weights must still land on the right names.
    ibms = [translate(0, -1, 0), np.eye(4)]
    g = two_joint({}, ibms)
    g.doc["skins"][0]["joints"] = [1, 0]
    a = load_one(g.write_gltf(tmp_path / "a.gltf"))
    names = np.array(a.skeleton.names)
    assert names.tolist() == ["hip", "knee"]
    dense = a.skin.dense(len(a.vertices), a.skeleton.n_joints)
    assert names[dense.argmax(1)].tolist() == ["knee", "knee", "hip", "hip"]


def test_normalized_uint8_weights_and_second_set(tmp_path):
    w8 = [[128, 0, 0, 0], [255, 0, 0, 0], [255, 0, 0, 0], [255, 0, 0, 0]]
    g = two_joint({}, [np.eye(4), translate(0, -1, 0)], weights=w8, ctype_w=5121)
    # JOINTS_1/WEIGHTS_1 give vertex 0 its remaining 127/255 on the knee.
    g.doc["meshes"][0]["primitives"][0]["attributes"].update(
        JOINTS_1=g.accessor(np.ones((4, 4)), 5123, "VEC4"),
        WEIGHTS_1=g.accessor([[127, 0, 0, 0]] + [[0, 0, 0, 0]] * 3, 5121, "VEC4", normalized=True),
    )
    a = load_one(g.write_gltf(tmp_path / "a.gltf"))
    np.testing.assert_allclose(a.skin.per_vertex_sum(4), [1.0, 1.0, 1.0, 1.0], atol=1e-6)
    dense = a.skin.dense(len(a.vertices), 2)
    np.testing.assert_allclose(dense[0], [128 / 255, 127 / 255], atol=1e-6)
    np.testing.assert_allclose(dense[2], [0, 1], atol=1e-6)


def test_sparse_accessor_overrides_positions(tmp_path):
    g = two_joint({}, [np.eye(4), translate(0, -1, 0)])
    pos = g.doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
    g.doc["accessors"][pos]["sparse"] = {
        "count": 1,
        "indices": {"bufferView": g.view(np.array([3], "<u2").tobytes()), "componentType": 5123},
        "values": {"bufferView": g.view(np.array([9, 8, 7], "<f4").tobytes())},
    }
    a = load_one(g.write_gltf(tmp_path / "a.gltf"))
    np.testing.assert_allclose(a.vertices[3], [9, 8, 7], atol=1e-6)
    np.testing.assert_allclose(a.vertices[2], [0.2, 1, 0], atol=1e-6)


def test_strips_and_fans_become_triangles():
    assert triangles(np.arange(5), 5).tolist() == [[0, 1, 2], [1, 3, 2], [2, 3, 4]]
    assert triangles(np.arange(5), 6).tolist() == [[0, 1, 2], [0, 2, 3], [0, 3, 4]]
    assert triangles(np.arange(2), 5).shape == (0, 3)


def test_external_bin(tmp_path):
    g = two_joint({}, [np.eye(4), translate(0, -1, 0)])
    doc = g.gltf_json()
    (tmp_path / "my data.bin").write_bytes(bytes(g.bin))
    doc["buffers"][0]["uri"] = "my%20data.bin"
    (tmp_path / "a.gltf").write_text(json.dumps(doc))
    a = load_one(tmp_path / "a.gltf")
    np.testing.assert_allclose(joints_by_name(a)["knee"], [0, 1, 0], atol=1e-6)
    assert a.faces.tolist() == QUAD_FACES


def test_skins_sharing_a_skeleton_merge_and_trees_join(tmp_path):
    g = Gltf()
    arm = g.node(name="Armature", children=[1, 3], translation=[0, 0, 2])
    g.node(name="hip", children=[2])
    g.node(name="head", translation=[0, 1, 0], children=[4])
    g.node(name="IK", translation=[1, 0, 0])
    g.node(name="hair", translation=[0, 0.5, 0])
    body = g.skinned_mesh(QUAD, QUAD_JOINTS, QUAD_WEIGHTS, QUAD_FACES)
    hair = g.skinned_mesh(QUAD, np.zeros((4, 4)), QUAD_WEIGHTS, QUAD_FACES)
    s0 = g.skin([1, 2, 3], [translate(0, 0, -2), translate(0, -1, -2), translate(-1, 0, -2)])
    s1 = g.skin([4], [translate(0, -1.5, -2)])
    g.doc["nodes"][arm]["children"] += [g.node(mesh=body, skin=s0), g.node(mesh=hair, skin=s1)]
    a = load_one(g.write_glb(tmp_path / "a.glb"))
    sk = a.skeleton
    assert sk.names[0] == "Armature" and a.n_trees == 2
    j = joints_by_name(a)
    np.testing.assert_allclose(j["Armature"], [0, 0, 2])
    np.testing.assert_allclose(j["hair"], [0, 1.5, 2], atol=1e-6)
    parent = {sk.names[k]: sk.names[p] for k, p in enumerate(sk.parents) if p >= 0}
    assert parent == {"hip": "Armature", "IK": "Armature", "head": "hip", "hair": "head"}
    assert len(a.vertices) == 8 and a.faces.max() == 7
    dense = a.skin.dense(8, sk.n_joints)
    assert np.array(sk.names)[dense[4:].argmax(1)].tolist() == ["hair"] * 4


def test_stray_skin_is_left_out(tmp_path):
    g = Gltf()
    g.node(name="a")
    g.node(name="b")
    mesh = g.skinned_mesh(QUAD, np.zeros((4, 4)), QUAD_WEIGHTS, QUAD_FACES)
    g.node(mesh=mesh, skin=g.skin([0], [np.eye(4)]))
    g.skin([1], [np.eye(4)])
    (asset,) = rigbench.load(g.write_gltf(tmp_path / "a.gltf"))
    assert asset.skeleton.names == ("a",) and asset.n_trees == 1
    assert any("skin no mesh left out" in w for w in asset.warnings)


def test_disconnected_skeletons_are_one_flagged_asset(tmp_path):
    g = Gltf()
    g.node(name="a")
    g.node(name="b", translation=[2, 0, 0])
    mesh = g.skinned_mesh(QUAD, np.zeros((4, 4)), QUAD_WEIGHTS, QUAD_FACES)
    g.node(mesh=mesh, skin=g.skin([0], [np.eye(4)]))
    g.node(mesh=mesh, skin=g.skin([1], [translate(-2, 0, 0)]))
    (asset,) = rigbench.load(g.write_gltf(tmp_path / "a.gltf"))
    assert asset.skeleton.names == ("__root__", "a", "b") and asset.n_trees == 2
    assert len(asset.vertices) == 8
    assert any("2 separate skeletons" in w for w in asset.warnings)


def test_unnamed_joints_are_called_by_index(tmp_path):
    g = two_joint({}, [np.eye(4), translate(0, -1, 0)])
    del g.doc["nodes"][1]["name"]
    assert load_one(g.write_gltf(tmp_path / "a.gltf")).skeleton.names == ("hip", "node_1")


# ------------------------------------------------------------------ corpus


def test_corpus_weights_sum_to_one(corpus):
    a = load_one(corpus / "quaternius-glb/mech_pack/Stan.glb")
    sums = a.skin.per_vertex_sum(len(a.vertices))
    assert len(a.vertices) > 1000
    assert np.abs(sums - 1).max() < TOL.weight_sum
    assert a.skin.joint.max() < a.skeleton.n_joints


def test_corpus_posed_file_differs_from_current_pose(corpus):
    # Stan is saved in an animation pose: its nodes' current world positions
    # are not the bind pose, and the loader must return the bind pose.
    from rigbench.formats.gltf.container import parse
    from rigbench.formats.gltf.scene import node_name, node_parents, world_transforms

    path = corpus / "quaternius-glb/mech_pack/Stan.glb"
    doc = parse(path, path.read_bytes())
    nodes = doc.list("nodes")
    current = world_transforms(nodes, node_parents(nodes))[:, :3, 3]
    now = {node_name(nodes, k): current[k] for k in doc.json["skins"][0]["joints"]}
    bind = joints_by_name(load_one(path))
    gold = next(json.loads(x) for x in (corpus / "goldens.jsonl").open() if "Stan.glb" in x)
    moved = max(np.linalg.norm(now[n] - bind[n]) for n in now)
    assert moved > 0.05
    assert max(np.linalg.norm(bind[n] - gold["joints"][n]) for n in now) < 1e-5


# --------------------------------------------------------------- bad input


def raises_fast(path: Path, error: type[LoadError], *words: str) -> str:
    t = time.perf_counter()
    with pytest.raises(error) as info:
        rigbench.load(path)
    assert time.perf_counter() - t < 1.0
    message = str(info.value)
    assert str(path) in message
    for word in words:
        assert word in message
    return message


def test_joint_index_out_of_range(tmp_path):
    g = two_joint({}, [np.eye(4), translate(0, -1, 0)])
    joints = g.doc["meshes"][0]["primitives"][0]["attributes"]["JOINTS_0"]
    off = g.doc["bufferViews"][g.doc["accessors"][joints]["bufferView"]]["byteOffset"]
    g.bin[off + 8 * 2 : off + 8 * 2 + 2] = struct.pack("<H", 7)  # vertex 2, slot 0
    raises_fast(g.write_gltf(tmp_path / "a.gltf"), CorruptFileError, "joint index 7")


@pytest.mark.parametrize("cut", [0.0, 0.0005, 0.001, 0.0015, 0.002, 0.1, 0.4, 0.6, 0.9, 0.9999])
def test_truncated_glb(corpus, tmp_path, cut):
    data = (corpus / "khronos/RiggedSimple.glb").read_bytes()
    n = max(1, int(len(data) * cut))
    (tmp_path / "t.glb").write_bytes(data[:n])
    raises_fast(tmp_path / "t.glb", CorruptFileError, "truncated")
    if n >= 12:
        # The same cut with the header's length patched to match: the chunk
        # lengths must catch it.
        (tmp_path / "p.glb").write_bytes(data[:8] + struct.pack("<I", n) + data[12:n])
        raises_fast(tmp_path / "p.glb", CorruptFileError)


def test_bad_json(corpus, tmp_path):
    doc, _ = split_glb((corpus / "khronos/RiggedSimple.glb").read_bytes())
    js = json.dumps(doc)[:-40]
    (tmp_path / "a.gltf").write_text(js)
    raises_fast(tmp_path / "a.gltf", CorruptFileError, "bad glTF JSON")
    body = js.encode() + b" " * (-len(js) % 4)
    data = struct.pack("<4sII", b"glTF", 2, 20 + len(body)) + struct.pack("<II", len(body), 0x4E4F534A) + body
    (tmp_path / "a.glb").write_bytes(data)
    raises_fast(tmp_path / "a.glb", CorruptFileError, "bad glTF JSON")


def test_accessor_past_its_buffer(corpus, tmp_path):
    doc, binary = split_glb((corpus / "khronos/CesiumMan.glb").read_bytes())
    doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]["count"] += 1000
    (tmp_path / "a.glb").write_bytes(glb_bytes(doc, binary))
    raises_fast(tmp_path / "a.glb", CorruptFileError, "bufferView")
    doc, binary = split_glb((corpus / "khronos/CesiumMan.glb").read_bytes())
    doc["bufferViews"][0]["byteOffset"] = len(binary)
    (tmp_path / "b.glb").write_bytes(glb_bytes(doc, binary))
    raises_fast(tmp_path / "b.glb", CorruptFileError, "past the end of buffer 0")


def test_missing_external_buffer(tmp_path):
    doc = two_joint({}, [np.eye(4), translate(0, -1, 0)]).gltf_json()
    doc["buffers"][0]["uri"] = "gone.bin"
    (tmp_path / "a.gltf").write_text(json.dumps(doc))
    raises_fast(tmp_path / "a.gltf", CorruptFileError, "gone.bin")


def test_draco_corpus_file_now_decodes(corpus):
    # Was refused ("no decoder") before the Draco decoder was a dependency.
    asset = rigbench.load(corpus / "bad/Astronaut_BarbaraTheBee-transformed.glb")[0]
    assert len(asset.vertices) > 1000 and asset.skin is not None


def test_meshopt_required_without_compressed_views_reads_plain(tmp_path):
    g = two_joint({}, [np.eye(4), translate(0, -1, 0)])
    g.doc["extensionsRequired"] = g.doc["extensionsUsed"] = ["EXT_meshopt_compression"]
    assert rigbench.load(g.write_glb(tmp_path / "m.glb"))[0].skeleton.names == ("hip", "knee")


def test_draco_primitive_with_a_non_draco_stream(tmp_path):
    g = two_joint({}, [np.eye(4), translate(0, -1, 0)])
    prim = g.doc["meshes"][0]["primitives"][0]
    prim["extensions"] = {"KHR_draco_mesh_compression": {"bufferView": 0, "attributes": {"POSITION": 0}}}
    del g.doc["accessors"][prim["attributes"]["POSITION"]]["bufferView"]
    raises_fast(g.write_gltf(tmp_path / "a.gltf"), CorruptFileError, "Draco")


def test_other_bad_inputs(tmp_path):
    (tmp_path / "x.glb").write_bytes(b"PK\x03\x04 not a glb")
    raises_fast(tmp_path / "x.glb", UnsupportedFormatError, "not a glTF file")
    (tmp_path / "v1.gltf").write_text('{"asset": {"version": "1.0"}}')
    raises_fast(tmp_path / "v1.gltf", UnsupportedFeatureError, "1.0")
    (tmp_path / "empty.gltf").write_text('{"asset": {"version": "2.0"}, "nodes": [{"name": "a"}]}')
    raises_fast(tmp_path / "empty.gltf", EmptyAssetError, "no skin")
    g = two_joint({}, [np.eye(4), translate(0, -1, 0)])
    g.doc["nodes"][1]["children"] = [0]
    raises_fast(g.write_gltf(tmp_path / "cycle.gltf"), CorruptFileError, "cycle")
    g = two_joint({}, [np.eye(4), translate(0, -1, 0)])
    g.doc["skins"][0]["joints"] = [0, 99]
    raises_fast(g.write_gltf(tmp_path / "node.gltf"), CorruptFileError, "99")
    g = two_joint({}, [np.eye(4)] * 2)
    g.doc["accessors"][g.doc["skins"][0]["inverseBindMatrices"]]["count"] = 1
    raises_fast(g.write_gltf(tmp_path / "ibm.gltf"), CorruptFileError, "inverseBindMatrices")
