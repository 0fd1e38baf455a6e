"""Training loop for the skeleton generator (nanoGPT ``train.py`` form).

One process (CPU, or one GPU)::

    rigbench train out/ --tokenizer semantic --config tiny --steps 2000 --out runs/tiny/

Several GPUs or nodes (DistributedDataParallel; each rank reads its own
shards; gloo on CPU, NCCL on GPU)::

    torchrun --nproc_per_node 4 -m rigbench.cli train out/ --config opt-350m --steps 100000 --out runs/350m/

AdamW (weight decay on matrices only), linear warm-up then cosine decay to
``min_lr``, gradient clipping, bf16 autocast on CUDA, seeded. The run folder::

    RUN/config.json             model + train config, tokenizer (written first)
    RUN/model.safetensors       weights
    RUN/optimizer.safetensors   AdamW moments and the RNG state
    RUN/state.json              step and each rank's stream position (written last)
    RUN/loss.jsonl, loss.png    one line per logged step; the curve

``--resume`` reloads all of it and continues to ``--steps``: on CPU the loss
curve equals the uninterrupted run's. Ctrl-C (SIGINT) or SIGTERM lets the
current step finish, saves a checkpoint there (one process) and ends the
run; ``--resume`` continues it. An existing run folder is never trained
over without ``--resume`` or ``--overwrite``. ``config.json`` records the
dataset and split fingerprints (``source``): a run is not resumed on, nor
used to predict on, another generation of the same dataset.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch

from ..dataset.generations import check_labels_current, check_source, source_of
from ..errors import RigbenchError
from ..interrupts import Interrupted, deferred
from ..tokenization import get_tokenizer
from ..tokenization.quantize import check_range, quant_range
from ..version import __version__
from .config import ModelConfig, get_config
from .data import Augment, ShardStream, StreamState, split_files
from .decoder import SkeletonModel

__all__ = ["RUN_FILES", "TrainConfig", "TrainSummary", "check_run_data", "load_run", "lr_at", "train"]

# What a run folder holds (module doc); --overwrite removes these and nothing else.
RUN_FILES = ("config.json", "model.safetensors", "optimizer.safetensors", "state.json", "loss.jsonl", "loss.png")


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation and bookkeeping; CLI flags map to these fields."""

    steps: int = 1000
    batch_size: int = 8  # per rank
    lr: float = 1e-3
    min_lr: float = 1e-4
    warmup: int = 50
    weight_decay: float = 0.1
    beta1: float = 0.9
    beta2: float = 0.95
    grad_clip: float = 1.0
    seed: int = 0
    tokenizer: str = "semantic"
    bins: int = 128
    split: str = "train"
    augment: bool = True
    rotate_deg: float = 15.0  # augmentation: rotation about the up axis in [-r, r] (0: none)
    bucket: int = 8  # batches per length-bucketing pool (1: none); less padding, same rows per epoch
    log_every: int = 10
    ckpt_every: int = 500


@dataclass
class TrainSummary:
    run: Path
    step: int
    last_loss: float
    tokens: int
    seconds: float
    skipped: int
    model: SkeletonModel


def lr_at(step: int, c: TrainConfig) -> float:
    """Learning rate of (0-based) ``step``: linear warm-up, then cosine to ``min_lr`` at ``steps``."""
    if step < c.warmup:
        return c.lr * (step + 1) / c.warmup
    frac = min(1.0, (step - c.warmup) / max(1, c.steps - c.warmup))
    return c.min_lr + 0.5 * (1.0 + math.cos(math.pi * frac)) * (c.lr - c.min_lr)


def _optimizer(model: SkeletonModel, c: TrainConfig, fused: bool) -> torch.optim.AdamW:
    params = [p for p in model.parameters() if p.requires_grad]
    decay = [p for p in params if p.dim() >= 2]
    other = [p for p in params if p.dim() < 2]  # biases, norms, density cutpoints
    groups = [{"params": decay, "weight_decay": c.weight_decay}, {"params": other, "weight_decay": 0.0}]
    return torch.optim.AdamW(groups, lr=c.lr, betas=(c.beta1, c.beta2), fused=fused or None)


