"""From decoded joint tuples back to a ``Skeleton``, reporting what was guessed.

The report policy, shared by every scheme:

- a sequence that is not a sentence of the scheme (length not a multiple of
  the tuple size, unknown ids, PAD/BOS inside, GROUP where the scheme has
  none) raises ``MalformedSequenceError`` before anything is decoded;
- everything else decodes to a valid skeleton, and whatever had to be
  guessed is reported: joints sharing a voxel (``collisions``), a parent
  voxel held by several joints (the nearest already-decoded one, i.e. the
  latest earlier one, is taken), a parent voxel that no joint holds or a
  parent index out of range (attached to the nearest joint, in bins, among
  the earlier ones), a missing or repeated root, cycles (broken at the
  member nearest to the rooted tree). ``DecodeResult.ok`` is True only when
  nothing was reported; then topology and positions are exact to half a bin.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import MalformedSequenceError
from ..skeleton import Skeleton, topological_order
from .quantize import dequantize, find_collisions, voxel_keys

__all__ = ["DecodeResult", "finalize", "resolve_parents"]


@dataclass(frozen=True, eq=False)
class DecodeResult:
    """A decoded skeleton and the report of what decoding had to guess.

    skeleton:   the joints at bin centres, in sequence order unless a parent
                came later in the sequence (then topologically re-sorted)
    seq_index:  (J,) int64, position of each skeleton joint in the
                sequence's joint list (the inverse of that re-sort)
    segments:   (J,) int64, index of the group segment (GROUP token run) the
                joint was in; all 0 for schemes without groups
    groups:     (J,) group name per joint when the sequence had typed group
                tokens, else None (also set as ``skeleton.labels``)
    collisions: tuples of skeleton joint indices that share one voxel
    warnings:   one line per guess (see the module doc)
    n_prefix:   how many sequence joints came from a given prefix
                (``continue_from_prefix``); ``seq_index < n_prefix`` marks them
    """

    skeleton: Skeleton
    seq_index: np.ndarray
    segments: np.ndarray
    groups: tuple[str, ...] | None
    collisions: tuple[tuple[int, ...], ...]
    warnings: tuple[str, ...]
    n_prefix: int = 0

    @property
    def ok(self) -> bool:
        """True when nothing was guessed: no collisions, no warnings."""
        return not self.collisions and not self.warnings


def _nearest(q: np.ndarray, k: int, target: np.ndarray, candidates: np.ndarray) -> int:
    # Nearest candidate voxel (L2 in bins) to `target`, excluding joint k itself.
    candidates = candidates[candidates != k]
    d = ((q[candidates] - target) ** 2).sum(1)
    return int(candidates[int(np.argmin(d))])


def resolve_parents(own: np.ndarray, par: np.ndarray, bins: int, warnings: list[str]) -> np.ndarray:
    """Parents of joints given as (own voxel, parent voxel) tuples.

    own, par: (N, 3) int bin indices in sequence order. Returns (N,) int64
    parents, -1 for the root: the first joint whose parent voxel is its own
    voxel (joint 0 with a warning when none is). Appends guesses to
    ``warnings`` (module doc).
    """
    n = len(own)
    own_keys = voxel_keys(own, bins).tolist()
    par_keys = voxel_keys(par, bins).tolist()
    holders: dict[int, list[int]] = {}
    for k, key in enumerate(own_keys):
        holders.setdefault(key, []).append(k)
    selfref = [k for k in range(n) if own_keys[k] == par_keys[k]]
    root = selfref[0] if selfref else 0
    if not selfref:
        warnings.append("no joint repeats its own coordinates as its parent's; joint 0 taken as the root")
    parents = np.full(n, -1, dtype=np.int64)
    for k in range(n):
        if k == root:
            continue
        cands = [j for j in holders.get(par_keys[k], ()) if j != k]
        if len(cands) == 1:
            parents[k] = cands[0]
            continue
        if cands:
            earlier = [j for j in cands if j < k]
            parents[k] = earlier[-1] if earlier else cands[0]
            warnings.append(f"joint {k}: parent voxel {par[k].tolist()} is shared by joints {cands}; took {parents[k]}")
            continue
        pool = np.arange(k) if k > 0 else np.arange(n)
        parents[k] = _nearest(own, k, par[k], pool) if n > 1 else -1
        what = "repeats its own voxel but is not the root" if own_keys[k] == par_keys[k] else "names a parent voxel"
        warnings.append(
            f"joint {k} {what} {par[k].tolist()} that no joint holds; attached to nearest joint {parents[k]}"
        )
    return parents


def _reachable(parents: np.ndarray, root: int) -> np.ndarray:
    # Joints reachable from the root by following child links.
    n = len(parents)
    children: list[list[int]] = [[] for _ in range(n)]
    for k, p in enumerate(parents.tolist()):
        if p >= 0:
            children[p].append(k)
    seen = np.zeros(n, dtype=bool)
    stack = [root]
    while stack:
        k = stack.pop()
        seen[k] = True
        stack.extend(children[k])
    return seen


def _break_cycles(parents: np.ndarray, q: np.ndarray, root: int, warnings: list[str]) -> None:
    # Joints off the rooted tree sit on (or hang from) a cycle; cut one cycle
    # at a time at the member nearest to the tree, reattaching it there.
    while True:
        seen = _reachable(parents, root)
        if seen.all():
            return
        k = int(np.flatnonzero(~seen)[0])
        visited: set[int] = set()
        while k not in visited:
            visited.add(k)
            k = int(parents[k])
        cycle = [k]
        j = int(parents[k])
        while j != k:
            cycle.append(j)
            j = int(parents[j])
        tree = np.flatnonzero(seen)
        dists = [((q[tree] - q[c]) ** 2).sum(1).min() for c in cycle]
        c = cycle[int(np.argmin(dists))]
        parents[c] = _nearest(q, c, q[c], tree)
        warnings.append(f"joints {sorted(cycle)} formed a cycle; joint {c} reattached to joint {parents[c]}")


def finalize(
    own: np.ndarray,
    parents: np.ndarray,
    bins: int,
    warnings: list[str],
    segments: np.ndarray | None = None,
    groups: Sequence[str] | None = None,
) -> DecodeResult:
    """Build the ``DecodeResult``: break cycles, sort topologically, find collisions.

    own: (N, 3) int voxels in sequence order; parents: (N,) int64 with
    exactly one -1 (the root); segments / groups: per sequence joint.
    """
    n = len(own)
    if n == 0:
        raise MalformedSequenceError("the sequence holds no joints")
    parents = np.asarray(parents, dtype=np.int64).copy()
    roots = np.flatnonzero(parents < 0)
    assert len(roots) == 1, "resolvers leave exactly one root"
    _break_cycles(parents, own, int(roots[0]), warnings)
    order = topological_order(parents)
    inverse = np.empty_like(order)
    inverse[order] = np.arange(n)
    new_parents = np.where(parents[order] < 0, -1, inverse[np.maximum(parents[order], 0)])
    group_names = None if groups is None else tuple(groups[k] for k in order.tolist())
    skeleton = Skeleton(
        joints=dequantize(own[order], bins),
        parents=new_parents.astype(np.int32),
        names=tuple(f"joint_{k:03d}" for k in range(n)),
        labels=group_names,
    )
    collisions = tuple(tuple(sorted(int(inverse[k]) for k in c)) for c in find_collisions(own, bins))
    segs = np.zeros(n, dtype=np.int64) if segments is None else np.asarray(segments, dtype=np.int64)[order]
    return DecodeResult(
        skeleton=skeleton,
        seq_index=order,
        segments=segs,
        groups=group_names,
        collisions=tuple(sorted(collisions)),
        warnings=tuple(warnings),
    )
