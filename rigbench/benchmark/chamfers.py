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
    UNIRIG_SAMPLES,
    midpoint_counts,
    sample_segments_rignet,
    sample_segments_unirig,
    segments_of_pairs,
)
from .nearest import (
    SegmentSet,
    candidates,
    joint_distances,
    nearest_distances,
    point_candidates,
    segment_distance_matrix,
)

__all__ = ["CHAMFERS"]


def _chamfer_rignet(pj, pb, gj, gb) -> tuple[float, float]:
    sp, sg = sample_segments_rignet(*segments_of_pairs(pj, pb)), sample_segments_rignet(*segments_of_pairs(gj, gb))
    return _sampled(pj, sp, gj, sg)


def _sampled(pj, sp, gj, sg, leafsize: int = 32) -> tuple[float, float]:
    """(J2B, B2B) from the joints and the bone samples of both sides, nearest-sample distances."""
    # sliding-midpoint trees with leaves of 32: ~6% faster than scipy's defaults on ~1k samples, same neighbours
    tp = cKDTree(sp, leafsize=leafsize, balanced_tree=False)
    tg = cKDTree(sg, leafsize=leafsize, balanced_tree=False)
    dp = tg.query(np.concatenate([pj, sp]), k=1)[0]  # prediction -> S(B_G)
    dg = tp.query(np.concatenate([gj, sg]), k=1)[0]  # ground truth -> S(B_P)
    n_p, n_g = len(pj), len(gj)
    j2b = 0.5 * (float(np.mean(dp[:n_p])) + float(np.mean(dg[:n_g])))
    b2b = 0.5 * (float(np.mean(dp[n_p:])) + float(np.mean(dg[n_g:])))
    return j2b, b2b


def _unirig_samples(joints, pairs) -> np.ndarray:
    heads, tails = segments_of_pairs(joints, pairs, lone=False)
    return sample_segments_unirig(heads, tails) if len(heads) else joints


class _Side:
    """One skeleton as query and as target: its segments (bones, then one per joint on no bone) by joint index."""

    def __init__(self, joints: np.ndarray, pairs: np.ndarray):
        self.joints, self.n_bones = joints, len(pairs)
        has_bone = np.zeros(len(joints), dtype=bool)
        has_bone[pairs.ravel()] = True
        single = np.flatnonzero(~has_bone)
        self.head_joint = np.concatenate([pairs[:, 0], single])
        self.tail_joint = np.concatenate([pairs[:, 1], single])


