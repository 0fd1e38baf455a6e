"""``rigbench inspect FILE [--json]``."""

from __future__ import annotations

import json
import shutil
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

    A whole archive (pack.zip) lists its members instead, with what curate's
    discovery would do with each. Example: rigbench inspect character.fbx --json
    """
    from ..formats.archive import is_archive, split_member
    from ..formats.reading import load
    from ..formats.summary import describe, render_tree

    if file is None:
        from ..synth.sample import sample_path

        file = sample_path()
    if is_archive(file.name) and split_member(file) is None and file.is_file():
        _list_archive(file, as_json)
        return
    assets = load(file)
    if as_json:
        out = [describe(a) for a in assets]
        typer.echo(json.dumps(out[0] if len(out) == 1 else out))
    else:
        for asset in assets:
            render_tree(asset)


def _member_rows(file: Path) -> list[dict]:
    """One row per member of archive ``file``: name, kind, status (load / not_an_asset / rejected), detail."""
    from ..curation.discover import discover_archive
    from ..errors import CorruptFileError

    found = discover_archive(file)
    bad = [s for s in found.skipped if s.reason == "corrupt_archive"]
    if bad:
        raise CorruptFileError(file, bad[0].detail)
    prefix = f"{file.name}!/"
    rows = [{"member": i.path.removeprefix(prefix), "kind": i.format, "status": "load",
             "detail": i.note or (f"with {', '.join(c.removeprefix(prefix) for c in i.companions)}"
                                  if i.companions else "")} for i in found.inputs]
    rows += [{"member": s.path.removeprefix(prefix), "kind": s.format or s.reason, "status": s.status,
              "detail": (f"{s.reason}: {s.detail}" if s.format else s.detail).replace(prefix, "")}
             for s in found.skipped]
    return sorted(rows, key=lambda r: r["member"])


def _list_archive(file: Path, as_json: bool) -> None:
    """Print the members of an archive and what discovery would do with each (one screen)."""
    rows = _member_rows(file)
    n_load = sum(r["status"] == "load" for r in rows)
    if as_json:
        typer.echo(json.dumps({"archive": str(file), "members": rows, "loadable": n_load}))
        return
    width, height = shutil.get_terminal_size((100, 24))
    shown = rows if len(rows) <= max(height - 4, 10) else rows[: max(height - 5, 9)]
    typer.echo(f"{file}: archive, {len(rows)} member(s), {n_load} loadable")
    name_w = min(max((len(r["member"]) for r in shown), default=6), max(width // 2, 20))
    kind_w = max((len(r["kind"]) for r in shown), default=4)
    for r in shown:
        name = r["member"] if len(r["member"]) <= name_w else "..." + r["member"][-(name_w - 3):]
        line = f"  {name:{name_w}}  {r['kind']:{kind_w}}  {r['status']}" + (f" ({r['detail']})" if r["detail"] else "")
        typer.echo(line[: max(width - 1, 40)])
    if len(shown) < len(rows):
        typer.echo(f"  ... {len(rows) - len(shown)} more (--json lists them all)")
    first = next((r["member"] for r in rows if r["status"] == "load"), None)
    if first is not None:
        typer.echo(f"inspect one: rigbench inspect '{file}!/{first}'")


def register(app: typer.Typer) -> None:
    app.command()(inspect)
