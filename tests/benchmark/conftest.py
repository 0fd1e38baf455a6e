"""Small curated datasets for the scoring tests, written per the layout contract.

``write_dataset(root, assets)`` writes ``root/index.json`` and
``root/splits/{split}-00000.parquet`` (SPLIT_SCHEMA) from a few synthetic
skeletons, so scoring can be tested without the curation pipeline.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from rigbench.schema import SPLIT_SCHEMA


def chain(n: int, *, offset=(0.0, 0.0, 0.0), step=(0.0, 0.02, 0.0), fork_at: int | None = None):
    """(n, 3) joints and (n,) parents: a chain along ``step``; a second branch from ``fork_at``."""
    joints = np.asarray(offset) + np.arange(n)[:, None] * np.asarray(step)
    parents = np.arange(-1, n - 1)
    if fork_at is not None:
        half = n // 2
        joints[half:] = joints[fork_at] + (np.arange(1, n - half + 1)[:, None] * np.asarray([0.02, 0.0, 0.0]))
        parents[half] = fork_at
    return joints, parents


def box_mesh(lo, hi):
    """(8, 3) vertices and (12, 3) faces of an axis-aligned box."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return v, f


def asset(asset_id: str, joints, parents, *, category="humanoid", fmt="fbx", split="test",
          extents=(0.5, 1.0, 0.3), center=(0.0, 0.0, 0.0), scale=1.0, seed=0) -> dict:
    """One SPLIT_SCHEMA row; the mesh is a box of ``extents`` (longest side 1) at the origin."""
    e = np.asarray(extents, float)
    v, f = box_mesh(-e / 2, e / 2)
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-e / 2, e / 2, (256, 3))
    j = np.asarray(joints, float)
    return {
        "asset_id": asset_id, "source": f"{asset_id}.{fmt}", "format": fmt, "category": category,
        "category_confidence": 1.0, "category_source": "mapping", "group_id": asset_id,
        "n_joints": len(j), "joints": j.tolist(), "parents": [int(p) for p in parents],
        "names": [f"j{k}" for k in range(len(j))], "labels": None, "groups": None,
        "vertices": v.tolist(), "faces": f.tolist(), "skin_vertex": None, "skin_joint": None, "skin_weight": None,
        "center": list(center), "scale": float(scale), "points": pts.tolist(),
        "normals": np.tile([0, 1, 0], (256, 1)).tolist(),
        "n_trees": 1, "flags": [], "warnings": [], "split": split,
    }


def write_dataset(root: Path, rows: list[dict]) -> Path:
    """Write ``rows`` as a curated dataset with split shards; returns ``root``.

    The index's ``fingerprint`` (and the split's assignment checksum) is the
    sha256 of the rows, so two datasets with different rows differ.
    """
    (root / "splits").mkdir(parents=True, exist_ok=True)
    digest = hashlib.sha256()
    for split in sorted({r["split"] for r in rows}):
        table = pa.Table.from_pylist([r for r in rows if r["split"] == split], schema=SPLIT_SCHEMA)
        pq.write_table(table, root / "splits" / f"{split}-00000.parquet", compression="zstd")
        digest.update(json.dumps([[r["asset_id"], r["split"], r["joints"]] for r in rows]).encode())
    index = {"schema_version": 1, "kind": "curated", "created_by": "tests", "fingerprint": digest.hexdigest(),
             "counts": {"inputs": len(rows), "accepted": len(rows), "rejected": 0}, "files": [], "manifest": {}}
    (root / "index.json").write_text(json.dumps(index))
    split_index = {**index, "kind": "split", "fingerprint": None, "assignment": {"sha256": digest.hexdigest()}}
    (root / "splits" / "index.json").write_text(json.dumps(split_index))
    return root


@pytest.fixture
def small_gt(tmp_path: Path) -> Path:
    """Four test assets (two humanoid chains, one tetrapod fork, one gltf 60-joint chain) + two train."""
    rows = [
        asset("a" * 8, *chain(6)),
        asset("b" * 8, *chain(8, offset=(0.1, 0.0, 0.0)), center=(1.0, 2.0, 3.0), scale=2.0),
        asset("c" * 8, *chain(10, fork_at=2), category="tetrapod", fmt="gltf", extents=(1.0, 0.4, 0.6)),
        asset("d" * 8, *chain(60, offset=(0.0, -0.45, 0.0), step=(0.0, 0.015, 0.0)), fmt="gltf"),
        asset("t1" * 4, *chain(7, step=(0.0, 0.1, 0.0), offset=(0, -0.3, 0)), split="train",
              extents=(0.5, 1.0, 0.3), seed=1),
        asset("t2" * 4, *chain(9, fork_at=3), category="tetrapod", split="train", extents=(1.0, 0.4, 0.6), seed=2),
    ]
    return write_dataset(tmp_path / "gt", rows)
