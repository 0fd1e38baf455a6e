"""Prediction file kinds and their readers: each file -> one ``Prediction``.

Kinds, by name suffix (case-insensitive; the key is the name without it):

- ``.json``: rigbench JSON ``{"joints": [[x, y, z], ...], "parents": [...]}``;
- ``_rig.txt`` / ``_pred.txt`` / ``.txt``: RigNet rig text (``joints``,
  ``root``, ``hier`` lines, ``skin`` lines optional): RigNet's
  ``<name>_rig.txt`` and MagicArticulate / Puppeteer's ``<name>_pred.txt``
  (``joint{i}`` names);
- ``.npz``: arrays ``joints`` (J, 3) and ``parents`` (J,) (-1 for a root)
  or ``bones`` (B, 2) (parent, child) index pairs; ``.npy``: (J, 3) joints
  (no bones) or (J, 4) joints with the parent index as 4th column;
- every suffix ``rigbench.load`` reads except ``.obj`` (FBX, glTF/GLB,
  USD): the bind-pose skeleton, in the canonical frame (metres). A file with
  no mesh or skin (UniRig's skeleton-only FBX) is a prediction like any other.

``.obj`` files (meshes, e.g. RigNet's input beside its rig or
MagicArticulate's ``_skel.obj``) and anything else are not predictions.

**Same canonicalization as the ground truth**: a prediction that carries
skin weights (a full rigged file, or rig text with ``skin`` lines) goes
through curation's control-bone pruning (``curation.filters.clean_asset``),
as the ground truth did, so a curated file scored as its own prediction
matches it joint for joint. When the file's bones form several trees, the
loaders' join root is dropped and the rest is scored as a forest.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ...errors import LoadError
from ...skeleton import RiggedAsset
from .predictions import Prediction, fail, parse_json_prediction, validate_skeleton

__all__ = ["KINDS", "canonical_skeleton", "classify", "read_file"]

_TEXT = ("_rig.txt", "_pred.txt", ".txt")
KINDS = ("json", "rig", "array", "asset")
# LoadError codes that name a failure reason of their own; others are "unreadable".
_LOAD_REASONS = {"cyclic_hierarchy": "cyclic_hierarchy", "non_finite": "non_finite", "no_skeleton": "empty_skeleton"}


def _suffixes() -> list[tuple[str, str]]:
    from ...formats.reading import loaders

    table = [(s, "rig") for s in _TEXT] + [(".json", "json"), (".npz", "array"), (".npy", "array")]
    table += [(s, "asset") for s in loaders() if s != ".obj" and s not in _TEXT]
    return sorted(table, key=lambda x: len(x[0]), reverse=True)


def classify(name: str) -> tuple[str, str, str] | None:
    """``(key, kind, suffix)`` of a prediction file name, or None when it is no prediction kind."""
    low = name.lower()
    for suffix, kind in _suffixes():
        if low.endswith(suffix) and len(name) > len(suffix):
            return name[: -len(suffix)], kind, suffix
    return None


def canonical_skeleton(asset: RiggedAsset) -> tuple[np.ndarray, np.ndarray, int]:
    """(joints (J, 3), parents (J,), n_trees) of an asset after curation's cleaning.

    With skin weights: control-bone pruning (``clean_asset`` with curation's
    defaults). When several trees are left, the join root at index 0 is
    dropped, its children becoming the roots of a forest.
    """
    from ...curation.filters import FilterConfig, clean_asset

    if asset.skin is not None and len(asset.skin):
        asset, _ = clean_asset(asset, FilterConfig(renormalize_weights=False))
    sk = asset.skeleton
    joints, parents = sk.joints, sk.parents.astype(np.int64)
    if asset.n_trees > 1 and len(joints) > 1:
        joints, parents = joints[1:], np.where(parents[1:] <= 0, -1, parents[1:] - 1)
    return joints, parents, asset.n_trees


def _from_asset(asset_id: str, source: str, asset: RiggedAsset) -> Prediction:
    joints, parents, _ = canonical_skeleton(asset)
    return validate_skeleton(asset_id, source, joints, parents)


def _rig(asset_id: str, source: str, data: bytes) -> Prediction:
    from ...formats.rignet import parse_rig

    if not data.strip():
        return fail(asset_id, source, "empty_file", "the file is empty")
    try:
        skeleton, skin, n_trees = parse_rig(data.decode("utf-8"))
    except UnicodeDecodeError as err:
        return fail(asset_id, source, "unreadable", f"not UTF-8 text: {err}")
    except LoadError as err:
        return fail(asset_id, source, _LOAD_REASONS.get(err.code, "unreadable"), err.reason)
    except ValueError as err:
        return fail(asset_id, source, "unreadable", f"bad rig text: {err}")
    n_vertices = int(skin.vertex.max()) + 1 if skin is not None and len(skin) else 0
    # Only the skin's joint sums matter for pruning; the mesh is not needed.
    asset = RiggedAsset(asset_id, source, "rignet", np.zeros((n_vertices, 3)), np.zeros((0, 3), np.int32),
                        skeleton, skin, n_trees=n_trees)
    return _from_asset(asset_id, source, asset)


def _bones_to_parents(bones: np.ndarray, n: int) -> np.ndarray | str:
    b = np.asarray(bones)
    if b.ndim != 2 or b.shape[1] != 2 or (b.size and b.dtype.kind not in "iu"):
        return f"bones must be (B, 2) integer (parent, child) pairs, got {b.shape} {b.dtype}"
    parents = np.full(n, -1, np.int64)
    for p, c in b.astype(np.int64).tolist():
        if not (0 <= p < n and 0 <= c < n):
            return f"bone ({p}, {c}) indexes no joint (J = {n})"
        if parents[c] >= 0 and parents[c] != p:
            return f"joint {c} has two parents ({parents[c]} and {p})"
        parents[c] = p
    return parents


def _arrays(asset_id: str, source: str, data: bytes, npz: bool) -> Prediction:
    if not data:
        return fail(asset_id, source, "empty_file", "the file is empty")
    try:
        loaded = np.load(io.BytesIO(data), allow_pickle=False)
        arrays = {k: loaded[k] for k in loaded.files} if npz else {"joints": loaded}
    except ValueError as err:
        if "pickle" in str(err).lower():
            return fail(asset_id, source, "bad_structure", "object arrays need pickle: save parents as integers, "
                        "-1 for the root")
        return fail(asset_id, source, "unreadable", f"not a numpy {'.npz' if npz else '.npy'} file: {err}")
    except (OSError, EOFError) as err:
        return fail(asset_id, source, "unreadable", f"not a numpy {'.npz' if npz else '.npy'} file: {err}")
    joints = arrays.get("joints")
    if joints is None:
        return fail(asset_id, source, "bad_structure", f"no 'joints' array (has {', '.join(arrays) or 'none'})")
    if not npz and joints.ndim == 2 and joints.shape[1] == 4:
        return validate_skeleton(asset_id, source, joints[:, :3], joints[:, 3])
    if "parents" in arrays:
        return validate_skeleton(asset_id, source, joints, arrays["parents"].reshape(-1))
    n = len(joints) if joints.ndim >= 1 else 0
    if "bones" in arrays:
        parents = _bones_to_parents(arrays["bones"], n)
        if isinstance(parents, str):
            return fail(asset_id, source, "bad_structure", parents)
        return validate_skeleton(asset_id, source, joints, parents)
    return validate_skeleton(asset_id, source, joints, np.full(n, -1, np.int64))


def _asset(asset_id: str, path: Path, source: str) -> Prediction:
    from ...formats.reading import load

    if path.stat().st_size == 0:
        return fail(asset_id, source, "empty_file", "the file is empty")
    try:
        assets = load(path)
    except LoadError as err:
        return fail(asset_id, source, _LOAD_REASONS.get(err.code, "unreadable"), err.reason)
    if len(assets) != 1:
        return fail(asset_id, source, "unreadable", f"the file holds {len(assets)} assets, expected 1")
    return _from_asset(asset_id, source, assets[0])


def read_file(asset_id: str, kind: str, path: Path) -> Prediction:
    """One prediction file of ``kind`` (``classify``) -> a ``Prediction``; OSError passes through."""
    source = path.name
    if kind == "json":
        return parse_json_prediction(asset_id, source, path.read_bytes())
    if kind == "rig":
        return _rig(asset_id, source, path.read_bytes())
    if kind == "array":
        return _arrays(asset_id, source, path.read_bytes(), path.name.lower().endswith(".npz"))
    return _asset(asset_id, path, source)
