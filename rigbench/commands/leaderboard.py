"""``rigbench leaderboard RESULTS... --out DIR``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

__all__ = ["register"]


def leaderboard(
    results: Annotated[list[Path], typer.Argument(help="Results Parquet files from `rigbench score`")],
    out: Annotated[Path, typer.Option("--out", help="Folder for leaderboard.md, index.html and images")],
    gt: Annotated[Path | None, typer.Option(help="Curated dataset for the gallery (default: the one scored)")] = None,
    bootstrap: Annotated[int, typer.Option(help="Bootstrap resamples for the 95% CIs")] = 1000,
    seed: Annotated[int, typer.Option(help="Bootstrap seed")] = 0,
    gallery: Annotated[bool, typer.Option(help="Render each method's best and worst assets")] = True,
    force: Annotated[bool, typer.Option(help="Rank results from different datasets, splits or protocols "
                                        "(the page says so)")] = False,
) -> None:
    """Rank methods by F1 then CD-J2J; write a Markdown table and a self-contained HTML page.

    Results scored on different datasets, splits, protocols or preprocessing
    are refused (exit 1, one line); --force ranks them and marks the page.

    Example: rigbench leaderboard results/*.parquet --out board/
    """
    from ..benchmark.leaderboard import build_leaderboard

    report = build_leaderboard(results, out, gt=gt, n_boot=bootstrap, seed=seed, gallery=gallery, force=force)
    for line in report.forced:
        typer.echo(f"warning: forced: {line}", err=True)
    typer.echo(
        f"ranked {len(report.methods)} methods; wrote {report.markdown} and {report.html}"
        f" ({report.n_images} images; renderer: {report.renderer})"
    )


def register(app: typer.Typer) -> None:
    app.command()(leaderboard)
