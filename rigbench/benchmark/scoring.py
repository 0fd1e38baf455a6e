"""Scoring a method: predictions against a ground-truth split, one row per asset.

``read_ground_truth`` reads a curated dataset's split shards
(``OUT/splits/{split}-*.parquet``, coordinates in the normalized frame);
``score_predictions`` scores every ground-truth asset with ``score_pair``
and returns a ``RESULTS_SCHEMA`` table. An asset whose prediction is
missing or invalid is a **failure**: its row keeps the reason and carries
the values of an empty prediction (P = R = F1 = accuracy = 0, chamfers of one
joint at the box centre), so means over the table penalise it. Aggregation
(means, CIs, breakdowns) lives in ``aggregate``.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..dataset.reader import split_files
from ..errors import RigbenchError
from ..schema import results_schema
from .metrics import DEFAULT_TAU, METRICS, PROTOCOLS, score_pair
from .predictions import Prediction, PredictionSet

__all__ = [
    "FRAMES",
    "JOINT_BINS",
    "PER_TAU",
    "GroundTruth",
    "ResultsMeta",
    "joint_bin",
    "metric_columns",
    "read_ground_truth",
    "read_results",
    "results_meta",
    "score_predictions",
    "write_results",
]

FRAMES = ("normalized", "original")
# Joint-count bin edges (the paper's density levels, docs/split.md).
JOINT_BINS = (5, 50, 150)
PER_TAU = tuple(name for name, spec in METRICS.items() if spec.per_tau)
_META_KEY = b"rigbench_results"


def joint_bin(n: int, edges: Sequence[int] = JOINT_BINS) -> str:
    """The joint-count bin label of ``n`` joints, as ``rigbench split`` labels strata: "5-49", "50-149", "150+"."""
    from ..dataset.bins import bin_labels, joint_bins

    return bin_labels(edges)[int(joint_bins(np.array([n]), edges)[0])]


@dataclass
class GroundTruth:
    """One split's ground truth, N assets, coordinates in the normalized frame.

    joints[i]: (J_i, 3) float64; parents[i]: (J_i,) int64; center: (N, 3) and
    scale: (N,) map the normalized frame back to the canonical one.
    """

    root: Path
    split: str
    asset_ids: list[str]
    category: list[str]
    format: list[str]
    joints: list[np.ndarray]
    parents: list[np.ndarray]
    center: np.ndarray
    scale: np.ndarray

    def __len__(self) -> int:
        return len(self.asset_ids)


def read_ground_truth(root: str | Path, split: str = "test", *, columns: Sequence[str] = ()) -> GroundTruth:
    """Read ``root/splits/{split}-*.parquet``; extra ``columns`` are not needed for scoring.

    Raises a one-line ``RigbenchError`` naming ``root`` when it is not a
    curated dataset, has no such split, or a shard cannot be read.
    """
    root = Path(root)
    files = split_files(root, split)
    cols = ["asset_id", "category", "format", "joints", "parents", "center", "scale"]
    try:
        table = pa.concat_tables([pq.read_table(f, columns=cols) for f in files])
    except (OSError, pa.ArrowException) as err:
        raise RigbenchError(f"{root}: cannot read the '{split}' split shards: {err}") from err
    joints = table.column("joints").combine_chunks()
    offsets = joints.offsets.to_numpy()
    flat = joints.values.flatten().to_numpy(zero_copy_only=False).astype(np.float64).reshape(-1, 3)
    parents = table.column("parents").combine_chunks()
    p_off = parents.offsets.to_numpy()
    p_flat = parents.values.to_numpy(zero_copy_only=False).astype(np.int64)
    n = table.num_rows
    return GroundTruth(
        root=root,
        split=split,
        asset_ids=table.column("asset_id").to_pylist(),
        category=table.column("category").to_pylist(),
        format=table.column("format").to_pylist(),
        joints=[flat[offsets[i] : offsets[i + 1]] for i in range(n)],
        parents=[p_flat[p_off[i] : p_off[i + 1]] for i in range(n)],
        center=np.asarray(table.column("center").to_pylist(), dtype=np.float64).reshape(n, 3),
        scale=table.column("scale").to_numpy().astype(np.float64),
    )


@dataclass(frozen=True)
class ResultsMeta:
    """What a results table was scored with; stored in its Parquet metadata."""

    method: str
    protocol: str
    taus: tuple[float, ...]
    split: str
    frame: str
    gt: str
    predictions: str
    unknown_ids: tuple[str, ...] = field(default=())  # predicted ids not in the split
    ignored: tuple[str, ...] = field(default=())  # files in the folder that name no prediction

    def to_json(self) -> str:
        d = self.__dict__ | {"taus": list(self.taus), "unknown_ids": list(self.unknown_ids)}
        return json.dumps(d | {"ignored": list(self.ignored)})

    @classmethod
    def from_json(cls, text: str | bytes) -> ResultsMeta:
        d = json.loads(text)
        return cls(**{**d, "taus": tuple(d["taus"]), "unknown_ids": tuple(d["unknown_ids"]),
                      "ignored": tuple(d["ignored"])})


def metric_columns(taus: Sequence[float]) -> list[str]:
    """Result column names of every metric: ``f1@0.01`` ... then the chamfers."""
    per_tau = [f"{m}@{t:g}" for m in PER_TAU for t in taus]
    return per_tau + [name for name, spec in METRICS.items() if not spec.per_tau]


def _normalize_taus(taus: float | Sequence[float]) -> tuple[float, ...]:
    t = tuple(float(x) for x in np.atleast_1d(np.asarray(taus, dtype=np.float64)))
    if not t or not all(np.isfinite(x) and x > 0 for x in t):
        raise RigbenchError(f"tau must be one or more positive numbers, got {taus!r}")
    if len({f"{x:g}" for x in t}) != len(t):
        raise RigbenchError(f"tau values repeat: {taus!r}")
    return t


def score_predictions(
    gt: GroundTruth,
    preds: PredictionSet,
    *,
    taus: float | Sequence[float] = (DEFAULT_TAU,),
    protocol: str = "rignet",
    frame: str = "normalized",
    method: str = "method",
    predictions: str = "",
    progress: Callable[[Iterable[int]], Iterable[int]] | None = None,
) -> pa.Table:
    """Score every asset of ``gt``; returns a ``RESULTS_SCHEMA`` table, one row per GT asset.

    ``frame="original"`` maps each prediction by the GT asset's normalization
    ((x - center) / scale) before scoring. Predictions for ids that are not
    in ``gt`` are not scored; they are listed in the metadata (``unknown_ids``).
    ``progress`` wraps the asset loop (e.g. ``rich.progress.track``).
    """
    if protocol not in PROTOCOLS:
        raise RigbenchError(f"protocol must be one of {', '.join(PROTOCOLS)}, got {protocol!r}")
    if frame not in FRAMES:
        raise RigbenchError(f"frame must be one of {', '.join(FRAMES)}, got {frame!r}")
    t = _normalize_taus(taus)
    cols = metric_columns(t)
    data: dict[str, list] = {name: [] for name in results_schema(PER_TAU, t).names}
    empty = Prediction("", "", np.zeros((0, 3)), np.zeros(0, np.int64))
    loop = range(len(gt)) if progress is None else progress(range(len(gt)))
    for i in loop:
        asset_id = gt.asset_ids[i]
        pred = preds.by_id.get(asset_id)
        if pred is None:
            pred = Prediction(asset_id, "", reason="missing_prediction", detail="no prediction for this asset")
        use = pred if pred.ok else empty
        pj = use.joints if frame == "normalized" or not pred.ok else (use.joints - gt.center[i]) / gt.scale[i]
        scores = score_pair(pj, use.parents, gt.joints[i], gt.parents[i], taus=t, protocol=protocol)
        values = [v for m in PER_TAU for v in np.asarray(scores[m]).tolist()] + [
            scores[m] for m in METRICS if not METRICS[m].per_tau
        ]
        for name, v in zip(cols, values):
            data[name].append(float(v))
        data["asset_id"].append(asset_id)
        data["category"].append(gt.category[i])
        data["joint_bin"].append(joint_bin(len(gt.joints[i])))
        data["format"].append(gt.format[i])
        data["n_joints"].append(len(gt.joints[i]))
        data["n_pred_joints"].append(len(pj) if pred.ok else None)
        data["ok"].append(pred.ok)
        data["failure"].append(pred.reason)
        data["detail"].append(pred.detail or None)
        data["pred_joints"].append(pj.astype(np.float32).tolist() if pred.ok else None)
        data["pred_parents"].append(pred.parents.astype(np.int32).tolist() if pred.ok else None)
    known = set(gt.asset_ids)
    meta = ResultsMeta(
        method=method,
        protocol=protocol,
        taus=t,
        split=gt.split,
        frame=frame,
        gt=str(gt.root.resolve()),
        predictions=predictions,
        unknown_ids=tuple(sorted(k for k in preds.by_id if k not in known)),
        ignored=tuple(preds.ignored),
    )
    schema = results_schema(PER_TAU, t)
    schema = schema.with_metadata({**(schema.metadata or {}), _META_KEY: meta.to_json().encode()})
    return pa.Table.from_pydict(data, schema=schema)


def write_results(table: pa.Table, path: str | Path) -> Path:
    """Write a results table to Parquet (zstd), via a temporary name and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(table, tmp, compression="zstd")
    tmp.replace(path)
    return path


def results_meta(table: pa.Table) -> ResultsMeta:
    """The ``ResultsMeta`` a results table carries in its schema metadata."""
    raw = (table.schema.metadata or {}).get(_META_KEY)
    if raw is None:
        raise RigbenchError(f"not a rigbench results table (no {_META_KEY.decode()} metadata)")
    try:
        return ResultsMeta.from_json(raw)
    except (ValueError, TypeError, KeyError) as err:
        raise RigbenchError(f"corrupt rigbench results metadata: {err}") from err


def read_results(path: str | Path) -> tuple[pa.Table, ResultsMeta]:
    """Read a results Parquet written by ``rigbench score``; one-line error if it is not one."""
    path = Path(path)
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as err:
        raise RigbenchError(f"{path}: cannot read results Parquet: {err}") from err
    try:
        return table, results_meta(table)
    except RigbenchError as err:
        raise RigbenchError(f"{path}: {err}") from err
