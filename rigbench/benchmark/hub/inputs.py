"""The ``export-inputs`` index: short names, frames and transforms of exported input files.

``INPUTS/index.csv`` has one row per exported asset::

    name, asset_id, source, category, joint_bin, n_joints, frame, file,
    center_x, center_y, center_z, scale,
    bbox_min_x, bbox_min_y, bbox_min_z, bbox_max_x, bbox_max_y, bbox_max_z

``name`` is the asset's short name (``Cow``, ``Cow-2``, ...: the source
file's stem, unique within the export); ``file`` the exported file;
``frame`` the frame its coordinates are in (``normalized`` or ``original``);
``center`` and ``scale`` the exact transform from that frame to rigbench's
normalized frame, ``normalized = (x - center) / scale`` (center 0 and scale
1 for ``normalized``); ``bbox_*`` the box of the exported geometry (mesh
vertices, or points for ``ply`` / ``npz``) in the file's frame, from which
the peers' own frames are computed (``frames``). ``INPUTS/inputs.json``
records what was exported: dataset and split fingerprints, split, format,
frame and count.
"""

from __future__ import annotations

import csv
import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import RigbenchError

__all__ = ["COLUMNS", "INDEX", "META", "InputEntry", "InputsIndex", "read_inputs", "short_names", "source_stem"]

INDEX = "index.csv"
META = "inputs.json"
COLUMNS = ("name", "asset_id", "source", "category", "joint_bin", "n_joints", "frame", "file",
           "center_x", "center_y", "center_z", "scale",
           "bbox_min_x", "bbox_min_y", "bbox_min_z", "bbox_max_x", "bbox_max_y", "bbox_max_z")


@dataclass(frozen=True)
class InputEntry:
    """One exported input: names, its frame and the transforms (module docstring)."""

    name: str
    asset_id: str
    source: str
    category: str
    joint_bin: str
    n_joints: int
    frame: str
    file: str
    center: tuple[float, float, float]
    scale: float
    bbox_min: tuple[float, float, float]
    bbox_max: tuple[float, float, float]

    def row(self) -> list[str]:
        nums = [*self.center, self.scale, *self.bbox_min, *self.bbox_max]
        return [self.name, self.asset_id, self.source, self.category, self.joint_bin, str(self.n_joints),
                self.frame, self.file, *(repr(float(x)) for x in nums)]

    def to_normalized(self, points: np.ndarray) -> np.ndarray:
        """Points in this file's frame -> rigbench's normalized frame."""
        return (np.asarray(points, np.float64) - np.asarray(self.center)) / self.scale


@dataclass(frozen=True)
class InputsIndex:
    """A read ``index.csv`` (+ ``inputs.json``): entries by asset id and by short name."""

    folder: Path
    by_id: dict[str, InputEntry]
    by_name: dict[str, str]
    meta: dict


_SAFE = re.compile(r"[^A-Za-z0-9_.-]+")


def source_stem(source: str) -> str:
    """``Cow`` for ``animals/Cow.glb`` (and ``Cow`` for ``Cow_rig.txt``: the RigNet pair's name)."""
    name = Path(source.replace("\\", "/")).name
    low = name.lower()
    if low.endswith("_rig.txt"):
        return name[: -len("_rig.txt")]
    return name.split(".")[0] if "." in name else name


def short_names(sources: list[str]) -> list[str]:
    """Unique human names from source paths: the file stem, made file-safe; repeats get ``-2``, ``-3``...

    Deterministic in the order given: the first ``Cow.glb`` is ``Cow``, the
    next ``Cow``-stemmed source ``Cow-2``; a name already taken (a source
    named ``Cow-2``) is skipped over.
    """
    taken: set[str] = set()
    out = []
    for src in sources:
        stem = _SAFE.sub("_", source_stem(src)).strip("._-") or "asset"
        name, k = stem, 1
        while name.lower() in taken:  # case-insensitive file systems
            k += 1
            name = f"{stem}-{k}"
        taken.add(name.lower())
        out.append(name)
    return out


def _triple(row: dict, key: str) -> tuple[float, float, float]:
    return tuple(float(row[f"{key}_{a}"]) for a in "xyz")  # type: ignore[return-value]


def read_inputs(folder: str | Path) -> InputsIndex:
    """Read ``folder/index.csv``; one-line ``RigbenchError`` naming the file when it is missing or bad."""
    folder = Path(folder)
    path = folder / INDEX
    if not path.is_file():
        raise RigbenchError(f"{path}: no export-inputs index here (write one with `rigbench export-inputs`)")
    by_id: dict[str, InputEntry] = {}
    try:
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            missing = [c for c in COLUMNS if c not in (reader.fieldnames or [])]
            if missing:
                raise RigbenchError(f"{path}: not an export-inputs index (no column {missing[0]!r})")
            for row in reader:
                e = InputEntry(row["name"], row["asset_id"], row["source"], row["category"], row["joint_bin"],
                               int(row["n_joints"]), row["frame"], row["file"], _triple(row, "center"),
                               float(row["scale"]), _triple(row, "bbox_min"), _triple(row, "bbox_max"))
                by_id[e.asset_id] = e
    except (OSError, ValueError, KeyError, UnicodeDecodeError, csv.Error) as err:
        raise RigbenchError(f"{path}: unreadable export-inputs index: {err}") from err
    meta = {}
    if (folder / META).is_file():
        try:
            meta = json.loads((folder / META).read_text())
        except (OSError, ValueError) as err:
            raise RigbenchError(f"{folder / META}: unreadable: {err}") from err
    return InputsIndex(folder, by_id, {e.name: e.asset_id for e in by_id.values()}, meta)
