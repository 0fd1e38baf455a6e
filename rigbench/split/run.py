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

The split shards are the dataset's one copy of its rows: once they are in
place, ``OUT/index.json`` is rewritten to say ``"rows_in": "splits"`` (so
``open_dataset(OUT)`` reads them) and ``OUT/shards/data-*.parquet`` are
removed. Rows are written in asset-id order within each split, whether
they come from the curated shards or from an earlier split. A split shard
whose rows all keep their split, read from an earlier split of the same
rows, is kept as it is (hard-linked into the new folder): re-splitting
rewrites only the files whose rows change.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import heapq
import io
import json
import os
import shutil
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..dataset.generations import index_fingerprint
from ..dataset.reader import ROWS_IN_SPLITS, Dataset, dataset_lock, open_dataset
from ..dataset.shards import (
    ROW_GROUP_ROWS,
    SHARD_DICTIONARY_COLUMNS,
    SHARD_WRITER_OPTIONS,
    WRITER_OPTIONS,
    atomic_path,
    file_entry,
    swap_in,
)
from ..errors import SplitError
from ..interrupts import process_alive
from ..schema import ASSIGNMENT_SCHEMA, SCHEMA_VERSION, SHARD_SCHEMA, SPLIT_SCHEMA
from .assign import SPLITS, SplitConfig, SplitResult, assign_splits

__all__ = ["META_COLUMNS", "SplitSummary", "read_previous", "run_split"]

META_COLUMNS = ["asset_id", "source", "format", "category", "n_joints", "group_id"]
# The curated shards' fixed options (reproducible bytes), plus the split column's dictionary.
SPLIT_WRITER_OPTIONS = {**SHARD_WRITER_OPTIONS, "use_dictionary": [*SHARD_DICTIONARY_COLUMNS, "split"]}
_ASSIGNMENT_WRITER_OPTIONS = {**WRITER_OPTIONS, "use_dictionary": True}
_REFERENCE_COLUMNS = ("asset_id", "split", "group_id", "stratum", "source")


