"""Speed of the curation core: run_filters + sample_surface + fingerprint per asset.

Usage: python bench/bench_filters.py [--vertices 50000] [--repeat 5] [--corpus DIR]

Builds a synthetic rigged asset of about --vertices vertices (a body and
four limbs as capsule-like grids, 4 joints per limb plus a spine chain,
skin weights by nearest joint) and prints the median time of each step;
with --corpus, also the per-file times over the corpus files that load.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from rigbench.curation.dedup import fingerprint
from rigbench.curation.filters import filter_asset
from rigbench.curation.sampling import sample_surface
from rigbench.skeleton import RiggedAsset, Skeleton, SkinWeights


def tube(a: np.ndarray, b: np.ndarray, radius: float, rings: int, seg: int) -> tuple[np.ndarray, np.ndarray]:
    """A closed-ish grid tube from a to b: (rings*seg, 3) vertices, quads split into triangles."""
    axis = b - a
    t = np.linspace(0, 1, rings)
    ang = np.linspace(0, 2 * np.pi, seg, endpoint=False)
    u = np.cross(axis, [0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 * np.linalg.norm(axis) else [1.0, 0, 0])
    u /= np.linalg.norm(u)
    w = np.cross(axis / np.linalg.norm(axis), u)
    circle = radius * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * w)
    v = (a + t[:, None, None] * axis + circle[None]).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(rings - 1), np.arange(seg), indexing="ij")
    p0 = i * seg + j
    p1 = i * seg + (j + 1) % seg
    f = np.concatenate([np.stack([p0, p1, p0 + seg], -1), np.stack([p1, p1 + seg, p0 + seg], -1)]).reshape(-1, 3)
    return v, f


def synthetic(n_vertices: int) -> RiggedAsset:
    parts = [((0, 0.9, 0), (0, 1.7, 0), 0.18), ((0.2, 1.5, 0), (0.8, 1.5, 0), 0.05),
             ((-0.2, 1.5, 0), (-0.8, 1.5, 0), 0.05), ((0.1, 0.9, 0), (0.1, 0.05, 0), 0.07),
             ((-0.1, 0.9, 0), (-0.1, 0.05, 0), 0.07)]
    per = n_vertices // len(parts)
    seg = 64
    vs, fs, joints, parents = [], [], [[0, 0.9, 0]], [-1]
    off = 0
    for a, b, r in parts:
        v, f = tube(np.array(a, float), np.array(b, float), r, per // seg, seg)
        vs.append(v)
        fs.append(f + off)
        off += len(v)
        prev = 0
        for t in np.linspace(0.0, 0.95, 4):
            joints.append(list(np.array(a) + t * (np.array(b) - np.array(a))))
            parents.append(prev)
            prev = len(joints) - 1
    vertices, faces = np.concatenate(vs), np.concatenate(fs)
    joints = np.array(joints)
    # Two nearest joints per vertex, inverse-distance weights.
    d = np.linalg.norm(vertices[:, None] - joints[None], axis=2)
    near = np.argsort(d, axis=1)[:, :2]
    w = 1 / (np.take_along_axis(d, near, 1) + 1e-3)
    w /= w.sum(1, keepdims=True)
    skin = SkinWeights(np.repeat(np.arange(len(vertices)), 2), near.reshape(-1), w.reshape(-1))
    names = [f"j{k}" for k in range(len(joints))]
    return RiggedAsset("ab" * 32, "synthetic", "gltf", vertices, faces, Skeleton(joints, np.array(parents), names),
                       skin)


def timed(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vertices", type=int, default=50_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--corpus", type=Path, default=None)
    args = ap.parse_args()
    asset = synthetic(args.vertices)
    res = filter_asset(asset)
    print(f"synthetic asset: {len(asset.vertices)} vertices, {len(asset.faces)} faces, "
          f"{asset.skeleton.n_joints} joints, verdict {res.reason or 'accepted'}")
    norm = asset.normalized()
    t_f = timed(lambda: filter_asset(asset), args.repeat)
    t_s = timed(lambda: sample_surface(norm.vertices, norm.faces, 8192, seed=1), args.repeat)
    t_p = timed(lambda: fingerprint(asset), args.repeat)
    print(f"run_filters     {t_f * 1e3:8.1f} ms")
    print(f"sample_surface  {t_s * 1e3:8.1f} ms  (8192 points)")
    print(f"fingerprint     {t_p * 1e3:8.1f} ms")
    print(f"total           {(t_f + t_s + t_p) * 1e3:8.1f} ms per asset")
    if args.corpus:
        import rigbench
        from rigbench.errors import RigbenchError

        rows = []
        for path in sorted(args.corpus.rglob("*")):
            if not path.is_file() or path.suffix.lower() not in rigbench.loaders():
                continue
            t = time.perf_counter()
            try:
                (a,) = rigbench.load(path)
            except (RigbenchError, ValueError):
                continue
            t_load = time.perf_counter() - t
            t = time.perf_counter()
            filter_asset(a)
            rows.append((t_load, time.perf_counter() - t, len(a.vertices)))
        load, filt, _ = (np.array(c) for c in zip(*rows))
        print(f"corpus: {len(rows)} files, load {load.sum():.2f} s, run_filters {filt.sum():.2f} s "
              f"({filt.sum() / load.sum():.0%} of load), max {filt.max() * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
