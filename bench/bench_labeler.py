"""Learned vs rule-based semantic labeler, joint names hidden, on held-out synth skeletons.

    OMP_NUM_THREADS=1 python bench/bench_labeler.py [--n-train 1000] [--steps 1500] [--n-test 200]
        [--real ../shared/corpus/quaternius-glb] [--data OUT ...] [--out RUN/]

Trains ``rigbench.models.labeler`` on ``--n-train`` procedural skeletons
(seed 0) plus the rule-labelled real skeletons of ``--real`` (rigged files)
and ``--data`` (curated datasets, each row's category) when given: the
training set of ``rigbench train-labeler``, built by the same functions.
Then labels ``--n-test`` skeletons of another seed with it and with
``RuleLabeler(use_names=False)`` (topology and geometry only; the learned
labeler never reads names). Prints per-joint accuracy overall, without the
braid class (the generator names braids "Hair": names-hidden rules cannot
tell braid from hair strands either), and per category. With real
skeletons, every other one (sorted by path) joins the training set and the
rest are held out: printed is the agreement of both names-hidden labelers
with the names-reading rule labeler on the held-out real skeletons.
``--out`` saves the trained labeler (``rigbench label --model RUN/``).
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from pathlib import Path

import torch

from rigbench.models.labeler import (
    LabelerConfig,
    dataset_samples,
    folder_samples,
    load_labeler,
    save_labeler,
    synth_samples,
    train_labeler,
)
from rigbench.semantics.labels import RuleLabeler


def _accuracy(labeler, samples) -> dict[str, tuple[int, int]]:
    out: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for s in samples:
        pred, _ = labeler.label(s.skeleton, s.category)
        for p, t in zip(pred, s.classes, strict=True):
            for key in ("all", s.category) + (() if t == "braid" else ("no-braid",)):
                out[key][0] += p == t
                out[key][1] += 1
    return {k: (v[0], v[1]) for k, v in out.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-train", type=int, default=1000)
    ap.add_argument("--n-test", type=int, default=200)
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--batch-size", type=int, default=16)
    ap.add_argument("--real", type=Path, default=None, help="folder of real rigged files, rule-labelled")
    ap.add_argument("--data", type=Path, nargs="*", default=[],
                    help="curated datasets whose rows join --real (rule-labelled, each row's category)")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)

    train = synth_samples(args.n_train, seed=0)
    test = synth_samples(args.n_test, seed=12345)
    real = (folder_samples(args.real) if args.real else []) + dataset_samples(args.data)[0]
    real, held = real[0::2], real[1::2]
    n_test = sum(s.skeleton.n_joints for s in test)
    print(f"train: {len(train)} synth skeletons ({sum(s.skeleton.n_joints for s in train)} joints)"
          f" + {len(real)} rule-labelled real ({len(held)} held out); test: {len(test)} synth ({n_test}"
          " joints, seed 12345)")
    t0 = time.perf_counter()
    cfg = LabelerConfig(steps=args.steps, batch_size=args.batch_size)
    learned = train_labeler(train + real, cfg,
                            progress=lambda s, v: print(f"  step {s} loss {v:.3f}", flush=True) if s % 250 == 0
                            else None)
    print(f"trained {cfg.steps} steps in {time.perf_counter() - t0:.0f} s")
    if args.out:
        learned = load_labeler(save_labeler(learned, args.out))  # report the saved checkpoint's figures
        print(f"saved to {args.out}")
    rule = RuleLabeler(use_names=False)
    res = {"learned (names hidden)": _accuracy(learned, test), "rule (names hidden)": _accuracy(rule, test)}
    keys = ["all", "no-braid", *sorted(k for k in res["rule (names hidden)"] if k not in ("all", "no-braid"))]
    print(f"{'labeler':24s}" + "".join(f"{k:>11s}" for k in keys))
    for name, r in res.items():
        print(f"{name:24s}" + "".join(f"{100 * r[k][0] / max(r[k][1], 1):10.1f}%" for k in keys))
    print(f"{'joints':24s}" + "".join(f"{res['rule (names hidden)'][k][1]:11d}" for k in keys))
    if held:
        for name, lab in (("learned (names hidden)", learned), ("rule (names hidden)", rule)):
            r = _accuracy(lab, held)["all"]
            print(f"held-out real skeletons, agreement with the rule labeler reading names: "
                  f"{name} {100 * r[0] / r[1]:.1f}% of {r[1]} joints")


if __name__ == "__main__":
    main()
