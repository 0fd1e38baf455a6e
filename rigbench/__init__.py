"""rigbench: rigged-asset curation, skeleton tokenization and a pinned skeleton benchmark."""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .errors import RigbenchError
from .version import __version__  # noqa: F401  (rigbench.__version__)

if TYPE_CHECKING:
    from .formats.reading import load, loaders
    from .formats.writing import save
    from .skeleton import Normalization, RiggedAsset, Skeleton, SkinWeights

__all__ = [
    "Normalization",
    "RigbenchError",
    "RiggedAsset",
    "Skeleton",
    "SkinWeights",
    "load",
    "loaders",
    "save",
]

# The public names, imported on first use (PEP 562): `import rigbench` (and so every
# `rigbench` command, `--help` included) then does not pay numpy before it needs it.
_LAZY = {
    "load": ".formats.reading", "loaders": ".formats.reading", "save": ".formats.writing",
    "Normalization": ".skeleton", "RiggedAsset": ".skeleton", "Skeleton": ".skeleton", "SkinWeights": ".skeleton",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'rigbench' has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
