"""Shape-only classes for humanoids (humanoid taxonomy).

The legs are the two opposite-side subtrees that reach the ground from the
shallowest branching joint (the pelvis); the spine climbs from there through
the highest-reaching child (a head-top end joint straight above wins over
hair strands); the arms are the two opposite-side branches of the spine that
reach farthest sideways, split into shoulder, upper and lower arm by length,
and end at the hand, the first joint whose children reach outwards; the
thumb is the finger pointing away from the forearm's line, then index,
middle, ring, pinky by distance from it. What lies above the arms is neck
and head. Chains left over are named by where they hang and which way: hair
(starting above the head joint), face (single joints at the head), ribbon
or accessory (other head chains), tail, ribbon, coat tails, skirt or
accessory off the hips, cape, ribbon or backpack off the chest, sleeves off
the arms.
"""

from __future__ import annotations

import numpy as np

from .tree import Tree, segment

__all__ = ["humanoid_classes"]

_GROUND = 0.22  # a humanoid's foot ends this close to the lowest joint (fraction of height)
_ARM_REACH = 0.18  # an arm reaches this far sideways (fraction of height) from the spine


def _arm(tree: Tree, top: int, lat: np.ndarray, fwd: np.ndarray) -> dict[int, str]:
    """Shoulder/upper/lower arm, hand and fingers of the arm subtree at ``top``."""
    reach = {}
    side = np.abs(lat).tolist()  # Python floats: max() below keeps its NaN behaviour

    def out_reach(c: int) -> float:
        if c not in reach:
            reach[c] = max(side[j] for j in tree.subtree(c))
        return reach[c]

    margin = 0.02 * max(float(np.ptp(tree.p[:, 1])), 1e-9)  # fingers reach out this much beyond the hand
    chain = [top]
    while tree.children[chain[-1]]:
        j = chain[-1]
        # Fingers leave the hand outwards; sleeves and cloth hanging off the forearm do not.
        kids = [c for c in tree.children[j] if out_reach(c) > abs(lat[j]) + margin] or tree.children[j]
        if len(kids) >= 2 and sum(tree.size[c] >= 2 or len(kids) >= 3 for c in kids) >= 2:
            break
        chain.append(max(kids, key=lambda c: (out_reach(c), tree.size[c], -c)))
    hand = chain[-1] if len(chain) >= 2 else None
    if hand is not None and not tree.children[hand] and len(chain) >= 5:
        hand = chain[-2]  # no fingers: shoulder, upper arm, forearm, hand and the hand's end joint
        chain = chain[:-1]
    before = chain[:-1] if hand is not None else chain
    out: dict[int, str] = {}
    if len(before) >= 3:
        out[before[0]] = "shoulder"
        rest = before[1:]
    else:
        rest = before
    if rest:
        line = tree.p[rest + ([hand] if hand is not None else [])]
        d = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(line, axis=0), axis=1))))
        total = d[-1] if d[-1] > 0 else 1.0
        for i, k in enumerate(rest):
            out[k] = "upper_arm" if (i == 0 or d[i] < 0.45 * total) else "lower_arm"
    if hand is None:
        return out
    out[hand] = "hand"
    fingers = [c for c in tree.children[hand] if out_reach(c) > abs(lat[hand]) + margin] or tree.children[hand]
    if len(fingers) >= 2:
        dirs = {}
        for c in fingers:
            tip = tree.farthest(tree.subtree(c), tree.p[hand])
            d = tree.p[tip] - tree.p[c if tip != c else hand]  # the finger's own direction
            dirs[c] = d / max(float(np.linalg.norm(d)), 1e-12)
        axis = tree.p[hand] - tree.p[tree.parents[hand]]
        axis = axis / max(float(np.linalg.norm(axis)), 1e-12)
        # Fingers carry on the forearm's line, the thumb points away from it; the index sits
        # next to the thumb, the pinky farthest from it.
        thumb = min(fingers, key=lambda c: (float(dirs[c] @ axis), c))
        others = sorted((c for c in fingers if c != thumb),
                        key=lambda c: (float(np.linalg.norm(tree.p[c] - tree.p[thumb])), c))
        names = ["index", "middle", "ring", "pinky"][: max(2, min(4, len(others)))]
        for i, c in enumerate(others):
            for j in tree.subtree(c):
                out[j] = names[min(i, len(names) - 1)]
        for j in tree.subtree(thumb):
            out[j] = "thumb"
    else:
        for c in fingers:
            for j in tree.subtree(c):
                out[j] = "index" if tree.size[c] >= 2 else "hand"
    return out