# -- checkpoints --------------------------------------------------------------
def _write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    os.replace(tmp, path)


def _save(run: Path, model: SkeletonModel, opt: torch.optim.Optimizer, step: int, streams: list) -> None:
    from safetensors.torch import save_file, save_model

    _write_atomic(run / "model.safetensors", lambda p: save_model(model, str(p)))
    tensors = {"rng.torch": torch.get_rng_state()}
    for pid, st in opt.state_dict()["state"].items():  # pid: the parameter's index in param_groups order
        for k, v in st.items():
            tensors[f"{pid}.{k}"] = torch.as_tensor(v).detach().cpu().contiguous()
    _write_atomic(run / "optimizer.safetensors", lambda p: save_file(tensors, str(p)))
    state = {"step": step, "streams": [dataclasses.astuple(s) for s in streams]}
    _write_atomic(run / "state.json", lambda p: p.write_text(json.dumps(state)))


def _load_optimizer(run: Path, opt: torch.optim.Optimizer) -> None:
    from safetensors.torch import load_file

    tensors = load_file(str(run / "optimizer.safetensors"))
    sd = opt.state_dict()
    ids = [i for g in sd["param_groups"] for i in g["params"]]
    state: dict = {}
    for pid in ids:
        keys = [k for k in tensors if k.startswith(f"{pid}.")]
        if keys:
            state[pid] = {k.split(".", 1)[1]: tensors[k] for k in keys}
    sd["state"] = state
    opt.load_state_dict(sd)
    torch.set_rng_state(tensors["rng.torch"])


def load_run(run: str | Path, map_location: str = "cpu") -> tuple[SkeletonModel, dict]:
    """A trained model and its ``config.json`` from a run folder; one-line error if incomplete."""
    from safetensors import SafetensorError
    from safetensors.torch import load_model

    run = Path(run)
    cfg_path, weights = run / "config.json", run / "model.safetensors"
    if not cfg_path.is_file() or not weights.is_file():
        raise RigbenchError(f"{run}: not a training run (needs config.json and model.safetensors)")
    try:
        meta = json.loads(cfg_path.read_text())
        mcfg = ModelConfig.from_dict({**meta["model"], "encoder_checkpoint": None})
    except (ValueError, KeyError, TypeError) as err:
        raise RigbenchError(f"{cfg_path}: unreadable run config ({err})") from err
    model = SkeletonModel(mcfg)
    try:
        load_model(model, str(weights), device=map_location)
    except (RuntimeError, OSError, SafetensorError) as err:
        raise RigbenchError(f"{weights}: weights do not fit the run's config ({str(err).splitlines()[0]})") from err
    check_range(meta.get("tokenizer", {}).get("range"), f"{run}: this model's tokens were",
                "retrain it with this rigbench (rigbench train)")
    return model.to(map_location), meta


def _prepare_run(run: Path, resume: bool, overwrite: bool) -> None:
    """Refuse to train over an existing run unless ``resume`` or ``overwrite`` (which clears its files first)."""
    if resume and overwrite:
        raise RigbenchError("--resume and --overwrite exclude each other: continue the run or start it over")
    if resume:
        return
    if run.exists() and not run.is_dir():
        raise RigbenchError(f"{run}: exists and is not a folder")
    old = [run / name for name in RUN_FILES if (run / name).exists()]
    if old and not overwrite:
        raise RigbenchError(f"{run}: already holds a training run ({', '.join(p.name for p in old)}); "
                            "pass --resume to continue it or --overwrite to start it over")
    for path in old:
        path.unlink(missing_ok=True)


def check_run_data(run: str | Path, meta: dict, data: str | Path) -> None:
    """Refuse ``data`` for the run ``run`` when it is the run's own dataset at another generation.

    A run records the dataset and split fingerprints it trained on; on the
    same dataset folder a changed split could put training assets in the
    test split, so predicting there is refused until the run is retrained.
    Another dataset folder is another benchmark: allowed.
    """
    trained_on = meta.get("data")
    if not trained_on or Path(trained_on).resolve() != Path(data).resolve() or not meta.get("source"):
        return
    check_source(data, meta["source"], f"run {run}", f"rigbench train {data} --out {run} --overwrite")


