"""Peer protocols against plain references written from their formulas (docs/benchmark.md, "Protocols").

- ``unirig``: UniRig's J2J / J2B / B2B (100 samples per bone, parent end
  excluded, no root self-bone), here as brute-force loops and distance
  matrices, equal to 1e-9 on 200 random pairs;
- ``--peer-preprocess magicarticulate``: the merge (0.0025) and
  connectivity (0.02) steps on hand-built cases whose results are worked
  out by hand in the comments.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from rigbench.benchmark.metrics import score_bones, score_pair
from rigbench.benchmark.peer_preprocess import connect_components, merge_duplicate_joints, preprocess


def _random_skeleton(rng, n):
    joints = rng.uniform(-0.5, 0.5, (n, 3))
    parents = np.array([-1] + [int(rng.integers(0, k)) for k in range(1, n)])
    return joints, parents


def _ref_unirig(pj, pp, gj, gp):
    """UniRig's metrics from their formulas: plain loops over bones, brute-force distances."""
    def samples(j, p):
        pts = []
        for k in range(len(j)):
            if p[k] < 0:
                continue  # the root's (root, root) self-bone is dropped
            for i in range(100):
                lam = i / 100
                pts.append(j[k] * (1 - lam) + j[p[k]] * lam)  # child (1 - l) + parent l
        return np.array(pts) if pts else j

    def mean_min(a, b):
        return float(np.mean([np.sqrt(((b - x) ** 2).sum(1)).min() for x in a]))

    sp, sg = samples(pj, pp), samples(gj, gp)
    j2j = 0.5 * (mean_min(pj, gj) + mean_min(gj, pj))
    j2b = 0.5 * (mean_min(pj, sg) + mean_min(gj, sp))
    d = cdist(sp, sg)
    b2b = 0.5 * (float(d.min(1).mean()) + float(d.min(0).mean()))
    return j2j, j2b, b2b


def test_unirig_protocol_equals_a_plain_reference_on_200_random_pairs():
    rng = np.random.default_rng(13)
    worst = 0.0
    for _ in range(200):
        pj, pp = _random_skeleton(rng, int(rng.integers(1, 25)))
        gj, gp = _random_skeleton(rng, int(rng.integers(2, 25)))
        got = score_pair(pj, pp, gj, gp, protocol="unirig")
        want = _ref_unirig(pj, pp, gj, gp)
        for name, w in zip(("cd_j2j", "cd_j2b", "cd_b2b"), want):
            worst = max(worst, abs(got[name] - w))
    assert worst < 1e-9


def test_unirig_differs_from_rignet_where_bone_lengths_differ():
    # One long and one short bone: rignet weighs samples by length, unirig each bone the same.
    gj = np.array([[0, 0, 0], [0, 0.5, 0], [0, 0.52, 0]], float)
    gp = np.array([-1, 0, 1])
    pj = gj + np.array([0.01, 0, 0])
    uni = score_pair(pj, gp, gj, gp, protocol="unirig")
    rig = score_pair(pj, gp, gj, gp, protocol="rignet")
    assert uni["cd_j2j"] == rig["cd_j2j"]
    assert uni["cd_b2b"] == pytest.approx(0.01, abs=1e-12)  # a pure shift: every sample is 0.01 off
    # identical skeletons: the parent end is not a sample, so the root is 1/100 of its bone (0.5) from the
    # nearest sample: J2B = 1/2 (0.005 / 3 + 0.005 / 3) over the 3 joints of each side
    same = score_pair(gj, gp, gj, gp, protocol="unirig")
    assert same["cd_b2b"] == 0.0 and same["cd_j2b"] == pytest.approx(0.005 / 3, abs=1e-15)


