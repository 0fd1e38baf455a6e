"""The rule labeler on real rigs: hand labels (``real_labels.json``) and one test per error class.

Each error-class test starts from a real corpus rig and changes it as exporters and artists do
(suffixes, a backpack with a robot arm, a root named ``Bone``, a VRM map), then checks the
labels against the hand labels of the unchanged rig.
"""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest

from rigbench.formats.gltf.vrm import vrm_hints
from rigbench.formats.mmd import mmd_hints
from rigbench.formats.reading import load
from rigbench.semantics.labels import RuleLabeler, label_asset
from rigbench.skeleton import Skeleton

from .real_labels import hand_labels, score, truth

CASUAL = "quaternius-glb/modular_women/Casual.glb"
VRM = "longtail/gltf-compressed/vrm-addon__extensions_required.vrm"


def _scored(corpus, humanoid: bool) -> tuple[int, dict[str, tuple[int, int]]]:
    pairs, n = [], 0
    for path, rec in hand_labels().items():
        if (rec["category"] == "humanoid") != humanoid:
            continue
        asset = load(corpus / path)[0]
        e = label_asset(asset, rec["category"])
        pairs += [(rec["category"], p, t) for p, t in zip(e.classes, truth(rec, asset.skeleton.names), strict=True)]
        n += 1
    return n, score(pairs)


def test_humanoid_hand_labels_main_99_auxiliary_90(corpus):
    n, s = _scored(corpus, humanoid=True)
    assert n >= 32  # 25 rigs of the developer corpus and 7 of the long-tail formats (.blend, Draco)
    (main_ok, main_n), (aux_ok, aux_n) = s["main"], s["auxiliary"]
    assert main_n > 1050 and aux_n > 75
    assert main_ok / main_n >= 0.99, s
    assert aux_ok / aux_n >= 0.90, s


def test_animal_hand_labels_95(corpus):
    n, s = _scored(corpus, humanoid=False)
    assert n >= 22  # 17 of the developer corpus and 5 .blend animals
    ok, total = s["all"]
    assert total > 700 and ok / total >= 0.95, s


def _rig(corpus, path: str, rename=None) -> tuple[Skeleton, list[str]]:
    sk = load(corpus / path)[0].skeleton
    expected = truth(hand_labels()[path], sk.names)
    names = tuple(rename(n) for n in sk.names) if rename else sk.names
    return Skeleton(sk.joints, sk.parents, names), expected


@pytest.mark.parametrize("noise", [lambda n: f"{n}_Armature", lambda n: f"Armature|{n}",
                                   lambda n: f"Character:{n}", lambda n: f"DEF-{n}", lambda n: f"ORG-{n}"])
def test_exporter_suffixes_and_prefixes_do_not_change_labels(corpus, noise):
    sk, expected = _rig(corpus, CASUAL, noise)
    assert list(RuleLabeler().label(sk, "humanoid")[0]) == expected


@pytest.mark.parametrize("path", ["quaternius-glb/modular_men/Beach.glb",
                                  "quaternius-fbx/Animated_Men_Characters_-_Feb_2019/Male_LongSleeve.fbx",
                                  "quaternius-fbx/Cowboy_Pack_Patreon_Exclusive/Cowboy.fbx"])
def test_lower_arm_is_lower_arm_on_both_sides(corpus, path):
    sk, expected = _rig(corpus, path)
    classes = RuleLabeler().label(sk, "humanoid")[0]
    lower = [k for k, n in enumerate(sk.names) if n.startswith("LowerArm.")]
    assert len(lower) == 2 and [classes[k] for k in lower] == ["lower_arm", "lower_arm"]
    assert list(classes) == expected


