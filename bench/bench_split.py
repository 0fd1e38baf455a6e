"""Speed and quota accuracy of the stratified split on synthetic metadata.

Usage: PYTHONPATH=. python bench/bench_split.py [--n 82633] [--test 1491] [--seed 0] [--repeat 3]

Builds --n assets of metadata only (7 categories x 3 joint bins, a quarter of
them in near-duplicate groups of 2-5: tests/split/split_synth.py), splits them
with ``--stratify`` and prints the median assignment time, the global test
count, the worst |test - proportional share| per category and per stratum,
and the KS statistic of joint counts between train and test.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from scipy.stats import ks_2samp

from rigbench.split.assign import SplitConfig, assign_splits, parse_amount
from tests.split.split_synth import synth_assets


def _worst(labels: np.ndarray, split: np.ndarray, n_test: int) -> float:
    n = len(split)
    return max(abs(np.count_nonzero((labels == v) & (split == "test")) - n_test * np.count_nonzero(labels == v) / n)
               for v in set(labels.tolist()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=82_633)
    ap.add_argument("--test", default="1491")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    cols = synth_assets(args.n, seed=args.seed)
    config = SplitConfig(test=parse_amount(args.test, "--test"), stratify=True)
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        r = assign_splits(cols["asset_id"], cols["category"], cols["n_joints"], cols["group_id"], config,
                          fmt=cols["format"])
        times.append(time.perf_counter() - t0)
    n_test = r.targets["test"]
    nj = cols["n_joints"]
    print(f"assets {args.n}  test {int(np.count_nonzero(r.split == 'test'))} (quota {n_test})  "
          f"split median {statistics.median(times):.2f} s over {args.repeat}")
    print(f"worst category |test - share| {_worst(cols['category'], r.split, n_test):.3f}  "
          f"worst stratum {_worst(r.stratum, r.split, n_test):.3f}  "
          f"KS joints {ks_2samp(nj[r.split == 'train'], nj[r.split == 'test']).statistic:.4f}")


if __name__ == "__main__":
    main()
