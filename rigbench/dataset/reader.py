"""Reading a curated dataset (the shared reader for every consumer of shards).

``open_dataset(OUT)`` checks ``OUT/index.json`` (written last by the
writer, so its absence means a missing or half-written dataset) and that
every file it lists is there with the size it records, then gives the
shards as pyarrow Tables or dict rows::

    ds = open_dataset("out/")
    table = ds.table(columns=["asset_id", "category", "joints"])
    for row in ds.rows(columns=["asset_id", "n_joints"]): ...
    manifest = ds.manifest()

Shards are plain Parquet: DuckDB, Polars and ``datasets`` read them as they
are; this module only adds the completeness check.

Every row is stored once. Before ``rigbench split`` the rows are
``OUT/shards/data-*.parquet``; the split moves them into
``OUT/splits/{train,val,test}-*.parquet`` (the shard columns plus ``split``)
and ``OUT/index.json`` then says ``"rows_in": "splits"``: ``open_dataset(OUT)``
reads the split shards (as the shard columns), ``split_files(OUT, split)``
one split's.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import RigbenchError

__all__ = ["ROWS_IN_SPLITS", "Dataset", "dataset_lock", "open_dataset", "split_files"]


# ``index.json``'s ``rows_in`` once ``rigbench split`` has moved the rows into the split
# shards: the curated dataset's rows are then the split shards listed in
# ``splits/index.json`` (one copy of every row), and its own ``files`` list is empty.
ROWS_IN_SPLITS = "splits"


@dataclass(frozen=True)
class Dataset:
    """A complete dataset folder: ``root``, its parsed ``index`` and shard paths.

    ``shards``: the shard paths relative to ``root`` when they are not the
    index's own ``files`` (a split dataset, whose rows live in the split shards).
    """

    root: Path
    index: dict[str, Any]
    shards: tuple[str, ...] | None = None

    @property
    def files(self) -> list[Path]:
        if self.shards is not None:
            return [self.root / p for p in self.shards]
        return [self.root / f["path"] for f in self.index["files"]]

    def _columns(self, columns: list[str] | None) -> list[str] | None:
        # The curated view of split shards: the shard columns, without the split column.
        if columns is None and self.shards is not None:
            from ..schema import SHARD_SCHEMA

            return SHARD_SCHEMA.names
        return columns

    @property
    def counts(self) -> dict[str, int]:
        return dict(self.index.get("counts", {}))

    def table(self, columns: list[str] | None = None) -> pa.Table:
        """All shard rows as one Table (in shard order); ``columns`` selects a subset."""
        columns = self._columns(columns)
        tables = [pq.read_table(p, columns=columns) for p in self.files]
        if not tables:
            from ..schema import SHARD_SCHEMA

            schema = SHARD_SCHEMA if columns is None else pa.schema([SHARD_SCHEMA.field(c) for c in columns])
            return schema.empty_table()
        return pa.concat_tables(tables)

    def batches(self, columns: list[str] | None = None, batch_size: int = 64) -> Iterator[pa.RecordBatch]:
        """Stream the shards as RecordBatches without holding them all in memory."""
        columns = self._columns(columns)
        for path in self.files:
            yield from pq.ParquetFile(path).iter_batches(batch_size=batch_size, columns=columns)

    def rows(self, columns: list[str] | None = None) -> Iterator[dict[str, Any]]:
        """Stream the rows as dicts (lists for list columns)."""
        for batch in self.batches(columns):
            yield from batch.to_pylist()

    def manifest(self) -> pa.Table:
        """The manifest (every input with its status and reason); empty when the index names none."""
        entry = self.index.get("manifest")
        if not entry:
            from ..schema import MANIFEST_SCHEMA

            return MANIFEST_SCHEMA.empty_table()
        return pq.read_table(self.root / entry["path"])


def open_dataset(out: str | Path, *, verify: bool = False, index_dir: str | None = None) -> Dataset:
    """Open the dataset at ``out`` after checking that it is complete.

    ``index_dir``: a sub-folder holding its own index (``"splits"`` for
    split shards). ``verify``: also check every file's sha256 (reads all
    bytes). Raises a one-line ``RigbenchError`` naming ``out`` when the
    folder or its ``index.json`` is missing, unreadable, or lists a file
    that is missing or has the wrong size or checksum.
    """
    root = Path(out)
    base = root / index_dir if index_dir else root
    path = base / "index.json"
    if not root.is_dir():
        raise RigbenchError(f"{root}: no such dataset folder")
    if not path.is_file():
        raise RigbenchError(f"{root}: not a complete rigbench dataset (no {path.relative_to(root)}; "
                            "curation missing or interrupted: rerun it to resume)")
    try:
        index = json.loads(path.read_text())
        files = index["files"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise RigbenchError(f"{root}: unreadable {path.name} ({type(err).__name__}: {err})") from err
    shards = None
    entries = [(base, e) for e in files] + ([(base, index["manifest"])] if index.get("manifest") else [])
    if index_dir is None and index.get("rows_in") == ROWS_IN_SPLITS:
        if not (root / ROWS_IN_SPLITS / "index.json").is_file():
            fix = (f"run `rigbench split {root}` to put back the previous split"
                   if any(root.glob(f".{ROWS_IN_SPLITS}.old-*/index.json")) else "re-run curation")
            raise RigbenchError(f"{root}: half-written split: index.json says the rows are in {ROWS_IN_SPLITS}/, "
                                f"but {ROWS_IN_SPLITS}/index.json is missing; {fix}")
        split_index = open_dataset(root, verify=verify, index_dir=ROWS_IN_SPLITS).index
        shards = tuple(f"{ROWS_IN_SPLITS}/{e['path']}" for e in split_index["files"])
    for at, entry in entries:
        f = at / entry["path"]
        name = (Path(index_dir) / entry["path"]).as_posix() if index_dir else entry["path"]  # relative to root
        if not f.is_file():
            raise RigbenchError(f"{root}: half-written dataset: {name} listed in index.json is missing")
        if "bytes" in entry and f.stat().st_size != entry["bytes"]:
            raise RigbenchError(f"{root}: half-written dataset: {name} has {f.stat().st_size} bytes, "
                                f"index.json says {entry['bytes']}")
        if verify and "sha256" in entry:
            digest = hashlib.sha256(f.read_bytes()).hexdigest()
            if digest != entry["sha256"]:
                raise RigbenchError(f"{root}: {name} does not match its sha256 in index.json")
    return Dataset(base, index, shards)


@contextmanager
def dataset_lock(root: Path, command: str = "rigbench") -> Iterator[None]:
    """Hold ``root/.lock`` while ``command`` writes the dataset: two writers would interleave files."""
    import fcntl

    with open(Path(root) / ".lock", "w") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            raise RigbenchError(f"{root}: another rigbench run is writing this folder ({command} needs it alone); "
                                "try again when it ends") from err
        yield


def split_files(root: Path, split: str) -> list[Path]:
    """The shards of one split of a curated dataset; one-line error naming what is missing.

    Every reader of split shards (score, baseline, train, predict) comes
    through here, so a split made from an earlier curation of ``root`` is
    refused (``generations.check_split_current``) with the command that
    refreshes it.
    """
    from .generations import check_split_current

    root = Path(root)
    open_dataset(root)  # raises when root is not a complete curated dataset
    if not (root / "splits" / "index.json").is_file():
        raise RigbenchError(f"{root}: not split yet (no splits/index.json); run `rigbench split {root}`")
    check_split_current(root)
    # Globbed rather than read from splits/index.json: only this split's shards are wanted.
    files = sorted((root / "splits").glob(f"{split}-*.parquet"))
    if not files:
        raise RigbenchError(f"{root}: no '{split}' split shards (splits/{split}-*.parquet)")
    return files
