import json
import re
import socket

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from rigbench.errors import RigbenchError  # noqa: E402
from rigbench.models.config import get_config  # noqa: E402
from rigbench.models.train import TrainConfig, load_run, lr_at, train  # noqa: E402

from .shards import write_split_dataset  # noqa: E402

MODEL = get_config("tiny", n_points=64, n_embd=64, n_latents=8, block_size=512)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return write_split_dataset(tmp_path_factory.mktemp("ds"), 8, 2)


def _losses(run):
    return [json.loads(x) for x in (run / "loss.jsonl").read_text().splitlines()]


class _Interrupt(Exception):
    pass


def test_resume_continues_the_uninterrupted_loss_curve(dataset, tmp_path):
    cfg = TrainConfig(steps=6, batch_size=3, warmup=2, log_every=1, ckpt_every=3, seed=1)
    full = train(dataset, tmp_path / "full", cfg, MODEL)

    def crash(step, loss):
        if step == 4:
            raise _Interrupt  # after the step-3 checkpoint, like a killed job
    with pytest.raises(_Interrupt):
        train(dataset, tmp_path / "cut", cfg, MODEL, progress=crash)
    assert json.loads((tmp_path / "cut" / "state.json").read_text())["step"] == 3
    resumed = train(dataset, tmp_path / "cut", TrainConfig(steps=6), resume=True)
    a, b = _losses(tmp_path / "full"), _losses(tmp_path / "cut")
    assert [r["step"] for r in b] == [1, 2, 3, 4, 5, 6]
    np.testing.assert_allclose([r["loss"] for r in b], [r["loss"] for r in a], rtol=0, atol=1e-6)
    for p, q in zip(full.model.parameters(), resumed.model.parameters()):
        torch.testing.assert_close(p, q, rtol=0, atol=1e-6)
    for name in ("config.json", "model.safetensors", "optimizer.safetensors", "loss.png"):
        assert (tmp_path / "cut" / name).is_file()
    model, meta = load_run(tmp_path / "cut")
    assert meta["tokenizer"] == {"name": "semantic", "bins": 128, "range": [-0.5625, 0.5625]}
    assert model.config.n_embd == 64
    # a run whose bins meant another range (rigbench before the 1/16 margin) decodes elsewhere: refused
    meta["tokenizer"]["range"] = [-0.5, 0.5]
    (tmp_path / "cut" / "config.json").write_text(json.dumps(meta))
    with pytest.raises(RigbenchError, match=r"tokens were quantized over \[-0.5, 0.5\], this rigbench quantizes"):
        load_run(tmp_path / "cut")


def test_resume_without_a_checkpoint_is_a_one_line_error(dataset, tmp_path):
    with pytest.raises(RigbenchError, match="nothing to resume"):
        train(dataset, tmp_path / "none", TrainConfig(steps=2), resume=True)


def test_a_tiny_model_overfits_eight_skeletons(dataset, tmp_path):
    cfg = TrainConfig(steps=100, batch_size=8, lr=5e-3, min_lr=5e-4, warmup=10, weight_decay=0.0, augment=False,
                      bucket=1, log_every=10, ckpt_every=1000)
    model = get_config("tiny", n_points=256, n_embd=64)  # every point of the fixture: the same cloud each epoch
    train(dataset, tmp_path / "fit", cfg, model)
    log = _losses(tmp_path / "fit")
    assert log[0]["lm"] > 2.0
    assert log[-1]["lm"] < 0.1, log[-1]


