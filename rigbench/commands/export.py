"""``rigbench export IN OUT [--encoding binary|ascii]``: convert a rigged file to another format."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

__all__ = ["register"]


def export(
    source: Annotated[Path, typer.Argument(help="Any loadable rigged file: .fbx, .glb/.gltf/.vrm, .usd*, RigNet .obj")],
    target: Annotated[Path, typer.Argument(
        help="Output file; its extension picks the format: .glb .gltf .fbx .usd .usda .usdc .obj _rig.txt")],
    encoding: Annotated[str | None, typer.Option(
        help="binary or ascii, for .fbx (default binary) and .usd (default crate)")] = None,
) -> None:
    """Load SOURCE in its bind pose and write it to TARGET in the format TARGET's extension names.

    Example: rigbench export character.fbx character.glb
    """
    from ..formats.reading import load
    from ..formats.writing import save

    (asset, *rest) = load(source)
    written = save(asset, target, encoding=encoding)
    note = f" (first of {1 + len(rest)} assets)" if rest else ""
    typer.echo(f"wrote {', '.join(map(str, written))}: {asset.skeleton.n_joints} joints, "
               f"{len(asset.vertices)} vertices, {len(asset.faces)} faces{note}")


def register(app: typer.Typer) -> None:
    app.command()(export)
