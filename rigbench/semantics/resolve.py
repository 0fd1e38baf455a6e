"""Structure over names for humanoids: one pelvis, two arms, limbs that hang off the body.

``labels.RuleLabeler`` labels each joint from its name where the name says
something; a name alone cannot see the body plan, so these rules run on the
joined result and overrule names that contradict it:

- a limb-named joint hanging off an auxiliary part (a backpack, a weapon, a
  cape) is part of it: a robot arm on a backpack is the backpack's, not an arm;
- a humanoid has two arms: where more than two arm chains leave the body, the
  one per side that the shape finds as the arm (else the one on the spine,
  else the shallowest) stays and the others (an arm on the head, a second
  arm on one side) become accessories;
- a humanoid has one pelvis, where the legs attach (unless that joint is a
  root at the ground): other pelvis-named joints above it are root, below it
  spine.

Joints the file's own map labelled (signal "file map") are never changed.
Pure numpy; the lists are edited in place.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from ..resources import taxonomy
from ..skeleton import Skeleton
from .names import normalize_name
from .tree import Tree, lateral_axes

__all__ = ["resolve_humanoid"]

ARM = frozenset({"shoulder", "upper_arm", "lower_arm", "hand"})
FINGERS = frozenset({"thumb", "index", "middle", "ring", "pinky"})
LEG = frozenset({"upper_leg", "lower_leg", "foot", "toe"})
_BODY = frozenset({"pelvis", "spine", "neck"})


def _set(out: list[str], signal: list[str], detail: list[str], k: int, cls: str, why: str) -> None:
    if signal[k] == "file map" or out[k] == cls:
        return
    out[k], signal[k], detail[k] = cls, "structure", why


def resolve_humanoid(skeleton: Skeleton, out: list[str], signal: list[str], detail: list[str],
                     structural: list[str]) -> None:
    """Apply the module's rules to per-joint ``out`` classes (humanoid taxonomy), in place."""
    classes = taxonomy()["humanoid"]["classes"]
    par = skeleton.parents.tolist()
    n = len(out)
    tree = Tree(np.asarray(skeleton.joints, np.float64), skeleton.parents)
    # Limbs hanging off auxiliary parts belong to them.
    for k in range(1, n):
        a = out[par[k]]
        if out[k] in ARM | FINGERS | LEG and classes[a] != "main":
            _set(out, signal, detail, k, a, f"limb-shaped part hanging off a {a}")
    _two_arms(skeleton, tree, out, signal, detail, structural)
    _one_pelvis(tree, out, signal, detail, structural)
    if "head" not in out:  # a humanoid has a head: the top of a neck chain that names none
        tops = [k for k in range(n) if out[k] == "neck" and not any(out[c] == "neck" for c in tree.children[k])]
        if tops:
            k = max(tops, key=lambda j: (tree.p[j, 1], -j))
            _set(out, signal, detail, k, "head", "the top of the neck: a humanoid has a head")


def _two_arms(skeleton: Skeleton, tree: Tree, out: list[str], signal: list[str], detail: list[str],
              structural: list[str]) -> None:
    par = tree.par
    limb = ARM | FINGERS
    tops = [k for k in range(1, len(out)) if out[k] in ARM and out[par[k]] not in limb]
    if len(tops) <= 2:
        return
    joints = tree.p
    lat_axis, _, sign = lateral_axes(joints, True)
    centre = float(np.median(joints[:, lat_axis]))

    def side(k: int) -> str:
        named = normalize_name(skeleton.names[k]).side
        if named:
            return named
        far = max(tree.subtree(k), key=lambda j: abs(joints[j, lat_axis] - centre))
        return "left" if sign * (joints[far, lat_axis] - centre) > 0 else "right"

    def depth(k: int) -> int:
        d = 0
        while par[k] >= 0:
            k, d = par[k], d + 1
        return d

    best: dict[str, int] = {}
    for k in sorted(tops, key=lambda k: (structural[k] not in ARM, out[par[k]] not in _BODY, depth(k), k)):
        best.setdefault(side(k), k)
    keep = set(best.values())
    for k in tops:
        if k in keep:
            continue
        base = out[par[k]]
        cls = base if taxonomy()["humanoid"]["classes"][base] != "main" else "accessory"
        for j in tree.subtree(k):
            if out[j] in limb:
                _set(out, signal, detail, j, cls, f"a third arm ({skeleton.names[k]}): two arms are kept")


def _one_pelvis(tree: Tree, out: list[str], signal: list[str], detail: list[str], structural: list[str]) -> None:
    par = tree.par
    y = tree.p[:, 1].tolist()
    y0 = min(y)
    thighs = [k for k in range(1, len(out)) if out[k] == "upper_leg" and out[par[k]] not in LEG]
    legs_at = next((q for q, c in Counter(par[k] for k in thighs).most_common(1) if c >= 2), None)
    # A joint below half the thighs' height is a root at the ground, never the pelvis.
    raised = legs_at is not None and y[legs_at] > y0 + 0.5 * (min(y[k] for k in thighs) - y0)
    if legs_at is not None and raised and out[legs_at] in ("spine", "root", "pelvis"):
        _set(out, signal, detail, legs_at, "pelvis", "one pelvis, where the legs attach")
    pelvises = [k for k in range(len(out)) if out[k] == "pelvis"]
    if len(pelvises) <= 1:
        return
    if legs_at is not None and out[legs_at] == "pelvis":
        keeper = legs_at
    else:
        keeper = next((k for k in pelvises if structural[k] == "pelvis"), pelvises[0])
    above = set(tree.chain_to(0, keeper))
    for k in pelvises:
        if k != keeper:
            _set(out, signal, detail, k, "root" if k in above else "spine", "one pelvis, where the legs attach")
