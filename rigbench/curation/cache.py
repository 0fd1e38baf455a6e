"""The per-file results cache that makes curation resumable.

One file per processed input, ``OUT/.cache/<config key>/<content id>.row``:
the verdict as JSON and, for an accepted asset, its shard row: the row's
arrays as raw little-endian buffers (``work.process_file`` made them in
their final dtypes) and its other values in the JSON. Written with one
buffered write and no Arrow objects, since a worker writes one per file;
``write_shards`` builds each row group's columns from 32 such rows at once
(``rows_table``), the same table ``row_batch`` rows would concatenate to,
so the same shard bytes. Files are written under a temporary name and
renamed, so a run killed at any point leaves only whole entries; the
directory is keyed on the work configuration (which includes the cache
format), so changing a filter option never reuses an old verdict. The
final shards are always built from these entries, which is why a resumed
run writes the same bytes as an uninterrupted one.

Layout: ``MAGIC`` (8 bytes), the header length (8 bytes, little endian),
the header (UTF-8 JSON: ``result`` -> the ``FileResult`` fields, ``arrays``
-> name -> [dtype, shape, offset], ``values`` -> the row's other values),
then the array buffers, each at a 64-byte aligned offset from the start
of the buffer section, which itself starts 64-byte aligned.
"""

from __future__ import annotations

import json
import mmap
import os
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from ..schema import SHARD_SCHEMA
from .shards import _NUMPY, np_array, py_array
from .work import FileResult

__all__ = ["ResultCache", "row_batch", "row_nbytes", "rows_table"]

_MAGIC = b"RBROW01\n"
_ALIGN = 64
_XYZ_COLUMNS = ("joints", "vertices", "points", "normals")


def _one_list(values: pa.Array, list_type: pa.DataType) -> pa.Array:
    """A one-row list array holding ``values``."""
    return pa.ListArray.from_arrays(np_array([0, len(values)], pa.int32()), values, type=list_type)


def _kind(name: str, t: pa.DataType) -> str:
    if name in _XYZ_COLUMNS or name == "faces":
        return "xyz"
    if pa.types.is_list(t) or pa.types.is_fixed_size_list(t):
        return "strings" if pa.types.is_string(t.value_type) else "numbers"
    return "string" if pa.types.is_string(t) else "scalar"


# How each shard column is built, decided once (this runs for every asset).
_PLAN = [(f.name, f.type, _kind(f.name, f.type)) for f in SHARD_SCHEMA]


def _column(name: str, value: Any, t: pa.DataType, kind: str) -> pa.Array:
    # Arrays are built from numpy buffers with their final types (no
    # ``pa.array``: see shards.np_array); each equals what ``py_array`` /
    # ``pa.array`` would build (no validity buffer without nulls).
    if value is None:
        return pa.nulls(1, t)
    if kind == "string":
        data = str(value).encode()
        return pa.Array.from_buffers(t, 1, [None, pa.py_buffer(np.array([0, len(data)], np.int32)),
                                            pa.py_buffer(data)])
    if kind == "scalar":
        return np_array([value], t)
    if kind == "xyz":
        inner_t = t.value_type
        flat = np_array(value, inner_t.value_type)
        return _one_list(pa.FixedSizeListArray.from_arrays(flat, type=inner_t), t)
    items = py_array(list(value), t.value_type) if kind == "strings" else np_array(value, t.value_type)
    if pa.types.is_fixed_size_list(t):
        return pa.FixedSizeListArray.from_arrays(items, type=t)
    return _one_list(items, t)


def row_batch(row: dict[str, Any], source: str = "", group_id: str = "") -> pa.RecordBatch:
    """One ``SHARD_SCHEMA`` row from a ``FileResult.row`` dict."""
    full = {**row, "source": source, "group_id": group_id}
    arrays = [_column(name, full[name], t, kind) for name, t, kind in _PLAN]
    return pa.RecordBatch.from_arrays(arrays, schema=SHARD_SCHEMA)


