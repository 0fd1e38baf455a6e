"""Writing a curated dataset: Parquet shards, the manifest, ``index.json``.

Layout (docs/dataset.md, the dataset layout contract)::

    OUT/shards/data-00000.parquet   SHARD_SCHEMA rows sorted by asset id
    OUT/manifest.parquet            MANIFEST_SCHEMA, one row per input, by path
    OUT/index.json                  written last: its presence means complete

Every file goes to a temporary name in its final directory and is renamed.
The bytes are a function of the rows only: fixed writer options, no
timestamps, so the same inputs give byte-identical shards.
"""

from __future__ import annotations

import hashlib
import json
import os
import queue
import shutil
import threading
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..schema import MANIFEST_SCHEMA, SCHEMA_VERSION, SHARD_SCHEMA

__all__ = [
    "ROW_GROUP_ROWS",
    "SHARD_WRITER_OPTIONS",
    "ShardStream",
    "atomic_path",
    "file_entry",
    "np_array",
    "parse_size",
    "py_array",
    "py_table",
    "write_index",
    "write_manifest",
    "write_shards",
]

# Dictionary-encode the repetitive string columns only: on the float
# columns (points, vertices) a dictionary never pays and costs half the
# write time (measured: 1.8 s -> 1.0 s and 70 -> 54 MB for 399 synth rows).
SHARD_DICTIONARY_COLUMNS = ["format", "category", "category_source", "names", "labels", "groups", "flags", "warnings"]
_MANIFEST_DICT = ["format", "status", "reason", "category"]
# Small row groups so a reader can fetch one asset without decoding a
# whole shard: a row is ~0.2-2 MB (8,192 points + normals + the mesh).
ROW_GROUP_ROWS = 32
# Fixed writer options: what makes the bytes reproducible across runs. Every
# Parquet file rigbench writes (shards, split shards, token shards) uses them.
WRITER_OPTIONS = {"compression": "zstd", "compression_level": 3, "version": "2.6", "write_statistics": True,
           "data_page_size": 1 << 20,
           # "item" list fields, as in SHARD_SCHEMA, so a read-back schema equals the declared one
           "use_compliant_nested_type": False}
# Shard rows (curated and split shards) are mostly the nested float columns. Measured on the
# 43 accepted corpus FBX/GLB rows (bench/bench_curate.py): min/max statistics of 8,192 x 3
# coordinates serve no query but cost a quarter of the encoding, so statistics are kept for
# the flat columns only (predicate push-down on category, n_joints, ...); BYTE_STREAM_SPLIT
# suits the surface samples (random positions) and zstd level 1 then compresses better and
# faster than level 3 did without it (6.6 -> 6.4 MB, 2.3 -> 1.75 ms a row). Normals and mesh
# coordinates stay plain: flat-shaded normals and unwelded vertices repeat exactly, which
# plain zstd finds and a byte split hides.
SHARD_STATISTICS = ["asset_id", "source", "format", "category", "category_confidence", "category_source",
                    "group_id", "n_joints", "scale", "n_trees", "split"]
SHARD_WRITER_OPTIONS = {**WRITER_OPTIONS, "compression_level": 1, "write_statistics": SHARD_STATISTICS,
                        "use_byte_stream_split": ["points.list.item.list.item"]}


# Arrow arrays are built from buffers here, never with ``pa.array``: its
# first call makes pyarrow import pandas (~0.5 s in every worker process
# and in the parent), and its per-element conversion is slow. The arrays
# are equal to what ``pa.array`` builds (no validity buffer without nulls),
# so the written bytes are too.
_NUMPY = {pa.int32(): np.int32, pa.int64(): np.int64, pa.float32(): np.float32, pa.float64(): np.float64}


def np_array(values: Any, type_: pa.DataType) -> pa.Array:
    """A flat Arrow array of a numeric ``type_`` over ``values`` (anything numpy takes), no nulls."""
    if type_ not in _NUMPY:
        return pa.array(np.asarray(values).reshape(-1), type=type_)
    a = np.ascontiguousarray(values, dtype=_NUMPY[type_]).reshape(-1)
    return pa.Array.from_buffers(type_, len(a), [None, pa.py_buffer(a)])


