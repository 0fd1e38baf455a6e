"""MagicArticulate / Puppeteer's evaluation preprocessing (``--peer-preprocess magicarticulate``).

Their ``evaluate.py`` runs ``merge_duplicate_joints_and_fix_bones`` on both
the prediction and the ground truth before scoring (``utils/save_utils.py``),
so their published numbers include it. The steps, as their code does them
(written here from that description, on joints (J, 3) and (B, 2) (parent,
child) bone index pairs):

1. **Merge** (``tol`` = 0.0025): joints are visited in index order; each
   joint not yet taken opens a group with every later untaken joint closer
   than ``tol`` *to it* (not transitively). A group's representative is the
   root when the root is in it, else its first joint. Bones are mapped to
   representatives; self-bones (p == c) are dropped, repeated (p, c) pairs
   kept once (order matters: (a, b) and (b, a) are different). Joints on no
   remaining bone are removed, except the root; the rest keep their order.
2. **Connect** (``threshold`` = 8 tol = 0.02): while the bone graph
   (undirected) has several components — numbered by a breadth-first walk
   from the lowest unvisited joint — the globally closest joint pair between
   two components is found (component pairs in order, the first strictly
   smaller distance wins; inside a pair the first minimum in row-major
   order). If closer than ``threshold`` the second joint is merged into the
   first (removed, indices above it shift down, self-bones dropped), else a
   bone (first, second) is added. At most J + 1 rounds (J: the joints after step 1).

The result is joints and bone pairs, not a parents array (a joint can end
with two parents), so it is scored with ``metrics.score_bones``.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from scipy.spatial.distance import cdist

from .bones import bone_pairs

__all__ = ["MERGE_TOL", "PEER_PREPROCESS", "connect_components", "merge_duplicate_joints", "preprocess"]

MERGE_TOL = 0.0025
PEER_PREPROCESS = ("none", "magicarticulate")


def merge_duplicate_joints(
    joints: np.ndarray, bones: np.ndarray, root: int | None, tol: float = MERGE_TOL
) -> tuple[np.ndarray, np.ndarray, int | None]:
    """Step 1: ``(joints (J', 3), bones (B', 2), root index or None)``."""
    joints = np.asarray(joints, np.float64)
    n = len(joints)
    rep = list(range(n))
    used = [False] * n
    # All close pairs at once (few in practice), then the greedy pass over plain lists.
    ii, jj = np.nonzero(np.triu(cdist(joints, joints) < tol, 1))
    near: dict[int, list[int]] = {}
    for i, j in zip(ii.tolist(), jj.tolist()):
        near.setdefault(i, []).append(j)
    for i in range(n):
        if used[i]:
            continue
        used[i] = True
        group = [i]
        for j in near.get(i, ()):
            if not used[j]:
                used[j] = True
                group.append(j)
        head = root if root is not None and root in group else group[0]
        for j in group:
            rep[j] = head
    seen: set[tuple[int, int]] = set()
    kept: list[tuple[int, int]] = []
    for p, c in np.asarray(bones, np.int64).reshape(-1, 2).tolist():
        pair = (rep[p], rep[c])
        if pair[0] != pair[1] and pair not in seen:
            seen.add(pair)
            kept.append(pair)
    new_root = None if root is None else rep[root]
    live = sorted({k for pair in kept for k in pair} | ({new_root} if new_root is not None else set()))
    index = {old: new for new, old in enumerate(live)}
    out_bones = np.array([[index[p], index[c]] for p, c in kept], np.int64).reshape(-1, 2)
    return joints[live], out_bones, None if new_root is None else index[new_root]


def _components(n: int, bones: list[list[int]]) -> list[list[int]]:
    graph: list[list[int]] = [[] for _ in range(n)]
    for p, c in bones:
        graph[p].append(c)
        graph[c].append(p)
    seen = [False] * n
    out = []
    for start in range(n):
        if seen[start]:
            continue
        seen[start] = True
        comp, queue = [], deque([start])
        while queue:
            k = queue.popleft()
            comp.append(k)
            for m in graph[k]:
                if not seen[m]:
                    seen[m] = True
                    queue.append(m)
        out.append(comp)
    return out


def connect_components(
    joints: np.ndarray, bones: np.ndarray, root: int | None, threshold: float = 8 * MERGE_TOL, max_rounds: int = 0
) -> tuple[np.ndarray, np.ndarray, int | None]:
    """Step 2: merge or bridge components until one is left; ``max_rounds`` 0 means J + 1."""
    joints = np.asarray(joints, np.float64)
    cur = [list(b) for b in np.asarray(bones, np.int64).reshape(-1, 2).tolist()]
    limit = max_rounds or len(joints)
    rounds = 0
    while True:
        comps = _components(len(joints), cur)
        if len(comps) == 1:
            break
        best, best_d = None, np.inf
        for a in range(len(comps)):
            for b in range(a + 1, len(comps)):
                d = cdist(joints[comps[a]], joints[comps[b]])
                r, c = np.unravel_index(np.argmin(d), d.shape)
                if d[r, c] < best_d:
                    best_d, best = float(d[r, c]), (comps[a][r], comps[b][c])
        if best is None:
            break
        j1, j2 = best
        if best_d < threshold:
            moved = [[j1 if p == j2 else p, j1 if c == j2 else c] for p, c in cur]
            # indices above the removed joint shift down by one
            cur = [[p - (p > j2), c - (c > j2)] for p, c in moved if p != c]
            if root is not None:
                root = j1 if root == j2 else root
                root -= root > j2
            joints = np.delete(joints, j2, axis=0)
        else:
            cur.append([j1, j2])
        rounds += 1
        if rounds > limit:
            break
    return joints, np.array(cur, np.int64).reshape(-1, 2), root


def preprocess(joints: np.ndarray, parents: np.ndarray, mode: str = "magicarticulate"
               ) -> tuple[np.ndarray, np.ndarray]:
    """A skeleton (joints (J, 3), parents (J,)) -> ``(joints, bone pairs)`` after ``mode``.

    ``none``: the skeleton's own bones; ``magicarticulate``: steps 1 and 2
    with the root (the first joint with parent -1) as their root index.
    """
    joints = np.asarray(joints, np.float64)
    parents = np.asarray(parents, np.int64)
    pairs = bone_pairs(parents)
    if mode == "none" or len(joints) == 0:
        return joints, pairs
    if mode != "magicarticulate":
        raise ValueError(f"peer preprocess must be one of {', '.join(PEER_PREPROCESS)}, got {mode!r}")
    roots = np.flatnonzero(parents < 0)
    root = int(roots[0]) if len(roots) else None
    j, b, root = merge_duplicate_joints(joints, pairs, root)
    j, b, _ = connect_components(j, b, root)
    return j, b
