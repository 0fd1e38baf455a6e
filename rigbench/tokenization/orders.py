"""Semantic groups and the joint orderings the tokenizers emit.

Groups come from ``manifests/taxonomy.json`` (``rigbench.resources.taxonomy``):
humanoids use main -> hair -> cloth -> other, every other category uses the
tetrapod taxonomy main -> auxiliary. A label may be a class name
(``upper_arm``) or a group name (``cloth``) of the chosen taxonomy.

Which taxonomy: ``category == "humanoid"`` -> humanoid, any other category ->
tetrapod; with ``category=None`` it is detected from the label set: the one
taxonomy that knows every label, or humanoid when both do (the labels
shared by both, like ``spine`` or ``main``, then only differ for ``tail``,
``hair`` and ``accessory``; pass ``category`` to be explicit).

Orderings (all deterministic, ties broken by joint index):

- within a group the joints form a forest (a joint whose parent is in
  another group starts a *component*: it is the joint adjacent to the rest of
  the skeleton, which is how the docs' "group root" generalises to several
  strands of hair or cloth); the skeleton root is always in the main group
  and always starts it;
- component roots, and the children of every joint, are visited in (z, y, x)
  order of their quantized coordinates;
- ``dfs`` visits each component depth-first (preorder), ``bfs`` level by
  level across the group's components, ``index`` keeps joint-index order.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cache

import numpy as np

from ..errors import TokenizationError
from ..resources import taxonomy

__all__ = ["TAXONOMIES", "joint_groups", "joint_order", "resolve_taxonomy", "taxonomy_groups"]

TAXONOMIES = ("humanoid", "tetrapod")
WITHIN = ("dfs", "bfs", "index")


@cache
def taxonomy_groups(name: str) -> tuple[str, ...]:
    """The group names of taxonomy ``name`` in emission order."""
    return tuple(taxonomy()[name]["groups"])


@cache
def _label_map(name: str) -> dict[str, int]:
    # Label (class or group name) -> group index, built once per taxonomy.
    tax = taxonomy()[name]
    groups = list(tax["groups"])
    table = {cls: groups.index(group) for cls, group in tax["classes"].items()}
    table.update({group: i for i, group in enumerate(groups)})
    return table


def resolve_taxonomy(labels: Sequence[str] | None, category: str | None = None) -> str:
    """Taxonomy name for a label set: from ``category`` when given, else detected (module doc)."""
    if category is not None:
        return "humanoid" if category == "humanoid" else "tetrapod"
    if labels is None:
        return "humanoid"
    present = set(labels)
    fits = [name for name in TAXONOMIES if present <= _label_map(name).keys()]
    if not fits:
        unknown = sorted(present - _label_map("humanoid").keys() - _label_map("tetrapod").keys())
        raise TokenizationError(
            f"unknown semantic label(s) {unknown[:5]}: not a class or group of the humanoid or"
            " tetrapod taxonomy (manifests/taxonomy.json)"
        )
    return fits[0]


def joint_groups(
    labels: Sequence[str] | None, n_joints: int, category: str | None = None
) -> tuple[np.ndarray, str]:
    """Group index of every joint.

    labels: (J,) class or group names, or None (every joint in main).
    Returns ((J,) int64 group indices into ``taxonomy_groups(name)``, name).
    The root (joint 0) is forced into main (the docs: the main group's DFS
    starts at the skeleton root). Raises ``TokenizationError`` for a label
    the taxonomy does not know, or a label count that is not J.
    """
    name = resolve_taxonomy(labels, category)
    if labels is None:
        return np.zeros(n_joints, dtype=np.int64), name
    if len(labels) != n_joints:
        raise TokenizationError(f"{len(labels)} labels for {n_joints} joints")
    table = _label_map(name)
    try:
        groups = np.array(list(map(table.__getitem__, labels)), dtype=np.int64)
    except KeyError as err:
        raise TokenizationError(
            f"label {err.args[0]!r} is not a class or group of the {name} taxonomy"
            f" (groups {list(taxonomy_groups(name))})"
        ) from err
    groups[0] = 0
    return groups, name


def joint_order(
    q: np.ndarray, parents: np.ndarray, groups: np.ndarray | None = None, within: str = "dfs"
) -> np.ndarray:
    """The order in which a tokenizer emits the joints.

    q: (J, 3) int quantized coordinates; parents: (J,) with parents[0] == -1
    and parents[k] < k; groups: (J,) group indices (None: one group);
    within: "dfs" | "bfs" | "index". Returns (J,) int64 joint indices sorted
    by group, each group ordered as the module doc says.
    """
    n = len(parents)
    parents = np.asarray(parents, dtype=np.int64)
    if groups is None:
        groups = np.zeros(n, dtype=np.int64)
    if within == "index":
        return np.argsort(groups, kind="stable")
    if within not in WITHIN:
        raise TokenizationError(f"unknown within-group order {within!r}; expected one of {list(WITHIN)}")
    # A joint whose parent is in another group is the root of a component;
    # -2 marks the skeleton root so that it sorts ahead of all of them.
    effective = parents.copy()
    effective[groups[parents] != groups] = -1
    effective[0] = -2
    # One sort puts component roots first (by group, then zyx), then every
    # joint's children as one contiguous run in (z, y, x) order; children
    # share their parent's group, so the group key never splits a run.
    srt = np.lexsort((q[:, 0], q[:, 1], q[:, 2], groups, effective))
    counts = np.bincount(effective + 2, minlength=n + 2)
    n_roots = int(counts[0] + counts[1])
    counts = counts[2:]
    starts = (n_roots + np.cumsum(counts) - counts).tolist()
    counts = counts.tolist()
    srt_list = srt.tolist()
    roots_list = srt_list[:n_roots]
    out: list[int] = []
    if within == "dfs":
        stack = roots_list[::-1]
        # Components are pushed in reverse so they pop in order; group order
        # holds because component roots were sorted by group first.
        while stack:
            k = stack.pop()
            out.append(k)
            c = counts[k]
            if c:
                s = starts[k]
                stack.extend(srt_list[s + c - 1 : s - 1 if s else None : -1])
        return np.asarray(out, dtype=np.int64)
    # BFS, one group at a time: level order across that group's components.
    root_groups = groups[srt[:n_roots]].tolist()
    i = 0
    j = 0
    while j < len(roots_list):
        g = root_groups[j]
        while j < len(roots_list) and root_groups[j] == g:
            out.append(roots_list[j])
            j += 1
        while i < len(out):
            k = out[i]
            i += 1
            c = counts[k]
            if c:
                s = starts[k]
                out.extend(srt_list[s : s + c])
    return np.asarray(out, dtype=np.int64)
