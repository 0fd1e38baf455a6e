"""``rigbench synth OUT --n N --seed S [--formats ...] [--categories ...] [--defects RATE] [--posed F]``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

__all__ = ["register"]


def synth(
    out: Annotated[Path, typer.Argument(help="Folder to write the assets and synth_manifest.parquet into.")],
    n: Annotated[int, typer.Option("--n", min=1, help="How many assets.")] = 100,
    seed: Annotated[int, typer.Option("--seed", help="Seed: the same seed gives the same files.")] = 0,
    formats: Annotated[
        str, typer.Option("--formats", help="Comma-separated: glb, gltf, fbx, fbx-ascii, usd, usda, rignet (cycled).")
    ] = "glb,fbx,usd,rignet",
    categories: Annotated[
        str | None,
        typer.Option("--categories", help="Comma-separated subset of humanoid,tetrapod,bird,aquatic,weapon,"
                     "vehicle,other (default: all)."),
    ] = None,
    defects: Annotated[
        float, typer.Option("--defects", min=0.0, max=1.0, help="Fraction of assets with one injected defect.")
    ] = 0.0,
    posed: Annotated[
        float, typer.Option("--posed", min=0.0, max=1.0, help="Fraction saved in a random current pose.")
    ] = 0.5,
) -> None:
    """Generate procedural rigged, skinned assets with known labels and defects.

    Example: rigbench synth raw/ --n 500 --seed 1 --formats glb,fbx --defects 0.1
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    from ..synth.write import parse_formats, write_synth

    cats = None if categories is None else [c.strip() for c in categories.split(",") if c.strip()]
    keys = parse_formats(formats)
    columns = (TextColumn("synth"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    with Progress(*columns, transient=True) as bar:
        task = bar.add_task("synth", total=n)
        summary = write_synth(out, n, seed, formats=keys, categories=cats, defect_rate=defects, posed=posed,
                              on_asset=lambda _: bar.advance(task))
    cat = ", ".join(f"{c} {k}" for c, k in sorted(summary.category.items(), key=lambda x: -x[1]))
    bands = ", ".join(f"{b}: {summary.band.get(b, 0)}" for b in ("<5", "5-49", "50-149", "150+") if
                      summary.band.get(b, 0) or b != "<5")
    typer.echo(f"categories: {cat}")
    typer.echo(f"joints: {bands}")
    top = ", ".join(f"{k} {v}" for k, v in summary.label.most_common(8))
    typer.echo(f"labels: {len(summary.label)} classes; most joints: {top}")
    bad = sum(v for k, v in summary.defect.items() if k != "clean")
    typer.echo(f"wrote {summary.n} assets ({summary.posed} posed, {bad} with defects) "
               f"and synth_manifest.parquet to {summary.out}")


def register(app: typer.Typer) -> None:
    app.command()(synth)
