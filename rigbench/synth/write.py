"""Write generated assets to files plus a sidecar manifest (``rigbench synth``).

Asset ``i`` goes to ``formats[i % len(formats)]``, except a defect that
format cannot carry (``synth_defects.DEFECT_FORMATS``): it goes to the first
requested format that can, else to the defect's preferred format.
``OUT/synth_manifest.parquet`` (``schema.SYNTH_MANIFEST_SCHEMA``) lists
every file with its asset id as ``rigbench.load`` computes it, category,
joint count, labels, pose flag and the expected reject reason.
"""

from __future__ import annotations

import hashlib
import itertools
import os
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import RigbenchError
from .assets import SynthAsset, band_of, generate
from .defects import DEFECT_FORMATS, write_defect_rignet

__all__ = ["FORMATS", "MANIFEST_NAME", "SynthSummary", "parse_formats", "write_asset", "write_synth"]

MANIFEST_NAME = "synth_manifest.parquet"
# --formats key -> (file suffix, encoding for rigbench.save, loader format name, defect family)
FORMATS: dict[str, tuple[str, str | None, str, str]] = {
    "glb": (".glb", None, "gltf", "glb"),
    "gltf": (".gltf", None, "gltf", "glb"),
    "fbx": (".fbx", "binary", "fbx", "fbx"),
    "fbx-ascii": (".fbx", "ascii", "fbx", "fbx"),
    "usd": (".usd", "binary", "usd", "usd"),
    "usda": (".usda", None, "usd", "usd"),
    "rignet": (".obj", None, "rignet", "rignet"),
}


@dataclass
class SynthSummary:
    """What a run wrote: counts per category, joint-count band, format and defect."""

    out: Path
    n: int = 0
    category: Counter = field(default_factory=Counter)
    band: Counter = field(default_factory=Counter)
    format: Counter = field(default_factory=Counter)
    defect: Counter = field(default_factory=Counter)
    label: Counter = field(default_factory=Counter)  # joints per semantic class
    posed: int = 0


def parse_formats(text: str | Sequence[str]) -> tuple[str, ...]:
    """``"glb,fbx"`` -> ("glb", "fbx"); a ``RigbenchError`` naming unknown keys."""
    keys = [k.strip().lower() for k in (text.split(",") if isinstance(text, str) else text) if k.strip()]
    bad = [k for k in keys if k not in FORMATS]
    if bad or not keys:
        raise RigbenchError(f"unknown format {', '.join(bad) or '(none)'} (choose from {', '.join(FORMATS)})")
    return tuple(dict.fromkeys(keys))


def _format_for(i: int, s: SynthAsset, formats: tuple[str, ...]) -> str:
    key = formats[i % len(formats)]
    if s.defect is None or FORMATS[key][3] in DEFECT_FORMATS[s.defect]:
        return key
    return next((k for k in formats if FORMATS[k][3] in DEFECT_FORMATS[s.defect]), DEFECT_FORMATS[s.defect][0])


def write_asset(s: SynthAsset, out: Path, key: str) -> dict:
    """Write one asset as format ``key`` under ``out``; returns its manifest row."""
    from ..formats.writing import save

    suffix, encoding, fmt, family = FORMATS[key]
    path = out / f"{s.name}{suffix}"
    if family == "rignet" and s.defect in ("non_finite", "multiple_roots", "duplicate_joint_names"):
        obj, rig = write_defect_rignet(s.asset, s.defect, path)
    else:
        save(s.asset, path, pose=s.pose, encoding=encoding)
        obj, rig = path, path.with_name(path.stem + "_rig.txt")
    if family == "rignet":
        # The RigNet loader's id: the rig file's bytes, then the OBJ's.
        asset_id = hashlib.sha256(rig.read_bytes() + obj.read_bytes()).hexdigest()
    else:
        asset_id = hashlib.sha256(path.read_bytes()).hexdigest()
    sk = s.asset.skeleton
    return {
        "file": path.relative_to(out).as_posix(),
        "asset_id": asset_id,
        "name": s.name,
        "category": s.asset.category,
        "format": fmt,
        "n_joints": sk.n_joints,
        "n_vertices": len(s.asset.vertices),
        "n_faces": len(s.asset.faces),
        "band": band_of(sk.n_joints),
        "defect": s.defect,
        "expected_reason": s.defect,
        "posed": s.pose is not None and family != "rignet",
        "labels": list(sk.labels or ()),
    }


def write_manifest(rows: list[dict], out: Path) -> Path:
    """``OUT/synth_manifest.parquet``, written to a temporary name and renamed."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..schema import SYNTH_MANIFEST_SCHEMA

    path = out / MANIFEST_NAME
    tmp = out / f".{MANIFEST_NAME}.tmp"
    pq.write_table(pa.Table.from_pylist(rows, schema=SYNTH_MANIFEST_SCHEMA), tmp, compression="zstd")
    os.replace(tmp, path)
    return path


def write_synth(
    out: str | Path,
    n: int,
    seed: int = 0,
    *,
    formats: Sequence[str] = ("glb", "fbx", "usd", "rignet"),
    categories: Sequence[str] | None = None,
    defect_rate: float = 0.0,
    posed: float = 0.5,
    assets: Iterable[SynthAsset] | None = None,
    on_asset: Callable[[int], None] | None = None,
) -> SynthSummary:
    """Generate ``n`` assets (or write ``assets``) into ``out`` and write the manifest.

    Raises ``RigbenchError`` for a bad format list, category or rate, or an
    output path that is not a directory.
    """
    out = Path(out)
    formats = parse_formats(formats)
    if out.exists() and not out.is_dir():
        raise RigbenchError(f"{out}: not a directory")
    out.mkdir(parents=True, exist_ok=True)
    if assets is None:
        stream = generate(n, seed, categories, defect_rate, posed=posed)
        try:  # a generator checks its arguments on the first draw
            first = next(stream, None)
        except ValueError as err:
            raise RigbenchError(str(err)) from err
        assets = itertools.chain([first] if first is not None else [], stream)
    summary = SynthSummary(out)
    rows = []
    for i, s in enumerate(assets):
        key = _format_for(i, s, formats)
        row = write_asset(s, out, key)
        rows.append(row)
        summary.n += 1
        summary.category[row["category"]] += 1
        summary.band[row["band"]] += 1
        summary.format[key] += 1
        summary.defect[s.defect or "clean"] += 1
        summary.label.update(row["labels"])
        summary.posed += bool(row["posed"])
        if on_asset is not None:
            on_asset(i)
    write_manifest(rows, out)
    return summary
