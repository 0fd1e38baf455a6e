"""Keeping ``rigbench label``'s labels across a re-curation of the same folder.

Curation rebuilds every shard row from the results cache, which holds no
labels; without this, re-running ``curate`` on a labelled dataset dropped
them from the main shards while the split shards kept theirs. Before the
old index is removed, the labels of a labelled dataset (its ``index.json``
has a ``labels`` block) are saved to ``OUT/.labels-carry.parquet`` (atomic;
an interrupted re-curation finds them there on its next run), and each new
row gets back the labels of its asset when the asset is unchanged: same
asset id, and the same category, joint names and hierarchy (what the
labeler read). Rows that cannot keep theirs are counted, and the new index
says so (``labels.unlabelled``), so readers refuse the dataset until
``rigbench label OUT`` has run (``dataset.generations.check_labels_current``).
"""

from __future__ import annotations

import hashlib
import json
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..dataset.reader import open_dataset
from ..dataset.shards import atomic_path
from ..errors import RigbenchError

__all__ = ["LabelCarry"]

CARRY_FILE = ".labels-carry.parquet"
_COLUMNS = ["asset_id", "category", "names", "parents", "labels", "groups"]
_SCHEMA = pa.schema([("asset_id", pa.string()), ("key", pa.string()), ("labels", pa.list_(pa.string())),
                     ("groups", pa.list_(pa.string()))])


def skeleton_key(category: str | None, names: Any, parents: Any) -> str:
    """What the labeler read of a row: its category, joint names and parent indices (hex digest)."""
    h = hashlib.sha256(str(category).encode())
    h.update(b"\0" + "\0".join(map(str, names)).encode())
    h.update(b"\0" + np.asarray(parents, np.int64).tobytes())
    return h.hexdigest()


class LabelCarry:
    """The labels of the previous generation, by asset id, and what this run kept of them."""

    def __init__(self, path: Path, block: dict[str, Any], by_id: dict[str, tuple[str, list, list]]) -> None:
        self.path, self.block, self.by_id = path, block, by_id
        self.kept = 0
        self.joints = 0
        self.groups: Counter = Counter()

    @classmethod
    def prepare(cls, out: Path) -> LabelCarry | None:
        """Save the labels of ``out`` (labelled and complete) or load those an interrupted run saved."""
        path = out / CARRY_FILE
        index = out / "index.json"
        if index.is_file():
            try:
                ds = open_dataset(out)
            except RigbenchError:
                ds = None
            if ds is not None and ds.index.get("labels"):
                cls._save(path, ds)
            elif ds is not None:  # not labelled: nothing to carry, and an old carry file is moot
                path.unlink(missing_ok=True)
        return cls.load(path) if path.is_file() else None

    @staticmethod
    def _save(path: Path, ds: Any) -> None:
        ids, keys, labels, groups = [], [], [], []
        for row in ds.rows(columns=_COLUMNS):
            if row["labels"] is None:
                continue
            ids.append(row["asset_id"])
            keys.append(skeleton_key(row["category"], row["names"], row["parents"]))
            labels.append(row["labels"])
            groups.append(row["groups"])
        meta = {b"labels": json.dumps(ds.index["labels"]).encode()}
        table = pa.table([pa.array(ids, pa.string()), pa.array(keys, pa.string()), pa.array(labels, _SCHEMA[2].type),
                          pa.array(groups, _SCHEMA[3].type)], schema=_SCHEMA.with_metadata(meta))
        with atomic_path(path) as tmp:
            pq.write_table(table, str(tmp))

    @classmethod
    def load(cls, path: Path) -> LabelCarry | None:
        try:
            table = pq.read_table(path)
            block = json.loads((table.schema.metadata or {}).get(b"labels", b"{}"))
        except (OSError, ValueError, pa.ArrowException) as err:
            raise RigbenchError(f"{path}: unreadable saved labels ({type(err).__name__}: {err}); delete it and "
                                "run `rigbench label` after curating") from err
        cols = {c: table.column(c).to_pylist() for c in _SCHEMA.names}
        by_id = {a: (k, lab, grp) for a, k, lab, grp in zip(cols["asset_id"], cols["key"], cols["labels"],
                                                            cols["groups"])}
        return cls(path, block, by_id)

    def apply(self, row: dict[str, Any], category: str | None) -> dict[str, Any]:
        """``row`` (a cached shard row) with its asset's saved labels when the asset is unchanged."""
        saved = self.by_id.get(row["asset_id"])
        if saved is None or saved[0] != skeleton_key(category, row["names"], row["parents"]):
            return row
        self.kept += 1
        self.joints += len(saved[1])
        self.groups.update(g for g in saved[2] or () if g is not None)
        return {**row, "labels": saved[1], "groups": saved[2]}

    def index_block(self, accepted: int, fingerprint: str) -> dict[str, Any]:
        """The new index's ``labels`` block: the old labeler, what was kept, how many rows lack labels."""
        return {**self.block, "joints": self.joints, "assets": self.kept, "groups": dict(sorted(self.groups.items())),
                "unlabelled": accepted - self.kept, "fingerprint": fingerprint, "carried": True}

    def done(self) -> None:
        """The new index is written (its rows hold the kept labels): the saved copy is no longer needed."""
        self.path.unlink(missing_ok=True)
