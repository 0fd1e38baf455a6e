"""Retrieval and centroid baselines: descriptors, box fitting, and the written predictions."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rigbench.benchmark.baselines import (
    D2_BINS,
    centroid_skeleton,
    d2_histogram,
    fit_to_box,
    nearest,
    run_centroid,
    run_retrieval,
    shape_descriptor,
)
from rigbench.benchmark.scoring import read_ground_truth
from rigbench.cli import main
from rigbench.errors import RigbenchError


def test_d2_histogram_is_a_seeded_distribution_that_tells_shapes_apart():
    rng = np.random.default_rng(0)
    ball = rng.normal(size=(2000, 3))
    ball = 0.5 * ball / np.linalg.norm(ball, axis=1, keepdims=True)  # sphere of diameter 1
    rod = np.column_stack([rng.uniform(-0.5, 0.5, 2000), np.zeros(2000), np.zeros(2000)])
    h = d2_histogram(ball)
    assert h.shape == (D2_BINS,) and h.sum() == pytest.approx(1.0)
    np.testing.assert_array_equal(h, d2_histogram(ball))
    # Rod: distances of two uniform points on [0, 1] have density 2(1 - d): the first bin holds most.
    r = d2_histogram(rod)
    assert r[0] > r[5] > r[9] and r[10:].sum() == 0  # nothing beyond length 1 (bin edge 10/16*sqrt(3) > 1)
    assert np.abs(h - r).sum() > 0.5
    assert d2_histogram(np.zeros((1, 3))).sum() == 0


def test_shape_descriptor_starts_with_the_box_extents():
    d = shape_descriptor(np.zeros((10, 3)), [-0.1, -0.5, -0.2], [0.1, 0.5, 0.2])
    np.testing.assert_allclose(d[:3], [0.2, 1.0, 0.4])
    assert d.shape == (3 + D2_BINS,)


def test_fit_to_box_maps_corners_to_corners():
    src_lo, src_hi = np.array([-0.5, -0.25, 0.0]), np.array([0.5, 0.25, 0.0])  # flat in z
    dst_lo, dst_hi = np.array([-0.2, -0.5, -0.1]), np.array([0.2, 0.5, 0.3])
    pts = np.array([src_lo, src_hi, [0.0, 0.0, 0.0], [0.25, 0.0, 0.0]])
    got = fit_to_box(pts, src_lo, src_hi, dst_lo, dst_hi)
    np.testing.assert_allclose(got[0], [-0.2, -0.5, 0.1])  # z: translated to the centre, not stretched
    np.testing.assert_allclose(got[1], [0.2, 0.5, 0.1])
    np.testing.assert_allclose(got[2], [0.0, 0.0, 0.1])
    np.testing.assert_allclose(got[3], [0.1, 0.0, 0.1])


def test_nearest_and_centroid():
    train = np.array([[0.0, 0.0], [1.0, 1.0], [5.0, 5.0]])
    np.testing.assert_array_equal(nearest(train, np.array([[0.9, 1.2], [4.0, 4.0], [-1.0, 0.0]])), [1, 2, 0])
    j, p = centroid_skeleton([-0.5, -0.2, 0.0], [0.5, 0.4, 0.2])
    np.testing.assert_allclose(j, [[0.0, 0.1, 0.1]])
    np.testing.assert_array_equal(p, [-1])


def test_run_retrieval_picks_the_like_shaped_training_skeleton(tmp_path, small_gt):
    n = run_retrieval(small_gt, tmp_path / "p")
    assert n == 4
    train = read_ground_truth(small_gt, "train")
    c = json.loads((tmp_path / "p" / ("c" * 8 + ".json")).read_text())
    a = json.loads((tmp_path / "p" / ("a" * 8 + ".json")).read_text())
    # "c" has t2's box (1, 0.4, 0.6), "a" t1's (0.5, 1, 0.3): same boxes, so the joints are copied.
    np.testing.assert_allclose(c["joints"], train.joints[1], atol=1e-6)
    assert c["parents"] == train.parents[1].tolist()
    np.testing.assert_allclose(a["joints"], train.joints[0], atol=1e-6)


def test_run_centroid_writes_one_joint_at_the_box_centre(tmp_path, small_gt):
    assert run_centroid(small_gt, tmp_path / "c") == 4
    got = json.loads((tmp_path / "c" / ("b" * 8 + ".json")).read_text())
    assert got == {"joints": [[0.0, 0.0, 0.0]], "parents": [-1]}


def test_baseline_commands_then_score(tmp_path, small_gt, capsys):
    for kind in ("retrieval", "centroid"):
        assert main(["baseline", kind, str(small_gt), "--out", str(tmp_path / kind)]) == 0
        assert main(["score", str(tmp_path / kind), "--gt", str(small_gt),
                     "--out", str(tmp_path / f"{kind}.parquet"), "--bootstrap", "20"]) == 0
    out = capsys.readouterr().out
    assert "wrote 4 retrieval predictions" in out and "4 valid, 0 failed" in out
    summary = json.loads((tmp_path / "centroid.summary.json").read_text())
    assert summary["metrics"]["f1@0.01"]["mean"] < 0.3
    assert main(["baseline", "retrieval", str(small_gt), "--out", str(tmp_path / "x"), "--train-split", "val"]) == 1


def test_retrieval_needs_training_rows(tmp_path, small_gt):
    with pytest.raises(RigbenchError, match="no 'nope' split"):
        run_retrieval(small_gt, tmp_path / "p", train_split="nope")
