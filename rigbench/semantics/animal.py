"""Shape-only classes for tetrapods, birds, aquatic creatures and rigid props (tetrapod taxonomy).

Creatures: legs are chains that drop to the ground; the spine is the
longest path through the rest, head end first (the higher end for walkers
and birds, the +Z end for swimmers); girdles are where legs attach, the
hind girdle is the pelvis, the region ahead of the front girdle (or of the
wings or pectoral fins) is neck and head, and what lies behind the pelvis is
tail (tail feathers for birds). Chains left over are named by where they
hang: jaw, ears, horns, antlers and whiskers off the head, mane and spikes
off the neck, wings (fins) reaching far sideways, feathers off wings.

Props (weapon, vehicle, other): the root, the straight, evenly spaced
chains that leave it (spine: a blade, a rope, a chassis) and every part
hanging off them (accessory: guards, wheels, chain links, cables).
"""

from __future__ import annotations

import numpy as np

from .tree import Tree, ground_legs, longest_path, segment

__all__ = ["animal_classes", "prop_classes"]

_FRONT = ("front_shoulder", "front_upper_leg", "front_lower_leg", "front_foot", "front_toe")
_HIND = ("", "hind_upper_leg", "hind_lower_leg", "hind_foot", "hind_toe")


def _direction(tree: Tree, top: int) -> np.ndarray:
    """Unit direction of the chain that starts at ``top`` (from its parent to its farthest joint)."""
    sub = tree.subtree(top)
    start = tree.p[tree.parents[top]]
    far = tree.farthest(sub, start)
    d = tree.p[far] - start
    n = float(np.linalg.norm(d))
    return d / n if n > 0 else np.array([0.0, 1.0, 0.0])


def _own_direction(tree: Tree, top: int) -> np.ndarray | None:
    """Unit direction from ``top`` to the farthest joint of its subtree (None for a lone joint)."""
    sub = tree.subtree(top)
    if len(sub) < 2:
        return None
    far = tree.farthest(sub, tree.p[top])
    d = tree.p[far] - tree.p[top]
    return d / max(float(np.linalg.norm(d)), 1e-12)


def _head_off(tree: Tree, k: int, lat_axis: int) -> str:
    """Class of a chain leaving the head, from where it starts and which way it runs."""
    sub = tree.subtree(k)
    start = _direction(tree, k) if len(sub) > 1 else tree.p[k] - tree.p[tree.parents[k]]
    start = start / max(float(np.linalg.norm(start)), 1e-12)
    own = _own_direction(tree, k)
    s_side, s_up, s_ahead = abs(start[lat_axis]), start[1], abs(start[2 - lat_axis])
    if own is None:
        if s_ahead > 0.8 and s_side < 0.1:
            return "head"  # the head's end joint, straight ahead
        if s_ahead > 0.6 and s_side > 0.2:
            return "whisker"
        return "jaw" if s_up < -0.2 and s_side < 0.3 else "ear"
    if any(len(tree.children[j]) >= 2 for j in sub):
        return "antler"
    side, up = abs(own[lat_axis]), own[1]
    if side > 0.7 and abs(up) < 0.4:
        return "whisker"
    if s_up < -0.2 and s_side < 0.3:
        return "jaw"
    # Horns curve outwards from their base; ears stand up from a base set out to the side.
    return "horn" if side > abs(tree.p[k] - tree.p[tree.parents[k]])[lat_axis] / max(
        float(np.linalg.norm(tree.p[k] - tree.p[tree.parents[k]])), 1e-12) else "ear"


