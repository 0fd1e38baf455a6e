"""``rigbench label OUT`` (label a curated dataset in place) and ``rigbench label FILE [--json]``.

``--model RUN/`` labels with the learned labeler of ``rigbench train-labeler``
(``rigbench.models.labeler``; needs torch) instead of the rules.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

__all__ = ["register"]


def label(
    path: Annotated[Path, typer.Argument(help="A curated dataset folder (labelled in place) or one rigged "
                                         "asset file (labels printed)")],
    category: Annotated[str | None, typer.Option(help="FILE only: the category to label with "
                                                 "(default: the file's, else inferred)")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object instead of a table / line.")] = False,
    model: Annotated[Path | None, typer.Option(
        "--model", help="A labeler run folder (rigbench train-labeler --out RUN): label with the learned "
                        "graph transformer (joint positions and hierarchy, never names) instead of the rules")] = None,
) -> None:
    """Add per-joint semantic classes and groups (rule labeler, or the learned one of --model; each
    row's category) to the shards of a curated dataset, its split shards included; or print them
    for one FILE.

    Shards are rewritten under temporary names and renamed; index.json is rewritten last.

    Example: rigbench label out/  (learned: rigbench label out/ --model runs/labeler/; one file:
    rigbench label character.fbx --json)
    """
    from ..errors import RigbenchError

    if path.is_dir():
        if category is not None:
            raise RigbenchError("--category applies to one FILE; a dataset uses each row's category")
        labeler = _labeler(model)  # before the dataset is touched: a bad RUN changes nothing
        _label_dataset(path, as_json, labeler, model)
    elif path.is_file():
        _label_file(path, category, as_json, _labeler(model), model)
    else:
        raise RigbenchError(f"{path}: no such dataset folder or asset file")


def _labeler(model: Path | None) -> Any:
    """The learned labeler saved in ``model``; None (the rules) without ``--model``."""
    from ..errors import RigbenchError

    if model is None:
        return None
    try:
        import safetensors  # noqa: F401
        import torch  # noqa: F401

        from ..models.labeler import load_labeler
    except ImportError as err:
        raise RigbenchError(f"--model needs torch and safetensors: pip install torch==2.13.0 safetensors ({err})"
                            ) from err
    return load_labeler(model)


def _which(model: Path | None) -> str:
    """Which labeler ran, for the summary line."""
    return "rule labeler" if model is None else f"learned labeler {model}"


def _label_dataset(path: Path, as_json: bool, labeler: Any, model: Path | None) -> None:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    from ..tokenization.dataset_ops import label_dataset

    console = Console(stderr=True)
    bar = Progress(TextColumn("labelling"), BarColumn(), MofNCompleteColumn(), console=console,
                   transient=True, disable=not console.is_terminal)
    task = bar.add_task("label", total=None)

    def start(total: int) -> None:  # after the dataset checks: errors stay one line
        bar.update(task, total=total)
        bar.start()

    try:
        summary = label_dataset(path, labeler, on_total=start, on_rows=lambda n: bar.advance(task, n))
    finally:
        bar.stop()
    if as_json:
        typer.echo(json.dumps({"out": str(summary.out), "assets": summary.rows, "joints": summary.joints,
                               "groups": dict(sorted(summary.groups.items())),
                               "classes": dict(sorted(summary.classes.items())),
                               "failed": [reason for _, reason in summary.failed],
                               "shards": summary.shards, "split_shards": summary.split_shards,
                               "labeler": "rule" if model is None else "learned",
                               "model": None if model is None else str(model)}))
    else:
        typer.echo(f"{summary.line()} with the {_which(model)}")


def _label_file(path: Path, category: str | None, as_json: bool, labeler: Any, model: Path | None) -> None:
    from rich.console import Console
    from rich.table import Table

    from ..tokenization.dataset_ops import label_file

    if as_json:
        explained = _explain_file(path, category, labeler)
        typer.echo(json.dumps(explained[0] if len(explained) == 1 else explained))
        return
    assets = label_file(path, category, labeler)
    console = Console()
    for asset in assets:
        table = Table(title=f"{path.name}: {asset['category']}, {len(asset['joints'])} joints")
        for col in ("#", "name", "parent", "class", "group"):
            table.add_column(col, justify="right" if col in ("#", "parent") else "left")
        for j in asset["joints"]:
            table.add_row(str(j["index"]), j["name"], str(j["parent"]), j["class"], j["group"])
        console.print(table)
        counts = ", ".join(f"{g} {n}" for g, n in sorted(asset["groups"].items(), key=lambda kv: -kv[1]))
        typer.echo(f"labelled {len(asset['joints'])} joints of {path} as {asset['category']} with the {_which(model)}: "
                   f"{counts}")


def _explain_file(path: Path, category: str | None, labeler: Any) -> list[dict[str, Any]]:
    """Per asset {file, asset_id, category, labeler, groups, joints}; each joint: index, name, parent,
    class, group and ``signal``, what decided it ("name", "structure", "file map" — a VRM humanoid
    map or spring group — or "learned"), and ``detail``: the rule that decided, or the map ("vrm0 humanoid")."""
    from collections import Counter

    from ..formats.reading import load
    from ..semantics.labels import label_asset

    out = []
    for asset in load(path):
        sk = asset.skeleton
        e = label_asset(asset, category, labeler)
        joints = [{"index": k, "name": sk.names[k], "parent": int(sk.parents[k]), "class": e.classes[k],
                   "group": e.groups[k], "signal": e.signals[k], "detail": e.details[k]}
                  for k in range(sk.n_joints)]
        out.append({"file": str(path), "asset_id": asset.asset_id, "category": e.category,
                    "labeler": "rule" if labeler is None else "learned", "groups": dict(Counter(e.groups)),
                    "signals": dict(Counter(e.signals)), "joints": joints})
    return out


def register(app: typer.Typer) -> None:
    app.command()(label)
