"""The stratified train/val/test split (docs/split.md).

``assign`` is the pure algorithm (strata, quotas, seeded group hashing),
``run`` reads a curated dataset, assigns and writes the split files,
``report`` draws the side-by-side distributions.
"""

from .assign import SplitConfig, SplitResult, assign_splits
from .run import run_split

__all__ = ["SplitConfig", "SplitResult", "assign_splits", "run_split"]
