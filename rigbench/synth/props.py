"""Procedural weapons, vehicles and other rigs (plants, ropes, machines).

Rigid part chains: a main chain labelled ``root``/``spine`` with parts
(``accessory``) hanging off it, in the tetrapod taxonomy that every
non-humanoid category uses. Wheels, doors and other separate parts are
separate mesh components, as in real vehicle models.
"""

from __future__ import annotations

import numpy as np

from .rig import Part, RigBuilder, hanging_chain, unit

__all__ = ["build_other", "build_small", "build_vehicle", "build_weapon"]


def build_weapon(rng: np.random.Generator, budget: int) -> RigBuilder:
    """A sword, axe, bow or flail: about ``budget`` joints (flail chains absorb the rest)."""
    b = RigBuilder()
    body = b.component("body")
    size = rng.uniform(0.5, 2.0)
    r = size * 0.02
    root = b.add(-1, [0, 0, 0], Part("Root"), "root", body, r * 1.5)
    kind = str(rng.choice(["sword", "axe", "bow", "flail", "spear"]))
    n_main = max(2, min(int(rng.integers(3, 8)), budget - 2))
    main = b.chain(root, np.outer(np.arange(1, n_main + 1) / n_main, [0, size, 0]), "Blade" if kind != "bow"
                   else "Limb", "spine", body, np.linspace(r * 1.2, r * 0.5, n_main))
    guard = b.add(root, [0, size * 0.15, 0], Part("Guard"), "accessory", body, r)
    for side, sx in (("L", 1), ("R", -1)):
        if b.room(budget) > 0:
            b.add(guard, [sx * size * 0.08, size * 0.15, 0], Part("GuardEnd", side), "accessory", body, r * 0.6)
    if kind == "bow" and b.room(budget) >= 3:
        comp = b.component("string")
        n = min(int(rng.integers(2, 12)), b.room(budget))
        pts = np.outer(np.arange(1, n + 1) / (n + 1), [0, size, 0]) + np.array([0, 0, -size * 0.1])
        b.chain(main[-1], pts[::-1], "String", "accessory", comp, r * 0.3)
    if kind == "axe" and b.room(budget) >= 2:
        head = b.add(main[-1], b.joints[main[-1]] + [size * 0.12, -size * 0.05, 0], Part("AxeHead"),
                     "accessory", body, r * 2)
        b.add(head, b.joints[head] + [size * 0.1, 0, 0], Part("AxeEdge"), "accessory", body, r * 1.5)
    links = 0
    while b.room(budget) >= 2 and (kind == "flail" or links == 0) and links < 8:
        comp = b.component("chain")
        n = min(b.room(budget), int(rng.integers(5, 60)))
        pts = hanging_chain(rng, b.joints[main[-1]], [rng.normal(), 1, rng.normal()], n, size * 0.8, 0.7, 0.1)
        b.chain(main[-1], pts, "Link", "accessory", comp, r * 0.6, chain=links + 1)
        links += 1
    return b


