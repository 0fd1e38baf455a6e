"""Blender objects, armatures and the scene unit, read from a parsed ``BlendFile``.

World matrices: the saved ``obmat`` where the DNA has one (before 4.2) and
the object does not hang on a bone; otherwise rebuilt the way Blender does without constraints or animation:
``parent_world @ parentinv @ T(loc + dloc) R(rot, drot) S(size * dscale)``,
with a bone parent's rest matrix (moved to the bone's tail) between the
parent and ``parentinv`` for parent type BONE. Blender stores ``float[4][4]``
column-major, so a read matrix is transposed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...errors import CorruptFileError
from .dna import BlendFile

__all__ = ["Bone", "Obj", "bones_of", "objects", "unit_scale"]

OB_MESH, OB_ARMATURE = 1, 25
PAROBJECT, PARSKEL, PARBONE = 0, 4, 7
BONE_NO_DEFORM = 1 << 22
MOD_ARMATURE = 8
# ``partype`` keeps the parent type in its low 4 bits (PARTYPE); higher bits are flags (PARSLOW).


@dataclass
class Obj:
    """One object: name, type, data offset (None: no data), parent, parent type and bone, modifiers."""

    address: int
    offset: int
    name: str
    type: int
    data: int | None
    parent: int
    partype: int
    parbone: str
    armature_mods: list[int] = field(default_factory=list)  # armature object addresses
    world: np.ndarray | None = None


@dataclass
class Bone:
    name: str
    parent: int  # index into the armature's bone list, -1 for a root
    head: np.ndarray  # (3,) armature space (``head_local``)
    tail: np.ndarray
    arm_mat: np.ndarray  # (4, 4) rest matrix in armature space
    deform: bool


def _mat(bf: BlendFile, st: str, base: int, name: str) -> np.ndarray:
    return np.asarray(bf.get(st, base, name), np.float64).reshape(4, 4).T


def objects(bf: BlendFile) -> dict[int, Obj]:
    """Every object by its old address, with world matrices in Blender's frame."""
    out: dict[int, Obj] = {}
    for b in bf.of_code(b"OB"):
        o = b.offset
        data = bf.resolve(bf.get("Object", o, "data"))
        ob = Obj(b.address, o, bf.name("ID", bf.get("Object", o, "id"))[2:], bf.get("Object", o, "type"),
                 None if data is None else data[1], bf.get("Object", o, "parent"), bf.get("Object", o, "partype") & 15,
                 bf.name("Object", o, "parsubstr"))
        for _, mo in bf.listbase("Object", o, "modifiers"):
            if bf.get("ModifierData", mo, "type") == MOD_ARMATURE:
                ob.armature_mods.append(bf.get("ArmatureModifierData", mo, "object"))
        out[b.address] = ob
    for ob in out.values():
        _world(bf, out, ob, 0)
    return out


def _world(bf: BlendFile, obs: dict[int, Obj], ob: Obj, depth: int) -> np.ndarray:
    if ob.world is not None:
        return ob.world
    if depth > len(obs):
        raise CorruptFileError(None, f"object parents form a cycle (through {ob.name!r})")
    parent = obs.get(ob.parent)
    on_bone = ob.partype == PARBONE and parent is not None and parent.type == OB_ARMATURE
    # A saved obmat is the pose at save time; a bone child is rebuilt on the bone's rest pose instead.
    if bf.has("Object", "obmat") and not on_bone:
        ob.world = _mat(bf, "Object", ob.offset, "obmat")
        return ob.world
    local = _local(bf, ob.offset)
    if parent is None:
        ob.world = local
        return local
    pw = _world(bf, obs, parent, depth + 1)
    if on_bone and parent.data is not None:
        bone = next((bn for bn in bones_of(bf, parent.data) if bn.name == ob.parbone), None)
        if bone is not None:
            tip = bone.arm_mat.copy()
            tip[:3, 3] = bone.tail
            pw = pw @ tip
    ob.world = pw @ _mat(bf, "Object", ob.offset, "parentinv") @ local
    return ob.world


def _euler(angles: np.ndarray, mode: int) -> np.ndarray:
    orders = {1: "XYZ", 2: "XZY", 3: "YXZ", 4: "YZX", 5: "ZXY", 6: "ZYX"}
    m = np.eye(3)
    for axis in orders.get(mode, "XYZ"):  # the first axis applies first
        k = "XYZ".index(axis)
        c, s = np.cos(angles[k]), np.sin(angles[k])
        r = np.eye(3)
        i, j = [(1, 2), (2, 0), (0, 1)][k]
        r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
        m = r @ m
    return m


def _quat(q: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(q)
    w, x, y, z = q / n if n > 0 else (1.0, 0.0, 0.0, 0.0)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def _local(bf: BlendFile, o: int) -> np.ndarray:
    g = lambda name: np.asarray(bf.get("Object", o, name), np.float64)  # noqa: E731
    mode = bf.get("Object", o, "rotmode")
    if mode == 0:
        dq, q = g("dquat"), g("quat")
        rot = _quat(_qmul(dq / (np.linalg.norm(dq) or 1.0), q / (np.linalg.norm(q) or 1.0)))
    elif mode == -1:
        axis, angle = g("rotAxis"), float(bf.get("Object", o, "rotAngle"))
        n = np.linalg.norm(axis)
        half = angle / 2
        rot = _quat(np.r_[np.cos(half), np.sin(half) * axis / n]) if n > 0 else np.eye(3)
        rot = _euler(g("drot"), 1) @ rot
    else:
        rot = _euler(g("drot"), mode) @ _euler(g("rot"), mode)
    m = np.eye(4)
    m[:3, :3] = rot * (g("size") * g("dscale"))
    m[:3, 3] = g("loc") + g("dloc")
    return m


def bones_of(bf: BlendFile, armature: int) -> list[Bone]:
    """Every bone of the ``bArmature`` at file offset ``armature``, parents before children."""
    out: list[Bone] = []
    stack = [(off, -1) for _, off in reversed(bf.listbase("bArmature", armature, "bonebase"))]
    seen = set()
    while stack:
        off, parent = stack.pop()
        if off in seen or len(out) > bf.n_blocks:
            raise CorruptFileError(None, "armature bone lists form a cycle")
        seen.add(off)
        out.append(Bone(bf.name("Bone", off), parent, np.asarray(bf.get("Bone", off, "arm_head"), np.float64),
                        np.asarray(bf.get("Bone", off, "arm_tail"), np.float64), _mat(bf, "Bone", off, "arm_mat"),
                        not bf.get("Bone", off, "flag") & BONE_NO_DEFORM))
        me = len(out) - 1
        stack.extend((c, me) for _, c in reversed(bf.listbase("Bone", off, "childbase")))
    return out


def unit_scale(bf: BlendFile) -> float:
    """The active scene's ``unit_settings.scale_length`` (1 when unset or unreadable)."""
    scene = None
    glob = bf.of_code(b"GLOB")
    if glob and bf.has("FileGlobal", "curscene"):
        hit = bf.resolve(bf.get("FileGlobal", glob[0].offset, "curscene"))
        scene = hit[1] if hit else None
    if scene is None:
        scenes = bf.of_code(b"SC")
        scene = scenes[0].offset if scenes else None
    if scene is None or not bf.has("Scene", "unit"):
        return 1.0
    scale = float(bf.get("UnitSettings", bf.get("Scene", scene, "unit"), "scale_length"))
    return scale if np.isfinite(scale) and scale > 0 else 1.0
