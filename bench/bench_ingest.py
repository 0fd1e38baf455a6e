"""Ingest benchmark: files/s, MB/s and median per-file load time per format.

Usage: python bench/bench_ingest.py [CORPUS_DIR] [--repeat N] [--formats fbx,blend,mmd,collada] [--no-longtail]

Each file is loaded ``N`` times in this process (default 5) after one
warm-up load that also pays each format library's import; the median of
the repeats is that file's time. Files that fail to load are counted, not
timed. Every other format's per-MB speed is printed against the FBX
loader's (target for the long-tail readers: within 2x, i.e. a ratio <= 2).

Then, unless ``--no-longtail``: compressed glTF (the corpus's Draco samples,
plus Draco and meshopt versions of the corpus GLBs when ``gltf-transform`` is
on PATH) and archive members (the corpus GLB/FBX files zipped, and as a
tar.gz), each against the FBX loader's per-MB speed measured above.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import tarfile
import tempfile
import time
import zipfile
from collections import defaultdict
from pathlib import Path

import rigbench
from rigbench.formats.reading import loaders


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("corpus", nargs="?", default=str(Path(__file__).resolve().parents[2] / "shared" / "corpus"))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-longtail", action="store_true", help="skip the compressed-glTF and archive section")
    ap.add_argument("--formats", default="", help="comma-separated format names to time (default: all)")
    args = ap.parse_args()
    table = loaders()
    wanted = {f for f in args.formats.split(",") if f}
    files = sorted(p for p in Path(args.corpus).rglob("*") if p.is_file()
                   and any(p.name.lower().endswith(s) and (not wanted or table[s] in wanted) for s in table)
                   and not p.name.lower().endswith(".obj"))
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
    speed = {fmt: sum(b for _, b, _ in rows) / 1e6 / sum(t for t, _, _ in rows) for fmt, rows in per_fmt.items()}
    if "fbx" in speed:
        for fmt in sorted(set(speed) - {"fbx"}):
            print(f"{fmt:8} per-MB speed: {speed[fmt]:.2f} MB/s vs FBX {speed['fbx']:.2f} MB/s: "
                  f"FBX is {speed['fbx'] / speed[fmt]:.2f}x as fast per MB (target <= 2)")
    quat = [t for t, _, p in per_fmt.get("fbx", []) if "quaternius" in str(p)]
    if quat:
        print(f"median Quaternius FBX load: {1e3 * statistics.median(quat):.2f} ms over {len(quat)} files "
              "(target <= 14 ms: 1/10 of Blender 5.0's in-process import)")
    print("first load per format (includes library import):",
          ", ".join(f"{k} {1e3 * v:.0f} ms" for k, v in sorted(imports.items())))
    fbx = per_fmt.get("fbx", [])
    fbx_mb_s = sum(b for _, b, _ in fbx) / 1e6 / sum(t for t, _, _ in fbx) if fbx else float("nan")
    if not args.no_longtail:
        compressed_and_archives(Path(args.corpus), args.repeat, fbx_mb_s)


def load_times(path: str | Path, repeat: int) -> list[float]:
    """Seconds of ``repeat`` loads of ``path`` after one untimed warm-up load."""
    rigbench.load(path)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        rigbench.load(path)
        times.append(time.perf_counter() - t0)
    return times


def _median_load(path: str | Path, repeat: int) -> float:
    return statistics.median(load_times(path, repeat))


def _row(label: str, rows: list[tuple[float, int]], fbx_mb_s: float) -> None:
    if not rows:
        print(f"{label:22} no files")
        return
    total_s, total_mb = sum(t for t, _ in rows), sum(b for _, b in rows) / 1e6
    mb_s = total_mb / total_s
    print(f"{label:22} {len(rows):5d} {1e3 * statistics.median(t for t, _ in rows):9.2f} {mb_s:7.1f} "
          f"{mb_s / fbx_mb_s:8.2f}x")


def compressed_and_archives(corpus: Path, repeat: int, fbx_mb_s: float) -> None:
    """Issue 15 part A: Draco/meshopt glTF and archive members, per-MB speed relative to FBX."""
    print(f"\ncompressed glTF and archive members (FBX reference: {fbx_mb_s:.1f} MB/s)")
    print(f"{'input':22} {'files':>5} {'median ms':>9} {'MB/s':>7} {'vs FBX':>9}")
    glbs = sorted(p for p in (corpus / "khronos").glob("*.glb")) + sorted((corpus / "quaternius-glb").rglob("*.glb"))
    with tempfile.TemporaryDirectory(prefix="bench-ingest-") as tmp:
        tmp = Path(tmp)
        draco = [(_median_load(p, repeat), p.stat().st_size)
                 for p in sorted((corpus / "longtail" / "gltf-compressed").glob("*")) if p.is_file()]
        _row("draco (corpus)", draco, fbx_mb_s)
        tool = shutil.which("gltf-transform")
        for command in ("draco", "meshopt") if tool else ():
            rows = []
            for p in glbs:
                out = tmp / f"{command}_{p.name}"
                done = subprocess.run([tool, command, str(p), str(out)], capture_output=True, timeout=300)
                if done.returncode == 0:
                    try:
                        rows.append((_median_load(out, repeat), out.stat().st_size))
                    except rigbench.RigbenchError as err:
                        print(f"  {out.name}: {err}")
            _row(f"{command} (gltf-transform)", rows, fbx_mb_s)
        if not tool:
            print("  gltf-transform not on PATH: only the corpus Draco samples timed")
        members = [p for p in glbs + sorted((corpus / "quaternius-fbx").rglob("*.fbx"))]
        plain = [(_median_load(p, repeat), p.stat().st_size) for p in members]
        _row("plain files", plain, fbx_mb_s)
        with zipfile.ZipFile(tmp / "corpus.zip", "w", zipfile.ZIP_DEFLATED) as zf:
            for p in members:
                zf.write(p, p.relative_to(corpus).as_posix())
        with tarfile.open(tmp / "corpus.tar.gz", "w:gz") as tf:
            for p in members:
                tf.add(p, p.relative_to(corpus).as_posix())
        for name in ("corpus.zip", "corpus.tar.gz"):
            rows = [(_median_load(f"{tmp / name}!/{p.relative_to(corpus).as_posix()}", repeat), p.stat().st_size)
                    for p in members]
            _row(f"{name} members", rows, fbx_mb_s)


if __name__ == "__main__":
    main()
