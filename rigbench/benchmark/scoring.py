"""Scoring a method: predictions against a ground-truth split, one row per asset.

``read_ground_truth`` reads a curated dataset's split shards
(``OUT/splits/{split}-*.parquet``, coordinates in the normalized frame);
``score_predictions`` maps each prediction from its ``frame`` to the
normalized one (``frames``), optionally applies a peer's preprocessing to
both sides (``peer_preprocess``), scores every ground-truth asset with
``metrics.score_bones`` and returns a ``RESULTS_SCHEMA`` table (plus the
columns ``name``, ``n_trees``, ``pred_file``) whose metadata records what
it was scored against: the dataset and split fingerprints, split,
protocol, taus, frame and preprocessing, and the four-way file accounting
(scored, failed, unmatched, ignored). An asset whose prediction is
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
from .hub.frames import FRAMES, affine, fit_problem
from .hub.inputs import InputsIndex
from .hub.predictions import Prediction, PredictionSet
from .metrics import DEFAULT_TAU, METRICS, PROTOCOLS, score_bones
from .peer_preprocess import PEER_PREPROCESS, preprocess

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
    source: list[str]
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
    cols = ["asset_id", "source", "category", "format", "joints", "parents", "center", "scale"]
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
        source=table.column("source").to_pylist(),
        category=table.column("category").to_pylist(),
        format=table.column("format").to_pylist(),
        joints=[flat[offsets[i] : offsets[i + 1]] for i in range(n)],
        parents=[p_flat[p_off[i] : p_off[i + 1]] for i in range(n)],
        center=np.asarray(table.column("center").to_pylist(), dtype=np.float64).reshape(n, 3),
        scale=table.column("scale").to_numpy().astype(np.float64),
    )


@dataclass(frozen=True)
class ResultsMeta:
    """What a results table was scored with; stored in its Parquet metadata.

    ``files``: the four-way accounting of the predictions' files (or rows),
    ``{"scored", "failed", "unmatched", "ignored"}``; ``unmatched``: (file,
    why) pairs; ``misfit``: how many valid predictions did not fit the frame
    and ``likely_frame`` the frame they would fit. Fields added after the
    first release have defaults, so older results still read.
    """

    method: str
    protocol: str
    taus: tuple[float, ...]
    split: str
    frame: str
    gt: str
    predictions: str
    unknown_ids: tuple[str, ...] = field(default=())  # predicted ids not in the split
    ignored: tuple[str, ...] = field(default=())  # files in the folder that name no prediction
    dataset_fingerprint: str | None = None
    split_fingerprint: str | None = None
    peer_preprocess: str = "none"
    inputs: str | None = None
    files: dict = field(default_factory=dict)
    unmatched: tuple[tuple[str, str], ...] = field(default=())
    misfit: int = 0
    likely_frame: str | None = None

    def to_json(self) -> str:
        d = dict(self.__dict__)
        d.update(taus=list(self.taus), unknown_ids=list(self.unknown_ids), ignored=list(self.ignored),
                 unmatched=[list(x) for x in self.unmatched])
        return json.dumps(d)

    @classmethod
    def from_json(cls, text: str | bytes) -> ResultsMeta:
        d = json.loads(text)
        known = {k: v for k, v in d.items() if k in cls.__dataclass_fields__}
        return cls(**{**known, "taus": tuple(d["taus"]), "unknown_ids": tuple(d["unknown_ids"]),
                      "ignored": tuple(d["ignored"]),
                      "unmatched": tuple(tuple(x) for x in d.get("unmatched", ()))})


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


def _fingerprints(root: Path) -> tuple[str | None, str | None]:
    from ..dataset.generations import dataset_fingerprint, split_fingerprint

    out = []
    for fn in (dataset_fingerprint, split_fingerprint):
        try:
            out.append(fn(root))
        except (RigbenchError, OSError, KeyError):
            out.append(None)
    return out[0], out[1]


def _likely_frame(joints: np.ndarray, i: int, gt: GroundTruth, inputs: InputsIndex | None) -> str | None:
    """The first frame in which raw prediction ``joints`` would fit asset ``i``, or None."""
    entry = inputs.by_id.get(gt.asset_ids[i]) if inputs is not None else None
    for frame in FRAMES:
        if frame != "normalized" and frame != "original" and entry is None:
            continue
        a, b = affine(frame, gt.center[i], gt.scale[i], entry)
        if fit_problem(joints * a + b) is None:
            return frame
    return None


def score_predictions(
    gt: GroundTruth,
    preds: PredictionSet,
    *,
    taus: float | Sequence[float] = (DEFAULT_TAU,),
    protocol: str = "rignet",
    frame: str = "normalized",
    peer_preprocess: str = "none",
    inputs: InputsIndex | None = None,
    method: str = "method",
    predictions: str = "",
    progress: Callable[[Iterable[int]], Iterable[int]] | None = None,
) -> pa.Table:
    """Score every asset of ``gt``; returns a results table, one row per GT asset.

    Each prediction is mapped from ``frame`` to the normalized one
    (``frames.affine``; ``input`` and the peer frames need ``inputs``).
    ``peer_preprocess="magicarticulate"`` runs their merge / connectivity
    steps on both sides before scoring. Predictions for ids that are not in
    ``gt`` are not scored; they are listed in the metadata (``unknown_ids``)
    and counted unmatched. ``progress`` wraps the asset loop.
    """
    if protocol not in PROTOCOLS:
        raise RigbenchError(f"protocol must be one of {', '.join(PROTOCOLS)}, got {protocol!r}")
    if frame not in FRAMES:
        raise RigbenchError(f"frame must be one of {', '.join(FRAMES)}, got {frame!r}")
    if peer_preprocess not in PEER_PREPROCESS:
        raise RigbenchError(f"peer preprocess must be one of {', '.join(PEER_PREPROCESS)}, got {peer_preprocess!r}")
    t = _normalize_taus(taus)
    cols = metric_columns(t)
    schema = _schema(t)
    data: dict[str, list] = {name: [] for name in schema.names}
    entries = inputs.by_id if inputs is not None else {}
    if frame in ("input", "rignet", "unirig", "magicarticulate", "puppeteer"):
        if inputs is None:
            affine(frame, gt.center[0], gt.scale[0], None)  # raises the one-line "needs the index" error
        lacking = [k for k in gt.asset_ids if k in preds.by_id and preds.by_id[k].ok and k not in entries]
        if lacking:
            raise RigbenchError(f"{inputs.folder}: the export-inputs index has no entry for {len(lacking)} predicted "
                                f"asset(s) of split '{gt.split}' (e.g. {lacking[0][:12]}); export that split")
    misfit, likely = 0, {}
    loop = range(len(gt)) if progress is None else progress(range(len(gt)))
    for i in loop:
        asset_id = gt.asset_ids[i]
        pred = preds.by_id.get(asset_id)
        if pred is None:
            pred = Prediction(asset_id, "", reason="missing_prediction", detail="no prediction for this asset")
        if pred.ok:
            a, b = affine(frame, gt.center[i], gt.scale[i], entries.get(asset_id))
            pj, pp = pred.joints * a + b, pred.parents
            if fit_problem(pj) is not None:
                misfit += 1
                guess = _likely_frame(pred.joints, i, gt, inputs)
                likely[guess] = likely.get(guess, 0) + 1
        else:
            pj, pp = np.zeros((0, 3)), np.zeros(0, np.int64)
        sj, sb = preprocess(pj, pp, peer_preprocess)
        gj, gb = preprocess(gt.joints[i], gt.parents[i], peer_preprocess)
        scores = score_bones(sj, sb, gj, gb, taus=t, protocol=protocol)
        values = [v for m in PER_TAU for v in np.asarray(scores[m]).tolist()] + [
            scores[m] for m in METRICS if not METRICS[m].per_tau
        ]
        for name, v in zip(cols, values):
            data[name].append(float(v))
        data["asset_id"].append(asset_id)
        data["name"].append(Path(gt.source[i]).name)
        data["category"].append(gt.category[i])
        data["joint_bin"].append(joint_bin(len(gt.joints[i])))
        data["format"].append(gt.format[i])
        data["n_joints"].append(len(gt.joints[i]))
        data["n_pred_joints"].append(len(pj) if pred.ok else None)
        data["n_trees"].append(pred.n_trees if pred.ok else None)
        data["ok"].append(pred.ok)
        data["failure"].append(pred.reason)
        data["detail"].append(pred.detail or None)
        data["pred_file"].append(", ".join(pred.files) or pred.source or None)
        data["pred_joints"].append(pj.astype(np.float32).tolist() if pred.ok else None)
        data["pred_parents"].append(pp.astype(np.int32).tolist() if pred.ok else None)
    known = set(gt.asset_ids)
    unknown = sorted(k for k in preds.by_id if k not in known)
    unmatched = list(preds.unmatched) + [(f, f"asset id {k} is not in split '{gt.split}'")
                                         for k in unknown for f in (preds.by_id[k].files or (k,))]
    files = {"scored": 0, "failed": 0, "unmatched": len(unmatched), "ignored": len(preds.ignored)}
    for k, p in preds.by_id.items():
        if k in known:
            files["scored" if p.ok else "failed"] += max(1, len(p.files))
    dfp, sfp = _fingerprints(gt.root)
    likely_frame = max((k for k in likely if k is not None), key=lambda k: likely[k], default=None)
    meta = ResultsMeta(
        method=method, protocol=protocol, taus=t, split=gt.split, frame=frame, gt=str(gt.root.resolve()),
        predictions=predictions, unknown_ids=tuple(unknown), ignored=tuple(preds.ignored),
        dataset_fingerprint=dfp, split_fingerprint=sfp, peer_preprocess=peer_preprocess,
        inputs=str(inputs.folder) if inputs is not None else None, files=files,
        unmatched=tuple((str(f), str(w)) for f, w in unmatched), misfit=misfit,
        likely_frame=likely_frame if likely_frame != frame else None,
    )
    schema = schema.with_metadata({**(schema.metadata or {}), _META_KEY: meta.to_json().encode()})
    return pa.Table.from_pydict(data, schema=schema)


def _schema(taus: tuple[float, ...]) -> pa.Schema:
    """``results_schema`` plus the asset's source file name, the prediction's tree count and file."""
    schema = results_schema(PER_TAU, taus)
    schema = schema.insert(1, pa.field("name", pa.string()))
    at = schema.get_field_index("ok")
    schema = schema.insert(at, pa.field("n_trees", pa.int32()))
    return schema.insert(schema.get_field_index("detail") + 1, pa.field("pred_file", pa.string()))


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