def _closed_form(a: _Side, b: _Side, rule: str, n: int = 0) -> tuple[np.ndarray, ...]:
    """(d(a's joints -> b), d(a's nodes -> b), the same for b -> a) under ``rule`` (``nearest``).

    Rule ``segment`` (protocol ``exact``) targets every segment of the other
    side (its joints on no bone as points) and queries the midpoint nodes,
    whose weights follow as two more values; rule ``grid`` targets only its
    bones, sampled as UniRig does, whose samples are then the nodes and hold
    the joints' values too (a bone's child is its first sample; the joints
    that are no sample, roots and lone joints, are one-node queries, their
    candidates from ``point_candidates``). The joints' distance matrices serve
    both the pruning bounds and the joints' values.
    Both directions go through one ``nearest_distances`` call: the segments of
    both sides are one target set (a's, then b's) and each side's candidate
    pairs point into the other's part of it.
    """
    n_a = len(a.head_joint)
    both = SegmentSet(*(np.concatenate([np.take(s.joints, getattr(s, end), axis=0) for s in (a, b)])
                        for end in ("head_joint", "tail_joint")))
    segs = (both[:n_a], both[n_a:])
    d_ab = segment_distance_matrix(a.joints, segs[1])  # (Ja, Sb): every a joint to every b segment
    d_ba = segment_distance_matrix(b.joints, segs[0])
    gap_all = np.zeros(len(both)) if rule == "segment" else both.length / n
    sides = ((a, b, d_ab, d_ba, 0, n_a), (b, a, d_ba, d_ab, n_a, 0))
    rows, cols, nodes, weights, targets, heads = [], [], [], [], [], []
    q_first = 0  # the first query bone of this side among the merged query bones
    for q, t, d_qt, d_tq, q_off, t_off in sides:
        n_t = len(t.head_joint) if rule == "segment" else t.n_bones
        target = both[t_off : t_off + n_t]
        gap = gap_all[t_off : t_off + n_t]
        e_qt = (np.take(d_qt[:, :n_t], q.head_joint, axis=0), np.take(d_qt[:, :n_t], q.tail_joint, axis=0))
        e_tq = (np.take(d_tq, t.head_joint[:n_t], axis=0), np.take(d_tq, t.tail_joint[:n_t], axis=0))
        qs = both[q_off : q_off + len(q.head_joint)]
        allowed = candidates(qs, target, e_qt, e_tq, gap)
        if rule == "segment":
            per_bone, w = midpoint_counts(qs.heads, qs.tails)  # node i of a bone at t = (i + 0.5) / count
            weights.append(np.repeat(w, per_bone))
            nodes.append((qs.heads, qs.u, 0.5 / per_bone, 1.0 / per_bone, per_bone))
            r, c = np.nonzero(allowed)
        else:
            # UniRig's samples, then the joints that are no sample (roots, lone joints) as one-node queries
            child = np.zeros(len(q.joints), dtype=bool)
            child[q.tail_joint[: q.n_bones]] = True
            rest = np.flatnonzero(~child)
            r, c = np.nonzero(allowed[: q.n_bones])
            rr, rc = point_candidates(d_qt[rest, :n_t], gap)
            r, c = np.concatenate([r, rr + q.n_bones]), np.concatenate([c, rc])
            tl, h, pts = qs.tails[: q.n_bones], qs.heads[: q.n_bones], np.take(q.joints, rest, axis=0)
            heads += [h, pts]
            k = q.n_bones + len(rest)
            nodes.append((np.concatenate([tl, pts]), np.concatenate([h - tl, np.zeros_like(pts)]), np.zeros(k),
                          np.full(k, 1.0 / n), np.concatenate([np.full(q.n_bones, n), np.ones(len(rest), np.int64)])))
        rows.append(r + q_first)
        cols.append(c + t_off)
        q_first += len(nodes[-1][0])
        targets.append((target, d_qt[:, :n_t]))
    merged = tuple(np.concatenate([x, y]) for x, y in zip(*nodes))
    origin, direction, _, _, count = merged
    node_first = np.cumsum(count) - count  # every bone has a node: increasing

    def owner(sel):
        return np.searchsorted(node_first, sel, side="right") - 1

    if rule == "segment":
        def coords(sel):  # as midpoint_nodes computes them, t = (i + 0.5) / count
            o = owner(sel)
            t = ((sel - node_first[o] + 0.5) / count[o])[:, None]
            return np.take(origin, o, axis=0) + np.take(direction, o, axis=0) * t
    else:
        parents = np.concatenate(heads)

        def coords(sel):  # as sample_segments_unirig computes them: c (1 - l) + p l, l = i / n
            o = owner(sel)
            lam = ((sel - node_first[o]) / n)[:, None]
            return np.take(origin, o, axis=0) * (1.0 - lam) + np.take(parents, o, axis=0) * lam

    d_all = nearest_distances(merged, coords, (np.concatenate(rows), np.concatenate(cols)), both, gap_all, rule, n)
    split = int(count[: len(nodes[0][4])].sum())
    out = []
    for (q, *_), d_nodes, (target, d_qt) in zip(sides, (d_all[:split], d_all[split:]), targets):
        if rule == "segment":
            d_joints = joint_distances(q.joints, d_qt, target)
        else:
            d_joints = np.empty(len(q.joints))
            d_joints[q.tail_joint[: q.n_bones]] = d_nodes[: q.n_bones * n : n]  # a bone's child: its first sample
            d_joints[~np.isin(np.arange(len(q.joints)), q.tail_joint[: q.n_bones])] = d_nodes[q.n_bones * n :]
            d_nodes = d_nodes[: q.n_bones * n]
        out += [d_joints, d_nodes]
    return (*out, *weights)


def _chamfer_unirig(pj, pb, gj, gb) -> tuple[float, float]:
    if len(pb) == 0 or len(gb) == 0:
        # a side without bones is sampled at its joints: nearest samples by KD-tree
        # (100 samples a bone make ~10k-point trees; leaves of 64 query ~25% faster than 16 here).
        return _sampled(pj, _unirig_samples(pj, pb), gj, _unirig_samples(gj, gb), leafsize=64)
    jp, np_, jg, ng = _closed_form(_Side(pj, pb), _Side(gj, gb), "grid", UNIRIG_SAMPLES)
    j2b = 0.5 * (float(np.mean(jp)) + float(np.mean(jg)))
    b2b = 0.5 * (float(np.mean(np_)) + float(np.mean(ng)))
    return j2b, b2b


def _chamfer_exact(pj, pb, gj, gb) -> tuple[float, float]:
    jp, np_, jg, ng, wp, wg = _closed_form(_Side(pj, pb), _Side(gj, gb), "segment")
    j2b = 0.5 * (float(np.mean(jp)) + float(np.mean(jg)))
    b2b = 0.5 * (float(np.average(np_, weights=wp)) + float(np.average(ng, weights=wg)))
    return j2b, b2b


CHAMFERS = {"rignet": _chamfer_rignet, "exact": _chamfer_exact, "unirig": _chamfer_unirig}
