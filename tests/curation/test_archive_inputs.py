"""Archives under RAW: members curate exactly like the same files on disk; bad archives are one rejection each."""

from __future__ import annotations

import io
import json
import struct
import tarfile
import zipfile
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import rigbench
from rigbench.curation.pipeline import CurateConfig, curate
from rigbench.dataset.reader import open_dataset
from rigbench.errors import LoadError
from tests.conftest import CORPUS

# Accepted and rejected files of every loaded format (rows and verdicts must agree).
FILES = [
    "khronos/CesiumMan.glb",
    "khronos/RiggedFigure.glb",
    "khronos/RiggedSimple.glb",
    "quaternius-fbx/Easy_Animated_Enemy_Pack_-_Jan_2019/Spider.fbx",
    "openusd/testUsdImagingGLSkeleton__skeleton.usda",
    "openusd/doxygen__skinnedArm.usda",
    "usd-wg/RiggedFigure.usdz",
    "openusd/LICENSE.txt",
]


def manifest(out: Path) -> dict[str, dict]:
    return {r["path"]: r for r in pq.read_table(out / "manifest.parquet").to_pylist()}


def rows(out: Path) -> dict[str, dict]:
    return {r["asset_id"]: r for r in open_dataset(out).rows()}


def same(a: object, b: object) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(np.asarray(a), np.asarray(b))
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a == b


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    if not (CORPUS / "goldens.jsonl").is_file():
        pytest.skip(f"shared corpus not found at {CORPUS}")
    folder = tmp_path_factory.mktemp("folder")
    for rel in FILES:
        (folder / rel).parent.mkdir(parents=True, exist_ok=True)
        (folder / rel).symlink_to(CORPUS / rel)
    zipped = tmp_path_factory.mktemp("zipped")
    with zipfile.ZipFile(zipped / "corpus.zip", "w", zipfile.ZIP_DEFLATED) as zf:
        for rel in FILES:
            zf.write(CORPUS / rel, rel)
    config = CurateConfig(workers=1)
    outs = []
    for raw in (folder, zipped):
        out = tmp_path_factory.mktemp("out") / "ds"
        curate(raw, out, config)
        outs.append(out)
    return outs


def test_zip_curates_like_the_folder(both):
    plain, zipped = (manifest(out) for out in both)
    assert set(zipped) == {f"corpus.zip!/{rel}" for rel in plain}
    for rel, rec in plain.items():
        z = zipped[f"corpus.zip!/{rel}"]
        assert (z["status"], z["reason"], z["asset_id"], z["n_joints"]) == (
            rec["status"], rec["reason"], rec["asset_id"], rec["n_joints"]), rel
    assert sum(r["status"] == "accepted" for r in plain.values()) >= 4
    a, b = (rows(out) for out in both)
    assert set(a) == set(b) and a
    for asset_id, row in a.items():
        other = b[asset_id]
        assert other["source"] == f"corpus.zip!/{row['source']}"
        for column in row:
            if column != "source":
                assert same(row[column], other[column]), (row["source"], column)


def test_member_asset_id_is_the_member_hash(tmp_path):
    if not (CORPUS / "khronos/CesiumMan.glb").is_file():
        pytest.skip("corpus not found")
    data = (CORPUS / "khronos/CesiumMan.glb").read_bytes()
    with tarfile.open(tmp_path / "pack.tar.gz", "w:gz") as tf:
        info = tarfile.TarInfo("chars/CesiumMan.glb")
        info.size = len(data)
        tf.addfile(info, io.BytesIO(data))
    asset = rigbench.load(f"{tmp_path}/pack.tar.gz!/chars/CesiumMan.glb")[0]
    assert asset.asset_id == rigbench.load(CORPUS / "khronos/CesiumMan.glb")[0].asset_id
    assert asset.source.endswith("pack.tar.gz!/chars/CesiumMan.glb")