def animal_classes(tree: Tree, lat: np.ndarray, fwd: np.ndarray, lat_axis: int, category: str) -> list[str | None]:
    """Per-joint classes of a tetrapod, bird or aquatic skeleton (module doc)."""
    n = len(tree.parents)
    y = tree.p[:, 1]
    height = max(float(np.ptp(y)), 1e-9)
    extent = max(float(np.ptp(tree.p, axis=0).max()), 1e-9)
    labels: list[str | None] = [None] * n
    aquatic, bird = category == "aquatic", category == "bird"
    allowed = np.ones(n, bool)
    if aquatic:  # a cephalopod: many long arms leaving one joint
        for k in range(n):
            arms = [c for c in tree.children[k] if tree.size[c] >= 3]
            if len(arms) >= 6:
                for c in arms:
                    for j in tree.subtree(c):
                        labels[j] = "tentacle"
                        allowed[j] = False
    legs = [] if aquatic else ground_legs(tree)
    if len(legs) >= 3:
        # Legs come in side pairs; a centred chain that droops to the ground is a tail.
        legs = [(t, g) for t, g in legs if max(abs(lat[t]), abs(lat[g])) > 0.02 * extent] or legs
    for top, _ in legs:
        allowed[tree.subtree(top)] = False
    # A root at the ground (the armature's origin) is no part of the body: the spine path
    # must not run down to it and out along IK targets lying on the floor.
    if n > 2 and y[0] < y.min() + 0.15 * height and allowed[1:].any():
        allowed[0] = False
    # Wings (with their feathers) leave a centred joint and reach far sideways: never the body.
    for k in range(1, n):
        a = int(tree.parents[k])
        if allowed[k] and abs(lat[a]) < 0.05 * extent and abs(lat[k] - lat[a]) > 0.02 * extent \
                and max(abs(lat[j] - lat[a]) for j in tree.subtree(k)) > 0.3 * extent:
            allowed[tree.subtree(k)] = False
    # Length along the body, half along the height, none sideways: the head end (snout,
    # jaw) rather than an ear, horn or wing tip ends the path.
    if not allowed.any():
        allowed[0] = True
    path = longest_path(tree, allowed, np.eye(3)[2 - lat_axis] + [0, 0.5, 0])
    ends = path[0], path[-1]
    if not aquatic and abs(y[ends[0]] - y[ends[1]]) > 0.05 * height:
        head_first = y[ends[0]] > y[ends[1]]
    else:
        head_first = fwd[ends[0]] >= fwd[ends[1]]
    if not head_first:
        path = path[::-1]
    pos = {k: i for i, k in enumerate(path)}

    def attach(k: int) -> int:
        while k not in pos and k > 0:
            k = int(tree.parents[k])
        return pos.get(k, len(path) - 1)

    ahead = 1.0 if fwd[path[0]] >= fwd[path[-1]] else -1.0  # the head end's way along the forward axis
    legs.sort(key=lambda kg: (attach(kg[0]), -ahead * fwd[kg[0]], kg))
    n_front = len(legs) // 2 if len(legs) >= 4 else 0
    fronts, hinds = [], []
    for i, (top, leaf) in enumerate(legs):
        names = _FRONT if i < n_front else _HIND
        for k, cls in segment(tree.chain_to(top, leaf), y, names).items():
            labels[k] = cls
        for k in tree.subtree(top):
            if labels[k] is None:
                labels[k] = names[4] if y[k] < y[leaf] + 0.1 * height else names[2]
        (fronts if i < n_front else hinds).append(attach(top))
    # Paired wide side chains (wings, pectoral fins) mark the front girdle of legless bodies.
    wide = [k for k in range(1, n) if labels[k] is None and k not in pos
            and tree.parents[k] in pos and max(abs(lat[j] - lat[tree.parents[k]]) for j in tree.subtree(k))
            > 0.2 * extent]
    last = len(path) - 1
    hind_i = max(hinds) if hinds else (last if aquatic else None)
    if fronts:
        front_i = min(fronts)
    elif wide:
        front_i = min(pos[int(tree.parents[k])] for k in wide)
    else:
        front_i = min(round(0.3 * last), hind_i if hind_i is not None else last)
    if hind_i is None:
        hind_i = max(front_i + 1, round(0.7 * last)) if not bird else last
    hind_i = max(hind_i, front_i)
    # Head: the branching hub ahead of the girdle (jaw, ears, horns, head end leave it);
    # what lies beyond it on the path is one of those chains, labelled with them below.
    head_i = next((i for i in range(front_i) if len(tree.children[path[i]]) >= 2), 0)
    for i, k in enumerate(path):
        if i < head_i:
            continue
        if i < front_i:
            labels[k] = "head" if i == head_i else "neck"
        elif i < hind_i or (i == hind_i and aquatic):
            labels[k] = "spine"
        elif i == hind_i:
            labels[k] = "pelvis"
        else:
            labels[k] = "feather" if bird else "spine" if aquatic else "tail"
    if front_i == 0:
        labels[path[0]] = "head"
    if labels[0] in ("spine", None) and 0 not in [t for t, _ in legs]:
        labels[0] = "pelvis" if any(tree.parents[t] == 0 for t, _ in legs) else "root"
    for k in tree.chain_to(0, path[attach(0)] if 0 not in pos else 0):
        if labels[k] is None:
            labels[k] = "root"
    for k in range(1, n):
        if labels[k] is not None:
            continue
        a = int(tree.parents[k])
        base = labels[a] or "spine"
        reach = max(abs(lat[j] - lat[a]) for j in tree.subtree(k))
        if aquatic:
            cls = "fin"
        elif base == "head":
            cls = _head_off(tree, k, lat_axis)
        elif base in ("wing", "feather"):
            cls = "feather"
        elif reach > 0.2 * extent:
            # The wing is the line out to its farthest joint; what hangs off it is feathers.
            tip = max(tree.subtree(k), key=lambda j: (abs(lat[j] - lat[a]), -j))
            for j in tree.chain_to(k, tip):
                labels[j] = "wing"
            cls = "feather"
        elif base == "neck":
            own = _own_direction(tree, k)
            straight_up = tree.size[k] == 2 and own is not None and own[1] > 0.96
            cls = "spike" if straight_up else "mane"
        elif bird and base in ("pelvis", "tail", "spine"):
            cls = "feather"
        elif base == "root":
            cls = "accessory"
        else:
            cls = base if base in ("ear", "horn", "antler", "jaw", "mane", "whisker", "tail") else "spike"
        for j in tree.subtree(k):
            if labels[j] is None:
                labels[j] = cls
    return labels