def _null_bytes(t: pa.DataType) -> int:
    return pa.nulls(1, t).nbytes


_NULL_BYTES = {name: _null_bytes(t) for name, t, _ in _PLAN}


def row_nbytes(row: dict[str, Any], source: str = "", group_id: str = "") -> int:
    """``row_batch(row, source, group_id).nbytes`` (the shard-size estimate), without building the batch.

    Arrow's ``nbytes`` counts the bytes an array references: an offsets
    buffer as 4 bytes per element, string data by its length, values by
    their count, a validity bitmap (one bit per element) only where there
    are nulls; a null row is a constant per column. tests/curation/test_shards.py
    checks this against the built batch.
    """
    full = {**row, "source": source, "group_id": group_id}
    total = 0
    for name, t, kind in _PLAN:
        value = full[name]
        if value is None:
            total += _NULL_BYTES[name]
        elif kind == "string":
            total += 4 + len(str(value).encode())
        elif kind == "scalar":
            total += np.dtype(_NUMPY[t]).itemsize
        else:
            outer = 0 if pa.types.is_fixed_size_list(t) else 4
            if kind == "strings":
                items = list(value)
                nulls = any(v is None for v in items)
                total += outer + 4 * len(items) + sum(len(str(v).encode()) for v in items if v is not None) \
                    + ((len(items) + 7) // 8 if nulls else 0)
            else:
                inner = t.value_type.value_type if kind == "xyz" else t.value_type
                total += outer + int(np.size(value)) * np.dtype(_NUMPY[inner]).itemsize
    return total


def _list_column(values: list[Any], t: pa.DataType, kind: str) -> pa.Array:
    """One list column over many rows (no None among them), from one buffer per level."""
    if kind == "strings":
        flat: list[Any] = [v for row in values for v in row]
        items = py_array(flat, t.value_type)
        sizes = [len(row) for row in values]
    else:
        arrays = [np.asarray(v).reshape(-1) for v in values]
        inner_t = t.value_type.value_type if kind == "xyz" else t.value_type
        flat_np = np.concatenate(arrays) if arrays else np.zeros(0)
        items = np_array(flat_np, inner_t)
        width = 3 if kind == "xyz" else 1
        sizes = [len(a) // width for a in arrays]
        if kind == "xyz":
            items = pa.FixedSizeListArray.from_arrays(items, type=t.value_type)
    if pa.types.is_fixed_size_list(t):
        return pa.FixedSizeListArray.from_arrays(items, type=t)
    offsets = np.zeros(len(sizes) + 1, np.int64)
    np.cumsum(sizes, out=offsets[1:])
    if offsets[-1] >= 2**31:
        raise ValueError(f"{offsets[-1]} list items do not fit one Arrow list array")
    return pa.ListArray.from_arrays(np_array(offsets, pa.int32()), items, type=t)


def rows_table(rows: list[dict[str, Any]]) -> pa.Table:
    """A ``SHARD_SCHEMA`` table of ``FileResult.row`` dicts (with ``source`` and ``group_id``; default "").

    Logically equal to concatenating their ``row_batch``es (and Parquet
    writes a table's values, not its chunking, so the same bytes), built
    with one array per column instead of one per row and column.
    """
    columns = []
    for name, t, kind in _PLAN:
        values = [r.get(name, "") if name in ("source", "group_id") else r[name] for r in rows]
        if kind in ("string", "scalar"):
            columns.append(py_array([None if v is None else (str(v) if kind == "string" else v) for v in values], t))
        elif all(v is None for v in values):
            columns.append(pa.nulls(len(values), t))
        elif any(v is None for v in values):  # a column null in some rows only: row by row (rare)
            columns.append(pa.concat_arrays([_column(name, v, t, kind) for v in values]))
        else:
            columns.append(_list_column(values, t, kind))
    return pa.Table.from_arrays(columns, schema=SHARD_SCHEMA)


def _plain(value: Any) -> Any:
    """JSON for the numpy scalars and arrays a row may hold as plain values."""
    if isinstance(value, (np.generic, np.ndarray)):
        return value.tolist()
    raise TypeError(f"cannot store {type(value).__name__} in a cache entry")


class ResultCache:
    """Read and write cached ``FileResult``s under ``OUT/.cache/<key>/``."""

    def __init__(self, out: str | Path, key: str) -> None:
        self.root = Path(out) / ".cache"
        self.dir = self.root / key
        self.dir.mkdir(parents=True, exist_ok=True)

    def _path(self, content_id: str) -> Path:
        return self.dir / f"{content_id}.row"

    def has(self, content_id: str) -> bool:
        """Whether an entry exists (entries appear whole, by rename)."""
        return self._path(content_id).is_file()

    @staticmethod
    def _header(fh: Any) -> tuple[dict[str, Any], int]:
        """(header, offset of the buffer section) of an open entry; ValueError when it is not one."""
        lead = fh.read(16)
        if len(lead) != 16 or lead[:8] != _MAGIC:
            raise ValueError("not a rigbench cache entry")
        n = int.from_bytes(lead[8:], "little")
        blob = fh.read(n)
        if len(blob) != n:
            raise ValueError("truncated cache entry")
        return json.loads(blob), -(-(16 + n) // _ALIGN) * _ALIGN

    def get(self, content_id: str) -> FileResult | None:
        """The cached verdict (without its row) or None; a damaged entry counts as missing."""
        path = self._path(content_id)
        if not path.is_file():
            return None
        try:
            with open(path, "rb") as fh:
                head, _ = self._header(fh)
            return FileResult(**head["result"])
        except (OSError, KeyError, TypeError, ValueError):
            return None

    def row(self, content_id: str) -> dict[str, Any]:
        """The cached shard row of an accepted asset: the ``FileResult.row`` dict (arrays map the file)."""
        with open(self._path(content_id), "rb") as fh:
            head, base = self._header(fh)
            arrays = head["arrays"]
            view = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) if arrays else b""
        row = dict(head["values"])
        for name, (dtype, shape, offset) in arrays.items():
            count = int(np.prod(shape, dtype=np.int64))
            row[name] = np.frombuffer(view, np.dtype(dtype), count, base + offset).reshape(shape)
        return row

    def put(self, result: FileResult) -> None:
        """Store ``result`` atomically (temporary name, then rename)."""
        arrays: dict[str, list[Any]] = {}
        values: dict[str, Any] = {}
        chunks: list[np.ndarray] = []
        offset = 0
        if result.row is not None:
            result.row_bytes = row_nbytes(result.row)
            for name, value in result.row.items():
                if not isinstance(value, np.ndarray):
                    values[name] = value
                    continue
                a = np.ascontiguousarray(value)
                a = a if a.dtype.byteorder != ">" else a.astype(a.dtype.newbyteorder("<"))
                arrays[name] = [a.dtype.str, list(a.shape), offset]
                chunks.append(a)
                offset += -(-a.nbytes // _ALIGN) * _ALIGN
        head = json.dumps({"result": result.meta(), "arrays": arrays, "values": values}, sort_keys=True,
                          default=_plain).encode()
        path = self._path(result.content_id)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        lead = _MAGIC + len(head).to_bytes(8, "little") + head
        with open(tmp, "wb", buffering=1 << 20) as fh:
            fh.write(lead + bytes(-len(lead) % _ALIGN))
            for a in chunks:
                fh.write(memoryview(a).cast("B"))
                fh.write(bytes(-a.nbytes % _ALIGN))
        os.replace(tmp, path)

    def prune(self) -> None:
        """Drop caches of other configurations and stray temporary files."""
        import shutil

        for entry in self.root.iterdir():
            if entry.is_dir() and entry != self.dir:
                shutil.rmtree(entry, ignore_errors=True)
        for tmp in self.dir.glob(".*.tmp"):
            tmp.unlink(missing_ok=True)
