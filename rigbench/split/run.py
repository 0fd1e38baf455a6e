"""``rigbench split``'s edges: read a curated dataset, write its splits.

Reads ``OUT`` through ``dataset.open_dataset`` (so a missing or half-written
dataset is a one-line error before anything is written), assigns splits
with ``split.assign_splits`` and writes, into a fresh temporary folder that
then replaces ``OUT/splits`` (so a reader never sees a mix of two runs)::

    OUT/splits/{train,val,test}-{i:05d}.parquet  SPLIT_SCHEMA rows, curated order
    OUT/splits/split.parquet                     ASSIGNMENT_SCHEMA, by asset id
    OUT/splits/reference_split.csv               the same, plus source: check it in
    OUT/splits/report.md, report.html, *.png     distributions side by side
    OUT/splits/index.json                        last; paths relative to OUT/splits

``reference_split.csv`` is the dataset's reference split: copy it into the
repository's ``manifests/`` (e.g. ``manifests/<dataset>_split.csv``) and pass
it back with ``--reference`` to reproduce or grow the split anywhere. An
asset id is the sha256 of the source file's bytes, so the file pins each
asset by content. A split with no rows (val by default) gets no shard file.
Every output is a function of the inputs and options only: two runs give
byte-identical folders.
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..dataset.generations import split_source
from ..dataset.reader import Dataset, open_dataset
from ..dataset.shards import ROW_GROUP_ROWS, WRITER_OPTIONS, file_entry, swap_in
from ..errors import SplitError
from ..schema import ASSIGNMENT_SCHEMA, SCHEMA_VERSION, SHARD_SCHEMA, SPLIT_SCHEMA
from .assign import SPLITS, SplitConfig, SplitResult, assign_splits

__all__ = ["META_COLUMNS", "SplitSummary", "read_previous", "run_split"]

META_COLUMNS = ["asset_id", "source", "format", "category", "n_joints", "group_id"]
# The curated shards' fixed options (reproducible bytes), dictionary-encoding every column.
SPLIT_WRITER_OPTIONS = {**WRITER_OPTIONS, "use_dictionary": True}
_REFERENCE_COLUMNS = ("asset_id", "split", "group_id", "stratum", "source")


@dataclass(frozen=True)
class SplitSummary:
    """What a run did: where, the result, and where the previous assignment came from."""

    splits_dir: Path
    result: SplitResult
    previous_from: str | None
    moved: int

    def line(self) -> str:
        t = self.result.totals()
        tail = f"kept {self.result.kept}, new {self.result.joined + self.result.placed}, moved {self.moved}"
        drift = {s: d for s, d in self.result.drift().items() if d}
        if drift:  # kept assets pin the counts: say so, and how to start over
            tail += "; quota drift " + ", ".join(f"{s} {d:+d}" for s, d in drift.items()) + " (--fresh re-splits)"
        return (f"split {sum(t.values())} assets: train {t['train']}, val {t['val']}, test {t['test']} "
                f"({len(self.result.quotas)} strata; {tail}) -> {self.splits_dir}")


def read_previous(path: Path) -> dict[str, str]:
    """Asset id -> split from a ``split.parquet`` or a reference CSV (columns asset_id, split)."""
    try:
        if path.suffix == ".parquet":
            table = pq.read_table(path, columns=["asset_id", "split"])
            ids, splits = table.column("asset_id").to_pylist(), table.column("split").to_pylist()
        else:
            with open(path, newline="") as fh:
                rows = list(csv.DictReader(fh))
            ids, splits = [r["asset_id"] for r in rows], [r["split"] for r in rows]
    except FileNotFoundError:
        raise SplitError(f"{path}: no such reference split") from None
    except (OSError, KeyError, TypeError, pa.ArrowException, csv.Error, UnicodeDecodeError) as err:
        raise SplitError(f"{path}: not a split file (need columns asset_id, split): {err}") from err
    bad = sorted({s for s in splits if s not in SPLITS})
    if bad:
        raise SplitError(f"{path}: unknown split name {bad[0]!r} (expected {', '.join(SPLITS)})")
    return dict(zip(ids, splits))


def _previous(root: Path, reference: Path | None, fresh: bool) -> tuple[dict[str, str], str | None]:
    if reference is not None:
        return read_previous(Path(reference)), str(reference)
    splits = root / "splits"
    if fresh or not (splits / "split.parquet").exists():
        return {}, None
    if not (splits / "index.json").is_file():
        raise SplitError(f"{splits}: half-written split (split.parquet but no index.json); "
                         "pass --fresh to start over or --reference FILE")
    return read_previous(splits / "split.parquet"), str(splits / "split.parquet")


class _Sink:
    """Streams one split's rows into ``{split}-{i:05d}.parquet`` files of about ``target_bytes``."""

    def __init__(self, folder: Path, split: str, target_bytes: int) -> None:
        self.folder, self.split, self.target = folder, split, target_bytes
        self.entries: list[dict[str, Any]] = []
        self.writer: pq.ParquetWriter | None = None
        self.path: Path | None = None
        self.buf: list[pa.Table] = []
        self.buffered = self.rows = self.bytes = 0

    def add(self, table: pa.Table) -> None:
        if self.writer is not None and self.bytes + table.nbytes > self.target:
            self.close()
        if self.writer is None:
            self.path = self.folder / f"{self.split}-{len(self.entries):05d}.parquet"
            self.writer = pq.ParquetWriter(str(self.path), SPLIT_SCHEMA, **SPLIT_WRITER_OPTIONS)
        self.buf.append(table)
        self.buffered += table.num_rows
        self.rows += table.num_rows
        self.bytes += table.nbytes
        if self.buffered >= ROW_GROUP_ROWS:
            self._flush()

    def _flush(self) -> None:
        if self.buf and self.writer is not None:
            self.writer.write_table(pa.concat_tables(self.buf), row_group_size=ROW_GROUP_ROWS)
        self.buf, self.buffered = [], 0

    def close(self) -> None:
        if self.writer is None:
            return
        self._flush()
        self.writer.close()
        assert self.path is not None
        entry = file_entry(self.folder, self.path, self.rows)
        self.entries.append({"path": entry["path"], "split": self.split, **{k: entry[k] for k in
                                                                            ("rows", "bytes", "sha256")}})
        self.writer, self.rows, self.bytes = None, 0, 0


