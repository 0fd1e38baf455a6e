import csv
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from rigbench.cli import main
from rigbench.dataset.reader import open_dataset
from rigbench.errors import RigbenchError
from rigbench.schema import ASSIGNMENT_SCHEMA, SPLIT_SCHEMA
from rigbench.split.assign import SPLITS
from rigbench.split.run import read_previous
from tests.split.split_synth import synth_assets, write_dataset


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A complete curated dataset of 2,000 tiny assets (copied per test, never modified)."""
    return write_dataset(tmp_path_factory.mktemp("split") / "out", synth_assets(2000, seed=0))


@pytest.fixture
def out(base, tmp_path):
    dst = tmp_path / "out"
    shutil.copytree(base, dst)
    return dst


@pytest.fixture(scope="module")
def small_base(tmp_path_factory):
    """400 assets, for the tests that check plumbing rather than distributions."""
    return write_dataset(tmp_path_factory.mktemp("split_small") / "out", synth_assets(400, seed=2))


@pytest.fixture
def small(small_base, tmp_path):
    dst = tmp_path / "small"
    shutil.copytree(small_base, dst)
    return dst


def _folder_bytes(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _one_line_error(capsys, argv, needle):
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert needle in err, err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_split_writes_the_layout(out, capsys):
    assert main(["split", str(out), "--stratify", "--val", "0.05"]) == 0
    line = capsys.readouterr().out
    assert "train 1700, val 100, test 200" in line and "moved 0" in line
    splits = out / "splits"
    index = json.loads((splits / "index.json").read_text())
    assert index["kind"] == "split" and index["counts"]["test"] == 200 and index["drift"] == {"val": 0, "test": 0}
    # Every asset exactly once, in the split the assignment says, with the shard columns intact.
    assignment = pq.read_table(splits / "split.parquet")
    assert assignment.schema.equals(ASSIGNMENT_SCHEMA)
    expected = dict(zip(assignment.column("asset_id").to_pylist(), assignment.column("split").to_pylist()))
    seen = {}
    for entry in index["files"]:
        table = pq.read_table(splits / entry["path"])
        assert table.schema.equals(SPLIT_SCHEMA) and table.num_rows == entry["rows"]
        assert entry["path"].startswith(entry["split"] + "-")
        assert set(table.column("split").to_pylist()) == {entry["split"]}
        for a, s, nj, joints in zip(*(table.column(c).to_pylist() for c in ("asset_id", "split", "n_joints",
                                                                           "joints"))):
            assert len(joints) == nj
            seen[a] = s
    assert seen == expected and len(seen) == 2000
    curated = open_dataset(out).table(columns=["asset_id"]).column("asset_id").to_pylist()
    assert sorted(curated) == sorted(seen)
    # The reference split reads back to the same assignment; the split set opens as a dataset.
    assert read_previous(splits / "reference_split.csv") == expected
    with open(splits / "reference_split.csv") as fh:
        assert next(csv.reader(fh)) == ["asset_id", "split", "group_id", "stratum", "source"]
    assert open_dataset(out, index_dir="splits", verify=True).counts["train"] == 1700
    # Report: counts side by side and the histograms.
    md = (splits / "report.md").read_text()
    assert "| humanoid | 5-49 |" in md and "Kolmogorov-Smirnov" in md and "![joint_counts](joint_counts.png)" in md
    assert "<table>" in (splits / "report.html").read_text()
    for png in ("joint_counts.png", "categories.png"):
        assert (splits / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in out.iterdir() if p.name.startswith(".splits")]


def test_out_defaults_to_the_current_directory(small, monkeypatch, capsys):
    monkeypatch.chdir(small)
    assert main(["split", "--stratify"]) == 0
    assert "test 40" in capsys.readouterr().out
    assert (small / "splits" / "index.json").is_file()


def test_two_runs_give_identical_bytes(base, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    shutil.copytree(base, a)
    write_dataset(b, synth_assets(2000, seed=0))  # written again from scratch, not copied
    for out in (a, b):
        assert main(["split", str(out), "--stratify", "--val", "100", "--seed", "7"]) == 0
    assert _folder_bytes(a / "splits") == _folder_bytes(b / "splits")
    assert main(["split", str(a), "--stratify", "--val", "100", "--seed", "8", "--fresh"]) == 0
    assert _folder_bytes(a / "splits")["split.parquet"] != _folder_bytes(b / "splits")["split.parquet"]


def test_growing_the_dataset_moves_no_asset(out, tmp_path, capsys):
    assert main(["split", str(out), "--stratify", "--val", "0.05"]) == 0
    before = read_previous(out / "splits" / "split.parquet")
    reference = tmp_path / "manifests_copy.csv"
    shutil.copy(out / "splits" / "reference_split.csv", reference)
    cols, extra = synth_assets(2000, seed=0), synth_assets(200, seed=5, start=2000)
    grown = {k: np.concatenate([cols[k], extra[k]]) for k in cols}
    # Re-curate in place (new shards and index); OUT/splits of the first run stays and is read back.
    for p in (out / "shards").iterdir():
        p.unlink()
    write_dataset(out, grown)
    capsys.readouterr()
    assert main(["split", str(out), "--stratify", "--val", "0.05"]) == 0
    assert "kept 2000, new 200, moved 0" in capsys.readouterr().out
    after = read_previous(out / "splits" / "split.parquet")
    assert len(after) == 2200 and sum(after[a] != s for a, s in before.items()) == 0
    index = json.loads((out / "splits" / "index.json").read_text())
    assert index["counts"]["kept"] == 2000 and abs(index["drift"]["test"]) <= 3
    assert "2000 assets kept their split (from split.parquet)" in (out / "splits" / "report.md").read_text()
    # Elsewhere, from the checked-in reference alone: the same placement.
    # (The split moved the rows into OUT/splits, so "elsewhere" is the grown rows curated anew.)
    other = write_dataset(tmp_path / "elsewhere", grown)
    assert main(["split", str(other), "--stratify", "--val", "0.05", "--reference", str(reference)]) == 0
    assert read_previous(other / "splits" / "split.parquet") == after



def _data_files(folder: Path) -> list[str]:
    """The folder's entries but the write lock (``.lock``, which split holds as curate does: bookkeeping, no data)."""
    return sorted(p.name for p in folder.iterdir() if p.name != ".lock")