def prop_classes(tree: Tree) -> list[str]:
    """Root, the straight chains leaving it (spine), everything else (accessory)."""
    n = len(tree.parents)
    labels = ["accessory"] * n
    labels[0] = "root"
    for c in tree.children[0]:
        # A chain, or the part that holds most of the rig (a chassis); not a stub like a cross-guard.
        stub = len(tree.children[c]) > 1 and tree.size[c] < 0.5 * n
        if stub or (not tree.children[c] and len(tree.children[0]) > 1):
            continue
        k = c
        labels[k] = "spine"
        if tree.children[k]:
            k = max(tree.children[k], key=lambda j: (tree.size[j], -j))
            labels[k] = "spine"
        while tree.children[k]:
            best = max(tree.children[k], key=lambda j, k=k: (_along(tree, k, j), -j))
            prev = max(float(np.linalg.norm(tree.p[k] - tree.p[tree.parents[k]])), 1e-12)
            step = float(np.linalg.norm(tree.p[best] - tree.p[k])) / prev
            if _along(tree, k, best) < 0.6 or not 0.5 < step < 2.0:  # the chain turns or changes pace: a part
                break
            k = best
            labels[k] = "spine"
    return labels


def _along(tree: Tree, k: int, j: int) -> float:
    """Cosine between bone (parent(k) -> k) and bone (k -> j)."""
    d = tree.p[k] - tree.p[tree.parents[k]]
    e = tree.p[j] - tree.p[k]
    return float(d @ e) / max(float(np.linalg.norm(d) * np.linalg.norm(e)), 1e-12)