def _with_robot_arm(sk: Skeleton, on_backpack: bool) -> tuple[Skeleton, int]:
    """The rig plus a robot arm (shoulder, upper arm, forearm, hand, two fingers) behind the chest,
    mounted on a backpack bone or straight on the chest; returns it and the first added joint."""
    chest = sk.names.index("Chest")
    joints, parents, names = list(sk.joints), list(sk.parents), list(sk.names)

    def add(name: str, parent: int, offset) -> int:
        joints.append(np.asarray(joints[parent]) + np.asarray(offset, float))
        parents.append(parent)
        names.append(name)
        return len(names) - 1

    first = len(names)
    base = add("Backpack", chest, (0.0, 0.0, -0.35)) if on_backpack else chest
    k = add("Shoulder.L.Robot" if not on_backpack else "RobotShoulder", base, (0.15, 0.2, -0.3))
    k = add("UpperArm.L.Robot" if not on_backpack else "RobotUpperArm", k, (0.25, 0.3, -0.1))
    k = add("LowerArm.L.Robot" if not on_backpack else "RobotLowerArm", k, (0.35, 0.1, 0.2))
    hand = add("Hand.L.Robot" if not on_backpack else "RobotHand", k, (0.25, 0.0, 0.1))
    add("Index1.L.Robot" if not on_backpack else "RobotIndex1", hand, (0.08, 0.0, 0.05))
    add("Thumb1.L.Robot" if not on_backpack else "RobotThumb1", hand, (0.03, 0.05, 0.06))
    return Skeleton(np.array(joints), np.array(parents), tuple(names)), first


@pytest.mark.parametrize("on_backpack", [True, False])
def test_arm_shaped_accessory_is_not_a_third_arm(corpus, on_backpack):
    sk, expected = _rig(corpus, CASUAL)
    rig, first = _with_robot_arm(sk, on_backpack)
    classes = RuleLabeler().label(rig, "humanoid")[0]
    assert list(classes[:first]) == expected  # the real arms stay arms
    added = classes[first:]
    assert set(added) == ({"backpack"} if on_backpack else {"accessory"}), added


def test_root_bone_at_the_origin_named_bone_is_the_root(corpus):
    sk, expected = _rig(corpus, CASUAL, lambda n: "Bone" if n == "Root" else n)
    assert sk.names[0] == "Bone" and abs(sk.joints[0, 1]) < 0.05  # at the origin, the legs hang off it
    classes = RuleLabeler().label(sk, "humanoid")[0]
    assert classes[0] == "root" and classes[sk.names.index("Hips")] == "pelvis"
    assert list(classes) == expected


def _rewrite_glb(data: bytes, edit) -> bytes:
    n = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + n])
    edit(doc)
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    rest = data[20 + n:]
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + rest
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def test_vrm_humanoid_map_decides_over_names(corpus, tmp_path):
    """The VRM's nodes renamed to say nothing or mislead (hand.L called "Head"): the file's
    humanoid map still labels every mapped joint, with the file map as the signal."""
    data = (corpus / VRM).read_bytes()
    misleading = {"hand.L": "Head", "hand.R": "Tail", "chest": "Hair", "foot.L": "Hand.L"}

    def rename(doc):
        for i, node in enumerate(doc["nodes"]):
            node["name"] = misleading.get(node.get("name"), f"Bone.{i:03d}")

    out = tmp_path / "renamed.vrm"
    out.write_bytes(_rewrite_glb(data, rename))
    clean = load(corpus / VRM)[0]
    expected = truth(hand_labels()[VRM], clean.skeleton.names)
    asset = load(out)[0]
    assert len(asset.label_hints) == 17 and {src for _, _, src in asset.label_hints} == {"vrm0 humanoid"}
    e = label_asset(asset, "humanoid")
    assert list(e.classes) == expected
    assert [s for s, c in zip(e.signals, e.classes) if c != "root"] == ["file map"] * 17


def test_vrm1_humanoid_and_spring_groups():
    doc = {"extensions": {
        "VRMC_vrm": {"humanoid": {"humanBones": {"hips": {"node": 1}, "leftLowerArm": {"node": 2},
                                                 "rightThumbDistal": {"node": 3}, "bogus": {"node": 4},
                                                 "head": {"node": 99}}}},
        "VRMC_springBone": {"springs": [{"name": "Hair_front", "joints": [{"node": 5}, {"node": 6}]},
                                        {"name": "Skirt", "joints": [{"node": 7}]},
                                        {"name": "", "joints": [{"node": 8}]}]}}}
    assert vrm_hints(doc, 10) == [
        (1, "pelvis", "vrm1 humanoid"), (2, "lower_arm", "vrm1 humanoid"), (3, "thumb", "vrm1 humanoid"),
        (5, "hair", "vrm1 spring Hair_front"), (6, "hair", "vrm1 spring Hair_front"),
        (7, "skirt", "vrm1 spring Skirt"), (8, "auxiliary", "vrm1 spring")]
    assert vrm_hints({"extensions": {"VRM": {"humanoid": "broken"}}}, 10) == []
    v0 = {"extensions": {"VRM": {"secondaryAnimation": {"boneGroups": [{"comment": "ribbon", "bones": [4, 50]}]}}}}
    assert vrm_hints(v0, 10) == [(4, "ribbon", "vrm0 spring ribbon")]


