"""The loader table: one loader per format, registered by extension.

Each format module exposes ``load(path: Path, data: bytes, asset_id: str)
-> list[RiggedAsset]`` and is imported only when a file of its format is
loaded, so that ``import rigbench`` never pulls in pxr or pygltflib.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
from pathlib import Path

from ..constants import TOL
from ..errors import CorruptFileError, LoadError, RigbenchError, UnsupportedFormatError
from ..skeleton import RiggedAsset
from .archive import is_archive, read_member, split_member

__all__ = ["UNREADABLE", "asset_id_of", "load", "loader_module", "loaders", "read_input", "unreadable_kind"]

# suffix -> (format name, module). Compound suffixes are matched first.
_TABLE: dict[str, tuple[str, str]] = {
    "_rig.txt": ("rignet", "rignet"),
    ".obj": ("rignet", "rignet"),
    ".glb": ("gltf", "gltf.read"),
    ".gltf": ("gltf", "gltf.read"),
    ".vrm": ("gltf", "gltf.read"),
    ".fbx": ("fbx", "fbx.read"),
    ".usd": ("usd", "usd.read"),
    ".usda": ("usd", "usd.read"),
    ".usdc": ("usd", "usd.read"),
    ".usdz": ("usd", "usd.read"),
    ".pmx": ("mmd", "mmd"),
    ".pmd": ("mmd", "mmd"),
    ".dae": ("collada", "collada"),
    ".blend": ("blend", "blend.read"),
}
_FORMATS = {fmt: module for fmt, module in _TABLE.values()}

# Rigged-model formats that crawls contain and rigbench does not read:
# suffix -> (kind, what it is). Listed as ``unsupported_format`` with the kind.
UNREADABLE: dict[str, tuple[str, str]] = {
    ".x": ("directx-x", "DirectX .x model"),
    ".md5mesh": ("md5", "Doom 3 MD5 mesh"),
    ".iqm": ("iqm", "Inter-Quake Model"),
    ".iqe": ("iqm", "Inter-Quake Export (text)"),
    ".3ds": ("3ds", "3D Studio mesh"),
    ".max": ("3dsmax", "3ds Max scene"),
    ".ma": ("maya", "Maya ASCII scene"),
    ".mb": ("maya", "Maya binary scene"),
    ".c4d": ("cinema4d", "Cinema 4D scene"),
    ".lwo": ("lightwave", "LightWave object"),
    ".lws": ("lightwave", "LightWave scene"),
    ".smd": ("smd", "Valve StudioMDL data"),
    ".mdl": ("mdl", "Quake/Valve model"),
    ".md2": ("md2", "Quake II model"),
    ".md3": ("md3", "Quake III model"),
    ".ms3d": ("ms3d", "MilkShape 3D model"),
    ".b3d": ("b3d", "Blitz3D model"),
    ".cob": ("cob", "Caligari trueSpace object"),
    ".mesh": ("ogre", "Ogre mesh"),
    ".abc": ("alembic", "Alembic cache"),
    ".bvh": ("bvh", "BVH motion capture (skeleton, no mesh)"),
    ".mqo": ("metasequoia", "Metasequoia model"),
    ".vmd": ("vmd", "MMD motion data"),
}


def unreadable_kind(name: str) -> tuple[str, str] | None:
    """(kind, description) when ``name`` is a known rigged-model format rigbench cannot read, else None."""
    lower = name.lower()
    if any(lower.endswith(suffix) for suffix in _TABLE):
        return None
    suffix = "." + lower.rsplit(".", 1)[-1] if "." in lower else ""
    return UNREADABLE.get(suffix)


def loaders() -> dict[str, str]:
    """Supported suffixes -> format name."""
    return {suffix: fmt for suffix, (fmt, _) in _TABLE.items()}


def loader_module(fmt: str):
    """The module that reads format ``fmt`` (imported on first use)."""
    return importlib.import_module(f"{__package__}.{_FORMATS[fmt]}")


def _entry(path: Path) -> tuple[str, str]:
    name = path.name.lower()
    for suffix in sorted(_TABLE, key=len, reverse=True):
        if name.endswith(suffix):
            return _TABLE[suffix]
    supported = ", ".join(sorted(_TABLE))
    known = unreadable_kind(name)
    if known is not None:
        raise UnsupportedFormatError(path, f"{known[1]} ({known[0]}): a known format rigbench cannot read "
                                           f"(supported: {supported})")
    if is_archive(name):
        raise UnsupportedFormatError(path, f"an archive: load a member as '{path.name}!/inner/path' "
                                           "(curate opens archives itself)")
    raise UnsupportedFormatError(path, f"unsupported file type {path.suffix!r} (supported: {supported})")


def asset_id_of(data: bytes) -> str:
    """sha256 hex of the file bytes: the asset's identity everywhere in rigbench."""
    return hashlib.sha256(data).hexdigest()


def read_input(path: Path) -> bytes:
    """The bytes of a file, or of an archive member named ``archive.zip!/inner/path``.

    Raises ``LoadError`` naming ``path`` (missing, not a file, too large,
    unreadable, empty; the archive's own reasons for a member).
    """
    member = split_member(path)
    if member is not None:
        data = read_member(*member)
    else:
        if not path.is_file():
            raise LoadError(path, "no such file" if not path.exists() else "not a regular file")
        try:
            size = path.stat().st_size
            if size > TOL.max_file_bytes:
                raise LoadError(path, f"file is {size} bytes, over the {TOL.max_file_bytes}-byte limit")
            data = path.read_bytes()
        except OSError as err:
            raise LoadError(path, f"cannot read: {err.strerror or err}") from err
    if not data:
        raise CorruptFileError(path, "empty file")
    return data


def load(path: str | Path, *, source: str | None = None, asset_id: str | None = None) -> list[RiggedAsset]:
    """Load every rigged asset in ``path``.

    Returns a list of ``RiggedAsset`` in the canonical frame (Y up, metres,
    world-space bind pose). ``path`` may name an archive member,
    ``archive.zip!/inner/model.fbx`` (read in memory). ``source`` overrides the recorded source path
    (datasets record it relative to the raw root). ``asset_id``: the sha256
    of the file's bytes when the caller already has it (curation hashes
    every input once, up front), so that the bytes are not hashed twice. Raises a ``LoadError``
    subclass naming the file and the reason for anything that is not a
    readable rigged asset; no other exception escapes for bad input.
    """
    path = Path(path)
    fmt, module_name = _entry(path)
    data = read_input(path)
    try:
        module = importlib.import_module(f"{__package__}.{module_name}")
        assets = module.load(path, data, asset_id or asset_id_of(data))
    except ImportError as err:
        # A format library missing from this environment (usd-core, pygltflib).
        raise LoadError(path, f"the {fmt} loader cannot run here: {err}") from err
    except LoadError as err:
        if err.path is None:  # raised by a pure helper that did not know the file
            raise type(err)(path, err.reason) from err
        raise
    except RigbenchError as err:
        raise LoadError(path, str(err)) from err
    except (ValueError, KeyError, IndexError, TypeError, AttributeError, OverflowError,
            MemoryError, RecursionError, UnicodeError, ZeroDivisionError) as err:
        # A loader bug or a malformed file that slipped past the loader's own
        # checks: still one line naming the file, never a traceback.
        raise CorruptFileError(path, f"malformed {fmt} file ({type(err).__name__}: {err})") from err
    if source is not None:
        assets = [dataclasses.replace(a, source=source) for a in assets]
    return assets