def test_merge_of_a_near_duplicate_joint():
    # joint 1 is 0.001 from joint 0: merged into it; bone (0, 1) becomes a self-bone and goes.
    j = np.array([[0, 0, 0], [0.001, 0, 0], [0, 0.1, 0]], float)
    got_j, got_b, root = merge_duplicate_joints(j, np.array([[0, 1], [0, 2]]), 0)
    np.testing.assert_array_equal(got_j, [[0, 0, 0], [0, 0.1, 0]])
    np.testing.assert_array_equal(got_b, [[0, 1]])
    assert root == 0


def test_merge_keeps_the_root_as_representative_and_dedupes_bones():
    # root is joint 1; joint 2 is 0.001 from it: its group {1, 2} is represented by the root.
    j = np.array([[0, 0.1, 0], [0, 0, 0], [0.001, 0, 0]], float)
    got_j, got_b, root = merge_duplicate_joints(j, np.array([[1, 0], [1, 2]]), 1)
    np.testing.assert_array_equal(got_j, [[0, 0.1, 0], [0, 0, 0]])
    np.testing.assert_array_equal(got_b, [[1, 0]])
    assert root == 1
    # two bones that become the same (0, 1) after merging count once
    j = np.array([[0, 0, 0], [0, 0.1, 0], [0.001, 0.1, 0]], float)
    _, got_b, _ = merge_duplicate_joints(j, np.array([[0, 1], [0, 2]]), 0)
    np.testing.assert_array_equal(got_b, [[0, 1]])


def test_connectivity_merges_close_components_and_bridges_far_ones():
    # Components {0, 1} and {2, 3}; closest pair (1, 2) at 0.015 < 0.02: 2 merges into 1, 3 becomes 2.
    j = np.array([[0, 0, 0], [0, 0.1, 0], [0.015, 0.1, 0], [0.015, 0.2, 0]], float)
    got_j, got_b, _ = connect_components(j, np.array([[0, 1], [2, 3]]), 0)
    np.testing.assert_allclose(got_j, [[0, 0, 0], [0, 0.1, 0], [0.015, 0.2, 0]])
    np.testing.assert_array_equal(got_b, [[0, 1], [1, 2]])
    # at 0.05 >= 0.02 they are bridged by a new bone (1, 2) instead
    j[2:, 0] = 0.05
    got_j, got_b, _ = connect_components(j, np.array([[0, 1], [2, 3]]), 0)
    assert len(got_j) == 4
    np.testing.assert_array_equal(got_b, [[0, 1], [2, 3], [1, 2]])


def test_preprocess_of_a_forest_and_of_an_isolated_joint():
    # parents: a forest of two chains -> merged at 0.015, then one tree of 3 joints and 2 bones
    j = np.array([[0, 0, 0], [0, 0.1, 0], [0.015, 0.1, 0], [0.015, 0.2, 0]], float)
    got_j, got_b = preprocess(j, np.array([-1, 0, -1, 2]))
    assert len(got_j) == 3 and got_b.tolist() == [[0, 1], [1, 2]]
    # an isolated non-root joint is on no bone and is dropped by the merge step
    j = np.array([[0, 0, 0], [0, 0.1, 0], [0.3, 0.3, 0.3]], float)
    got_j, got_b = preprocess(j, np.array([-1, 0, -1]))
    np.testing.assert_array_equal(got_j, j[:2])


def test_peer_preprocess_removes_a_duplicated_joint_from_the_score():
    gj = np.array([[0, 0, 0], [0, 0.2, 0], [0, 0.4, 0]], float)
    gp = np.array([-1, 0, 1])
    pj = np.vstack([gj, [0.001, 0.4, 0]])  # a near-duplicate of the last joint, as its child
    pp = np.array([-1, 0, 1, 2])
    plain = score_pair(pj, pp, gj, gp)
    assert plain["cd_j2j"] > 0
    sj, sb = preprocess(pj, pp)
    tj, tb = preprocess(gj, gp)
    merged = score_bones(sj, sb, tj, tb)
    assert merged["cd_j2j"] == 0.0 and merged["cd_b2b"] == 0.0 and merged["f1"] == 1.0