def test_lr_schedule_warms_up_then_decays_to_min_lr():
    c = TrainConfig(steps=100, lr=1e-3, min_lr=1e-4, warmup=10)
    assert lr_at(0, c) == pytest.approx(1e-4) and lr_at(9, c) == pytest.approx(1e-3)
    assert lr_at(55, c) == pytest.approx(5.5e-4)
    assert lr_at(100, c) == pytest.approx(1e-4)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ddp_worker(rank, world, port, dataset, run, out):
    import os

    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), RANK=str(rank), WORLD_SIZE=str(world),
                      LOCAL_RANK=str(rank))
    torch.set_num_threads(1)
    cfg = TrainConfig(steps=3, batch_size=2, warmup=1, log_every=1, ckpt_every=3)
    summary = train(dataset, run, cfg, MODEL)
    flat = torch.cat([p.detach().reshape(-1) for p in summary.model.parameters()]).numpy()
    np.save(out / f"rank{rank}.npy", flat)


def test_ddp_on_gloo_two_cpu_ranks_agree(dataset, tmp_path):
    import torch.multiprocessing as mp

    mp.spawn(_ddp_worker, args=(2, _free_port(), dataset, tmp_path / "run", tmp_path), nprocs=2, join=True)
    a, b = np.load(tmp_path / "rank0.npy"), np.load(tmp_path / "rank1.npy")
    assert np.array_equal(a, b)
    torch.manual_seed(0)
    from rigbench.models.decoder import SkeletonModel

    init = torch.cat([p.detach().reshape(-1) for p in SkeletonModel(MODEL).parameters()]).numpy()
    assert not np.allclose(a, init)  # it trained
    meta = json.loads((tmp_path / "run" / "config.json").read_text())
    state = json.loads((tmp_path / "run" / "state.json").read_text())
    assert meta["world_size"] == 2 and state["step"] == 3 and len(state["streams"]) == 2
    assert [r["step"] for r in _losses(tmp_path / "run")] == [1, 2, 3]


def test_train_into_an_existing_run_needs_resume_or_overwrite(dataset, tmp_path):
    run = tmp_path / "run"
    cfg = TrainConfig(steps=2, batch_size=2, warmup=1, log_every=1)
    train(dataset, run, cfg, MODEL)
    before = (run / "model.safetensors").read_bytes()
    with pytest.raises(RigbenchError, match=r"already holds a training run .*--resume .*--overwrite"):
        train(dataset, run, cfg, MODEL)
    assert (run / "model.safetensors").read_bytes() == before  # untouched
    with pytest.raises(RigbenchError, match="exclude each other"):
        train(dataset, run, cfg, MODEL, resume=True, overwrite=True)
    (run / "notes.txt").write_text("mine")
    train(dataset, run, TrainConfig(steps=1, batch_size=2, warmup=1, log_every=1, seed=3), MODEL, overwrite=True)
    assert [r["step"] for r in _losses(run)] == [1] and (run / "notes.txt").read_text() == "mine"


def test_a_run_records_its_data_and_refuses_another_generation(dataset, tmp_path):
    from rigbench.dataset.generations import StaleError, dataset_fingerprint, split_fingerprint
    from rigbench.models.train import check_run_data

    run = tmp_path / "run"
    train(dataset, run, TrainConfig(steps=1, batch_size=2, warmup=1, ckpt_every=1), MODEL)
    meta = json.loads((run / "config.json").read_text())
    assert meta["source"] == {"dataset": dataset_fingerprint(dataset), "split": split_fingerprint(dataset)}
    check_run_data(run, meta, dataset)  # the same generation: fine
    # A re-split of the same dataset (its split fingerprint changes):
    resplit = tmp_path / "resplit"
    import shutil

    shutil.copytree(dataset, resplit)
    index = json.loads((resplit / "splits" / "index.json").read_text())
    (resplit / "splits" / "index.json").write_text(json.dumps({**index, "fingerprint": "f" * 64}))
    moved = {**meta, "data": str(resplit)}
    with pytest.raises(StaleError, match=re.escape(f"rigbench train {resplit} --out {run} --overwrite")):
        check_run_data(run, moved, resplit)
    with pytest.raises(StaleError, match="stale run"):
        train(resplit, run, TrainConfig(steps=2), resume=True)
    check_run_data(run, meta, resplit)  # another dataset folder than the run's: another benchmark, allowed
