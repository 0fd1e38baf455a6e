"""Labelling a curated dataset in place, and labelling one asset file.

``label_dataset(OUT)`` fills the ``labels`` / ``groups`` columns of every
curated shard (``OUT/shards``) and, when present, every split shard
(``OUT/splits``) with the rule labeler, using each row's ``category``.
Nothing else in a row changes. Writing is crash-safe:

1. every new shard is written under a temporary name next to the old one;
2. a journal ``OUT/.label-journal.json`` lists the new files' sizes;
3. the temporaries are renamed over the old shards;
4. ``index.json`` (then ``splits/index.json``, whose ``source`` checksum
   names the curated index) is rewritten with the new checksums, last;
5. the journal is removed.

A run killed in step 3 leaves shards that are each either old or new
(same rows, only labels differ); ``open_dataset`` then reports a
half-written dataset, and rerunning ``label`` accepts either size per file
(via the journal) and finishes. Writer options are fixed, so the bytes are
a function of the rows: labelling twice gives identical files.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..dataset.reader import Dataset, dataset_lock, open_dataset
from ..errors import RigbenchError
from ..interrupts import deferred
from ..schema import SHARD_SCHEMA, SPLIT_SCHEMA
from ..semantics.labels import Labeler, RuleLabeler
from ..skeleton import Skeleton

__all__ = ["LabelSummary", "label_dataset", "label_file", "read_skeletons", "row_skeleton"]

_JOURNAL = ".label-journal.json"
_LABEL_TYPE = pa.list_(pa.string())
SKELETON_COLUMNS = ["asset_id", "category", "joints", "parents", "names", "labels"]


def row_skeleton(row: dict[str, Any]) -> Skeleton:
    """The normalized-frame ``Skeleton`` of one shard row (dict with joints, parents, names[, labels])."""
    joints = np.asarray(row["joints"], dtype=np.float64).reshape(-1, 3)
    return Skeleton(joints, np.asarray(row["parents"], dtype=np.int32), tuple(row["names"]),
                    tuple(row["labels"]) if row.get("labels") is not None else None)


def read_skeletons(ds: Dataset, batch_size: int = 256) -> Iterator[tuple[dict[str, Any], Skeleton | None, str]]:
    """Stream (row of SKELETON_COLUMNS, skeleton or None, error text) over ``ds``'s shards."""
    for batch in ds.batches(columns=SKELETON_COLUMNS, batch_size=batch_size):
        for row in batch.to_pylist():
            try:
                yield row, row_skeleton(row), ""
            except RigbenchError as err:  # a bad row is recorded and skipped, never fatal
                yield row, None, str(err)


@dataclass
class LabelSummary:
    """What ``label_dataset`` did: rows and joints labelled, per-group joint counts, files rewritten."""

    out: Path
    rows: int = 0
    joints: int = 0
    groups: Counter = field(default_factory=Counter)
    classes: Counter = field(default_factory=Counter)
    failed: list[tuple[str, str]] = field(default_factory=list)  # (asset id, reason)
    shards: int = 0
    split_shards: int = 0

    def line(self) -> str:
        per_group = ", ".join(f"{g} {n}" for g, n in sorted(self.groups.items(), key=lambda kv: (-kv[1], kv[0])))
        failed = f"; {len(self.failed)} failed (first: {self.failed[0][1]})" if self.failed else ""
        splits = f" + {self.split_shards} split shard(s)" if self.split_shards else ""
        return (f"labelled {self.joints} joints in {self.rows} assets ({per_group or 'no joints'}){failed}; "
                f"rewrote {self.shards} shard(s){splits} in {self.out}")


def _open(root: Path, index_dir: str | None, journal: dict[str, Any]) -> Dataset:
    """``open_dataset``, except that a file may also have the size the journal gives it (resume)."""
    if not journal:
        return open_dataset(root, index_dir=index_dir)
    base = root / index_dir if index_dir else root
    try:
        index = json.loads((base / "index.json").read_text())
    except (OSError, ValueError) as err:
        raise RigbenchError(f"{root}: unreadable {base / 'index.json'} while resuming a label run ({err})") from err
    for entry in index["files"]:
        path = base / entry["path"]
        done = journal.get(path.relative_to(root).as_posix())
        sizes = {entry.get("bytes"), done}
        if not path.is_file() or path.stat().st_size not in sizes:
            raise RigbenchError(f"{root}: half-written dataset: {path.relative_to(root)} matches neither "
                                "index.json nor the interrupted label run; re-run curation")
    return Dataset(base, index)


