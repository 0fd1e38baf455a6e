"""Bad input of every format: a typed error and, through the CLI, exit 1 with
one line on stderr naming the file, within 10 s; never a crash or a hang.

Each case runs the real console entry point in a subprocess, so a native
crash (a segfault in a format library) fails the test instead of the run.
"""

from __future__ import annotations

import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import rigbench
from rigbench.errors import LoadError
from tests.conftest import CORPUS

# One file per encoding; small ones, so that every cut stays quick.
SOURCES = [
    "ufbx/maya_game_sausage_7500_binary.fbx",
    "ufbx/maya_game_sausage_6100_binary.fbx",
    "ufbx/maya_game_sausage_7500_ascii.fbx",
    "khronos/RiggedSimple.glb",
    "openusd/testUsdImagingGLUsdSkel__arm.usda",
    "usd-wg/RiggedSimple.usdz",
    "longtail/blend/quaternius__P90.blend",
    "longtail/blend/vrm-addon__poselib_position_pose.blend",  # gzip-compressed
    "longtail/pmx/babylon-mmd__matcap_sample.pmx",
    "longtail/dae/assimp__library_animation_clips.dae",
]
CUTS = 10
# Compressed glTF (Draco from the corpus; meshopt written here) and archives
# (a member named ``archive!/inner``) get the same treatment.
DRACO = "longtail/gltf-compressed/quaternius__Mech_RaeTheRedPanda-transformed.glb"
ARCHIVES = {".zip": "zip", ".tar.gz": "w:gz", ".tar": "w", ".7z": "7z"}


def cli(path: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", "import sys; from rigbench.cli import main; sys.exit(main())", "inspect", str(path)],
        capture_output=True, text=True, timeout=10,
    )


def make_cases(tmp: Path) -> list[Path]:
    rng = np.random.default_rng(0)
    cases = []
    for rel in SOURCES:
        data = (CORPUS / rel).read_bytes()
        name = Path(rel).name
        for k, cut in enumerate(np.linspace(1, len(data) - 1, CUTS).astype(int)):
            p = tmp / f"cut{k}_{name}"
            p.write_bytes(data[:cut])
            cases.append(p)
    for ext in (".fbx", ".glb", ".gltf", ".usda", ".usdc", ".usdz", ".vrm", ".blend", ".pmx", ".pmd", ".dae"):
        p = tmp / f"random{ext}"
        p.write_bytes(rng.integers(0, 256, 4096, dtype=np.uint8).tobytes())
        cases.append(p)
        p = tmp / f"empty{ext}"
        p.write_bytes(b"")
        cases.append(p)
    # Wrong extension: real files of one format named as another.
    for rel, ext in (("khronos/RiggedSimple.glb", ".fbx"), ("ufbx/maya_game_sausage_7500_binary.fbx", ".glb"),
                     ("openusd/testUsdImagingGLUsdSkel__arm.usda", ".gltf"), ("khronos/RiggedSimple.glb", ".usdc"),
                     ("khronos/RiggedSimple.glb", ".blend"), ("ufbx/maya_game_sausage_7500_binary.fbx", ".pmx"),
                     ("longtail/pmx/babylon-mmd__matcap_sample.pmx", ".pmd"),
                     ("longtail/blend/quaternius__P90.blend", ".dae"),
                     ("longtail/dae/assimp__box_nested_animation.dae", ".blend")):
        p = tmp / f"wrong_{Path(rel).stem}{ext}"
        p.write_bytes((CORPUS / rel).read_bytes())
        cases.append(p)
    p = tmp / "texture.png"
    p.write_bytes(b"\x89PNG\r\n\x1a\n")
    cases.append(p)
    return cases + compressed_cases(tmp, rng) + archive_cases(tmp, rng)


def cuts(data: bytes, name: str, tmp: Path, member: str | None = None) -> list[Path]:
    out = []
    for k, cut in enumerate(np.linspace(1, len(data) - 1, CUTS).astype(int)):
        p = tmp / f"cut{k}_{name}"
        p.write_bytes(data[:cut])
        out.append(Path(f"{p}!/{member}") if member else p)
    return out


def meshopt_glb(tmp: Path) -> bytes:
    from tests.formats.test_gltf_compressed import Rebuilt, meshopt_encode, write_meshopt

    g = Rebuilt(CORPUS / "khronos/RiggedSimple.glb")
    meshopt_encode(g)
    return write_meshopt(g, tmp / "meshopt_source.glb").read_bytes()


