"""Scoring against a split, aggregation, and the score / compare commands."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rigbench.benchmark.aggregate import bootstrap_means, compare_results, paired_difference, summarize
from rigbench.benchmark.hub.predictions import PredictionSet, read_predictions, validate_skeleton
from rigbench.benchmark.metrics import score_pair
from rigbench.benchmark.scoring import (
    joint_bin,
    metric_columns,
    read_ground_truth,
    read_results,
    results_meta,
    score_predictions,
    write_results,
)
from rigbench.cli import main
from rigbench.errors import RigbenchError

from .conftest import chain


def _preds(gt, shift=0.0, frame="normalized", only=None) -> PredictionSet:
    out = PredictionSet()
    for i, k in enumerate(gt.asset_ids):
        if only is not None and k not in only:
            continue
        j = gt.joints[i] + shift
        if frame == "original":
            j = j * gt.scale[i] + gt.center[i]
        out.by_id[k] = validate_skeleton(k, k, j, gt.parents[i])
    return out


def _write_json(folder: Path, asset_id: str, joints, parents) -> None:
    (folder / f"{asset_id}.json").write_text(json.dumps({"joints": np.asarray(joints).tolist(),
                                                        "parents": np.asarray(parents).tolist()}))


def test_joint_bins_match_the_split_labels():
    assert [joint_bin(n) for n in (4, 5, 49, 50, 149, 150, 900)] == [
        "<5", "5-49", "5-49", "50-149", "50-149", "150+", "150+"]


def test_read_ground_truth(small_gt):
    gt = read_ground_truth(small_gt, "test")
    assert gt.asset_ids == ["a" * 8, "b" * 8, "c" * 8, "d" * 8]
    assert [len(j) for j in gt.joints] == [6, 8, 10, 60]
    np.testing.assert_allclose(gt.joints[0], chain(6)[0], atol=1e-7)  # float32 storage
    np.testing.assert_allclose(gt.center[1], [1, 2, 3])
    assert gt.scale[1] == 2.0
    assert len(read_ground_truth(small_gt, "train")) == 2


def test_ground_truth_errors_name_what_is_missing(tmp_path, small_gt):
    (tmp_path / "nothing").mkdir()
    with pytest.raises(RigbenchError, match=r"no index\.json"):
        read_ground_truth(tmp_path / "nothing")
    with pytest.raises(RigbenchError, match="no 'val' split shards"):
        read_ground_truth(small_gt, "val")
    (small_gt / "splits" / "index.json").unlink()
    with pytest.raises(RigbenchError, match="rigbench split"):
        read_ground_truth(small_gt, "test")


def test_perfect_predictions_score_perfectly(small_gt):
    gt = read_ground_truth(small_gt)
    table = score_predictions(gt, _preds(gt), taus=[0.01, 0.02])
    assert table.column("ok").to_pylist() == [True] * 4
    for c in ("f1@0.01", "f1@0.02", "accuracy@0.01", "precision@0.02"):
        assert table.column(c).to_pylist() == [1.0] * 4
    for c in ("cd_j2j", "cd_j2b", "cd_b2b"):
        np.testing.assert_allclose(table.column(c).to_numpy(), 0.0, atol=1e-7)
    assert table.column("joint_bin").to_pylist() == ["5-49", "5-49", "5-49", "50-149"]
    assert table.column("n_pred_joints").to_pylist() == [6, 8, 10, 60]


def test_original_frame_maps_by_the_gt_normalization(small_gt):
    gt = read_ground_truth(small_gt)
    a = score_predictions(gt, _preds(gt, shift=0.004), frame="normalized")
    b = score_predictions(gt, _preds(gt, shift=0.004, frame="original"), frame="original")
    for c in metric_columns((0.01,)):
        np.testing.assert_allclose(a.column(c).to_numpy(), b.column(c).to_numpy(), atol=1e-9)
    # Unmapped, the asset with center (1, 2, 3) and scale 2 would land far away.
    c = score_predictions(gt, _preds(gt, shift=0.004, frame="original"), frame="normalized")
    assert c.column("f1@0.01")[1].as_py() == 0.0 and a.column("f1@0.01")[1].as_py() == 1.0


def test_failures_are_penalised_as_an_empty_prediction(small_gt):
    gt = read_ground_truth(small_gt)
    table = score_predictions(gt, _preds(gt, only={"b" * 8}))
    rows = table.to_pylist()
    a = rows[0]
    assert a["ok"] is False and a["failure"] == "missing_prediction"
    assert a["f1@0.01"] == a["precision@0.01"] == a["recall@0.01"] == a["accuracy@0.01"] == 0.0
    # Chain of 6 joints at y = 0, 0.02, ..., 0.1 vs one joint at the origin:
    # J2J = (0 + mean(0, .02, .04, .06, .08, .1)) / 2 = 0.025.
    assert a["cd_j2j"] == pytest.approx(0.025, abs=1e-7)
    empty = score_pair(np.zeros((0, 3)), np.zeros(0, int), gt.joints[3], gt.parents[3])
    assert rows[3]["cd_b2b"] == pytest.approx(empty["cd_b2b"])
    assert rows[1]["ok"] and rows[1]["f1@0.01"] == 1.0
    assert a["pred_joints"] is None


def test_unknown_ids_are_listed_not_scored(small_gt):
    gt = read_ground_truth(small_gt)
    preds = _preds(gt)
    preds.by_id["zzz"] = validate_skeleton("zzz", "zzz", [[0, 0, 0]], [-1])
    preds.by_id["t1t1t1t1"] = validate_skeleton("t1t1t1t1", "x", [[0, 0, 0]], [-1])  # a train asset
    table = score_predictions(gt, preds)
    assert table.num_rows == 4
    assert results_meta(table).unknown_ids == ("t1t1t1t1", "zzz")


def test_results_round_trip(tmp_path, small_gt):
    gt = read_ground_truth(small_gt)
    table = score_predictions(gt, _preds(gt), taus=(0.01, 0.05), protocol="exact", method="m")
    path = write_results(table, tmp_path / "r" / "res.parquet")
    back, meta = read_results(path)
    assert back.equals(table)
    assert (meta.method, meta.protocol, meta.taus, meta.split) == ("m", "exact", (0.01, 0.05), "test")
    with pytest.raises(RigbenchError, match="not a rigbench results"):
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.table({"x": [1]}), tmp_path / "other.parquet")
        read_results(tmp_path / "other.parquet")


def test_bad_options_are_errors(small_gt):
    gt = read_ground_truth(small_gt)
    for kw in ({"protocol": "fast"}, {"frame": "world"}, {"taus": [0.0]}, {"taus": [0.01, 0.01]}):
        with pytest.raises(RigbenchError):
            score_predictions(gt, _preds(gt), **kw)


# ----------------------------------------------------------------- aggregate
def test_bootstrap_is_seeded_and_brackets_the_mean():
    rng = np.random.default_rng(1)
    v = rng.normal(5.0, 1.0, (400, 2))
    a, b = bootstrap_means(v, 500, seed=3), bootstrap_means(v, 500, seed=3)
    np.testing.assert_array_equal(a["lo"], b["lo"])
    assert (a["lo"] < a["mean"]).all() and (a["mean"] < a["hi"]).all()
    # Half-width ~ 1.96 sigma / sqrt(n) = 0.098.
    np.testing.assert_allclose((a["hi"] - a["lo"]) / 2, 1.96 / 20, rtol=0.2)
    assert np.isnan(bootstrap_means(v, 0)["lo"]).all()
    assert not np.array_equal(bootstrap_means(v, 500, seed=4)["lo"], a["lo"])


def test_summary_means_with_and_without_failures(small_gt):
    gt = read_ground_truth(small_gt)
    table = score_predictions(gt, _preds(gt, only={"a" * 8, "b" * 8, "c" * 8}))
    s = summarize(table, results_meta(table), n_boot=200, seed=0)
    f1 = s["metrics"]["f1@0.01"]
    assert f1["mean"] == pytest.approx(0.75) and f1["valid_mean"] == 1.0
    assert f1["higher_is_better"] and not s["metrics"]["cd_j2j"]["higher_is_better"]
    assert s["counts"] == {"assets": 4, "valid": 3, "failed": 1, "failures": {"missing_prediction": 1},
                           "unknown_ids": 0}
    assert s["by_category"]["tetrapod"]["n"] == 1
    assert s["by_category"]["humanoid"]["metrics"]["f1@0.01"]["mean"] == pytest.approx(2 / 3)
    assert s["by_format"]["gltf"]["failed"] == 1
    assert set(s["by_joint_bin"]) == {"5-49", "50-149"}
    json.dumps(s)  # serialisable


def test_paired_difference():
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 1, (300, 1))
    same = paired_difference(a, a, 200, 0)
    assert same["diff"][0] == 0 and same["p"][0] == 1.0
    shifted = paired_difference(a, a + 0.1 + rng.normal(0, 0.05, a.shape), 1000, 0)
    assert shifted["diff"][0] == pytest.approx(0.1, abs=0.01)
    assert shifted["lo"][0] < 0.1 < shifted["hi"][0]
    assert shifted["p"][0] == pytest.approx(1 / 1001)  # no resample crosses zero
    noise = paired_difference(a, a + rng.normal(0, 0.05, a.shape), 1000, 0)
    assert noise["p"][0] > 0.01
    with pytest.raises(RigbenchError):
        paired_difference(a, a[:10])


def test_compare_results_on_common_assets(small_gt):
    gt = read_ground_truth(small_gt)
    good = score_predictions(gt, _preds(gt), method="good")
    bad = score_predictions(gt, _preds(gt, shift=0.02, only={"a" * 8, "b" * 8}), method="bad")
    r = compare_results((bad, results_meta(bad)), (good, results_meta(good)), n_boot=100)
    assert r["n"] == 4 and r["a"] == "bad" and r["b"] == "good"
    assert r["metrics"]["f1@0.01"]["diff"] == pytest.approx(1.0)
    assert r["metrics"]["f1@0.01"]["better"] == "b" and r["metrics"]["cd_j2j"]["better"] == "b"
    exact = score_predictions(gt, _preds(gt), protocol="exact")
    with pytest.raises(RigbenchError, match=r"protocol .exact. but A .rignet."):
        compare_results((good, results_meta(good)), (exact, results_meta(exact)))


# ------------------------------------------------------------------------ CLI
def test_broken_predictions_score_with_exit_0(tmp_path, small_gt, capsys):
    """Acceptance: NaN, cycle, unknown id, truncated JSON, empty file -> failures with reasons."""
    gt = read_ground_truth(small_gt)
    d = tmp_path / "preds"
    d.mkdir()
    _write_json(d, "a" * 8, gt.joints[0], gt.parents[0])
    (d / ("b" * 8 + ".json")).write_text('{"joints": [[0, 0, 0], [NaN, 1, 0]], "parents": [-1, 0]}')
    _write_json(d, "c" * 8, [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [-1, 2, 1])  # cycle 1 <-> 2
    (d / ("d" * 8 + ".json")).write_text('{"joints": [[0.1, 0.2')  # truncated
    _write_json(d, "not-an-asset", [[0, 0, 0]], [-1])
    (d / "eeee.json").write_text("")
    out = tmp_path / "res.parquet"
    assert main(["score", str(d), "--gt", str(small_gt), "--out", str(out), "--bootstrap", "50"]) == 0
    summary = json.loads((tmp_path / "res.summary.json").read_text())
    assert summary["counts"]["failures"] == {"cyclic_hierarchy": 1, "non_finite": 1, "unreadable": 1}
    assert summary["counts"]["valid"] == 1 and summary["counts"]["failed"] == 3
    # names that match no asset are unmatched, listed with why (not guessed, not failures of any asset)
    assert summary["files"] == {"scored": 1, "failed": 3, "unmatched": 2, "ignored": 0}
    assert [f for f, _ in summary["unmatched"]] == ["eeee.json", "not-an-asset.json"]
    assert "no asset id, short name or source stem 'eeee'" in summary["unmatched"][0][1]
    assert read_predictions(d).by_id["eeee"].reason == "empty_file"
    table, _ = read_results(out)
    assert table.column("failure").to_pylist() == [None, "non_finite", "cyclic_hierarchy", "unreadable"]
    assert summary["metrics"]["f1@0.01"]["mean"] == pytest.approx(0.25)
    text = capsys.readouterr().out
    assert "3 failed" in text and "not-an-asset" in text
    assert "files: 1 scored, 3 failed, 2 unmatched, 0 ignored" in text
    assert "failed bbbbbbbb.fbx: non_finite" in text  # assets named by their source file


def test_score_defaults_to_the_current_dataset(tmp_path, small_gt, monkeypatch, capsys):
    gt = read_ground_truth(small_gt)
    d = tmp_path / "preds"
    d.mkdir()
    for i, k in enumerate(gt.asset_ids):
        _write_json(d, k, gt.joints[i], gt.parents[i])
    monkeypatch.chdir(small_gt)
    assert main(["score", str(d), "--tau", "0.01,0.02", "--tau", "0.05", "--out", str(tmp_path / "r.parquet")]) == 0
    assert "f1@0.01 = 1.0000" in capsys.readouterr().out
    _, meta = read_results(tmp_path / "r.parquet")
    assert meta.taus == (0.01, 0.02, 0.05)
    monkeypatch.chdir(tmp_path)
    assert main(["score", str(d)]) == 1
    assert "is not a curated dataset" in capsys.readouterr().err
    assert main(["score", str(d), "--gt", str(small_gt), "--tau", "x"]) == 1
    assert main(["score", str(d), "--gt", str(small_gt), "--protocol", "nope"]) == 1


def test_compare_command(tmp_path, small_gt, capsys):
    gt = read_ground_truth(small_gt)
    a, b = (write_results(score_predictions(gt, _preds(gt, shift=s), method=m), tmp_path / f"{m}.parquet")
            for s, m in ((0.0, "A"), (0.02, "B")))
    assert main(["compare", str(a), str(b), "--bootstrap", "100", "--out", str(tmp_path / "c.json")]) == 0
    r = json.loads((tmp_path / "c.json").read_text())
    assert r["metrics"]["f1@0.01"]["diff"] == pytest.approx(-1.0)
    assert "B - A = -1.0000" in capsys.readouterr().out
    assert main(["compare", str(a), str(tmp_path / "missing.parquet")]) == 1
