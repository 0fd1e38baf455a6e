"""MMD reader on PMX/PMD files written here byte by byte (every weight type, IK and inherit flags)."""

from __future__ import annotations

import struct

import numpy as np
import pytest

import rigbench
from rigbench.errors import CorruptFileError, EmptyAssetError, UnsupportedFeatureError


def _text(s: str) -> bytes:
    raw = s.encode("utf-8")
    return struct.pack("<i", len(raw)) + raw


def pmx(version: float = 2.1) -> bytes:
    """4 bones (2-byte indices), 5 vertices: BDEF1, BDEF2, BDEF4, SDEF, QDEF; one uv4; UTF-8 names."""
    out = b"PMX " + struct.pack("<fB", version, 8) + bytes([1, 1, 2, 1, 1, 2, 1, 1])
    out += _text("model") + _text("model") + _text("") + _text("")
    out += struct.pack("<i", 5)
    b2 = lambda *xs: struct.pack(f"<{len(xs)}h", *xs)  # noqa: E731
    weights = [
        (0, b2(0)),
        (1, b2(1, 2) + struct.pack("<f", 0.3)),
        (2, b2(0, 1, 2, 3) + struct.pack("<4f", 0.1, 0.2, 0.3, 0.4)),
        (3, b2(2, 1) + struct.pack("<f", 0.25) + struct.pack("<9f", *range(9))),
        (4, b2(3, 0, 1, 2) + struct.pack("<4f", 0.5, 0.5, 0.0, 0.0)),
    ]
    for k, (kind, w) in enumerate(weights):
        out += struct.pack("<3f3f2f4f", k, 2 * k, 3 * k, 0, 1, 0, 0, 0, 0, 0, 0, 0)
        out += struct.pack("<B", kind) + w + struct.pack("<f", 1.0)
    out += struct.pack("<i", 6) + struct.pack("<6H", 0, 1, 2, 2, 3, 4)
    out += struct.pack("<i", 1) + _text("tex.png")
    out += struct.pack("<i", 1) + _text("mat") + _text("mat") + bytes(16 + 12 + 4 + 12 + 1 + 16 + 4 + 2)
    out += bytes([0, 1, 3]) + _text("memo") + struct.pack("<i", 6)  # env mode, shared toon, toon 3
    out += struct.pack("<i", 5)
    bones = [  # name, position, parent, flags, extra
        ("センター", (0, 10, 0), -1, 0x0000, struct.pack("<3f", 0, 1, 0)),
        ("上半身", (0, 12, 1), 0, 0x0001 | 0x0100 | 0x0400, b2(2) + b2(0) + struct.pack("<f", 0.5)
         + struct.pack("<3f", 1, 0, 0)),
        ("首", (0, 15, 2), 1, 0x0800 | 0x2000, struct.pack("<3f", 0, 1, 0) + struct.pack("<6f", 1, 0, 0, 0, 0, 1)
         + struct.pack("<i", 7)),
        ("頭", (0, 16, 2), 2, 0x0000, struct.pack("<3f", 0, 1, 0)),
        ("左足ＩＫ", (1, 0, 0), -1, 0x0020, struct.pack("<3f", 0, 0, 1) + b2(3) + struct.pack("<if", 40, 0.5)
         + struct.pack("<i", 2) + b2(2) + bytes([1]) + struct.pack("<6f", -1, 0, 0, 0, 0, 0) + b2(1) + bytes([0])),
    ]
    for name, pos, parent, flags, extra in bones:
        out += _text(name) + _text(name) + struct.pack("<3f", *pos) + b2(parent) + struct.pack("<iH", 0, flags) + extra
    return out + struct.pack("<i", 0) * 4  # morphs, frames, rigid bodies, joints: not read


