import json

import pytest

from rigbench.cli import main
from rigbench.synth.sample import sample_asset


@pytest.fixture(autouse=True)
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("RIGBENCH_CACHE", str(tmp_path / "cache"))


def test_inspect_json_on_embedded_sample(capsys):
    assert main(["inspect", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    expected = sample_asset()
    for key in ("format", "asset_id", "joints", "parents", "names", "n_vertices", "n_faces",
                "bbox_min", "bbox_max", "normalization", "warnings"):
        assert key in out
    assert out["format"] == "rignet"
    assert len(out["asset_id"]) == 64
    assert out["names"] == list(expected.skeleton.names)
    assert out["parents"] == expected.skeleton.parents.tolist()
    assert out["joints"] == expected.skeleton.joints.tolist()
    assert out["n_faces"] == len(expected.faces)
    assert out["normalization"]["scale"] == pytest.approx(max(
        hi - lo for lo, hi in zip(out["bbox_min"], out["bbox_max"])))


def test_inspect_tree(capsys):
    assert main(["inspect"]) == 0
    out = capsys.readouterr().out
    expected = sample_asset().skeleton
    assert f"{expected.n_joints} joints" in out and expected.names[-1] in out


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["inspect", "missing.fbx"], "missing.fbx: no such file"),
        (["inspect", "x.xyz"], "unsupported file type '.xyz'"),
        (["inspect", "--bogus"], "No such option: --bogus"),
        (["frobnicate"], "No such command"),
    ],
)
def test_user_errors_are_one_line(capsys, argv, needle):
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert needle in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_help_has_example(capsys):
    assert main(["inspect", "--help"]) == 0
    assert "Example: rigbench inspect" in capsys.readouterr().out


def test_main_job_curates_the_embedded_sample(tmp_path, monkeypatch, capsys):
    import pyarrow.parquet as pq

    monkeypatch.chdir(tmp_path)
    assert main(["curate", "--workers", "1"]) == 0
    out = tmp_path / "rigbench-sample"
    assert (out / "index.json").is_file()
    rows = pq.read_table(out / "manifest.parquet").to_pylist()
    rejected = {r["reason"] for r in rows if r["status"] == "rejected"}
    assert rejected == {"terminal_outside_mesh", "too_few_joints", "multiple_roots"}  # the sample's defects
    assert sum(r["status"] == "accepted" for r in rows) == 21
    assert "21 accepted" in capsys.readouterr().out


def test_curate_needs_out_when_raw_given(tmp_path, capsys):
    assert main(["curate", str(tmp_path)]) == 1
    assert "missing argument OUT" in capsys.readouterr().err


@pytest.fixture
def split_ds(tmp_path):
    from rigbench.split.assign import Amount, SplitConfig
    from rigbench.split.run import run_split

    from .split.split_synth import synth_assets, write_dataset

    out = write_dataset(tmp_path / "ds", synth_assets(30, seed=1))
    run_split(out, SplitConfig(test=Amount(fraction=0.25)))
    return out


@pytest.mark.parametrize("kind", ["centroid", "retrieval"])
def test_baseline_into_a_folder_with_predictions_needs_overwrite(split_ds, tmp_path, capsys, kind):
    preds = tmp_path / "preds"
    args = ["baseline", kind, str(split_ds), "--out", str(preds)]
    assert main(args) == 0
    n = len(list(preds.glob("*.json")))
    stale = preds / f"{'0' * 64}.json"  # an asset no longer in the split: it would be scored as unknown
    stale.write_text('{"joints": [[0, 0, 0]], "parents": [-1], "names": ["a"]}')
    capsys.readouterr()
    assert main(args) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"already holds {n + 1} prediction file(s)" in err[0] and "--overwrite" in err[0]
    assert main([*args, "--overwrite"]) == 0
    assert not stale.exists() and len(list(preds.glob("*.json"))) == n


def test_score_ignores_its_own_and_predicts_bookkeeping_files(split_ds, tmp_path, capsys):
    import json

    preds = tmp_path / "preds"
    assert main(["baseline", "centroid", str(split_ds), "--out", str(preds)]) == 0
    (preds / "failures.jsonl").write_text("")
    results = preds / "results.parquet"  # the results and summary written into the predictions folder
    args = ["score", str(preds), "--gt", str(split_ds), "--out", str(results), "--bootstrap", "10"]
    assert main(args) == 0
    first = json.loads((preds / "results.summary.json").read_text())
    assert main(args) == 0  # scored again: results.summary.json is no prediction for an asset "results.summary"
    again = json.loads((preds / "results.summary.json").read_text())
    assert again["unknown_ids"] == first["unknown_ids"] == []
    assert again["counts"]["assets"] == first["counts"]["assets"] > 0


def test_inspect_archive_lists_members(tmp_path, capsys):
    import zipfile

    from rigbench.formats.writing import save

    save(sample_asset(), tmp_path / "hero.glb")
    pack = tmp_path / "pack.zip"
    with zipfile.ZipFile(pack, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.write(tmp_path / "hero.glb", "chars/hero.glb")
        zf.writestr("chars/skin.png", b"\x89PNG\r\n\x1a\n")
        zf.writestr("old/ship.3ds", b"MM\x00\x00")
        zf.writestr("../evil.fbx", b"x")
    assert main(["inspect", str(pack)]) == 0
    out = capsys.readouterr().out
    assert "4 member(s), 1 loadable" in out
    lines = {line.split()[0]: line.split()[1:3] for line in out.splitlines()[1:] if line.startswith("  ")}
    assert lines["chars/hero.glb"] == ["gltf", "load"]
    assert lines["chars/skin.png"] == ["texture", "not_an_asset"]
    assert lines["old/ship.3ds"] == ["3ds", "rejected"]
    assert lines["../evil.fbx"] == ["unsafe_member_path", "rejected"]
    assert f"rigbench inspect '{pack}!/chars/hero.glb'" in out
    assert main(["inspect", str(pack), "--json"]) == 0
    listing = json.loads(capsys.readouterr().out)
    assert listing["loadable"] == 1 and [r["member"] for r in listing["members"]] == sorted(lines)
    # The member itself still loads; a broken archive is one line and exit 1.
    assert main(["inspect", f"{pack}!/chars/hero.glb", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["format"] == "gltf"
    (tmp_path / "bad.zip").write_bytes(b"PK\x03\x04garbage")
    assert main(["inspect", str(tmp_path / "bad.zip")]) == 1
    assert "bad.zip: cannot open archive" in capsys.readouterr().err