@dataclass(frozen=True)
class SplitSummary:
    """What a run did: where, the result, and where the previous assignment came from."""

    splits_dir: Path
    result: SplitResult
    previous_from: str | None
    moved: int
    restored: str | None = None  # the set-aside folder an interrupted re-split left, put back first

    def line(self) -> str:
        t = self.result.totals()
        tail = f"kept {self.result.kept}, new {self.result.joined + self.result.placed}, moved {self.moved}"
        drift = {s: d for s, d in self.result.drift().items() if d}
        if drift:  # kept assets pin the counts: say so, and how to start over
            tail += "; quota drift " + ", ".join(f"{s} {d:+d}" for s, d in drift.items()) + " (--fresh re-splits)"
        note = f"restored splits/ from {self.restored} (an earlier re-split died mid-swap); " if self.restored else ""
        return (f"{note}split {sum(t.values())} assets: train {t['train']}, val {t['val']}, test {t['test']} "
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
    """Streams one split's rows into ``{split}-{i:05d}.parquet`` files of about ``target_bytes``.

    ``first``: the number of the first file (after the files kept from an earlier split).
    """

    def __init__(self, folder: Path, split: str, target_bytes: int, first: int = 0) -> None:
        self.folder, self.split, self.target = folder, split, target_bytes
        self.entries: list[dict[str, Any]] = []
        self.first = first
        self.writer: pq.ParquetWriter | None = None
        self.path: Path | None = None
        self.buf: list[pa.Table] = []
        self.buffered = self.rows = self.bytes = 0

    def add(self, table: pa.Table) -> None:
        if self.writer is not None and self.bytes + table.nbytes > self.target:
            self.close()
        if self.writer is None:
            self.path = self.folder / f"{self.split}-{self.first + len(self.entries):05d}.parquet"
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


def _rows_of(paths: list[Path]) -> Iterator[tuple[str, pa.Table]]:
    """(asset id, one-row table of the shard columns) over ``paths`` in order, a row group at a time."""
    for path in paths:
        for batch in pq.ParquetFile(path).iter_batches(batch_size=ROW_GROUP_ROWS, columns=SHARD_SCHEMA.names):
            table = pa.Table.from_batches([batch])
            for i, a in enumerate(table.column("asset_id").to_pylist()):
                yield a, table.slice(i, 1)


def _ordered_batches(ds: Dataset, skip: set[str]) -> Iterator[pa.Table]:
    """The shard columns of ``ds``'s rows in asset-id order, in tables of up to ``ROW_GROUP_ROWS`` rows.

    Curated shards are in that order already. Rows read back from an
    earlier split are sorted within each split: the splits' streams are
    merged (one row group per split in memory). ``skip``: split shard paths
    (relative to ``ds.root``) whose rows are not wanted (kept files).
    """
    if ds.shards is None:
        for batch in ds.batches(columns=SHARD_SCHEMA.names, batch_size=ROW_GROUP_ROWS):
            yield pa.Table.from_batches([batch])
        return
    streams: dict[str, list[Path]] = {}
    for rel in ds.shards:
        if rel not in skip:
            streams.setdefault(Path(rel).name.split("-", 1)[0], []).append(ds.root / rel)
    buf: list[pa.Table] = []
    for _, row in heapq.merge(*(_rows_of(paths) for paths in streams.values()), key=lambda r: r[0]):
        buf.append(row)
        if len(buf) == ROW_GROUP_ROWS:
            yield pa.concat_tables(buf)
            buf = []
    if buf:
        yield pa.concat_tables(buf)


def _kept_files(root: Path, ds: Dataset, split_of: dict[str, str]) -> list[dict[str, Any]]:
    """The split index entries of an earlier split of these same rows whose rows all keep their split."""
    if ds.shards is None:
        return []  # the rows are (re-)curated ones: every split shard is written anew
    kept = []
    for entry in json.loads((root / ROWS_IN_SPLITS / "index.json").read_text())["files"]:
        ids = pq.read_table(root / ROWS_IN_SPLITS / entry["path"], columns=["asset_id"]).column(0).to_pylist()
        if ids and all(split_of.get(a) == entry["split"] for a in ids):
            kept.append(entry)
    return kept


def _write_shards(ds: Dataset, folder: Path, split_of: dict[str, str], target_bytes: int,
                  on_rows: Callable[[int], None] | None, kept: list[dict[str, Any]]) -> list[dict[str, Any]]:
    first = {s: 0 for s in SPLITS}
    for entry in kept:  # hard links: the same bytes, no second copy
        src = ds.root / ROWS_IN_SPLITS / entry["path"]
        try:
            os.link(src, folder / entry["path"])
        except OSError:
            shutil.copyfile(src, folder / entry["path"])
        n = int(entry["path"].rsplit("-", 1)[1].split(".", 1)[0])
        first[entry["split"]] = max(first[entry["split"]], n + 1)
        if on_rows is not None:
            on_rows(int(entry["rows"]))
    sinks = {s: _Sink(folder, s, target_bytes, first[s]) for s in SPLITS}
    try:
        for table in _ordered_batches(ds, {f"{ROWS_IN_SPLITS}/{e['path']}" for e in kept}):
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
    entries = kept + [e for s in SPLITS for e in sinks[s].entries]
    order = {s: i for i, s in enumerate(SPLITS)}
    return sorted(entries, key=lambda e: (order[e["split"]], e["path"]))


def _rows_index(root: Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The curated ``index.json`` once its rows live in the split shards; and the shards it listed."""
    index = json.loads((root / "index.json").read_text())
    if index.get("rows_in") == ROWS_IN_SPLITS:
        return index, []
    if not index.get("fingerprint"):
        # Moving the rows changes the file list, not the content: keep the content fingerprint.
        from ..dataset.generations import dataset_fingerprint

        index["fingerprint"] = dataset_fingerprint(root)
    return {**index, "files": [], "rows_in": ROWS_IN_SPLITS}, list(index["files"])


def _write_assignment(folder: Path, meta: pa.Table, result: SplitResult) -> tuple[Path, Path]:
    ids = np.asarray(meta.column("asset_id").to_pylist(), dtype=object)
    order = np.argsort(ids.astype(str), kind="stable")
    cols = {"asset_id": ids[order], "split": result.split[order], "stratum": result.stratum[order],
            "group_id": np.asarray(meta.column("group_id").to_pylist(), dtype=object)[order]}
    table = pa.table({k: pa.array(v.tolist(), pa.string()) for k, v in cols.items()}).cast(ASSIGNMENT_SCHEMA)
    parquet = folder / "split.parquet"
    pq.write_table(table, str(parquet), row_group_size=1 << 16, **_ASSIGNMENT_WRITER_OPTIONS)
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
    root = Path(out)
    if not (root / "index.json").is_file():
        open_dataset(root)  # no dataset here: its one-line error, and no lock file left behind
    # Held from the first read: a curate or label run writing the folder meanwhile would
    # change the rows under the assignment.
    with dataset_lock(root, "rigbench split"):
        restored = _restore_interrupted_swap(root)
        ds = open_dataset(root)
        summary = _split_locked(root, ds, config, reference, fresh, target_bytes, on_rows, on_total)
    return dataclasses.replace(summary, restored=restored.name if restored else None)


def _restore_interrupted_swap(root: Path) -> Path | None:
    """Put back ``splits/`` when a re-split died between its two renames; returns the folder it came from.

    ``dataset.shards.swap_in`` moves the old ``splits`` aside as
    ``.splits.old-PID`` before renaming the new one in. When the rows live
    in the splits and only the set-aside copy holds them (its process gone),
    that copy is the dataset's last complete state.
    """
    if (root / ROWS_IN_SPLITS / "index.json").is_file():
        return None
    try:
        rows_in = json.loads((root / "index.json").read_text()).get("rows_in")
    except (OSError, ValueError, AttributeError):
        return None
    if rows_in != ROWS_IN_SPLITS:
        return None
    for old in sorted(root.glob(f".{ROWS_IN_SPLITS}.old-*")):
        pid = old.name.rsplit("-", 1)[-1]
        # (this process holds the lock, so a folder named by its own pid is no swap in progress)
        if (not pid.isdigit() or (int(pid) != os.getpid() and process_alive(int(pid)))
                or not (old / "index.json").is_file()):
            continue
        if (root / ROWS_IN_SPLITS).exists():
            shutil.rmtree(root / ROWS_IN_SPLITS)  # a half-moved new folder with no index: not a split
        os.replace(old, root / ROWS_IN_SPLITS)
        return old
    return None


def _split_locked(root: Path, ds: Dataset, config: SplitConfig, reference: str | Path | None, fresh: bool,
                  target_bytes: int, on_rows: Callable[[int], None] | None,
                  on_total: Callable[[int], None] | None) -> SplitSummary:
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

    final = _write_split(root, ds, meta, col, result, config, previous_from, target_bytes, on_rows)
    return SplitSummary(final, result, previous_from, moved)


def _write_split(root: Path, ds: Dataset, meta: pa.Table, col: dict[str, list], result: SplitResult,
                 config: SplitConfig, previous_from: str | None, target_bytes: int,
                 on_rows: Callable[[int], None] | None) -> Path:
    """Write ``root/splits`` from a temporary folder swapped in whole, then move the rows there; returns it."""
    from .report import write_report

    final = root / "splits"
    tmp = root / f".splits.tmp-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        split_of = dict(zip(col["asset_id"], result.split.tolist()))
        files = _write_shards(ds, tmp, split_of, target_bytes, on_rows, _kept_files(root, ds, split_of))
        parquet, csv_path = _write_assignment(tmp, meta, result)
        reports = write_report(tmp, result, col, config, previous_from=previous_from)
        curated_index, moved_from = _rows_index(root)
        curated_text = json.dumps(curated_index, indent=2, sort_keys=False) + "\n"
        _write_index(tmp, curated_text, result, config, files, parquet, csv_path, reports, previous_from)
        swap_in(tmp, final)
        # Now the split shards hold every row: the curated index points at them, then the
        # curated shards go (a crash in between leaves two consistent copies, never none).
        with atomic_path(root / "index.json") as index_tmp:
            index_tmp.write_text(curated_text)
        for entry in moved_from:
            (root / entry["path"]).unlink(missing_ok=True)
    except (OSError, pa.ArrowException) as err:
        shutil.rmtree(tmp, ignore_errors=True)
        raise SplitError(f"{root}: cannot write the split ({type(err).__name__}: {err})") from err
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return final


def _write_index(folder: Path, curated_index: str, result: SplitResult, config: SplitConfig,
                 files: list[dict[str, Any]], parquet: Path, csv_path: Path, reports: list[Path],
                 previous_from: str | None) -> None:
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
        # the dataset generation split (generations.check_split_current), named by the curated
        # index as it is once the rows have moved here (written right after this folder)
        "source": {"fingerprint": index_fingerprint(json.loads(curated_index)),
                   "index_sha256": hashlib.sha256(curated_index.encode()).hexdigest()},
    }
    (folder / "index.json").write_text(json.dumps(index, indent=2) + "\n")