@pytest.mark.parametrize("args, needle", [
    (["--test", "1.5"], "--test 1.5: a fraction must lie in (0, 1)"),
    (["--test", "0"], "--test 0: the split cannot be empty"),
    (["--val", "-0.2"], "--val -0.2: a fraction must lie in (0, 1)"),
    (["--test", "500"], "--test 500 asks for more test assets than the 400 in the dataset"),
    (["--test", "0.6", "--val", "0.4"], "leave no assets for train"),
    (["--bins", "50,5"], "--bins 50,5: edges must be >= 1 and strictly increasing"),
    (["--by", "colour"], "--by 'colour'"),
    (["--reference", "nowhere.csv"], "nowhere.csv: no such reference split"),
])
def test_bad_options_write_nothing(small, capsys, args, needle):
    _one_line_error(capsys, ["split", str(small), "--stratify", *args], needle)
    assert _data_files(small) == ["index.json", "manifest.parquet", "shards"]


def test_missing_or_half_written_dataset(small, tmp_path, capsys):
    _one_line_error(capsys, ["split", str(tmp_path / "nope"), "--stratify"], "no such dataset folder")
    (small / "index.json").unlink()  # interrupted curation: shards without an index
    _one_line_error(capsys, ["split", str(small), "--stratify"], "not a complete rigbench dataset (no index.json")
    assert not (small / "splits").exists() and not [p for p in small.iterdir() if p.name.startswith(".splits")]


def test_corrupt_shard_is_one_line_and_writes_nothing(small, capsys):
    shard = sorted((small / "shards").iterdir())[0]
    shard.write_bytes(b"\0" * shard.stat().st_size)  # same size: passes the index check, fails to parse
    _one_line_error(capsys, ["split", str(small), "--stratify"], "cannot read the curated shards")
    assert _data_files(small) == ["index.json", "manifest.parquet", "shards"]


def test_half_written_previous_split_is_refused(small, capsys):
    assert main(["split", str(small), "--stratify"]) == 0
    (small / "splits" / "index.json").unlink()
    # The split shards hold the rows (the curated shards are gone): the dataset says what is missing ...
    _one_line_error(capsys, ["split", str(small), "--stratify"], "half-written split")
    _one_line_error(capsys, ["split", str(small), "--stratify", "--fresh"], "half-written split")
    # ... and curating again (here: writing the rows again) then splitting anew recovers.
    write_dataset(small, synth_assets(400, seed=2))
    assert main(["split", str(small), "--stratify", "--fresh"]) == 0
    assert (small / "splits" / "index.json").is_file()


