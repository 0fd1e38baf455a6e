"""Blender reader beyond the goldens: compression, both block-header layouts, rebuilt world matrices, rigid parts."""

from __future__ import annotations

import gzip
import struct

import numpy as np
import pytest

import rigbench
from rigbench.errors import CorruptFileError, UnsupportedFeatureError, UnsupportedFormatError
from rigbench.formats.blend.dna import BlendFile, decompress
from rigbench.formats.blend.scene import objects

BLEND = "longtail/blend/quaternius__Tank.blend"  # 2.79, three meshes on one armature


def same(a: rigbench.RiggedAsset, b: rigbench.RiggedAsset) -> None:
    assert a.skeleton.names == b.skeleton.names
    np.testing.assert_array_equal(a.skeleton.joints, b.skeleton.joints)
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.faces, b.faces)
    np.testing.assert_array_equal(a.skin.weight, b.skin.weight)


def large_layout(raw: bytes) -> bytes:
    """A classic 64-bit little-endian file rewritten with Blender 5's large block headers."""
    assert raw[7:9] == b"-v"
    out, at = [b"BLENDER17-01v0" + raw[9:12]], 12
    while True:
        code, length, addr, sdna, count = struct.unpack_from("<4siQii", raw, at)
        at += 24
        out.append(struct.pack("<4siQqq", code, sdna, addr, length, count))
        if code == b"ENDB":
            return b"".join(out)
        out.append(raw[at:at + length])
        at += length


def test_compressed_and_large_header_files_load_the_same(corpus, tmp_path):
    src = corpus / BLEND
    raw = src.read_bytes()
    base = rigbench.load(src)[0]
    zstd = pytest.importorskip("backports.zstd")
    for name, data in (("z.blend", zstd.compress(raw)), ("g.blend", gzip.compress(raw)),
                       ("large.blend", large_layout(raw))):
        p = tmp_path / name
        p.write_bytes(data)
        same(rigbench.load(p)[0], base)


def test_rebuilt_world_matrices_equal_saved_ones(corpus):
    """4.2+ files carry no obmat: the rebuild from loc/rot/scale/parentinv must give what older files saved."""
    for rel in (BLEND, "longtail/blend/quaternius__Cowboy.blend",
                "longtail/blend/gltf-blender-io__parent_is_skined.blend"):
        bf = BlendFile(decompress((corpus / rel).read_bytes()))
        saved = objects(bf)
        del bf.structs["Object"]["obmat"]
        rebuilt = objects(bf)
        err = max(np.abs(saved[a].world - rebuilt[a].world).max() for a in saved)
        assert err < 1e-5, (rel, err)


def test_bone_parented_meshes_are_rigid_parts(corpus):
    a = rigbench.load(corpus / "longtail/blend/vrm-addon__expression.blend")[0]
    rigid = [w for w in a.warnings if w.startswith("rigid_parts:")]
    assert len(rigid) == 1 and rigid[0].startswith("rigid_parts: 4 mesh object(s)") and a.skeleton.names == ("root",)
    np.testing.assert_array_equal(a.skin.per_vertex_sum(len(a.vertices)), 1.0)


def test_bad_blend_reasons(corpus, tmp_path):
    raw = (corpus / BLEND).read_bytes()
    p = tmp_path / "x.blend"
    for data, error, match in (
        (b"BLENDER-v279" + raw[12:5000], CorruptFileError, "truncated"),
        (b"BLENDER17-02v0500" + bytes(64), UnsupportedFeatureError, "file format"),
        (b"PK\x03\x04" + raw[4:100], UnsupportedFormatError, "not a Blender file"),
        (gzip.compress(raw)[:3000], CorruptFileError, "gzip"),
    ):
        p.write_bytes(data)
        with pytest.raises(error, match=match):
            rigbench.load(p)