_MMD = {"Root": "センター", "Hips": "下半身", "Abdomen": "上半身", "Torso": "上半身2", "Neck": "首", "Head": "頭",
        "Shoulder": "肩", "UpperArm": "腕", "LowerArm": "ひじ", "Hand": "手首", "UpperLeg": "足", "LowerLeg": "ひざ",
        "Foot": "足首", "Index": "人指", "Middle": "中指", "Ring": "薬指", "Pinky": "小指", "Thumb": "親指"}


def _mmd_name(name: str) -> str:
    """A Quaternius name in MMD's standard spelling: 左/右 first, full-width digits on the left side and
    half-width on the right (both occur), the thumb counted from ０; "Chest" keeps its name (not standard)."""
    base, _, side = name.partition(".")
    digits = "".join(c for c in base if c.isdigit())
    base = base.rstrip("0123456789")
    if base not in _MMD:
        return name
    if digits and base == "Thumb":
        digits = str(int(digits) - 1)
    if side == "L":
        digits = digits.translate(str.maketrans("0123456789", "０１２３４５６７８９"))
    return ("左" if side == "L" else "右" if side == "R" else "") + _MMD[base] + digits


def test_mmd_standard_bone_names_are_a_file_map(corpus):
    """A real PMX: its センター is MMD's standard centre bone, labelled from the file's map; the
    model's own bone (新規ボーン1, "new bone 1") is not standard and left to the rules."""
    asset = load(corpus / "longtail/pmx/babylon-mmd__constraint_test.pmx")[0]
    assert asset.skeleton.names == ("センター", "新規ボーン1")
    assert asset.label_hints == (("センター", "root", "mmd standard"),)
    e = label_asset(asset)
    assert e.classes[0] == "root" and e.signals == ("file map", "structure") and e.details[0] == "mmd standard"


def test_mmd_standard_map_labels_a_humanoid(corpus):
    """A real humanoid rig renamed to MMD's standard bones labels as its hand labels say, every
    standard bone (fingers, thumbs ０-２, both digit widths) from the map; Chest by its name."""
    sk, expected = _rig(corpus, CASUAL, _mmd_name)
    assert "左人指１" in sk.names and "右人指1" in sk.names and "左親指０" in sk.names
    hints = mmd_hints(sk.names)
    e = RuleLabeler().explain(sk, "humanoid", hints)
    assert list(e.classes) == expected
    mapped = {n for n, _, _ in hints}
    assert len(mapped) == sk.n_joints - 1 - sum(n.endswith(("4.L", "4.R")) for n in sk.names)
    assert all((s == "file map") == (n in mapped) for n, s in zip(sk.names, e.signals, strict=True))
    assert e.classes[sk.names.index("Chest")] == "spine"


class _Stub:
    """A labeler that calls every joint "spine", to see when the rules hand over to a fallback."""

    def label(self, skeleton, category=None):
        return ("spine",) * skeleton.n_joints, ("main",) * skeleton.n_joints


def test_fallback_only_for_skeletons_whose_names_say_nothing(corpus):
    unnamed = load(corpus / "khronos/CesiumMan.glb")[0]  # node_<i> names
    named = load(corpus / CASUAL)[0]
    vrm = load(corpus / VRM)[0]
    rules = RuleLabeler(fallback=_Stub())
    e = label_asset(unnamed, "humanoid", rules)
    assert set(e.classes) == {"spine"} and set(e.signals) == {"learned"}
    assert "spine" not in set(label_asset(named, "humanoid", rules).classes[:1])
    assert "learned" not in label_asset(named, "humanoid", rules).signals
    assert "learned" not in label_asset(vrm, "humanoid", rules).signals
