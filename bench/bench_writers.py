"""Writer benchmark: median milliseconds to write one asset, per format and encoding.

Usage: python bench/bench_writers.py [--assets N] [--joints J] [--vertices V] [--posed]

Builds N random assets (a random joint tree of J joints, V vertices in
small triangles around the joints, 4 influences per vertex), writes each
with ``rigbench.save`` to a temporary folder (after one warm-up write per
format that pays the format library's import) and prints, per format, the
median write time (wall clock, and CPU time of this process, which a busy
machine inflates less), the median load-back time and the file size.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

import rigbench
from rigbench import RiggedAsset, Skeleton, SkinWeights

TARGETS = [("glb", ".glb", None), ("gltf", ".gltf", None), ("fbx binary", ".fbx", "binary"),
           ("fbx ascii", ".fbx", "ascii"), ("usdc", ".usdc", None), ("usda", ".usda", None),
           ("rignet", ".obj", None)]


def make_asset(seed: int, n_joints: int, n_vertices: int) -> RiggedAsset:
    rng = np.random.default_rng(seed)
    parents = np.array([-1] + [int(rng.integers(max(0, k - 8), k)) for k in range(1, n_joints)], np.int32)
    joints = np.zeros((n_joints, 3))
    for k in range(1, n_joints):
        joints[k] = joints[parents[k]] + rng.normal(size=3) * 0.1
    around = rng.integers(0, n_joints, n_vertices)
    vertices = joints[around] + rng.normal(size=(n_vertices, 3)) * 0.02
    faces = np.stack([np.arange(n_vertices), np.roll(np.arange(n_vertices), 1), np.roll(np.arange(n_vertices), 2)], 1)
    influence = np.stack([around, *(rng.integers(0, n_joints, (3, n_vertices)))], 1)
    weights = rng.dirichlet(np.ones(4), n_vertices)
    v = np.repeat(np.arange(n_vertices), 4)
    j, w = influence.reshape(-1), weights.reshape(-1)
    keep = np.r_[True, (v[1:] != v[:-1]) | (j[1:] != j[:-1])]  # (repeats are summed by loaders; keep the first)
    skeleton = Skeleton(joints, parents, tuple(f"bone_{k:03d}" for k in range(n_joints)))
    return RiggedAsset(f"bench-{seed}", "bench", "synthetic", vertices, faces.astype(np.int32), skeleton,
                       SkinWeights(v[keep], j[keep], w[keep]))


def random_pose(rng: np.random.Generator, n: int) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(n, 3, 3)))
    return q * np.sign(np.linalg.det(q))[:, None, None]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--assets", type=int, default=20)
    ap.add_argument("--joints", type=int, default=100)
    ap.add_argument("--vertices", type=int, default=5000)
    ap.add_argument("--posed", action="store_true", help="save with random local rotations")
    args = ap.parse_args()
    assets = [make_asset(s, args.joints, args.vertices) for s in range(args.assets)]
    rng = np.random.default_rng(0)
    poses = [random_pose(rng, args.joints) if args.posed else None for _ in assets]
    print(f"{args.assets} assets, {args.joints} joints, {args.vertices} vertices, "
          f"{len(assets[0].skin)} influences each{', posed' if args.posed else ''}")
    print(f"{'format':<12} {'write ms':>9} {'cpu ms':>7} {'load ms':>8} {'size KB':>8}")
    with tempfile.TemporaryDirectory() as tmp:
        for label, suffix, encoding in TARGETS:
            warm = Path(tmp) / f"warm{suffix}"
            rigbench.save(assets[0], warm, encoding=encoding)
            rigbench.load(warm)
            writes, cpu, reads, sizes = [], [], [], []
            for k, (asset, pose) in enumerate(zip(assets, poses)):
                path = Path(tmp) / f"{label.replace(' ', '_')}_{k}{suffix}"
                t0, c0 = time.perf_counter(), time.process_time()
                written = rigbench.save(asset, path, pose=pose, encoding=encoding)
                t1, c1 = time.perf_counter(), time.process_time()
                rigbench.load(path)
                t2 = time.perf_counter()
                writes.append(t1 - t0)
                cpu.append(c1 - c0)
                reads.append(t2 - t1)
                sizes.append(sum(p.stat().st_size for p in written))
            print(f"{label:<12} {1e3 * statistics.median(writes):9.1f} {1e3 * statistics.median(cpu):7.1f} "
                  f"{1e3 * statistics.median(reads):8.1f} "
                  f"{statistics.median(sizes) / 1024:8.0f}")


if __name__ == "__main__":
    main()