def compressed_cases(tmp: Path, rng) -> list[Path]:
    out = cuts((CORPUS / DRACO).read_bytes(), "draco.glb", tmp) + cuts(meshopt_glb(tmp), "meshopt.glb", tmp)
    # A valid GLB whose Draco / meshopt payload is random bytes.
    draco = bytearray((CORPUS / DRACO).read_bytes())
    draco[len(draco) // 2:] = rng.integers(0, 256, len(draco) - len(draco) // 2, dtype=np.uint8).tobytes()
    (tmp / "random_payload_draco.glb").write_bytes(bytes(draco))
    return [*out, tmp / "random_payload_draco.glb"]


def archive(kind: str, name: str, data: bytes, path: Path) -> Path:
    import io
    import tarfile
    import zipfile

    if kind == "zip":
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr(name, data)
    elif kind == "7z":
        py7zr = pytest.importorskip("py7zr")
        with py7zr.SevenZipFile(path, "w") as z:
            z.writestr(data, name)
    else:
        with tarfile.open(path, kind) as tf:
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tf.addfile(info, io.BytesIO(data))
    return path


def archive_cases(tmp: Path, rng) -> list[Path]:
    glb = (CORPUS / "khronos/RiggedSimple.glb").read_bytes()
    out = []
    for ext, kind in ARCHIVES.items():
        whole = archive(kind, "m/RiggedSimple.glb", glb, tmp / f"whole{ext}").read_bytes()
        out += cuts(whole, f"a{ext}", tmp, "m/RiggedSimple.glb")
        p = tmp / f"random{ext}"
        p.write_bytes(rng.integers(0, 256, 4096, dtype=np.uint8).tobytes())
        out.append(Path(f"{p}!/m/RiggedSimple.glb"))
    # Wrong extension: a tar.gz named .zip, a zip named .7z; a member that is not there.
    (tmp / "targz_named.zip").write_bytes((tmp / "whole.tar.gz").read_bytes())
    (tmp / "zip_named.7z").write_bytes((tmp / "whole.zip").read_bytes())
    out += [Path(f"{tmp}/targz_named.zip!/m/RiggedSimple.glb"), Path(f"{tmp}/zip_named.7z!/m/RiggedSimple.glb"),
            Path(f"{tmp}/whole.zip!/m/missing.glb")]
    # Known formats rigbench does not read.
    for ext in (".x", ".md5mesh", ".iqm", ".3ds"):
        p = tmp / f"model{ext}"
        p.write_bytes(rng.integers(0, 256, 512, dtype=np.uint8).tobytes())
        out.append(p)
    return out


def test_bad_inputs_give_one_line_errors(corpus, tmp_path):
    cases = make_cases(tmp_path)
    # A truncated file may still be loadable (a cut inside trailing data the
    # loader never reads); then it must load cleanly, with exit 0.
    # One case per core: more would make the 10 s per-case limit measure the queue, not the loader.
    with ThreadPoolExecutor(os.cpu_count() or 2) as pool:
        results = list(pool.map(cli, cases))
    problems = []
    for path, res in zip(cases, results):
        if res.returncode == 0:
            continue
        lines = res.stderr.strip().splitlines()
        if res.returncode != 1 or len(lines) != 1 or str(path) not in lines[0] or "Traceback" in res.stderr:
            problems.append(f"{path.name}: rc={res.returncode} stderr={res.stderr[-300:]!r}")
    assert not problems, "\n".join(problems)
    rejected = sum(r.returncode == 1 for r in results)
    assert rejected >= len(cases) - (len(SOURCES) + 2 + len(ARCHIVES)) * 2  # nearly every cut must be rejected
    by_name = {p.name: r for p, r in zip(cases, results)}
    assert "known format rigbench cannot read" in by_name["model.3ds"].stderr
    assert "no such member" in by_name["missing.glb"].stderr


@pytest.mark.parametrize("name", ["random.fbx", "random.glb", "random.usda", "empty.usdz", "random.blend", "random.pmx",
                                  "random.pmd", "random.dae"])
def test_bad_inputs_typed_in_process(tmp_path, name):
    p = tmp_path / name
    p.write_bytes(b"" if name.startswith("empty") else np.random.default_rng(1).bytes(2048))
    with pytest.raises(LoadError) as info:
        rigbench.load(p)
    assert str(p) in str(info.value)


def test_draco_file_now_loads(corpus):
    # It was rejected ("no decoder") before Draco decoding; now it is a normal asset.
    path = corpus / "bad" / "Astronaut_BarbaraTheBee-transformed.glb"
    res = cli(path)
    assert res.returncode == 0, res.stderr