def _write_shards(ds: Dataset, folder: Path, split_of: dict[str, str], target_bytes: int,
                  on_rows: Callable[[int], None] | None) -> list[dict[str, Any]]:
    sinks = {s: _Sink(folder, s, target_bytes) for s in SPLITS}
    try:
        for batch in ds.batches(batch_size=ROW_GROUP_ROWS):
            table = pa.Table.from_batches([batch]).select(SHARD_SCHEMA.names)
            split = np.array([split_of[a] for a in table.column("asset_id").to_pylist()], dtype=object)
            for s in SPLITS:
                mask = split == s
                if mask.any():
                    part = table.filter(pa.array(mask))
                    part = part.append_column("split", pa.array([s] * part.num_rows, pa.string()))
                    sinks[s].add(part.cast(SPLIT_SCHEMA))
            if on_rows is not None:
                on_rows(table.num_rows)
        for sink in sinks.values():
            sink.close()
    finally:
        for sink in sinks.values():
            if sink.writer is not None:
                sink.writer.close()
    return [e for s in SPLITS for e in sinks[s].entries]


def _write_assignment(folder: Path, meta: pa.Table, result: SplitResult) -> tuple[Path, Path]:
    ids = np.asarray(meta.column("asset_id").to_pylist(), dtype=object)
    order = np.argsort(ids.astype(str), kind="stable")
    cols = {"asset_id": ids[order], "split": result.split[order], "stratum": result.stratum[order],
            "group_id": np.asarray(meta.column("group_id").to_pylist(), dtype=object)[order]}
    table = pa.table({k: pa.array(v.tolist(), pa.string()) for k, v in cols.items()}).cast(ASSIGNMENT_SCHEMA)
    parquet = folder / "split.parquet"
    pq.write_table(table, str(parquet), row_group_size=1 << 16, **SPLIT_WRITER_OPTIONS)
    source = np.asarray(meta.column("source").to_pylist(), dtype=object)[order]
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(_REFERENCE_COLUMNS)
    for row in zip(cols["asset_id"], cols["split"], cols["group_id"], cols["stratum"], source):
        writer.writerow(row)
    reference = folder / "reference_split.csv"
    reference.write_text(text.getvalue())
    return parquet, reference


