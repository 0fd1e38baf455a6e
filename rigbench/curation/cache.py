"""The per-file results cache that makes curation resumable.

One file per processed input, ``OUT/.cache/<config key>/<content id>.row``:
the verdict as JSON and, for an accepted asset, its shard row: the row's
arrays as raw little-endian buffers (``work.process_file`` made them in
their final dtypes) and its other values in the JSON. Written with one
buffered write and no Arrow objects, since a worker writes one per file;
``dataset.shards.write_shards`` builds each row group's columns from 32 such
rows at once (``dataset.rows.rows_table``), the same table ``row_batch`` rows
would concatenate to, so the same shard bytes. Files are written under a temporary name and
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

from ..dataset.rows import row_nbytes
from .work import FileResult

__all__ = ["ResultCache"]

_MAGIC = b"RBROW01\n"
_ALIGN = 64
def _plain(value: Any) -> Any:
    """JSON for the numpy scalars and arrays a row may hold as plain values."""
    if isinstance(value, (np.generic, np.ndarray)):
        return value.tolist()
    raise TypeError(f"cannot store {type(value).__name__} in a cache entry")


def _write_all(fd: int, parts: list[Any]) -> None:
    """Write the byte-like ``parts`` to ``fd`` in order (``os.writev``, resumed after short writes)."""
    views = [memoryview(p) for p in parts if len(p)]
    while views:
        done = os.writev(fd, views[:1024])  # (IOV_MAX)
        while views and done >= len(views[0]):
            done -= len(views[0])
            views.pop(0)
        if done:
            views[0] = views[0][done:]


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
        parts: list[Any] = [lead + bytes(-len(lead) % _ALIGN)]
        for a in chunks:
            parts += [memoryview(a).cast("B"), bytes(-a.nbytes % _ALIGN)]
        # One gathered write straight from the arrays (a buffered file copied every
        # array into its buffer first); writev may write less than asked: go on from there.
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        try:
            _write_all(fd, parts)
        finally:
            os.close(fd)
        os.replace(tmp, path)

    def remove(self) -> None:
        """Delete ``OUT/.cache`` altogether (after a finished run: the shards hold the rows)."""
        import shutil

        shutil.rmtree(self.root, ignore_errors=True)

    def prune(self) -> None:
        """Drop caches of other configurations and stray temporary files."""
        import shutil

        for entry in self.root.iterdir():
            if entry.is_dir() and entry != self.dir:
                shutil.rmtree(entry, ignore_errors=True)
        for tmp in self.dir.glob(".*.tmp"):
            tmp.unlink(missing_ok=True)
