"""``rigbench tokenize OUT --scheme S [--scheme ...|all] --bins B [--split train] [--write]``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

__all__ = ["register"]


def tokenize(
    out: Annotated[Path, typer.Argument(help="Curated dataset folder")],
    scheme: Annotated[list[str], typer.Option(help="Scheme (repeat, comma list, or all): semantic, "
                                              "semantic-nodfs, semantic-bfs, dfs, bfs, bones, parent-index")] = [  # noqa: B006
        "semantic"],
    bins: Annotated[int, typer.Option(help="Coordinate bins over [-0.5, 0.5]")] = 128,
    split: Annotated[str | None, typer.Option(help="Tokenize one split of OUT/splits (train, val, test) "
                                              "instead of the curated shards")] = None,
    write: Annotated[bool, typer.Option("--write", help="Write OUT/tokens/<scheme>-<bins>/ token shards "
                                        "(Parquet list<int16>, index.json last)")] = False,
    max_len: Annotated[int, typer.Option(help="Sequences longer than this count as too long")] = 2048,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object instead of a table.")] = False,
) -> None:
    """Encode every skeleton of OUT with each scheme and print sequence-length statistics
    (mean, p50, p95, max), the quantization collision rate and too-long counts.

    Example: rigbench tokenize out/ --scheme all --bins 128 --split train --write
    """
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn
    from rich.table import Table

    from ..tokenization.token_shards import tokenize_dataset

    console = Console(stderr=True)
    bar = Progress(TextColumn("tokenizing"), BarColumn(), MofNCompleteColumn(), console=console,
                   transient=True, disable=not console.is_terminal)
    task = bar.add_task("tokenize", total=None)

    def start(total: int) -> None:  # after every check: errors stay one line
        bar.update(task, total=total)
        bar.start()

    try:
        summary = tokenize_dataset(out, scheme, bins, split=split, write=write, max_len=max_len,
                                   on_total=start, on_rows=lambda n: bar.advance(task, n))
    finally:
        bar.stop()
    if as_json:
        typer.echo(json.dumps(summary.describe()))
        return
    table = Table(title=f"sequence lengths at {summary.bins} bins ({summary.rows} assets)")
    for col in ("scheme", "sequences", "mean", "p50", "p95", "max", "too long", "failed"):
        table.add_column(col, justify="left" if col == "scheme" else "right")
    for s in summary.describe()["schemes"]:
        table.add_row(s["scheme"], str(s["sequences"]), f"{s['mean']:.1f}", f"{s['p50']:.0f}", f"{s['p95']:.0f}",
                      str(s["max"]), str(s["too_long"]), str(s["failed"]))
    Console().print(table)
    typer.echo(summary.line())


def register(app: typer.Typer) -> None:
    app.command()(tokenize)