def py_array(values: list[Any], type_: pa.DataType) -> pa.Array:
    """An Arrow array of a string or numeric ``type_`` from Python values (None: null)."""
    if not (pa.types.is_string(type_) or type_ in _NUMPY):
        return pa.array(values, type=type_)  # other types: rare, not on the per-asset path
    n = len(values)
    valid = np.fromiter((v is not None for v in values), bool, n)
    nulls = n - int(valid.sum())
    bitmap = pa.py_buffer(np.packbits(valid, bitorder="little")) if nulls else None
    if pa.types.is_string(type_):
        data = [b"" if v is None else str(v).encode() for v in values]
        offsets = np.zeros(n + 1, np.int64)
        np.cumsum(np.fromiter(map(len, data), np.int64, n), out=offsets[1:])
        if offsets[-1] >= 2**31:
            raise ValueError(f"{offsets[-1]} bytes of strings do not fit one Arrow string array")
        offsets = offsets.astype(np.int32)
        return pa.Array.from_buffers(type_, n, [bitmap, pa.py_buffer(offsets), pa.py_buffer(b"".join(data))],
                                     null_count=nulls)
    dtype = _NUMPY[type_]
    a = np.fromiter((0 if v is None else v for v in values), dtype, n)
    return pa.Array.from_buffers(type_, n, [bitmap, pa.py_buffer(a)], null_count=nulls)


