"""Matching prediction file names to ground-truth assets.

A file's key (its name without the kind suffix, ``readers.classify``) is
tried, in order, as:

1. an asset id of the scored split;
2. a short name of the ``export-inputs`` index (``Cow``, ``Cow-2``);
3. the stem of a source file (``Cow`` for ``animals/Cow.glb``), through the
   dataset's manifest, when exactly one accepted asset has that stem.

A key that names an asset of another split, several assets, or nothing is
**unmatched**, with the reason (and the candidates) — never guessed.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

from .inputs import InputsIndex, source_stem
from .predictions import Resolver

__all__ = ["make_resolver"]

_HEX = re.compile(r"^[0-9a-f]{64}$")


def make_resolver(split: str, split_ids: Iterable[str], sources: Iterable[tuple[str, str]],
                  inputs: InputsIndex | None = None) -> Resolver:
    """A ``Resolver`` for the assets ``split_ids`` of ``split``.

    ``sources``: (source path, asset id) of every accepted asset of the
    dataset (manifest and split rows), for stems and "in another split";
    ``inputs``: the export-inputs index, for short names.
    """
    ids = set(split_ids)
    known: dict[str, str] = {}
    stems: dict[str, dict[str, str]] = {}
    for src, asset_id in sources:
        if not asset_id:
            continue
        known[asset_id] = src
        stems.setdefault(source_stem(src), {})[asset_id] = src
    names = inputs.by_name if inputs is not None else {}

    def elsewhere(asset_id: str, how: str) -> tuple[None, str]:
        src = known.get(asset_id, "")
        return None, f"{how} asset {asset_id[:12]}{f' ({src})' if src else ''}, which is not in split '{split}'"

    def resolve(key: str) -> tuple[str | None, str]:
        if key in ids:
            return key, ""
        if key in names:
            asset_id = names[key]
            return (asset_id, "") if asset_id in ids else elsewhere(asset_id, f"short name {key!r} is")
        if _HEX.match(key.lower()) and key.lower() in known:
            return elsewhere(key.lower(), "the id of")
        cands = stems.get(key, {})
        if len(cands) == 1:
            (asset_id, _), = cands.items()
            return (asset_id, "") if asset_id in ids else elsewhere(asset_id, f"source stem {key!r} is")
        if len(cands) > 1:
            listed = ", ".join(sorted(cands.values())[:4]) + (" ..." if len(cands) > 4 else "")
            return None, (f"ambiguous: source stem {key!r} names {len(cands)} assets ({listed}); "
                          "name the file by asset id or export-inputs short name")
        return None, f"no asset id, short name or source stem {key!r} in the dataset"

    return resolve
