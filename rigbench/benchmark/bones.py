"""Bones as geometry: segments, the two sampling rules, point-to-segment distances.

A skeleton's bones are the (parent, child) pairs ``(parents[k], k)`` for every
``parents[k] >= 0``. A joint that lies on no bone (the single joint of a
one-joint skeleton, or an isolated root of a forest) counts as a
**degenerate bone** from the joint to itself, so every skeleton has at least
one segment and the bone-based chamfers are defined for it; in a tree of two
or more joints every joint is on a bone and this changes nothing.

Everything here takes validated arrays (see ``metrics.check_skeleton``):
``joints (J, 3) float64``, ``parents (J,) int64`` with -1 for roots.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "EXACT_STEP",
    "RIGNET_STEP",
    "UNIRIG_SAMPLES",
    "bone_pairs",
    "bone_segments",
    "midpoint_counts",
    "midpoint_nodes",
    "midpoint_params",
    "min_dist_points_to_segments",
    "sample_bones_midpoint",
    "sample_bones_rignet",
    "sample_segments_midpoint",
    "sample_segments_rignet",
    "sample_segments_unirig",
    "segments_of_pairs",
]

# The RigNet / MagicArticulate / Puppeteer sampling step in the normalized
# frame (longest mesh box side 1): 0.5% of the box.
RIGNET_STEP = 0.005
# Quadrature step of protocol `exact`'s bone-to-bone chamfer, 5x finer than
# RigNet's: the midpoint rule on a 1-Lipschitz integrand is exact on straight
# stretches and errs only near kinks (where the nearest segment changes), by
# O(step^2) each; measured against step 1e-5 it stays below 1e-6 on random
# skeletons (tests/benchmark/test_metrics.py).
EXACT_STEP = 0.001
# UniRig's `sample_bones`: a fixed number of samples per bone, whatever its length.
UNIRIG_SAMPLES = 100


def bone_pairs(parents: np.ndarray) -> np.ndarray:
    """(B, 2) int64 (parent, child) index pairs of a parents array, in child-index order."""
    parents = np.asarray(parents, np.int64)
    child = np.flatnonzero(parents >= 0)
    return np.stack([parents[child], child], axis=1)


def segments_of_pairs(joints: np.ndarray, pairs: np.ndarray, *, lone: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Segment endpoints ``(heads, tails)``, each (B, 3), of bones given as (B, 2) (parent, child) pairs.

    With ``lone`` (protocols ``rignet`` and ``exact``) one (joint, joint)
    segment follows for every joint on no bone, so that a skeleton always
    has a segment; without it (protocol ``unirig``) such joints are skipped.
    """
    pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
    heads, tails = joints[pairs[:, 0]], joints[pairs[:, 1]]
    if not lone:
        return heads, tails
    has_bone = np.zeros(len(joints), dtype=bool)
    has_bone[pairs.ravel()] = True
    single = np.flatnonzero(~has_bone)
    return np.concatenate([heads, joints[single]]), np.concatenate([tails, joints[single]])


