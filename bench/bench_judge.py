"""Per-input CPU of a curation worker's work after loading, and of the report thumbnails.

Usage: python bench/bench_judge.py [--corpus DIR] [--baseline DIR] [--rounds 2]

Over the corpus's Quaternius FBX and GLB files: ``judge`` is
``curation.work._judge`` (filters with control-bone pruning and terminal-joint
containment, category, triangle terms, the 8,192-point surface sample, the
fingerprint, the row), ``thumb`` the audit thumbnail of each rejected asset
(``curation.audit.thumbnail``, 0 for the others). Each input's best CPU time
of 3 runs; printed as the median over inputs and the sum divided by the
number of inputs. ``--baseline DIR``: an older checkout, run in a fresh
interpreter alternating with this tree (``--rounds`` times, best kept), so
both see the same machine load.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))


def measure(corpus: Path) -> dict[str, list[float]]:
    """{"judge": [...], "thumb": [...]}: best CPU seconds per input (rigbench from sys.path)."""
    from bench_curate import _fbx_glb_raw

    from rigbench.curation.audit import thumbnail
    from rigbench.curation.discover import discover
    from rigbench.curation.pipeline import _hash_input
    from rigbench.curation.work import FileTask, WorkConfig, _judge, _load, warm_up

    def best(fn, k: int = 3):
        low, out = 1e9, None
        for _ in range(k):
            c = time.process_time()
            out = fn()
            low = min(low, time.process_time() - c)
        return low, out

    cfg = WorkConfig()
    warm_up(cfg)
    out: dict[str, list[float]] = {"judge": [], "thumb": []}
    with tempfile.TemporaryDirectory(prefix="bench_judge_") as tmp:
        raw = _fbx_glb_raw(corpus, Path(tmp))
        for item in discover(raw).inputs:
            task = FileTask(item.path, item.abspath, item.format, _hash_input(item), item.by_content, item.note)
            asset = _load(task, cfg)[0]
            t_judge, (result, clean) = best(lambda task=task, asset=asset: _judge(task, cfg, asset, 0.0))
            t_thumb = 0.0
            if result.status == "rejected":
                t_thumb, _ = best(lambda clean=clean, r=result.reason: thumbnail(clean, r or "", cfg.filter_config()))
            out["judge"].append(t_judge)
            out["thumb"].append(t_thumb)
    return out


def _run(tree: Path, corpus: Path) -> dict[str, list[float]]:
    code = (f"import sys, json; sys.path[:0] = [{str(tree)!r}, {str(ROOT / 'bench')!r}]; "
            f"from bench_judge import measure; print(json.dumps(measure(__import__('pathlib').Path({str(corpus)!r}))))")
    env = {**os.environ, "PYTHONPATH": str(tree)}
    done = subprocess.run([sys.executable, "-c", code], cwd=tree, env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--corpus", default=str(ROOT.parent / "shared" / "corpus"))
    ap.add_argument("--baseline", help="an older rigbench checkout to compare against (before / after)")
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    corpus = Path(args.corpus)
    trees = ([("before", Path(args.baseline).resolve())] if args.baseline else []) + [("after", ROOT)]
    best: dict[str, dict[str, list[float]]] = {}
    for _ in range(args.rounds):
        for name, tree in trees:
            got = _run(tree, corpus)
            if name in best:
                got = {k: [min(a, b) for a, b in zip(best[name][k], v)] for k, v in got.items()}
            best[name] = got
    n = len(best["after"]["judge"])
    print(f"== per-input CPU ms after loading, {n} corpus FBX/GLB inputs (best of 3 per input, {args.rounds} rounds)")
    for name in best:
        for k, v in best[name].items():
            print(f"{name:7s} {k:6s} median {1e3 * statistics.median(v):6.2f} ms  "
                  f"sum/n_inputs {1e3 * sum(v) / n:6.2f} ms")


if __name__ == "__main__":
    main()
