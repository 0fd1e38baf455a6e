"""``rigbench train-labeler --out RUN/ [OUT ...]``: train the learned semantic labeler.

The training set is ``--synth N`` procedural skeletons with their generator
labels plus every row of the curated datasets ``OUT`` labelled by the rule
labeler with its own category (``rigbench.models.labeler``:
``synth_samples``, ``dataset_samples``). The run folder it writes is what
``rigbench label --model RUN/`` reads.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

__all__ = ["register", "train_labeler"]


def train_labeler(
    out: Annotated[Path, typer.Option("--out", help="Run folder to write (labeler.json, labeler.safetensors)")],
    datasets: Annotated[list[Path] | None, typer.Argument(
        metavar="OUT", show_default=False,
        help="Curated dataset folders whose skeletons join the training set, rule-labelled")
                        ] = None,
    synth: Annotated[int, typer.Option(min=0, help="Procedural skeletons (generator labels) in the training set")
                     ] = 1000,
    steps: Annotated[int, typer.Option(min=1, help="Optimisation steps")] = 1500,
    seed: Annotated[int, typer.Option(help="Seed of the synth skeletons, the weights and the batch order")] = 0,
    batch_size: Annotated[int, typer.Option(min=1, help="Skeletons per step")] = 16,
    lr: Annotated[float, typer.Option(min=0.0, help="Peak learning rate")] = 3e-3,
    layers: Annotated[int, typer.Option(min=1, help="Transformer blocks")] = 3,
    width: Annotated[int, typer.Option(min=8, help="Embedding width (a multiple of --heads)")] = 64,
    heads: Annotated[int, typer.Option(min=1, help="Attention heads")] = 4,
) -> None:
    """Train the graph-transformer semantic labeler (joint positions and hierarchy, never names) on
    synth skeletons plus the rule-labelled skeletons of curated datasets.

    Example: rigbench train-labeler out/ --synth 1000 --steps 1500 --out runs/labeler/
    (then: rigbench label out/ --model runs/labeler/)
    """
    from ..errors import RigbenchError

    if width % heads:
        raise RigbenchError(f"--width {width} is not a multiple of --heads {heads}")
    datasets = list(datasets or [])
    if synth == 0 and not datasets:
        raise RigbenchError("nothing to train on: give --synth N > 0 or curated dataset folders")
    try:
        import safetensors  # noqa: F401
        import torch  # noqa: F401

        from ..models.labeler import LabelerConfig, save_labeler
        from ..models.labeler import train_labeler as fit
        from ..models.labeler_data import dataset_samples, synth_samples
    except ImportError as err:
        raise RigbenchError(f"train-labeler needs torch and safetensors: pip install torch==2.13.0 safetensors "
                            f"({err})") from err
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    t0 = time.perf_counter()
    real, skipped = dataset_samples(datasets)  # datasets first: a bad folder fails before the synth work
    samples = synth_samples(synth, seed) + real if synth else real
    if not samples:
        raise RigbenchError(f"nothing to train on: no usable rows in {', '.join(map(str, datasets))}"
                            + (f" (first skipped: {skipped[0]})" if skipped else ""))
    cfg = LabelerConfig(n_layer=layers, n_head=heads, n_embd=width, steps=steps, batch_size=batch_size, lr=lr,
                        warmup=min(50, max(1, steps // 10)), seed=seed)
    console = Console(stderr=True)
    columns = (TextColumn("train-labeler"), BarColumn(),
               TextColumn("step {task.completed}/{task.total} loss {task.fields[loss]}"), TimeRemainingColumn())
    losses: list[float] = []

    def progress(step: int, loss: float) -> None:
        losses.append(loss)
        bar.update(task, completed=step, loss=f"{loss:.4f}")

    with Progress(*columns, console=console, transient=True, disable=not console.is_terminal) as bar:
        task = bar.add_task("train", total=steps, loss="-")
        labeler = fit(samples, cfg, progress=progress)
    tail = losses[-max(1, steps // 10):]  # one step's loss is one batch: the tail mean is the steadier figure
    save_labeler(labeler, out, trained_on={
        "synth": synth, "seed": seed, "datasets": [str(d) for d in datasets], "rule_labelled": len(real),
        "skipped": len(skipped), "samples": len(samples), "joints": sum(s.skeleton.n_joints for s in samples),
        "steps": steps, "final_loss": round(sum(tail) / len(tail), 6)})
    skip = f", {len(skipped)} row(s) skipped (first: {skipped[0]})" if skipped else ""
    typer.echo(f"trained the labeler on {len(samples)} skeletons ({synth} synth + {len(real)} rule-labelled"
               f"{skip}) for {steps} steps in {time.perf_counter() - t0:.0f} s: loss {sum(tail) / len(tail):.4f} "
               f"(mean of the last {len(tail)} steps); wrote {out}")


def register(app: typer.Typer) -> None:
    app.command("train-labeler")(train_labeler)