def humanoid_classes(tree: Tree, lat: np.ndarray, fwd: np.ndarray) -> list[str | None]:
    """Per-joint humanoid classes (module doc); lat: (J,) signed sideways coordinate (+ = left),
    fwd: (J,) forward coordinate. None where nothing applies."""
    n = len(tree.parents)
    y = tree.p[:, 1]
    y0, height = y.min(), max(y.max() - y.min(), 1e-9)
    labels: list[str | None] = [None] * n
    # Pelvis: the shallowest joint with two opposite-side children that reach the ground.
    pelvis, legs = 0, ()
    # Python floats and ints for the per-joint tests (same values, cheaper indexing).
    yl, min_y, size, latl = y.tolist(), tree.min_y.tolist(), tree.size.tolist(), lat.tolist()
    low, tall = y0 + _GROUND * height, 0.25 * height
    for k in range(n):
        kids = [c for c in tree.children[k] if min_y[c] < low and yl[c] - min_y[c] > tall and size[c] >= 2]
        if len(kids) < 2:
            continue  # no pair of opposite-side legs
        pairs = [(a, b) for a in kids for b in kids if latl[a] > 0 > latl[b]]
        if pairs:
            pelvis, legs = k, min(pairs, key=lambda ab: (tree.min_y[ab[0]] + tree.min_y[ab[1]], ab))
            break
    hub = pelvis
    if legs and yl[hub] < y0 + 0.5 * (min(yl[c] for c in legs) - y0):
        # The legs hang off a root at the ground (a root bone at the origin): that joint is the
        # root; the pelvis is the child that starts the body, at hip height.
        body = [c for c in tree.children[hub] if c not in legs and yl[c] >= low]
        if body:
            pelvis = max(body, key=lambda c: (tree.max_y[c], size[c], -c))
            labels[hub] = "root"
    for k in tree.chain_to(0, hub)[:-1]:
        labels[k] = "root"
    labels[pelvis] = "pelvis"
    for leg in legs:
        leaf = min(tree.subtree(leg), key=lambda j: (y[j], -fwd[j], j))
        chain = tree.chain_to(leg, leaf)
        for k, cls in segment(chain, y, ("", "upper_leg", "lower_leg", "foot", "toe")).items():
            labels[k] = cls
        for j in tree.subtree(chain[-1])[1:]:
            labels[j] = "toe"
    # Spine: climb through the highest-reaching non-leg child.
    path = [pelvis]
    while True:
        cur = path[-1]
        # Hanging chains (hair off the head, a cape off the chest) end the climb.
        kids = [c for c in tree.children[cur] if c not in legs and labels[c] is None
                and not (tree.min_y[c] < y[cur] - 0.02 * height and tree.max_y[c] < y[c] + 0.02 * height)]
        if not kids:
            break
        best = max(kids, key=lambda c: (tree.max_y[c] - 0.5 * abs(lat[c]), tree.size[c], -c))
        # A head-top end joint straight above beats hair strands that reach higher.
        tops = [c for c in kids if not tree.children[c] and len(kids) >= 2
                and y[c] - y[cur] > 0.8 * np.linalg.norm(tree.p[c] - tree.p[cur])]
        path.append(min(tops) if tops else best)
    on_path = set(path)
    side = np.abs(lat).tolist()
    par = tree.par
    reach = {k: max(side[j] for j in tree.subtree(k)) for k in range(n)
             if par[k] in on_path and k not in on_path and k not in legs and labels[k] is None}
    # Only branches that may reach far enough can pair up (a pair's reach is its
    # smaller one; ``not <=`` keeps NaN reaches, which min() may pass through).
    far_out = [k for k in reach if not reach[k] <= _ARM_REACH * height]
    arms = [(a, b) for a in far_out for b in far_out
            if latl[a] > 0 > latl[b] or (latl[a] >= 0 > latl[b] and par[a] != par[b])]
    arms = [ab for ab in arms if min(reach[ab[0]], reach[ab[1]]) > _ARM_REACH * height]
    chest_i = 0
    if arms:
        a, b = max(arms, key=lambda ab: (min(reach[ab[0]], reach[ab[1]]), ab))
        for top in (a, b):
            for k, cls in _arm(tree, top, lat, fwd).items():
                labels[k] = cls
        chest_i = max(path.index(int(tree.parents[a])), path.index(int(tree.parents[b])))
    else:
        chest_i = min(len(path) - 1, max(1, round(0.6 * (len(path) - 1))))
    ys = y[path[chest_i]]
    top = y[path[-1]]
    above = len(path) - 1 - chest_i
    for i, k in enumerate(path[1:], 1):
        if i <= chest_i:
            labels[k] = "spine"
        elif above <= 2:
            labels[k] = "head" if i == len(path) - 1 else "neck"
        else:
            first, last = i == chest_i + 1, i == len(path) - 1
            labels[k] = "neck" if first or (not last and y[k] < ys + 0.3 * (top - ys)) else "head"
    _auxiliary_humanoid(tree, labels, lat, fwd, height)
    return labels


