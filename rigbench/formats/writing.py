"""The writer table: ``rigbench.save(asset, path)`` dispatches on the file's extension.

Formats (each module builds its file from a ``RiggedAsset`` in the
canonical frame: Y up, metres, bind pose):

- ``.glb`` / ``.gltf`` (``gltf/write.py``): glTF 2.0; a ``.gltf`` carries its
  buffer as a base64 data URI, so every glTF written is one file;
- ``.usd`` / ``.usdc`` (crate) and ``.usda`` (text) (``usd/write.py``, pxr UsdSkel);
  ``.usd`` with ``encoding="ascii"`` is text;
- ``.fbx`` (``fbx/write.py``): FBX 7400, binary by default, ``encoding="ascii"``
  for ASCII;
- ``.obj`` / ``_rig.txt``: RigNet OBJ + rig text (``rignet.save_rignet``),
  which has no pose: ``pose`` is ignored there.

``pose``: optional (J, 3, 3) local joint rotations; the file's node
transforms then carry that current pose (see ``pose.py``) while its bind
data and mesh stay the bind pose, so ``rigbench.load`` returns the asset's
bind pose either way. Every file is written to a temporary name in the
target directory and renamed, so a reader never sees half a file.
"""

from __future__ import annotations

import importlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..errors import RigbenchError, UnsupportedFormatError, WriteError
from ..skeleton import RiggedAsset
from .pose import check_pose

__all__ = ["save", "writers"]

# suffix -> format; compound suffixes are matched first.
_TABLE: dict[str, str] = {
    ".glb": "gltf",
    ".gltf": "gltf",
    ".usd": "usd",
    ".usda": "usd",
    ".usdc": "usd",
    ".fbx": "fbx",
    ".obj": "rignet",
    "_rig.txt": "rignet",
}
# The encoding each suffix implies, or None where ``encoding`` chooses.
_IMPLIED = {".glb": "binary", ".gltf": "ascii", ".usda": "ascii", ".usdc": "binary",
            ".obj": "ascii", "_rig.txt": "ascii", ".usd": None, ".fbx": None}
_ENCODINGS = ("binary", "ascii")


def writers() -> dict[str, str]:
    """Writable suffixes -> format name."""
    return dict(_TABLE)


def _suffix(path: Path) -> str:
    name = path.name.lower()
    for suffix in sorted(_TABLE, key=len, reverse=True):
        if name.endswith(suffix):
            return suffix
    supported = ", ".join(sorted(_TABLE))
    raise UnsupportedFormatError(path, f"cannot write file type {path.suffix!r} (supported: {supported})")


def save(asset: RiggedAsset, path: str | Path, *, pose: np.ndarray | None = None,
         encoding: str | None = None) -> list[Path]:
    """Write ``asset`` to ``path`` in the format its extension names; returns the paths written.

    pose: optional (J, 3, 3) local rotations of the current pose (None: bind pose).
    encoding: ``"binary"`` or ``"ascii"`` for ``.fbx`` (default binary) and
    ``.usd`` (default crate); other suffixes imply theirs.
    Raises ``UnsupportedFormatError`` for an unknown extension and
    ``WriteError`` (one line naming ``path``) for a missing or unwritable
    directory, a bad pose or a bad encoding.
    """
    path = Path(path)
    suffix = _suffix(path)
    fmt = _TABLE[suffix]
    implied = _IMPLIED[suffix]
    if encoding is not None and encoding not in _ENCODINGS:
        raise WriteError(path, f"encoding must be one of {', '.join(_ENCODINGS)}, got {encoding!r}")
    if encoding is not None and implied is not None and encoding != implied:
        raise WriteError(path, f"{suffix} files are {implied}; encoding {encoding!r} needs another extension")
    encoding = encoding or implied or "binary"
    if not path.parent.is_dir():
        what = "is not a directory" if path.parent.exists() else "does not exist"
        raise WriteError(path, f"directory {path.parent} {what}")
    try:
        rotations = check_pose(pose, asset.skeleton.n_joints)
    except ValueError as err:
        raise WriteError(path, str(err)) from err
    try:
        if fmt == "rignet":
            from .rignet import save_rignet

            return list(save_rignet(asset, path))
        if fmt == "usd":
            from .usd.write import write_usd

            _atomic(path, lambda tmp: write_usd(asset, rotations, tmp, ascii=encoding == "ascii"))
        else:
            module = importlib.import_module(f"{__package__}.{fmt}.write")
            data = module.encode(asset, rotations, binary=encoding == "binary")
            _atomic(path, lambda tmp: tmp.write_bytes(data))
    except RigbenchError:
        raise
    except ValueError as err:  # an asset the format cannot hold (over 65535 glTF joints)
        raise WriteError(path, str(err)) from err
    except OSError as err:
        raise WriteError(path, f"cannot write: {err.strerror or err}") from err
    return [path]


def _atomic(path: Path, write: Callable[[Path], object]) -> None:
    """Run ``write(tmp)`` on a temporary file next to ``path`` (same suffix), then rename it onto ``path``."""
    # The temporary keeps the suffix because pxr picks the USD encoding from it.
    fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".tmp" + path.suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it private; a saved file is not
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