def run_split(
    out: str | Path,
    config: SplitConfig,
    *,
    reference: str | Path | None = None,
    fresh: bool = False,
    target_bytes: int = 256 << 20,
    on_rows: Callable[[int], None] | None = None,
    on_total: Callable[[int], None] | None = None,
) -> SplitSummary:
    """Split the curated dataset at ``out`` and write ``out/splits`` (see the module docstring).

    ``reference``: a previous assignment (split.parquet or reference CSV)
    whose assets keep their split; default: ``out/splits/split.parquet``
    when present, unless ``fresh``. Every check (dataset complete, sizes
    that fit) happens before anything is written; on any error nothing is.
    """
    from .report import write_report

    root = Path(out)
    ds = open_dataset(root)
    try:
        meta = ds.table(columns=META_COLUMNS)
    except (OSError, KeyError, pa.ArrowException) as err:
        raise SplitError(f"{root}: cannot read the curated shards ({type(err).__name__}: {err})") from err
    previous, previous_from = _previous(root, Path(reference) if reference else None, fresh)
    col = {c: meta.column(c).to_pylist() for c in META_COLUMNS}
    for c in ("asset_id", "category", "n_joints", "group_id"):
        if any(v is None for v in col[c]):
            raise SplitError(f"{root}: the curated shards have rows with no {c}; re-run curation")
    result = assign_splits(col["asset_id"], col["category"], np.asarray(col["n_joints"], dtype=np.int64),
                           col["group_id"], config, fmt=col["format"], previous=previous)
    moved = sum(1 for a, s in zip(col["asset_id"], result.split) if a in previous and previous[a] != s)
    assert moved == 0, "an existing asset changed split"  # guaranteed by assign_splits
    if on_total is not None:
        on_total(meta.num_rows)

    final = root / "splits"
    tmp = root / f".splits.tmp-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        split_of = dict(zip(col["asset_id"], result.split.tolist()))
        files = _write_shards(ds, tmp, split_of, target_bytes, on_rows)
        parquet, csv_path = _write_assignment(tmp, meta, result)
        reports = write_report(tmp, result, col, config, previous_from=previous_from)
        _write_index(tmp, root, result, config, files, parquet, csv_path, reports, previous_from)
        swap_in(tmp, final)
    except (OSError, pa.ArrowException) as err:
        shutil.rmtree(tmp, ignore_errors=True)
        raise SplitError(f"{root}: cannot write the split ({type(err).__name__}: {err})") from err
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return SplitSummary(final, result, previous_from, moved)


def _write_index(folder: Path, root: Path, result: SplitResult, config: SplitConfig, files: list[dict[str, Any]],
                 parquet: Path, csv_path: Path, reports: list[Path], previous_from: str | None) -> None:
    from ..version import __version__

    def entry(p: Path) -> dict[str, Any]:
        e = file_entry(folder, p)
        return {"path": e["path"], "sha256": e["sha256"]}

    totals = result.totals()
    index = {
        "schema_version": SCHEMA_VERSION,
        "kind": "split",
        "created_by": f"rigbench {__version__}",
        "counts": {"assets": sum(totals.values()), **totals, "kept": result.kept,
                   "new": result.joined + result.placed, "moved": 0, "removed": result.removed},
        "files": files,
        "assignment": entry(parquet),
        "reference": entry(csv_path),
        "report": [entry(p) for p in reports],
        "config": config.describe(),
        "targets": result.targets,
        "drift": result.drift(),
        "pooled": dict(sorted(result.pooled.items())),
        "previous": None if previous_from is None else Path(previous_from).name,
        "source": split_source(root),  # the dataset generation split (generations.check_split_current)
    }
    (folder / "index.json").write_text(json.dumps(index, indent=2) + "\n")
