"""``rigbench inspect FILE [--json]``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

__all__ = ["register"]


def inspect(
    file: Annotated[
        Path | None,
        typer.Argument(
            help="A rigged asset: .fbx, .glb/.gltf/.vrm (also Draco/meshopt-compressed), .usd*, "
            "RigNet .obj/_rig.txt, or a member of an archive as pack.zip!/inner/model.fbx "
            "(.zip, .tar, .tar.gz, .7z) (default: the embedded sample humanoid)"
        ),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object instead of a tree.")] = False,
) -> None:
    """Load FILE and show its bind-pose skeleton and mesh (Y up, metres).

    Example: rigbench inspect character.fbx --json
    """
    from ..formats.reading import load
    from ..formats.summary import describe, render_tree

    if file is None:
        from ..synth.sample import sample_path

        file = sample_path()
    assets = load(file)
    if as_json:
        out = [describe(a) for a in assets]
        typer.echo(json.dumps(out[0] if len(out) == 1 else out))
    else:
        for asset in assets:
            render_tree(asset)


def register(app: typer.Typer) -> None:
    app.command()(inspect)
