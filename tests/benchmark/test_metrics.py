"""Metric core: hand-computed tiny skeletons, and a plain reference on random pairs.

The reference (``ref_*``) is written from docs/metrics.md with Python loops and
shares no code with ``rigbench.benchmark``; only the Hungarian assignment is
delegated to scipy, and that in turn is checked against brute force.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from rigbench.benchmark import METRICS, accuracy, cd_b2b, cd_j2b, cd_j2j, f1, precision, recall, score_pair
from rigbench.errors import InvalidSkeletonError, NonFiniteError

# ------------------------------------------------------------------ reference


def ref_dist(a, b) -> float:
    return math.sqrt(sum((a[k] - b[k]) ** 2 for k in range(3)))


def ref_bone_points(joints, parents) -> list[list[float]]:
    """S(B) of protocol rignet, straight from the docs: n = round(len / 0.005), p + (c-p) i / n."""
    pts = []
    on_bone = set()
    for c, p in enumerate(parents):
        if p < 0:
            continue
        on_bone.update((c, p))
        a, b = list(joints[p]), list(joints[c])
        n = round(ref_dist(a, b) / 0.005)  # Python's round is half-to-even, like numpy's
        if n == 0:
            pts.append(a)
            continue
        for i in range(n + 1):
            pts.append([a[k] + (b[k] - a[k]) * i / n for k in range(3)])
    for j in range(len(joints)):  # a joint on no bone is a degenerate bone: itself
        if j not in on_bone:
            pts.append(list(joints[j]))
    return pts


def ref_dist_matrix(A, B) -> np.ndarray:
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    return np.sqrt(((A[:, None, :] - B[None, :, :]) ** 2).sum(axis=2))


def ref_mean_min(A, B) -> float:
    return float(ref_dist_matrix(A, B).min(axis=1).mean())


def ref_point_segment(x, a, b) -> float:
    u = [b[k] - a[k] for k in range(3)]
    uu = sum(v * v for v in u)
    t = 0.0 if uu == 0 else sum((x[k] - a[k]) * u[k] for k in range(3)) / uu
    t = min(1.0, max(0.0, t))
    return ref_dist(x, [a[k] + t * u[k] for k in range(3)])


def ref_segments(joints, parents):
    segs = [(joints[p], joints[c]) for c, p in enumerate(parents) if p >= 0]
    used = {c for c, p in enumerate(parents) if p >= 0} | {p for p in parents if p >= 0}
    return segs + [(joints[j], joints[j]) for j in range(len(joints)) if j not in used]


def ref_score(pj, pp, gj, gp, tau):
    pj, gj = [list(map(float, r)) for r in pj], [list(map(float, r)) for r in gj]
    if not pj:
        pj, pp, failed = [[0.0, 0.0, 0.0]], [-1], True
    else:
        failed = False
    d = [[ref_dist(p, g) for g in gj] for p in pj]
    prec = sum(1 for row in d if min(row) < tau) / len(pj)
    rec = sum(1 for j in range(len(gj)) if min(row[j] for row in d) < tau) / len(gj)
    f = 0.0 if prec + rec == 0 else 2 * prec * rec / (prec + rec)
    rows, cols = linear_sum_assignment(np.array(d))
    tp = sum(1 for r, c in zip(rows, cols) if d[r][c] < tau)
    acc = 2 * tp / (len(pj) + len(gj))
    if failed:
        prec = rec = f = acc = 0.0
    j2j = 0.5 * (sum(min(row) for row in d) / len(pj) + sum(min(row[j] for row in d) for j in range(len(gj))) / len(gj))
    sp, sg = ref_bone_points(pj, pp), ref_bone_points(gj, gp)
    j2b = 0.5 * (ref_mean_min(pj, sg) + ref_mean_min(gj, sp))
    b2b = 0.5 * (ref_mean_min(sp, sg) + ref_mean_min(sg, sp))
    segp, segg = ref_segments(pj, pp), ref_segments(gj, gp)
    j2b_exact = 0.5 * (
        sum(min(ref_point_segment(x, a, b) for a, b in segg) for x in pj) / len(pj)
        + sum(min(ref_point_segment(x, a, b) for a, b in segp) for x in gj) / len(gj)
    )
    return {"precision": prec, "recall": rec, "f1": f, "accuracy": acc,
            "cd_j2j": j2j, "cd_j2b": j2b, "cd_b2b": b2b, "cd_j2b_exact": j2b_exact}


def random_tree(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """A random recursive tree with bones of 0.005-0.15, inside [-0.5, 0.5], joints shuffled."""
    parents = np.array([-1] + [int(rng.integers(0, k)) for k in range(1, n)])
    joints = np.zeros((n, 3))
    joints[0] = rng.uniform(-0.4, 0.4, 3)
    for k in range(1, n):
        step = rng.normal(size=3)
        joints[k] = np.clip(joints[parents[k]] + step / np.linalg.norm(step) * rng.uniform(0.005, 0.15), -0.5, 0.5)
    perm = rng.permutation(n)  # the metrics must not need topological order
    inv = np.argsort(perm)
    new_parents = np.array([-1 if parents[perm[i]] < 0 else inv[parents[perm[i]]] for i in range(n)])
    return joints[perm], new_parents


def random_pair(rng: np.random.Generator):
    gj, gp = random_tree(rng, int(rng.integers(1, 81)))
    kind = rng.integers(3)
    if kind == 0:  # a noisy copy: the realistic case, many joints within tau
        pj = np.clip(gj + rng.normal(0, 0.008, gj.shape), -0.5, 0.5)
        pp = gp.copy()
        if len(pj) > 2 and rng.random() < 0.5:  # an exact duplicate joint
            pj = np.vstack([pj, pj[:1]])
            pp = np.append(pp, 0)
    else:
        pj, pp = random_tree(rng, int(rng.integers(1, 81)))
    return pj, pp, gj, gp


# ---------------------------------------------------------- random agreement


@pytest.mark.parametrize("seed", range(4))
def test_rignet_agrees_with_reference_on_random_pairs(seed):
    rng = np.random.default_rng(seed)
    for _ in range(50):  # 4 x 50 = 200 pairs
        pj, pp, gj, gp = random_pair(rng)
        tau = float(rng.choice([0.01, 0.02, 0.05]))
        ref = ref_score(pj, pp, gj, gp, tau)
        got = score_pair(pj, pp, gj, gp, taus=tau)
        for name in METRICS:
            assert got[name] == pytest.approx(ref[name], abs=1e-9), name
        exact = score_pair(pj, pp, gj, gp, taus=tau, protocol="exact")
        assert exact["cd_j2b"] == pytest.approx(ref["cd_j2b_exact"], abs=1e-9)
        for name in ("precision", "recall", "f1", "accuracy", "cd_j2j"):
            assert exact[name] == got[name]


def test_hungarian_is_the_min_total_distance_assignment():
    rng = np.random.default_rng(7)
    for _ in range(30):
        n_p, n_g = (int(n) for n in rng.integers(1, 6, size=2))
        pj = rng.uniform(-0.02, 0.02, (n_p, 3))
        gj = rng.uniform(-0.02, 0.02, (n_g, 3))
        d = ref_dist_matrix(pj, gj)
        small, large = (n_p, n_g) if n_p <= n_g else (n_g, n_p)
        dd = d if n_p <= n_g else d.T
        perms = itertools.permutations(range(large), small)
        best = min(perms, key=lambda perm: sum(dd[i, perm[i]] for i in range(small)))
        tp = sum(dd[i, best[i]] < 0.01 for i in range(small))
        assert accuracy(pj, gj, 0.01) == pytest.approx(2 * tp / (n_p + n_g))


# ------------------------------------------------------------ hand-computed

GT2 = np.array([[0.0, 0.0, 0.0], [0.0, 0.1, 0.0]]), np.array([-1, 0])


def test_two_joints_shifted_along_the_bone():
    # Pred is GT slid 0.0025 along its own line: half RigNet's sampling step.
    pj, pp = np.array([[0.0, 0.0025, 0.0], [0.0, 0.1025, 0.0]]), np.array([-1, 0])
    r = score_pair(pj, pp, *GT2, taus=0.01)
    assert (r["precision"], r["recall"], r["f1"], r["accuracy"]) == (1.0, 1.0, 1.0, 1.0)
    assert r["cd_j2j"] == pytest.approx(0.0025, abs=1e-12)
    # rignet: samples every 0.005 on both bones, offset by half a step, so
    # every joint and every sample is 0.0025 from the other set.
    assert r["cd_j2b"] == pytest.approx(0.0025, abs=1e-12)
    assert r["cd_b2b"] == pytest.approx(0.0025, abs=1e-12)
    e = score_pair(pj, pp, *GT2, taus=0.01, protocol="exact")
    # exact: one joint of each pair lies on the other bone, the other is 0.0025 past its end.
    assert e["cd_j2b"] == pytest.approx(0.00125, abs=1e-12)
    # exact: only the 0.0025 overhang is off the other bone: int_0^0.0025 s ds / 0.1.
    assert e["cd_b2b"] == pytest.approx(0.0025**2 / 2 / 0.1, abs=2e-6)


def test_two_joints_parallel_offset_both_protocols_agree():
    pj, pp = np.array([[0.004, 0.0, 0.0], [0.004, 0.1, 0.0]]), np.array([-1, 0])
    for protocol in ("rignet", "exact"):
        r = score_pair(pj, pp, *GT2, taus=(0.004, 0.005), protocol=protocol)
        np.testing.assert_array_equal(r["precision"], [0.0, 1.0])  # 0.004 is not < 0.004
        for name in ("cd_j2j", "cd_j2b", "cd_b2b"):
            assert r[name] == pytest.approx(0.004, abs=1e-12), (protocol, name)


CHAIN_GT = np.array([[0.0, 0.0, 0.0], [0.0, 0.05, 0.0], [0.0, 0.1, 0.0]]), np.array([-1, 0, 1])
# Two coincident joints (a zero-length bone) then one bone to 0.005 off the GT tip.
CHAIN_PRED = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.1, 0.005]]), np.array([-1, 0, 1])


def test_chain_with_a_duplicate_joint():
    r = score_pair(*CHAIN_PRED, *CHAIN_GT, taus=0.01)
    assert r["precision"] == 1.0  # both duplicates sit on g0
    assert r["recall"] == pytest.approx(2 / 3)  # g1 is 0.05 from everything
    assert r["f1"] == pytest.approx(0.8)
    assert r["accuracy"] == pytest.approx(4 / 6)  # the duplicate is matched to g1 (0.05): not a TP
    assert r["cd_j2j"] == pytest.approx(0.5 * (0.005 / 3 + 0.055 / 3), abs=1e-12)
    # rignet: pred samples are (0, 0.005 i, 0.00025 i), i = 0..20, plus the origin
    # (n = 0 for the zero-length bone); GT samples (0, 0.005 k, 0), 0.05 twice.
    assert r["cd_j2b"] == pytest.approx(0.5 * (0.005 / 3 + 0.0075 / 3), abs=1e-12)
    assert r["cd_b2b"] == pytest.approx(0.5 * (0.00025 * 210 / 22 + 0.00025 * 220 / 22), abs=1e-12)
    e = score_pair(*CHAIN_PRED, *CHAIN_GT, taus=0.01, protocol="exact")
    u = math.hypot(0.1, 0.005)  # the slanted bone's length
    assert e["cd_j2b"] == pytest.approx(0.5 * (0.005 / 3 + 0.00025 / u), abs=1e-12)
    # Pred arc -> GT: 0.005 s on average 0.0025; GT arc -> pred: y * 0.005 / u, on average 0.00025 / u.
    assert e["cd_b2b"] == pytest.approx(0.5 * (0.0025 + 0.00025 / u), abs=1e-12)


FORK_GT = np.array([[0.0, 0.0, 0.0], [0.0, 0.02, 0.0], [0.01, 0.0, 0.0]]), np.array([-1, 0, 0])
ONE_AT_ORIGIN = np.zeros((1, 3)), np.array([-1])


def test_fork_against_a_single_joint():
    r = score_pair(*ONE_AT_ORIGIN, *FORK_GT, taus=0.01)
    assert r["precision"] == 1.0
    assert r["recall"] == pytest.approx(1 / 3)  # g2 at exactly 0.01 does not count
    assert r["f1"] == pytest.approx(0.5)
    assert r["accuracy"] == pytest.approx(0.5)
    assert r["cd_j2j"] == pytest.approx(0.005, abs=1e-15)
    # The one-joint skeleton's bone set is the joint itself.
    assert r["cd_j2b"] == pytest.approx(0.005, abs=1e-15)
    # GT samples: 5 on the 0.02 bone (n = 4), 3 on the 0.01 bone (n = 2); sum of norms 0.065.
    assert r["cd_b2b"] == pytest.approx(0.5 * 0.065 / 8, abs=1e-15)
    e = score_pair(*ONE_AT_ORIGIN, *FORK_GT, taus=0.01, protocol="exact")
    assert e["cd_j2b"] == pytest.approx(0.005, abs=1e-15)
    # Arc-length mean of |x| over the fork: (0.02^2/2 + 0.01^2/2) / 0.03.
    assert e["cd_b2b"] == pytest.approx(0.5 * 0.00025 / 0.03, abs=1e-15)


@pytest.mark.parametrize("protocol", ["rignet", "exact"])
def test_empty_prediction_scores_as_a_joint_at_the_centre(protocol):
    empty = score_pair(np.zeros((0, 3)), np.zeros(0, dtype=int), *FORK_GT, taus=(0.01, 0.1), protocol=protocol)
    centre = score_pair(*ONE_AT_ORIGIN, *FORK_GT, taus=(0.01, 0.1), protocol=protocol)
    for name in ("precision", "recall", "f1", "accuracy"):
        np.testing.assert_array_equal(empty[name], [0.0, 0.0])
    for name in ("cd_j2j", "cd_j2b", "cd_b2b"):
        assert empty[name] == centre[name] > 0
    assert precision([], FORK_GT[0]) == recall([], FORK_GT[0]) == f1([], FORK_GT[0]) == accuracy([], FORK_GT[0]) == 0
    assert cd_j2j([], FORK_GT[0]) == centre["cd_j2j"]
    assert cd_b2b([], [], *FORK_GT, protocol=protocol) == centre["cd_b2b"]


def test_ties_at_exactly_tau_are_misses():
    gj = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]])
    pj = np.array([[0.0, 0.0, 0.01]])  # exactly 0.01 from g0
    taus = (0.01, float(np.nextafter(0.01, 1.0)))
    np.testing.assert_array_equal(precision(pj, gj, taus), [0.0, 1.0])
    np.testing.assert_array_equal(recall(pj, gj, taus), [0.0, 0.5])
    np.testing.assert_allclose(accuracy(pj, gj, taus), [0.0, 2 / 3])


def test_duplicates_count_once_in_accuracy_but_every_time_in_precision():
    gj = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    pj = np.zeros((3, 3))
    assert precision(pj, gj) == 1.0
    assert recall(pj, gj) == 0.5
    assert f1(pj, gj) == pytest.approx(2 / 3)
    assert accuracy(pj, gj) == pytest.approx(2 * 1 / 5)


def test_identical_skeletons_score_perfectly():
    rng = np.random.default_rng(3)
    gj, gp = random_tree(rng, 40)
    for protocol in ("rignet", "exact"):
        r = score_pair(gj, gp, gj, gp, protocol=protocol)
        assert r["f1"][0] == r["accuracy"][0] == 1.0
        assert r["cd_j2j"] == 0.0
        # Not exactly 0: a bone's last sample p + ((c - p) / n) n (and a
        # quadrature node's distance to its own segment) is off by an ulp.
        assert r["cd_j2b"] < 1e-15 and r["cd_b2b"] < 1e-15


# ------------------------------------------------------------ API contract


def test_higher_is_better_flags():
    flags = {name: spec.higher_is_better for name, spec in METRICS.items()}
    assert flags == {"precision": True, "recall": True, "f1": True, "accuracy": True,
                     "cd_j2j": False, "cd_j2b": False, "cd_b2b": False}
    assert {n for n, s in METRICS.items() if s.per_tau} == {"precision", "recall", "f1", "accuracy"}
    for spec in METRICS.values():
        assert spec.fn.__doc__ and ("Higher is better" in spec.fn.__doc__) == spec.higher_is_better


def test_standalone_functions_equal_score_pair():
    rng = np.random.default_rng(11)
    pj, pp, gj, gp = random_pair(rng)
    taus = np.array([0.005, 0.01, 0.05])
    for protocol in ("rignet", "exact"):
        r = score_pair(pj, pp, gj, gp, taus=taus, protocol=protocol)
        for name in ("precision", "recall", "f1", "accuracy"):
            np.testing.assert_array_equal(METRICS[name].fn(pj, gj, taus), r[name])
        assert cd_j2j(pj, gj) == r["cd_j2j"]
        assert cd_j2b(pj, pp, gj, gp, protocol=protocol) == r["cd_j2b"]
        assert cd_b2b(pj, pp, gj, gp, protocol=protocol) == r["cd_b2b"]


def test_scalar_tau_gives_floats_and_a_sequence_gives_arrays():
    r = score_pair(*CHAIN_PRED, *CHAIN_GT, taus=0.01)
    assert isinstance(r["precision"], float)
    r = score_pair(*CHAIN_PRED, *CHAIN_GT)
    assert r["precision"].shape == (1,)
    assert list(r) == list(METRICS)
    curve = recall(*[CHAIN_PRED[0]], CHAIN_GT[0], np.linspace(0.001, 0.1, 50))
    assert curve.shape == (50,) and (np.diff(curve) >= 0).all() and curve[-1] == 1.0


def test_bad_inputs_raise_typed_errors():
    gj, gp = CHAIN_GT
    with pytest.raises(NonFiniteError, match="joint 1"):
        score_pair([[0, 0, 0], [np.nan, 0, 0]], [-1, 0], gj, gp)
    with pytest.raises(InvalidSkeletonError, match="parent 5"):
        score_pair([[0, 0, 0], [0, 0.1, 0]], [-1, 5], gj, gp)
    with pytest.raises(InvalidSkeletonError, match="parent 1"):
        score_pair([[0, 0, 0], [0, 0.1, 0]], [-1, 1], gj, gp)  # its own parent
    with pytest.raises(InvalidSkeletonError, match=r"shape \(J, 3\)"):
        score_pair([[0, 0]], [-1], gj, gp)
    with pytest.raises(InvalidSkeletonError, match="integers"):
        score_pair([[0, 0, 0]], [-1.0], gj, gp)
    with pytest.raises(InvalidSkeletonError, match="no joints"):
        score_pair([[0, 0, 0]], [-1], np.zeros((0, 3)), [])
    with pytest.raises(ValueError, match="protocol"):
        score_pair(gj, gp, gj, gp, protocol="nope")
    with pytest.raises(ValueError, match="tau"):
        score_pair(gj, gp, gj, gp, taus=(0.01, -1.0))
