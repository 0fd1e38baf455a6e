"""Opening a USD stage for the loader: from its file, or an archive member's bytes.

pxr opens layers through its asset resolver, which knows files only (its
in-memory ``ArInMemoryAsset`` is reachable from a C++ resolver plugin, not
from Python). So an archive member is handed over two ways:

- USD text (``.usda``, or ``.usd`` starting ``#usda``): parsed from the
  string into an anonymous layer (``Sdf.Layer.CreateAnonymous`` +
  ``ImportFromString``); nothing touches the disk.
- Crate (``.usdc``, ``.usd``) and ``.usdz`` packages: written to a private
  temporary file for the read and removed after it. The file lives in a
  folder named for the process (``rigbench-usd-<pid>-*`` in the temp
  directory); a folder whose process no longer runs (a worker killed in the
  middle of a read) is removed by the next USD member read in any process,
  and by ``sweep_stale`` (called by ``rigbench curate`` after a run).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ...errors import CorruptFileError
from ...interrupts import process_alive
from ..archive import split_member

__all__ = ["PREFIX", "open_stage", "sweep_stale"]

PREFIX = "rigbench-usd-"
_TEXT = b"#usda"


@contextmanager
def open_stage(path: Path, data: bytes) -> Iterator[object]:
    """The ``Usd.Stage`` of the file at ``path`` (``data``: its bytes), open for the ``with`` block."""
    from pxr import Sdf, Usd

    if split_member(path) is None:
        identifier = os.path.abspath(path)
        stale = Sdf.Layer.Find(identifier)
        if stale:  # still held from an earlier load: re-read, the file may have changed
            stale.Reload(True)
        yield Usd.Stage.Open(identifier, Usd.Stage.LoadAll)
        return
    if data.startswith(_TEXT) and path.suffix.lower() in (".usda", ".usd"):
        layer = Sdf.Layer.CreateAnonymous(path.name if path.suffix.lower() == ".usda" else f"{path.stem}.usda")
        if not layer.ImportFromString(data.decode("utf-8")):
            raise CorruptFileError(None, "pxr could not parse the USD text")
        yield Usd.Stage.Open(layer, Usd.Stage.LoadAll)
        return
    sweep_stale()
    folder = tempfile.mkdtemp(prefix=f"{PREFIX}{os.getpid()}-")
    try:
        copy = Path(folder) / path.name
        copy.write_bytes(data)
        yield Usd.Stage.Open(str(copy), Usd.Stage.LoadAll)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def sweep_stale(root: str | Path | None = None) -> int:
    """Remove the temporary USD folders of processes that no longer run; the number removed."""
    root = Path(root or tempfile.gettempdir())
    removed = 0
    try:
        entries = list(os.scandir(root))
    except OSError:
        return 0
    for entry in entries:
        if not entry.name.startswith(PREFIX):
            continue
        pid = entry.name[len(PREFIX):].split("-", 1)[0]
        try:
            mine = entry.is_dir(follow_symlinks=False) and entry.stat(follow_symlinks=False).st_uid == os.getuid()
        except OSError:
            continue
        if mine and pid.isdigit() and not process_alive(int(pid)):
            shutil.rmtree(entry.path, ignore_errors=True)
            removed += 1
    return removed
