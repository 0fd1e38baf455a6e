"""Tokenizing a curated dataset: sequence-length statistics and token shards.

``tokenize_dataset(OUT, schemes, bins)`` encodes every row (the curated
shards, or one split of ``OUT/splits``) with each scheme and returns, per
scheme, the sequence-length distribution (mean, p50, p95, max), how many
skeletons are too long (the encoder refuses them, e.g. ``parent-index``
past B - 1 joints, or they exceed ``max_len`` tokens) and how many failed;
the quantization collision rate (assets with two joints in one voxel) is
shared by all schemes at one bin count.

Labels come from the shards (``rigbench label``); rows without labels are
labelled on the fly with the rule labeler (counted in ``labelled_here``).

``write=True`` writes ``OUT/tokens/<scheme>-<bins>/tokens-{i:05d}.parquet``
(``TOKEN_SCHEMA``, ``list<int16>`` ids) and that folder's ``index.json``
last, built in a temporary folder and swapped in, so a reader sees the old
token set or the new one, never a mix.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..dataset.generations import check_source, source_of
from ..dataset.reader import Dataset, dataset_lock, open_dataset
from ..dataset.shards import WRITER_OPTIONS, file_entry, swap_in
from ..errors import RigbenchError, SequenceTooLongError, TokenizationError
from ..schema import SCHEMA_VERSION, TOKEN_SCHEMA
from ..semantics.labels import RuleLabeler
from .dataset_ops import read_skeletons
from .quantize import check_range, quant_range
from .tokenizers import SCHEMES, Tokenizer, get_tokenizer

__all__ = ["SchemeStats", "TokenizeSummary", "parse_schemes", "token_set", "tokenize_dataset"]

ROWS_PER_FILE = 65536  # token rows are small (~1 KB): one file holds many
_WRITER = {**WRITER_OPTIONS, "use_dictionary": ["split", "category"]}


def parse_schemes(names: Sequence[str]) -> list[str]:
    """Scheme names (repeated or comma-separated; ``all`` for every scheme), in ``SCHEMES`` order, checked."""
    wanted: list[str] = []
    for item in names:
        wanted += [s.strip() for s in item.split(",") if s.strip()]
    if not wanted:
        raise TokenizationError("no tokenization scheme given (--scheme S, or --scheme all)")
    if "all" in wanted:
        return list(SCHEMES)
    unknown = [s for s in wanted if s not in SCHEMES]
    if unknown:
        raise TokenizationError(f"unknown tokenization scheme {unknown[0]!r}; expected one of "
                                f"{', '.join(SCHEMES)} or all")
    return [s for s in SCHEMES if s in wanted]


@dataclass
class SchemeStats:
    """One scheme's results: (N,) sequence lengths of the encoded rows, refusals and failures."""

    scheme: str
    lengths: list[int] = field(default_factory=list)
    too_long: int = 0  # refused by the encoder or longer than max_len
    failed: list[str] = field(default_factory=list)
    path: Path | None = None  # the token folder, when written

    def describe(self) -> dict[str, Any]:
        n = np.asarray(self.lengths, dtype=np.float64)
        stat = (lambda f: float(f(n))) if len(n) else (lambda f: 0.0)
        return {"scheme": self.scheme, "sequences": len(n), "mean": round(stat(np.mean), 2),
                "p50": stat(np.median), "p95": stat(lambda a: np.percentile(a, 95)), "max": int(stat(np.max)),
                "too_long": self.too_long, "failed": len(self.failed)}


