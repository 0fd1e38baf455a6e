"""Training examples streamed from split shards, never loading a split whole.

A split's shards (``OUT/splits/{split}-*.parquet``) are cut into units (one
Parquet row group, <= 64 rows); each rank of a distributed run reads its own
shards (its own rows of each row group when there are fewer shards than ranks). An epoch
visits the rank's units in a seeded order and each unit's rows in a seeded
order; ``StreamState`` (epoch, unit, row) says where the stream stands, so a
resumed run reads exactly the rows the uninterrupted run would have read.

Each row becomes an ``Example``: points and normals (``n_points`` of the
shard's 8,192 drawn per sample), CLS, bone count and token ids, after the
augmentation (uniform scale, translation, rotation about the up axis Y,
applied to joints, points and normals alike). Rows whose sequence exceeds
the model's block size, or that cannot be tokenized, are skipped and
counted.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import torch

from ..dataset.reader import split_files
from ..errors import RigbenchError
from ..semantics.labels import label_skeleton
from ..skeleton import Skeleton
from ..tokenization.orders import joint_groups, resolve_taxonomy
from ..tokenization.tokenizers import Tokenizer

__all__ = [
    "CLS_NAMES",
    "COLUMNS",
    "Augment",
    "Example",
    "ShardStream",
    "StreamState",
    "cls_of",
    "collate",
    "example_from_row",
    "iter_rows",
    "rows_of",
    "skeleton_groups",
    "split_files",
]

CLS_NAMES = ("humanoid-main", "humanoid-aux", "non-humanoid")
COLUMNS = ["asset_id", "category", "n_joints", "joints", "parents", "names", "labels", "points", "normals"]


@dataclass(frozen=True)
class Augment:
    """Augmentation ranges; ``Augment.none()`` for evaluation."""

    scale: tuple[float, float] = (0.9, 1.05)  # uniform, about the origin (the bbox centre)
    translate: float = 0.03  # per-axis uniform shift, normalized units
    rotate_deg: float = 15.0  # uniform rotation about Y in [-r, r]

    @staticmethod
    def none() -> Augment:
        return Augment((1.0, 1.0), 0.0, 0.0)


@dataclass(frozen=True)
class Example:
    asset_id: str
    points: np.ndarray  # (N, 3) float32
    normals: np.ndarray  # (N, 3) float32
    cls: int
    n_joints: int
    ids: np.ndarray  # (T,) int64, BOS ... EOS


@dataclass(frozen=True)
class StreamState:
    """Position of a stream: the next row is row ``row`` of unit ``unit`` (in epoch order)."""

    epoch: int = 0
    unit: int = 0
    row: int = 0
    batch: int = 0  # batches already served from the length-bucketing pool that starts at this row


def _xyz_rows(column: pa.ChunkedArray | pa.Array) -> list[np.ndarray]:
    # list<fixed_size_list<float32, 3>> -> one (n_i, 3) float32 array per row, without Python lists.
    arr = column.combine_chunks() if isinstance(column, pa.ChunkedArray) else column
    off = arr.offsets.to_numpy()
    flat = arr.values.flatten().to_numpy(zero_copy_only=False).astype(np.float32).reshape(-1, 3)
    return [flat[off[i] : off[i + 1]] for i in range(len(arr))]


def rows_of(table: pa.Table) -> list[dict]:
    """A shard table (``COLUMNS``) -> row dicts with numpy coordinate arrays."""
    xyz = {c: _xyz_rows(table.column(c)) for c in ("joints", "points", "normals") if c in table.column_names}
    plain = table.drop_columns(list(xyz)).to_pylist()
    for i, row in enumerate(plain):
        for c, arrs in xyz.items():
            row[c] = arrs[i]
    return plain


def iter_rows(files: list[Path], columns: list[str] | None = None) -> Iterator[dict]:
    """Rows of ``files`` in order, one row group in memory at a time."""
    for path in files:
        f = pq.ParquetFile(path)
        for g in range(f.num_row_groups):
            yield from rows_of(f.read_row_group(g, columns=columns or COLUMNS))


def skeleton_groups(row: dict) -> tuple[tuple[str, ...], str]:
    """Per-joint labels (the row's, else the rule labeler's) and the taxonomy name."""
    labels = row.get("labels")
    if labels is None:
        sk = Skeleton(np.asarray(row["joints"], np.float64), np.asarray(row["parents"], np.int32),
                      tuple(row["names"]))
        labels = label_skeleton(sk, row["category"])[0]
    return tuple(labels), resolve_taxonomy(labels, row["category"])


def cls_of(category: str, labels: tuple[str, ...], taxonomy_name: str) -> int:
    """0: humanoid with main bones only, 1: humanoid with auxiliary bones, 2: non-humanoid."""
    if category != "humanoid":
        return 2
    groups, _ = joint_groups(labels, len(labels), category)
    return 0 if (groups == 0).all() else 1


def _augment(rng: np.random.Generator, aug: Augment, joints, points, normals):
    a = np.deg2rad(rng.uniform(-aug.rotate_deg, aug.rotate_deg))
    c, s = np.cos(a), np.sin(a)
    rot = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # about Y
    k = rng.uniform(*aug.scale)
    t = rng.uniform(-aug.translate, aug.translate, 3)
    return (joints @ rot.T) * k + t, (points @ rot.T) * k + t, normals @ rot.T


def example_from_row(row: dict, tokenizer: Tokenizer, n_points: int, rng: np.random.Generator,
                     aug: Augment | None = None) -> Example:
    """One row -> an ``Example`` (augmented with ``aug``; raises ``RigbenchError`` if untokenizable)."""
    labels, tax = skeleton_groups(row)
    joints = np.asarray(row["joints"], np.float64)
    points = np.asarray(row["points"], np.float64)
    normals = np.asarray(row["normals"], np.float64)
    if len(points) == 0:
        raise RigbenchError(f"asset {row['asset_id']}: no surface points")
    pick = rng.choice(len(points), n_points, replace=len(points) < n_points)
    points, normals = points[pick], normals[pick]
    if aug is not None:
        joints, points, normals = _augment(rng, aug, joints, points, normals)
    sk = Skeleton(joints, np.asarray(row["parents"], np.int32), tuple(row["names"]))
    ids = tokenizer.encode(sk, labels, row["category"])
    return Example(row["asset_id"], points.astype(np.float32), normals.astype(np.float32),
                   cls_of(row["category"], labels, tax), len(joints), ids)


def collate(examples: list[Example], pad: int) -> dict[str, torch.Tensor]:
    """Stack examples: idx = ids[:-1] PAD-padded, targets = ids[1:] with -1 at padding."""
    T = max(len(e.ids) for e in examples) - 1
    idx = np.full((len(examples), T), pad, dtype=np.int64)
    tgt = np.full((len(examples), T), -1, dtype=np.int64)
    for i, e in enumerate(examples):
        idx[i, : len(e.ids) - 1] = e.ids[:-1]
        tgt[i, : len(e.ids) - 1] = e.ids[1:]
    return {
        "points": torch.from_numpy(np.stack([e.points for e in examples])),
        "normals": torch.from_numpy(np.stack([e.normals for e in examples])),
        "cls": torch.tensor([e.cls for e in examples], dtype=torch.int64),
        "n_joints": torch.tensor([e.n_joints for e in examples], dtype=torch.float32),
        "idx": torch.from_numpy(idx),
        "targets": torch.from_numpy(tgt),
    }


class ShardStream:
    """Endless seeded stream of training batches from one rank's share of a split."""

    def __init__(self, files: list[Path], tokenizer: Tokenizer, *, n_points: int, block_size: int, seed: int,
                 rank: int = 0, world: int = 1, aug: Augment | None = None) -> None:
        self.tokenizer, self.n_points, self.block_size = tokenizer, n_points, block_size
        self.seed, self.rank, self.aug = seed, rank, aug or Augment()
        # Each rank its own shards; with fewer shards than ranks (a small dataset), its own rows
        # of every row group, which keeps the ranks' shares equal.
        mine = files[rank::world] if len(files) >= world else files
        units = []
        for p in mine:
            meta = pq.ParquetFile(p).metadata
            units += [(p, g, np.arange(meta.row_group(g).num_rows)) for g in range(meta.num_row_groups)]
        if len(files) < world:
            units = [(p, g, r[rank::world]) for p, g, r in units]
        self.units = [u for u in units if len(u[2])]
        if not self.units:
            raise RigbenchError(f"rank {rank} of {world}: no training rows in {len(files)} shard(s)")
        self.skipped = 0

    def rows(self, state: StreamState) -> Iterator[tuple[Example, StreamState]]:
        """(example, state after it) forever, from ``state`` on."""
        epoch, u0, r0 = state.epoch, state.unit, state.row
        while True:
            yielded = 0
            order = np.random.default_rng([self.seed, self.rank, epoch]).permutation(len(self.units))
            for ui in range(u0, len(order)):
                path, group, mine = self.units[order[ui]]
                n = len(mine)
                rows = rows_of(pq.ParquetFile(path).read_row_group(group, columns=COLUMNS))
                perm = np.random.default_rng([self.seed, self.rank, epoch, ui]).permutation(n)
                for ri in range(r0, n):
                    rng = np.random.default_rng([self.seed, self.rank, epoch, ui, ri])
                    nxt = StreamState(epoch, ui, ri + 1) if ri + 1 < n else StreamState(epoch, ui + 1, 0)
                    try:
                        ex = example_from_row(rows[mine[perm[ri]]], self.tokenizer, self.n_points, rng, self.aug)
                    except RigbenchError:
                        self.skipped += 1
                        continue
                    if len(ex.ids) > self.block_size:
                        self.skipped += 1
                        continue
                    yielded += 1
                    yield ex, nxt
                r0 = 0
            if not yielded and state.unit == 0 and state.row == 0:
                raise RigbenchError(f"rank {self.rank}: every row was skipped (longer than the block of "
                                    f"{self.block_size} tokens, or not tokenizable)")
            state = StreamState()
            u0 = 0
            epoch += 1

    def batches(self, batch_size: int, state: StreamState,
                pool: int = 1) -> Iterator[tuple[dict[str, torch.Tensor], StreamState]]:
        """(collated batch, state after it) forever.

        pool > 1 buckets by length: ``pool`` batches' worth of rows are sorted
        by sequence length, cut into batches, and the batches served in a
        seeded order, so little of a batch is padding. A state inside a pool
        names the pool's first row and how many of its batches were served;
        resuming re-reads the pool and skips those.
        """
        rows = self.rows(StreamState(state.epoch, state.unit, state.row))
        start, skip = StreamState(state.epoch, state.unit, state.row), state.batch
        while True:
            got = [next(rows) for _ in range(batch_size * pool)]
            exs, end = [ex for ex, _ in got], got[-1][1]
            chunks = [exs[k : k + batch_size] for k in range(0, len(exs), batch_size)]
            if pool > 1:
                by_len = sorted(exs, key=lambda e: len(e.ids))  # stable: ties keep stream order
                chunks = [by_len[k : k + batch_size] for k in range(0, len(exs), batch_size)]
                perm = np.random.default_rng([self.seed, self.rank, start.epoch, start.unit, start.row, 99])
                chunks = [chunks[k] for k in perm.permutation(len(chunks))]
            for k in range(skip, len(chunks)):
                last = k + 1 == len(chunks)
                nxt = end if last else StreamState(start.epoch, start.unit, start.row, k + 1)
                yield collate(chunks[k], self.tokenizer.vocab.pad), nxt
            start, skip = end, 0
