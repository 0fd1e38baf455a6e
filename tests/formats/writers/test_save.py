"""rigbench/curation/writers/__init__.py: dispatch, typed errors, atomic writes, RigNet."""

from __future__ import annotations

import os

import numpy as np
import pytest

import rigbench
from rigbench.cli import main
from rigbench.errors import UnsupportedFormatError, WriteError
from rigbench.formats.writing import writers

from . import assert_same_asset, random_asset, random_pose


def test_every_writable_suffix_is_loadable_and_dispatches(tmp_path):
    asset = random_asset(21, n_joints=15)
    assert set(writers()) <= set(rigbench.loaders())
    for suffix, fmt in writers().items():
        path = tmp_path / f"a{suffix}"
        written = rigbench.save(asset, path)
        assert path in written and all(p.is_file() for p in written)
        (loaded,) = rigbench.load(path)
        assert loaded.format == fmt
        assert_same_asset(loaded, asset, leaf_names=fmt == "usd")


def test_rignet_pair_and_pose_ignored(tmp_path):
    asset = random_asset(22, n_joints=9)
    written = rigbench.save(asset, tmp_path / "r.obj", pose=random_pose(22, 9))
    assert [p.name for p in written] == ["r.obj", "r_rig.txt"]
    (loaded,) = rigbench.load(tmp_path / "r_rig.txt")
    assert_same_asset(loaded, asset)


def test_unknown_extension_lists_the_supported_ones(tmp_path):
    with pytest.raises(UnsupportedFormatError) as info:
        rigbench.save(random_asset(1), tmp_path / "a.blend")
    message = str(info.value)
    assert "'.blend'" in message and ".glb" in message and ".fbx" in message and ".usda" in message
    assert "\n" not in message and str(tmp_path / "a.blend") in message


def test_missing_directory_is_one_typed_line(tmp_path):
    target = tmp_path / "nope" / "a.glb"
    with pytest.raises(WriteError, match="does not exist") as info:
        rigbench.save(random_asset(1), target)
    assert str(info.value).startswith(str(target)) and "\n" not in str(info.value)
    assert info.value.code == "write_error"


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root ignores directory permissions")
def test_read_only_directory_is_one_typed_line(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        for suffix in (".glb", ".fbx", ".usdc", ".obj"):
            with pytest.raises(WriteError, match="cannot write"):
                rigbench.save(random_asset(1), ro / f"a{suffix}")
    finally:
        ro.chmod(0o700)


def test_parent_that_is_a_file_is_one_typed_line(tmp_path):
    # Works for root too: no permission bits can make a file a directory.
    (tmp_path / "file").write_text("x")
    for suffix in (".glb", ".fbx", ".usda", "_rig.txt"):
        with pytest.raises(WriteError, match="is not a directory"):
            rigbench.save(random_asset(1), tmp_path / "file" / f"a{suffix}")


def test_failed_write_leaves_no_temporary_and_keeps_the_old_file(tmp_path, monkeypatch):
    from rigbench.formats.gltf import write as gltf

    path = tmp_path / "a.glb"
    rigbench.save(random_asset(1), path)
    before = path.read_bytes()

    def broken(tmp, *args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(type(path), "write_bytes", broken)
    with pytest.raises(WriteError, match="No space left on device"):
        rigbench.save(random_asset(2), path)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["a.glb"]
    assert gltf.encode  # the module stays importable after the failure


def test_success_leaves_only_the_target_with_normal_permissions(tmp_path):
    for suffix in (".glb", ".fbx", ".usdc"):
        rigbench.save(random_asset(3), tmp_path / f"a{suffix}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.fbx", "a.glb", "a.usdc"]
    assert (tmp_path / "a.glb").stat().st_mode & 0o044  # readable by others, unlike mkstemp's 0600


def test_bad_pose_and_encoding_are_write_errors(tmp_path):
    asset = random_asset(4, n_joints=6)
    with pytest.raises(WriteError, match=r"\(6, 3, 3\)"):
        rigbench.save(asset, tmp_path / "a.glb", pose=np.zeros((5, 3, 3)))
    with pytest.raises(WriteError, match="not a rotation"):
        rigbench.save(asset, tmp_path / "a.fbx", pose=np.full((6, 3, 3), 0.5))
    with pytest.raises(WriteError, match="encoding must be"):
        rigbench.save(asset, tmp_path / "a.fbx", encoding="utf8")
    with pytest.raises(WriteError, match=r"\.glb files are binary"):
        rigbench.save(asset, tmp_path / "a.glb", encoding="ascii")
    assert not list(tmp_path.iterdir())


def test_cli_reports_write_errors_on_one_line(tmp_path, capsys):
    src = tmp_path / "a.glb"
    rigbench.save(random_asset(5), src)
    assert main(["export", str(src), str(tmp_path / "missing" / "b.fbx")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "does not exist" in err and "Traceback" not in err


def test_odd_names_survive_gltf_and_fbx_exactly(tmp_path):
    from dataclasses import replace

    asset = random_asset(23, n_joints=6)
    names = ('say "hi"', "dup", "dup", "ünïcode", "Model::a::b", "tab\tand space")
    asset = replace(asset, skeleton=replace(asset.skeleton, names=names))
    for suffix, encoding in ((".glb", None), (".gltf", None), (".fbx", "binary"), (".fbx", "ascii")):
        path = tmp_path / f"odd_{encoding}{suffix}"
        rigbench.save(asset, path, encoding=encoding)
        (loaded,) = rigbench.load(path)
        assert loaded.skeleton.names == names, (suffix, encoding)
