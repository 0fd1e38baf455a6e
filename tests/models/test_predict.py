"""rigbench train / predict end to end (tests rigbench/models/predict.py and rigbench/commands/train.py)."""

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from rigbench.benchmark.hub.predictions import parse_json_prediction  # noqa: E402
from rigbench.cli import main  # noqa: E402
from rigbench.models.predict import level_range, resolve_cls, resolve_density  # noqa: E402
from rigbench.models.train import load_run  # noqa: E402
from rigbench.tokenization import get_tokenizer  # noqa: E402
from rigbench.tokenization.quantize import HALF  # noqa: E402

from .shards import write_split_dataset  # noqa: E402


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("pred")
    ds = write_split_dataset(root / "ds", 4, 2)
    run = root / "run"
    code = main(["train", str(ds), "--config", "tiny", "--steps", "2", "--batch-size", "2", "--out", str(run)])
    assert code == 0
    return ds, run


def test_train_command_writes_a_loadable_run(trained):
    _, run = trained
    model, meta = load_run(run)
    assert meta["model"]["name"] == "tiny" and meta["train"]["steps"] == 2
    assert model.config.n_embd == 128 and model.config.vocab_size == get_tokenizer("semantic").vocab.size
    assert [json.loads(x)["step"] for x in (run / "loss.jsonl").read_text().splitlines()] == [2]


def test_predict_writes_valid_scoreable_json_per_test_asset(trained, tmp_path, capsys):
    ds, run = trained
    out = tmp_path / "preds"
    code = main(["predict", str(run), str(ds), "--split", "test", "--density", "1", "--cls", "humanoid-main",
                 "--max-new-tokens", "40", "--out", str(out)])
    assert code == 0
    files = sorted(out.glob("*.json"))
    assert len(files) == 2
    for f in files:
        obj = json.loads(f.read_text())
        assert set(obj) == {"joints", "parents", "names"} and len(obj["names"]) == len(obj["joints"])
        pred = parse_json_prediction(f.stem, str(f), f.read_bytes())
        assert pred.ok, pred
        assert 1 <= len(obj["joints"]) <= 6  # 40 tokens: GROUP + at most 6 tuples - EOS room
    assert "wrote 2 predictions" in capsys.readouterr().out


def test_predict_with_ground_truth_main_bones_keeps_them(trained, tmp_path):
    ds, run = trained
    out = tmp_path / "main"
    assert main(["predict", str(run), str(ds), "--main-bones", "gt", "--max-new-tokens", "20", "--limit", "1",
                 "--out", str(out)]) == 0
    (f,) = list(out.glob("*.json"))
    from rigbench.models.data import iter_rows, skeleton_groups, split_files
    from rigbench.skeleton import Skeleton

    row = next(r for r in iter_rows(split_files(ds, "test")) if r["asset_id"] == f.stem)
    labels, _ = skeleton_groups(row)
    tok = get_tokenizer("semantic")
    sk = Skeleton(np.asarray(row["joints"], float), np.asarray(row["parents"], np.int32), tuple(row["names"]))
    n_main = (len(tok.encode_prefix(sk, labels, row["category"])) - 2) // 6
    got = np.asarray(json.loads(f.read_text())["joints"])
    assert len(got) >= n_main
    # Every given main joint comes back at its bin centre.
    d = np.linalg.norm(got[:, None] - sk.joints[None, [k for k in range(sk.n_joints)]], axis=-1).min(0)
    assert (np.sort(d)[:n_main] <= np.sqrt(3) * HALF / 128 + 1e-6).all()


def test_bad_flags_are_one_line_errors(trained, tmp_path, capsys):
    ds, run = trained
    assert main(["predict", str(run), str(ds), "--density", "9", "--out", str(tmp_path / "x")]) == 1
    assert "--density '9'" in capsys.readouterr().err
    assert main(["predict", str(tmp_path), str(ds), "--out", str(tmp_path / "x")]) == 1
    assert "not a training run" in capsys.readouterr().err
    assert main(["train", str(ds), "--config", "huge", "--steps", "1", "--out", str(tmp_path / "r")]) == 1
    assert "unknown model config 'huge'" in capsys.readouterr().err


