"""VRM metadata as per-joint label hints: the humanoid map and the spring-bone groups.

VRM files say which node is which body part: VRM 0.x in
``extensions.VRM.humanoid.humanBones`` (a list of ``{bone, node}``), VRM 1.0
in ``extensions.VRMC_vrm.humanoid.humanBones`` (``{bone: {node}}``). Their
spring bones are the swinging chains (hair, skirt, accessories): VRM 0.x
``extensions.VRM.secondaryAnimation.boneGroups`` (``{comment, bones}``, each
bone the top of a chain that swings with its subtree), VRM 1.0
``extensions.VRMC_springBone.springs`` (``{name, joints: [{node}]}``).
``vrm_hints`` turns them into ``(node, class, source)`` triples in the
humanoid taxonomy of ``manifests/taxonomy.json``; a spring chain's class is
``"auxiliary"`` unless its group name says what it is (the labeler then
picks among the auxiliary classes). Malformed metadata is skipped, never
fatal: the skeleton loads without hints.
"""

from __future__ import annotations

import re

__all__ = ["HUMAN_BONES", "vrm_hints"]


def _human_bones() -> dict[str, str]:
    out = {"hips": "pelvis", "spine": "spine", "chest": "spine", "upperChest": "spine", "neck": "neck",
           "head": "head", "leftEye": "face", "rightEye": "face", "jaw": "face"}
    for pre in ("left", "right"):
        out.update({f"{pre}Shoulder": "shoulder", f"{pre}UpperArm": "upper_arm", f"{pre}LowerArm": "lower_arm",
                    f"{pre}Hand": "hand", f"{pre}UpperLeg": "upper_leg", f"{pre}LowerLeg": "lower_leg",
                    f"{pre}Foot": "foot", f"{pre}Toes": "toe"})
        for finger, cls in (("Thumb", "thumb"), ("Index", "index"), ("Middle", "middle"), ("Ring", "ring"),
                            ("Little", "pinky")):
            for part in ("Metacarpal", "Proximal", "Intermediate", "Distal"):
                out[f"{pre}{finger}{part}"] = cls
    return out


HUMAN_BONES: dict[str, str] = _human_bones()  # VRM human bone name -> humanoid class (0.x and 1.0 share them)

_SPRING_WORDS = (
    (re.compile(r"hair|bang|fringe|ponytail|twintail|ahoge|髪", re.I), "hair"),
    (re.compile(r"braid|三つ編み", re.I), "braid"),
    (re.compile(r"skirt|dress|スカート", re.I), "skirt"),
    (re.compile(r"sleeve|袖", re.I), "sleeve"),
    (re.compile(r"cape|cloak|mantle|マント", re.I), "cape"),
    (re.compile(r"ribbon|tie|scarf|リボン", re.I), "ribbon"),
    (re.compile(r"coat", re.I), "coat_tail"),
    (re.compile(r"tail|尻尾|しっぽ", re.I), "tail"),
    (re.compile(r"bag|backpack|pack", re.I), "backpack"),
)


def _node(value: object, n_nodes: int) -> int | None:
    ok = isinstance(value, int) and not isinstance(value, bool) and 0 <= value < n_nodes
    return value if ok else None


def _spring_class(name: object) -> str:
    text = name if isinstance(name, str) else ""
    return next((cls for pattern, cls in _SPRING_WORDS if pattern.search(text)), "auxiliary")


def vrm_hints(gltf: dict, n_nodes: int) -> list[tuple[int, str, str]]:
    """(node index, class, source) from a glTF JSON's VRM extensions; [] when it has none.

    source: ``"vrm0 humanoid"``, ``"vrm1 humanoid"``, ``"vrm0 spring <group>"``,
    ``"vrm1 spring <name>"``; humanoid entries come first and win.
    """
    ext = gltf.get("extensions")
    if not isinstance(ext, dict):
        return []
    out: list[tuple[int, str, str]] = []
    v0 = ext.get("VRM") if isinstance(ext.get("VRM"), dict) else {}
    v1 = ext.get("VRMC_vrm") if isinstance(ext.get("VRMC_vrm"), dict) else {}
    bones0 = (v0.get("humanoid") or {}).get("humanBones") if isinstance(v0.get("humanoid"), dict) else None
    for b in bones0 if isinstance(bones0, list) else []:
        if isinstance(b, dict) and b.get("bone") in HUMAN_BONES and (k := _node(b.get("node"), n_nodes)) is not None:
            out.append((k, HUMAN_BONES[b["bone"]], "vrm0 humanoid"))
    bones1 = (v1.get("humanoid") or {}).get("humanBones") if isinstance(v1.get("humanoid"), dict) else None
    for bone, spec in (bones1.items() if isinstance(bones1, dict) else ()):
        if bone in HUMAN_BONES and isinstance(spec, dict) and (k := _node(spec.get("node"), n_nodes)) is not None:
            out.append((k, HUMAN_BONES[bone], "vrm1 humanoid"))
    anim = v0.get("secondaryAnimation") if isinstance(v0.get("secondaryAnimation"), dict) else {}
    for g in anim.get("boneGroups") or [] if isinstance(anim.get("boneGroups") or [], list) else []:
        if not isinstance(g, dict) or not isinstance(g.get("bones"), list):
            continue
        cls = _spring_class(g.get("comment"))
        for b in g["bones"]:
            if (k := _node(b, n_nodes)) is not None:
                out.append((k, cls, f"vrm0 spring {g.get('comment') or ''}".rstrip()))
    springs = ext.get("VRMC_springBone").get("springs") if isinstance(ext.get("VRMC_springBone"), dict) else None
    for s in springs if isinstance(springs, list) else []:
        if not isinstance(s, dict) or not isinstance(s.get("joints"), list):
            continue
        cls = _spring_class(s.get("name"))
        for j in s["joints"]:
            if isinstance(j, dict) and (k := _node(j.get("node"), n_nodes)) is not None:
                out.append((k, cls, f"vrm1 spring {s.get('name') or ''}".rstrip()))
    return out
