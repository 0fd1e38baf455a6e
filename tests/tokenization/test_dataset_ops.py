"""``rigbench label``: labelling curated + split shards in place (real pipeline on synth assets), one file."""

from __future__ import annotations

import hashlib
import json
import shutil

import pyarrow.parquet as pq
import pytest

from rigbench.cli import main
from rigbench.dataset.reader import open_dataset
from rigbench.errors import RigbenchError
from rigbench.resources import taxonomy
from rigbench.schema import SHARD_SCHEMA, SPLIT_SCHEMA
from rigbench.tokenization.dataset_ops import label_dataset, label_file


def _hashes(out):
    return {p.relative_to(out).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(out.rglob("*.parquet"))}


def test_label_fills_labels_and_keeps_everything_else(fresh_out, built):
    before = open_dataset(fresh_out).table()
    assert before.column("labels").null_count == before.num_rows  # curation leaves them null
    summary = label_dataset(fresh_out)
    after = open_dataset(fresh_out, verify=True).table()
    assert after.schema.equals(SHARD_SCHEMA)
    assert summary.rows == after.num_rows == 14 and not summary.failed
    assert summary.joints == sum(after.column("n_joints").to_pylist())
    for name in SHARD_SCHEMA.names:
        if name not in ("labels", "groups"):
            assert after.column(name).equals(before.column(name)), name
    groups_seen = {}
    for row in after.select(["category", "n_joints", "labels", "groups"]).to_pylist():
        tax = taxonomy()["humanoid" if row["category"] == "humanoid" else "tetrapod"]["classes"]
        assert len(row["labels"]) == len(row["groups"]) == row["n_joints"]
        assert [tax[c] for c in row["labels"]] == row["groups"]  # each group is its class's
        for g in row["groups"]:
            groups_seen[g] = groups_seen.get(g, 0) + 1
    assert groups_seen == dict(summary.groups)
    # Against the synth ground truth, on rows whose category curation inferred right.
    truth = {r["asset_id"]: r for r in pq.read_table(built / "raw" / "synth_manifest.parquet").to_pylist()}
    hit = total = 0
    for row in after.select(["asset_id", "category", "labels"]).to_pylist():
        t = truth[row["asset_id"]]
        if t["category"] == row["category"]:
            hit += sum(a == b for a, b in zip(t["labels"], row["labels"]))
            total += len(t["labels"])
    assert total > 500 and hit / total >= 0.95


def test_label_rewrites_split_shards_and_is_byte_deterministic(fresh_out):
    label_dataset(fresh_out)
    first = _hashes(fresh_out)
    splits = open_dataset(fresh_out, index_dir="splits", verify=True)
    split_table = splits.table()
    assert split_table.schema.equals(SPLIT_SCHEMA)
    curated = {r["asset_id"]: r for r in open_dataset(fresh_out).table(["asset_id", "labels", "groups"]).to_pylist()}
    for row in split_table.select(["asset_id", "labels", "groups"]).to_pylist():
        assert row == curated[row["asset_id"]]
    root_sha = hashlib.sha256((fresh_out / "index.json").read_bytes()).hexdigest()
    assert splits.index["source"]["index_sha256"] == root_sha  # the split still names its curated index
    index = json.loads((fresh_out / "index.json").read_text())
    assert index["labels"]["joints"] == sum(index["labels"]["groups"].values())
    assert index["counts"]["accepted"] == 14  # the rest of the index is kept
    label_dataset(fresh_out)  # again: same bytes
    assert _hashes(fresh_out) == first
    assert not list(fresh_out.rglob("*.tmp")) and not (fresh_out / ".label-journal.json").exists()


def test_label_resumes_after_a_crash_between_renames(fresh_out, tmp_path):
    done = tmp_path / "done"
    shutil.copytree(fresh_out, done)
    label_dataset(done)
    # The crash: shard 0 already renamed to its labelled version, index.json not yet rewritten.
    shard = open_dataset(fresh_out).files[0].relative_to(fresh_out).as_posix()  # a split shard: the rows' one copy
    shutil.copyfile(done / shard, fresh_out / shard)
    (fresh_out / ".label-journal.json").write_text(json.dumps({"files": {shard: (done / shard).stat().st_size}}))
    with pytest.raises(RigbenchError, match="half-written"):
        open_dataset(fresh_out)
    label_dataset(fresh_out)
    assert _hashes(fresh_out) == _hashes(done)
    open_dataset(fresh_out, verify=True)


def test_label_refuses_missing_or_half_written(fresh_out, tmp_path, capsys):
    with pytest.raises(RigbenchError, match="no such dataset folder"):
        label_dataset(tmp_path / "nope")
    shard = open_dataset(fresh_out).files[1]
    shard.write_bytes(shard.read_bytes()[:-100])
    name = shard.relative_to(fresh_out).as_posix().replace(".", r"\.")
    with pytest.raises(RigbenchError, match=f"half-written dataset: {name}"):
        label_dataset(fresh_out)
    (fresh_out / "index.json").unlink()
    assert main(["label", str(fresh_out)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "not a complete rigbench dataset" in err and str(fresh_out) in err
    assert main(["label", str(tmp_path / "missing.glb")]) == 1
    assert "no such dataset folder or asset file" in capsys.readouterr().err


def test_label_cli_dataset_and_file(fresh_out, built, capsys):
    assert main(["label", str(fresh_out)]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("labelled ") and "in 14 assets" in line and "split shard" in line
    glb = sorted((built / "raw").glob("humanoid_*.glb"))[0]
    expected = label_file(glb)[0]
    assert main(["label", str(glb), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["category"] == "humanoid"
    # --json adds per joint the deciding signal (issue 17); the rest is label_file's.
    assert [{k: j[k] for k in expected["joints"][0]} for j in got["joints"]] == expected["joints"]
    assert all(j["signal"] in ("name", "structure", "file map") for j in got["joints"])
    truth = {r["file"]: r["labels"] for r in pq.read_table(built / "raw" / "synth_manifest.parquet").to_pylist()}
    classes = [j["class"] for j in got["joints"]]
    assert sum(a == b for a, b in zip(classes, truth[glb.name])) / len(classes) >= 0.9
    assert sum(got["groups"].values()) == len(got["joints"])
    assert main(["label", str(glb)]) == 0
    table = capsys.readouterr().out
    assert got["joints"][1]["name"] in table and table.rstrip().splitlines()[-1].startswith("labelled ")
    assert main(["label", str(glb), "--category", "dragon"]) == 1
    assert "unknown category 'dragon'" in capsys.readouterr().err
    assert main(["label", str(fresh_out), "--category", "bird"]) == 1


def test_label_waits_for_no_one(fresh_out):
    import fcntl

    with open(fresh_out / ".lock", "w") as fh:  # a curate (or label) run holding the folder
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(RigbenchError, match="another rigbench run is writing"):
            label_dataset(fresh_out)
    assert label_dataset(fresh_out).rows == 14
