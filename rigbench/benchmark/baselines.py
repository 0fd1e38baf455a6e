"""Non-learned baselines, so a fresh leaderboard has real rows.

- **retrieval**: for each test asset, the training skeleton whose shape
  descriptor is nearest (Euclidean), mapped affinely per axis from its own
  mesh box onto the test mesh box. The descriptor of an asset is its mesh box
  extents (3,) and a D2 shape distribution (Osada et al. 2002): the histogram
  of distances between random pairs of its surface points (the 8,192
  ``points`` of a shard row), 16 bins over [0, sqrt(3)] (the diagonal of the
  unit box), summing to 1. Both parts live in the normalized frame, so they are
  comparable across assets without further scaling.
- **centroid**: one joint at the mesh box centre (the origin of the
  normalized frame). It scores almost nothing: the floor a method must beat.

Pure functions over arrays here; ``run_retrieval`` / ``run_centroid`` read a
dataset and write rigbench JSON predictions (normalized frame), one per id.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from scipy.spatial import cKDTree

from ..dataset.reader import split_files
from ..errors import RigbenchError

__all__ = [
    "D2_BINS",
    "D2_PAIRS",
    "centroid_skeleton",
    "d2_histogram",
    "fit_to_box",
    "nearest",
    "run_centroid",
    "run_retrieval",
    "shape_descriptor",
    "write_json_prediction",
]

D2_BINS = 16
# 4,096 pairs: the histogram's bins then hold ~256 samples each, a noise of
# ~6% per bin, well below the differences between unlike shapes.
D2_PAIRS = 4096
_D2_MAX = float(np.sqrt(3.0))
_EPS = 1e-6  # box extents below this are flat: no stretching along that axis


def d2_histogram(points: np.ndarray, *, pairs: int = D2_PAIRS, seed: int = 0) -> np.ndarray:
    """(D2_BINS,) histogram of |a - b| over ``pairs`` random point pairs, summing to 1.

    points: (N, 3) in the normalized frame, N >= 2 (else all zeros). Seeded,
    so the same points always give the same descriptor.
    """
    p = np.asarray(points, np.float64).reshape(-1, 3)
    if len(p) < 2:
        return np.zeros(D2_BINS)
    rng = np.random.default_rng(seed)
    i, j = rng.integers(0, len(p), (2, pairs))
    d = np.linalg.norm(p[i] - p[j], axis=1)
    hist = np.histogram(np.minimum(d, _D2_MAX), bins=D2_BINS, range=(0.0, _D2_MAX))[0].astype(np.float64)
    return hist / hist.sum()


def shape_descriptor(points: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray) -> np.ndarray:
    """(3 + D2_BINS,) descriptor: mesh box extents, then the D2 histogram of ``points`` (N, 3)."""
    return np.concatenate([np.asarray(box_hi, float) - np.asarray(box_lo, float), d2_histogram(points)])


def fit_to_box(joints: np.ndarray, src_lo, src_hi, dst_lo, dst_hi) -> np.ndarray:
    """Map (J, 3) joints from box [src_lo, src_hi] onto box [dst_lo, dst_hi], per axis.

    x' = (x - c_src) * (e_dst / e_src) + c_dst with c the box centres and e the
    extents; an axis whose source extent is ~0 is only translated.
    """
    src_lo, src_hi, dst_lo, dst_hi = (np.asarray(a, np.float64) for a in (src_lo, src_hi, dst_lo, dst_hi))
    e_src, e_dst = src_hi - src_lo, dst_hi - dst_lo
    factor = np.where(e_src > _EPS, e_dst / np.where(e_src > _EPS, e_src, 1.0), 1.0)
    return (np.asarray(joints, np.float64) - (src_lo + src_hi) / 2) * factor + (dst_lo + dst_hi) / 2


def nearest(train: np.ndarray, query: np.ndarray) -> np.ndarray:
    """(Q,) index of the nearest row of ``train`` (T, D) for each row of ``query`` (Q, D)."""
    return np.asarray(cKDTree(train).query(query, k=1)[1], dtype=np.int64)


def centroid_skeleton(box_lo, box_hi) -> tuple[np.ndarray, np.ndarray]:
    """One joint at the box centre: ((1, 3) joints, (1,) parents)."""
    centre = (np.asarray(box_lo, np.float64) + np.asarray(box_hi, np.float64)) / 2
    return centre[None, :], np.array([-1])


def write_json_prediction(folder: Path, asset_id: str, joints: np.ndarray, parents: np.ndarray) -> Path:
    """Write ``folder/<asset_id>.json`` in rigbench JSON."""
    path = folder / f"{asset_id}.json"
    obj = {"joints": np.asarray(joints, np.float64).round(7).tolist(), "parents": np.asarray(parents).tolist()}
    path.write_text(json.dumps(obj))
    return path


# ----------------------------------------------------------------------- I/O
def _read(root: Path, split: str, columns: list[str]) -> pa.Table:
    files = split_files(root, split)
    try:
        return pa.concat_tables([pq.read_table(f, columns=columns) for f in files])
    except (OSError, pa.ArrowException) as err:
        raise RigbenchError(f"{root}: cannot read the '{split}' split shards: {err}") from err


def _xyz(column: pa.ChunkedArray) -> list[np.ndarray]:
    """A list<fixed_size_list<float, 3>> column -> one (n_i, 3) float64 array per row."""
    arr = column.combine_chunks()
    off = arr.offsets.to_numpy()
    flat = arr.values.flatten().to_numpy(zero_copy_only=False).astype(np.float64).reshape(-1, 3)
    return [flat[off[i] : off[i + 1]] for i in range(len(arr))]


def _boxes(vertices: list[np.ndarray], points: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    src = [v if len(v) else p for v, p in zip(vertices, points)]
    return np.array([s.min(0) for s in src]), np.array([s.max(0) for s in src])


Progress = Callable[[Iterable[int]], Iterable[int]] | None


def run_retrieval(root: str | Path, out: str | Path, *, train_split: str = "train", test_split: str = "test",
                  progress: Progress = None) -> int:
    """Write one retrieval prediction per ``test_split`` asset into ``out``; returns how many."""
    root, out = Path(root), Path(out)
    cols = ["asset_id", "joints", "parents", "vertices", "points"]
    train, test = _read(root, train_split, cols), _read(root, test_split, ["asset_id", "vertices", "points"])
    if train.num_rows == 0:
        raise RigbenchError(f"{root}: the '{train_split}' split is empty; retrieval needs training skeletons")
    tr_pts, te_pts = _xyz(train.column("points")), _xyz(test.column("points"))
    tr_lo, tr_hi = _boxes(_xyz(train.column("vertices")), tr_pts)
    te_lo, te_hi = _boxes(_xyz(test.column("vertices")), te_pts)
    desc = np.array([shape_descriptor(p, lo, hi) for p, lo, hi in zip(tr_pts, tr_lo, tr_hi)])
    query = np.array([shape_descriptor(p, lo, hi) for p, lo, hi in zip(te_pts, te_lo, te_hi)])
    pick = nearest(desc, query.reshape(-1, desc.shape[1]))
    joints, parents = _xyz(train.column("joints")), train.column("parents").to_pylist()
    ids = test.column("asset_id").to_pylist()
    out.mkdir(parents=True, exist_ok=True)
    loop = range(len(ids)) if progress is None else progress(range(len(ids)))
    for i in loop:
        k = pick[i]
        fitted = fit_to_box(joints[k], tr_lo[k], tr_hi[k], te_lo[i], te_hi[i])
        write_json_prediction(out, ids[i], fitted, np.asarray(parents[k]))
    return len(ids)


def run_centroid(root: str | Path, out: str | Path, *, test_split: str = "test", progress: Progress = None) -> int:
    """Write one centroid prediction per ``test_split`` asset into ``out``; returns how many."""
    root, out = Path(root), Path(out)
    test = _read(root, test_split, ["asset_id", "vertices", "points"])
    lo, hi = _boxes(_xyz(test.column("vertices")), _xyz(test.column("points")))
    ids = test.column("asset_id").to_pylist()
    out.mkdir(parents=True, exist_ok=True)
    loop = range(len(ids)) if progress is None else progress(range(len(ids)))
    for i in loop:
        write_json_prediction(out, ids[i], *centroid_skeleton(lo[i], hi[i]))
    return len(ids)
