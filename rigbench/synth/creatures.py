"""Procedural tetrapods, birds and aquatic creatures.

Y up, head towards +Z, metres. Labels come from the tetrapod taxonomy
(main body, legs, tail, head; auxiliary ears, horns, antlers, mane, wings,
feathers, fins, tentacles, whiskers, spikes). Horns, manes and antlers are
separate mesh components; legs, wings and fins grow out of the body.
"""

from __future__ import annotations

import numpy as np

from .rig import Part, RigBuilder, hanging_chain, unit

__all__ = ["build_aquatic", "build_bird", "build_tetrapod"]


def _leg(b, parent, top, foot, comp, r, front: bool, side: str, toes: int = 1):
    pre, base = ("front", "Front") if front else ("hind", "Hind")
    length = np.linalg.norm(foot - top)
    knee = top + (foot - top) * 0.5 + np.array([0, 0, -0.08 if front else 0.08]) * length
    ankle = top + (foot - top) * 0.9
    p = parent
    if front:
        p = b.add(p, top, Part(f"{base}Shoulder", side), "front_shoulder", comp, r)
    p = b.add(p, top - np.array([0, 0.05, 0]) * length, Part(f"{base}Thigh", side), f"{pre}_upper_leg", comp, r)
    p = b.add(p, knee, Part(f"{base}Shin", side), f"{pre}_lower_leg", comp, r * 0.8)
    p = b.add(p, ankle, Part(f"{base}Foot", side), f"{pre}_foot", comp, r * 0.6)
    for t in range(toes):
        off = np.array([(t - (toes - 1) / 2) * r * 0.8, -0.02 * length, r * 1.5])
        b.add(p, foot + off, Part(f"{base}Toe", side, chain=t + 1 if toes > 1 else None), f"{pre}_toe",
              comp, r * 0.4)
    return p


def _head(b, rng, neck_top, size, comp, forward):
    head = b.add(neck_top, b.joints[neck_top] + forward * size * 0.3, Part("Head"), "head", comp, size * 0.5)
    jaw = b.add(head, b.joints[head] + forward * size * 0.4 - [0, size * 0.2, 0], Part("Jaw"), "jaw", comp,
                size * 0.3)
    b.add(jaw, b.joints[jaw] + forward * size * 0.5, Part("JawEnd"), "jaw", comp, size * 0.2)
    b.add(head, b.joints[head] + forward * size * 0.9, Part("HeadEnd"), "head", comp, size * 0.3)
    return head


def _fill(b, rng, budget, families):
    for _ in range(30):
        room = b.room(budget)
        fams = [f for f, need in families if need <= room]
        if not fams:
            break
        fams[int(rng.integers(len(fams)))](room)