def build_vehicle(rng: np.random.Generator, budget: int) -> RigBuilder:
    """A car or tank: wheels with suspension, doors, turret, track links to fill the budget."""
    b = RigBuilder()
    body = b.component("body")
    length = rng.uniform(2.5, 9.0)
    width, height = length * 0.4, length * 0.25
    root = b.add(-1, [0, 0, 0], Part("Root"), "root", body, height * 0.2)
    chassis = b.add(root, [0, height * 0.6, 0], Part("Body"), "spine", body, height * 0.35)
    front = b.add(chassis, [0, height * 0.6, length * 0.45], Part("BodyFront"), "spine", body, height * 0.3)
    b.add(chassis, [0, height * 0.6, -length * 0.45], Part("BodyRear"), "spine", body, height * 0.3)
    axles = int(rng.integers(2, 5))
    for a, z in enumerate(np.linspace(length * 0.35, -length * 0.35, axles)):
        for side, sx in (("L", 1), ("R", -1)):
            if b.room(budget) < 2:
                break
            sus = b.add(chassis, [sx * width * 0.4, height * 0.35, z], Part("Suspension", side, chain=a + 1),
                        "accessory", body, height * 0.08)
            wheel = b.component("wheel")
            b.add(sus, [sx * width * 0.5, height * 0.3, z], Part("Wheel", side, chain=a + 1), "accessory", wheel,
                  height * 0.25)
    for d in range(int(rng.integers(0, 5))):
        if b.room(budget) < 2:
            break
        side, sx = ("L", 1) if d % 2 == 0 else ("R", -1)
        comp = b.component("door")
        z = length * (0.1 - 0.25 * (d // 2))
        hinge = b.add(chassis, [sx * width * 0.5, height * 0.7, z], Part("Door", side, chain=d // 2 + 1),
                      "accessory", comp, height * 0.06)
        b.add(hinge, [sx * width * 0.5, height * 0.7, z - length * 0.2], Part("DoorEnd", side, chain=d // 2 + 1),
              "accessory", comp, height * 0.06)
    if rng.random() < 0.4 and b.room(budget) >= 4:
        comp = b.component("turret")
        tur = b.add(chassis, [0, height * 1.1, 0], Part("Turret"), "accessory", comp, height * 0.3)
        n = min(int(rng.integers(2, 5)), b.room(budget) - 1)
        barrel = np.array([0, height * 1.15, 0]) + np.outer(np.arange(1, n + 1) / n, [0, 0, length * 0.5])
        b.chain(tur, barrel, "Barrel", "accessory", comp, height * 0.06)
    else:
        b.add(front, [0, height * 0.9, length * 0.25], Part("Steering"), "accessory", body, height * 0.05)
    for side, sx in (("L", 1), ("R", -1)):
        n = b.room(budget) // (2 - (side == "R"))
        if n < 3:
            continue
        comp = b.component("track")
        pts = np.linspace([sx * width * 0.45, height * 0.15, length * 0.4],
                          [sx * width * 0.45, height * 0.15, -length * 0.4], n)
        b.chain(chassis, pts, "Track", "accessory", comp, height * 0.05, side=side)
    return b


def _branch(b, rng, parent, start, direction, length, depth, budget, comp, level=0):
    n = max(1, min(int(rng.integers(2, 6)), b.room(budget)))
    if b.room(budget) <= 0:
        return
    pts = start + np.outer(np.arange(1, n + 1) / n, unit(direction) * length)
    ids = b.chain(parent, pts, "Trunk" if level == 0 else "Branch", "spine" if level == 0 else "accessory", comp,
                  max(length * 0.05, 0.005), chain=None if level == 0 else int(rng.integers(1, 999)))
    if depth == 0:
        return
    for k in ids[:-1] if len(ids) > 1 else ids:
        for _ in range(int(rng.integers(1, 3))):
            if b.room(budget) <= 0:
                return
            d = unit(direction + rng.normal(0, 0.8, 3))
            _branch(b, rng, k, b.joints[k], d, length * 0.55, depth - 1, budget, comp, level + 1)


def build_other(rng: np.random.Generator, budget: int) -> RigBuilder:
    """A plant, a rope bundle or a machine arm."""
    b = RigBuilder()
    kind = str(rng.choice(["plant", "rope", "machine"]))
    body = b.component("body")
    size = rng.uniform(0.3, 5.0)
    root = b.add(-1, [0, 0, 0], Part("Root"), "root", body, size * 0.04)
    if kind == "plant":
        _branch(b, rng, root, np.zeros(3), np.array([0, 1.0, 0]), size, 4, budget, body)
    elif kind == "rope":
        ropes = int(rng.integers(1, 9))
        n = max(1, (budget - 1) // ropes)
        for s in range(ropes):
            comp = b.component("rope")
            start = np.array([(s - ropes / 2) * size * 0.1, size, 0])
            pts = hanging_chain(rng, start, [0, -1, 0], n, size, 0.2, 0.05)
            b.chain(root, np.vstack([start, pts[:-1]]), "Rope", "spine", comp, size * 0.01, chain=s + 1)
    else:
        n = max(2, min(budget - 3, int(rng.integers(3, 8))))
        pts = np.cumsum(rng.normal(0, 1, (n, 3)) * [0.3, 1, 0.3] + [0, 1, 0], axis=0) * size / n
        arm = b.chain(root, pts, "Arm", "spine", body, size * 0.03)
        for side, sx in (("L", 1), ("R", -1)):
            if b.room(budget) > 0:
                b.add(arm[-1], b.joints[arm[-1]] + [sx * size * 0.05, size * 0.05, 0], Part("Gripper", side),
                      "accessory", body, size * 0.01)
        while b.room(budget) >= 2:
            comp = b.component("cable")
            k = arm[int(rng.integers(len(arm)))]
            m = min(b.room(budget), int(rng.integers(3, 30)))
            pts = hanging_chain(rng, b.joints[k], rng.normal(0, 1, 3), m, size * 0.5, 0.5, 0.2)
            b.chain(k, pts, "Cable", "accessory", comp, size * 0.008, chain=int(rng.integers(1, 999)))
    return b


def build_small(rng: np.random.Generator, n: int) -> RigBuilder:
    """A bare chain of ``n`` joints (the ``too_few_joints`` defect uses 2..4)."""
    b = RigBuilder()
    comp = b.component("body")
    size = rng.uniform(0.2, 2.0)
    d = unit(rng.normal(0, 1, 3))
    root = b.add(-1, [0, 0, 0], Part("Root"), "root", comp, size * 0.05)
    if n > 1:
        b.chain(root, np.outer(np.arange(1, n) / max(n - 1, 1), d * size), "Spine", "spine", comp, size * 0.04)
    return b