def _writer_options(index_dir: str | None) -> tuple[dict[str, Any], Any, pa.Schema]:
    # The same fixed options as the writer that made the shards: identical bytes for identical rows.
    from ..dataset.shards import SHARD_DICTIONARY_COLUMNS, WRITER_OPTIONS

    if index_dir is None:
        return dict(WRITER_OPTIONS), SHARD_DICTIONARY_COLUMNS, SHARD_SCHEMA
    from ..split.run import SPLIT_WRITER_OPTIONS

    opts = dict(SPLIT_WRITER_OPTIONS)
    return opts, opts.pop("use_dictionary"), SPLIT_SCHEMA


def _relabel(table: pa.Table, label_of: Callable[[dict[str, Any]], tuple[list[str], list[str]] | None],
             schema: pa.Schema) -> pa.Table:
    table = table.cast(schema)  # the declared schema (and its metadata), whatever the file carried
    cols = table.select(SKELETON_COLUMNS[:5]).to_pylist()
    out = [label_of(r) for r in cols]
    labels = pa.array([None if o is None else o[0] for o in out], _LABEL_TYPE)
    groups = pa.array([None if o is None else o[1] for o in out], _LABEL_TYPE)
    for name, values in (("labels", labels), ("groups", groups)):
        i = table.schema.get_field_index(name)
        table = table.set_column(i, table.schema.field(i), values)
    return table