@dataclass
class TokenizeSummary:
    """Per-scheme stats plus the shared counts (rows, collisions, on-the-fly labels)."""

    out: Path
    bins: int
    max_len: int
    split: str | None
    rows: int = 0
    skipped: list[str] = field(default_factory=list)  # rows whose skeleton could not be read
    collided_assets: int = 0
    collided_joints: int = 0
    joints: int = 0
    labelled_here: int = 0
    schemes: dict[str, SchemeStats] = field(default_factory=dict)

    @property
    def collision_rate(self) -> float:
        """Fraction of assets with at least two joints in one voxel at ``bins``."""
        return self.collided_assets / self.rows if self.rows else 0.0

    def describe(self) -> dict[str, Any]:
        return {"out": str(self.out), "bins": self.bins, "max_len": self.max_len, "split": self.split,
                "rows": self.rows, "skipped": len(self.skipped), "collision_rate": round(self.collision_rate, 4),
                "collided_joints": self.collided_joints, "joints": self.joints,
                "labelled_here": self.labelled_here, "schemes": [s.describe() for s in self.schemes.values()]}

    def line(self) -> str:
        where = f"split {self.split}" if self.split else "curated shards"
        too_long = sum(s.too_long for s in self.schemes.values())
        written = [str(s.path) for s in self.schemes.values() if s.path is not None]
        tail = f"; wrote {', '.join(written)}" if written else ""
        extra = f", {len(self.skipped)} unreadable" if self.skipped else ""
        labelled = f", {self.labelled_here} labelled on the fly" if self.labelled_here else ""
        return (f"tokenized {self.rows} assets ({where}{extra}{labelled}) with {len(self.schemes)} scheme(s) "
                f"at {self.bins} bins: collisions in {100 * self.collision_rate:.1f}% of assets, "
                f"{too_long} too long (> {self.max_len} tokens or refused){tail}")


def _source(root: Path, split: str | None) -> Dataset:
    from ..dataset.generations import check_labels_current, check_split_current

    if split is None:
        ds = open_dataset(root)
        check_labels_current(root)
        return ds
    if not (root / "splits").is_dir():
        raise RigbenchError(f"{root}: no splits/ folder; run `rigbench split {root}` first or drop --split")
    ds = open_dataset(root, index_dir="splits")
    check_split_current(root)
    check_labels_current(root)
    files = [e for e in ds.index["files"] if e.get("split") == split]
    if not files:
        known = sorted({e.get("split") for e in ds.index["files"] if e.get("split")})
        raise RigbenchError(f"{root}: split {split!r} has no shards (splits: {', '.join(known) or 'none'})")
    return Dataset(ds.root, {**ds.index, "files": files})


