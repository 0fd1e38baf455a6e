"""Procedural humanoids: main bones (with fingers) and auxiliary chains.

Y up, facing +Z, metres, left side at +X (the character's left). The main
skeleton follows the Mixamo/VRM layout; auxiliary families (hair strands,
skirt rings, wide sleeves, ribbons, cape, coat tails, backpack, accessories,
tail) are added in random order until the joint budget is spent. Hair,
each garment and each prop are separate mesh components.
"""

from __future__ import annotations

import numpy as np

from .rig import Part, RigBuilder, hanging_chain, unit

__all__ = ["build_humanoid"]

_FINGERS = ("HandThumb", "HandIndex", "HandMiddle", "HandRing", "HandPinky")
_FINGER_LABEL = {"HandThumb": "thumb", "HandIndex": "index", "HandMiddle": "middle",
                 "HandRing": "ring", "HandPinky": "pinky"}


def _main(b: RigBuilder, rng: np.random.Generator, h: float, budget: int) -> dict[str, int]:
    body = b.component("body")
    hip_y = h * rng.uniform(0.48, 0.56)
    hips = b.add(-1, [0, hip_y, 0], Part("Hips"), "pelvis", body, 0.11 * h)
    n_spine = int(rng.integers(2, 5)) if budget > 30 else 1
    chest_y = h * rng.uniform(0.72, 0.78)
    prev = hips
    for i, y in enumerate(np.linspace(hip_y, chest_y, n_spine + 1)[1:]):
        prev = b.add(prev, [0, y, -0.01 * h], Part("Spine", index=i or None), "spine", body, 0.1 * h)
    chest = prev
    neck = b.add(chest, [0, h * 0.85, 0], Part("Neck"), "neck", body, 0.04 * h)
    head = b.add(neck, [0, h * 0.89, 0.01 * h], Part("Head"), "head", body, 0.075 * h)
    b.add(head, [0, h * 0.985, 0.01 * h], Part("HeadTop_End"), "head", body, 0.06 * h)
    joints = {"hips": hips, "chest": chest, "head": head, "neck": neck}
    if budget >= 30:
        for side, sx in (("L", 1), ("R", -1)):
            b.add(head, [sx * 0.025 * h, h * 0.93, 0.045 * h], Part("Eye", side), "face", body, 0.012 * h)
    droop = np.deg2rad(rng.uniform(0, 45))  # T-pose .. A-pose
    arm_dir = np.array([np.cos(droop), -np.sin(droop), 0.0])
    fingers = "none"
    if budget >= 62:
        fingers = "full"
    elif budget >= 52:
        fingers = "three"
    for side, sx in (("L", 1), ("R", -1)):
        d = arm_dir * [sx, 1, 1]
        sh = b.add(chest, [sx * 0.03 * h, h * 0.82, -0.01 * h], Part("Shoulder", side), "shoulder", body, 0.045 * h)
        up = b.add(sh, [sx * 0.11 * h, h * 0.815, -0.01 * h], Part("Arm", side), "upper_arm", body, 0.04 * h)
        lo = b.add(up, b.joints[up] + d * 0.17 * h, Part("ForeArm", side), "lower_arm", body, 0.032 * h)
        hand = b.add(lo, b.joints[lo] + d * 0.15 * h, Part("Hand", side), "hand", body, 0.028 * h)
        joints[f"forearm_{side}"] = lo
        if fingers == "none":
            b.add(hand, b.joints[hand] + d * 0.08 * h, Part("HandEnd", side), "hand", body, 0.022 * h)
        for f, name in enumerate(_FINGERS if fingers == "full" else _FINGERS[:3] if fingers == "three" else ()):
            spread = (f - 1.5) * 0.012 * h
            root = b.joints[hand] + d * 0.035 * h + np.array([0, 0, spread])
            fdir = unit(d + np.array([0, 0, 0.6 if f == 0 else 0.0]))
            n = 4 if fingers == "full" else 3
            seg = 0.022 * h * (0.8 if f in (0, 4) else 1.0)
            pts = root + np.outer(np.arange(n), fdir * seg)
            b.chain(hand, pts, name, _FINGER_LABEL[name], body, 0.009 * h, side=side)
    for side, sx in (("L", 1), ("R", -1)):
        ul = b.add(hips, [sx * 0.09 * h, hip_y - 0.03 * h, 0], Part("UpLeg", side), "upper_leg", body, 0.06 * h)
        lg = b.add(ul, [sx * 0.09 * h, h * 0.28, 0.01 * h], Part("Leg", side), "lower_leg", body, 0.045 * h)
        ft = b.add(lg, [sx * 0.09 * h, h * 0.045, -0.01 * h], Part("Foot", side), "foot", body, 0.035 * h)
        toe = b.add(ft, [sx * 0.09 * h, h * 0.012, 0.08 * h], Part("ToeBase", side), "toe", body, 0.025 * h)
        b.add(toe, [sx * 0.09 * h, h * 0.012, 0.13 * h], Part("Toe_End", side), "toe", body, 0.02 * h)
    return joints


