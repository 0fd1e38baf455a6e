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
    midpoint_params,
    sample_segments_rignet,
    sample_segments_unirig,
    segments_of_pairs,
)
from .nearest import SegmentSet, candidates, joint_distances, nearest_distances, segment_distance_matrix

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


class _Side:
    """One skeleton as query and as target: its segments (bones, then one per joint on no bone) and their ends."""

    def __init__(self, joints: np.ndarray, pairs: np.ndarray):
        self.joints, self.n_bones = joints, len(pairs)
        has_bone = np.zeros(len(joints), dtype=bool)
        has_bone[pairs.ravel()] = True
        single = np.flatnonzero(~has_bone)
        self.head_joint = np.concatenate([pairs[:, 0], single])
        self.tail_joint = np.concatenate([pairs[:, 1], single])
        self.segs = SegmentSet(joints[self.head_joint], joints[self.tail_joint])
        # the segment each joint lies on (any one of them will do)
        self.joint_owner = np.empty(len(joints), dtype=np.int64)
        self.joint_owner[self.head_joint] = np.arange(len(self.head_joint))
        self.joint_owner[self.tail_joint] = np.arange(len(self.tail_joint))

    def bones_only(self) -> SegmentSet:
        return SegmentSet(self.segs.heads[: self.n_bones], self.segs.tails[: self.n_bones])


def _closed_form(a: _Side, b: _Side, rule: str, n: int = 0) -> tuple[np.ndarray, ...]:
    """(d(a's joints -> b), d(a's nodes -> b), the same for b -> a) under ``rule`` (``nearest``).

    Rule ``segment`` (protocol ``exact``) targets every segment of the other
    side (its joints on no bone as points) and queries the midpoint nodes,
    whose weights follow as two more values; rule ``grid`` targets only its
    bones, sampled as UniRig does, whose samples are then the nodes and hold
    the joints' values too (a bone's child is its first sample). The joints'
    distance matrices serve both the pruning bounds and the joints' values.
    """
    d_ab = segment_distance_matrix(a.joints, b.segs)  # (Ja, Sb): every a joint to every b segment
    d_ba = segment_distance_matrix(b.joints, a.segs)
    out, weights = [], []
    for q, t, d_qt, d_tq in ((a, b, d_ab, d_ba), (b, a, d_ba, d_ab)):
        n_t = len(t.segs) if rule == "segment" else t.n_bones
        target = t.segs if rule == "segment" else t.bones_only()
        gap = np.zeros(n_t) if rule == "segment" else target.length / n
        e_qt = (d_qt[q.head_joint, :n_t], d_qt[q.tail_joint, :n_t])
        e_tq = (d_tq[t.head_joint[:n_t]], d_tq[t.tail_joint[:n_t]])
        allowed = candidates(q.segs, target, e_qt, e_tq, gap)
        h, u = q.segs.heads, q.segs.u
        if rule == "segment":
            along, w, owner = midpoint_params(h, q.segs.tails)
            weights.append(w)

            def coords(sel, h=h, u=u, along=along, owner=owner):  # as midpoint_nodes computes them
                return h[owner[sel]] + u[owner[sel]] * along[sel, None]

            per_bone = np.bincount(owner, minlength=len(h))  # node i of a bone at t = (i + 0.5) / count
            nodes = (h, u, 0.5 / per_bone, 1.0 / per_bone, per_bone)
            d_nodes = nearest_distances(nodes, coords, allowed, target, gap, rule)
            d_joints = joint_distances(q.joints, d_qt, target, rule)
        else:
            h, tl = h[: q.n_bones], q.segs.tails[: q.n_bones]
            along = np.tile(np.arange(n, dtype=np.float64) / n, q.n_bones)  # UniRig's l = i / n
            owner = np.repeat(np.arange(q.n_bones), n)

            def coords(sel, h=h, tl=tl, along=along, owner=owner):  # as sample_segments_unirig computes them
                lam = along[sel, None]
                return tl[owner[sel]] * (1.0 - lam) + h[owner[sel]] * lam

            nodes = (tl, h - tl, np.zeros(q.n_bones), np.full(q.n_bones, 1.0 / n), np.full(q.n_bones, n))
            d_nodes = nearest_distances(nodes, coords, allowed[: q.n_bones], target, gap, rule, n)
            d_joints = np.empty(len(q.joints))
            child = np.zeros(len(q.joints), dtype=bool)
            child[q.tail_joint[: q.n_bones]] = True
            d_joints[q.tail_joint[: q.n_bones]] = d_nodes[np.arange(q.n_bones) * n]
            rest = np.flatnonzero(~child)
            d_joints[rest] = joint_distances(q.joints[rest], d_qt[rest, :n_t], target, rule, n)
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
