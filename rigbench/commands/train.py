"""``rigbench train`` and ``rigbench predict``: the reference model (rigbench.models)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ..errors import RigbenchError

__all__ = ["predict", "register", "train"]


def _need_torch() -> None:
    try:
        import safetensors  # noqa: F401
        import torch  # noqa: F401
    except ImportError as err:
        raise RigbenchError(f"the model commands need torch and safetensors: pip install 'rigbench[train]' ({err})"
                            ) from err


def train(
    data: Annotated[Path, typer.Argument(help="Curated dataset with split shards (OUT/splits)")],
    out: Annotated[Path, typer.Option("--out", help="Run folder (checkpoints, config.json, loss.jsonl, loss.png)")],
    tokenizer: Annotated[str, typer.Option(help="Tokenization scheme (semantic, dfs, semantic-bfs, ...)")] = "semantic",
    config: Annotated[str, typer.Option(help="Model size: tiny, small, opt-350m")] = "tiny",
    steps: Annotated[int, typer.Option(min=1, help="Total optimisation steps (with --resume: the new total)")] = 1000,
    batch_size: Annotated[int, typer.Option(min=1, help="Sequences per step and rank")] = 8,
    lr: Annotated[float, typer.Option(min=0.0, help="Peak learning rate")] = 1e-3,
    warmup: Annotated[int, typer.Option(min=1, help="Linear warm-up steps")] = 50,
    bins: Annotated[int, typer.Option(min=2, help="Coordinate bins")] = 128,
    seed: Annotated[int, typer.Option(help="Seed of weights, data order and augmentation")] = 0,
    augment: Annotated[bool, typer.Option(help="Scale / translation / rotation-about-Y augmentation")] = True,
    rotate: Annotated[float, typer.Option(min=0.0, max=180.0, help="Augmentation: largest rotation about "
                                          "the up axis, degrees")] = 15.0,
    log_every: Annotated[int, typer.Option(min=1, help="Steps between loss-log lines")] = 10,
    ckpt_every: Annotated[int, typer.Option(min=1, help="Steps between checkpoints")] = 500,
    resume: Annotated[bool, typer.Option(
        help="Continue the run in --out from its last checkpoint (its saved settings; only --steps changes)")] = False,
    overwrite: Annotated[bool, typer.Option(
        help="Start over in an --out that already holds a run (its checkpoints and log are removed)")] = False,
    device: Annotated[str | None, typer.Option(help="cpu, cuda, cuda:1 (default: cuda when available)")] = None,
) -> None:
    """Train the shape-conditioned skeleton generator on a split (multi-GPU: launch with torchrun).

    An --out that already holds a run needs --resume (continue) or --overwrite (start over). Ctrl-C saves
    a checkpoint at the last finished step: --resume continues from it.

    Example: rigbench train out/ --tokenizer semantic --config tiny --steps 2000 --out runs/tiny/
    """
    _need_torch()
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from ..models.train import TrainConfig
    from ..models.train import train as run_training

    cfg = TrainConfig(steps=steps, batch_size=batch_size, lr=lr, min_lr=lr / 10, warmup=warmup, seed=seed,
                      tokenizer=tokenizer, bins=bins, augment=augment, rotate_deg=rotate, log_every=log_every,
                      ckpt_every=ckpt_every)
    columns = (TextColumn("train"), BarColumn(), TextColumn("{task.completed}/{task.total} loss {task.fields[loss]}"),
               TimeRemainingColumn())
    with Progress(*columns, transient=True) as bar:
        task = bar.add_task("train", total=steps, loss="-")
        summary = run_training(data, out, cfg, config, resume=resume, overwrite=overwrite, device=device,
                               progress=lambda s, v: bar.update(task, completed=s, loss=f"{v:.4f}"))
    rate = summary.tokens / max(summary.seconds, 1e-9)
    typer.echo(f"trained {summary.step} steps to {out}: loss {summary.last_loss:.4f}, {rate:,.0f} tokens/s, "
               f"{summary.skipped} rows skipped")


def predict(
    run: Annotated[Path, typer.Argument(help="Run folder written by rigbench train")],
    data: Annotated[Path, typer.Argument(help="Curated dataset with split shards (OUT/splits)")],
    out: Annotated[Path, typer.Option("--out", help="Folder for the predictions (<asset_id>.json)")],
    split: Annotated[str, typer.Option(help="Split to predict")] = "test",
    density: Annotated[str, typer.Option(help="Density level 1, 2, 3 (bone count [0,50], (50,150], >150) or auto")
                       ] = "auto",
    cls: Annotated[str, typer.Option(help="humanoid-main, humanoid-aux, non-humanoid, or auto")] = "auto",
    constrain_density: Annotated[bool, typer.Option(
        help="Keep the joint count inside the density level's interval (EOS from its lower edge, forced at its "
             "upper); off: the density token only conditions the model")] = False,
    main_bones: Annotated[str | None, typer.Option(
        help="Main bones to continue from: a JSON file, a folder of <asset_id>.json, or gt "
             "(with --cls humanoid-aux to ask for auxiliary groups)")] = None,
    batch_size: Annotated[int, typer.Option(min=1, help="Assets generated together")] = 8,
    greedy: Annotated[bool, typer.Option(help="Greedy decoding instead of sampling")] = False,
    temperature: Annotated[float, typer.Option(min=0.0, help="Sampling temperature")] = 1.0,
    top_p: Annotated[float, typer.Option(min=0.0, max=1.0, help="Nucleus sampling mass")] = 0.95,
    max_new_tokens: Annotated[int | None, typer.Option(min=8, help="Token budget per skeleton")] = None,
    seed: Annotated[int, typer.Option(help="Sampling seed")] = 0,
    limit: Annotated[int | None, typer.Option(min=1, help="Predict only the first N assets")] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace predictions already in --out (else an error)")] = False,
    device: Annotated[str | None, typer.Option(help="cpu, cuda (default: cuda when available)")] = None,
) -> None:
    """Generate a skeleton per asset of a split with a trained run (grammar-constrained).

    Example: rigbench predict runs/tiny/ out/ --split test --density auto --out preds/tiny
    """
    _need_torch()
    from rich.progress import Progress

    from ..models.predict import predict as run_predict

    with Progress(transient=True) as bar:
        task = bar.add_task("predict", total=limit)
        summary = run_predict(run, data, out, split=split, density=density, cls=cls, main_bones=main_bones,
                              batch_size=batch_size, greedy=greedy, temperature=temperature, top_p=top_p,
                              max_new_tokens=max_new_tokens, seed=seed, limit=limit, device=device,
                              constrain_density=constrain_density, overwrite=overwrite,
                              progress=lambda n: bar.advance(task, n))
    typer.echo(f"wrote {summary.written} predictions ({split}) to {out}: mean {summary.mean_joints:.1f} joints, "
               f"{summary.failed} failed (failures.jsonl)")


def register(app: typer.Typer) -> None:
    app.command()(train)
    app.command()(predict)
