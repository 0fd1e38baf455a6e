"""Round-trip error of joint quantization with and without the margin around the mesh box.

Usage: PYTHONPATH=. python bench/bench_tokenize_range.py DATASET [--bins 128,256]

DATASET is a curated folder (``rigbench curate RAW DATASET``). For every
accepted asset, quantizes its normalized joints and decodes them back, once
with the old range (the mesh box, [-0.5, 0.5]: joints outside are clipped)
and once with the current one (``quantize.HALF``: the box plus ``MARGIN``).
Prints the assets with a joint outside the box, the joints clipped, and the
mean / max per-joint error as a fraction of the asset size (the longest side
of its mesh box) and in metres.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from rigbench.tokenization.quantize import HALF, MARGIN, dequantize, quantize


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--bins", default="128,256")
    args = ap.parse_args()
    rows = []
    for f in sorted((args.dataset / "shards").glob("*.parquet")):
        rows += pq.read_table(f, columns=["joints", "scale"]).to_pylist()
    joints = [np.asarray(r["joints"], np.float64) for r in rows]
    scale = np.array([r["scale"] for r in rows])  # metres -> normalized: size in metres = 1 / scale
    outside = [np.abs(j).max() > 0.5 for j in joints]
    print(f"{len(rows)} assets, {sum(outside)} with a joint outside the mesh box; "
          f"farthest {max(np.abs(j).max() for j in joints) - 0.5:.4f} of the size beyond it")
    for bins in (int(b) for b in args.bins.split(",")):
        for label, half in (("mesh box [-0.5, 0.5]", 0.5), (f"box + {MARGIN:g} margin", HALF)):
            err, err_m, clipped = [], [], 0
            for j, s in zip(joints, scale):
                back = dequantize(quantize(j, bins, half=half), bins, half=half)
                e = np.linalg.norm(back - j, axis=1)
                err.append(e)
                err_m.append(e / s)
                clipped += int((np.abs(j) > half).any(axis=1).sum())
            e, em = np.concatenate(err), np.concatenate(err_m)
            worst_out = max((x.max() for x, o in zip(err, outside) if o), default=0.0)
            print(f"bins {bins:4d} {label:22s} clipped joints {clipped:3d}  mean {e.mean():.5f}  max {e.max():.5f}  "
                  f"(max on assets sticking out {worst_out:.5f}; metres: mean {em.mean() * 1000:.2f} mm, "
                  f"max {em.max() * 1000:.2f} mm)")


if __name__ == "__main__":
    main()
