"""Tiny split datasets for the model tests: synth assets written as split shards per the layout contract."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from rigbench.curation.sampling import sample_surface
from rigbench.schema import SPLIT_SCHEMA
from rigbench.synth.assets import synthesize


def _row(asset, split: str, n_points: int) -> dict:
    norm = asset.normalized()
    sk = norm.skeleton
    points, normals = sample_surface(norm.vertices, norm.faces, n=n_points, seed=7)
    xyz = lambda a: np.asarray(a, np.float32).tolist()  # noqa: E731
    return {
        "asset_id": asset.asset_id, "source": f"raw/{asset.asset_id}.glb", "format": "gltf",
        "category": asset.category, "category_confidence": 1.0, "category_source": "mapping",
        "group_id": asset.asset_id, "n_joints": sk.n_joints, "joints": xyz(sk.joints),
        "parents": sk.parents.tolist(), "names": list(sk.names), "labels": list(sk.labels), "groups": None,
        "vertices": xyz(norm.vertices[:3]), "faces": [[0, 1, 2]], "skin_vertex": None, "skin_joint": None,
        "skin_weight": None, "center": [float(c) for c in asset.normalization.center],
        "scale": float(asset.normalization.scale), "points": xyz(points), "normals": xyz(normals),
        "n_trees": 1, "flags": [], "warnings": [], "split": split,
    }


def write_split_dataset(root: Path, n_train: int = 8, n_test: int = 2, *, seed: int = 0, n_points: int = 256,
                        shards: int = 2, categories: tuple[str, ...] = ("humanoid", "tetrapod")) -> Path:
    """``root`` as a complete curated + split dataset of small (band 0) synth skeletons."""
    (root / "splits").mkdir(parents=True, exist_ok=True)
    assets = [synthesize(i, seed, categories[i % len(categories)], band=0).asset for i in range(n_train + n_test)]
    for a in assets:  # asset ids must look like sha256 hex (predictions are named by them)
        object.__setattr__(a, "asset_id", f"{abs(hash((seed, a.source))):064x}"[-64:])
    split_of = ["train"] * n_train + ["test"] * n_test
    files = []
    for split in ("train", "test"):
        rows = [_row(a, s, n_points) for a, s in zip(assets, split_of) if s == split]
        for k in range(shards if split == "train" else 1):
            part = rows[k * len(rows) // shards : (k + 1) * len(rows) // shards] if split == "train" else rows
            path = root / "splits" / f"{split}-{k:05d}.parquet"
            pq.write_table(pa.Table.from_pylist(part, schema=SPLIT_SCHEMA), path, row_group_size=4)
            files.append({"path": path.name, "rows": len(part), "bytes": path.stat().st_size})
    index = {"schema_version": 1, "counts": {"accepted": len(assets)}, "files": []}
    (root / "index.json").write_text(json.dumps({**index, "kind": "curated"}))
    (root / "splits" / "index.json").write_text(json.dumps({**index, "kind": "split", "files": files}))
    return root
