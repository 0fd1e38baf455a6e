"""Reading and validating predicted skeletons (docs/metrics.md, "Predictions").

Predictions come as a folder of per-asset files named by asset id, or as one
Parquet file:

- ``<id>.json``: rigbench JSON ``{"joints": [[x, y, z], ...], "parents": [...],
  "names": [...]}`` (names optional);
- ``<id>_rig.txt``: RigNet rig text (only its joints and hierarchy are read,
  so the ``.obj`` beside it is not needed);
- ``<id>.<ext>`` for any other rigged file ``rigbench.load`` reads (FBX,
  glTF, USD): its bind-pose skeleton, in the canonical frame (metres);
- one ``.parquet`` file with columns ``asset_id``, ``joints``, ``parents``.

Nothing here raises for a bad *entry*: every prediction comes back as a
``Prediction`` that is either valid (a tree: one root, no cycle, finite
joints, at least one joint) or a failure with a machine-readable ``reason``
and a one-line ``detail``. Only a problem with the input as a whole (no such
path, a Parquet file without the needed columns) raises a ``RigbenchError``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import LoadError, RigbenchError
from ..skeleton import Skeleton, topological_order

__all__ = [
    "FAILURE_REASONS",
    "Prediction",
    "PredictionSet",
    "asset_id_from_name",
    "parse_json_prediction",
    "read_predictions",
    "validate_skeleton",
]

# Every failure reason a scored asset can carry, with what it means.
FAILURE_REASONS = {
    "missing_prediction": "no prediction for a ground-truth asset",
    "empty_file": "the prediction file has no bytes",
    "unreadable": "the file is not valid JSON / rig text / a loadable asset (e.g. truncated)",
    "bad_structure": "the JSON or row lacks joints/parents or has the wrong shapes",
    "empty_skeleton": "the prediction has no joints",
    "non_finite": "a joint coordinate is NaN or infinite",
    "parent_out_of_range": "a parent index is neither -1 nor another joint",
    "cyclic_hierarchy": "the parent links form a cycle",
    "multiple_roots": "the joints form several trees (a skeleton has one root)",
    "duplicate_prediction": "several files or rows predict the same asset",
}

# LoadError codes that name a failure reason of their own; others are "unreadable".
_LOAD_REASONS = {"cyclic_hierarchy": "cyclic_hierarchy", "non_finite": "non_finite", "no_skeleton": "empty_skeleton"}
_JSON = ".json"
_RIG = "_rig.txt"


@dataclass(frozen=True, eq=False)
class Prediction:
    """One predicted skeleton, or why there is none.

    joints: (J, 3) float64 in the frame the file was written in, topologically
    ordered; parents: (J,) int64, parents[0] == -1. Both ``None`` on failure.
    """

    asset_id: str
    source: str
    joints: np.ndarray | None = None
    parents: np.ndarray | None = None
    reason: str | None = None
    detail: str = ""

    @property
    def ok(self) -> bool:
        return self.reason is None


@dataclass
class PredictionSet:
    """Predictions by asset id, plus the files that named no asset rigbench reads."""

    by_id: dict[str, Prediction] = field(default_factory=dict)
    ignored: list[str] = field(default_factory=list)  # files with no prediction suffix


def _fail(asset_id: str, source: str, reason: str, detail: str) -> Prediction:
    assert reason in FAILURE_REASONS, reason
    return Prediction(asset_id, source, reason=reason, detail=detail)


def validate_skeleton(asset_id: str, source: str, joints, parents) -> Prediction:
    """Check one skeleton and return it as a valid ``Prediction`` or a failure.

    joints: (J, 3) numbers; parents: (J,) integers, -1 for the root, any order.
    Failures: bad_structure (shapes/dtypes), empty_skeleton, non_finite,
    parent_out_of_range, cyclic_hierarchy, multiple_roots.
    """
    try:
        j = np.asarray(joints, dtype=np.float64)
        p_raw = np.asarray(parents)
    except (TypeError, ValueError) as err:
        return _fail(asset_id, source, "bad_structure", f"joints/parents are not numeric arrays: {err}")
    if j.size == 0 and p_raw.size == 0:
        return _fail(asset_id, source, "empty_skeleton", "no joints")
    if j.ndim != 2 or j.shape[1] != 3:
        return _fail(asset_id, source, "bad_structure", f"joints must have shape (J, 3), got {j.shape}")
    if p_raw.shape != (len(j),):
        return _fail(asset_id, source, "bad_structure", f"parents must have shape ({len(j)},), got {p_raw.shape}")
    if p_raw.dtype.kind == "f" and np.isfinite(p_raw).all() and (p_raw == np.round(p_raw)).all():
        p_raw = p_raw.astype(np.int64)  # 3.0 from a float array is the integer 3
    if p_raw.dtype.kind not in "iu":
        return _fail(asset_id, source, "bad_structure", f"parents must be integers, got {p_raw.dtype}")
    p = p_raw.astype(np.int64)
    if not np.isfinite(j).all():
        k = int(np.flatnonzero(~np.isfinite(j).all(axis=1))[0])
        return _fail(asset_id, source, "non_finite", f"joint {k} is {j[k].tolist()}")
    bad = (p < -1) | (p >= len(j)) | (p == np.arange(len(j)))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        return _fail(asset_id, source, "parent_out_of_range", f"joint {k} has parent {p[k]} (J = {len(j)})")
    try:
        topological_order(p)
    except RigbenchError as err:  # CyclicHierarchyError
        return _fail(asset_id, source, "cyclic_hierarchy", str(err))
    n_roots = int((p < 0).sum())
    if n_roots != 1:
        return _fail(asset_id, source, "multiple_roots", f"{n_roots} roots")
    # Reorder so parents[k] < k, the record's invariant (names do not matter here).
    skeleton = Skeleton.from_parents(j, p, [f"joint{k}" for k in range(len(j))])
    return Prediction(asset_id, source, skeleton.joints, skeleton.parents.astype(np.int64))


def parse_json_prediction(asset_id: str, source: str, data: bytes) -> Prediction:
    """rigbench JSON bytes -> a ``Prediction`` (valid or failed)."""
    if not data.strip():
        return _fail(asset_id, source, "empty_file", "the file is empty")
    try:
        obj = json.loads(data)
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        return _fail(asset_id, source, "unreadable", f"invalid JSON: {err}")
    if not isinstance(obj, dict) or "joints" not in obj or "parents" not in obj:
        return _fail(asset_id, source, "bad_structure", 'expected an object with "joints" and "parents"')
    joints, parents = obj["joints"], obj["parents"]
    if not isinstance(joints, list) or not isinstance(parents, list):
        return _fail(asset_id, source, "bad_structure", '"joints" and "parents" must be lists')
    if any(isinstance(x, bool) or not isinstance(x, int | float) for x in parents):
        return _fail(asset_id, source, "bad_structure", '"parents" must be a list of integers')
    try:
        arr = np.asarray(joints, dtype=np.float64)
    except (TypeError, ValueError):
        return _fail(asset_id, source, "bad_structure", '"joints" must be a list of [x, y, z] numbers')
    return validate_skeleton(asset_id, source, arr.reshape(0, 3) if arr.size == 0 else arr, parents)


def _parse_rig_prediction(asset_id: str, source: str, data: bytes) -> Prediction:
    from ..formats.rignet import parse_rig

    if not data.strip():
        return _fail(asset_id, source, "empty_file", "the file is empty")
    try:
        skeleton, _, n_trees = parse_rig(data.decode("utf-8"))
    except UnicodeDecodeError as err:
        return _fail(asset_id, source, "unreadable", f"not UTF-8 text: {err}")
    except LoadError as err:
        reason = _LOAD_REASONS.get(err.code, "unreadable")
        return _fail(asset_id, source, reason, err.reason)
    except ValueError as err:
        return _fail(asset_id, source, "unreadable", f"bad rig text: {err}")
    if n_trees > 1:
        return _fail(asset_id, source, "multiple_roots", f"{n_trees} roots")
    return validate_skeleton(asset_id, source, skeleton.joints, skeleton.parents)


def _load_asset_prediction(asset_id: str, path: Path, source: str) -> Prediction:
    from ..formats.reading import load

    if path.stat().st_size == 0:
        return _fail(asset_id, source, "empty_file", "the file is empty")
    try:
        assets = load(path)
    except LoadError as err:
        reason = _LOAD_REASONS.get(err.code, "unreadable")
        return _fail(asset_id, source, reason, err.reason)
    if len(assets) != 1:
        return _fail(asset_id, source, "unreadable", f"the file holds {len(assets)} assets, expected 1")
    asset = assets[0]
    if asset.n_trees > 1:
        return _fail(asset_id, source, "multiple_roots", f"{asset.n_trees} bone trees")
    return validate_skeleton(asset_id, source, asset.skeleton.joints, asset.skeleton.parents)


def _suffixes() -> list[str]:
    from ..formats.reading import loaders

    return sorted({_JSON, _RIG, *loaders()}, key=len, reverse=True)


def asset_id_from_name(name: str) -> tuple[str, str] | None:
    """``("<id>", suffix)`` for a prediction file name, or None if rigbench reads no such file."""
    low = name.lower()
    for suffix in _suffixes():
        if low.endswith(suffix) and len(name) > len(suffix):
            return name[: -len(suffix)], suffix
    return None


def _read_file(asset_id: str, suffix: str, path: Path, source: str) -> Prediction:
    if suffix == _JSON:
        return parse_json_prediction(asset_id, source, path.read_bytes())
    if suffix == _RIG:
        return _parse_rig_prediction(asset_id, source, path.read_bytes())
    return _load_asset_prediction(asset_id, path, source)


def _read_folder(folder: Path) -> PredictionSet:
    out = PredictionSet()
    groups: dict[str, list[tuple[str, Path]]] = {}
    from ..dataset.outputs import is_bookkeeping

    # failures.jsonl (predict) and X.summary.json beside X.parquet (score) are bookkeeping, not predictions.
    for path in sorted(p for p in folder.iterdir() if p.is_file() and not p.name.startswith(".")
                       and not is_bookkeeping(p)):
        named = asset_id_from_name(path.name)
        if named is None:
            out.ignored.append(path.name)
            continue
        groups.setdefault(named[0], []).append((named[1], path))
    for asset_id, files in groups.items():
        suffixes = {s for s, _ in files}
        if len(files) == 2 and suffixes == {_RIG, ".obj"}:
            files = [f for f in files if f[0] == _RIG]  # a RigNet pair: the rig is the prediction
        if len(files) > 1:
            names = ", ".join(p.name for _, p in files)
            out.by_id[asset_id] = _fail(asset_id, names, "duplicate_prediction", f"several files: {names}")
            continue
        suffix, path = files[0]
        try:
            out.by_id[asset_id] = _read_file(asset_id, suffix, path, path.name)
        except OSError as err:
            out.by_id[asset_id] = _fail(asset_id, path.name, "unreadable", f"cannot read: {err.strerror or err}")
    return out


def _read_parquet(path: Path) -> PredictionSet:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as err:
        raise RigbenchError(f"{path}: cannot read predictions Parquet: {err}") from err
    missing = [c for c in ("asset_id", "joints", "parents") if c not in table.column_names]
    if missing:
        raise RigbenchError(f"{path}: predictions Parquet lacks column(s) {', '.join(missing)}")
    out = PredictionSet()
    ids = table.column("asset_id").to_pylist()
    joints = table.column("joints").to_pylist()
    parents = table.column("parents").to_pylist()
    for row, (asset_id, j, p) in enumerate(zip(ids, joints, parents)):
        source = f"{path.name}#row{row}"
        if asset_id is None:
            out.ignored.append(source)
            continue
        if asset_id in out.by_id:
            out.by_id[asset_id] = _fail(asset_id, source, "duplicate_prediction", f"rows for {asset_id} repeat")
            continue
        if j is None or p is None:
            out.by_id[asset_id] = _fail(asset_id, source, "bad_structure", "joints or parents is null")
            continue
        try:
            # Nulls inside a row become NaN / an invalid parent, so they fail as such.
            j_arr = [[np.nan if v is None else v for v in xyz] if xyz is not None else [np.nan] * 3 for xyz in j]
            arr = np.asarray(j_arr, dtype=np.float64)
            p_arr = np.asarray([-2 if v is None else v for v in p], dtype=np.int64)
        except (TypeError, ValueError):
            out.by_id[asset_id] = _fail(asset_id, source, "bad_structure", "joints must be [x, y, z] lists, "
                                        "parents integers")
            continue
        out.by_id[asset_id] = validate_skeleton(asset_id, source, arr.reshape(0, 3) if arr.size == 0 else arr, p_arr)
    return out


def read_predictions(path: str | Path) -> PredictionSet:
    """Read a predictions folder or Parquet file; every entry valid or a failure.

    Raises ``RigbenchError`` (one line naming ``path``) only when the input as
    a whole is unusable: it does not exist, or is a file that is not Parquet
    or lacks the ``asset_id`` / ``joints`` / ``parents`` columns.
    """
    path = Path(path)
    if path.is_dir():
        return _read_folder(path)
    if not path.exists():
        raise RigbenchError(f"{path}: no such predictions folder or file")
    if path.suffix.lower() != ".parquet":
        raise RigbenchError(f"{path}: predictions must be a folder of per-asset files or one .parquet file")
    return _read_parquet(path)
