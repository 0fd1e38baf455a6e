"""SIGINT / SIGTERM on real ``rigbench train`` / ``predict`` subprocesses (see tests/test_interrupts.py)."""

import json

import pytest

torch = pytest.importorskip("torch")

from rigbench.cli import main  # noqa: E402

from ..test_interrupts import SIGNALS, interrupt, interrupted_at, start, wait_for  # noqa: E402
from .shards import write_split_dataset  # noqa: E402


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return write_split_dataset(tmp_path_factory.mktemp("ds"), 6, 2)


@pytest.fixture(autouse=True)
def _one_thread_subprocesses(monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")  # the shared 2 cores


def _logged(run):
    path = run / "loss.jsonl"
    return [json.loads(x)["step"] for x in path.read_text().splitlines()] if path.is_file() else []


@pytest.mark.parametrize(("sig", "code"), SIGNALS)
def test_train_interrupted_saves_a_checkpoint_that_resume_continues(dataset, tmp_path, sig, code):
    run = tmp_path / "run"
    argv = ["train", str(dataset), "--out", str(run), "--config", "tiny", "--steps", "100000", "--batch-size", "2",
            "--log-every", "1", "--ckpt-every", "100000", "--device", "cpu"]
    proc = start(argv)
    wait_for(proc, lambda: len(_logged(run)) >= 2, timeout=300)
    status, lines = interrupt(proc, sig)
    assert status == code and lines == ["rigbench: interrupted"]
    state = json.loads((run / "state.json").read_text())  # no checkpoint was due: the interrupt saved one
    assert state["step"] >= 2 and state["step"] == _logged(run)[-1]
    assert not list(run.glob("*.tmp"))
    assert main(argv) == 1  # a rerun into the run folder refuses: --resume or --overwrite
    step = state["step"]
    assert main(["train", str(dataset), "--out", str(run), "--resume", "--steps", str(step + 2)]) == 0
    assert _logged(run)[-3:] == [step, step + 1, step + 2]


@pytest.mark.parametrize(("sig", "code"), SIGNALS)
def test_predict_interrupted_writes_no_prediction_and_reruns(dataset, tmp_path, sig, code):
    run, preds = tmp_path / "run", tmp_path / "preds"
    assert main(["train", str(dataset), "--out", str(run), "--config", "tiny", "--steps", "1", "--batch-size", "2",
                 "--device", "cpu"]) == 0
    argv = ["predict", str(run), str(dataset), "--out", str(preds), "--max-new-tokens", "12", "--device", "cpu"]
    status, lines = interrupted_at("rigbench.models.predict:generate", argv, tmp_path, sig)
    assert status == code and lines == ["rigbench: interrupted"]
    assert not list(preds.iterdir())  # nothing half-written to be scored
    assert main(argv) == 0 and len(list(preds.glob("*.json"))) == 2
    assert (preds / "failures.jsonl").is_file()