def bone_segments(joints: np.ndarray, parents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segment endpoints of a skeleton's bones, degenerate bones included.

    joints: (J, 3); parents: (J,) with -1 for roots. Returns ``(heads, tails)``,
    each (B, 3): parent positions and child positions, bones in child-index
    order, then one (joint, joint) segment per joint that is on no bone.
    """
    return segments_of_pairs(joints, bone_pairs(parents))


def sample_segments_unirig(heads: np.ndarray, tails: np.ndarray, n: int = UNIRIG_SAMPLES) -> np.ndarray:
    """S(bones) of protocol ``unirig``: (B * n, 3) points.

    For bone p->c the points c (1 - l) + p l for l = i / n, i = 0..n-1: the
    child end is a sample, the parent end is not (UniRig's `sample_bones`).
    """
    lam = (np.arange(n, dtype=np.float64) / n)[None, :, None]  # (1, n, 1)
    return (tails[:, None, :] * (1.0 - lam) + heads[:, None, :] * lam).reshape(-1, 3)


def sample_bones_rignet(joints: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """S(bones) of protocol ``rignet``: (S, 3) points, duplicates kept.

    For bone p->c: n = round(|c-p| / 0.005) with numpy's round-half-to-even
    (what RigNet's and MagicArticulate's ``sample_bone`` call, ``np.round``),
    points p + ((c-p) / n) * i for i = 0..n, both ends included; n = 0 gives
    only p. A joint shared by k bones appears k times, as in the peers' code,
    since the chamfer means weight by sample count. The arithmetic follows
    theirs operation for operation (length as sqrt of the summed squares;
    the step divided by n + 1e-30, which equals n for n >= 1 and keeps n = 0
    finite), so every sample point is bit-identical to theirs.
    """
    return sample_segments_rignet(*bone_segments(joints, parents))


def sample_segments_rignet(heads: np.ndarray, tails: np.ndarray) -> np.ndarray:
    """``sample_bones_rignet`` for explicit (B, 3) segment endpoints."""
    ray = tails - heads
    length = np.sqrt(np.sum((heads - tails) ** 2, axis=1))
    n = np.round(length / RIGNET_STEP)
    unit = ray / (n + 1e-30)[:, None]
    counts = n.astype(np.int64) + 1
    owner = np.repeat(np.arange(len(heads)), counts)
    first = np.cumsum(counts) - counts
    i = (np.arange(counts.sum()) - first[owner]).astype(np.float64)
    return heads[owner] + unit[owner] * i[:, None]


def sample_bones_midpoint(
    joints: np.ndarray, parents: np.ndarray, step: float = EXACT_STEP
) -> tuple[np.ndarray, np.ndarray]:
    """``sample_segments_midpoint`` of a skeleton's bones (degenerate bones included)."""
    return sample_segments_midpoint(*bone_segments(joints, parents), step=step)


def sample_segments_midpoint(
    heads: np.ndarray, tails: np.ndarray, step: float = EXACT_STEP
) -> tuple[np.ndarray, np.ndarray]:
    """Arc-length quadrature nodes of the bones for protocol ``exact``.

    Each bone of length L is cut into n = max(1, ceil(L / step)) equal pieces;
    returns ``(points (S, 3), weights (S,))`` with the pieces' midpoints and
    lengths L / n, so ``sum(w * f(x)) / sum(w)`` is the midpoint-rule mean of f
    over the skeleton by arc length. When the total length is 0 (one joint, or
    all joints coincide) every node gets weight 1: the mean over the points.
    """
    return midpoint_nodes(heads, tails, step)[:2]


def midpoint_nodes(
    heads: np.ndarray, tails: np.ndarray, step: float = EXACT_STEP
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``sample_segments_midpoint`` plus (S,) the index of the bone each node lies on."""
    t, weights, owner = midpoint_params(heads, tails, step)
    return heads[owner] + (tails - heads)[owner] * t[:, None], weights, owner


def midpoint_params(
    heads: np.ndarray, tails: np.ndarray, step: float = EXACT_STEP
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The nodes of ``sample_segments_midpoint`` as (S,) t, weights, owner: heads[owner] + (tails - heads)[owner] t."""
    counts, weight = midpoint_counts(heads, tails, step)
    owner = np.repeat(np.arange(len(heads)), counts)
    first = np.cumsum(counts) - counts
    t = (np.arange(counts.sum()) - first[owner] + 0.5) / counts[owner]
    return t, weight[owner], owner


def midpoint_counts(heads: np.ndarray, tails: np.ndarray, step: float = EXACT_STEP) -> tuple[np.ndarray, np.ndarray]:
    """Per bone of ``sample_segments_midpoint``: (B,) its number of nodes n and (B,) each node's weight L / n.

    Node i of a bone is at t = (i + 0.5) / n; every weight is 1 when the total length is 0.
    """
    length = np.sqrt(np.sum((tails - heads) ** 2, axis=1))
    counts = np.maximum(1, np.ceil(length / step)).astype(np.int64)
    weight = length / counts
    if not (weight * counts).sum() > 0:
        weight = np.ones(len(heads))
    return counts, weight


def min_dist_points_to_segments(
    points: np.ndarray, heads: np.ndarray, tails: np.ndarray, *, chunk: int = 256
) -> np.ndarray:
    """Distance from each point to the nearest of a set of segments.

    points: (N, 3); heads, tails: (B, 3), B >= 1 (zero-length segments allowed).
    Returns (N,) float64: min_b |x - (a_b + t* u_b)| with u_b = tails_b - heads_b
    and t* = clip((x - a_b).u_b / |u_b|^2, 0, 1) (t* = 0 for |u_b| = 0).

    The nearest segment is found with matrix products over (N, B) (the
    expanded |x - a - t u|^2 loses ~1e-16 absolute to cancellation) and the
    distance to it is then recomputed directly, so the value is exact to
    rounding unless two segments are within ~1e-8 of equidistant, where either
    answer is that close to the other.
    """
    # Blocks of (256, B) stay in cache: 3x faster than one (N, B) pass.
    u = tails - heads  # (B, 3)
    uu = np.einsum("bk,bk->b", u, u)
    inv_uu = np.divide(1.0, uu, out=np.zeros_like(uu), where=uu > 0)
    au = np.einsum("bk,bk->b", heads, u)
    aa = np.einsum("bk,bk->b", heads, heads)
    out = np.empty(len(points))
    for s in range(0, len(points), chunk):
        x = points[s : s + chunk]  # (n, 3)
        xu = x @ u.T  # (n, B)
        xu -= au  # (x - a).u
        t = xu * inv_uu
        np.maximum(t, 0.0, out=t)
        np.minimum(t, 1.0, out=t)
        # |x - a - t u|^2 = |x|^2 - 2 x.a + |a|^2 - t (2 (x - a).u - t |u|^2);
        # |x|^2 is the same for every segment, so it is left out of the argmin.
        d2 = x @ (-2.0 * heads.T)
        d2 += aa
        xu *= 2.0
        xu -= t * uu
        xu *= t
        d2 -= xu
        best = np.argmin(d2, axis=1)
        # Redo the winner directly: w = x - a, t = clip(w.u / |u|^2), r = w - t u,
        # which is exactly 0 when x is either end of its segment.
        w = x - heads[best]
        ub = u[best]
        tb = np.clip(np.einsum("nk,nk->n", w, ub) * inv_uu[best], 0.0, 1.0)[:, None]
        r = w - tb * ub
        out[s : s + chunk] = np.sqrt(np.einsum("nk,nk->n", r, r))
    return out
