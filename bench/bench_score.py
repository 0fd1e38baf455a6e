"""Scoring benchmark: the full metric suite on a test set of the paper's size.

Usage: python bench/bench_score.py [--assets 1491] [--protocol rignet|exact|unirig|magicarticulate|all] [--seed 0]
       [--end-to-end]

Builds ``--assets`` synthetic ground-truth skeletons (random trees of 50-150
joints, bones 0.01-0.12 long, inside the normalized box) and for each a
matching prediction (the ground truth with Gaussian noise of 0.01, about 10%
of its leaves dropped and a few extra joints added), then times
``score_pair`` over all pairs at taus 0.01 / 0.02 / 0.05 for each protocol
(``magicarticulate``: protocol rignet after ``--peer-preprocess
magicarticulate`` on both sides, the preprocessing timed). Generation is not
timed. BLAS is pinned to one thread, so the figure is for one core; the CPU
time printed beside the wall time shows how much a busy machine inflated it.

``--end-to-end`` also writes the pairs as a curated dataset (test split
shards) and a folder of rigbench JSON predictions in a temporary folder and
times what ``rigbench score`` does: read the predictions, read the ground
truth, score every asset, and summarise with 1,000 bootstrap resamples.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy is imported: one core

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from rigbench.benchmark import METRICS, score_pair  # noqa: E402
from rigbench.benchmark.metrics import score_bones  # noqa: E402
from rigbench.benchmark.peer_preprocess import preprocess  # noqa: E402

PROTOCOLS = ("rignet", "exact", "unirig", "magicarticulate")


def score_one(pair, taus, protocol: str) -> dict:
    """score_pair, or for ``magicarticulate`` the rignet protocol after their preprocessing of both sides."""
    if protocol != "magicarticulate":
        return score_pair(*pair, taus=taus, protocol=protocol)
    pj, pp, gj, gp = pair
    return score_bones(*preprocess(pj, pp), *preprocess(gj, gp), taus=taus)


def ground_truth(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(J, 3) joints and (J,) parents: a tree that grows mostly as chains, like limbs."""
    n = int(rng.integers(50, 151))
    parents = np.full(n, -1)
    joints = np.zeros((n, 3))
    joints[0] = rng.uniform(-0.1, 0.1, 3)
    for k in range(1, n):
        parents[k] = k - 1 if rng.random() < 0.7 else int(rng.integers(0, k))
        step = rng.normal(size=3)
        length = np.exp(rng.uniform(np.log(0.01), np.log(0.12)))
        joints[k] = np.clip(joints[parents[k]] + step / np.linalg.norm(step) * length, -0.5, 0.5)
    return joints, parents


