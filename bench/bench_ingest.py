"""Ingest benchmark: files/s, MB/s and median per-file load time per format.

Usage: python bench/bench_ingest.py [CORPUS_DIR] [--repeat N]

Each file is loaded ``N`` times in this process (default 5) after one
warm-up load that also pays each format library's import; the median of
the repeats is that file's time. Files that fail to load are counted, not
timed.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections import defaultdict
from pathlib import Path

import rigbench
from rigbench.formats.reading import loaders


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("corpus", nargs="?", default=str(Path(__file__).resolve().parents[2] / "shared" / "corpus"))
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    table = loaders()
    files = sorted(p for p in Path(args.corpus).rglob("*") if p.is_file()
                   and any(p.name.lower().endswith(s) for s in table) and not p.name.lower().endswith(".obj"))
    per_fmt: dict[str, list[tuple[float, int, Path]]] = defaultdict(list)
    failed: dict[str, int] = defaultdict(int)
    imports: dict[str, float] = {}
    for path in files:
        fmt = next(table[s] for s in sorted(table, key=len, reverse=True) if path.name.lower().endswith(s))
        t0 = time.perf_counter()
        try:
            rigbench.load(path)
        except rigbench.RigbenchError:
            failed[fmt] += 1
            continue
        imports.setdefault(fmt, time.perf_counter() - t0)
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            rigbench.load(path)
            times.append(time.perf_counter() - t0)
        per_fmt[fmt].append((statistics.median(times), path.stat().st_size, path))
    print(f"{'format':8} {'files':>5} {'failed':>6} {'files/s':>8} {'MB/s':>7} {'median ms':>9} {'max ms':>7}  slowest")
    for fmt, rows in sorted(per_fmt.items()):
        total_s = sum(t for t, _, _ in rows)
        total_mb = sum(b for _, b, _ in rows) / 1e6
        slowest = max(rows)
        print(f"{fmt:8} {len(rows):5d} {failed[fmt]:6d} {len(rows) / total_s:8.1f} {total_mb / total_s:7.1f} "
              f"{1e3 * statistics.median(t for t, _, _ in rows):9.2f} {1e3 * slowest[0]:7.1f}  {slowest[2].name}")
    quat = [t for t, _, p in per_fmt.get("fbx", []) if "quaternius" in str(p)]
    if quat:
        print(f"median Quaternius FBX load: {1e3 * statistics.median(quat):.2f} ms over {len(quat)} files "
              "(target <= 14 ms: 1/10 of Blender 5.0's in-process import)")
    print("first load per format (includes library import):",
          ", ".join(f"{k} {1e3 * v:.0f} ms" for k, v in sorted(imports.items())))


if __name__ == "__main__":
    main()
