"""Reading and validating predictions: every bad entry is a failure with its reason, never a crash."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from rigbench.benchmark.hub.predictions import (
    FAILURE_REASONS,
    asset_id_from_name,
    parse_json_prediction,
    read_predictions,
    validate_skeleton,
)
from rigbench.errors import RigbenchError


def _json(joints, parents) -> bytes:
    return json.dumps({"joints": joints, "parents": parents}).encode()


def test_valid_json_is_reordered_topologically():
    # Joint 0's parent is joint 2 (the root): stored out of order.
    p = parse_json_prediction("x", "x.json", _json([[0, 1, 0], [0, 2, 0], [0, 0, 0]], [2, 0, -1]))
    assert p.ok and p.reason is None
    np.testing.assert_array_equal(p.parents, [-1, 0, 1])
    np.testing.assert_array_equal(p.joints, [[0, 0, 0], [0, 1, 0], [0, 2, 0]])


@pytest.mark.parametrize(
    ("data", "reason"),
    [
        (b"", "empty_file"),
        (b"  \n", "empty_file"),
        (b'{"joints": [[0, 0', "unreadable"),
        (b"\xff\xfe", "unreadable"),
        (b"[1, 2]", "bad_structure"),
        (b'{"joints": [[0, 0, 0]]}', "bad_structure"),
        (_json([[0, 0]], [-1]), "bad_structure"),
        (_json([[0, 0, 0], [1, 0, 0]], [-1]), "bad_structure"),
        (_json([[0, 0, 0], [1, 0, 0]], [-1, 0.5]), "bad_structure"),
        (_json([[0, 0, 0], [1, 0, 0]], [-1, True]), "bad_structure"),
        (_json([[0, 0, 0], [1, 0, "a"]], [-1, 0]), "bad_structure"),
        (_json([], []), "empty_skeleton"),
        (b'{"joints": [[0, 0, 0], [NaN, 0, 0]], "parents": [-1, 0]}', "non_finite"),
        (b'{"joints": [[0, 0, 0], [Infinity, 0, 0]], "parents": [-1, 0]}', "non_finite"),
        (_json([[0, 0, 0], [1, 0, 0]], [-1, 5]), "parent_out_of_range"),
        (_json([[0, 0, 0], [1, 0, 0]], [-1, -3]), "parent_out_of_range"),
        (_json([[0, 0, 0], [1, 0, 0]], [-1, 1]), "parent_out_of_range"),  # its own parent
        (_json([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [-1, 2, 1]), "cyclic_hierarchy"),
        (_json([[0, 0, 0], [1, 0, 0]], [1, 0]), "cyclic_hierarchy"),  # no root at all
    ],
)
def test_bad_json_entries_fail_with_reason(data, reason):
    p = parse_json_prediction("x", "x.json", data)
    assert not p.ok
    assert p.reason == reason, p.detail
    assert p.joints is None and p.detail
    assert p.reason in FAILURE_REASONS


def test_integral_float_parents_are_accepted():
    forest = parse_json_prediction("x", "x.json", _json([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [-1, -1, 1]))
    assert forest.ok and forest.n_trees == 2  # a forest is scored on its bones, flagged, not failed
    p = validate_skeleton("x", "x", [[0, 0, 0], [1, 0, 0]], np.array([-1.0, 0.0]))
    assert p.ok
    np.testing.assert_array_equal(p.parents, [-1, 0])


def test_file_names_give_asset_ids():
    assert asset_id_from_name("abc.json") == ("abc", ".json")
    assert asset_id_from_name("abc_rig.txt") == ("abc", "_rig.txt")
    assert asset_id_from_name("abc.GLB") == ("abc", ".glb")
    assert asset_id_from_name("abc.obj") is None  # a mesh, not a prediction
    assert asset_id_from_name("Cow_pred.txt") == ("Cow", "_pred.txt")
    assert asset_id_from_name("Cow.npz") == ("Cow", ".npz")
    assert asset_id_from_name("README.md") is None
    assert asset_id_from_name(".json") is None


_RIG = "joints root 0 0 0\njoints spine 0 0.5 0\njoints head 0 1 0\nroot root\nhier root spine\nhier spine head\n"


def test_folder_with_every_kind_of_entry(tmp_path: Path):
    d = tmp_path / "preds"
    d.mkdir()
    (d / "good.json").write_bytes(_json([[0, 0, 0], [0, 1, 0]], [-1, 0]))
    (d / "rig_rig.txt").write_text(_RIG)
    (d / "pair_rig.txt").write_text(_RIG)
    (d / "pair.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")  # a RigNet pair counts once
    (d / "dup.json").write_bytes(_json([[0, 0, 0]], [-1]))
    (d / "dup_rig.txt").write_text(_RIG)
    (d / "badrig_rig.txt").write_text("joints a 0 0\n")
    (d / "cyc_rig.txt").write_text("joints a 0 0 0\njoints b 1 0 0\nhier a b\nhier b a\n")
    (d / "nan_rig.txt").write_text("joints a 0 0 0\njoints b nan 0 0\nroot a\nhier a b\n")
    (d / "forest_rig.txt").write_text("joints a 0 0 0\njoints b 1 0 0\n")
    (d / "empty.fbx").write_bytes(b"")
    (d / "junk.glb").write_bytes(b"not a glb at all")
    (d / "notes.md").write_text("ignored")
    (d / ".hidden.json").write_text("{}")
    got = read_predictions(d)
    assert got.ignored == ["notes.md", "pair.obj"]
    by = got.by_id
    assert set(by) == {"good", "rig", "pair", "dup", "badrig", "cyc", "nan", "forest", "empty", "junk"}
    assert by["good"].ok and len(by["good"].joints) == 2
    assert by["rig"].ok
    np.testing.assert_allclose(by["rig"].joints, [[0, 0, 0], [0, 0.5, 0], [0, 1, 0]])
    np.testing.assert_array_equal(by["rig"].parents, [-1, 0, 1])
    assert by["pair"].ok and by["pair"].source == "pair_rig.txt"
    assert by["dup"].reason == "duplicate_prediction" and "dup.json" in by["dup"].detail
    assert by["dup"].files == ("dup.json", "dup_rig.txt")
    assert by["badrig"].reason == "unreadable"
    assert by["cyc"].reason == "cyclic_hierarchy"
    assert by["nan"].reason == "non_finite"
    assert by["forest"].ok and by["forest"].n_trees == 2  # the join root dropped: two lone joints
    assert by["empty"].reason == "empty_file"
    assert by["junk"].reason == "unreadable"


def test_loadable_rigged_file_is_a_prediction(tmp_path: Path):
    from rigbench import load
    from rigbench.synth.sample import sample_path

    obj = sample_path(tmp_path / "cache")
    d = tmp_path / "preds"
    d.mkdir()
    shutil.copy(obj, d / "s1.obj")
    shutil.copy(obj.with_name(obj.stem + "_rig.txt"), d / "s1_rig.txt")
    shutil.copy(obj.with_name(obj.stem + "_rig.txt"), d / "s2_rig.txt")
    got = read_predictions(d).by_id
    want = load(obj)[0].skeleton
    for k in ("s1", "s2"):
        assert got[k].ok
        np.testing.assert_allclose(got[k].joints, want.joints, atol=1e-6)
        np.testing.assert_array_equal(got[k].parents, want.parents)


def test_parquet_predictions(tmp_path: Path):
    path = tmp_path / "p.parquet"
    table = pa.table({
        "asset_id": ["a", "b", "b", "c", "d", None, "e"],
        "joints": [[[0, 0, 0], [1, 0, 0]], [[0, 0, 0]], [[0, 0, 0]], [[0, 0, None]], None, [[0, 0, 0]],
                   [[0, 0]]],
        "parents": [[-1, 0], [-1], [-1], [-1], [-1], [-1], [-1]],
    })
    pq.write_table(table, path)
    got = read_predictions(path)
    assert got.by_id["a"].ok and len(got.by_id["a"].joints) == 2
    assert got.by_id["b"].reason == "duplicate_prediction"
    assert got.by_id["c"].reason == "non_finite"
    assert got.by_id["d"].reason == "bad_structure"
    assert got.by_id["e"].reason == "bad_structure"
    assert got.ignored == ["p.parquet#row5"]


def test_unusable_inputs_raise_one_line(tmp_path: Path):
    with pytest.raises(RigbenchError, match="no such predictions"):
        read_predictions(tmp_path / "missing")
    (tmp_path / "x.csv").write_text("a,b")
    with pytest.raises(RigbenchError, match=r"folder of per-asset files or one \.parquet"):
        read_predictions(tmp_path / "x.csv")
    pq.write_table(pa.table({"asset_id": ["a"]}), tmp_path / "y.parquet")
    with pytest.raises(RigbenchError, match="lacks column"):
        read_predictions(tmp_path / "y.parquet")
    (tmp_path / "z.parquet").write_bytes(b"PAR1garbage")
    with pytest.raises(RigbenchError, match="cannot read"):
        read_predictions(tmp_path / "z.parquet")
