"""The worker fork server's preloads, and starting it early (before the run's own imports).

Imports nothing heavy itself (no numpy, no pyarrow), so ``rigbench curate``
can start the fork server first thing, while its own process imports the
pipeline, parses its flags and discovers and hashes the inputs: the
server's imports (numpy, the readers, the per-file stages) then run beside
the parent's instead of after them. What to preload depends on the run:
pxr (about a second of CPU) only when it has USD inputs, scipy only when it
has enough inputs to be likely to need it.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Collection
from pathlib import Path

__all__ = ["PRELOAD", "early_start", "early_start_argv", "preload_for", "start"]

# Imported once by the fork server, so no worker (nor a replacement after a
# crash) pays these imports again; a module that cannot be imported here is
# skipped by multiprocessing and imported on first use.
PRELOAD = (
    "rigbench.curation.work", "rigbench.curation.filters", "rigbench.curation.sampling", "rigbench.curation.dedup",
    "rigbench.curation.executors",  # the worker's main (pickled by reference)
    "rigbench.semantics.categories", "rigbench.formats.fbx.read", "rigbench.formats.gltf.read",
    "rigbench.formats.rignet", "rigbench.formats.usd.read", "rigbench.formats.blend.read", "rigbench.formats.mmd",
    "rigbench.formats.collada", "pxr.Usd", "pxr.UsdSkel",
    "scipy.spatial",  # imported lazily by curation.mesh (scipy.sparse.csgraph: a rare fallback, not preloaded)
    "rigbench.curation.audit", "rigbench.curation.render", "PIL.Image", "PIL.ImageDraw",  # rejected thumbnails
)
# The preloads only one format needs: left out when a run has no input of that format.
FORMAT_PRELOAD = {
    "usd": ("rigbench.formats.usd.read", "pxr.Usd", "pxr.UsdSkel"),
    "fbx": ("rigbench.formats.fbx.read",),
    "gltf": ("rigbench.formats.gltf.read",),
    "rignet": ("rigbench.formats.rignet",),
    "blend": ("rigbench.formats.blend.read",),
    "mmd": ("rigbench.formats.mmd",),
    "collada": ("rigbench.formats.collada",),
}
# scipy (~0.3 s of CPU in the fork server) serves only the containment filter's surface-distance
# query on big meshes (a few points on a small mesh try every vertex instead: curation.mesh
# BRUTE_FORCE_PAIRS), which few assets reach: a run of fewer inputs than this leaves it to the
# first worker that needs it.
SCIPY_MIN_INPUTS = 64
# Suffix -> format, for the early start's quick look at RAW (formats/reading.py's table decides the run).
_SUFFIX = {".glb": "gltf", ".gltf": "gltf", ".vrm": "gltf", ".fbx": "fbx", ".usd": "usd", ".usda": "usd",
           ".usdc": "usd", ".usdz": "usd", ".pmx": "mmd", ".pmd": "mmd", ".dae": "collada", ".blend": "blend",
           ".obj": "rignet", ".txt": "rignet"}
_ARCHIVES = (".zip", ".tar", ".gz", ".tgz", ".7z")
_EARLY_MAX_ENTRIES = 2000  # a bigger RAW is left to the pipeline's own start, after discovery
_FLAGS = ("--keep-cache",)  # the curate options that take no value
_started = False


def preload_for(formats: Collection[str] | None, inputs: int | None) -> list[str]:
    """The modules to preload for a run with these input ``formats`` (None: all) and ``inputs`` files."""
    unused: set[str] = set()
    if formats is not None:
        unused = {m for f, mods in FORMAT_PRELOAD.items() if f not in formats for m in mods}
    if inputs is not None and inputs < SCIPY_MIN_INPUTS:
        unused.add("scipy.spatial")
    return [m for m in PRELOAD if m not in unused]


def start(formats: Collection[str] | None = None, inputs: int | None = None) -> None:
    """Start the fork server in the background with the preloads of such a run.

    A fork server that is already running (started early, or by an earlier
    run in this process) is reused as it is: its preloads are only a head
    start, a worker imports whatever else it needs.
    """
    import multiprocessing as mp
    from multiprocessing import forkserver

    global _started
    _started = True
    mp.get_context("forkserver").set_forkserver_preload(preload_for(formats, inputs))
    threading.Thread(target=forkserver.ensure_running, daemon=True).start()


def _glance(raw: Path) -> tuple[set[str], int] | None:
    """(formats by suffix, files) of a small ``raw`` folder; None when it is big or holds archives."""
    formats: set[str] = set()
    files, stack = 0, [str(raw)]
    while stack:
        try:
            with os.scandir(stack.pop()) as it:
                for entry in it:
                    files += 1
                    if files > _EARLY_MAX_ENTRIES:
                        return None
                    if entry.is_dir():
                        stack.append(entry.path)
                        continue
                    name = entry.name.lower()
                    if name.endswith(_ARCHIVES):
                        return None  # members of any format
                    fmt = _SUFFIX.get(os.path.splitext(name)[1])
                    if fmt:
                        formats.add(fmt)
        except OSError:
            continue
    return formats, files


def early_start(raw: Path) -> None:
    """Start the fork server now when ``raw`` is a small folder (a quick look says what to preload).

    Does nothing when this process has started it already.
    """
    if _started:
        return
    seen = _glance(Path(raw))
    if seen is not None:
        start(*seen)


def early_start_argv(args: list[str]) -> None:
    """``early_start`` for a ``rigbench curate RAW OUT ...`` command line, before typer parses it.

    Reads only what it must (the two positional arguments, --executor); a
    command line it does not follow starts nothing here (the pipeline
    starts the fork server itself, later).
    """
    if not args or args[0] != "curate":
        return
    positional, executor, i = [], "local", 1
    while i < len(args):
        arg = args[i]
        if arg in ("--help", "-h"):
            return
        if arg.startswith("-") and arg not in _FLAGS:
            name, eq, value = arg.partition("=")
            if not eq:
                i += 1
                value = args[i] if i < len(args) else ""
            if name == "--executor":
                executor = value
        elif not arg.startswith("-"):
            positional.append(arg)
        i += 1
    if executor == "local" and len(positional) >= 2 and Path(positional[0]).is_dir():
        early_start(Path(positional[0]))
