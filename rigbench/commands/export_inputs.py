"""``rigbench export-inputs OUT --split test --out INPUTS/``: the test meshes for an outside model."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

__all__ = ["register"]


def export_inputs(
    dataset: Annotated[Path, typer.Argument(help="Curated (and split) dataset folder")],
    out: Annotated[Path, typer.Option("--out", help="Folder for the input files, index.csv and inputs.json")],
    split: Annotated[str, typer.Option(help="Split to export: test, val or train")] = "test",
    fmt: Annotated[str, typer.Option("--format", help="glb / obj (meshes) or ply / npz (surface points with "
                                     "normals)")] = "glb",
    frame: Annotated[str, typer.Option(help="normalized (the stored frame) or original (metres)")] = "normalized",
) -> None:
    """Write one mesh-only file per asset of a split (no skeleton, no skin), named by short name, plus index.csv.

    index.csv maps each short name to its asset id, source, category, joint bin,
    frame and the exact transform to rigbench's normalized frame; `rigbench score`
    reads it to match predictions by name and to undo a peer's frame.

    Example: rigbench export-inputs out/ --split test --out inputs/ --format obj
    """
    from rich.progress import track

    from ..benchmark.hub.exporting import export_inputs as run

    summary = run(dataset, out, split=split, fmt=fmt, frame=frame,
                  progress=lambda it, n: track(it, total=n, description="exporting", transient=True))
    rate = summary.count / summary.seconds if summary.seconds > 0 else float("inf")
    typer.echo(f"exported {summary.count} '{split}' assets as {fmt} ({frame} frame) in {summary.seconds:.1f} s "
               f"({rate:.0f} assets/s) to {summary.out}; index: {summary.index}")


def register(app: typer.Typer) -> None:
    app.command("export-inputs")(export_inputs)