def _hair(b, rng, h, j, room):
    comp = b.component("hair")
    strands = int(rng.integers(2, 41))
    length = int(rng.integers(3, 11))
    strands = max(1, min(strands, room // length))
    head = b.joints[j["head"]]
    for s in range(strands):
        theta = rng.uniform(0, 2 * np.pi)
        phi = rng.uniform(0.1, 1.2)
        out = np.array([np.sin(phi) * np.cos(theta), np.cos(phi), np.sin(phi) * np.sin(theta)])
        start = head + np.array([0, 0.05 * h, 0]) + out * 0.06 * h
        n = max(1, min(length + int(rng.integers(-1, 2)), room - (strands - s - 1)))
        pts = hanging_chain(rng, start, out, n, rng.uniform(0.1, 0.45) * h, gravity=0.8)
        label = "braid" if n >= 8 and rng.random() < 0.3 else "hair"
        b.chain(j["head"], np.vstack([start, pts[:-1]]) if n > 1 else start[None], "Hair", label, comp,
                0.012 * h, chain=s + 1, aux=True)
        room -= n


def _skirt(b, rng, h, j, room):
    comp = b.component("cloth")
    strands = int(rng.integers(6, 17))
    length = int(rng.integers(2, 7))
    strands = max(1, min(strands, room // length))
    hips = b.joints[j["hips"]]
    for s in range(strands):
        a = 2 * np.pi * s / strands
        out = np.array([np.sin(a), 0, np.cos(a)])
        start = hips + out * 0.12 * h - np.array([0, 0.02 * h, 0])
        pts = start + np.outer(np.arange(length), (out * 0.25 + np.array([0, -1, 0])) * 0.3 * h / length)
        b.chain(j["hips"], pts, "Skirt", "skirt", comp, 0.015 * h, chain=s + 1, aux=True)


def _sleeves(b, rng, h, j, room):
    per = int(rng.integers(1, 4))
    length = max(1, min(int(rng.integers(2, 6)), room // 2))
    per = max(1, min(per, room // (2 * length)))
    for side in ("L", "R"):
        comp = b.component("cloth")
        arm = b.joints[j[f"forearm_{side}"]]
        for s in range(per):
            start = arm + np.array([0, -0.02 * h, (s - per / 2) * 0.02 * h])
            pts = hanging_chain(rng, start, [0, -1, 0], length, 0.15 * h, jitter=0.05)
            b.chain(j[f"forearm_{side}"], np.vstack([start, pts[:-1]]), "Sleeve", "sleeve", comp, 0.012 * h,
                    side=side, chain=s + 1, aux=True)


def _cape(b, rng, h, j, room):
    comp = b.component("cloth")
    strands = int(rng.integers(3, 8))
    length = min(int(rng.integers(3, 9)), room)
    strands = max(1, min(strands, room // length))
    chest = b.joints[j["chest"]]
    for s in range(strands):
        x = (s - (strands - 1) / 2) * 0.06 * h
        start = chest + np.array([x, 0.02 * h, -0.1 * h])
        pts = start + np.outer(np.arange(length), np.array([x * 0.3, -0.6 * h, -0.08 * h]) / length)
        b.chain(j["chest"], pts, "Cape", "cape", comp, 0.015 * h, chain=s + 1, aux=True)


def _ribbon(b, rng, h, j, room):
    comp = b.component("cloth")
    anchor = j["head"] if rng.random() < 0.5 else j["hips"]
    length = min(int(rng.integers(3, 9)), room)
    start = b.joints[anchor] + rng.normal(0, 0.03 * h, 3) - np.array([0, 0, 0.08 * h])
    pts = hanging_chain(rng, start, [0, -0.5, -1], length, 0.3 * h)
    b.chain(anchor, np.vstack([start, pts[:-1]]), "Ribbon", "ribbon", comp, 0.01 * h,
            chain=int(rng.integers(1, 99)), aux=True)


def _coat_tails(b, rng, h, j, room):
    comp = b.component("cloth")
    length = max(1, min(int(rng.integers(2, 6)), room // 2))
    for side, sx in (("L", 1), ("R", -1)):
        start = b.joints[j["hips"]] + np.array([sx * 0.06 * h, 0, -0.11 * h])
        pts = start + np.outer(np.arange(length), [0, -0.08 * h, -0.01 * h])
        b.chain(j["hips"], pts, "CoatTail", "coat_tail", comp, 0.015 * h, side=side, aux=True)


def _backpack(b, rng, h, j, room):
    comp = b.component("prop")
    pack = b.add(j["chest"], b.joints[j["chest"]] + [0, 0, -0.16 * h], Part("Backpack", aux=True),
                 "backpack", comp, 0.07 * h)
    for k in range(min(int(rng.integers(1, 4)), room - 1)):
        b.add(pack, b.joints[pack] + [(k - 1) * 0.04 * h, 0.05 * h, -0.02 * h],
              Part("BackpackFlap", chain=k + 1, aux=True), "backpack", comp, 0.03 * h)


def _accessory(b, rng, h, j, room):
    comp = b.component("prop")
    anchor = j[str(rng.choice(["head", "chest", "hips", "neck"]))]
    length = min(int(rng.integers(1, 4)), room)
    start = b.joints[anchor] + rng.normal(0, 0.02 * h, 3)
    pts = start + np.outer(np.arange(length), [0, -0.03 * h, 0.01 * h])
    b.chain(anchor, pts, "Accessory", "accessory", comp, 0.012 * h, chain=int(rng.integers(1, 99)), aux=True)


def _tail(b, rng, h, j, room):
    comp = b.component("body_tail")
    length = min(int(rng.integers(4, 13)), room)
    start = b.joints[j["hips"]] + [0, -0.02 * h, -0.1 * h]
    pts = hanging_chain(rng, start, [0, 0, -1], length, 0.6 * h, gravity=0.3)
    b.chain(j["hips"], np.vstack([start, pts[:-1]]), "Tail", "tail", comp, 0.03 * h, aux=True)


_FAMILIES = (_hair, _skirt, _sleeves, _cape, _ribbon, _coat_tails, _backpack, _accessory, _tail)
_MIN_ROOM = {_hair: 3, _skirt: 6, _sleeves: 4, _cape: 3, _ribbon: 3, _coat_tails: 2, _backpack: 2,
             _accessory: 1, _tail: 4}


def build_humanoid(rng: np.random.Generator, budget: int) -> RigBuilder:
    """A humanoid of about ``budget`` joints (at least its ~20 main bones)."""
    b = RigBuilder()
    h = rng.uniform(1.2, 2.0)
    j = _main(b, rng, h, budget)
    once = {_skirt, _sleeves, _cape, _coat_tails, _backpack, _tail}
    used: set = set()
    for _ in range(40):
        room = b.room(budget)
        fams = [f for f in _FAMILIES if _MIN_ROOM[f] <= room and not (f in once and f in used)]
        if not fams or (room < 8 and rng.random() < 0.5):
            break
        fam = fams[int(rng.integers(len(fams)))]
        fam(b, rng, h, j, room)
        used.add(fam)
    return b