def test_gltf_external_buffer_resolved_inside_the_archive(tmp_path):
    if not (CORPUS / "khronos/RiggedSimple.glb").is_file():
        pytest.skip("corpus not found")
    glb = (CORPUS / "khronos/RiggedSimple.glb").read_bytes()
    n = struct.unpack_from("<I", glb, 12)[0]

    doc = json.loads(glb[20: 20 + n])
    binary = glb[28 + n:]
    doc["buffers"][0]["uri"] = "../data/simple.bin"
    with zipfile.ZipFile(tmp_path / "a.zip", "w") as zf:
        zf.writestr("model/simple.gltf", json.dumps(doc))
        zf.writestr("data/simple.bin", binary)
    ours = rigbench.load(f"{tmp_path}/a.zip!/model/simple.gltf")[0]
    original = rigbench.load(CORPUS / "khronos/RiggedSimple.glb")[0]
    np.testing.assert_array_equal(ours.skeleton.joints, original.skeleton.joints)
    doc["buffers"][0]["uri"] = "../../outside.bin"  # above the archive root: not found, never the disk
    (tmp_path / "outside.bin").write_bytes(binary)
    with zipfile.ZipFile(tmp_path / "b.zip", "w") as zf:
        zf.writestr("model/simple.gltf", json.dumps(doc))
    with pytest.raises(LoadError, match=r"outside\.bin"):
        rigbench.load(f"{tmp_path}/b.zip!/model/simple.gltf")


def encrypted_zip(data: bytes) -> bytes:
    """A zip whose one member is flagged encrypted (zipfile cannot write encryption)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("enc/model.glb", data)
    raw = bytearray(buf.getvalue())
    for sig, flag_at in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):
        k = raw.find(sig)
        raw[k + flag_at] |= 0x1
    return bytes(raw)


def bad_archives(root: Path) -> dict[str, str]:
    """Bad archives; returns the one manifest path of each -> expected reason."""
    glb = (CORPUS / "khronos/RiggedFigure.glb").read_bytes()
    with zipfile.ZipFile(root / "traversal.zip", "w") as zf:
        zf.writestr("../../evil.glb", glb)
    with zipfile.ZipFile(root / "bomb.zip", "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("huge.glb", bytes(64 << 20))
    (root / "encrypted.zip").write_bytes(encrypted_zip(glb))
    with zipfile.ZipFile(buf := io.BytesIO(), "w") as zf:
        zf.writestr("model.glb", glb)
    (root / "truncated.zip").write_bytes(buf.getvalue()[: len(buf.getvalue()) // 2])
    with tarfile.open(root / "traversal.tar", "w") as tf:
        info = tarfile.TarInfo("/etc/evil.glb")
        info.size = len(glb)
        tf.addfile(info, io.BytesIO(glb))
    (root / "truncated.tar.gz").write_bytes(b"\x1f\x8b\x08\x00" + bytes(30))
    return {"traversal.zip!/../../evil.glb": "unsafe_member_path", "bomb.zip!/huge.glb": "archive_bomb",
            "encrypted.zip!/enc/model.glb": "encrypted_member", "truncated.zip": "corrupt_archive",
            "traversal.tar!//etc/evil.glb": "unsafe_member_path", "truncated.tar.gz": "corrupt_archive"}


def test_bad_archives_are_one_rejection_each(tmp_path):
    if not (CORPUS / "khronos/RiggedFigure.glb").is_file():
        pytest.skip("corpus not found")
    raw = tmp_path / "raw"
    raw.mkdir()
    expected = bad_archives(raw)
    with zipfile.ZipFile(raw / "good.zip", "w") as zf:
        zf.write(CORPUS / "khronos/CesiumMan.glb", "CesiumMan.glb")
    summary = curate(raw, tmp_path / "out", CurateConfig(workers=1))
    records = manifest(tmp_path / "out")
    assert records["good.zip!/CesiumMan.glb"]["status"] == "accepted"
    assert set(records) == {*expected, "good.zip!/CesiumMan.glb"}
    for path, reason in expected.items():
        assert (records[path]["status"], records[path]["reason"]) == ("rejected", reason), records[path]
        assert records[path]["detail"]
    assert summary.counts["rejected"] == len(expected)
    assert not (tmp_path / "evil.glb").exists() and not list(raw.rglob("evil.glb"))


def test_7z_member_loads(tmp_path):
    py7zr = pytest.importorskip("py7zr")
    if not (CORPUS / "khronos/RiggedFigure.glb").is_file():
        pytest.skip("corpus not found")
    with py7zr.SevenZipFile(tmp_path / "pack.7z", "w") as z:
        z.write(CORPUS / "khronos/RiggedFigure.glb", "figs/RiggedFigure.glb")
    asset = rigbench.load(f"{tmp_path}/pack.7z!/figs/RiggedFigure.glb")[0]
    assert asset.asset_id == rigbench.load(CORPUS / "khronos/RiggedFigure.glb")[0].asset_id
    with pytest.raises(LoadError, match="no such member"):
        rigbench.load(f"{tmp_path}/pack.7z!/figs/other.glb")
