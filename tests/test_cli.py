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
