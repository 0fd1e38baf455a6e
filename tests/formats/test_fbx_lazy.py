"""The binary FBX reader's shortcuts read what the plain record loop reads.

``sections.py`` reads ``Objects`` and ``Connections`` in bulk, objects under
``Objects`` parse their records on first read (``DeferredFbxNode``) and a
``Properties70`` block can parse only the properties asked for (``select``).
Each is checked here against the plain loop on the real corpus files, and
corruption inside a part that a reader needs must still fail the load.
"""

from __future__ import annotations

import numpy as np
import pytest

from rigbench.errors import CorruptFileError
from rigbench.formats.fbx import binary
from rigbench.formats.fbx.nodes import DeferredFbxNode, FbxNode
from rigbench.formats.fbx.read import SKIP
from rigbench.formats.fbx.scene import TRANSFORM_PROPERTIES, build_scene, read_properties
from rigbench.formats.reading import load


def _binary_files(corpus):
    files = sorted((corpus / "quaternius-fbx").glob("*/*.fbx")) + sorted((corpus / "ufbx").glob("*_binary.fbx"))
    return [p for p in files if binary.is_binary_fbx(p.read_bytes()[:32])]


def _flat(node: FbxNode, path: str = "") -> list:
    out = []
    for k, child in enumerate(node.children):
        key = f"{path}/{child.name}#{k}"
        props = [p.tobytes() if isinstance(p, np.ndarray) else p for p in child.props]
        out.append((key, props))
        out.extend(_flat(child, key))
    return out


def test_bulk_sections_and_deferred_records_read_the_plain_tree(corpus, monkeypatch):
    files = _binary_files(corpus)
    assert len(files) > 20
    for path in files:
        data = path.read_bytes()
        fast = binary.parse_binary(data, skip=SKIP)
        objects = fast.root.find("Objects")
        assert objects is None or any(isinstance(c, DeferredFbxNode) for c in objects.children), path.name
        with monkeypatch.context() as m:
            m.setattr(binary, "_BULK", {})
            plain = binary.parse_binary(data, skip=SKIP, lazy=False)
        assert _flat(fast.root) == _flat(plain.root), path.name


def test_select_reads_the_asked_properties_only_and_as_the_loop_does(corpus):
    checked = 0
    for path in _binary_files(corpus)[:12]:
        doc = binary.parse_binary(path.read_bytes(), skip=SKIP)
        for obj in doc.root.find("Objects").children:
            if obj.name != "Model":
                continue
            block = obj.find("Properties70")
            assert isinstance(block, DeferredFbxNode)
            picked = block.select(TRANSFORM_PROPERTIES)
            assert picked is not None and "children" not in block.__dict__  # the others not parsed
            wanted = [(p.name, p.props) for p in block.children if p.props and p.props[0] in TRANSFORM_PROPERTIES]
            assert [(p.name, p.props) for p in picked] == wanted
            assert block.select(TRANSFORM_PROPERTIES) is None  # parsed now: read the children
            checked += 1
    assert checked > 100


def test_model_properties_are_the_transform_ones_over_their_template(corpus):
    path = corpus / "ufbx" / "maya_slime_7500_binary.fbx"
    scene = build_scene(binary.parse_binary(path.read_bytes(), skip=SKIP))
    models = [o for o in scene.objects.values() if o.cls == "Model"]
    assert models
    for model in models:
        assert set(model.props) <= TRANSFORM_PROPERTIES
        assert "Lcl Translation" in model.props  # from the model or its Definitions template
        everything = read_properties(model.node)
        for name, values in model.props.items():
            if name in everything:
                assert values == everything[name], name


