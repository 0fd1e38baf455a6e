"""Bone geometry: RigNet sampling (rounding, bit-identity), quadrature, segment distances."""

from __future__ import annotations

import numpy as np
import pytest

from rigbench.benchmark.bones import (
    EXACT_STEP,
    bone_segments,
    min_dist_points_to_segments,
    sample_bones_midpoint,
    sample_bones_rignet,
)


def bone(length: float):
    return np.array([[0.0, 0.0, 0.0], [length, 0.0, 0.0]]), np.array([-1, 0])


@pytest.mark.parametrize(
    ("length", "n_points"),
    [
        (0.0025, 1),  # 0.5 -> 0 (half-to-even; half-up would give 2 points)
        (0.0075, 3),  # 1.5 -> 2
        (0.0125, 3),  # 2.5 -> 2 (half-up would give 4)
        (0.0225, 5),  # 4.5 -> 4
        (0.0124, 3),
        (0.0126, 4),
        (0.1, 21),
    ],
)
def test_rignet_sample_count_rounds_half_to_even(length, n_points):
    pts = sample_bones_rignet(*bone(length))
    assert len(pts) == n_points
    np.testing.assert_array_equal(pts[0], [0, 0, 0])
    if n_points > 1:
        assert pts[-1][0] == pytest.approx(length, abs=1e-15)


def test_the_rounding_cases_are_exact_ties_in_float64():
    assert [x / 0.005 for x in (0.0025, 0.0075, 0.0125, 0.0225)] == [0.5, 1.5, 2.5, 4.5]


def test_rignet_samples_are_bit_identical_to_the_peers_arithmetic():
    # The peers compute unit = (c - p) / (n + 1e-30) and then p + unit * i.
    rng = np.random.default_rng(0)
    joints = rng.uniform(-0.5, 0.5, (30, 3))
    parents = np.array([-1] + [int(rng.integers(0, k)) for k in range(1, 30)])
    got = sample_bones_rignet(joints, parents)
    expected = []
    for c in range(1, 30):
        p_pos, c_pos = joints[parents[c]], joints[c]
        n = np.round(np.sqrt(np.sum((p_pos - c_pos) ** 2)) / 0.005)
        unit = (c_pos - p_pos) / (n + 1e-30)
        expected.extend(p_pos + unit * i for i in np.arange(n + 1))
    np.testing.assert_array_equal(got, np.array(expected))


def test_a_joint_on_no_bone_is_a_degenerate_bone():
    joints = np.array([[0.1, 0.2, 0.3]])
    heads, tails = bone_segments(joints, np.array([-1]))
    np.testing.assert_array_equal(heads, joints)
    np.testing.assert_array_equal(tails, joints)
    np.testing.assert_array_equal(sample_bones_rignet(joints, np.array([-1])), joints)
    # A forest: the isolated root 2 is kept, the roots with children add nothing.
    joints = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.3, 0.3, 0.3]])
    pts = sample_bones_rignet(joints, np.array([-1, 0, -1]))
    assert len(pts) == 3 + 1
    np.testing.assert_array_equal(pts[-1], joints[2])


def test_midpoint_nodes_and_weights():
    pts, w = sample_bones_midpoint(*bone(0.0035), step=0.001)
    np.testing.assert_allclose(pts[:, 0], (np.arange(4) + 0.5) * 0.0035 / 4)
    np.testing.assert_allclose(w, 0.0035 / 4)
    pts, w = sample_bones_midpoint(np.zeros((2, 3)), np.array([-1, 0]))
    np.testing.assert_array_equal(pts, np.zeros((1, 3)))
    np.testing.assert_array_equal(w, [1.0])  # zero total length: plain mean over the points


def direct_min_dist(x, a, b):
    u = b - a
    uu = np.sum(u * u, axis=1)
    w = x[:, None, :] - a[None, :, :]
    t = np.clip(np.divide(np.sum(w * u, axis=2), uu, out=np.zeros(w.shape[:2]), where=uu > 0), 0, 1)
    r = w - t[..., None] * u
    return np.sqrt(np.sum(r * r, axis=2).min(axis=1))


def test_segment_distance_matches_the_direct_formula():
    rng = np.random.default_rng(1)
    a = rng.uniform(-0.5, 0.5, (70, 3))
    b = a + rng.normal(0, 0.05, (70, 3))
    b[:5] = a[:5]  # degenerate segments
    x = np.concatenate([rng.uniform(-0.5, 0.5, (1000, 3)), a, b, 0.5 * (a + b)])
    got = min_dist_points_to_segments(x, a, b)
    np.testing.assert_allclose(got, direct_min_dist(x, a, b), rtol=0, atol=1e-15)
    assert got[1000:].max() < 1e-15  # points on the segments


def test_exact_b2b_quadrature_error_is_below_1e_6():
    rng = np.random.default_rng(2)

    def chamfer(pj, pp, gj, gp, step):
        hp, tp = bone_segments(pj, pp)
        hg, tg = bone_segments(gj, gp)
        qp, wp = sample_bones_midpoint(pj, pp, step)
        qg, wg = sample_bones_midpoint(gj, gp, step)
        return 0.5 * (np.average(min_dist_points_to_segments(qp, hg, tg), weights=wp)
                      + np.average(min_dist_points_to_segments(qg, hp, tp), weights=wg))

    for _ in range(4):
        n = int(rng.integers(10, 40))
        parents = np.array([-1] + [int(rng.integers(0, k)) for k in range(1, n)])
        gj = np.cumsum(rng.normal(0, 0.04, (n, 3)), axis=0).clip(-0.5, 0.5)
        pj = gj + rng.normal(0, 0.01, gj.shape)
        fine = chamfer(pj, parents, gj, parents, 2e-5)
        assert abs(chamfer(pj, parents, gj, parents, EXACT_STEP) - fine) < 1e-6
