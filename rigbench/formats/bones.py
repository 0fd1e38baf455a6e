"""Bone tables to a ``RiggedAsset``: the shared last step of the MMD, COLLADA and Blender readers.

Those formats give a flat table of bones (name, parent index, bind
position) and per-vertex weights that index the table. ``assemble`` keeps
the chosen bones, re-parents each kept bone to its nearest kept ancestor,
joins several root trees under one synthetic ``__root__`` (flagged with
``n_trees > 1``, as the glTF loader does, so that the single-tree filter
and control-bone pruning decide), and remaps the weights.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import CyclicHierarchyError, EmptyAssetError
from ..skeleton import RiggedAsset, Skeleton, SkinWeights, topological_order

__all__ = ["ancestors_closure", "assemble"]


def ancestors_closure(parents: Sequence[int], seed: np.ndarray) -> np.ndarray:
    """(B,) bool: ``seed`` bones plus all their ancestors; a parent cycle raises.

    parents: (B,) ints, -1 (or out of range) for none; seed: (B,) bool.
    """
    keep = np.asarray(seed, bool).copy()
    n = len(keep)
    for b in np.flatnonzero(seed).tolist():
        p, steps = int(parents[b]), 0
        while 0 <= p < n and not keep[p]:
            keep[p] = True
            p, steps = int(parents[p]), steps + 1
            if steps > n:
                raise CyclicHierarchyError(None, f"bone parents form a cycle (through bone {b})")
    return keep


def _nearest_kept(parents: Sequence[int], keep: np.ndarray) -> np.ndarray:
    """(B,) index of each bone's nearest kept proper ancestor, -1 for none."""
    n = len(keep)
    out = np.full(n, -1, np.int64)
    for b in range(n):
        p, steps = int(parents[b]), 0
        while 0 <= p < n and not keep[p]:
            p, steps = int(parents[p]), steps + 1
            if steps > n:
                raise CyclicHierarchyError(None, f"bone parents form a cycle (through bone {b})")
        out[b] = p if 0 <= p < n else -1
    return out


def assemble(path: Path | str, asset_id: str, fmt: str, *, names: Sequence[str], parents: Sequence[int],
             positions: np.ndarray, keep: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
             weight_vertex: np.ndarray, weight_bone: np.ndarray, weight: np.ndarray,
             warnings: list[str]) -> RiggedAsset:
    """One ``RiggedAsset`` from a bone table (Y-up metres already).

    names, parents (-1 none), positions (B, 3): the bone table; keep (B,)
    bool: bones that become joints; vertices (V, 3), faces (F, 3); weight_*:
    (N,) sparse (vertex, bone, weight) triplets indexing the bone table.
    Weights on bones that are not kept, and zero weights, are dropped.
    """
    keep = np.asarray(keep, bool)
    if not keep.any():
        raise EmptyAssetError(None, "no bone to keep: the skeleton is empty")
    up = _nearest_kept(parents, keep)
    kept = np.flatnonzero(keep)
    where = np.full(len(keep), -1, np.int64)
    where[kept] = np.arange(len(kept))
    jp = np.where(up[kept] >= 0, where[np.maximum(up[kept], 0)], -1)
    pos = np.asarray(positions, np.float64)[kept]
    jn = [str(names[b]) for b in kept]
    roots = np.flatnonzero(jp < 0)
    n_trees = len(roots)
    if n_trees > 1:
        warnings.append(f"{n_trees} bone trees joined under '__root__'")
        jp = np.where(jp < 0, len(kept), jp)
        jp = np.append(jp, -1)
        pos = np.vstack([pos, np.zeros(3)])
        jn.append("__root__")
    skeleton = Skeleton.from_parents(pos, jp, jn)
    # Map table index -> final joint index (from_parents reorders topologically).
    order = topological_order(np.asarray(jp, np.int64))
    new_of = np.empty_like(order)
    new_of[order] = np.arange(len(order))
    final = np.full(len(keep), -1, np.int64)
    final[kept] = new_of[: len(kept)]
    wv = np.asarray(weight_vertex, np.int64)
    wb = np.asarray(weight_bone, np.int64)
    ww = np.asarray(weight, np.float64)
    ok = (ww > 0) & (wb >= 0) & (wb < len(keep))
    ok[ok] &= final[wb[ok]] >= 0
    dropped = int(((ww > 0) & ~ok).sum())
    if dropped:
        warnings.append(f"{dropped} weight(s) on bones that are not joints dropped")
    skin = None
    if ok.any():
        # One triplet per (vertex, joint): formats that list a bone twice for
        # a vertex (BDEF2 with both bones equal, several groups) add up.
        nj = skeleton.n_joints
        key, inv = np.unique(wv[ok] * nj + final[wb[ok]], return_inverse=True)
        total = np.bincount(inv.ravel(), weights=ww[ok], minlength=len(key))
        skin = SkinWeights((key // nj).astype(np.int32), (key % nj).astype(np.int32), total)
    return RiggedAsset(
        asset_id=asset_id, source=str(path), format=fmt,
        vertices=np.asarray(vertices, np.float64).reshape(-1, 3),
        faces=np.asarray(faces, np.int64).reshape(-1, 3),
        skeleton=skeleton, skin=skin, n_trees=n_trees, warnings=tuple(warnings),
    )

