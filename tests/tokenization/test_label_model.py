"""``rigbench label --model RUN`` (the learned labeler) and ``rigbench train-labeler``.

They live beside the other ``rigbench label`` tests to share the curated
fixture (built once per session); the learned labeler itself is tested in
tests/models/test_labeler.py. Torch-needing tests skip without torch; the
missing-torch message is checked by hiding torch.
"""

from __future__ import annotations

import hashlib
import json
import sys

import numpy as np
import pytest

from rigbench.cli import main
from rigbench.dataset.reader import open_dataset
from rigbench.tokenization.dataset_ops import row_skeleton

# A model this small trains in a second or two: the tests check the plumbing, not the accuracy.
TINY_ARGS = ["--synth", "6", "--steps", "8", "--layers", "1", "--width", "16", "--heads", "2", "--batch-size", "4"]


def _torch():
    torch = pytest.importorskip("torch")
    pytest.importorskip("safetensors")
    return torch


@pytest.fixture(autouse=True)
def _one_thread():
    torch = sys.modules.get("torch")
    if torch is None:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A tiny labeler trained on synth skeletons (library call; the CLI has its own test below)."""
    _torch()
    from rigbench.models.labeler import LabelerConfig, save_labeler, train_labeler
    from rigbench.models.labeler_data import synth_samples

    cfg = LabelerConfig(n_layer=1, n_head=2, n_embd=16, steps=10, batch_size=4, warmup=2)
    return save_labeler(train_labeler(synth_samples(8, seed=1), cfg), tmp_path_factory.mktemp("labeler") / "run")


def _bytes(folder):
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_label_dataset_with_model_writes_the_learned_labels(fresh_out, run, capsys):
    from rigbench.models.labeler import load_labeler
    from rigbench.semantics.labels import RuleLabeler

    assert main(["label", str(fresh_out), "--model", str(run)]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("labelled ") and "in 14 assets" in line and line.endswith(f"with the learned labeler {run}")
    index = json.loads((fresh_out / "index.json").read_text())
    assert index["labels"]["labeler"] == "LearnedLabeler" and index["labels"]["assets"] == 14
    assert json.loads((fresh_out / "splits" / "index.json").read_text())["labels"]["labeler"] == "LearnedLabeler"
    learned, rule = load_labeler(run), RuleLabeler()
    differ = 0
    rows = list(open_dataset(fresh_out, verify=True).rows())
    for row in rows:
        classes, groups = learned.label(row_skeleton(row), row["category"])
        assert row["labels"] == list(classes) and row["groups"] == list(groups)
        differ += row["labels"] != list(rule.label(row_skeleton(row), row["category"])[0])
    assert differ > 0  # an 8-step model does not reproduce the rules: the labels are the model's
    by_id = {r["asset_id"]: r["labels"] for r in rows}
    split = list(open_dataset(fresh_out, index_dir="splits", verify=True).rows())
    assert len(split) == 14 and all(r["labels"] == by_id[r["asset_id"]] for r in split)


def test_label_json_names_the_labeler(fresh_out, run, capsys):
    _torch()
    assert main(["label", str(fresh_out), "--model", str(run), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["labeler"] == "learned" and got["model"] == str(run) and got["assets"] == 14


def test_label_file_with_model(built, run, capsys):
    from rigbench.formats.reading import load
    from rigbench.models.labeler import load_labeler

    glb = sorted((built / "raw").glob("humanoid_*.glb"))[0]
    asset = load(glb)[0]
    classes, groups = load_labeler(run).label(asset.skeleton, asset.category or "humanoid")
    assert main(["label", str(glb), "--model", str(run), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert [j["class"] for j in got["joints"]] == list(classes)
    assert [j["group"] for j in got["joints"]] == list(groups)
    assert main(["label", str(glb), "--model", str(run)]) == 0
    last = capsys.readouterr().out.rstrip().splitlines()[-1]
    assert last.startswith(f"labelled {len(classes)} joints of {glb}") and f"with the learned labeler {run}" in last
    assert main(["label", str(glb)]) == 0  # without --model: the rules, and the line says so
    assert "with the rule labeler: " in capsys.readouterr().out


def _bad_runs(run, tmp_path):
    torch = _torch()
    from safetensors.torch import load_file, save_file

    bad = {"missing": tmp_path / "nope", "empty": tmp_path / "empty", "train-run": tmp_path / "train-run"}
    bad["empty"].mkdir()
    bad["train-run"].mkdir()  # a generator run of `rigbench train`, not a labeler
    (bad["train-run"] / "config.json").write_text("{}")
    (bad["train-run"] / "model.safetensors").write_bytes((run / "labeler.safetensors").read_bytes())
    for name, edit in (("truncated", lambda b: b[: len(b) // 2]), ("junk", lambda b: b"\x00" * 64)):
        folder = tmp_path / name
        folder.mkdir()
        (folder / "labeler.json").write_text((run / "labeler.json").read_text())
        (folder / "labeler.safetensors").write_bytes(edit((run / "labeler.safetensors").read_bytes()))
        bad[name] = folder
    nan = tmp_path / "nan"
    nan.mkdir()
    (nan / "labeler.json").write_text((run / "labeler.json").read_text())
    weights = load_file(run / "labeler.safetensors")
    weights["inp.weight"] = torch.full_like(weights["inp.weight"], float("nan"))
    save_file(weights, nan / "labeler.safetensors")
    bad["nan"] = nan
    other = tmp_path / "other-size"  # weights of another model size
    other.mkdir()
    meta = json.loads((run / "labeler.json").read_text())
    meta["config"]["n_embd"] = 32
    (other / "labeler.json").write_text(json.dumps(meta))
    (other / "labeler.safetensors").write_bytes((run / "labeler.safetensors").read_bytes())
    bad["other-size"] = other
    return bad


def test_a_bad_run_is_one_line_and_changes_nothing(fresh_out, built, run, tmp_path, capsys):
    before = _bytes(fresh_out)
    glb = sorted((built / "raw").glob("humanoid_*.glb"))[0]
    expected = {"missing": "not a labeler run", "empty": "not a labeler run", "train-run": "not a labeler run",
                "truncated": "weights do not fit", "junk": "weights do not fit", "nan": "NaN or infinite",
                "other-size": "size mismatch"}
    for name, folder in _bad_runs(run, tmp_path).items():
        for target in (fresh_out, glb):
            assert main(["label", str(target), "--model", str(folder)]) == 1, name
            captured = capsys.readouterr()
            err = captured.err.strip()
            assert err.count("\n") == 0 and str(folder) in err and expected[name] in err, (name, err)
            assert captured.out == ""
        assert _bytes(fresh_out) == before, name  # index, shards, split shards: not a byte changed


def test_without_torch_the_model_options_say_what_to_install(fresh_out, monkeypatch, capsys, tmp_path):
    before = _bytes(fresh_out)
    for mod in ("torch", "rigbench.models.labeler"):  # as if torch were not installed
        monkeypatch.setitem(sys.modules, mod, None)
    assert main(["label", str(fresh_out), "--model", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "pip install torch==2.13.0" in err
    assert _bytes(fresh_out) == before
    assert main(["train-labeler", "--out", str(tmp_path / "run"), "--synth", "4"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "pip install torch==2.13.0" in err and not (tmp_path / "run").exists()


def test_train_labeler_end_to_end(built, tmp_path, capsys):
    _torch()
    from rigbench.formats.reading import load
    from rigbench.models.labeler import load_labeler
    from rigbench.models.labeler_data import synth_samples

    pristine = _bytes(built / "out")
    out = tmp_path / "run"
    assert main(["train-labeler", str(built / "out"), "--out", str(out), *TINY_ARGS]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("trained the labeler on 20 skeletons (6 synth + 14 rule-labelled) for 8 steps")
    assert line.endswith(f"wrote {out}")
    meta = json.loads((out / "labeler.json").read_text())
    rows = list(open_dataset(built / "out").rows(columns=["n_joints"]))
    joints = sum(s.skeleton.n_joints for s in synth_samples(6, 0)) + sum(r["n_joints"] for r in rows)
    trained = meta["trained_on"]
    assert (trained["synth"], trained["rule_labelled"], trained["samples"], trained["skipped"]) == (6, 14, 20, 0)
    assert trained["joints"] == joints and trained["datasets"] == [str(built / "out")]
    assert np.isfinite(trained["final_loss"]) and trained["final_loss"] > 0
    labeler = load_labeler(out)
    c = labeler.model.config
    assert (c.n_layer, c.n_head, c.n_embd, c.steps, c.batch_size) == (1, 2, 16, 8, 4)
    assert _bytes(built / "out") == pristine  # the training data is only read
    glb = sorted((built / "raw").glob("humanoid_*.glb"))[0]
    assert main(["label", str(glb), "--model", str(out), "--json"]) == 0  # the run is what label --model reads
    got = [j["class"] for j in json.loads(capsys.readouterr().out)["joints"]]
    assert got == list(labeler.label(load(glb)[0].skeleton, "humanoid")[0])


def test_train_labeler_refuses_bad_input_before_training(tmp_path, capsys):
    _torch()
    out = tmp_path / "run"
    cases = [(["train-labeler", str(tmp_path / "nope"), "--out", str(out)], str(tmp_path / "nope")),
             (["train-labeler", "--out", str(out), "--synth", "0"], "nothing to train on"),
             (["train-labeler", "--out", str(out), "--width", "30", "--heads", "4"], "not a multiple of --heads"),
             (["train-labeler", "--out", str(out), "--steps", "0"], "--steps")]
    for argv, needle in cases:
        assert main(argv) == 1, argv
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and needle in err, (argv, err)
    assert not out.exists()


def test_dataset_samples_rule_label_each_row_with_its_category(built):
    _torch()
    from rigbench.models.labeler_data import dataset_samples
    from rigbench.semantics.labels import RuleLabeler

    samples, skipped = dataset_samples([built / "out"])
    rows = list(open_dataset(built / "out").rows())
    assert len(samples) == len(rows) == 14 and skipped == []
    for s, row in zip(samples, rows, strict=True):
        assert s.category == row["category"] and s.skeleton.n_joints == row["n_joints"]
        assert s.classes == RuleLabeler().label(row_skeleton(row), row["category"])[0]


def test_folder_samples_count_each_rignet_pair_once(built):
    _torch()
    from rigbench.models.labeler_data import folder_samples

    samples = folder_samples(built / "raw")
    assert len(samples) == 14  # 14 synth assets: GLBs and OBJ + _rig.txt pairs, one sample each
    assert all(len(s.classes) == s.skeleton.n_joints for s in samples)
