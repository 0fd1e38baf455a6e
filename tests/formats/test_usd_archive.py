"""USD archive members: text read from a string (nothing on disk), crate and usdz through a
temporary file that is always removed, and leftovers of a killed process swept."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest

import rigbench
from rigbench.errors import CorruptFileError
from rigbench.formats.usd import source
from tests.conftest import CORPUS

pxr = pytest.importorskip("pxr")

TEXT = CORPUS / "openusd/doxygen__skinnedArm.usda"
USDZ = CORPUS / "usd-wg/RiggedFigure.usdz"


def _leftovers() -> set[str]:
    return {p.name for p in Path(tempfile.gettempdir()).glob(f"{source.PREFIX}{os.getpid()}-*")}


@pytest.fixture
def pack(tmp_path):
    if not TEXT.is_file() or not USDZ.is_file():
        pytest.skip(f"shared corpus not found at {CORPUS}")
    from pxr import Sdf

    crate = tmp_path / "arm.usdc"
    Sdf.Layer.FindOrOpen(str(TEXT)).Export(str(crate))
    path = tmp_path / "pack.zip"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.write(TEXT, "a/arm.usda")
        zf.write(crate, "a/arm.usdc")
        zf.write(TEXT, "a/arm_text.usd")
        zf.write(USDZ, "b/figure.usdz")
        zf.writestr("a/broken.usda", "#usda 1.0\n( bad\n")
    return path


def _same(a, b) -> None:
    np.testing.assert_allclose(a.skeleton.joints, b.skeleton.joints, atol=1e-9)
    np.testing.assert_allclose(a.vertices, b.vertices, atol=1e-9)
    assert a.skeleton.names == b.skeleton.names


def test_members_load_like_the_files(pack, monkeypatch):
    plain_text, plain_z = rigbench.load(TEXT)[0], rigbench.load(USDZ)[0]
    before = _leftovers()
    # The text members never reach a temporary file: fail loudly if one is made.
    made = []
    real = tempfile.mkdtemp
    monkeypatch.setattr(source.tempfile, "mkdtemp", lambda **kw: made.append(kw) or real(**kw))
    for inner in ("a/arm.usda", "a/arm_text.usd"):
        got = rigbench.load(f"{pack}!/{inner}")[0]
        _same(got, plain_text)
        assert got.source == f"{pack}!/{inner}"
    assert made == []
    _same(rigbench.load(f"{pack}!/a/arm.usdc")[0], plain_text)
    _same(rigbench.load(f"{pack}!/b/figure.usdz")[0], plain_z)
    assert len(made) == 2 and _leftovers() == before  # crate and usdz: a temporary file each, removed
    with pytest.raises(CorruptFileError, match=r"broken\.usda: pxr"):
        rigbench.load(f"{pack}!/a/broken.usda")


def test_killed_reader_leftovers_are_swept(tmp_path):
    # A process that makes its folder and dies without cleaning up (as a killed worker would).
    code = ("import os, tempfile; from rigbench.formats.usd.source import PREFIX;"
            "d = tempfile.mkdtemp(prefix=f'{PREFIX}{os.getpid()}-', dir=os.environ['ROOT']);"
            "open(os.path.join(d, 'x.usdc'), 'wb').write(b'PXR-USDC'); os._exit(0)")
    env = dict(os.environ, ROOT=str(tmp_path))
    subprocess.run([sys.executable, "-c", code], check=True, env=env)
    alive = tmp_path / f"{source.PREFIX}{os.getpid()}-mine"
    alive.mkdir()
    assert len(list(tmp_path.glob(f"{source.PREFIX}*"))) == 2
    assert source.sweep_stale(tmp_path) == 1
    assert [p.name for p in tmp_path.iterdir()] == [alive.name]  # this (live) process's folder stays
