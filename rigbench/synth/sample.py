"""The embedded default sample: 24 procedural rigged assets across formats and categories.

It ships as code (the seeded generator of ``curation.synth``) rather than as
files, so the package carries no third-party asset. On first use it is
written once under the cache folder (``$RIGBENCH_CACHE`` or
``~/.cache/rigbench``) with its ``synth_manifest.parquet``, so commands run
on it through the same loaders as on any user file:

- ``sample_dir()``: the folder of all 24 (every category; GLB, FBX, USD and
  RigNet; some posed; three with a defect curation must reject:
  ``terminal_outside_mesh``, ``multiple_roots``, ``too_few_joints``);
- ``sample_path()``: one clean humanoid RigNet file in it (``rigbench inspect``'s default);
- ``sample_asset()``: that file's asset as generated (bind pose, labels set).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from pathlib import Path

from ..skeleton import RiggedAsset

__all__ = ["SAMPLE_PLAN", "sample_asset", "sample_assets", "sample_dir", "sample_path"]

_SEED = 2026
# (category, joint-count band 0/1/2, format, posed, defect), one row per asset.
SAMPLE_PLAN: tuple[tuple[str, int, str, bool, str | None], ...] = (
    ("humanoid", 0, "rignet", False, None),  # sample_path()
    ("humanoid", 1, "glb", True, None),
    ("humanoid", 2, "fbx", True, None),
    ("humanoid", 1, "usd", False, None),
    ("tetrapod", 0, "glb", True, None),
    ("tetrapod", 1, "fbx", False, None),
    ("tetrapod", 2, "usd", True, None),
    ("bird", 0, "rignet", False, None),
    ("bird", 1, "glb", True, None),
    ("bird", 1, "fbx", False, None),
    ("aquatic", 0, "usd", True, None),
    ("aquatic", 1, "rignet", False, None),
    ("aquatic", 1, "glb", False, None),
    ("weapon", 0, "fbx", True, None),
    ("weapon", 1, "usd", False, None),
    ("weapon", 0, "rignet", False, None),
    ("vehicle", 0, "glb", False, None),
    ("vehicle", 1, "fbx", True, None),
    ("vehicle", 0, "usd", False, None),
    ("other", 0, "rignet", False, None),
    ("other", 1, "glb", True, None),
    ("humanoid", 0, "fbx", False, "terminal_outside_mesh"),
    ("tetrapod", 0, "rignet", False, "multiple_roots"),
    ("other", 0, "glb", False, "too_few_joints"),
)


def _root(cache: str | Path | None) -> Path:
    base = Path(cache or os.environ.get("RIGBENCH_CACHE") or Path.home() / ".cache" / "rigbench")
    # Keyed by the generator's source, so a changed generator never reuses a stale sample.
    digest = hashlib.sha256(Path(__file__).read_bytes())
    for module in sorted((Path(__file__).parent / "curation").glob("synth*.py")):
        digest.update(module.read_bytes())
    return base / f"sample-{digest.hexdigest()[:12]}"


def sample_assets() -> list:
    """The 24 ``SynthAsset``s of the sample, in ``SAMPLE_PLAN`` order."""
    from .assets import synthesize

    return [synthesize(i, _SEED, cat, band=band, defect=defect, posed=posed)
            for i, (cat, band, _, posed, defect) in enumerate(SAMPLE_PLAN)]


def sample_asset() -> RiggedAsset:
    """The asset in ``sample_path()``: a clean bind-pose humanoid with semantic labels."""
    from .assets import synthesize

    cat, band, _, posed, defect = SAMPLE_PLAN[0]
    return synthesize(0, _SEED, cat, band=band, defect=defect, posed=posed).asset


def sample_dir(cache: str | Path | None = None) -> Path:
    """The sample folder (written on first use under ``cache``); holds ``synth_manifest.parquet``."""
    from .write import MANIFEST_NAME, write_asset, write_manifest

    root = _root(cache)
    if (root / MANIFEST_NAME).is_file():
        return root
    root.parent.mkdir(parents=True, exist_ok=True)
    # Written beside and renamed, so a concurrent or interrupted first use never leaves half a sample.
    tmp = Path(tempfile.mkdtemp(prefix=".sample-", dir=root.parent))
    try:
        rows = [write_asset(s, tmp, plan[2]) for s, plan in zip(sample_assets(), SAMPLE_PLAN)]
        write_manifest(rows, tmp)
        try:
            os.replace(tmp, root)
        except OSError:  # another process finished first
            if not (root / MANIFEST_NAME).is_file():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return root


def sample_path(cache: str | Path | None = None) -> Path:
    """Path of the sample humanoid's ``.obj`` (a RigNet pair; the sample is written on first use)."""
    return sample_dir(cache) / f"{SAMPLE_PLAN[0][0]}_{_SEED}_{0:06d}.obj"
