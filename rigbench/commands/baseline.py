"""``rigbench baseline retrieval|centroid OUT --out PREDS``: non-learned leaderboard rows."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

__all__ = ["register"]

baseline_app = typer.Typer(
    name="baseline",
    help="Non-learned baselines that write rigbench JSON predictions for a split.\n\n"
    "Example: rigbench baseline retrieval out/ --out preds/retrieval",
    no_args_is_help=True,
)

_Dataset = Annotated[Path, typer.Argument(help="Curated dataset with split shards (OUT/splits)")]
_Out = Annotated[Path, typer.Option("--out", help="Folder for the predictions (<asset_id>.json)")]
_Split = Annotated[str, typer.Option(help="Split to predict")]


def retrieval(
    dataset: _Dataset,
    out: _Out,
    split: _Split = "test",
    train_split: Annotated[str, typer.Option(help="Split to retrieve skeletons from")] = "train",
) -> None:
    """Nearest training skeleton by shape descriptor, fitted to each mesh box.

    Example: rigbench baseline retrieval out/ --out preds/retrieval
    """
    from rich.progress import track

    from ..benchmark.baselines import run_retrieval

    n = run_retrieval(dataset, out, train_split=train_split, test_split=split,
                      progress=lambda it: track(it, description="retrieval", transient=True))
    typer.echo(f"wrote {n} retrieval predictions ({split} from {train_split}) to {out}")


def centroid(dataset: _Dataset, out: _Out, split: _Split = "test") -> None:
    """One joint at each mesh box centre: the floor of the leaderboard.

    Example: rigbench baseline centroid out/ --out preds/centroid
    """
    from rich.progress import track

    from ..benchmark.baselines import run_centroid

    n = run_centroid(dataset, out, test_split=split,
                     progress=lambda it: track(it, description="centroid", transient=True))
    typer.echo(f"wrote {n} centroid predictions ({split}) to {out}")


baseline_app.command()(retrieval)
baseline_app.command()(centroid)


def register(app: typer.Typer) -> None:
    app.add_typer(baseline_app)
