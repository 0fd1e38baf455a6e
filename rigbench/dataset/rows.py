"""Shard rows as Arrow: one ``SHARD_SCHEMA`` row (or row group) from plain row dicts.

A row dict is what curation's per-file work produces (``FileResult.row``):
arrays already in their final dtypes plus plain values. These builders make
the same arrays ``pa.array`` would, from numpy buffers, so that a row group
built from 32 cached rows at once (``rows_table``) and the concatenation of
their ``row_batch``es write the same shard bytes.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pyarrow as pa

from ..schema import SHARD_SCHEMA
from .shards import _NUMPY, np_array, py_array

__all__ = ["row_batch", "row_nbytes", "rows_table"]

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
    are nulls; a null row is a constant per column. tests/dataset/test_shards.py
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
