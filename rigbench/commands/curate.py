"""``rigbench curate RAW OUT``: raw rigged files -> sharded dataset."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

__all__ = ["register"]


def curate(
    raw: Annotated[Path | None, typer.Argument(help="Folder of raw rigged files (walked recursively; "
                                                    "default: the embedded 24-asset sample).")] = None,
    out: Annotated[Path | None, typer.Argument(help="Dataset folder to write; an earlier run there is resumed "
                                                    "(default: ./rigbench-sample when RAW is not given).")] = None,
    workers: Annotated[int | None, typer.Option(help="Worker processes (default: all cores).", min=1)] = None,
    timeout: Annotated[float, typer.Option(help="Seconds per file before its worker is killed (0: none).",
                                           min=0)] = 120.0,
    min_joints: Annotated[int, typer.Option(help="Reject skeletons with fewer joints.", min=1)] = 5,
    categories: Annotated[Path | None, typer.Option(help="CSV/Parquet mapping path or asset id -> category "
                                                         "(default: infer from the skeleton).")] = None,
    points: Annotated[int, typer.Option(help="Surface points (with normals) sampled per asset.", min=1)] = 8192,
    executor: Annotated[str, typer.Option(help="local (process pool) or ray.")] = "local",
    ray_address: Annotated[str | None, typer.Option(help="Ray cluster address (default: start a local Ray).")]
    = None,
    shard_size: Annotated[str, typer.Option(help="Target shard size (uncompressed), e.g. 256MB.")] = "256MB",
    memory_limit: Annotated[str | None, typer.Option(help="Address-space cap per worker, e.g. 8GB "
                                                          "(a file over it is recorded as out_of_memory).")] = None,
    keep_cache: Annotated[bool, typer.Option("--keep-cache", help="Keep OUT/.cache (a second copy of every "
                                             "row) after a finished run, so that a rerun over a grown RAW "
                                             "reprocesses only the new files.")] = False,
) -> None:
    """Discover, load (crash-isolated), filter, categorise, sample and shard every file under RAW.

    Writes OUT/shards/*.parquet, OUT/manifest.parquet (every file, with its reason), OUT/report.md|html
    and OUT/index.json (last). A killed run resumes from OUT/.cache: finished files are skipped by
    content hash. A finished run removes that cache (unless --keep-cache), so rerunning a finished
    dataset processes every file again, and says so.

    With no RAW, curates the embedded sample (humanoids, animals, props in every format, three with
    defects) into ./rigbench-sample.

    Example: rigbench curate raw/ out/ --workers 8 --min-joints 5
    """
    if raw is not None and out is not None and executor == "local" and raw.is_dir():
        # The workers' fork server imports beside this process's own imports and discovery.
        from ..curation.prestart import early_start

        early_start(raw)
    from ..curation.pipeline import CurateConfig
    from ..curation.pipeline import curate as run
    from ..curation.work import WorkConfig
    from ..dataset.shards import parse_size
    from ..errors import RigbenchError

    if raw is None:
        from ..synth.sample import sample_dir

        raw, out = sample_dir(), out or Path("rigbench-sample")
        typer.echo(f"no RAW given: curating the embedded sample {raw} into {out}")
    elif out is None:
        raise RigbenchError("missing argument OUT: the dataset folder to write (rigbench curate RAW OUT)")
    if executor not in ("local", "ray"):
        raise RigbenchError(f"--executor must be local or ray, got {executor!r}")
    try:
        shard_bytes = parse_size(shard_size)
        mem = parse_size(memory_limit) if memory_limit else None
    except ValueError as err:
        raise RigbenchError(str(err)) from err
    config = CurateConfig(work=WorkConfig(min_joints=min_joints, points=points), workers=workers,
                          timeout=timeout or None, executor=executor, ray_address=ray_address,
                          shard_bytes=shard_bytes, categories=categories, memory_limit=mem, keep_cache=keep_cache)
    try:
        # No bar to draw into a pipe or a log: rich is not even imported then (~0.1 s).
        summary = _with_bar(run, raw, out, config) if sys.stdout.isatty() else run(raw, out, config)
    finally:
        # Temporary copies of USD archive members left by a worker that was
        # killed mid-read (each read removes its own otherwise).
        from ..formats.usd.source import sweep_stale

        sweep_stale()
    typer.echo(summary.line())


def _with_bar(run, raw: Path, out: Path, config):
    """``run(raw, out, config)`` under a rich progress bar (files done, files/s, time left)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    columns = (TextColumn("curate"), BarColumn(), MofNCompleteColumn(),
               TextColumn("{task.fields[rate]} files/s"), TimeRemainingColumn())
    with Progress(*columns, transient=True) as bar:
        task = bar.add_task("curate", total=None, rate="-")
        state = {"t0": None, "base": 0}

        def progress(done: int, total: int, path: str) -> None:
            import time

            if state["t0"] is None:  # the rate counts files processed by this run, not cache hits
                state["t0"], state["base"] = time.perf_counter(), done
            elapsed = time.perf_counter() - state["t0"]
            rate = (done - state["base"]) / elapsed if elapsed > 0 else 0.0
            bar.update(task, completed=done, total=total, rate=f"{rate:.1f}")

        return run(raw, out, config, progress=progress)


def register(app: typer.Typer) -> None:
    app.command()(curate)
