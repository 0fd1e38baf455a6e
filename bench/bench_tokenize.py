"""Tokenizer bench: encode speed per core, and sequence lengths of every scheme.

Run: ``python bench/bench_tokenize.py [--corpus ../shared/corpus] [--synth 1000]``

Prints
1. encode throughput (skeletons/s, one process, one thread of Python) of
   every scheme on random 50-joint labelled skeletons; the target is the
   semantic scheme >= 10,000/s;
2. per source (the corpus files loaded with ``rigbench.load`` and
   normalized; ``rigbench.synth.assets.generate``), a table of sequence
   length (mean, p50, p95, max; BOS/EOS included) per scheme, the share of
   skeletons with a quantization collision, and the skeletons too long for
   ``parent-index``.

Labels: synth skeletons carry their own; corpus skeletons are labelled with
the rule-based labeler (``rigbench.semantics.labels``) when it imports,
else tokenized without labels (everything in main).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from rigbench.errors import RigbenchError, SequenceTooLongError
from rigbench.resources import taxonomy
from rigbench.skeleton import Skeleton
from rigbench.tokenization import get_tokenizer
from rigbench.tokenization.tokenizers import SCHEMES

ROOT = Path(__file__).resolve().parents[1]


def random_skeletons(n: int, joints: int, seed: int = 0) -> list[tuple[Skeleton, list[str]]]:
    """Labelled random trees: parents among the few previous joints (chains, like real rigs)."""
    rng = np.random.default_rng(seed)
    classes = sorted(taxonomy()["humanoid"]["classes"])
    out = []
    for _ in range(n):
        parents = [-1] + [int(rng.integers(max(0, k - 4), k)) for k in range(1, joints)]
        labels = [classes[k] for k in rng.integers(0, len(classes), joints)]
        out.append((Skeleton(rng.uniform(-0.5, 0.5, (joints, 3)), parents, [""] * joints), labels))
    return out


def bench_speed(n: int, joints: int) -> None:
    data = random_skeletons(n, joints)
    print(f"encode throughput, {n} random {joints}-joint labelled skeletons, one core:")
    for name in sorted(SCHEMES):
        tok = get_tokenizer(name)
        tok.encode(*data[0])  # warm caches (taxonomy tables)
        best = 0.0
        for _ in range(3):
            t0 = time.perf_counter()
            for skeleton, labels in data:
                tok.encode(skeleton, labels)
            best = max(best, n / (time.perf_counter() - t0))
        print(f"  {name:15s} {best:10,.0f} skeletons/s")


def corpus_skeletons(corpus: Path) -> list[tuple[Skeleton, list[str] | None, str | None]]:
    import rigbench

    try:
        from rigbench.semantics.labels import label_skeleton
    except ImportError:
        label_skeleton = None
    out, failed = [], 0
    files = sorted(p for p in corpus.rglob("*") if p.suffix.lower() in rigbench.loaders())
    for path in files:
        try:
            assets = rigbench.load(path)
        except RigbenchError:
            failed += 1
            continue
        for asset in assets:
            sk = asset.normalized().skeleton
            labels = None
            if label_skeleton is not None:
                try:
                    labels = list(label_skeleton(sk, asset.category)[0])
                except Exception as err:  # the labeler is young; a bench must not die of it
                    print(f"  labeler failed on {path.name}: {err}")
            out.append((sk, labels, asset.category))
    print(f"corpus: {len(files)} files, {failed} unreadable, {len(out)} skeletons"
          f" ({'rule-labelled' if label_skeleton else 'unlabelled'})")
    return out


def synth_skeletons(n: int) -> list[tuple[Skeleton, list[str] | None, str | None]]:
    from rigbench.synth.assets import generate

    out = []
    for s in generate(n, seed=0):
        asset = s.asset.normalized()
        out.append((asset.skeleton, list(asset.skeleton.labels), asset.category))
    return out


def length_table(title: str, data: list[tuple[Skeleton, list[str] | None, str | None]]) -> None:
    joints = np.array([sk.n_joints for sk, _, _ in data])
    print(f"\n{title}: {len(data)} skeletons, joints mean {joints.mean():.1f}, p50 {np.median(joints):.0f},"
          f" max {joints.max()}")
    print(f"  {'scheme':15s} {'mean':>8s} {'p50':>7s} {'p95':>7s} {'max':>7s} {'collide':>8s} {'too long':>9s}"
          "   (collide: skeletons with two joints in one voxel, among those encoded)")
    for name in sorted(SCHEMES):
        tok = get_tokenizer(name)
        lengths: list[int] = []
        too_long, collide = 0, 0
        for sk, labels, category in data:
            try:
                lengths.append(len(tok.encode(sk, labels, category=category)))
            except SequenceTooLongError:
                too_long += 1
                continue
            collide += bool(tok.collisions(sk))
        arr = np.array(lengths) if lengths else np.zeros(1)
        print(f"  {name:15s} {arr.mean():8.1f} {np.percentile(arr, 50):7.0f} {np.percentile(arr, 95):7.0f}"
              f" {arr.max():7.0f} {collide / max(len(lengths), 1):8.1%} {too_long:9d}")
    shared = sum(sum(len(c) for c in get_tokenizer("dfs").collisions(sk)) for sk, _, _ in data)
    print(f"  joints sharing a voxel with another joint at 128 bins: {shared / joints.sum():.1%}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", type=Path, default=ROOT.parent / "shared" / "corpus")
    ap.add_argument("--synth", type=int, default=1000, help="synth assets for the length table (0: skip)")
    ap.add_argument("--speed", type=int, default=5000, help="skeletons for the throughput run")
    ap.add_argument("--joints", type=int, default=50)
    args = ap.parse_args()
    bench_speed(args.speed, args.joints)
    if args.corpus.is_dir():
        length_table("corpus (normalized)", corpus_skeletons(args.corpus))
    else:
        print(f"\ncorpus not found at {args.corpus}; skipped")
    if args.synth:
        try:
            data = synth_skeletons(args.synth)
        except ImportError as err:
            print(f"\nsynth unavailable ({err}); skipped")
        else:
            length_table(f"synth (generate({args.synth}, seed=0), normalized)", data)


if __name__ == "__main__":
    main()
