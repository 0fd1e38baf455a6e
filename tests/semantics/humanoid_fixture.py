"""A hand-built humanoid (T-pose, facing +Z, left at +X) named in every convention the alias tables cover."""

from __future__ import annotations

import numpy as np

from rigbench.skeleton import Skeleton

# (canonical key, parent key, position (x, y, z) for the left side, expected class); "R" rows are mirrored.
_BODY = [
    ("hips", None, (0, 1.0, 0), "pelvis"),
    ("spine", "hips", (0, 1.12, -0.01), "spine"),
    ("spine1", "spine", (0, 1.25, -0.01), "spine"),
    ("spine2", "spine1", (0, 1.38, -0.01), "spine"),
    ("neck", "spine2", (0, 1.52, 0), "neck"),
    ("head", "neck", (0, 1.6, 0.01), "head"),
]
_SIDE = [
    ("shoulder", "spine2", (0.05, 1.45, -0.01), "shoulder"),
    ("upperarm", "shoulder", (0.17, 1.45, -0.01), "upper_arm"),
    ("forearm", "upperarm", (0.44, 1.45, -0.01), "lower_arm"),
    ("hand", "forearm", (0.7, 1.45, 0), "hand"),
    ("thumb1", "hand", (0.74, 1.44, 0.04), "thumb"),
    ("thumb2", "thumb1", (0.77, 1.43, 0.06), "thumb"),
    ("index1", "hand", (0.8, 1.45, 0.025), "index"),
    ("index2", "index1", (0.83, 1.45, 0.025), "index"),
    ("middle1", "hand", (0.8, 1.45, 0.005), "middle"),
    ("middle2", "middle1", (0.84, 1.45, 0.005), "middle"),
    ("ring1", "hand", (0.8, 1.45, -0.015), "ring"),
    ("ring2", "ring1", (0.83, 1.45, -0.015), "ring"),
    ("pinky1", "hand", (0.79, 1.45, -0.035), "pinky"),
    ("pinky2", "pinky1", (0.81, 1.45, -0.035), "pinky"),
    ("thigh", "hips", (0.1, 0.95, 0), "upper_leg"),
    ("calf", "thigh", (0.1, 0.5, 0.01), "lower_leg"),
    ("foot", "calf", (0.1, 0.08, -0.01), "foot"),
    ("toe", "foot", (0.1, 0.02, 0.12), "toe"),
]

_F = {"thumb": ("Thumb", 0), "index": ("Index", 1), "middle": ("Middle", 2), "ring": ("Ring", 3), "pinky": ("Pinky", 4)}


def _mixamo(key: str, side: str) -> str:
    s = {"L": "Left", "R": "Right", "": ""}[side]
    table = {"hips": "Hips", "spine": "Spine", "spine1": "Spine1", "spine2": "Spine2", "neck": "Neck", "head": "Head",
             "shoulder": "Shoulder", "upperarm": "Arm", "forearm": "ForeArm", "hand": "Hand", "thigh": "UpLeg",
             "calf": "Leg", "foot": "Foot", "toe": "ToeBase"}
    if key in table:
        return f"mixamorig:{s}{table[key]}"
    return f"mixamorig:{s}Hand{_F[key[:-1]][0]}{key[-1]}"


def _vrm(key: str, side: str) -> str:
    s = side or "C"
    table = {"hips": "Hips", "spine": "Spine", "spine1": "Chest", "spine2": "UpperChest", "neck": "Neck",
             "head": "Head", "shoulder": "Shoulder", "upperarm": "UpperArm", "forearm": "LowerArm", "hand": "Hand",
             "thigh": "UpperLeg", "calf": "LowerLeg", "foot": "Foot", "toe": "ToeBase"}
    if key in table:
        return f"J_Bip_{s}_{table[key]}"
    word = {"pinky": "Little"}.get(key[:-1], _F[key[:-1]][0])
    return f"J_Bip_{s}_{word}{key[-1]}"


def _rigify(key: str, side: str) -> str:
    s = f".{side}" if side else ""
    table = {"hips": "spine", "spine": "spine.001", "spine1": "spine.002", "spine2": "spine.003",
             "neck": "spine.004", "head": "spine.006", "shoulder": "shoulder", "upperarm": "upper_arm",
             "forearm": "forearm", "hand": "hand", "thigh": "thigh", "calf": "shin", "foot": "foot", "toe": "toe"}
    if key in table:
        return f"DEF-{table[key]}{s}"
    word = "thumb" if key.startswith("thumb") else f"f_{key[:-1]}"
    return f"DEF-{word}.0{key[-1]}{s}"