def _plot(run: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lines = [json.loads(x) for x in (run / "loss.jsonl").read_text().splitlines() if x.strip()]
    if not lines:
        return
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot([r["step"] for r in lines], [r["loss"] for r in lines], lw=1)
    ax.set(xlabel="step", ylabel="training loss", yscale="log", title=run.name)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(run / "loss.png", dpi=110)
    plt.close(fig)


# -- the loop -------------------------------------------------------------------
def _step(model, net: SkeletonModel, opt: torch.optim.Optimizer, batch: dict, dev: str, cuda: bool, lr: float,
          tcfg: TrainConfig) -> tuple[float, torch.Tensor, float, dict]:
    """One optimisation step on ``batch``; (loss, grad norm, lr, loss parts)."""
    batch = {k: v.to(dev, non_blocking=True) for k, v in batch.items()}
    for g in opt.param_groups:
        g["lr"] = lr
    with torch.autocast("cuda", dtype=torch.bfloat16, enabled=cuda):
        _, loss, parts = model(batch["points"], batch["normals"], batch["cls"], batch["n_joints"],
                               batch["idx"], batch["targets"])
    opt.zero_grad(set_to_none=True)
    loss.backward()
    norm = torch.nn.utils.clip_grad_norm_(net.parameters(), tcfg.grad_clip)
    opt.step()
    return float(loss.detach()), norm, lr, parts


def _dist() -> tuple[int, int, bool]:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return 0, 1, False
    import torch.distributed as dist

    started = not dist.is_initialized()
    if started:
        dist.init_process_group(backend="nccl" if torch.cuda.is_available() else "gloo")
    return dist.get_rank(), dist.get_world_size(), started


def train(data: str | Path, run: str | Path, tcfg: TrainConfig, model: str | ModelConfig = "tiny", *,
          resume: bool = False, overwrite: bool = False, device: str | None = None,
          progress: Callable[[int, float], None] | None = None) -> TrainSummary:
    """Train on ``data``'s split shards into ``run``; returns where it ended (see module doc).

    Raises ``rigbench.interrupts.Interrupted`` after saving a checkpoint when
    SIGINT / SIGTERM arrives (with ``rigbench.interrupts.install()`` in force).
    """
    import torch.distributed as dist

    run = Path(run)
    if int(os.environ.get("RANK", "0")) == 0:  # one rank decides (and clears): the others would race it
        _prepare_run(run, resume, overwrite)
    rank, world, started = _dist()
    dev = device or (f"cuda:{int(os.environ.get('LOCAL_RANK', '0'))}" if torch.cuda.is_available() else "cpu")
    cuda = dev.startswith("cuda")
    tok = get_tokenizer(tcfg.tokenizer, bins=tcfg.bins)
    if resume:
        if not (run / "state.json").is_file():
            raise RigbenchError(f"{run}: nothing to resume (no state.json); train without --resume first")
        try:
            meta = json.loads((run / "config.json").read_text())
            mcfg = ModelConfig.from_dict(meta["model"])
            saved = TrainConfig(**meta["train"])
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise RigbenchError(f"{run}: unreadable config.json, cannot resume ({err})") from err
        tcfg = dataclasses.replace(saved, steps=tcfg.steps)
        tok = get_tokenizer(tcfg.tokenizer, bins=tcfg.bins)
        split_files(data, tcfg.split)  # a stale split is refused before the run's source is compared
        if meta.get("source"):  # runs from before fingerprints cannot be checked; as before, they resume
            check_source(data, meta["source"], f"run {run}", f"rigbench train {data} --out {run} --overwrite")
    else:
        mcfg = get_config(model, vocab_size=tok.vocab.size, bins=tok.bins) if isinstance(model, str) else model
        if mcfg.vocab_size != tok.vocab.size or mcfg.bins != tok.bins:
            raise RigbenchError(f"model vocab {mcfg.vocab_size} ({mcfg.bins} bins) != tokenizer "
                               f"{tcfg.tokenizer!r} vocab {tok.vocab.size} ({tok.bins} bins)")
    files = split_files(data, tcfg.split)
    check_labels_current(data)  # rows without labels would be labelled on the fly by another labeler
    torch.manual_seed(tcfg.seed)  # same initial weights on every rank
    net = SkeletonModel(mcfg).to(dev)
    opt = _optimizer(net, tcfg, fused=cuda)
    step, positions = 0, [StreamState()] * world
    if resume:
        from safetensors.torch import load_model

        load_model(net, str(run / "model.safetensors"), device=dev)
        _load_optimizer(run, opt)
        state = json.loads((run / "state.json").read_text())
        step = int(state["step"])
        positions = [StreamState(*s) for s in state["streams"]]
        if len(positions) != world:
            raise RigbenchError(f"{run}: saved with {len(positions)} ranks, resumed with {world}")
    elif rank == 0:
        run.mkdir(parents=True, exist_ok=True)
        meta = {"model": mcfg.to_dict(), "train": dataclasses.asdict(tcfg),
                "tokenizer": {"name": tcfg.tokenizer, "bins": tcfg.bins, "range": quant_range()}, "data": str(data),
                "source": source_of(data, split=True),
                "created_by": f"rigbench {__version__}", "world_size": world}
        (run / "config.json").write_text(json.dumps(meta, indent=2))
        (run / "loss.jsonl").write_text("")
    if rank == 0 and resume:  # drop log lines past the checkpoint: the resumed run rewrites them
        kept = [x for x in (run / "loss.jsonl").read_text().splitlines() if x.strip() and json.loads(x)["step"] <= step]
        (run / "loss.jsonl").write_text("".join(x + "\n" for x in kept))
    aug = Augment(rotate_deg=tcfg.rotate_deg) if tcfg.augment else Augment.none()
    stream = ShardStream(files, tok, n_points=mcfg.n_points, block_size=mcfg.block_size, seed=tcfg.seed,
                         rank=rank, world=world, aug=aug)
    ddp = world > 1
    model = torch.nn.parallel.DistributedDataParallel(net, device_ids=[dev] if cuda else None) if ddp else net
    batches = stream.batches(tcfg.batch_size, positions[rank], pool=tcfg.bucket)
    pos = positions[rank]
    tokens, loss_v, t0 = 0, float("nan"), time.perf_counter()
    model.train()
    done, saved = pos, step  # the stream position after the last finished step; the last checkpoint
    try:
        while step < tcfg.steps:
            batch, pos = next(batches)
            with deferred():  # a signal waits for the step (and its log line, checkpoint) to finish
                loss_v, norm, lr, parts = _step(model, net, opt, batch, dev, cuda, lr_at(step, tcfg), tcfg)
                step += 1
                done = pos
                tokens += int((batch["targets"] >= 0).sum()) * world
                if ddp:
                    t = torch.tensor([loss_v], device=dev)
                    dist.all_reduce(t)
                    loss_v = float(t) / world
                if rank == 0 and (step % tcfg.log_every == 0 or step == tcfg.steps):
                    rec = {"step": step, "loss": loss_v, "lm": float(parts["lm"]), "aux": float(parts["aux"]),
                           "lr": lr, "grad_norm": float(norm), "tokens": tokens,
                           "elapsed_s": round(time.perf_counter() - t0, 3)}
                    with (run / "loss.jsonl").open("a") as f:
                        f.write(json.dumps(rec) + "\n")
                if step % tcfg.ckpt_every == 0 or step == tcfg.steps:
                    everyone = [pos] * world
                    if ddp:
                        dist.all_gather_object(everyone, pos)
                    if rank == 0:
                        _save(run, net, opt, step, everyone)
                        _plot(run)
                    saved = step
            if progress is not None and rank == 0:
                progress(step, loss_v)
    except Interrupted:
        if world == 1 and step > saved:  # one process: a checkpoint at the last finished step, for --resume
            with deferred():
                _save(run, net, opt, step, [done])
                _plot(run)
        raise
    if ddp:
        dist.barrier()
    if started:
        dist.destroy_process_group()
    return TrainSummary(run, step, loss_v, tokens, time.perf_counter() - t0, stream.skipped, net)