def test_resolvers():
    assert resolve_density("auto", 3) is None and resolve_density("3", 3) == 2
    assert resolve_cls("non-humanoid") == 2 and resolve_cls("1") == 1 and resolve_cls("auto") is None


def test_predict_with_a_main_bone_file_and_folder(trained, tmp_path):
    ds, run = trained
    main_joints = [[0.0, -0.2, 0.0], [0.0, 0.0, 0.0], [0.0, 0.2, 0.0], [0.1, 0.2, 0.0]]
    one = tmp_path / "main.json"
    one.write_text(json.dumps({"joints": main_joints, "parents": [-1, 0, 1, 2]}))
    out = tmp_path / "file"
    assert main(["predict", str(run), str(ds), "--main-bones", str(one), "--cls", "humanoid-aux",
                 "--max-new-tokens", "20", "--out", str(out)]) == 0
    for f in out.glob("*.json"):
        got = np.asarray(json.loads(f.read_text())["joints"])
        np.testing.assert_allclose(got[:4], main_joints, atol=HALF / 128 + 1e-6)
    folder = tmp_path / "per_asset"
    folder.mkdir()
    (folder / f"{next(out.glob('*.json')).stem}.json").write_text(one.read_text())
    assert main(["predict", str(run), str(ds), "--main-bones", str(folder), "--max-new-tokens", "20",
                 "--out", str(tmp_path / "x")]) == 1  # the other test asset has no main-bone file


def test_level_range_follows_the_learned_edges(trained):
    _, run = trained
    model, _ = load_run(run)
    e = model.density.edges().detach().tolist()
    assert level_range(model, 0) == (1, int(e[1]))
    assert level_range(model, 1) == (int(e[1]) + 1, int(e[2]))
    assert level_range(model, 2) == (int(e[2]) + 1, None)


def test_predict_constrain_density_keeps_counts_in_the_level(trained, tmp_path):
    ds, run = trained
    out = tmp_path / "dens"
    code = main(["predict", str(run), str(ds), "--split", "test", "--density", "2", "--constrain-density",
                 "--out", str(out)])
    assert code == 0
    model, _ = load_run(run)
    lo, hi = level_range(model, 1)
    for f in sorted(out.glob("*.json")):
        assert lo <= len(json.loads(f.read_text())["joints"]) <= hi


def test_predict_into_a_folder_with_predictions_needs_overwrite(trained, tmp_path, capsys):
    ds, run = trained
    out = tmp_path / "again"
    out.mkdir()
    (out / "stale-asset.json").write_text('{"joints": [[0, 0, 0]], "parents": [-1], "names": ["a"]}')
    args = ["predict", str(run), str(ds), "--split", "test", "--max-new-tokens", "20", "--out", str(out)]
    assert main(args) == 1
    err = capsys.readouterr().err.strip()
    assert "already holds 1 prediction file" in err and "--overwrite" in err and len(err.splitlines()) == 1
    assert (out / "stale-asset.json").exists()
    assert main([*args, "--overwrite"]) == 0
    assert not (out / "stale-asset.json").exists() and len(list(out.glob("*.json"))) == 2


def test_predict_does_not_count_its_own_failures_file(trained, tmp_path, capsys):
    ds, run = trained
    out = tmp_path / "failed-before"
    out.mkdir()
    (out / "failures.jsonl").write_text('{"asset_id": "x", "reason": "malformed_sequence"}\n')  # a run with 0 written
    args = ["predict", str(run), str(ds), "--split", "test", "--max-new-tokens", "20", "--out", str(out)]
    assert main(args) == 0, capsys.readouterr().err
    assert len(list(out.glob("*.json"))) == 2
    assert "x" not in (out / "failures.jsonl").read_text()  # rewritten by this run
