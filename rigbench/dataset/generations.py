"""Dataset generations: content fingerprints of a curated dataset and of its split.

A fingerprint names the content, not the run: the same shards give the same
dataset fingerprint whatever the timings in the manifest; the same
assignment gives the same split fingerprint. Derived artifacts (results,
and later token shards, labels and runs) record the fingerprints they were
made from, so that a reader can tell a stale artifact from a current one.

What records what (every check below refuses with one line naming the
command that refreshes the artifact):

- ``index.json``  ``fingerprint``: written by ``rigbench curate``
  (``curated_fingerprint``: the accepted assets, their sources, categories
  and groups, and the work configuration; not the shard bytes, so
  ``rigbench label`` and a new shard encoding leave it as it is);
- ``splits/index.json``  ``source.fingerprint``: the dataset it split
  (``check_split_current``; ``rigbench split OUT`` refreshes it and keeps
  the old assignment of assets still present);
- ``index.json`` / ``splits/index.json``  ``labels.fingerprint``: the
  dataset generation that was labelled (``check_labels_current``);
- token shards' ``index.json`` and a run's ``config.json``  ``source``:
  ``{"dataset", "split"}`` fingerprints (``source_of``, ``check_source``).
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from ..errors import RigbenchError
from .reader import open_dataset

__all__ = [
    "StaleError",
    "check_labels_current",
    "check_source",
    "check_split_current",
    "curated_fingerprint",
    "dataset_fingerprint",
    "index_fingerprint",
    "source_of",
    "split_fingerprint",
    "split_source",
]


class StaleError(RigbenchError):
    """A derived artifact (split, labels, token shards, run) was made from another generation of its dataset."""

    code = "stale"


def _digest(tag: str, parts: list[str]) -> str:
    h = hashlib.sha256(tag.encode())
    for part in parts:
        h.update(b"\0" + part.encode())
    return h.hexdigest()


def dataset_fingerprint(root: str | Path) -> str:
    """The content fingerprint of the curated dataset at ``root`` (64 hex).

    ``index.json``'s ``fingerprint`` when it has one, else the sha256 of the
    schema version and each shard's path and sha256 as the index lists them.
    """
    return index_fingerprint(open_dataset(root).index)


def index_fingerprint(index: dict[str, Any]) -> str:
    """``dataset_fingerprint`` of an already parsed curated ``index.json``."""
    if index.get("fingerprint"):
        return str(index["fingerprint"])
    files = [f"{f['path']}:{f.get('sha256', '')}" for f in index["files"]]
    return _digest(f"rigbench-dataset\0{index.get('schema_version', '')}", files)


def split_fingerprint(root: str | Path) -> str:
    """The fingerprint of the split of ``root`` (64 hex): its assignment file's checksum.

    A split not written by ``rigbench split`` (no assignment file): the
    digest of its shard entries. Raises a one-line ``RigbenchError`` when
    ``root`` has no complete split.
    """
    index = open_dataset(root, index_dir="splits").index
    if index.get("fingerprint"):
        return str(index["fingerprint"])
    assignment = index.get("assignment") or {}
    if not assignment.get("sha256"):  # a split not written by `rigbench split`: its shard entries
        files = [f"{f['path']}:{f.get('sha256', f.get('bytes', ''))}" for f in index["files"]]
        return _digest("rigbench-split-files", files)
    return _digest("rigbench-split", [assignment["sha256"]])


def curated_fingerprint(work_key: str, rows: Iterable[tuple[str, str, str | None, str | None]]) -> str:
    """The ``fingerprint`` curate writes into ``index.json`` (64 hex).

    work_key: the work configuration's key (what decides verdicts and rows);
    rows: (asset_id, source, category, group_id) of every accepted asset.
    Order-free (sorted here); labels and shard encoding are not part of it.
    """
    from ..schema import SCHEMA_VERSION

    parts = sorted("\t".join("" if v is None else str(v) for v in row) for row in rows)
    return _digest(f"rigbench-curated\0{SCHEMA_VERSION}\0{work_key}", parts)


def _index_sha256(root: Path) -> str:
    return hashlib.sha256((root / "index.json").read_bytes()).hexdigest()


def split_source(root: str | Path) -> dict[str, str]:
    """What ``splits/index.json`` records of the dataset it was made from (``source``)."""
    root = Path(root)
    return {"fingerprint": dataset_fingerprint(root), "index_sha256": _index_sha256(root)}


def check_split_current(root: str | Path) -> dict[str, Any]:
    """The split index of ``root`` when it was made from the current shards; else a one-line ``StaleError``.

    A split from before fingerprints is current when the curated
    ``index.json`` is byte for byte the one it names (one naming no source
    at all, not written by ``rigbench split``, is taken as it is). Raises the reader's
    one-line errors for a missing or half-written dataset or split.
    """
    root = Path(root)
    current = dataset_fingerprint(root)
    index = open_dataset(root, index_dir="splits").index
    source = index.get("source") or {}
    made_from = source.get("fingerprint")
    if made_from:
        stale = made_from != current
    else:  # before fingerprints: the curated index it names; a split naming nothing cannot be checked
        stale = bool(source.get("index_sha256")) and source["index_sha256"] != _index_sha256(root)
    if stale:
        was = f" (made from {made_from[:12]}, shards now {current[:12]})" if made_from else ""
        raise StaleError(f"{root}: stale split: splits/ was made from an earlier curation of this folder{was}; "
                         f"run `rigbench split {root}` (assets still present keep their split)")
    return index


def check_labels_current(root: str | Path) -> None:
    """Refuse (one-line ``StaleError``) a dataset whose labels are partial or from an earlier curation.

    A dataset never labelled passes (readers label on the fly and say so);
    one labelled by ``rigbench label`` must have labels for the current
    generation on every row: re-curating keeps them for unchanged assets
    and records how many rows it could not keep (``labels.unlabelled``).
    """
    root = Path(root)
    index = open_dataset(root).index
    labels = index.get("labels")
    if not labels:
        return
    current = dataset_fingerprint(root)
    made_from = labels.get("fingerprint")
    missing = int(labels.get("unlabelled") or 0)
    if (made_from and made_from != current) or missing:
        what = f"{missing} asset(s) have no labels" if missing else "the labels are from an earlier curation"
        raise StaleError(f"{root}: stale labels: {what} since it was re-curated; run `rigbench label {root}`")


def source_of(root: str | Path, split: bool) -> dict[str, str | None]:
    """``{"dataset", "split"}`` fingerprints a token set or a run records (split None when not from a split)."""
    return {"dataset": dataset_fingerprint(root), "split": split_fingerprint(root) if split else None}


def check_source(root: str | Path, recorded: dict[str, Any] | None, what: str, refresh: str) -> None:
    """Refuse (one-line ``StaleError``) an artifact whose recorded ``source`` is not ``root``'s current one.

    what: the artifact in words ("token shards tokens/semantic-128");
    refresh: the command that rebuilds it. An artifact that records no
    fingerprints (made before them) is refused too: it cannot be vouched for.
    """
    recorded = recorded or {}
    if not recorded.get("dataset"):
        raise StaleError(f"{root}: {what} records no dataset fingerprint (made by an older rigbench); "
                         f"run `{refresh}`")
    now = source_of(root, split=bool(recorded.get("split")))
    for key in ("dataset", "split"):
        if recorded.get(key) and recorded[key] != now[key]:
            raise StaleError(f"{root}: stale {what}: made from an earlier {'curation' if key == 'dataset' else key} "
                             f"({recorded[key][:12]}, now {str(now[key])[:12]}); run `{refresh}`")
