"""Reading and validating predicted skeletons (docs/benchmark.md, "Predictions").

Predictions come as a folder of per-asset files or as one Parquet file
(columns ``asset_id``, ``joints``, ``parents``). A folder file is matched to
a ground-truth asset by its name (``naming``: asset id, short name of an
``export-inputs`` index, or unique source stem) and read by its kind
(``readers``): rigbench JSON, RigNet / MagicArticulate / Puppeteer rig text,
``.npz`` / ``.npy`` arrays, or any rigged file ``rigbench.load`` reads
(FBX, glTF, USD; skeleton-only files too).

Every file ends up in exactly one of four groups: **scored** (matched and
valid), **failed** (matched, but unreadable or invalid, with a reason),
**unmatched** (its name names no asset of the split, or several) and
**ignored** (not a prediction kind, e.g. a mesh or an image).

Nothing here raises for a bad *entry*: every prediction comes back as a
``Prediction`` that is either valid (finite joints, parents in range, no
cycle, at least one joint; a forest of several trees is valid and flagged
with ``n_trees``) or a failure with a machine-readable ``reason`` and a
one-line ``detail``. Only a problem with the input as a whole (no such
path, a Parquet file without the needed columns) raises a ``RigbenchError``.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import RigbenchError
from ...skeleton import topological_order

__all__ = [
    "FAILURE_REASONS",
    "Prediction",
    "PredictionSet",
    "Resolver",
    "asset_id_from_name",
    "parse_json_prediction",
    "read_predictions",
    "validate_skeleton",
]

# Every failure reason a scored asset can carry, with what it means.
FAILURE_REASONS = {
    "missing_prediction": "no prediction for a ground-truth asset",
    "empty_file": "the prediction file has no bytes",
    "unreadable": "the file is not valid JSON / rig text / arrays / a loadable asset (e.g. truncated)",
    "bad_structure": "the JSON, arrays or row lack joints/parents or have the wrong shapes",
    "empty_skeleton": "the prediction has no joints",
    "non_finite": "a joint coordinate is NaN or infinite",
    "parent_out_of_range": "a parent index is neither -1 nor another joint",
    "cyclic_hierarchy": "the parent links form a cycle",
    "duplicate_prediction": "several files or rows predict the same asset",
}

# name -> (asset id, "") when matched, or (None, why) when not.
Resolver = Callable[[str], tuple[str | None, str]]


@dataclass(frozen=True, eq=False)
class Prediction:
    """One predicted skeleton, or why there is none.

    joints: (J, 3) float64 in the frame the file was written in, topologically
    ordered; parents: (J,) int64, -1 for each root (``n_trees`` of them). Both
    ``None`` on failure. ``source``: the file name(s) or Parquet row.
    """

    asset_id: str
    source: str
    joints: np.ndarray | None = None
    parents: np.ndarray | None = None
    reason: str | None = None
    detail: str = ""
    n_trees: int = 1
    files: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return self.reason is None


@dataclass
class PredictionSet:
    """Predictions by asset id, plus the entries that are not predictions of any asset.

    ``ignored``: files of no prediction kind; ``unmatched``: (file, why) for
    files whose name matched no asset (or several).
    """

    by_id: dict[str, Prediction] = field(default_factory=dict)
    ignored: list[str] = field(default_factory=list)
    unmatched: list[tuple[str, str]] = field(default_factory=list)


def fail(asset_id: str, source: str, reason: str, detail: str) -> Prediction:
    """A failed ``Prediction`` (``reason`` one of ``FAILURE_REASONS``)."""
    assert reason in FAILURE_REASONS, reason
    return Prediction(asset_id, source, reason=reason, detail=detail)


def validate_skeleton(asset_id: str, source: str, joints, parents) -> Prediction:
    """Check one skeleton and return it as a valid ``Prediction`` or a failure.

    joints: (J, 3) numbers; parents: (J,) integers, -1 for a root, any order.
    Failures: bad_structure (shapes/dtypes), empty_skeleton, non_finite,
    parent_out_of_range, cyclic_hierarchy. Several roots make a forest: valid,
    scored on its bones, ``n_trees`` > 1.
    """
    try:
        j = np.asarray(joints, dtype=np.float64)
        p_raw = np.asarray(parents)
    except (TypeError, ValueError) as err:
        return fail(asset_id, source, "bad_structure", f"joints/parents are not numeric arrays: {err}")
    if j.size == 0 and p_raw.size == 0:
        return fail(asset_id, source, "empty_skeleton", "no joints")
    if j.ndim != 2 or j.shape[1] != 3:
        return fail(asset_id, source, "bad_structure", f"joints must have shape (J, 3), got {j.shape}")
    if p_raw.shape != (len(j),):
        return fail(asset_id, source, "bad_structure", f"parents must have shape ({len(j)},), got {p_raw.shape}")
    if p_raw.dtype.kind == "f" and np.isfinite(p_raw).all() and (p_raw == np.round(p_raw)).all():
        p_raw = p_raw.astype(np.int64)  # 3.0 from a float array is the integer 3
    if p_raw.dtype.kind not in "iu":
        return fail(asset_id, source, "bad_structure", f"parents must be integers, got {p_raw.dtype}")
    p = p_raw.astype(np.int64)
    if not np.isfinite(j).all():
        k = int(np.flatnonzero(~np.isfinite(j).all(axis=1))[0])
        return fail(asset_id, source, "non_finite", f"joint {k} is {j[k].tolist()}")
    bad = (p < -1) | (p >= len(j)) | (p == np.arange(len(j)))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        return fail(asset_id, source, "parent_out_of_range", f"joint {k} has parent {p[k]} (J = {len(j)})")
    try:
        order = topological_order(p)
    except RigbenchError as err:  # CyclicHierarchyError
        return fail(asset_id, source, "cyclic_hierarchy", str(err))
    # Reorder so parents[k] < k, the record's invariant.
    inverse = np.empty_like(order)
    inverse[order] = np.arange(len(order))
    new_parents = np.where(p[order] < 0, -1, inverse[np.maximum(p[order], 0)])
    n_trees = int((p < 0).sum())
    return Prediction(asset_id, source, j[order], new_parents.astype(np.int64), n_trees=n_trees)


def parse_json_prediction(asset_id: str, source: str, data: bytes) -> Prediction:
    """rigbench JSON bytes -> a ``Prediction`` (valid or failed)."""
    if not data.strip():
        return fail(asset_id, source, "empty_file", "the file is empty")
    try:
        obj = json.loads(data)
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        return fail(asset_id, source, "unreadable", f"invalid JSON: {err}")
    if not isinstance(obj, dict) or "joints" not in obj or "parents" not in obj:
        return fail(asset_id, source, "bad_structure", 'expected an object with "joints" and "parents"')
    joints, parents = obj["joints"], obj["parents"]
    if not isinstance(joints, list) or not isinstance(parents, list):
        return fail(asset_id, source, "bad_structure", '"joints" and "parents" must be lists')
    if any(isinstance(x, bool) or not isinstance(x, int | float) for x in parents):
        return fail(asset_id, source, "bad_structure", '"parents" must be a list of integers')
    try:
        arr = np.asarray(joints, dtype=np.float64)
    except (TypeError, ValueError):
        return fail(asset_id, source, "bad_structure", '"joints" must be a list of [x, y, z] numbers')
    return validate_skeleton(asset_id, source, arr.reshape(0, 3) if arr.size == 0 else arr, parents)


def asset_id_from_name(name: str) -> tuple[str, str] | None:
    """``(key, suffix)`` for a prediction file name, or None if it is no prediction kind."""
    from .readers import classify

    got = classify(name)
    return None if got is None else (got[0], got[2])


def _identity(key: str) -> tuple[str | None, str]:
    return key, ""


def _read_folder(folder: Path, resolve: Resolver) -> PredictionSet:
    from ...dataset.outputs import is_bookkeeping
    from .inputs import META
    from .readers import classify, read_file

    out = PredictionSet()
    groups: dict[str, list[tuple[str, Path]]] = {}
    for path in sorted(p for p in folder.iterdir() if p.is_file() and not p.name.startswith(".")):
        named = classify(path.name)
        # failures.jsonl (predict), X.summary.json beside X.parquet (score) and export-inputs' inputs.json
        # are bookkeeping, not predictions.
        if named is None or is_bookkeeping(path) or path.name == META:
            out.ignored.append(path.name)
            continue
        key, kind, _ = named
        asset_id, why = resolve(key)
        if asset_id is None:
            out.unmatched.append((path.name, why))
            continue
        groups.setdefault(asset_id, []).append((kind, path))
    for asset_id, files in groups.items():
        names = tuple(p.name for _, p in files)
        if len(files) > 1:
            shown = ", ".join(names)
            out.by_id[asset_id] = Prediction(asset_id, shown, reason="duplicate_prediction",
                                             detail=f"several files: {shown}", files=names)
            continue
        kind, path = files[0]
        try:
            pred = read_file(asset_id, kind, path)
        except OSError as err:
            pred = fail(asset_id, path.name, "unreadable", f"cannot read: {err.strerror or err}")
        out.by_id[asset_id] = Prediction(**{**pred.__dict__, "files": names})
    return out


def _read_parquet(path: Path, resolve: Resolver) -> PredictionSet:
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
    rows: dict[str, list[str]] = {}
    for row, (key, j, p) in enumerate(zip(ids, joints, parents)):
        source = f"{path.name}#row{row}"
        if key is None:
            out.ignored.append(source)
            continue
        asset_id, why = resolve(key)
        if asset_id is None:
            out.unmatched.append((source, why))
            continue
        rows.setdefault(asset_id, []).append(source)
        if len(rows[asset_id]) > 1:
            out.by_id[asset_id] = Prediction(asset_id, source, reason="duplicate_prediction",
                                             detail=f"rows for {key} repeat", files=tuple(rows[asset_id]))
            continue
        if j is None or p is None:
            pred = fail(asset_id, source, "bad_structure", "joints or parents is null")
        else:
            try:
                # Nulls inside a row become NaN / an invalid parent, so they fail as such.
                j_arr = [[np.nan if v is None else v for v in xyz] if xyz is not None else [np.nan] * 3 for xyz in j]
                arr = np.asarray(j_arr, dtype=np.float64)
                p_arr = np.asarray([-2 if v is None else v for v in p], dtype=np.int64)
                pred = validate_skeleton(asset_id, source, arr.reshape(0, 3) if arr.size == 0 else arr, p_arr)
            except (TypeError, ValueError):
                pred = fail(asset_id, source, "bad_structure", "joints must be [x, y, z] lists, parents integers")
        out.by_id[asset_id] = Prediction(**{**pred.__dict__, "files": (source,)})
    return out


def read_predictions(path: str | Path, resolve: Resolver | None = None) -> PredictionSet:
    """Read a predictions folder or Parquet file; every entry valid, failed, unmatched or ignored.

    ``resolve`` maps a file's key (its name without the kind suffix, or a
    Parquet row's ``asset_id``) to a ground-truth asset id (``naming``);
    by default the key is the id. Raises ``RigbenchError`` (one line naming
    ``path``) only when the input as a whole is unusable: it does not exist,
    or is a file that is not Parquet or lacks the needed columns.
    """
    path = Path(path)
    resolve = resolve or _identity
    if path.is_dir():
        return _read_folder(path, resolve)
    if not path.exists():
        raise RigbenchError(f"{path}: no such predictions folder or file")
    if path.suffix.lower() != ".parquet":
        raise RigbenchError(f"{path}: predictions must be a folder of per-asset files or one .parquet file")
    return _read_parquet(path, resolve)