def _chain_length(tree: Tree, top: int) -> float:
    """Bone length from ``top``'s parent along the chain to the farthest joint of its subtree."""
    start = tree.p[tree.parents[top]]
    far = tree.farthest(tree.subtree(top), start)
    line = tree.p[tree.chain_to(int(tree.parents[top]), far)]
    return float(np.linalg.norm(np.diff(line, axis=0), axis=1).sum())


def _auxiliary_humanoid(tree: Tree, labels: list[str | None], lat: np.ndarray, fwd: np.ndarray, height: float) -> None:
    """Label the chains left over once the main body is known, by where they hang and which way."""
    y = tree.p[:, 1]
    par = tree.par
    tops = [k for k in range(1, len(labels)) if labels[k] is None and labels[par[k]] is not None]
    for k in tops:
        a = par[k]
        base = labels[a]
        sub = tree.subtree(k)
        drop = y[a] - tree.min_y[k]
        side = abs(lat[k])

        # The chain's length and how far behind its joints sit: only the rules that read them pay for them.
        def behind(sub: list[int] = sub, a: int = a) -> float:
            return float(np.mean(fwd[sub]) - fwd[a])

        if base in ("head", "face"):
            rise = y[k] - y[a]
            if len(sub) == 1 and np.linalg.norm(tree.p[k] - tree.p[a]) < 0.08 * height:
                cls = "face"  # eyes, jaw: single joints close to the head
            elif rise > 0.04 * height:
                cls = "hair"  # strands start above the head joint, on the scalp
            else:
                cls = "accessory" if _chain_length(tree, k) < 0.12 * height else "ribbon"
        elif base == "neck":
            cls = "hair" if drop < 0.2 * height else ("cape" if behind() < 0 else "ribbon")
        elif base in ("pelvis", "root"):
            length, behind_ = _chain_length(tree, k), behind()
            far = tree.farthest(sub, tree.p[k])
            span = max(float(np.linalg.norm(tree.p[far] - tree.p[k])), 1e-12)
            own_up, own_fwd = (y[far] - y[k]) / span, (fwd[far] - fwd[k]) / span
            if far == k:
                own_up, own_fwd = -1.0, 0.0
            start_back = float(fwd[k] - fwd[a])
            if length > 0.4 * height and behind_ < -0.15 * height and side < 0.05 * height:
                cls = "tail"  # one long chain reaching far back
            elif side < 0.05 * height and start_back < -0.04 * height and own_fwd < -0.4 \
                    and length > 0.15 * height:
                cls = "ribbon"  # centred at the back, streaming backwards
            elif side > 0.03 * height and start_back < -0.07 * height and own_up < -0.9 \
                    and own_fwd > -0.18:
                cls = "coat_tail"  # flaps at the back, hanging straight down
            elif drop > 0.1 * height:
                cls = "skirt"
            else:
                cls = "accessory"
        elif base == "spine":
            if drop > 0.15 * height:
                cls = "cape" if behind() < 0 else "ribbon"
            else:
                cls = "backpack" if behind() < -0.05 * height else "accessory"
        elif base in ("shoulder", "upper_arm", "lower_arm"):
            cls = "sleeve"
        else:
            cls = "accessory"
        for j in sub:
            if labels[j] is None:
                labels[j] = cls
