"""Discovery: every file classified, formats by content, pairs, loops and garbage recorded."""

from __future__ import annotations

import os

import pytest

from rigbench.curation.discover import discover, sniff

GLB_HEAD = b"glTF\x02\x00\x00\x00" + bytes(12)


def make_tree(root):
    (root / "sub" / "deeper").mkdir(parents=True)
    (root / "sub" / "loop").symlink_to(root, target_is_directory=True)  # back to an ancestor
    (root / "alias").symlink_to(root / "sub" / "deeper", target_is_directory=True)
    (root / "broken.fbx").symlink_to(root / "missing.fbx")
    (root / "random.fbx").write_bytes(os.urandom(256))
    (root / "really_glb.fbx").write_bytes(GLB_HEAD)
    (root / "truncated.glb").write_bytes(GLB_HEAD[:10])
    (root / "empty.usda").write_bytes(b"")
    (root / "tex.png").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(8))
    (root / "pack.zip").write_bytes(b"PK\x03\x04" + bytes(20))  # a broken zip: opened, rejected
    (root / "pack.rar").write_bytes(b"Rar!\x1a\x07\x00" + bytes(20))  # not a kind rigbench opens
    (root / "weird.dat").write_bytes(b"Kaydara FBX Binary  \x00\x1a\x00")  # an FBX without its extension
    (root / "sub" / "deeper" / "notes.md").write_text("hello")
    (root / "sub" / "cat.obj").write_text("v 0 0 0\n")
    (root / "sub" / "cat_rig.txt").write_text("joints a 0 0 0\nroot a\n")
    (root / "sub" / "lonely_rig.txt").write_text("joints a 0 0 0\nroot a\n")


def test_every_file_is_an_input_or_skipped_with_a_reason(tmp_path):
    make_tree(tmp_path)
    d = discover(tmp_path)
    inputs = {i.path: i for i in d.inputs}
    skipped = {s.path: s for s in d.skipped}
    assert set(inputs) == {"random.fbx", "really_glb.fbx", "truncated.glb", "empty.usda", "weird.dat",
                           "sub/cat.obj", "sub/lonely_rig.txt"}
    assert inputs["really_glb.fbx"].format == "gltf" and inputs["really_glb.fbx"].by_content
    assert "content is gltf" in inputs["really_glb.fbx"].note
    assert inputs["weird.dat"].format == "fbx" and inputs["weird.dat"].by_content
    assert inputs["random.fbx"].format == "fbx" and not inputs["random.fbx"].by_content  # the loader says why
    assert inputs["sub/cat.obj"].companions == ("sub/cat_rig.txt",)
    assert inputs["sub/lonely_rig.txt"].companions == ()
    reasons = {p: (s.status, s.reason) for p, s in skipped.items()}
    assert reasons == {
        "alias": ("not_an_asset", "duplicate_directory"),
        "broken.fbx": ("failed", "broken_symlink"),
        "pack.rar": ("not_an_asset", "archive"),
        "pack.zip": ("rejected", "corrupt_archive"),
        "sub/cat_rig.txt": ("not_an_asset", "companion"),
        "sub/deeper/notes.md": ("not_an_asset", "document"),
        "sub/loop": ("not_an_asset", "symlink_loop"),
        "tex.png": ("not_an_asset", "texture"),
    }
    assert [i.path for i in d.inputs] == sorted(inputs)


def test_archive_members_are_discovered_like_files(tmp_path):
    import zipfile

    inner = tmp_path / "inner.zip"
    with zipfile.ZipFile(inner, "w") as zf:
        zf.writestr("x.glb", GLB_HEAD)
    with zipfile.ZipFile(tmp_path / "pack.zip", "w") as zf:
        zf.writestr("chars/a.glb", GLB_HEAD)
        zf.writestr("chars/a.png", b"\x89PNG\r\n\x1a\n" + bytes(8))
        zf.writestr("chars/b.fbx", GLB_HEAD)  # by content, as on disk
        zf.writestr("rig/cat.obj", "v 0 0 0\n")
        zf.writestr("rig/cat_rig.txt", "joints a 0 0 0\nroot a\n")
        zf.writestr("nested.zip", inner.read_bytes())
    inner.unlink()
    d = discover(tmp_path)
    inputs = {i.path: i for i in d.inputs}
    assert set(inputs) == {"pack.zip!/chars/a.glb", "pack.zip!/chars/b.fbx", "pack.zip!/rig/cat.obj"}
    assert inputs["pack.zip!/chars/a.glb"].abspath == f"{tmp_path}/pack.zip!/chars/a.glb"
    assert inputs["pack.zip!/chars/b.fbx"].format == "gltf" and inputs["pack.zip!/chars/b.fbx"].by_content
    assert inputs["pack.zip!/rig/cat.obj"].companions == ("pack.zip!/rig/cat_rig.txt",)
    assert {s.path: s.reason for s in d.skipped} == {
        "pack.zip!/chars/a.png": "texture", "pack.zip!/nested.zip": "archive", "pack.zip!/rig/cat_rig.txt": "companion"}


def test_output_folder_inside_raw_is_not_walked(tmp_path):
    (tmp_path / "a.glb").write_bytes(GLB_HEAD)
    (tmp_path / "out" / "shards").mkdir(parents=True)
    (tmp_path / "out" / "shards" / "x.glb").write_bytes(GLB_HEAD)
    d = discover(tmp_path, exclude=[tmp_path / "out"])
    assert [i.path for i in d.inputs] == ["a.glb"] and d.skipped == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads files whatever their mode")
def test_unreadable_file_is_recorded(tmp_path):
    f = tmp_path / "locked.glb"
    f.write_bytes(GLB_HEAD)
    f.chmod(0)
    d = discover(tmp_path)
    assert [(s.path, s.status, s.reason) for s in d.skipped] == [("locked.glb", "failed", "unreadable")]


@pytest.mark.parametrize(("head", "name", "expected"), [
    (GLB_HEAD, "x.vrm", ("gltf", None)),
    (b"; FBX 7.4.0 project file", "x.fbx", ("fbx", None)),
    (b"#usda 1.0\n", "x.usd", ("usd", None)),
    (b"PXR-USDC", "x.usd", ("usd", None)),
    (b"PK\x03\x04", "x.usdz", ("usd", None)),
    (b"PK\x03\x04", "x.zip", (None, "archive")),
    (b'{"asset": {"version": "2.0"}}', "x.gltf", ("gltf", None)),
    (b"\xff\xd8\xff\xe0", "x.jpg", (None, "texture")),
    (b"hello", "x.txt", (None, None)),
])
def test_sniff(head, name, expected):
    assert sniff(head, name) == expected
