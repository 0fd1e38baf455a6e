"""Time to synthesise and write N procedural assets per format (default 1,000).

    python bench/bench_synth.py [--n 1000] [--seed 0] [--formats glb,fbx,fbx-ascii,usd,usda,rignet]

Prints, per format: write time (wall and CPU of this process), assets/s, MB written.
Generation is timed once (the same assets are written in every format). CPU
seconds are the figure to compare on a shared machine, where wall time
includes waiting for other processes.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from collections import Counter
from pathlib import Path

from rigbench.synth.assets import band_of, generate
from rigbench.synth.write import FORMATS, write_asset


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--formats", default="glb,fbx,fbx-ascii,usd,usda,rignet")
    ap.add_argument("--posed", type=float, default=0.5)
    args = ap.parse_args()
    t0, c0 = time.perf_counter(), time.process_time()
    assets = list(generate(args.n, args.seed, posed=args.posed))
    gen_s, gen_cpu = time.perf_counter() - t0, time.process_time() - c0
    joints = sum(s.asset.skeleton.n_joints for s in assets)
    verts = sum(len(s.asset.vertices) for s in assets)
    bands = Counter(band_of(s.asset.skeleton.n_joints) for s in assets)
    print(f"generate: {args.n} assets in {gen_s:.2f} s wall, {gen_cpu:.2f} s CPU "
          f"({args.n / gen_cpu:.0f} assets/s CPU); "
          f"{joints / args.n:.0f} joints and {verts / args.n:.0f} vertices per asset; bands {dict(bands)}")
    print(f"{'format':<10} {'write s':>8} {'CPU s':>7} {'assets/s CPU':>13} {'gen+write CPU s':>16} {'MB':>8}")
    for key in args.formats.split(","):
        if key not in FORMATS:
            raise SystemExit(f"unknown format {key!r} (choose from {', '.join(FORMATS)})")
        out = Path(tempfile.mkdtemp(prefix=f"bench_synth_{key}_"))
        try:
            t0, c0 = time.perf_counter(), time.process_time()
            for s in assets:
                write_asset(s, out, key)
            write_s, write_cpu = time.perf_counter() - t0, time.process_time() - c0
            mb = sum(p.stat().st_size for p in out.iterdir()) / 1e6
        finally:
            shutil.rmtree(out, ignore_errors=True)
        print(f"{key:<10} {write_s:>8.2f} {write_cpu:>7.2f} {args.n / write_cpu:>13.0f} "
              f"{gen_cpu + write_cpu:>16.2f} {mb:>8.1f}")


if __name__ == "__main__":
    main()