def _biped(key: str, side: str) -> str:
    s = f" {side}" if side else ""
    table = {"hips": "Pelvis", "spine": "Spine", "spine1": "Spine1", "spine2": "Spine2", "neck": "Neck",
             "head": "Head", "shoulder": "Clavicle", "upperarm": "UpperArm", "forearm": "Forearm", "hand": "Hand",
             "thigh": "Thigh", "calf": "Calf", "foot": "Foot", "toe": "Toe0"}
    if key in table:
        return f"Bip01{s} {table[key]}"
    seg = "" if key[-1] == "1" else str(int(key[-1]) - 1)
    return f"Bip01{s} Finger{_F[key[:-1]][1]}{seg}"


def _mmd(key: str, side: str) -> str:
    s = {"L": "左", "R": "右", "": ""}[side]
    table = {"hips": "下半身", "spine": "上半身", "spine1": "上半身2", "spine2": "上半身3", "neck": "首", "head": "頭",
             "shoulder": "肩", "upperarm": "腕", "forearm": "ひじ", "hand": "手首", "thigh": "足", "calf": "ひざ",
             "foot": "足首", "toe": "つま先"}
    if key in table:
        return f"{s}{table[key]}"
    finger = {"thumb": "親指", "index": "人指", "middle": "中指", "ring": "薬指", "pinky": "小指"}[key[:-1]]
    return f"{s}{finger}{'０１２３'[int(key[-1])]}"


def _unreal(key: str, side: str) -> str:
    s = f"_{side.lower()}" if side else ""
    table = {"hips": "pelvis", "spine": "spine_01", "spine1": "spine_02", "spine2": "spine_03", "neck": "neck_01",
             "head": "head", "shoulder": "clavicle", "upperarm": "upperarm", "forearm": "lowerarm", "hand": "hand",
             "thigh": "thigh", "calf": "calf", "foot": "foot", "toe": "ball"}
    if key in table:
        return f"{table[key]}{s}"
    return f"{key[:-1]}_0{key[-1]}{s}"


NAMERS = {"mixamo": _mixamo, "vrm": _vrm, "rigify": _rigify, "biped": _biped, "mmd": _mmd, "unreal": _unreal}


def build_humanoid(convention: str | None, extras: bool = False) -> tuple[Skeleton, list[str]]:
    """(skeleton, expected classes). convention None: names hidden (``Bone.001``).

    extras adds a three-joint hair strand (first joint named "Hair_01", the rest ``Bone.0xx``),
    a two-joint skirt strand and a cape strand, named by convention-neutral words.
    """
    rows = [(k, p, np.array(x, float), c, "") for k, p, x, c in _BODY]
    for side, sx in (("L", 1.0), ("R", -1.0)):
        for k, p, x, c in _SIDE:
            parent = p if p in ("spine2", "hips") else f"{p}{side}"
            rows.append((f"{k}{side}", parent, np.array(x, float) * [sx, 1, 1], c, side))
    extra_names: dict[str, str] = {}
    if extras:
        rows += [("hair1", "head", np.array([0.0, 1.7, -0.08]), "hair", ""),
                 ("hair2", "hair1", np.array([0.0, 1.6, -0.12]), "hair", ""),
                 ("hair3", "hair2", np.array([0.0, 1.5, -0.13]), "hair", ""),
                 ("skirt1", "hips", np.array([0.0, 0.95, 0.14]), "skirt", ""),
                 ("skirt2", "skirt1", np.array([0.0, 0.75, 0.18]), "skirt", ""),
                 ("cape1", "spine2", np.array([0.0, 1.42, -0.15]), "cape", ""),
                 ("cape2", "cape1", np.array([0.0, 1.1, -0.2]), "cape", ""),
                 ("cape3", "cape2", np.array([0.0, 0.8, -0.24]), "cape", "")]
        extra_names = {"hair1": "Hair_01", "skirt1": "Skirt_Front", "skirt2": "Skirt_Front.001",
                       "cape1": "Cape1", "cape2": "Cape2", "cape3": "Cape3"}
    index = {r[0]: i for i, r in enumerate(rows)}
    parents = [-1 if r[1] is None else index[r[1]] for r in rows]
    if convention is None:
        names = [f"Bone.{i:03d}" if i else "Bone" for i in range(len(rows))]
    else:
        namer = NAMERS[convention]
        names = []
        for i, (key, _, _, _, side) in enumerate(rows):
            base = key[:-1] if side else key
            if key in extra_names:
                names.append(extra_names[key])
            elif base.startswith(("hair", "skirt", "cape")):
                names.append(f"Bone.{i:03d}")
            else:
                names.append(namer(base, side))
    joints = np.stack([r[2] for r in rows])
    return Skeleton(joints, np.array(parents, np.int32), tuple(names)), [r[3] for r in rows]
