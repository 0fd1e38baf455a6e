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
``--out`` saves the trained labeler (``rigbench label --model RUN/``);
``--load RUN/`` skips training and measures a saved one.

``--hand CORPUS`` also measures, on the hand-labelled real rigs of
``tests/semantics/real_labels.json`` (paths relative to CORPUS), the rule
labeler reading names and file maps, the rule labeler with names hidden and
the learned labeler (names always hidden): humanoid main-body and auxiliary
accuracy, animal accuracy, and the same on the rigs whose names say nothing
(``node_<i>``, ``Bone.001``), where the learned labeler could be the rules'
fallback. Train with synth only (no ``--real`` of the corpus) for a fair figure.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from pathlib import Path

import torch

from rigbench.models.labeler import LabelerConfig, load_labeler, save_labeler, train_labeler
from rigbench.models.labeler_data import dataset_samples, folder_samples, synth_samples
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


def _hand(corpus: Path, learned) -> None:
    """Accuracy on the hand-labelled real rigs: rules with names, rules and learned with names hidden."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "semantics"))
    from real_labels import hand_labels, score, truth

    from rigbench.formats.reading import load
    from rigbench.semantics.labels import label_asset, name_class
    from rigbench.semantics.names import normalize_name

    labelers = {"rule, names + file maps": None, "rule, names hidden": RuleLabeler(use_names=False),
                "learned, names hidden": learned}
    pairs: dict[tuple[str, str], list] = defaultdict(list)
    for path, rec in hand_labels().items():
        asset = load(corpus / path)[0]
        sk, cat = asset.skeleton, rec["category"]
        t = truth(rec, sk.names)
        kind = "humanoid" if cat == "humanoid" else "tetrapod"
        unnamed = all(name_class(normalize_name(n), kind)[0] is None for n in sk.names[1:])
        for name, lab in labelers.items():
            cls = label_asset(asset, cat, lab).classes
            for key in (("humanoid" if cat == "humanoid" else "animal"),) + (("unnamed",) if unnamed else ()):
                pairs[(name, key)] += [(cat, p, q) for p, q in zip(cls, t, strict=True)]
    print(f"hand-labelled real rigs ({len(hand_labels())} assets):")
    print(f"{'labeler':28s}{'humanoid main':>15s}{'humanoid aux':>14s}{'animals':>10s}{'unnamed rigs':>14s}")
    for name in labelers:
        h = score(pairs[(name, "humanoid")])
        a, u = score(pairs[(name, "animal")])["all"], score(pairs[(name, "unnamed")])["all"]
        cells = [h["main"], h["auxiliary"], a, u]
        print(f"{name:28s}" + "".join(f"{100 * ok / max(n, 1):{w}.1f}%" for (ok, n), w in zip(cells, (14, 13, 9, 13))))
    h = score(pairs[("rule, names hidden", "humanoid")])
    print(f"{'joints':28s}{h['main'][1]:15d}{h['auxiliary'][1]:14d}"
          f"{score(pairs[('rule, names hidden', 'animal')])['all'][1]:10d}"
          f"{score(pairs[('rule, names hidden', 'unnamed')])['all'][1]:14d}")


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
    ap.add_argument("--load", type=Path, default=None, help="a saved labeler run: measure it, no training")
    ap.add_argument("--hand", type=Path, default=None, help="corpus folder: measure on the hand-labelled rigs")
    args = ap.parse_args()
    torch.set_num_threads(1)
    if args.load:
        learned = load_labeler(args.load)
        print(f"loaded {args.load}")
        _hand(args.hand, learned) if args.hand else None
        return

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
    if args.hand:
        _hand(args.hand, learned)
    if held:
        for name, lab in (("learned (names hidden)", learned), ("rule (names hidden)", rule)):
            r = _accuracy(lab, held)["all"]
            print(f"held-out real skeletons, agreement with the rule labeler reading names: "
                  f"{name} {100 * r[0] / r[1]:.1f}% of {r[1]} joints")


if __name__ == "__main__":
    main()
