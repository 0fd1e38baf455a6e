"""SIGINT / SIGTERM on real ``rigbench`` subprocesses: status 130 / 143, one line, and a clean rerun.

curate is interrupted for real mid-run (its workers have written part of
the cache); split, label, tokenize and score stop at a pinned point inside
the command (``tests.interrupt_hook``), so the signal always lands while
their temporaries exist. train and predict: tests/models/test_interrupts.py.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rigbench.cli import main
from rigbench.dataset.reader import open_dataset
from rigbench.errors import RigbenchError
from rigbench.split.assign import Amount, SplitConfig
from rigbench.split.run import run_split

from .split.split_synth import synth_assets, write_dataset

ROOT = Path(__file__).resolve().parents[1]
SIGNALS = [(signal.SIGINT, 130), (signal.SIGTERM, 143)]


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}


def start(argv: list[str], hook: str | None = None, ready: Path | None = None) -> subprocess.Popen:
    """``rigbench ARGV`` in a subprocess (stopping at ``hook`` when given, see tests.interrupt_hook)."""
    if hook is None:
        cmd = [sys.executable, "-m", "rigbench.cli", *argv]
    else:
        cmd = [sys.executable, "-m", "tests.interrupt_hook", hook, str(ready), "--", *argv]
    return subprocess.Popen(cmd, cwd=ROOT, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for(proc: subprocess.Popen, done, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not done():
        if proc.poll() is not None:
            _, err = proc.communicate()
            pytest.fail(f"the command ended (status {proc.returncode}) before the signal: {err[-2000:]}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail("the command never reached the point to interrupt")
        time.sleep(0.02)


def interrupt(proc: subprocess.Popen, sig: int) -> tuple[int, list[str]]:
    """Send ``sig``; the exit status and the stderr lines."""
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail("the command did not stop within 60 s of the signal")
    return proc.returncode, [line for line in err.splitlines() if line.strip()]


def interrupted_at(hook: str, argv: list[str], tmp_path: Path, sig: int) -> tuple[int, list[str]]:
    ready = tmp_path / f"ready-{sig}"
    proc = start(argv, hook, ready)
    wait_for(proc, ready.exists)
    return interrupt(proc, sig)


@pytest.mark.parametrize(("sig", "code"), SIGNALS)
def test_curate_interrupted_mid_run_exits_with_the_signal_and_resumes(tmp_path, sig, code):
    from rigbench.synth.write import write_synth

    raw, out = tmp_path / "raw", tmp_path / "out"
    write_synth(raw, 48, seed=5, formats=("glb",), posed=0.0)
    proc = start(["curate", str(raw), str(out), "--workers", "1", "--timeout", "60"])
    wait_for(proc, lambda: len(list((out / ".cache").glob("*/*.row"))) >= 2 if (out / ".cache").is_dir() else False)
    status, lines = interrupt(proc, sig)
    assert status == code and lines == ["rigbench: interrupted"]
    cached = len(list((out / ".cache").glob("*/*.row")))
    assert 2 <= cached < 48  # stopped mid-run
    assert not (out / "index.json").exists()  # never looks complete
    assert not list(out.rglob("*.tmp"))
    with pytest.raises(RigbenchError, match="interrupted: rerun it to resume"):
        open_dataset(out)
    assert main(["curate", str(raw), str(out), "--workers", "1"]) == 0  # the rerun resumes
    ds = open_dataset(out)
    assert ds.counts["accepted"] == 48 and ds.index["fingerprint"]


@pytest.fixture
def split_ds(tmp_path) -> Path:
    out = write_dataset(tmp_path / "ds", synth_assets(60, seed=2))
    run_split(out, SplitConfig(test=Amount(fraction=0.25)))
    return out


def _no_temporaries(root: Path) -> None:
    left = [p for p in root.rglob("*") if ".tmp" in p.name]
    assert not left, left


@pytest.mark.parametrize(("sig", "code"), SIGNALS)
def test_split_interrupted_keeps_the_old_split_and_reruns(split_ds, tmp_path, sig, code):
    before = (split_ds / "splits" / "index.json").read_bytes()
    status, lines = interrupted_at("rigbench.split.run:_write_assignment", ["split", str(split_ds), "--fresh",
                                                                             "--test", "0.5"], tmp_path, sig)
    assert status == code and lines == ["rigbench: interrupted"]
    _no_temporaries(split_ds)
    assert (split_ds / "splits" / "index.json").read_bytes() == before  # the old split, whole
    open_dataset(split_ds, index_dir="splits", verify=True)
    assert main(["split", str(split_ds), "--fresh", "--test", "0.5"]) == 0
    assert open_dataset(split_ds, index_dir="splits").index["counts"]["test"] == 30


@pytest.mark.parametrize(("sig", "code"), SIGNALS)
def test_label_interrupted_leaves_the_dataset_readable_and_reruns(split_ds, tmp_path, sig, code):
    status, lines = interrupted_at("rigbench.tokenization.dataset_ops:_write_temp", ["label", str(split_ds)],
                                   tmp_path, sig)
    assert status == code and lines == ["rigbench: interrupted"]
    _no_temporaries(split_ds)
    assert "labels" not in open_dataset(split_ds, verify=True).index  # untouched: not half-labelled
    assert main(["label", str(split_ds)]) == 0
    assert open_dataset(split_ds, verify=True).table(["labels"]).column(0).null_count == 0


@pytest.mark.parametrize(("sig", "code"), SIGNALS)
def test_tokenize_interrupted_writes_no_token_set_and_reruns(split_ds, tmp_path, sig, code):
    argv = ["tokenize", str(split_ds), "--scheme", "dfs", "--split", "train", "--write"]
    status, lines = interrupted_at("rigbench.tokenization.token_shards:_finish", argv, tmp_path, sig)
    assert status == code and lines == ["rigbench: interrupted"]
    assert not (split_ds / "tokens" / "dfs-128").exists()
    assert not [p for p in (split_ds / "tokens").iterdir()]  # the temporary folder went with it
    assert main(argv) == 0
    from rigbench.tokenization.token_shards import token_set

    assert token_set(split_ds, "dfs").index["counts"]["rows"] == 45


@pytest.mark.parametrize(("sig", "code"), SIGNALS)
def test_score_interrupted_writes_no_results_and_reruns(split_ds, tmp_path, sig, code):
    preds, results = tmp_path / "preds", tmp_path / "results.parquet"
    assert main(["baseline", "centroid", str(split_ds), "--out", str(preds)]) == 0
    argv = ["score", str(preds), "--gt", str(split_ds), "--out", str(results), "--bootstrap", "10"]
    status, lines = interrupted_at("rigbench.benchmark.scoring:write_results", argv, tmp_path, sig)
    assert status == code and lines == ["rigbench: interrupted"]
    assert not results.exists()
    assert main(argv) == 0 and results.is_file()


def test_a_second_signal_during_cleanup_ends_at_once(tmp_path):
    """A cleanup that hangs after the first Ctrl-C: the second one ends the process, still one line."""
    script = ("import time, rigbench.interrupts as i\n"
              "i.install()\n"
              "try:\n    print('ready', flush=True); time.sleep(60)\n"
              "finally:\n    time.sleep(60)\n")
    proc = subprocess.Popen([sys.executable, "-c", script], env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    proc.send_signal(signal.SIGINT)
    time.sleep(0.5)
    status, lines = interrupt(proc, signal.SIGTERM)
    assert status == 143 and lines == ["rigbench: interrupted"]


def test_deferred_holds_the_signal_until_the_section_ends():
    from rigbench import interrupts

    old = {s: signal.getsignal(s) for s in interrupts.SIGNALS}
    try:
        interrupts.install()
        finished = []
        with pytest.raises(interrupts.Interrupted) as err:
            with interrupts.deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)  # the handler has run: held, not raised
                finished.append(True)
        assert finished == [True] and err.value.signum == signal.SIGTERM
        assert interrupts.exit_code(err.value.signum) == 143
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def test_main_keeps_an_exit_code_typer_returns(monkeypatch):
    """The installed typer returns ``Exit(130)`` as a value in non-standalone mode; main used to drop it."""
    import typer

    import rigbench.cli as cli

    class Command:
        def main(self, **kwargs):
            return 130

    monkeypatch.setattr(typer.main, "get_command", lambda app: Command())
    assert cli.main(["curate"]) == 130
