"""rigbench/commands/export.py: ``rigbench export IN OUT`` on real corpus files."""

from __future__ import annotations

import numpy as np
import pytest

import rigbench
from rigbench.cli import main


def test_export_glb_to_fbx_reproduces_the_joints(corpus, tmp_path, capsys):
    src = corpus / "khronos" / "RiggedSimple.glb"
    (original,) = rigbench.load(src)
    out = tmp_path / "RiggedSimple.fbx"
    assert main(["export", str(src), str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    (loaded,) = rigbench.load(out)
    assert loaded.skeleton.names == original.skeleton.names
    np.testing.assert_array_equal(loaded.skeleton.parents, original.skeleton.parents)
    np.testing.assert_allclose(loaded.skeleton.joints, original.skeleton.joints, rtol=0, atol=1e-12)
    assert loaded.vertices.shape == original.vertices.shape


@pytest.mark.parametrize(("name", "target", "encoding"), [
    ("khronos/CesiumMan.glb", "a.fbx", "ascii"),
    ("khronos/RiggedFigure.glb", "a.usda", None),
    ("ufbx/maya_game_sausage_7500_binary.fbx", "a.glb", None),
    ("openusd/doxygen__skinnedArm.usda", "a.gltf", None),
])
def test_export_between_formats(corpus, tmp_path, name, target, encoding):
    (original,) = rigbench.load(corpus / name)
    args = ["export", str(corpus / name), str(tmp_path / target)] + (["--encoding", encoding] if encoding else [])
    assert main(args) == 0
    (loaded,) = rigbench.load(tmp_path / target)
    extent = float(np.ptp(original.skeleton.joints, axis=0).max())
    assert np.abs(loaded.skeleton.joints - original.skeleton.joints).max() <= 1e-6 * extent
    np.testing.assert_array_equal(loaded.skeleton.parents, original.skeleton.parents)
    n, v = original.skeleton.n_joints, len(original.vertices)
    assert np.abs(loaded.skin.dense(v, n) - original.skin.dense(v, n)).max() <= 1e-5


def test_export_help_has_an_example(capsys):
    assert main(["export", "--help"]) == 0
    assert "Example: rigbench export" in capsys.readouterr().out


def test_export_of_a_bad_input_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"not a glb")
    assert main(["export", str(bad), str(tmp_path / "out.fbx")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("rigbench: error:") and err.count("\n") == 1
    assert not (tmp_path / "out.fbx").exists()
