"""Category inference accuracy on hand-labelled real assets.

Usage: PYTHONPATH=. python bench/bench_categories.py [--corpus DIR] [--labels FILE] [--names-off] [--show-wrong]

Reads the hand labels (``path,category,reason``; default
tests/semantics/corpus_categories.csv), runs each file through curation's
per-file step (``rigbench.curation.work.process_file``: load, filter, infer)
and prints the accuracy overall and per category (true category: right /
assets). ``--names-off`` measures without the asset's own names (joint
names and skeleton shape only).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from tests.semantics.corpus_eval import infer_all, per_category


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    here = Path(__file__).resolve().parents[1]
    ap.add_argument("--corpus", type=Path, default=here.parent / "shared" / "corpus")
    ap.add_argument("--labels", type=Path, default=here / "tests" / "semantics" / "corpus_categories.csv")
    ap.add_argument("--names-off", action="store_true")
    ap.add_argument("--show-wrong", action="store_true")
    args = ap.parse_args()
    results = infer_all(args.corpus, args.labels, names=not args.names_off)
    n_right = sum(t == g for _, t, g, _, _ in results)
    print(f"overall {n_right}/{len(results)} = {n_right / len(results):.1%}")
    for c, (r, n) in per_category(results).items():
        print(f"  {c:9s} {r}/{n} = {r / n:.0%}")
    if args.show_wrong:
        for p, t, g, conf, sig in results:
            if t != g:
                print(f"  WRONG {p}: {t} -> {g} ({conf}) {'; '.join(sig)}")


if __name__ == "__main__":
    main()