def test_random_split_and_small_shards(small):
    assert main(["split", str(small), "--test", "50", "--shard-size", "100KB"]) == 0
    index = json.loads((small / "splits" / "index.json").read_text())
    assert index["config"]["stratify"] is False and index["counts"]["test"] == 50
    train = [e for e in index["files"] if e["split"] == "train"]
    assert len(train) > 3 and sum(e["rows"] for e in train) == 350
    assert [e["path"] for e in train][:2] == ["train-00000.parquet", "train-00001.parquet"]
    assert all(e["split"] in SPLITS for e in index["files"])
    assert pq.ParquetFile(small / "splits" / train[0]["path"]).metadata.row_group(0).num_rows <= 64


def test_help_has_example(capsys):
    assert main(["split", "--help"]) == 0
    assert "Example: rigbench split" in capsys.readouterr().out


def test_the_split_moves_the_rows_and_a_resplit_rewrites_only_what_changes(small):
    before = open_dataset(small).table().sort_by("asset_id")
    assert main(["split", str(small), "--stratify"]) == 0
    # One copy of every row: the curated shards are gone, OUT/index.json points at the split shards.
    assert list((small / "shards").glob("*.parquet")) == []
    assert json.loads((small / "index.json").read_text())["rows_in"] == "splits"
    after = open_dataset(small, verify=True).table().sort_by("asset_id")
    assert after.schema.names == before.schema.names and after.equals(before)
    inodes = {p.name: p.stat().st_ino for p in (small / "splits").glob("*-0*.parquet")}
    # The same split again: every shard keeps its split, so every file is kept as it is.
    assert main(["split", str(small), "--stratify"]) == 0
    assert {p.name: p.stat().st_ino for p in (small / "splits").glob("*-0*.parquet")} == inodes
    # A fresh split moves rows between splits: rewritten, each split's rows in asset-id order.
    assert main(["split", str(small), "--stratify", "--seed", "3", "--fresh"]) == 0
    expected = read_previous(small / "splits" / "split.parquet")
    index = json.loads((small / "splits" / "index.json").read_text())
    for s in SPLITS:
        ids = [a for e in index["files"] if e["split"] == s
               for a in pq.read_table(small / "splits" / e["path"], columns=["asset_id"]).column(0).to_pylist()]
        assert ids == sorted(ids) and all(expected[a] == s for a in ids)
    assert open_dataset(small).table().sort_by("asset_id").equals(before)


def test_split_refuses_a_folder_another_writer_holds(small, capsys):
    """A curate (or label, tokenize) run holding the dataset's lock: split says so and writes nothing."""
    from rigbench.dataset import dataset_lock

    with dataset_lock(small, "rigbench curate"):
        _one_line_error(capsys, ["split", str(small), "--stratify"], "(rigbench split needs it alone)")
    assert _data_files(small) == ["index.json", "manifest.parquet", "shards"]


def test_resplit_killed_between_its_renames_is_put_back(small, capsys):
    """swap_in sets the old splits/ aside, then renames the new one in: a death in between loses nothing."""
    assert main(["split", str(small), "--stratify"]) == 0
    before = {k: v for k, v in _folder_bytes(small / "splits").items() if k.endswith(".parquet")}
    rows = open_dataset(small).table(columns=["asset_id"]).num_rows
    os.replace(small / "splits", small / ".splits.old-99999999")  # no such process: the re-split is dead
    with pytest.raises(RigbenchError, match=r"half-written split.*rigbench split .* to put back the previous split"):
        open_dataset(small)
    capsys.readouterr()
    assert main(["split", str(small), "--stratify"]) == 0
    assert "restored splits/ from .splits.old-99999999" in capsys.readouterr().out
    assert open_dataset(small).table(columns=["asset_id"]).num_rows == rows
    after = {k: v for k, v in _folder_bytes(small / "splits").items() if k.endswith(".parquet")}
    assert after == before  # the same shards and assignment, the kept split re-derived
    assert not list(small.glob(".splits.old-*"))
