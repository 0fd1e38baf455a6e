"""``export-inputs`` throughput: N synthetic test assets (default 1,491, the paper's test size) in every format.

    python bench/bench_export.py [--assets 1491] [--seed 0] [--formats glb,obj,ply,npz] [--frame normalized]

Builds N procedural assets (``rigbench.synth``), normalizes them and samples
8,192 surface points each, and writes them as the test split of a curated
dataset in a temporary folder (not timed). Then times ``export_inputs`` per
format: wall and CPU seconds of this process, assets/s and MB written.
CPU seconds are the figure to compare on a shared machine.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from rigbench.benchmark.hub.exporting import export_inputs
from rigbench.curation.sampling import sample_surface
from rigbench.schema import SPLIT_SCHEMA
from rigbench.synth.assets import generate


def _rows(n: int, seed: int) -> list[dict]:
    rows = []
    for k, s in enumerate(generate(n, seed)):
        a = s.asset.normalized()
        norm = s.asset.normalization
        pts, nrm = sample_surface(a.vertices, a.faces, 8192, seed=k)
        rows.append({
            "asset_id": f"{k:064x}", "source": f"synth/{s.name}.glb", "format": "gltf",
            "category": s.asset.category or "other", "group_id": f"{k:064x}", "n_joints": a.skeleton.n_joints,
            "joints": a.skeleton.joints.tolist(), "parents": a.skeleton.parents.tolist(),
            "names": list(a.skeleton.names), "vertices": a.vertices.tolist(), "faces": a.faces.tolist(),
            "center": list(norm.center), "scale": norm.scale, "points": pts.tolist(), "normals": nrm.tolist(),
            "n_trees": 1, "split": "test",
        })
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--assets", type=int, default=1491)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--formats", default="glb,obj,ply,npz")
    ap.add_argument("--frame", default="normalized")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "out"
        (root / "splits").mkdir(parents=True)
        t0 = time.perf_counter()
        rows = _rows(args.assets, args.seed)
        for i in range(0, len(rows), 256):  # several shards, as a real split has
            pq.write_table(pa.Table.from_pylist(rows[i : i + 256], schema=SPLIT_SCHEMA),
                           root / "splits" / f"test-{i // 256:05d}.parquet")
        verts = np.array([len(r["vertices"]) for r in rows])
        del rows
        index = {"schema_version": 1, "kind": "curated", "files": []}
        (root / "index.json").write_text(json.dumps(index))
        (root / "splits" / "index.json").write_text(json.dumps(index | {"kind": "split"}))
        print(f"{args.assets} synthetic assets, {verts.min()}-{verts.max()} vertices (mean {verts.mean():.0f}), "
              f"8192 points each; built in {time.perf_counter() - t0:.1f} s (not timed below)")
        for fmt in args.formats.split(","):
            out = Path(tmp) / f"inputs-{fmt}"
            w0, c0 = time.perf_counter(), time.process_time()
            s = export_inputs(root, out, fmt=fmt, frame=args.frame)
            wall, cpu = time.perf_counter() - w0, time.process_time() - c0
            mb = sum(f.stat().st_size for f in out.iterdir()) / 1e6
            print(f"{fmt:>4}: {s.count} assets in {wall:.2f} s ({cpu:.2f} s CPU): {s.count / wall:.0f} assets/s wall, "
                  f"{s.count / cpu:.0f} assets/s CPU, {mb:.0f} MB")


if __name__ == "__main__":
    main()
