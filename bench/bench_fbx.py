"""FBX load speed against a C reference: our median full load vs ufbx's on the same files.

Usage: python bench/bench_fbx.py [FILES_OR_DIRS ...] [--repeat N] [--ufbx PATH] [--parts]

Default files: the corpus Quaternius FBX. Each file is loaded ``N`` times
(default 3) with ``rigbench.formats.reading.load(path, asset_id=...)``, what a
curation worker does (the id given, so no hashing), after one untimed warm-up
load; a file's time is its best load, and the figure is the median over files.
``--ufbx PATH``: a ufbx-bench binary (built outside the repository from the public
ufbx single-file source; it prints ``path<TAB>best-of-3 seconds<TAB>bones`` per
file); its median on the same files is printed beside ours, with the ratio
(issue 16 target: ours within 2x). ``--parts``: also the median of the parse,
scene and rig stages alone.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import time
from pathlib import Path

from rigbench.formats.reading import load

_ID = "0" * 64


def _files(args: list[str]) -> list[Path]:
    if not args:
        args = [str(Path(__file__).resolve().parents[2] / "shared" / "corpus" / "quaternius-fbx")]
    out: list[Path] = []
    for a in args:
        p = Path(a)
        out.extend(sorted(p.rglob("*.fbx")) if p.is_dir() else [p])
    return out


def _best(fn, repeat: int) -> float:
    fn()
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _parts(path: Path, repeat: int) -> dict[str, float]:
    """Best seconds of the parse, parse+scene and parse+scene+rig stages of one file."""
    from rigbench.formats.fbx.read import parse_document
    from rigbench.formats.fbx.rig import build_rig
    from rigbench.formats.fbx.scene import build_scene

    data = path.read_bytes()
    parse = _best(lambda: parse_document(data), repeat)
    scene = _best(lambda: build_scene(parse_document(data)), repeat)
    rig = _best(lambda: build_rig(build_scene(parse_document(data))), repeat)
    return {"parse": parse, "scene": scene - parse, "rig": rig - scene}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="*")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--ufbx", help="path of a ufbx-bench binary to time the same files with")
    ap.add_argument("--parts", action="store_true", help="also time the parse / scene / rig stages")
    args = ap.parse_args()
    files = _files(args.files)
    ours = [_best(lambda p=p: load(p, asset_id=_ID), args.repeat) for p in files]
    med = statistics.median(ours)
    print(f"rigbench FBX full load: median {1e3 * med:.2f} ms over {len(files)} files "
          f"(best of {args.repeat} per file), max {1e3 * max(ours):.2f} ms")
    if args.parts:
        parts = [_parts(p, args.repeat) for p in files]
        print("  stages (median ms): " + ", ".join(
            f"{k} {1e3 * statistics.median(d[k] for d in parts):.2f}" for k in ("parse", "scene", "rig")))
    if args.ufbx:
        done = subprocess.run([args.ufbx, *map(str, files)], capture_output=True, text=True, check=True)
        c = [float(line.split("\t")[1]) for line in done.stdout.splitlines() if line.strip()]
        cmed = statistics.median(c)
        print(f"ufbx (C) load:          median {1e3 * cmed:.2f} ms over {len(c)} files (best of 3 per file)")
        print(f"ratio ours / ufbx: {med / cmed:.2f}x (target <= 2)")


if __name__ == "__main__":
    main()
