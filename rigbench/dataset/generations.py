"""Dataset generations: content fingerprints of a curated dataset and of its split.

A fingerprint names the content, not the run: the same shards give the same
dataset fingerprint whatever the timings in the manifest; the same
assignment gives the same split fingerprint. Derived artifacts (results,
and later token shards, labels and runs) record the fingerprints they were
made from, so that a reader can tell a stale artifact from a current one.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from ..errors import RigbenchError
from .reader import open_dataset

__all__ = ["dataset_fingerprint", "split_fingerprint"]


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
    index = open_dataset(root).index
    if index.get("fingerprint"):
        return str(index["fingerprint"])
    files = [f"{f['path']}:{f.get('sha256', '')}" for f in index["files"]]
    return _digest(f"rigbench-dataset\0{index.get('schema_version', '')}", files)


def split_fingerprint(root: str | Path) -> str:
    """The fingerprint of the split of ``root`` (64 hex): its assignment file's checksum.

    Raises a one-line ``RigbenchError`` when ``root`` has no complete split.
    """
    index = open_dataset(root, index_dir="splits").index
    if index.get("fingerprint"):
        return str(index["fingerprint"])
    assignment = index.get("assignment") or {}
    if not assignment.get("sha256"):
        raise RigbenchError(f"{root}: splits/index.json names no assignment file; rerun `rigbench split {root}`")
    return _digest("rigbench-split", [assignment["sha256"]])
