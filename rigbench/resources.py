"""Where the checked-in tables of ``manifests/`` live.

the project keeps taxonomies, alias tables and reference splits in the top-level
``manifests/`` folder, next to the package; the README installs the package
in editable mode, so the folder is found beside it.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

from .errors import RigbenchError

__all__ = ["MANIFESTS", "manifest_path", "taxonomy"]

MANIFESTS = Path(__file__).resolve().parents[1] / "manifests"


def manifest_path(name: str) -> Path:
    """Path of ``manifests/<name>``; a clear error when the folder is missing."""
    path = MANIFESTS / name
    if not path.exists():
        raise RigbenchError(f"{path}: missing; install rigbench from its repository (pip install -e .)")
    return path


@cache
def taxonomy() -> dict:
    """The semantic taxonomy: {"humanoid": {"groups": [...], "classes": {class: group}}, "tetrapod": ...}."""
    return json.loads(manifest_path("taxonomy.json").read_text(encoding="utf-8"))
