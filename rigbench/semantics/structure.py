"""Semantic classes from topology and geometry alone (no names): the entry point.

The main body is the chain structure from the root through the spine and
the limbs; auxiliary chains hang off it. Bodies are found by shape in the
canonical frame (Y up; characters face +Z, so +X is the character's left;
a skeleton mirror-symmetric across Z instead faces +X). The per-body rules
live in ``humanoid`` (humanoids) and ``animal`` (tetrapods, birds, aquatic
creatures, props), on the tree tools of ``tree``; this module holds
``body_plan`` (shape features for category inference), ``is_biped`` and
``structural_classes``, the entry point. Everything is a heuristic:
``labels.RuleLabeler`` lets bone names override it.
"""

from __future__ import annotations

import numpy as np

from .animal import animal_classes, prop_classes
from .humanoid import humanoid_classes
from .tree import Tree, ground_legs, lateral_axes, longest_path, median, symmetry_axis

__all__ = ["body_plan", "is_biped", "structural_classes"]


def is_biped(joints: np.ndarray, tree: Tree, lat_axis: int, fwd_axis: int, sign: float) -> bool:
    """Two legs and two arms found as for a humanoid, the legs close together under arms that
    sit well above them: not a quadruped's front and hind legs seen from the side.

    joints: (J, 3); the axes as ``lateral_axes(joints, True, symmetry_axis(joints))`` returns them.
    """
    parents = tree.parents
    lat = sign * (joints[:, lat_axis] - median(joints[:, lat_axis]))
    hum = humanoid_classes(tree, lat, joints[:, fwd_axis])
    y = joints[:, 1]
    height = max(float(np.ptp(y)), 1e-9)
    hips = [k for k in range(1, len(parents)) if hum[k] == "upper_leg" and hum[parents[k]] in ("pelvis", "root")]
    arms = [k for k in range(1, len(parents)) if hum[k] in ("shoulder", "upper_arm") and hum[parents[k]] == "spine"]
    return bool(len(hips) >= 2 and len(arms) >= 2 and float(np.ptp(lat[hips])) < 0.6 * height
                and min(y[arms]) > max(y[hips]) + 0.15 * height)


def body_plan(joints: np.ndarray, parents: np.ndarray) -> dict[str, int]:
    """Shape features for category inference: ``biped`` (1 when two legs and two arms
    are found as for a humanoid), ``legs`` (chains dropping to the ground), ``wide``
    (side chains reaching far sideways off the longest path), ``fan`` (+1: three or
    more legs, and nothing else of size, leave one joint and spread out, like
    tentacles; -1: they hang side by side, like ropes; 0 otherwise), ``branching``
    (joints with two or more children)."""
    joints = np.asarray(joints, dtype=np.float64)
    tree = Tree(joints, np.asarray(parents))
    sym = symmetry_axis(joints)
    lat_axis, fwd_axis, sign = lateral_axes(joints, True, sym)
    biped = is_biped(joints, tree, lat_axis, fwd_axis, sign)
    legs = ground_legs(tree)
    allowed = np.ones(len(parents), bool)
    for top, _ in legs:
        allowed[tree.subtree(top)] = False
    path = set(longest_path(tree, allowed, np.eye(3)[2 - lat_axis] + [0, 0.5, 0]))
    lat_axis, _, _ = lateral_axes(joints, False, sym)
    latq = joints[:, lat_axis] - median(joints[:, lat_axis])
    extent = max(float(np.ptp(joints, axis=0).max()), 1e-9)
    wide = sum(1 for k in range(1, len(parents)) if allowed[k] and k not in path and tree.parents[k] in path
               and max(abs(latq[j]) for j in tree.subtree(k)) > 0.25 * extent)
    hubs = {int(tree.parents[t]) for t, _ in legs}
    fan = 0
    hub = next(iter(hubs)) if len(hubs) == 1 else -1
    others = [c for c in tree.children[hub] if c not in {t for t, _ in legs} and tree.size[c] >= 3] if hub >= 0 else []
    if len(legs) >= 3 and hub >= 0 and not others:
        # Every "leg" leaves one joint: tentacles fan out from it, ropes hang side by side.
        tops = joints[[t for t, _ in legs]][:, [0, 2]]
        tips = joints[[g for _, g in legs]][:, [0, 2]]
        fan = 1 if np.ptp(tips, axis=0).max() > 2 * np.ptp(tops, axis=0).max() + 1e-9 else -1
    return {"biped": int(biped), "legs": len(legs), "wide": wide, "fan": fan,
            "branching": sum(len(c) >= 2 for c in tree.children)}


def structural_classes(joints: np.ndarray, parents: np.ndarray, category: str) -> list[str]:
    """Per-joint semantic class from shape alone.

    joints: (J, 3) float64 positions (any frame with Y up); parents: (J,) int32
    topologically ordered. category: one of the docs' categories; "humanoid"
    gives humanoid classes, anything else tetrapod classes. Returns J class names.
    """
    joints = np.asarray(joints, dtype=np.float64)
    parents = np.asarray(parents)
    tree = Tree(joints, parents)
    humanoid = category == "humanoid"
    lat_axis, fwd_axis, sign = lateral_axes(joints, humanoid)
    centre = median(joints[:, lat_axis])
    lat = sign * (joints[:, lat_axis] - centre)
    fwd = joints[:, fwd_axis]
    if humanoid:
        labels = humanoid_classes(tree, lat, fwd)
    elif category in ("tetrapod", "bird", "aquatic"):
        labels = animal_classes(tree, lat, fwd, lat_axis, category)
    else:
        labels = list(prop_classes(tree))
    return [cls or "spine" for cls in labels]
