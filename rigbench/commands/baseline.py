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
_Overwrite = Annotated[bool, typer.Option(help="Replace predictions already in --out (else an error)")]


def _prepare(out: Path, overwrite: bool) -> None:
    from ..dataset.outputs import prepare_predictions_dir

    prepare_predictions_dir(out, overwrite)  # as rigbench predict: old files would be scored with the new


def retrieval(
    dataset: _Dataset,
    out: _Out,
    split: _Split = "test",
    train_split: Annotated[str, typer.Option(help="Split to retrieve skeletons from")] = "train",
    overwrite: _Overwrite = False,
) -> None:
    """Nearest training skeleton by shape descriptor, fitted to each mesh box.

    Example: rigbench baseline retrieval out/ --out preds/retrieval
    """
    from rich.progress import track

    from ..benchmark.baselines import run_retrieval
    from ..dataset.reader import split_files

    split_files(dataset, split)  # dataset and split checks (a stale split is refused) before --out is touched
    _prepare(out, overwrite)
    n = run_retrieval(dataset, out, train_split=train_split, test_split=split,
                      progress=lambda it: track(it, description="retrieval", transient=True))
    typer.echo(f"wrote {n} retrieval predictions ({split} from {train_split}) to {out}")


def centroid(dataset: _Dataset, out: _Out, split: _Split = "test", overwrite: _Overwrite = False) -> None:
    """One joint at each mesh box centre: the floor of the leaderboard.

    Example: rigbench baseline centroid out/ --out preds/centroid
    """
    from rich.progress import track

    from ..benchmark.baselines import run_centroid
    from ..dataset.reader import split_files

    split_files(dataset, split)
    _prepare(out, overwrite)
    n = run_centroid(dataset, out, test_split=split,
                     progress=lambda it: track(it, description="centroid", transient=True))
    typer.echo(f"wrote {n} centroid predictions ({split}) to {out}")


baseline_app.command()(retrieval)
baseline_app.command()(centroid)


def register(app: typer.Typer) -> None:
    app.add_typer(baseline_app)
