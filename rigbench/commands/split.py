"""``rigbench split [OUT] [--stratify] [--test F|N] [--val F|N] [--bins ...] [--seed S] [--by ...]``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

__all__ = ["register"]


def split(
    out: Annotated[Path, typer.Argument(help="Curated dataset folder (default: the current directory)")] = Path("."),
    stratify: Annotated[bool, typer.Option("--stratify", help="Stratify by --by (default category x joint bin); "
                                           "without it: a seeded group-aware random split")] = False,
    test: Annotated[str, typer.Option(help="Test size: a fraction in (0, 1) or a whole count")] = "0.1",
    val: Annotated[str, typer.Option(help="Validation size: a fraction in (0, 1) or a count (0: none)")] = "0",
    bins: Annotated[str, typer.Option(help="Joint-count bin edges: [5,50), [50,150), [150,inf)")] = "5,50,150",
    seed: Annotated[int, typer.Option(help="Seed of the group-id hash that orders draws")] = 0,
    by: Annotated[str, typer.Option(help="Strata keys, comma list of category, bin, format")] = "category,bin",
    reference: Annotated[Path | None, typer.Option(help="Previous assignment to keep (split.parquet or a "
                                                   "reference CSV from manifests/); default OUT/splits")] = None,
    fresh: Annotated[bool, typer.Option("--fresh", help="Ignore OUT/splits/split.parquet and split anew")] = False,
    shard_size: Annotated[str, typer.Option(help="Target size of a split shard (uncompressed), e.g. 256MB")] = (
        "256MB"
    ),
) -> None:
    """Split OUT into train / val / test shards: deterministic, leak-free (near-duplicate
    groups never straddle splits) and stable (re-splitting a grown dataset moves no asset).

    Writes OUT/splits/{train,val,test}-*.parquet, split.parquet, reference_split.csv
    (copy it into manifests/ to pin the split), report.md/.html and index.json (last).

    Example: rigbench split out/ --stratify --test 0.1 --val 0.05
    """
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    from ..dataset.shards import parse_size
    from ..errors import SplitError
    from ..split.assign import SplitConfig, parse_amount, parse_bins, parse_by
    from ..split.run import run_split

    try:
        size = parse_size(shard_size)
    except ValueError as err:
        raise SplitError(f"--shard-size: {err}") from None
    config = SplitConfig(test=parse_amount(test, "--test"), val=parse_amount(val, "--val", allow_zero=True),
                         bins=parse_bins(bins), seed=seed, stratify=stratify, by=parse_by(by))
    console = Console(stderr=True)
    bar = Progress(TextColumn("writing splits"), BarColumn(), MofNCompleteColumn(), console=console,
                   transient=True, disable=not console.is_terminal)
    task = bar.add_task("split", total=None)

    def start(total: int) -> None:  # only once every check has passed: errors stay one line
        bar.update(task, total=total)
        bar.start()

    try:
        summary = run_split(out, config, reference=reference, fresh=fresh, target_bytes=size,
                            on_total=start, on_rows=lambda n: bar.advance(task, n))
    finally:
        bar.stop()
    typer.echo(summary.line())


def register(app: typer.Typer) -> None:
    app.command()(split)
