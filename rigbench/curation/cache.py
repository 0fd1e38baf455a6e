"""The per-file results cache that makes curation resumable.

One Arrow IPC file per processed input, ``OUT/.cache/<config key>/<content
id>.arrow``: the shard row of an accepted asset (zero rows otherwise) with
the verdict as JSON in the schema metadata. Files are written under a
temporary name and renamed, so a run killed at any point leaves only whole
entries; the directory is keyed on the work configuration, so changing a
filter option never reuses an old verdict. The final shards are always
built from these entries, which is why a resumed run writes the same bytes
as an uninterrupted one.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pyarrow as pa

from ..schema import SHARD_SCHEMA
from .shards import np_array, py_array
from .work import FileResult

__all__ = ["ResultCache", "row_batch"]

_META_KEY = b"rigbench_result"
_XYZ_COLUMNS = ("joints", "vertices", "points", "normals")


def _one_list(values: pa.Array, list_type: pa.DataType) -> pa.Array:
    """A one-row list array holding ``values``."""
    return pa.ListArray.from_arrays(np_array([0, len(values)], pa.int32()), values, type=list_type)


def _column(name: str, value: Any, field: pa.Field) -> pa.Array:
    # Arrays are built from numpy buffers with their final types (no
    # ``pa.array``: see shards.np_array): this runs once per asset.
    t = field.type
    if value is None:
        return pa.nulls(1, t)
    if name in _XYZ_COLUMNS or name == "faces":
        inner_t = t.value_type
        flat = np_array(value, inner_t.value_type)
        return _one_list(pa.FixedSizeListArray.from_arrays(flat, type=inner_t), t)
    if pa.types.is_list(t) or pa.types.is_fixed_size_list(t):
        if pa.types.is_string(t.value_type):
            items = py_array(list(value), t.value_type)
        else:
            items = np_array(value, t.value_type)
        if pa.types.is_fixed_size_list(t):
            return pa.FixedSizeListArray.from_arrays(items, type=t)
        return _one_list(items, t)
    return py_array([value], t)


def row_batch(row: dict[str, Any], source: str = "", group_id: str = "") -> pa.RecordBatch:
    """One ``SHARD_SCHEMA`` row from a ``FileResult.row`` dict."""
    full = {**row, "source": source, "group_id": group_id}
    arrays = [_column(f.name, full[f.name], f) for f in SHARD_SCHEMA]
    return pa.RecordBatch.from_arrays(arrays, schema=SHARD_SCHEMA)


class ResultCache:
    """Read and write cached ``FileResult``s under ``OUT/.cache/<key>/``."""

    def __init__(self, out: str | Path, key: str) -> None:
        self.root = Path(out) / ".cache"
        self.dir = self.root / key
        self.dir.mkdir(parents=True, exist_ok=True)

    def _path(self, content_id: str) -> Path:
        return self.dir / f"{content_id}.arrow"

    def has(self, content_id: str) -> bool:
        """Whether an entry exists (entries appear whole, by rename)."""
        return self._path(content_id).is_file()

    def get(self, content_id: str) -> FileResult | None:
        """The cached verdict (without its row) or None; a damaged entry counts as missing."""
        path = self._path(content_id)
        if not path.is_file():
            return None
        try:
            with pa.memory_map(str(path)) as src:
                meta = pa.ipc.open_file(src).schema.metadata or {}
            return FileResult(**json.loads(meta[_META_KEY]))
        except (OSError, pa.ArrowException, KeyError, TypeError, ValueError):
            return None

    def row(self, content_id: str) -> pa.Table:
        """The cached shard row (a one-row ``SHARD_SCHEMA`` table) of an accepted asset."""
        with pa.memory_map(str(self._path(content_id))) as src:
            table = pa.ipc.open_file(src).read_all()
        return table.replace_schema_metadata(SHARD_SCHEMA.metadata)

    def put(self, result: FileResult) -> None:
        """Store ``result`` atomically (temporary name, then rename)."""
        batches = []
        if result.row is not None:
            batches = [row_batch(result.row)]
            result.row_bytes = batches[0].nbytes
        meta = result.meta()
        schema = SHARD_SCHEMA.with_metadata({_META_KEY: json.dumps(meta, sort_keys=True)})
        path = self._path(result.content_id)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        with pa.OSFile(str(tmp), "wb") as sink, pa.ipc.new_file(sink, schema) as writer:
            for b in batches:
                writer.write_batch(b)
        os.replace(tmp, path)

    def prune(self) -> None:
        """Drop caches of other configurations and stray temporary files."""
        import shutil

        for entry in self.root.iterdir():
            if entry.is_dir() and entry != self.dir:
                shutil.rmtree(entry, ignore_errors=True)
        for tmp in self.dir.glob(".*.tmp"):
            tmp.unlink(missing_ok=True)
