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
- a humanoid has two legs: where more than two leg chains are named and
  fewer than two arms, a leg-named chain the shape finds as an arm is the
  arm (a duplicated leg reused as an arm, ``L.UpperLeg.001``);
- a humanoid has one pelvis, where the legs attach (unless that joint is a
  root at the ground): other pelvis-named joints above it are root, below it
  spine; nameless joints between the root and the pelvis are root, and
  nameless joints outside the body (off the root, beside the pelvis's chain)
  whose subtree holds no named body part are accessories (a prop's bone);
- a generic finger name (``Fingers``) takes the first finger (index, middle,
  ring, pinky) that no specifically named finger chain of the same arm has.

Joints the file's own map labelled (signal "file map") are never changed.
Pure numpy; the lists are edited in place.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from ..resources import taxonomy
from ..skeleton import Skeleton
from .names import normalize_name
from .tree import Tree, lateral_axes, median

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
    _two_legs(tree, out, signal, detail, structural)
    _two_arms(skeleton, tree, out, signal, detail, structural)
    _one_pelvis(tree, out, signal, detail, structural)
    _outside_body(tree, out, signal, detail)
    _generic_fingers(skeleton, tree, out, signal, detail)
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
    centre = float(median(joints[:, lat_axis]))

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


_LEG_TO_ARM = {"upper_leg": "upper_arm", "lower_leg": "lower_arm", "foot": "hand", "toe": "hand"}


def _two_legs(tree: Tree, out: list[str], signal: list[str], detail: list[str], structural: list[str]) -> None:
    par = tree.par
    # Thigh-topped chains only: a lone foot under the root is an IK foot, not a third leg.
    thighs = [k for k in range(1, len(out)) if out[k] == "upper_leg" and out[par[k]] not in LEG]
    arms = [k for k in range(1, len(out)) if out[k] in ARM and out[par[k]] not in ARM | FINGERS]
    if len(thighs) <= 2 or len(arms) >= 2:
        return
    for k in thighs:
        if structural[k] in ("shoulder", "upper_arm"):
            for j in tree.subtree(k):
                if out[j] in LEG:
                    _set(out, signal, detail, j, _LEG_TO_ARM[out[j]], "leg-named chain shaped as an arm: two legs")


def _outside_body(tree: Tree, out: list[str], signal: list[str], detail: list[str]) -> None:
    classes = taxonomy()["humanoid"]["classes"]
    pelvis = [k for k in range(len(out)) if out[k] == "pelvis"]
    if len(pelvis) != 1:
        return
    above = tree.chain_to(0, pelvis[0])[:-1]
    for k in above:  # the chain from the root down to the pelvis
        if signal[k] == "structure" and not detail[k] and classes[out[k]] != "main":
            _set(out, signal, detail, k, "root", "between the root and the pelvis")
    body = set(above) | set(tree.subtree(pelvis[0]))
    named = [signal[k] == "name" and classes[out[k]] == "main" and out[k] != "root" for k in range(len(out))]
    for k in range(1, len(out)):
        if k in body or k in above or out[k] == "root" or classes[out[k]] != "main":
            continue
        if signal[k] == "structure" and not detail[k] and tree.par[k] in body \
                and not any(named[j] for j in tree.subtree(k)):
            for j in tree.subtree(k):
                if signal[j] == "structure" and not detail[j]:
                    _set(out, signal, detail, j, "accessory", "a nameless part outside the body")


_FINGER_ORDER = ("index", "middle", "ring", "pinky")


def _generic_fingers(skeleton: Skeleton, tree: Tree, out: list[str], signal: list[str], detail: list[str]) -> None:
    par = tree.par
    tops = [k for k in range(1, len(out)) if out[k] in FINGERS and out[par[k]] not in FINGERS]
    if not tops:
        return

    def arm(k: int) -> int:  # the lower arm (else upper arm) the finger chain belongs to
        while k >= 0 and out[k] not in ("lower_arm", "upper_arm"):
            k = par[k]
        return k

    def generic(k: int) -> bool:
        w = set(normalize_name(skeleton.names[k]).words)
        return bool(w & {"finger", "fingers", "digit"}) and not w & {"thumb", "index", "middle", "ring", "pinky",
                                                                    "pointer", "pinkie", "little"}

    for k in tops:
        if not generic(k) or signal[k] == "file map":
            continue
        used = {out[j] for j in tops if j != k and arm(j) == arm(k) and not generic(j)}
        if out[k] not in used:
            continue
        free = next((c for c in _FINGER_ORDER if c not in used), None)
        if free is None:
            continue
        was = out[k]
        for j in tree.subtree(k):
            if out[j] == was:
                _set(out, signal, detail, j, free, "generic finger name: the first finger no sibling names")