def _write_temp(path: Path, table: pa.Table, opts: dict[str, Any], dictionary: Any) -> Path:
    from ..dataset.shards import ROW_GROUP_ROWS

    tmp = path.with_name(f".{path.name}.{os.getpid()}.label.tmp")
    writer = pq.ParquetWriter(str(tmp), table.schema, use_dictionary=dictionary, **opts)
    try:
        writer.write_table(table, row_group_size=ROW_GROUP_ROWS)
    finally:
        writer.close()
    return tmp


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _write_json(path: Path, obj: dict[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n")
    os.replace(tmp, path)


def label_dataset(
    out: str | Path,
    labeler: Labeler | None = None,
    *,
    on_total: Callable[[int], None] | None = None,
    on_rows: Callable[[int], None] | None = None,
) -> LabelSummary:
    """Label every row of the curated dataset at ``out`` (and its split shards), in place (module doc).

    Raises a one-line ``RigbenchError`` naming ``out`` for a missing or
    half-written dataset; rows whose skeleton cannot be labelled keep null
    labels and are listed in ``failed``.
    """
    root = Path(out)
    if not root.is_dir():
        open_dataset(root)  # its one-line error for a missing folder
    with dataset_lock(root):
        return _label_dataset(root, labeler or RuleLabeler(), on_total, on_rows)


def _label_dataset(root: Path, labeler: Labeler, on_total: Callable[[int], None] | None,
                   on_rows: Callable[[int], None] | None) -> LabelSummary:
    journal_path = root / _JOURNAL
    journal: dict[str, Any] = {}
    if journal_path.is_file():
        try:
            journal = json.loads(journal_path.read_text())["files"]
        except (OSError, ValueError, KeyError) as err:
            raise RigbenchError(f"{journal_path}: unreadable label journal ({err}); delete it and re-run") from err
    from ..dataset.generations import check_split_current, index_fingerprint

    if not journal and (root / "splits").is_dir():
        check_split_current(root)  # a stale split is refreshed first (`rigbench split`), never labelled as is
    parts = [(None, _open(root, None, journal))]
    if (root / "splits").is_dir():
        parts.append(("splits", _open(root, "splits", journal)))
    # The generation labelled: it stays the dataset's fingerprint (labels are derived, not content).
    fingerprint = index_fingerprint(parts[0][1].index)
    summary = LabelSummary(root)
    done: dict[str, tuple[list[str], list[str]] | None] = {}

    def label_of(row: dict[str, Any]) -> tuple[list[str], list[str]] | None:
        key = row["asset_id"]
        if key not in done:  # split shards repeat the curated rows: label each asset once
            try:
                classes, groups = labeler.label(row_skeleton(row), row["category"])
                done[key] = (list(classes), list(groups))
                summary.rows += 1
                summary.joints += len(classes)
                summary.groups.update(groups)
                summary.classes.update(classes)
            except RigbenchError as err:
                done[key] = None
                summary.failed.append((key, f"{key[:12]}: {err}"))
        return done[key]

    if on_total is not None:
        on_total(sum(int(e.get("rows", 0)) for _, ds in parts for e in ds.index["files"]))
    temps: list[tuple[Path, Path]] = []
    try:
        new_entries: list[list[dict[str, Any]]] = []
        for index_dir, ds in parts:
            opts, dictionary, schema = _writer_options(index_dir)
            entries = []
            for entry, path in zip(ds.index["files"], ds.files):
                table = _relabel(pq.read_table(path), label_of, schema)
                tmp = _write_temp(path, table, opts, dictionary)
                temps.append((tmp, path))
                entries.append({**entry, "rows": table.num_rows, "bytes": tmp.stat().st_size,
                                "sha256": _digest(tmp)})
                if on_rows is not None:
                    on_rows(table.num_rows)
            new_entries.append(entries)
        _write_json(journal_path, {"files": {final.relative_to(root).as_posix(): tmp.stat().st_size
                                             for tmp, final in temps}})
        with deferred():  # Ctrl-C waits for the renames and the new indexes (a few ms)
            _swap(root, parts, new_entries, temps, labeler, summary, fingerprint, journal_path)
    except OSError as err:
        raise RigbenchError(f"{root}: cannot rewrite the shards ({type(err).__name__}: {err})") from err
    finally:
        for tmp, _ in temps:
            tmp.unlink(missing_ok=True)
    summary.shards = len(new_entries[0])
    summary.split_shards = len(new_entries[1]) if len(new_entries) > 1 else 0
    return summary


def _swap(root: Path, parts: list[tuple[str | None, Dataset]], new_entries: list[list[dict[str, Any]]],
          temps: list[tuple[Path, Path]], labeler: Labeler, summary: LabelSummary, fingerprint: str,
          journal_path: Path) -> None:
    """Steps 3-5 of the module doc: rename the new shards in, rewrite the indexes, drop the journal."""
    for tmp, final in temps:
        os.replace(tmp, final)
    for (index_dir, ds), entries in zip(parts, new_entries):
        index = {**ds.index, "files": entries,
                 "labels": {"labeler": type(labeler).__name__, "joints": summary.joints,
                            "assets": summary.rows, "failed": len(summary.failed),
                            "groups": dict(sorted(summary.groups.items())), "unlabelled": 0,
                            "fingerprint": fingerprint}}
        if index_dir is None:
            index["fingerprint"] = fingerprint  # pinned: the rewritten shards have new checksums
        elif isinstance(index.get("source"), dict):
            index["source"] = {**index["source"], "index_sha256": _digest(root / "index.json"),
                               "fingerprint": fingerprint}
        _write_json(ds.root / "index.json", index)
    journal_path.unlink(missing_ok=True)


def label_file(path: str | Path, category: str | None = None, labeler: Labeler | None = None) -> list[dict[str, Any]]:
    """Label the skeleton(s) of one asset file: per asset {file, asset_id, category, joints: [...]}.

    ``category`` None: the asset's own category, else ``infer_category``.
    Each joint: index, name, parent, class, group.
    """
    from ..formats.reading import load
    from ..semantics.categories import infer_category

    labeler = labeler or RuleLabeler()
    out = []
    for asset in load(path):
        sk = asset.skeleton
        cat = category or asset.category or infer_category(sk)[0]
        classes, groups = labeler.label(sk, cat)
        joints = [{"index": k, "name": sk.names[k], "parent": int(sk.parents[k]), "class": c, "group": g}
                  for k, (c, g) in enumerate(zip(classes, groups))]
        out.append({"file": str(path), "asset_id": asset.asset_id, "category": cat,
                    "groups": dict(Counter(groups)), "joints": joints})
    return out