def test_pmx_weights_bones_and_frame(tmp_path):
    p = tmp_path / "m.pmx"
    p.write_bytes(pmx())
    a = rigbench.load(p)[0]
    sk = a.skeleton
    assert set(sk.names) == {"センター", "上半身", "首", "頭", "左足ＩＫ", "__root__"}  # pruning decides
    assert a.n_trees == 2
    k = {n: i for i, n in enumerate(sk.names)}
    np.testing.assert_allclose(sk.joints[k["首"]], [0, 15 * 0.08, -2 * 0.08])
    assert sk.names[sk.parents[k["頭"]]] == "首" and sk.names[sk.parents[k["上半身"]]] == "センター"
    np.testing.assert_allclose(a.vertices[3], [3 * 0.08, 6 * 0.08, -9 * 0.08])
    dense = a.skin.dense(5, sk.n_joints)
    order = [k[n] for n in ("センター", "上半身", "首", "頭")]
    np.testing.assert_allclose(dense[:, order], [[1, 0, 0, 0], [0, 0.3, 0.7, 0], [0.1, 0.2, 0.3, 0.4],
                                                [0, 0.75, 0.25, 0], [0.5, 0, 0, 0.5]], atol=1e-7)
    np.testing.assert_array_equal(a.faces, [[2, 1, 0], [4, 3, 2]])  # winding flips with the handedness


def test_pmx_version_and_truncation(tmp_path):
    p = tmp_path / "v.pmx"
    p.write_bytes(pmx(3.0))
    with pytest.raises(UnsupportedFeatureError, match="PMX version 3"):
        rigbench.load(p)
    data = pmx()
    for cut in (20, 60, 200, len(data) - 60):
        p.write_bytes(data[:cut])
        with pytest.raises(CorruptFileError, match=str(p)):
            rigbench.load(p)


def pmd() -> bytes:
    name = "センター".encode("shift_jis").ljust(20, b"\0")
    out = b"Pmd" + struct.pack("<f", 1.0) + bytes(20 + 256) + struct.pack("<I", 3)
    for k in range(3):
        out += struct.pack("<8f2HBB", k, k, k, 0, 1, 0, 0, 0, 0, 1, [100, 25, 0][k], 0)
    out += struct.pack("<I", 3) + struct.pack("<3H", 0, 1, 2) + struct.pack("<I", 0) + struct.pack("<H", 2)
    out += name + struct.pack("<HHBH3f", 0xFFFF, 1, 0, 0, 0, 1, 0)
    out += "頭".encode("shift_jis").ljust(20, b"\0") + struct.pack("<HHBH3f", 0, 0xFFFF, 0, 0, 0, 2, 0)
    return out


def test_pmd(tmp_path):
    p = tmp_path / "m.pmd"
    p.write_bytes(pmd())
    a = rigbench.load(p)[0]
    assert a.skeleton.names == ("センター", "頭") and a.skeleton.parents.tolist() == [-1, 0]
    np.testing.assert_allclose(a.skeleton.joints[1], [0, 0.16, 0])
    np.testing.assert_allclose(a.skin.dense(3, 2), [[1, 0], [0.25, 0.75], [0, 1]])


def test_bone_only_pmx_is_empty(corpus):
    with pytest.raises(EmptyAssetError, match="bone-only"):
        rigbench.load(corpus / "longtail" / "pmx" / "babylon-mmd__bone_flag_test.pmx")


def test_ik_bones_go_by_curation_pruning(tmp_path):
    """The IK bone weights nothing: pruning drops its tree and the join root, leaving one tree."""
    from rigbench.curation.filters.prune import control_joints, drop_joints

    p = tmp_path / "m.pmx"
    p.write_bytes(pmx())
    a = rigbench.load(p)[0]
    sk = a.skeleton
    weight = np.bincount(a.skin.joint, weights=a.skin.weight, minlength=sk.n_joints)
    pruned = drop_joints(a, control_joints(sk.parents, weight), "pruned")
    assert pruned.n_trees == 1 and set(pruned.skeleton.names) == {"センター", "上半身", "首", "頭"}
