"""The pinned skeleton metrics (docs/metrics.md): pure functions over arrays.

Both skeletons are in the ground truth's normalized frame (mesh box centred at
the origin, longest side 1), so tau = 0.01 is 1% of the box and RigNet's
bone-sampling step 0.005 is 0.5% of it. Inputs are ``joints (J, 3)`` floats
and ``parents (J,)`` ints with -1 for roots (any order; bones are the pairs
``(parents[k], k)``); see ``bones`` for how a joint on no bone is treated.

Conventions every function here shares:

- ``tau`` is one float (the result is a float) or a sequence of floats (the
  result is a ``(T,)`` array, for curves). "Within tau" is strict: ``d < tau``.
- An **empty prediction** (0 joints) is a failure: precision = recall = F1 =
  accuracy = 0, and the chamfer distances are those of a one-joint prediction
  at the box centre (the origin), as the protocol prescribes for failed assets.
  An empty ground truth is an error.
- ``protocol="rignet"`` (default) samples bones as RigNet / MagicArticulate /
  Puppeteer do and measures point-to-sample distances; ``protocol="exact"``
  measures point-to-segment distances analytically (``cd_j2b``) and the
  arc-length chamfer between the bone sets (``cd_b2b``); ``protocol="unirig"``
  is UniRig's evaluation (``src/system/metrics.py``): 100 samples per bone,
  ``c (1 - l) + p l`` for ``l = i / 100``, i = 0..99 (the parent end is not a
  sample), every bone weighted the same, no degenerate bone for a joint on no
  bone (UniRig drops the root's self-bone), J2J as the others. UniRig divides
  each chamfer by the width of its coordinate range ([-1, 1]: 2), which is the
  same number as measuring in this unit box. A skeleton with no bone at all
  (one joint) is sampled at its joints, where UniRig's code has no value.

``METRICS`` lists every metric with its direction; ``score_pair`` computes
them all for one asset, sharing the distance matrix and the bones' samples;
``chamfers`` holds each protocol's bone chamfers.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

from ..errors import InvalidSkeletonError, NonFiniteError
from .bones import bone_pairs
from .chamfers import CHAMFERS as _CHAMFERS

__all__ = [
    "DEFAULT_TAU",
    "METRICS",
    "PROTOCOLS",
    "MetricSpec",
    "accuracy",
    "cd_b2b",
    "cd_j2b",
    "cd_j2j",
    "check_skeleton",
    "f1",
    "precision",
    "recall",
    "score_bones",
    "score_pair",
]

DEFAULT_TAU = 0.01
PROTOCOLS = ("rignet", "exact", "unirig")

Tau = float | Sequence[float] | np.ndarray


# --------------------------------------------------------------------- input
def _check_joints(joints, who: str) -> np.ndarray:
    j = np.asarray(joints, dtype=np.float64)
    if j.size == 0:
        j = j.reshape(0, 3)
    if j.ndim != 2 or j.shape[1] != 3:
        raise InvalidSkeletonError(None, f"{who} joints must have shape (J, 3), got {j.shape}")
    if not np.isfinite(j).all():
        k = int(np.flatnonzero(~np.isfinite(j).all(axis=1))[0])
        raise NonFiniteError(None, f"{who} joint {k} is not finite: {j[k].tolist()}")
    return j


def check_skeleton(joints, parents, *, who: str = "prediction") -> tuple[np.ndarray, np.ndarray]:
    """Validate and convert one skeleton; returns ``(joints (J, 3) float64, parents (J,) int64)``.

    Raises ``NonFiniteError`` for NaN/inf coordinates and ``InvalidSkeletonError``
    for wrong shapes, non-integer parents, or a parent that is neither -1 nor
    another joint's index. Cycles are not checked: the metrics only need the
    (parent, child) pairs, and a hierarchy's validity is the loader's business.
    J = 0 is accepted here (the caller decides what an empty skeleton means).
    """
    j = _check_joints(joints, who)
    p = np.asarray(parents)
    if p.size == 0:
        p = p.reshape(0).astype(np.int64)
    if p.shape != (len(j),):
        raise InvalidSkeletonError(None, f"{who} parents must have shape ({len(j)},), got {p.shape}")
    if not np.issubdtype(p.dtype, np.integer):
        raise InvalidSkeletonError(None, f"{who} parents must be integers, got dtype {p.dtype}")
    p = p.astype(np.int64)
    bad = (p < -1) | (p >= len(j)) | (p == np.arange(len(j)))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise InvalidSkeletonError(None, f"{who} joint {k} has parent {p[k]}: not -1 or another joint in [0, {len(j)})")
    return j, p


def _gt_nonempty(gj: np.ndarray) -> np.ndarray:
    if len(gj) == 0:
        raise InvalidSkeletonError(None, "ground truth has no joints")
    return gj


def _inputs(pred_joints, pred_parents, gt_joints, gt_parents):
    pj, pp = check_skeleton(pred_joints, pred_parents, who="prediction")
    gj, gp = check_skeleton(gt_joints, gt_parents, who="ground truth")
    return pj, pp, _gt_nonempty(gj), gp


def _or_centre(joints: np.ndarray, parents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # the docs: a failed prediction scores the chamfers of one joint at the box centre.
    if len(joints):
        return joints, parents
    return np.zeros((1, 3)), np.full(1, -1, dtype=np.int64)


def _taus(tau: Tau) -> tuple[np.ndarray, bool]:
    scalar = np.ndim(tau) == 0
    t = np.atleast_1d(np.asarray(tau, dtype=np.float64))
    if t.ndim != 1 or len(t) == 0 or not (np.isfinite(t) & (t > 0)).all():
        raise ValueError(f"tau must be one or more positive finite numbers, got {tau!r}")
    return t, scalar


def _out(values: np.ndarray, scalar: bool) -> float | np.ndarray:
    return float(values[0]) if scalar else values


def _distances(pj: np.ndarray, gj: np.ndarray) -> np.ndarray:
    """(P, G) Euclidean distances.

    cdist sums the three squared differences in order and takes the square
    root, the same arithmetic as the peers' numpy (bit-identical; 10x faster).
    """
    return cdist(pj, gj)


# ----------------------------------------------------------------- detection
def _nearest(d: np.ndarray, taus: np.ndarray) -> dict[str, np.ndarray]:
    """Nearest-neighbour precision, recall, F1 per tau from the (P, G) distances."""
    zero = np.zeros(len(taus))
    if d.shape[0] == 0:
        return {"precision": zero, "recall": zero, "f1": zero}
    prec = np.mean(d.min(axis=1)[None, :] < taus[:, None], axis=1)
    rec = np.mean(d.min(axis=0)[None, :] < taus[:, None], axis=1)
    s = prec + rec
    f = np.divide(2.0 * prec * rec, s, out=zero, where=s > 0)
    return {"precision": prec, "recall": rec, "f1": f}


def _matched(d: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """Hungarian accuracy per tau from the (P, G) distances."""
    if d.shape[0] == 0:
        return np.zeros(len(taus))
    # One min-cost assignment serves every tau (it does not depend on tau),
    # as in the RigNet-derived Anymate `evaluate_skeleton`.
    rows, cols = linear_sum_assignment(d)
    tp = np.sum(d[rows, cols][None, :] < taus[:, None], axis=1)
    return 2.0 * tp / (d.shape[0] + d.shape[1])


def _joint_distances(pred_joints, gt_joints) -> np.ndarray:
    pj = _check_joints(pred_joints, "prediction")
    gj = _gt_nonempty(_check_joints(gt_joints, "ground truth"))
    return _distances(pj, gj)


def _detect(name: str, pred_joints, gt_joints, tau: Tau) -> float | np.ndarray:
    taus, scalar = _taus(tau)
    d = _joint_distances(pred_joints, gt_joints)
    return _out(_matched(d, taus) if name == "accuracy" else _nearest(d, taus)[name], scalar)


def precision(pred_joints, gt_joints, tau: Tau = DEFAULT_TAU) -> float | np.ndarray:
    """precision = |{p in P : min_g |p - g| < tau}| / |P| (0 when P is empty). Higher is better.

    pred_joints (P, 3), gt_joints (G, 3); nearest neighbour, many-to-one.
    """
    return _detect("precision", pred_joints, gt_joints, tau)


def recall(pred_joints, gt_joints, tau: Tau = DEFAULT_TAU) -> float | np.ndarray:
    """recall = |{g in G : min_p |p - g| < tau}| / |G| (0 when P is empty). Higher is better.

    pred_joints (P, 3), gt_joints (G, 3); nearest neighbour, many-to-one.
    """
    return _detect("recall", pred_joints, gt_joints, tau)


def f1(pred_joints, gt_joints, tau: Tau = DEFAULT_TAU) -> float | np.ndarray:
    """F1 = 2 precision recall / (precision + recall), 0 when both are 0. Higher is better.

    Per asset, from the nearest-neighbour precision and recall at the same tau.
    """
    return _detect("f1", pred_joints, gt_joints, tau)


def accuracy(pred_joints, gt_joints, tau: Tau = DEFAULT_TAU) -> float | np.ndarray:
    """accuracy = 2 TP / (|P| + |G|). Higher is better.

    TP = the pairs of a one-to-one matching closer than tau, where the matching
    is the min-total-distance (Hungarian) assignment of ``linear_sum_assignment``
    on the (P, G) distance matrix; min(|P|, |G|) pairs are matched, the
    assignment is the same for every tau. Duplicated predictions thus count
    once. If several assignments tie on total distance, scipy's choice stands.
    """
    return _detect("accuracy", pred_joints, gt_joints, tau)


# ------------------------------------------------------------------ chamfers
def _j2j(d: np.ndarray) -> float:
    return 0.5 * (float(np.mean(d.min(axis=1))) + float(np.mean(d.min(axis=0))))


def _bone_chamfers(pred_joints, pred_parents, gt_joints, gt_parents, protocol: str) -> tuple[float, float]:
    if protocol not in _CHAMFERS:
        raise ValueError(f"protocol must be one of {PROTOCOLS}, got {protocol!r}")
    pj, pp, gj, gp = _inputs(pred_joints, pred_parents, gt_joints, gt_parents)
    pj, pp = _or_centre(pj, pp)
    return _CHAMFERS[protocol](pj, bone_pairs(pp), gj, bone_pairs(gp))


def cd_j2j(pred_joints, gt_joints) -> float:
    """CD-J2J = ½ (mean_p min_g |p - g| + mean_g min_p |p - g|). Lower is better.

    pred_joints (P, 3), gt_joints (G, 3); in box units (x100 for the peers'
    "units of 1e-2"). Same under both protocols.
    """
    d = _joint_distances(pred_joints, gt_joints)
    if d.shape[0] == 0:
        d = _distances(np.zeros((1, 3)), _check_joints(gt_joints, "ground truth"))
    return _j2j(d)


def cd_j2b(pred_joints, pred_parents, gt_joints, gt_parents, *, protocol: str = "rignet") -> float:
    """CD-J2B = ½ (mean_{p in P} dist(p, B_G) + mean_{g in G} dist(g, B_P)). Lower is better.

    ``rignet``: dist(x, B) = min over S(B), the bone samples of
    ``bones.sample_bones_rignet`` (step 0.005, n = round(len / 0.005),
    half-to-even, both ends). ``exact``: dist(x, B) = min over the bones'
    segments, analytically. ``unirig``: min over 100 samples per bone,
    ``c (1 - l) + p l``, l = i / 100 for i = 0..99.
    """
    return _bone_chamfers(pred_joints, pred_parents, gt_joints, gt_parents, protocol)[0]


def cd_b2b(pred_joints, pred_parents, gt_joints, gt_parents, *, protocol: str = "rignet") -> float:
    """CD-B2B, the chamfer between the two skeletons' bones. Lower is better.

    ``rignet``: ½ (mean_{s in S(B_P)} min_{t in S(B_G)} |s - t| + the reverse),
    S as in ``cd_j2b`` (each sample counts once, so long bones weigh more and
    a joint shared by k bones is counted k times, as in the peers' code).
    ``exact``: ½ (mean_{x in B_P} dist(x, B_G) + the reverse), means by arc
    length, dist to segments analytic, integrated by the midpoint rule at step
    ``bones.EXACT_STEP`` (0.001); a skeleton of zero total length is averaged
    over its joints instead. ``unirig``: the chamfer between the 100-per-bone
    samples (``cd_j2b``), each bone weighing the same whatever its length.
    """
    return _bone_chamfers(pred_joints, pred_parents, gt_joints, gt_parents, protocol)[1]


# ------------------------------------------------------------------ registry
@dataclass(frozen=True)
class MetricSpec:
    """One metric: its key in ``score_pair``'s result, direction and formula.

    ``fn`` is the standalone function; ``per_tau`` metrics take ``tau`` and
    return one value per tau, the others take ``protocol`` where it matters.
    """

    name: str
    higher_is_better: bool
    per_tau: bool
    formula: str
    fn: Callable[..., float | np.ndarray]


METRICS: dict[str, MetricSpec] = {
    s.name: s
    for s in (
        MetricSpec("precision", True, True, "|{p : min_g |p-g| < tau}| / |P|", precision),
        MetricSpec("recall", True, True, "|{g : min_p |p-g| < tau}| / |G|", recall),
        MetricSpec("f1", True, True, "2 P R / (P + R)", f1),
        MetricSpec("accuracy", True, True, "2 TP / (|P| + |G|), TP from a Hungarian matching", accuracy),
        MetricSpec("cd_j2j", False, False, "1/2 (mean_p min_g |p-g| + mean_g min_p |p-g|)", cd_j2j),
        MetricSpec("cd_j2b", False, False, "1/2 (mean_p dist(p, B_G) + mean_g dist(g, B_P))", cd_j2b),
        MetricSpec("cd_b2b", False, False, "chamfer between S(B_P) and S(B_G)", cd_b2b),
    )
}


def score_pair(
    pred_joints,
    pred_parents,
    gt_joints,
    gt_parents,
    *,
    taus: Tau = (DEFAULT_TAU,),
    protocol: str = "rignet",
) -> dict[str, float | np.ndarray]:
    """Every metric in ``METRICS`` for one (prediction, ground truth) pair.

    pred_joints (P, 3), pred_parents (P,), gt_joints (G, 3), gt_parents (G,),
    all in the ground truth's normalized frame. Returns ``{name: value}`` in
    ``METRICS`` order: the per-tau metrics as (T,) arrays (floats when ``taus``
    is a single number), the chamfers as floats. Equal to calling each
    function on its own; faster, since the (P, G) distance matrix, the bone
    samples and the nearest-bone bounds are built once.
    """
    pj, pp, gj, gp = _inputs(pred_joints, pred_parents, gt_joints, gt_parents)
    return score_bones(pj, bone_pairs(pp), gj, bone_pairs(gp), taus=taus, protocol=protocol)


def score_bones(
    pred_joints, pred_bones, gt_joints, gt_bones, *, taus: Tau = (DEFAULT_TAU,), protocol: str = "rignet"
) -> dict[str, float | np.ndarray]:
    """``score_pair`` for skeletons given as joints and (B, 2) (parent, child) bone index pairs.

    The peers' form: a joint may have several parents after their
    preprocessing (``peer_preprocess``). An empty prediction is scored as a
    one-joint prediction at the box centre, as in ``score_pair``.
    """
    t, scalar = _taus(taus)
    if protocol not in _CHAMFERS:
        raise ValueError(f"protocol must be one of {PROTOCOLS}, got {protocol!r}")
    pj = _check_joints(pred_joints, "prediction")
    gj = _gt_nonempty(_check_joints(gt_joints, "ground truth"))
    pb = _check_pairs(pred_bones, len(pj), "prediction")
    gb = _check_pairs(gt_bones, len(gj), "ground truth")
    d = _distances(pj, gj)
    result: dict[str, float | np.ndarray] = {k: _out(v, scalar) for k, v in _nearest(d, t).items()}
    result["accuracy"] = _out(_matched(d, t), scalar)
    if len(pj) == 0:
        pj, pb = np.zeros((1, 3)), np.zeros((0, 2), np.int64)
        d = _distances(pj, gj)
    result["cd_j2j"] = _j2j(d)
    result["cd_j2b"], result["cd_b2b"] = _CHAMFERS[protocol](pj, pb, gj, gb)
    return result


def _check_pairs(pairs, n: int, who: str) -> np.ndarray:
    b = np.asarray(pairs).reshape(-1, 2)
    if b.size and (not np.issubdtype(b.dtype, np.integer) or b.min() < 0 or b.max() >= n):
        raise InvalidSkeletonError(None, f"{who} bones must be (B, 2) joint indices in [0, {n})")
    return b.astype(np.int64)
