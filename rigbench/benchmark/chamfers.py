"""The bone-based chamfers of each protocol: (CD-J2B, CD-B2B) of one pair of skeletons.

Each function takes validated arrays: ``pj (P, 3)``, ``pb (Bp, 2)`` the
prediction's (parent, child) bone index pairs, ``gj (G, 3)``, ``gb (Bg, 2)``
the ground truth's, all in the ground truth's normalized frame; the formulas
are in ``metrics.cd_j2b`` and ``metrics.cd_b2b``. ``CHAMFERS`` maps each
protocol name to its function.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .bones import (
    min_dist_points_to_segments,
    sample_segments_midpoint,
    sample_segments_rignet,
    sample_segments_unirig,
    segments_of_pairs,
)

__all__ = ["CHAMFERS"]


def _chamfer_rignet(pj, pb, gj, gb) -> tuple[float, float]:
    sp, sg = sample_segments_rignet(*segments_of_pairs(pj, pb)), sample_segments_rignet(*segments_of_pairs(gj, gb))
    return _sampled(pj, sp, gj, sg)


def _sampled(pj, sp, gj, sg, leafsize: int = 16) -> tuple[float, float]:
    """(J2B, B2B) from the joints and the bone samples of both sides, nearest-sample distances."""
    tp, tg = cKDTree(sp, leafsize=leafsize), cKDTree(sg, leafsize=leafsize)
    dp = tg.query(np.concatenate([pj, sp]), k=1)[0]  # prediction -> S(B_G)
    dg = tp.query(np.concatenate([gj, sg]), k=1)[0]  # ground truth -> S(B_P)
    n_p, n_g = len(pj), len(gj)
    j2b = 0.5 * (float(np.mean(dp[:n_p])) + float(np.mean(dg[:n_g])))
    b2b = 0.5 * (float(np.mean(dp[n_p:])) + float(np.mean(dg[n_g:])))
    return j2b, b2b


def _unirig_samples(joints, pairs) -> np.ndarray:
    heads, tails = segments_of_pairs(joints, pairs, lone=False)
    return sample_segments_unirig(heads, tails) if len(heads) else joints


def _chamfer_unirig(pj, pb, gj, gb) -> tuple[float, float]:
    # 100 samples a bone make ~10k-point trees; leaves of 64 query ~25% faster than the default 16 here.
    return _sampled(pj, _unirig_samples(pj, pb), gj, _unirig_samples(gj, gb), leafsize=64)


def _chamfer_exact(pj, pb, gj, gb) -> tuple[float, float]:
    hp, tp = segments_of_pairs(pj, pb)
    hg, tg = segments_of_pairs(gj, gb)
    qp, wp = sample_segments_midpoint(hp, tp)
    qg, wg = sample_segments_midpoint(hg, tg)
    dp = min_dist_points_to_segments(np.concatenate([pj, qp]), hg, tg)
    dg = min_dist_points_to_segments(np.concatenate([gj, qg]), hp, tp)
    n_p, n_g = len(pj), len(gj)
    j2b = 0.5 * (float(np.mean(dp[:n_p])) + float(np.mean(dg[:n_g])))
    b2b = 0.5 * (float(np.average(dp[n_p:], weights=wp)) + float(np.average(dg[n_g:], weights=wg)))
    return j2b, b2b


CHAMFERS = {"rignet": _chamfer_rignet, "exact": _chamfer_exact, "unirig": _chamfer_unirig}