def _corrupt_first_model_translation(data: bytes) -> bytes:
    """The first Model's ``Lcl Translation`` value: its first property code set to an unknown type."""
    objects = data.index(b"Objects")
    at = data.index(b"Lcl Translation", data.index(b"\x05Model", objects))
    # P: S name, S type, S label, S flags, then the values: step over the four strings.
    pos = at - 5
    for _ in range(4):
        assert data[pos] == ord("S")
        pos += 5 + int.from_bytes(data[pos + 1:pos + 5], "little")
    assert data[pos] == ord("D")
    return data[:pos] + b"Q" + data[pos + 1:]


def test_corruption_a_reader_needs_fails_the_load(corpus, tmp_path):
    src = corpus / "quaternius-fbx" / "Farm_Animals_Animated__-_Jun_2018" / "Cow.fbx"
    bad = tmp_path / "Cow.fbx"
    bad.write_bytes(_corrupt_first_model_translation(src.read_bytes()))
    with pytest.raises(CorruptFileError) as info:
        load(bad, asset_id="0" * 64)
    assert str(info.value.path) == str(bad) and "unknown property type 'Q'" in info.value.reason
    with pytest.raises(CorruptFileError):
        binary.parse_binary(bad.read_bytes(), skip=SKIP, lazy=False)


def test_a_broken_object_chain_fails_the_parse(corpus):
    data = bytearray((corpus / "quaternius-fbx" / "Farm_Animals_Animated__-_Jun_2018" / "Cow.fbx").read_bytes())
    model = data.index(b"\x05Model", data.index(b"Objects")) - 12  # the header of an object under Objects
    end = int.from_bytes(data[model:model + 4], "little")
    data[model:model + 4] = (end + 3).to_bytes(4, "little")  # its endOffset now points inside the next record
    with pytest.raises(CorruptFileError):
        binary.parse_binary(bytes(data), skip=SKIP)


def test_array_and_pose_shortcuts_read_what_the_children_hold(corpus):
    from rigbench.formats.fbx.geometry import child_arrays, pose_nodes

    wanted = frozenset({"Indexes", "Weights", "TransformLink", "Transform", "Vertices", "PolygonVertexIndex"})
    arrays = poses = 0
    for path in _binary_files(corpus):
        doc = binary.parse_binary(path.read_bytes(), skip=SKIP)
        objects = doc.root.find("Objects")
        for obj in objects.children if objects is not None else ():
            if obj.name not in ("Deformer", "Geometry", "Pose") or not isinstance(obj, DeferredFbxNode):
                continue
            fast = child_arrays(obj, wanted)
            pose = pose_nodes(obj) if obj.name == "Pose" else None
            if doc.version >= 7000:  # 6.x spells arrays as scalar props: the plain read of the children
                assert "children" not in obj.__dict__, path.name  # read without parsing the object's records
            plain = {n: obj.find(n).array() for n in wanted if obj.find(n) is not None}
            assert fast.keys() == plain.keys(), path.name
            for name, values in plain.items():
                assert np.array_equal(fast[name].astype(np.float64), values), (path.name, name)
            arrays += len(plain)
            if pose is not None:
                expect = [(pn.find("Node").props[0], pn.child_array("Matrix")) for pn in obj.find_all("PoseNode")]
                assert [k for k, _ in pose] == [k for k, _ in expect], path.name
                assert all(np.array_equal(a, b) for (_, a), (_, b) in zip(pose, expect, strict=True)), path.name
                poses += len(pose)
    assert arrays > 500 and poses > 100


def test_a_corrupt_cluster_array_still_fails_the_load(corpus, tmp_path):
    src = corpus / "quaternius-fbx" / "Farm_Animals_Animated__-_Jun_2018" / "Cow.fbx"
    data = bytearray(src.read_bytes())
    at = data.index(b"\x07Weights", data.index(b"SubDeformer")) + 8  # the Weights record's array property
    assert data[at] == ord("d")
    data[at] = ord("Q")
    bad = tmp_path / "Cow.fbx"
    bad.write_bytes(bytes(data))
    with pytest.raises(CorruptFileError) as info:
        load(bad, asset_id="0" * 64)
    assert "unknown property type 'Q'" in info.value.reason
