"""Joint-count bins: the strata of the split and the breakdowns of the scores.

The default edges are the paper's density levels (docs/split.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise

import numpy as np

__all__ = ["bin_labels", "joint_bins"]


def bin_labels(edges: Sequence[int]) -> tuple[str, ...]:
    """Labels of the bins ``joint_bins`` returns, index 0 being the underflow ``<e0``."""
    inner = [f"{a}-{b - 1}" for a, b in pairwise(edges)]
    return (f"<{edges[0]}", *inner, f"{edges[-1]}+")


def joint_bins(n_joints: np.ndarray, edges: Sequence[int]) -> np.ndarray:
    """(N,) int joint counts -> (N,) bin index into ``bin_labels(edges)`` (0 = below e0)."""
    return np.searchsorted(np.asarray(edges), np.asarray(n_joints), side="right")