class _Writer:
    """Streams one scheme's token rows into ``tokens-{i:05d}.parquet`` files under ``folder``."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        folder.mkdir(parents=True)
        self.buf: list[dict[str, Any]] = []
        self.entries: list[dict[str, Any]] = []

    def add(self, row: dict[str, Any]) -> None:
        self.buf.append(row)
        if len(self.buf) == ROWS_PER_FILE:
            self.flush()

    def flush(self) -> None:
        if not self.buf:
            return
        path = self.folder / f"tokens-{len(self.entries):05d}.parquet"
        table = pa.Table.from_pylist(self.buf, schema=TOKEN_SCHEMA)
        pq.write_table(table, str(path), row_group_size=4096, **_WRITER)
        self.entries.append(file_entry(self.folder, path, table.num_rows))
        self.buf = []


def _finish(root: Path, source: Path, tok: Tokenizer, stats: SchemeStats, writer: _Writer,
            summary: TokenizeSummary) -> Path:
    from ..version import __version__

    writer.flush()
    index = {"schema_version": SCHEMA_VERSION, "kind": "tokens", "created_by": f"rigbench {__version__}",
             "tokenizer": {"scheme": tok.name, "bins": tok.bins, "range": quant_range(), "vocab_size": tok.vocab.size,
                           "pad": tok.vocab.pad, "bos": tok.vocab.bos, "eos": tok.vocab.eos,
                           "group": tok.vocab.group},
             "split": summary.split,
             "counts": {"rows": len(stats.lengths), "too_long": stats.too_long, "failed": len(stats.failed),
                        "max_len": summary.max_len},
             "files": writer.entries,
             # what token_set checks: the dataset (and split) generation these tokens encode
             "source": {"index_sha256": hashlib.sha256((source / "index.json").read_bytes()).hexdigest(),
                        **source_of(root, summary.split is not None)}}
    (writer.folder / "index.json").write_text(json.dumps(index, indent=2) + "\n")
    final = root / "tokens" / f"{tok.name}-{tok.bins}"
    swap_in(writer.folder, final)
    return final


def tokenize_dataset(
    out: str | Path,
    schemes: Sequence[str],
    bins: int = 128,
    *,
    split: str | None = None,
    write: bool = False,
    max_len: int = 2048,
    on_total: Callable[[int], None] | None = None,
    on_rows: Callable[[int], None] | None = None,
) -> TokenizeSummary:
    """Encode the dataset at ``out`` with ``schemes`` (module doc); every check runs before any write."""
    if max_len < 1:
        raise TokenizationError(f"--max-len must be >= 1, got {max_len}")
    names = parse_schemes(schemes)
    tokenizers = [get_tokenizer(s, bins) for s in names]  # checks bins
    root = Path(out)
    ds = _source(root, split)
    summary = TokenizeSummary(root, int(bins), max_len, split)
    summary.schemes = {t.name: SchemeStats(t.name) for t in tokenizers}
    if on_total is not None:
        on_total(sum(int(e.get("rows", 0)) for e in ds.index["files"]))
    if not write:
        return _run(root, ds, tokenizers, summary, None, on_rows)
    with dataset_lock(root):
        return _run(root, ds, tokenizers, summary, root / "tokens", on_rows)


def _run(root: Path, ds: Dataset, tokenizers: list[Tokenizer], summary: TokenizeSummary, tmp_root: Path | None,
         on_rows: Callable[[int], None] | None) -> TokenizeSummary:
    write = tmp_root is not None
    writers: dict[str, _Writer] = {}
    if tmp_root is not None:
        tmp_root.mkdir(exist_ok=True)
        for t in tokenizers:
            tmp = tmp_root / f".{t.name}-{t.bins}.tmp-{os.getpid()}"
            shutil.rmtree(tmp, ignore_errors=True)
            writers[t.name] = _Writer(tmp)
    labeler = RuleLabeler()
    try:
        for row, sk, error in read_skeletons(ds):
            if on_rows is not None:
                on_rows(1)
            if sk is None:
                summary.skipped.append(f"{row['asset_id'][:12]}: {error}")
                continue
            summary.rows += 1
            summary.joints += sk.n_joints
            labels = row.get("labels")
            if labels is None:
                try:
                    labels = labeler.label(sk, row["category"])[0]
                    summary.labelled_here += 1
                except RigbenchError:
                    labels = None  # grouped schemes then put every joint in main
            clashes = tokenizers[0].collisions(sk)
            summary.collided_assets += bool(clashes)
            summary.collided_joints += sum(len(c) for c in clashes)
            for t in tokenizers:
                stats = summary.schemes[t.name]
                try:
                    ids = t.encode(sk, labels, row["category"])
                except SequenceTooLongError:
                    stats.too_long += 1
                    continue
                except TokenizationError as err:
                    stats.failed.append(f"{row['asset_id'][:12]}: {err}")
                    continue
                stats.lengths.append(len(ids))
                stats.too_long += len(ids) > summary.max_len
                if write:
                    writers[t.name].add({"asset_id": row["asset_id"], "split": summary.split,
                                         "category": row["category"], "n_joints": sk.n_joints,
                                         "n_tokens": len(ids), "tokens": ids.astype(np.int16)})
        for t in tokenizers if write else ():
            stats = summary.schemes[t.name]
            stats.path = _finish(root, ds.root, t, stats, writers[t.name], summary)
    except (OSError, pa.ArrowException) as err:
        raise RigbenchError(f"{root}: cannot write token shards ({type(err).__name__}: {err})") from err
    finally:
        for w in writers.values():
            shutil.rmtree(w.folder, ignore_errors=True)
    return summary


def token_set(out: str | Path, scheme: str, bins: int = 128) -> Dataset:
    """The token shards ``OUT/tokens/<scheme>-<bins>`` for reading, when they encode the current dataset.

    Raises a one-line error for a missing or half-written token set, and a
    ``StaleError`` naming the ``rigbench tokenize`` command that rebuilds
    one made from an earlier curation or split.
    """
    root = Path(out)
    folder = f"tokens/{scheme}-{bins}"
    ds = open_dataset(root, index_dir=folder)
    split = ds.index.get("split")
    refresh = f"rigbench tokenize {root} --scheme {scheme} --bins {bins}{f' --split {split}' if split else ''} --write"
    check_source(root, ds.index.get("source"), f"token shards {folder}", refresh)
    recorded = (ds.index.get("tokenizer") or {}).get("range")
    check_range(recorded, f"{root}: token shards {folder} were", f"run `{refresh}`")
    return ds
