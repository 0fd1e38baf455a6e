"""`rigbench synth`: files, the sidecar manifest, defects as written, one-line errors."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pyarrow.parquet as pq
import pytest

import rigbench
from rigbench.cli import main
from rigbench.errors import LoadError
from rigbench.schema import SYNTH_MANIFEST_SCHEMA
from rigbench.synth.assets import synthesize
from rigbench.synth.write import MANIFEST_NAME, write_asset


def test_cli_writes_files_and_manifest(tmp_path, capsys):
    out = tmp_path / "raw"
    assert main(["synth", str(out), "--n", "16", "--seed", "3", "--defects", "0.5", "--posed", "1"]) == 0
    printed = capsys.readouterr().out
    assert "categories:" in printed and "joints: " in printed and "150+:" in printed and "wrote 16 assets" in printed
    table = pq.read_table(out / MANIFEST_NAME)
    assert table.schema.equals(SYNTH_MANIFEST_SCHEMA, check_metadata=False)
    rows = table.to_pylist()
    assert len(rows) == 16 and len({r["file"] for r in rows}) == 16
    assert Counter(r["format"] for r in rows if not r["defect"]).keys() <= {"gltf", "fbx", "usd", "rignet"}
    for r in rows:
        path = out / r["file"]
        assert r["expected_reason"] == r["defect"] and len(r["labels"]) == r["n_joints"]
        assert r["posed"] == (r["format"] != "rignet" and r["defect"] not in ("multiple_roots", "non_finite"))
        if r["defect"] == "non_finite":
            with pytest.raises(LoadError) as err:
                rigbench.load(path)
            assert err.value.code == "non_finite"
            continue
        (a,) = rigbench.load(path)
        assert a.asset_id == r["asset_id"] and a.format == r["format"], r["file"]
        assert a.skeleton.n_joints == r["n_joints"] and len(a.vertices) == r["n_vertices"]
        if r["defect"] == "multiple_roots":
            assert a.n_trees == 2
        elif r["defect"] == "duplicate_joint_names":
            assert len(set(a.skeleton.names)) < a.skeleton.n_joints
        elif r["defect"] == "too_few_joints":
            assert a.skeleton.n_joints < 5
        else:
            assert a.n_trees == 1 and len(set(a.skeleton.names)) == a.skeleton.n_joints


def test_same_seed_same_manifest(tmp_path):
    for d in ("a", "b"):
        assert main(["synth", str(tmp_path / d), "--n", "6", "--seed", "5", "--formats", "glb,rignet"]) == 0
    a, b = (pq.read_table(tmp_path / d / MANIFEST_NAME).to_pylist() for d in ("a", "b"))
    assert a == b


@pytest.mark.parametrize("key", ["glb", "fbx", "usd", "rignet"])
def test_defects_go_to_a_format_that_carries_them(key, tmp_path):
    from rigbench.synth.write import write_synth

    items = [synthesize(i, 2, "weapon", band=0, defect=d)
             for i, d in enumerate(["non_finite", "multiple_roots", "duplicate_joint_names"])]
    summary = write_synth(tmp_path, 3, formats=(key,), assets=items)
    rows = {r["defect"]: r for r in pq.read_table(tmp_path / MANIFEST_NAME).to_pylist()}
    assert rows["non_finite"]["format"] == rows["multiple_roots"]["format"] == "rignet"
    assert rows["duplicate_joint_names"]["format"] in {"gltf", "fbx"}
    assert summary.n == 3 and summary.defect["non_finite"] == 1


def test_nan_rignet_file(tmp_path):
    s = synthesize(0, 1, "bird", band=0, defect="non_finite")
    row = write_asset(s, tmp_path, "rignet")
    rig = (tmp_path / row["file"]).with_name(f"{s.name}_rig.txt").read_text()
    assert rig.count(" nan ") == 1
    assert np.isfinite(s.asset.skeleton.joints).all()


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--formats", "glb,obj"], "unknown format obj"),
        (["--categories", "dragon"], "dragon"),
        (["--defects", "2"], "--defects"),
        (["--n", "0"], "--n"),
    ],
)
def test_bad_flags_are_one_line(argv, needle, tmp_path, capsys):
    assert main(["synth", str(tmp_path / "o"), *argv]) == 1
    err = capsys.readouterr().err.strip()
    assert needle in err and "\n" not in err and "Traceback" not in err


def test_out_is_a_file(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    assert main(["synth", str(tmp_path / "f"), "--n", "1"]) == 1
    assert "not a directory" in capsys.readouterr().err
