"""The joint-tree builder the procedural generator draws into, and joint naming.

Builders (``synth_humanoid``, ``synth_creatures``, ``synth_props``) add joints
one at a time with a canonical part descriptor, a semantic label, a mesh
component and a tube radius; ``name_joints`` then spells every joint in one
of several real-world conventions (Mixamo, VRM, Blender/Rigify, Unreal,
generic ``Bone.012``), chosen per asset, so names vary between assets but
stay unique within one.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

__all__ = ["STYLES", "Part", "RigBuilder", "name_joints", "unit"]


def unit(v: np.ndarray) -> np.ndarray:
    """v / |v| for a (3,) vector (the +Y axis for a zero vector)."""
    n = float(np.linalg.norm(v))
    return np.array([0.0, 1.0, 0.0]) if n < 1e-12 else np.asarray(v, float) / n


@dataclass(frozen=True)
class Part:
    """What a joint is, before it is named: ``Hand`` on the left, ``Hair`` strand 3 joint 2."""

    base: str  # CamelCase part name: "UpperArm", "HandIndex", "Hair", "Wheel"
    side: str | None = None  # "L" | "R" | None
    index: int | None = None  # 1-based position along a chain
    chain: int | None = None  # which chain of a family (hair strand 3)
    aux: bool = False  # a secondary (physics/accessory) joint, named as such by VRM


@dataclass
class RigBuilder:
    """Joints in creation order; every parent is created before its children."""

    joints: list[np.ndarray] = field(default_factory=list)
    parents: list[int] = field(default_factory=list)
    parts: list[Part] = field(default_factory=list)
    labels: list[str] = field(default_factory=list)
    comps: list[int] = field(default_factory=list)  # mesh component per joint
    radii: list[float] = field(default_factory=list)  # tube radius at the joint, metres
    comp_kinds: list[str] = field(default_factory=list)  # "body" | "hair" | "cloth" | ...

    @property
    def n(self) -> int:
        return len(self.joints)

    def component(self, kind: str) -> int:
        """A new mesh component (a separate connected piece of the mesh)."""
        self.comp_kinds.append(kind)
        return len(self.comp_kinds) - 1

    def add(self, parent: int, pos: np.ndarray, part: Part, label: str, comp: int, radius: float) -> int:
        """Add one joint; returns its index."""
        assert parent < self.n, "parents are created before children"
        self.joints.append(np.asarray(pos, dtype=np.float64))
        self.parents.append(int(parent))
        self.parts.append(part)
        self.labels.append(label)
        self.comps.append(int(comp))
        self.radii.append(float(radius))
        return self.n - 1

    def chain(
        self,
        parent: int,
        points: np.ndarray,
        base: str,
        label: str,
        comp: int,
        radius: float | np.ndarray,
        *,
        side: str | None = None,
        chain: int | None = None,
        aux: bool = False,
        first_index: int = 1,
    ) -> list[int]:
        """Add a chain of joints at ``points`` (N, 3), each the child of the previous."""
        radii = np.broadcast_to(np.asarray(radius, float), (len(points),))
        out = []
        for i, (p, r) in enumerate(zip(points, radii)):
            part = Part(base, side, first_index + i, chain, aux)
            parent = self.add(parent, p, part, label, comp, float(r))
            out.append(parent)
        return out

    def room(self, budget: int) -> int:
        """How many more joints fit in ``budget``."""
        return max(0, budget - self.n)


def hanging_chain(rng: np.random.Generator, start: np.ndarray, direction: np.ndarray, n: int,
                  length: float, gravity: float = 0.6, jitter: float = 0.15) -> np.ndarray:
    """(n, 3) points of a chain that leaves ``start`` along ``direction`` and bends down.

    The first point is one segment away from ``start`` (which belongs to the parent).
    """
    seg = length / max(n, 1)
    d = unit(direction)
    pts, p = [], np.asarray(start, float)
    for _ in range(n):
        d = unit(d + np.array([0.0, -gravity, 0.0]) * 0.5 + rng.normal(0, jitter, 3))
        p = p + d * seg
        pts.append(p)
    return np.asarray(pts).reshape(-1, 3)


# --- naming -----------------------------------------------------------------

STYLES = ("mixamo", "vrm", "blender", "unreal", "generic", "joint")
# Styles that only make sense for bipeds (their tools produce humanoids).
HUMANOID_ONLY = ("mixamo", "vrm")

_SIDE_WORD = {"L": "Left", "R": "Right"}
# Canonical part -> the word each convention uses where it differs.
_VRM = {"Hips": "Hips", "UpLeg": "UpperLeg", "Leg": "LowerLeg", "Arm": "UpperArm", "ForeArm": "LowerArm",
        "ToeBase": "ToeBase", "HandThumb": "Thumb", "HandIndex": "Index", "HandMiddle": "Middle",
        "HandRing": "Ring", "HandPinky": "Little"}
_BLENDER = {"Hips": "hips", "UpLeg": "thigh", "Leg": "shin", "Arm": "upper_arm", "ForeArm": "forearm",
            "ToeBase": "toe", "HandThumb": "thumb", "HandIndex": "f_index", "HandMiddle": "f_middle",
            "HandRing": "f_ring", "HandPinky": "f_pinky", "Shoulder": "shoulder"}
_UNREAL = {"Hips": "pelvis", "UpLeg": "thigh", "Leg": "calf", "Arm": "upperarm", "ForeArm": "lowerarm",
           "ToeBase": "ball", "HandThumb": "thumb", "HandIndex": "index", "HandMiddle": "middle",
           "HandRing": "ring", "HandPinky": "pinky", "Shoulder": "clavicle"}
_SNAKE = re.compile(r"(?<=[a-z0-9])(?=[A-Z])")


def _snake(word: str) -> str:
    return _SNAKE.sub("_", word).lower()


def _name(style: str, k: int, part: Part, prefix: str) -> str:
    side, idx, chain = part.side, part.index, part.chain
    if style == "generic":
        return "Bone" if k == 0 else f"Bone.{k:03d}"
    if style == "joint":
        return f"{prefix}{k}"
    if style == "mixamo":
        word = part.base + (f"{chain}_" if chain is not None else "")
        return f"mixamorig:{_SIDE_WORD.get(side or '', '')}{word}{idx if idx is not None else ''}"
    if style == "vrm":
        word = _VRM.get(part.base, part.base)
        if part.aux:
            s = f"_{side}" if side else ""
            c = f"{chain}" if chain is not None else ""
            return f"J_Sec{s}_{word}{c}_{idx or 0:02d}"
        s = f"{side}_" if side else "C_"
        return f"J_Bip_{s}{word}{idx if idx is not None else ''}"
    table = _BLENDER if style == "blender" else _UNREAL
    word = table.get(part.base, _snake(part.base))
    if chain is not None:
        word += f"_{chain:02d}"
    if style == "blender":
        if idx is not None:
            word += f".{idx:03d}"
        return word + (f".{side}" if side else "")
    if idx is not None:
        word += f"_{idx:02d}"
    return word + (f"_{side.lower()}" if side else "")


def name_joints(parts: list[Part], style: str, rng: np.random.Generator) -> list[str]:
    """One unique, whitespace-free name per joint in ``style`` (see ``STYLES``)."""
    prefix = str(rng.choice(["joint", "jnt_", "bone_"]))
    names, seen = [], set()
    for k, part in enumerate(parts):
        base = _name(style, k, part, prefix)
        name, n = base, 1
        while name in seen:  # a builder reusing a part: keep names unique anyway
            name, n = f"{base}_{n}", n + 1
        seen.add(name)
        names.append(name)
    return names
