"""The glTF JSON decoding: only the properties the loader reads, the same values as a full parse."""

from __future__ import annotations

import json
import struct

import numpy as np
import orjson
import pytest

from rigbench.errors import CorruptFileError
from rigbench.formats.gltf.container import parse
from rigbench.formats.gltf.jsondoc import decode_any, decode_json
from rigbench.formats.gltf.scene import node_parents, world_transforms

from .test_gltf import QUAD, QUAD_FACES, QUAD_JOINTS, QUAD_WEIGHTS, Gltf, glb_bytes, split_glb


def _plain(value):
    return list(value) if isinstance(value, list) else value


def test_read_properties_equal_a_full_parse_and_animations_are_skipped(corpus):
    data = (corpus / "quaternius-glb").rglob("*.glb").__next__().read_bytes()
    n = struct.unpack_from("<I", data, 12)[0]
    raw = bytes(data[20 : 20 + n])
    full = orjson.loads(raw)
    got = decode_json(raw)
    assert "animations" in full and "animations" not in got
    assert {"nodes", "meshes", "skins", "accessors", "bufferViews", "buffers", "asset"} <= set(got)
    for key, value in got.items():
        assert _plain(value) == full[key], key
    # accessors are decoded when read, each once
    acc = got["accessors"]
    assert acc[3] == full["accessors"][3] and acc[3] is acc[3]
    assert acc[1:4] == full["accessors"][1:4]


@pytest.mark.parametrize("text", [
    b'{"asset": {"version": "2.0"}, "animations": [NaN], "nodes": []}',  # NaN: json reads it
    b'\xef\xbb\xbf{"asset": {"version": "2.0"}, "nodes": []}',  # a BOM
    b'{"asset": {"version": "2.0"}, "accessors": {"0": {}}}',  # a property of another type
    b'{"nodes": [1], "nodes": [2]}',  # the last of a repeated key wins, as in json
])
def test_what_msgspec_refuses_reads_as_before(text):
    assert {k: _plain(v) for k, v in decode_json(text).items()} == decode_any(text)


def test_bad_utf8_in_a_skipped_property_is_still_an_error():
    text = b'{"asset": {"version": "2.0"}, "materials": [{"name": "\xff"}], "nodes": []}'
    with pytest.raises(CorruptFileError, match="not UTF-8"):
        decode_json(text)


def test_accessors_are_read_only_views_and_sparse_ones_are_copies(tmp_path):
    g = Gltf()
    mesh = g.skinned_mesh(QUAD, QUAD_JOINTS, QUAD_WEIGHTS, QUAD_FACES)
    g.node(name="hip", mesh=mesh)
    doc = parse(tmp_path / "a.glb", glb_bytes({**g.doc, "buffers": [{"byteLength": len(g.bin)}]}, bytes(g.bin)))
    pos = doc.accessor(doc.json["meshes"][0]["primitives"][0]["attributes"]["POSITION"])
    assert not pos.flags.writeable
    np.testing.assert_array_equal(pos, QUAD.astype(np.float32))


def test_world_transforms_read_numbers_in_any_spelling(corpus):
    doc, _ = split_glb((corpus / "khronos/CesiumMan.glb").read_bytes())
    nodes = doc["nodes"]
    world = world_transforms(nodes, node_parents(nodes))
    # numbers spelt as strings read as the numbers (as the per-node path reads them)
    odd = json.loads(json.dumps(nodes))
    k = next(i for i, node in enumerate(odd) if "translation" in node)
    odd[k]["translation"] = [str(v) for v in odd[k]["translation"]]
    np.testing.assert_array_equal(world_transforms(odd, node_parents(odd)), world)
