"""Synthetic split inputs: assets over 7 categories x 3 joint bins with near-duplicate groups,
as arrays (for split.py) or as a complete curated dataset folder (for split_io.py)."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pyarrow as pa

from rigbench.dataset.shards import write_index, write_manifest, write_shards
from rigbench.schema import SHARD_SCHEMA

CATEGORIES = ("humanoid", "tetrapod", "bird", "aquatic", "weapon", "vehicle", "other")


def synth_assets(n: int = 2000, seed: int = 0, start: int = 0) -> dict[str, np.ndarray]:
    """(n,) columns asset_id, category, n_joints, group_id, format; ids numbered from ``start``.

    Bin masses 50/35/15 %, unequal category shares, and about a quarter of
    the assets in near-duplicate groups of 2-5 sharing category and (nearly)
    joint count; one group straddles the 50-joint bin edge.
    """
    rng = np.random.default_rng(seed)
    category = rng.choice(CATEGORIES, n, p=[0.3, 0.2, 0.1, 0.1, 0.1, 0.1, 0.1]).astype(object)
    bin_ = rng.choice(3, n, p=[0.5, 0.35, 0.15])
    n_joints = np.where(bin_ == 0, rng.integers(5, 50, n),
                        np.where(bin_ == 1, rng.integers(50, 150, n), rng.integers(150, 300, n)))
    ids = np.array([hashlib.sha256(f"asset-{start + i}".encode()).hexdigest() for i in range(n)], dtype=object)
    group = ids.copy()
    i = 0
    while i < n - 5:
        k = int(rng.integers(2, 6))
        group[i + 1:i + k] = group[i]
        category[i + 1:i + k] = category[i]
        n_joints[i + 1:i + k] = n_joints[i] + rng.integers(0, 2, k - 1)
        i += k + int(rng.integers(3, 8))
    n_joints[0], n_joints[1] = 49, 50  # the group of asset 0 straddles the bin edge
    fmt = rng.choice(["fbx", "gltf", "usd", "rignet"], n).astype(object)
    return {"asset_id": ids, "category": category, "n_joints": n_joints.astype(np.int64), "group_id": group,
            "format": fmt}


def _row(cols: dict[str, np.ndarray], i: int) -> dict:
    j = int(cols["n_joints"][i])
    joints = (np.arange(j * 3, dtype=np.float32).reshape(j, 3) / (3 * j) - 0.5).tolist()
    tri = [[-0.5, -0.5, 0.0], [0.5, -0.5, 0.0], [0.0, 0.5, 0.0]]
    return {
        "asset_id": cols["asset_id"][i], "source": f"raw/{cols['asset_id'][i][:12]}.{cols['format'][i]}",
        "format": cols["format"][i], "category": cols["category"][i], "category_confidence": 1.0,
        "category_source": "mapping", "group_id": cols["group_id"][i], "n_joints": j, "joints": joints,
        "parents": [-1, *range(j - 1)], "names": [f"j{k}" for k in range(j)], "labels": None, "groups": None,
        "vertices": tri, "faces": [[0, 1, 2]], "skin_vertex": [0, 1, 2], "skin_joint": [0, 0, 0],
        "skin_weight": [1.0, 1.0, 1.0], "center": [0.0, 0.0, 0.0], "scale": 1.0, "points": tri,
        "normals": [[0.0, 0.0, 1.0]] * 3, "n_trees": 1, "flags": [], "warnings": [],
    }


def write_dataset(out: Path, cols: dict[str, np.ndarray], target_bytes: int = 200_000) -> Path:
    """Write ``cols`` as a complete curated dataset (shards sorted by asset id, manifest, index.json)."""
    out.mkdir(parents=True, exist_ok=True)
    order = np.argsort(cols["asset_id"].astype(str))
    rows = [_row(cols, int(i)) for i in order]
    table = pa.Table.from_pylist(rows, schema=SHARD_SCHEMA)
    loaders = [(100 + 12 * r["n_joints"] * 3, (lambda i=i: table.slice(i, 1))) for i, r in enumerate(rows)]
    files = write_shards(out, loaders, target_bytes)
    records = [{"path": r["source"], "asset_id": r["asset_id"], "format": r["format"], "status": "accepted",
                "category": r["category"], "n_joints": r["n_joints"], "n_vertices": 3, "group_id": r["group_id"]}
               for r in rows]
    manifest = write_manifest(out, records)
    n = len(rows)
    write_index(out, {"inputs": n, "accepted": n, "rejected": 0}, files, manifest)
    return out
