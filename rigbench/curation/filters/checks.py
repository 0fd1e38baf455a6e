"""The curation checks, each a pure function over arrays returning ``Finding``s.

They take plain arrays (``joints (J, 3)``, ``parents (J,)`` with -1 for
roots in any order, ``vertices (V, 3)``, ``faces (F, 3)``, sparse skin
``(vertex, joint, weight)`` each ``(N,)``, ``names``) rather than records,
so that they can judge inputs a ``Skeleton`` would refuse to hold (cycles,
NaN, several roots). ``rigbench.curation.filters`` runs them on assets.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Finding",
    "check_finite",
    "check_hierarchy",
    "check_joint_count",
    "check_mesh",
    "check_names",
    "check_skin",
    "check_unused_joints",
]


@dataclass(frozen=True)
class Finding:
    """One verdict of one filter: machine-readable ``code``, human ``detail``.

    ``reject`` is True when the finding excludes the asset from the dataset;
    False findings are reported (manifest ``flags``) and the asset is kept.
    """

    code: str
    detail: str
    reject: bool


def _names(names: Sequence[str], idx: np.ndarray, limit: int = 5) -> str:
    shown = ", ".join(repr(names[k]) if k < len(names) else f"#{k}" for k in idx[:limit].tolist())
    return shown + (f" (+{len(idx) - limit} more)" if len(idx) > limit else "")


def check_finite(joints: np.ndarray, vertices: np.ndarray, skin_weight: np.ndarray | None = None) -> list[Finding]:
    """``non_finite`` when any joint, vertex or weight is NaN or infinite."""
    bad = []
    j = np.asarray(joints, np.float64).reshape(-1, 3)
    v = np.asarray(vertices, np.float64).reshape(-1, 3)
    # The whole-array test first: the per-row counts (an axis reduction, ~5x slower) only when it fails.
    nj = 0 if np.isfinite(j).all() else int((~np.isfinite(j).all(axis=1)).sum())
    nv = 0 if np.isfinite(v).all() else int((~np.isfinite(v).all(axis=1)).sum())
    nw = 0 if skin_weight is None else int((~np.isfinite(np.asarray(skin_weight, np.float64))).sum())
    for count, what in ((nj, "joints"), (nv, "vertices"), (nw, "skin weights")):
        if count:
            bad.append(f"{count} {what}")
    if not bad:
        return []
    return [Finding("non_finite", "non-finite values in " + ", ".join(bad), True)]


def check_hierarchy(parents: np.ndarray, n_trees: int = 1, names: Sequence[str] = ()) -> list[Finding]:
    """Single connected tree: ``cyclic_hierarchy``, ``multiple_roots``, ``invalid_skeleton``.

    parents: (J,) ints, -1 for roots, any order. A joint not reachable from
    a root is on (or hangs below) a cycle. ``n_trees`` > 1 is the loaders'
    record of bone trees they joined under one extra root: such a skeleton
    has one root in its array but is several skeletons in the file.
    """
    p = np.asarray(parents, np.int64).reshape(-1)
    n = len(p)
    out: list[Finding] = []
    bad = np.flatnonzero((p < -1) | (p >= n))
    if len(bad):
        return [Finding("invalid_skeleton", f"{len(bad)} parent indices out of range [0, {n}): joints "
                        + _names(names, bad), True)]
    self_loop = np.flatnonzero(p == np.arange(n))
    # Reachability from the roots by repeated parent lookups: depth-first
    # labels in O(J log J) with pointer jumping, no Python recursion.
    up = np.where(p < 0, np.arange(n), p)
    top = up.copy()
    for _ in range(max(1, int(np.ceil(np.log2(max(n, 2)))) + 1)):
        top = top[top]
    reached = p[top] < 0
    if (~reached).any() or len(self_loop):
        cyc = np.flatnonzero(~reached)
        out.append(Finding("cyclic_hierarchy", f"{len(cyc)} joints on or below a parent cycle: "
                           + _names(names, cyc), True))
    roots = np.flatnonzero(p < 0)
    if len(roots) > 1:
        out.append(Finding("multiple_roots", f"{len(roots)} root joints: " + _names(names, roots), True))
    elif n_trees > 1:
        out.append(Finding("multiple_roots", f"{n_trees} disconnected bone trees that skin the mesh "
                           "(joined under one root by the loader)", True))
    return out


def check_joint_count(n_joints: int, min_joints: int) -> list[Finding]:
    """``too_few_joints`` below ``min_joints``."""
    if n_joints < min_joints:
        return [Finding("too_few_joints", f"{n_joints} joints, fewer than the minimum {min_joints}", True)]
    return []


def check_names(names: Sequence[str]) -> list[Finding]:
    """``duplicate_joint_names`` when two joints share a name (exact string match)."""
    dup = sorted(name for name, count in Counter(names).items() if count > 1)
    if not dup:
        return []
    shown = ", ".join(repr(d) for d in dup[:5]) + (f" (+{len(dup) - 5} more)" if len(dup) > 5 else "")
    return [Finding("duplicate_joint_names", f"{len(dup)} names used by several joints: {shown}", True)]


def check_mesh(vertices: np.ndarray, faces: np.ndarray) -> list[Finding]:
    """``no_mesh`` when there is no triangle with area (nothing to sample or contain joints)."""
    v = np.asarray(vertices, np.float64).reshape(-1, 3)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    if len(f) == 0:
        return [Finding("no_mesh", f"no triangles ({len(v)} vertices)", True)]
    if not np.isfinite(v).all():
        return []  # check_finite reports it; areas would be NaN

    def has_area(g: np.ndarray) -> bool:
        a, b, c = v[g[:, 0]], v[g[:, 1]], v[g[:, 2]]
        return bool((np.abs(np.cross(b - a, c - a)) > 0).any())

    # The first faces almost always settle it; the whole mesh only when they are all flat.
    if not has_area(f[:256]) and not has_area(f):
        return [Finding("no_mesh", f"all {len(f)} triangles have zero area", True)]
    return []


def check_skin(
    n_vertices: int, skin_vertex: np.ndarray | None, skin_weight: np.ndarray | None, *,
    tol: float, min_sum: float, max_bad_fraction: float, renormalize: bool,
) -> list[Finding]:
    """Skin weights: ``no_skin``, ``bad_skin_weights`` (rejects), ``unnormalized_skin_weights`` (report).

    A vertex is *unusable* when its weights sum to less than ``min_sum``
    (including no weight at all: it would not follow the skeleton). More
    than ``max_bad_fraction`` unusable vertices rejects. Sums off 1 by more
    than ``tol`` on usable vertices are reported and renormalised when
    ``renormalize`` (weights are relative at deform time in FBX and glTF);
    with ``renormalize=False`` (Articulation-XL's strict rule) they count
    as unusable too.
    """
    if n_vertices == 0:
        return []  # check_mesh reports the missing mesh
    if skin_vertex is None or len(skin_vertex) == 0:
        return [Finding("no_skin", f"the mesh has no skin weights ({n_vertices} vertices)", True)]
    sums = np.bincount(np.asarray(skin_vertex, np.int64), weights=np.asarray(skin_weight, np.float64),
                       minlength=n_vertices)
    off = np.abs(sums - 1.0) > tol
    unusable = sums < min_sum
    if not renormalize:
        unusable |= off
    frac = float(unusable.mean())
    lo, hi = float(sums.min()), float(sums.max())
    if frac > max_bad_fraction:
        return [Finding("bad_skin_weights", f"{int(unusable.sum())} of {n_vertices} vertices ({frac:.1%}) have "
                        f"weight sums outside the usable range (sums {lo:.3g}..{hi:.3g}; unweighted "
                        f"{int((sums == 0).sum())}); limit {max_bad_fraction:.0%}", True)]
    out = []
    if off.any():
        action = "renormalised" if renormalize else "kept"
        out.append(Finding("unnormalized_skin_weights", f"{int(off.sum())} of {n_vertices} vertices have weight "
                           f"sums off 1 by more than {tol:g} (sums {lo:.3g}..{hi:.3g}); {action}", False))
    return out


def check_unused_joints(n_joints: int, skin_joint: np.ndarray | None, skin_weight: np.ndarray | None,
                        names: Sequence[str] = ()) -> list[Finding]:
    """``unused_joints`` (reported, never rejects): joints that influence no vertex.

    Bone-tail end joints and helper joints are normal in real rigs; the
    report lets a user decide (``FilterConfig.remove_unused_joints``).
    """
    if skin_joint is None or len(skin_joint) == 0:
        return []
    w = np.bincount(np.asarray(skin_joint, np.int64), weights=np.abs(np.asarray(skin_weight, np.float64)),
                    minlength=n_joints)
    unused = np.flatnonzero(w[:n_joints] <= 0)
    if len(unused) == 0:
        return []
    return [Finding("unused_joints", f"{len(unused)} of {n_joints} joints influence no vertex: "
                    + _names(names, unused), False)]
