"""The closed-form, pruned nearest-bone distances (``nearest``) against brute force.

Protocols ``exact`` and ``unirig`` find each point's nearest bone without a
KD-tree, trying only the bones their bounds allow. Here their chamfers are
compared with plain dense references (every point against every bone's
segment or every sample) on skeletons where pruning matters (noisy copies of
a ground truth, as predictions are) and on the awkward cases: forests, joints
on no bone, coincident joints, zero-length bones, joints with several parents,
blocks smaller than a skeleton, and a skeleton scored against itself.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from rigbench.benchmark import nearest
from rigbench.benchmark.bones import sample_segments_midpoint, sample_segments_unirig, segments_of_pairs
from rigbench.benchmark.metrics import score_bones


def _dense_segment_distances(points, heads, tails):
    """(N,) min over every segment of |x - a - clip((x - a).u / |u|^2, 0, 1) u|, one (N, B, 3) array."""
    u = tails - heads
    w = points[:, None, :] - heads[None, :, :]
    uu = (u * u).sum(1)
    t = np.clip(np.divide((w * u).sum(2), uu, out=np.zeros((len(points), len(u))), where=uu > 0), 0, 1)
    r = w - t[:, :, None] * u[None, :, :]
    return np.sqrt((r * r).sum(2)).min(1)


def _ref_exact(pj, pb, gj, gb):
    hp, tp = segments_of_pairs(pj, pb)
    hg, tg = segments_of_pairs(gj, gb)
    (qp, wp), (qg, wg) = sample_segments_midpoint(hp, tp), sample_segments_midpoint(hg, tg)
    j2b = 0.5 * (_dense_segment_distances(pj, hg, tg).mean() + _dense_segment_distances(gj, hp, tp).mean())
    b2b = 0.5 * (np.average(_dense_segment_distances(qp, hg, tg), weights=wp)
                 + np.average(_dense_segment_distances(qg, hp, tp), weights=wg))
    return j2b, b2b


def _ref_unirig(pj, pb, gj, gb):
    sp = sample_segments_unirig(*segments_of_pairs(pj, pb, lone=False))
    sg = sample_segments_unirig(*segments_of_pairs(gj, gb, lone=False))
    j2b = 0.5 * (cdist(pj, sg).min(1).mean() + cdist(gj, sp).min(1).mean())
    d = cdist(sp, sg)
    return j2b, 0.5 * (d.min(1).mean() + d.min(0).mean())


REFERENCES = {"exact": _ref_exact, "unirig": _ref_unirig}


def _tree(rng, n, step=(0.01, 0.12)):
    """A chain-heavy random tree in the unit box, like bench/bench_score.py's ground truths."""
    parents = np.full(n, -1)
    joints = np.zeros((n, 3))
    for k in range(1, n):
        parents[k] = k - 1 if rng.random() < 0.7 else int(rng.integers(0, k))
        d = rng.normal(size=3)
        joints[k] = np.clip(joints[parents[k]] + d / np.linalg.norm(d) * rng.uniform(*step), -0.5, 0.5)
    return joints, parents


def _pairs(parents):
    child = np.flatnonzero(parents >= 0)
    return np.stack([parents[child], child], 1)


def _check(pj, pb, gj, gb, protocol):
    got = score_bones(pj, pb, gj, gb, protocol=protocol)
    want = REFERENCES[protocol](pj, pb, gj, gb)
    assert got["cd_j2b"] == pytest.approx(want[0], abs=1e-9)
    assert got["cd_b2b"] == pytest.approx(want[1], abs=1e-9)


@pytest.mark.parametrize("protocol", ["exact", "unirig"])
def test_noisy_predictions_equal_brute_force(protocol):
    rng = np.random.default_rng(7)
    for _ in range(12):
        gj, gp = _tree(rng, int(rng.integers(20, 90)))
        pj = gj + rng.normal(0, rng.choice([0.001, 0.01, 0.05]), gj.shape)
        _check(pj, _pairs(gp), gj, _pairs(gp), protocol)


@pytest.mark.parametrize("protocol", ["exact", "unirig"])
def test_awkward_skeletons_equal_brute_force(protocol):
    rng = np.random.default_rng(3)
    gj, gp = _tree(rng, 40)
    gb = _pairs(gp)
    # a forest with a joint on no bone, coincident joints and a zero-length bone
    pj, pp = _tree(rng, 30)
    pp[[10, 20]] = -1
    pp[25] = -1
    pp[[26, 27, 28, 29]] = [24, 24, 25, 12]
    pj[24] = pj[23]
    pj[26] = pj[24]
    pb = _pairs(pp)
    pb = pb[~np.isin(pb[:, 1], [25])]  # joint 25 only a parent's child no more: on one bone as a parent
    _check(pj, pb, gj, gb, protocol)
    # joints with several parents (the peers' form after their preprocessing), a duplicate bone
    extra = np.array([[3, 5], [7, 5], [1, 2], [1, 2]])
    _check(pj, np.vstack([pb, extra]), gj, gb, protocol)
    # very long and very short bones mixed; everything far apart
    lj, lp = _tree(rng, 25, step=(0.0001, 0.9))
    _check(lj, _pairs(lp), gj, gb, protocol)
    _check(gj + 2.0, gb, gj, gb, protocol)


@pytest.mark.parametrize("protocol", ["exact", "unirig"])
def test_small_blocks_and_chunks_give_the_same_values(protocol, monkeypatch):
    rng = np.random.default_rng(11)
    gj, gp = _tree(rng, 60)
    pj = gj + rng.normal(0, 0.01, gj.shape)
    want = score_bones(pj, _pairs(gp), gj, _pairs(gp), protocol=protocol)
    monkeypatch.setattr(nearest, "PAIRS", 7)
    monkeypatch.setattr(nearest, "CHUNK", 3)
    got = score_bones(pj, _pairs(gp), gj, _pairs(gp), protocol=protocol)
    assert got["cd_j2b"] == pytest.approx(want["cd_j2b"], abs=1e-12)
    assert got["cd_b2b"] == pytest.approx(want["cd_b2b"], abs=1e-12)


@pytest.mark.parametrize("protocol", ["exact", "unirig"])
def test_a_skeleton_against_itself_is_zero_where_its_samples_are(protocol):
    rng = np.random.default_rng(5)
    gj, gp = _tree(rng, 50)
    got = score_bones(gj, _pairs(gp), gj, _pairs(gp), protocol=protocol)
    if protocol == "exact":  # a node's projection on its own bone rounds (as before: ~1e-17)
        assert got["cd_j2b"] < 1e-15 and got["cd_b2b"] < 1e-15
    else:  # UniRig's samples are recomputed as UniRig computes them: exactly 0
        assert got["cd_b2b"] == 0.0
        # only the root is no sample: 1/100 of its first bone from the nearest one
        assert got["cd_j2b"] == pytest.approx(_ref_unirig(gj, _pairs(gp), gj, _pairs(gp))[0], abs=1e-15)