def build_tetrapod(rng: np.random.Generator, budget: int) -> RigBuilder:
    """A four-legged animal of about ``budget`` joints."""
    b = RigBuilder()
    body = b.component("body")
    size = rng.uniform(0.4, 3.0)  # body length, metres
    leg = size * rng.uniform(0.3, 0.7)
    r = size * 0.12
    pelvis = b.add(-1, [0, leg, -size / 2], Part("Pelvis"), "pelvis", body, r)
    n_sp = int(rng.integers(2, 6))
    sp = b.chain(pelvis, np.linspace([0, leg, -size / 2], [0, leg * 1.05, size / 2], n_sp + 1)[1:], "Spine",
                 "spine", body, r)
    chest = sp[-1]
    n_neck = int(rng.integers(1, 5))
    neck_len = size * rng.uniform(0.2, 0.6)
    fwd = unit(np.array([0, rng.uniform(0.3, 1.2), 1]))
    neck = b.chain(chest, b.joints[chest] + np.outer(np.arange(1, n_neck + 1) / n_neck, fwd * neck_len), "Neck",
                   "neck", body, r * 0.6)
    head = _head(b, rng, neck[-1], size * 0.3, body, np.array([0, 0, 1.0]))
    for side, sx in (("L", 1), ("R", -1)):
        _leg(b, chest, np.array([sx * r, leg, size / 2 * 0.9]), np.array([sx * r, 0.02 * size, size / 2]), body,
             r * 0.35, True, side)
        _leg(b, pelvis, np.array([sx * r, leg, -size / 2]), np.array([sx * r, 0.02 * size, -size / 2]), body,
             r * 0.4, False, side)
    n_tail = min(int(rng.integers(2, 16)), max(1, b.room(budget)))
    tail_pts = hanging_chain(rng, b.joints[pelvis], [0, 0.2, -1], n_tail, size * rng.uniform(0.3, 1.0), 0.2, 0.1)
    b.chain(pelvis, tail_pts, "Tail", "tail", body, r * 0.3)
    hp = b.joints[head]

    def ears(room):
        n = min(int(rng.integers(1, 4)), room // 2)
        for side, sx in (("L", 1), ("R", -1)):
            start = hp + np.array([sx * size * 0.06, size * 0.08, -size * 0.02])
            pts = start + np.outer(np.arange(n), [sx * 0.02 * size, 0.05 * size, -0.01 * size])
            b.chain(head, pts, "Ear", "ear", body, size * 0.02, side=side)

    def horns(room):
        comp = b.component("horn")
        n = min(int(rng.integers(2, 6)), room // 2)
        kind = "antler" if rng.random() < 0.4 else "horn"
        for side, sx in (("L", 1), ("R", -1)):
            start = hp + np.array([sx * size * 0.04, size * 0.1, 0])
            d = unit(np.array([sx * 0.6, 1, -0.3]))
            pts = start + np.outer(np.arange(n), d * size * 0.06)
            ids = b.chain(head, pts, kind.capitalize(), kind, comp, size * 0.015, side=side)
            if kind == "antler" and len(ids) > 2 and b.room(budget) >= 2:
                for t, k in enumerate(ids[1:-1]):
                    if b.room(budget) < 1:
                        break
                    b.add(k, b.joints[k] + [0, size * 0.04, size * 0.03], Part("AntlerTine", side, t + 1), kind,
                          comp, size * 0.01)

    def mane(room):
        comp = b.component("fur")
        strands = min(int(rng.integers(3, 12)), room // 2)
        n = max(1, min(int(rng.integers(2, 5)), room // max(strands, 1)))
        for s in range(strands):
            k = neck[s % len(neck)]
            start = b.joints[k] + [0, r * 0.5, 0] + rng.normal(0, r * 0.2, 3) * [1, 0, 1]
            pts = hanging_chain(rng, start, [0, 1, -0.3], n, size * 0.1, 0.5, 0.2)
            b.chain(k, np.vstack([start, pts[:-1]]), "Mane", "mane", comp, size * 0.01, chain=s + 1)

    def spikes(room):
        comp = b.component("spike")
        n = min(int(rng.integers(3, 20)), room // 2)
        for s in range(n):
            k = (sp + neck)[s % len(sp + neck)]
            start = b.joints[k] + [0, r * 0.6, 0] + rng.normal(0, r * 0.2, 3) * [1, 0, 1]
            b.chain(k, np.stack([start, start + np.array([0, size * 0.05, -size * 0.01])]), "Spike", "spike", comp,
                    size * 0.012, chain=s + 1)

    def whiskers(room):
        n = min(int(rng.integers(1, 4)), room // 4)
        for side, sx in (("L", 1), ("R", -1)):
            for w in range(2):
                start = hp + np.array([sx * size * 0.05, -size * 0.02 * w, size * 0.12])
                pts = start + np.outer(np.arange(n), [sx * size * 0.04, 0, 0])
                b.chain(head, pts, "Whisker", "whisker", body, size * 0.005, side=side, chain=w + 1)

    _fill(b, rng, budget, [(ears, 2), (horns, 4), (mane, 6), (spikes, 6), (whiskers, 4)])
    return b


def build_bird(rng: np.random.Generator, budget: int) -> RigBuilder:
    """A bird with wings and feather chains, about ``budget`` joints."""
    b = RigBuilder()
    body = b.component("body")
    size = rng.uniform(0.15, 1.5)
    r = size * 0.15
    leg = size * 0.4
    pelvis = b.add(-1, [0, leg, -size * 0.2], Part("Pelvis"), "pelvis", body, r)
    sp = b.chain(pelvis, np.linspace([0, leg, -size * 0.2], [0, leg * 1.2, size * 0.25], 3)[1:], "Spine", "spine",
                 body, r)
    n_neck = int(rng.integers(2, 8))
    neck = b.chain(sp[-1], b.joints[sp[-1]] + np.outer(np.arange(1, n_neck + 1) / n_neck,
                   [0, size * 0.35, size * 0.1]), "Neck", "neck", body, r * 0.35)
    _head(b, rng, neck[-1], size * 0.2, body, np.array([0, 0, 1.0]))
    for side, sx in (("L", 1), ("R", -1)):
        _leg(b, pelvis, np.array([sx * r * 0.5, leg, -size * 0.15]), np.array([sx * r * 0.5, 0.01, -size * 0.1]),
             body, r * 0.2, False, side, toes=3)
    wing_ids = {}
    for side, sx in (("L", 1), ("R", -1)):
        span = size * rng.uniform(0.8, 1.6)
        pts = b.joints[sp[-1]] + np.outer([0.15, 0.45, 0.75, 1.0], [sx * span, 0, -size * 0.05])
        wing_ids[side] = b.chain(sp[-1], pts, "Wing", "wing", body, r * 0.25, side=side)
    flen = int(rng.integers(1, 5))
    per = max(0, min(int(rng.integers(2, 21)), (b.room(budget) - 6) // (2 * flen + 1)))
    for side, ids in wing_ids.items():
        for f in range(per):
            k = ids[1 + f % 3]
            start = b.joints[k] + [0, size * 0.01 * (f // 3), -size * 0.05 * (1 + 0.3 * (f // 3))]
            pts = start + np.outer(np.arange(flen), [0, 0, -size * 0.12])
            b.chain(k, pts, "Feather", "feather", body, size * 0.02, side=side, chain=f + 1)
    n_tail = min(int(rng.integers(1, 8)), max(0, b.room(budget)))
    for t in range(n_tail):
        start = b.joints[pelvis] + [(t - n_tail / 2) * size * 0.03, 0, -size * 0.1]
        b.chain(pelvis, np.stack([start, start + np.array([0, 0, -size * 0.25])])[: max(1, min(2, b.room(budget)))],
                "TailFeather", "feather", body, size * 0.02, chain=t + 1)
    return b


def build_aquatic(rng: np.random.Generator, budget: int) -> RigBuilder:
    """A fish (fins, tail fin) or a cephalopod (tentacles), about ``budget`` joints."""
    b = RigBuilder()
    body = b.component("body")
    size = rng.uniform(0.2, 6.0)
    r = size * 0.1
    if rng.random() < 0.3 and budget >= 20:
        mantle = b.add(-1, [0, size * 0.5, 0], Part("Mantle"), "root", body, r * 2)
        head = b.add(mantle, [0, size * 0.3, 0], Part("Head"), "head", body, r * 1.5)
        arms = int(rng.choice([8, 10]))
        n = max(2, min(30, (b.room(budget)) // arms))
        for a in range(arms):
            ang = 2 * np.pi * a / arms
            d = np.array([np.cos(ang), -0.4, np.sin(ang)])
            pts = hanging_chain(rng, b.joints[head] + d * r, d, n, size * 0.8, 0.2, 0.08)
            b.chain(head, pts, "Tentacle", "tentacle", body, r * 0.3, chain=a + 1)
        return b
    n_sp = max(3, min(int(rng.integers(4, 21)), budget - 12))
    root = b.add(-1, [0, 0, 0], Part("Root"), "root", body, r)
    sp = b.chain(root, np.linspace([0, 0, 0], [0, 0, -size * 0.8], n_sp + 1)[1:], "Spine", "spine", body,
                 np.linspace(r, r * 0.3, n_sp))
    _head(b, rng, root, size * 0.3, body, np.array([0, 0, 1.0]))
    tail = b.joints[sp[-1]]
    for s, dy in ((1, 1), (2, -1)):
        pts = tail + np.outer(np.arange(1, 3), [0, dy * size * 0.08, -size * 0.06])
        b.chain(sp[-1], pts, "TailFin", "fin", body, r * 0.2, chain=s)
    fins = [("Dorsal", sp[len(sp) // 3], np.array([0, 1.0, -0.3]), None),
            ("Pectoral", root, np.array([1.0, -0.3, -0.3]), "L"),
            ("Pectoral", root, np.array([-1.0, -0.3, -0.3]), "R"),
            ("Pelvic", sp[len(sp) // 2], np.array([0, -1.0, -0.3]), None)]
    for name, k, d, side in fins:
        n = max(1, min(int(rng.integers(1, 6)), b.room(budget)))
        start = b.joints[k] + unit(d) * r * 0.8
        pts = start + np.outer(np.arange(n), unit(d) * size * 0.05)
        b.chain(k, pts, f"{name}Fin", "fin", body, r * 0.15, side=side)
        if b.room(budget) <= 0:
            break
    # Long-bodied fish (eels, sharks with many fin rays) use the rest of the budget on fin rays.
    ray = 0
    while b.room(budget) >= 2 and ray < 200:
        k = sp[ray % len(sp)]
        d = np.array([0, 1.0 if ray % 2 else -1.0, -0.2])
        start = b.joints[k] + unit(d) * r * 0.5
        b.chain(k, np.stack([start, start + unit(d) * size * 0.04]), "FinRay", "fin", body, r * 0.08,
                chain=ray + 1)
        ray += 1
    return b