def py_table(records: list[dict[str, Any]], schema: pa.Schema) -> pa.Table:
    """``pa.Table.from_pylist(records, schema)`` for flat string/numeric schemas, without pandas."""
    return pa.Table.from_arrays([py_array([r.get(f.name) for r in records], f.type) for f in schema],
                                schema=schema)


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it over ``path`` on success."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def parse_size(text: str | int) -> int:
    """'256MB', '1.5GiB', '4096' -> bytes."""
    if isinstance(text, int):
        return text
    s = text.strip().upper().removesuffix("B").removesuffix("I")
    units = {"K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}
    mult = units.get(s[-1:], 1)
    number = s[:-1] if s[-1:] in units else s
    try:
        value = int(float(number) * mult)
    except ValueError as err:
        raise ValueError(f"not a size: {text!r} (use e.g. 256MB)") from err
    if value <= 0:
        raise ValueError(f"size must be positive, got {text!r}")
    return value


def file_entry(out: Path, path: Path, rows: int | None = None) -> dict[str, Any]:
    """The ``index.json`` entry of one written file."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    entry: dict[str, Any] = {"path": path.relative_to(out).as_posix()}
    if rows is not None:
        entry["rows"] = rows
    entry.update({"bytes": path.stat().st_size, "sha256": digest.hexdigest()})
    return entry


def write_shards(out: Path, rows: Iterable[tuple], target_bytes: int,
                 prefix: str = "data", schema: pa.Schema = SHARD_SCHEMA) -> list[dict[str, Any]]:
    """Write rows (already in order) to ``OUT/shards/{prefix}-{i:05d}.parquet``.

    rows: (estimated bytes, loader of a one-row table or of a cached row dict
    (``cache.ResultCache.row``)[, overrides]) tuples;
    ``overrides`` maps column names to this row's values, applied per row
    group (one array per column, not per row). A shard is closed before the
    row that would take it past ``target_bytes`` (a shard always holds at
    least one row). Shards left over from an earlier run with more shards
    are removed. Returns the index entries.
    """
    shard_dir = out / "shards"
    shard_dir.mkdir(parents=True, exist_ok=True)
    entries: list[dict[str, Any]] = []
    state: dict[str, Any] = {"writer": None, "tmp": None, "path": None, "rows": 0, "bytes": 0, "buf": [], "over": []}

    def flush() -> None:
        if not state["buf"]:
            return
        over = state["over"]
        if isinstance(state["buf"][0], dict):  # cached rows (cache.ResultCache.row): one array per column
            from .rows import rows_table

            table = rows_table([{**row, **(o or {})} for row, o in zip(state["buf"], over)])
            over = []
        else:
            table = pa.concat_tables(state["buf"])
        if any(over):
            for name in over[0]:
                i = schema.get_field_index(name)
                table = table.set_column(i, schema.field(i), py_array([o[name] for o in over], schema.field(i).type))
        state["writer"].write_table(table, row_group_size=ROW_GROUP_ROWS)
        state["buf"], state["over"] = [], []

    def close() -> None:
        if state["writer"] is None:
            return
        flush()
        state["writer"].close()
        os.replace(state["tmp"], state["path"])
        entries.append(file_entry(out, state["path"], state["rows"]))
        state.update(writer=None, rows=0, bytes=0)

    try:
        for est, load, *rest in rows:
            if state["writer"] is not None and state["bytes"] + est > target_bytes:
                close()
            if state["writer"] is None:
                path = shard_dir / f"{prefix}-{len(entries):05d}.parquet"
                tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
                dict_cols = [c for c in SHARD_DICTIONARY_COLUMNS if c in schema.names]
                writer = pq.ParquetWriter(str(tmp), schema, use_dictionary=dict_cols, **SHARD_WRITER_OPTIONS)
                state.update(path=path, tmp=tmp, writer=writer)
            state["buf"].append(load())
            state["over"].append(rest[0] if rest else None)
            state["rows"] += 1
            state["bytes"] += est
            if len(state["buf"]) == ROW_GROUP_ROWS:
                flush()
        close()
    finally:
        if state["writer"] is not None:
            state["writer"].close()
            Path(state["tmp"]).unlink(missing_ok=True)
    keep = {e["path"].rsplit("/", 1)[-1] for e in entries}
    for old in shard_dir.glob(f"{prefix}-*.parquet"):
        if old.name not in keep:
            old.unlink()
    return entries


class _Aborted(Exception):
    """Raised inside a ``ShardStream``'s writer to stop it and discard its unfinished shard."""


_END, _ABORT = object(), object()


class ShardStream:
    """``write_shards`` in a background thread, fed one row at a time.

    A curation run knows the shard order (asset ids) before its workers
    finish, so it can hand rows over as soon as every earlier row is
    decided: the Parquet encoding (the costliest step of the parent) then
    runs while the workers load and sample instead of after them. The
    bytes are those of ``write_shards`` over the same rows (it is the same
    call). ``put`` rows in order; ``finish`` returns the index entries;
    ``abort`` stops the writer and removes its unfinished shard (shards it
    already renamed into place stay until the next write replaces them).
    """

    def __init__(self, out: Path, target_bytes: int, prefix: str = "data", schema: pa.Schema = SHARD_SCHEMA) -> None:
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._entries: list[dict[str, Any]] | None = None
        self._error: BaseException | None = None
        self._stop = False

        def rows() -> Iterator[tuple]:
            while True:
                item = self._queue.get()
                if item is _END:
                    return
                if item is _ABORT or self._stop:  # (rows still queued are not encoded first)
                    raise _Aborted
                yield item

        def run() -> None:
            try:
                self._entries = write_shards(out, rows(), target_bytes, prefix, schema)
            except BaseException as err:  # handed to the caller by finish()
                self._error = err

        self._thread = threading.Thread(target=run, name="rigbench-shards", daemon=True)
        self._thread.start()

    def put(self, row: tuple) -> None:
        """Queue one ``write_shards`` row tuple (rows must come in shard order)."""
        self._queue.put(row)

    def finish(self) -> list[dict[str, Any]]:
        """Wait for the writer; the index entries of the shards written (re-raises its error)."""
        self._queue.put(_END)
        self._thread.join()
        if self._error is not None:
            raise self._error
        return self._entries or []

    def abort(self) -> None:
        """Stop the writer without finishing the current shard (idempotent)."""
        if self._thread.is_alive():
            self._stop = True
            self._queue.put(_ABORT)
            self._thread.join()


def swap_in(tmp: Path, final: Path) -> None:
    """Replace ``final`` with ``tmp`` (two renames; the old folder is removed after)."""
    old = final.with_name(f".{final.name}.old-{os.getpid()}")
    if final.exists():
        os.replace(final, old)
    os.replace(tmp, final)
    shutil.rmtree(old, ignore_errors=True)


def write_manifest(out: Path, records: list[dict[str, Any]]) -> dict[str, Any]:
    """Write ``OUT/manifest.parquet`` (records sorted by path); returns its index entry."""
    table = py_table(sorted(records, key=lambda r: r["path"]), MANIFEST_SCHEMA)
    path = out / "manifest.parquet"
    with atomic_path(path) as tmp:
        pq.write_table(table, str(tmp), row_group_size=4096, use_dictionary=_MANIFEST_DICT, **WRITER_OPTIONS)
    entry = file_entry(out, path)
    entry.pop("bytes")
    return entry


def write_index(out: Path, counts: dict[str, int], files: list[dict[str, Any]], manifest: dict[str, Any],
                kind: str = "curated", **extra: Any) -> Path:
    """Write ``OUT/index.json`` (last, atomically): the dataset is complete once it exists."""
    from ..version import __version__

    index = {"schema_version": SCHEMA_VERSION, "kind": kind, "created_by": f"rigbench {__version__}",
             "counts": counts, "files": files, "manifest": manifest, **extra}
    path = out / "index.json"
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(index, indent=2, sort_keys=False) + "\n")
    return path