def prediction(rng: np.random.Generator, joints: np.ndarray, parents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A plausible prediction of a ground truth: noisy, some leaves missing, some extras."""
    n = len(joints)
    is_leaf = np.ones(n, dtype=bool)
    is_leaf[parents[parents >= 0]] = False
    keep = ~(is_leaf & (rng.random(n) < 0.1))
    keep[0] = True
    index = np.cumsum(keep) - 1  # old -> new index for kept joints (parents of kept joints are kept)
    pj = joints[keep] + rng.normal(0, 0.01, (keep.sum(), 3))
    pp = np.where(parents[keep] >= 0, index[np.maximum(parents[keep], 0)], -1)
    extra = int(rng.integers(0, 6))
    anchor = rng.integers(0, len(pj), extra)
    pj = np.vstack([pj, pj[anchor] + rng.normal(0, 0.03, (extra, 3))])
    pp = np.concatenate([pp, anchor])
    return np.clip(pj, -0.5, 0.5), pp


def end_to_end(pairs, taus) -> None:
    """Time rigbench score's stages on ``pairs`` written to disk (rignet protocol)."""
    import json
    import tempfile
    from pathlib import Path

    import pyarrow as pa
    import pyarrow.parquet as pq

    from rigbench.benchmark.aggregate import summarize
    from rigbench.benchmark.hub.predictions import read_predictions
    from rigbench.benchmark.scoring import read_ground_truth, results_meta, score_predictions
    from rigbench.schema import SPLIT_SCHEMA

    box = [[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]
    with tempfile.TemporaryDirectory() as tmp:
        root, preds = Path(tmp) / "gt", Path(tmp) / "preds"
        (root / "splits").mkdir(parents=True)
        preds.mkdir()
        rows = []
        for i, (pj, pp, gj, gp) in enumerate(pairs):
            aid = f"{i:064x}"
            rows.append({"asset_id": aid, "source": aid, "format": "fbx", "category": "humanoid", "group_id": aid,
                         "n_joints": len(gj), "joints": gj.tolist(), "parents": gp.tolist(),
                         "names": [str(k) for k in range(len(gj))], "vertices": box, "faces": [[0, 1, 2]],
                         "center": [0.0, 0.0, 0.0], "scale": 1.0, "points": box, "normals": box, "n_trees": 1,
                         "split": "test"})
            (preds / f"{aid}.json").write_text(json.dumps({"joints": pj.tolist(), "parents": pp.tolist()}))
        pq.write_table(pa.Table.from_pylist(rows, schema=SPLIT_SCHEMA), root / "splits" / "test-00000.parquet")
        index = {"schema_version": 1, "kind": "curated", "files": []}
        (root / "index.json").write_text(json.dumps(index))
        (root / "splits" / "index.json").write_text(json.dumps(index | {"kind": "split"}))
        t, c = [], []

        def mark() -> None:
            t.append(time.perf_counter())
            c.append(time.process_time())

        mark()
        p = read_predictions(preds)
        mark()
        gt = read_ground_truth(root)
        mark()
        table = score_predictions(gt, p, taus=taus)
        mark()
        summarize(table, results_meta(table), n_boot=1000)
        mark()
    stages = ("read predictions", "read ground truth", "score", "summarize (1000 bootstraps)")
    shown = ", ".join(f"{name} {b - a:.2f} s ({d - e:.2f} s CPU)"
                      for name, a, b, e, d in zip(stages, t, t[1:], c, c[1:]))
    print(f"end-to-end: {t[-1] - t[0]:.2f} s, {c[-1] - c[0]:.2f} s CPU ({shown})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--assets", type=int, default=1491)
    ap.add_argument("--protocol", choices=[*PROTOCOLS, "all"], default="all")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--end-to-end", action="store_true", help="also time rigbench score's file-to-summary path")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    pairs = []
    for _ in range(args.assets):
        gj, gp = ground_truth(rng)
        pairs.append((*prediction(rng, gj, gp), gj, gp))
    n_joints = np.array([len(p[2]) for p in pairs])
    print(f"{len(pairs)} assets, GT joints {n_joints.min()}-{n_joints.max()} (mean {n_joints.mean():.0f})")
    taus = (0.01, 0.02, 0.05)
    score_pair(*pairs[0], taus=taus)  # warm-up: imports, first-call costs
    for protocol in PROTOCOLS if args.protocol == "all" else (args.protocol,):
        t0, c0 = time.perf_counter(), time.process_time()
        results = [score_one(p, taus, protocol) for p in pairs]
        dt, cpu = time.perf_counter() - t0, time.process_time() - c0
        means = {name: np.mean([r[name] for r in results], axis=0) for name in METRICS}
        shown = "  ".join(
            f"{k}={v[0]:.3f}" if np.ndim(v) else f"{k}={100 * v:.3f}e-2" for k, v in means.items()
        )
        print(f"{protocol:>15}: {dt:.2f} s total ({cpu:.2f} s CPU), {len(pairs) / dt:.0f} assets/s")
        print(f"                 means at tau 0.01: {shown}")
    if args.end_to_end:
        end_to_end(pairs, taus)


if __name__ == "__main__":
    main()
