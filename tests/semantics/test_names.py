"""Bone-name normalisation and the alias tables."""

from __future__ import annotations

import pytest

from rigbench.resources import manifest_path, taxonomy
from rigbench.semantics.names import alias_table, normalize_name, split_words

CASES = [
    # raw name, words, side, index, family, is_end
    ("mixamorig:LeftForeArm", ("fore", "arm"), "left", None, "mixamo", False),
    ("mixamorig:RightHandThumb3", ("hand", "thumb"), "right", 3, "mixamo", False),
    ("J_Bip_L_LowerArm", ("lower", "arm"), "left", None, "vroid", False),
    ("J_Bip_C_Hips", ("hips",), None, None, "vroid", False),
    ("J_Sec_Hair1_03", ("hair",), None, 3, "vroid", False),
    ("Bip01 L Forearm", ("fore", "arm"), "left", None, "biped", False),
    ("Bip01 R Finger0Nub", ("finger",), "right", 0, "biped", True),
    ("DEF-forearm.L.001", ("fore", "arm"), "left", 1, "rigify", False),
    ("ORG-f_index.02.R", ("f", "index"), "right", 2, "rigify", False),
    ("lowerarm_l", ("lower", "arm"), "left", None, None, False),
    ("thumb_01_r", ("thumb",), "right", 1, None, False),
    ("Armature|Bone.012", ("bone",), None, 12, None, False),
    ("Hips/Torso/Chest/UpChest/LShldr", ("shldr",), "left", None, None, False),
    ("Foot.L_end", ("foot",), "left", None, None, True),
    ("LeftToe_End", ("toe",), "left", None, None, True),
    ("Character1_LeftUpLeg", ("up", "leg"), "left", None, "hik", False),
    ("Slime_002:bnd_bottom", ("bnd", "bottom"), None, None, None, False),
    ("Spine2", ("spine",), None, 2, None, False),
    ("tête_end", ("tete",), None, None, None, True),
    ("bras droit", ("bras",), "right", None, None, False),
    # Japanese (MMD): side from 左/右, full-width digits folded, terms translated.
    ("左ひじ", ("elbow",), "left", None, None, False),
    ("右足首", ("ankle",), "right", None, None, False),
    ("左親指０", ("thumb",), "left", 0, None, False),
    ("右人指２", ("index",), "right", 2, None, False),
    ("上半身2", ("upper", "body"), None, 2, None, False),
    ("首", ("neck",), None, None, None, False),
    ("頭", ("head",), None, None, None, False),
    ("左足", ("thigh",), "left", None, None, False),
    ("右ひざ", ("knee",), "right", None, None, False),
    ("左つま先", ("toe",), "left", None, None, False),
    ("前髪1", ("front", "hair"), None, 1, None, False),
    ("スカート_0_3", ("skirt",), None, 3, None, False),
    ("左薬指1", ("ring", "finger"), "left", 1, None, False),
    ("右小指3", ("little", "finger"), "right", 3, None, False),
    ("左中指2", ("middle", "finger"), "left", 2, None, False),
]


@pytest.mark.parametrize(("raw", "words", "side", "index", "family", "is_end"), CASES)
def test_normalize_name(raw, words, side, index, family, is_end):
    n = normalize_name(raw)
    assert (n.words, n.side, n.index, n.family, n.is_end) == (words, side, index, family, is_end)
    assert n.raw == raw


def test_key_keeps_digits_as_written():
    # Biped: Finger0 is the thumb, Finger01 its second segment, Finger1 the index.
    assert normalize_name("Bip01 L Finger01").key == "finger01"
    assert normalize_name("Bip01 L Finger1").key == "finger1"
    assert normalize_name("UpperArm").base == normalize_name("upper_arm").base == "upperarm"


def test_split_words_compounds_and_camel_case():
    assert split_words("LeftUpperArm") == ["left", "upper", "arm"]
    assert split_words("upperarm_twist_01") == ["upper", "arm", "twist", "01"]
    assert split_words("IKFrontLeg") == ["ik", "front", "leg"]
    assert split_words("toebase") == ["toe", "base"]
    assert split_words("skeleton") == ["skeleton"]  # unknown words stay whole


def test_normalize_never_raises_on_odd_input():
    for raw in ("", " ", "___", "123", "|", ":", "左", "\u200b", "a" * 500):
        n = normalize_name(raw)
        assert isinstance(n.words, tuple)


CONVENTIONS = ("mixamo", "vrm", "unity", "unreal", "rigify", "biped", "mmd")


def test_every_convention_has_a_table_with_known_classes():
    classes = taxonomy()["humanoid"]["classes"]
    rows = alias_table().rows
    for conv in CONVENTIONS:
        assert (manifest_path("aliases") / f"{conv}.csv").is_file()
        mine = [r for r in rows if r[3] == conv]
        assert len(mine) >= 40, conv
        assert {r[1] for r in mine} <= classes.keys(), conv
        assert {r[2] for r in mine} <= {"left", "right", "center"}, conv
        # Both sides of every sided bone.
        assert sum(r[2] == "left" for r in mine) == sum(r[2] == "right" for r in mine), conv


def test_every_alias_row_reads_back_as_its_class_and_side():
    table = alias_table()
    wrong = []
    for name, cls, side, conv in table.rows:
        n = normalize_name(name)
        got, _ = table.lookup(n)
        if got != cls or (n.side or "center") != side:
            wrong.append((conv, name, cls, got, side, n.side))
    assert wrong == []


def test_convention_prefix_disambiguates():
    table = alias_table()
    # Rigify's DEF-spine is the pelvis; a bare "Spine" (Mixamo, Unity) is the spine.
    assert table.lookup(normalize_name("DEF-spine"))[0] == "pelvis"
    assert table.lookup(normalize_name("Spine"))[0] == "spine"
    assert table.lookup(normalize_name("mixamorig:Leg"))[0] == "lower_leg"  # Mixamo's Leg is the shin
    assert table.lookup(normalize_name("左足"))[0] == "upper_leg"  # MMD's 足 is the thigh
    assert table.lookup(normalize_name("Bip01 L Finger0"))[0] == "thumb"
    assert table.lookup(normalize_name("Bip01 L Finger42"))[0] == "pinky"
    assert table.lookup(normalize_name("Bone.001")) == (None, False)


@pytest.mark.parametrize("raw, cls, side", [
    ("thigh.r_Armature", "upper_leg", "right"), ("brow1.r_Armature", "face", "right"),
    ("pelvis_Armature", "pelvis", None), ("backpack_Armature", "backpack", None),
    ("Armature|DEF-forearm.L.001", "lower_arm", "left"), ("ns:mixamorig:LeftHand", "hand", "left"),
    ("mixamorig1:LeftForeArm", "lower_arm", "left"), ("J_Bip_C_Hips", "pelvis", None),
    ("J_Sec_Hair1_01", "hair", None), ("ORG-upper_arm.R", "upper_arm", "right"),
    ("Character:LowerArm.L.001", "lower_arm", "left"), ("RobotArmature", "root", None),
    ("Root_Armature", "root", None), ("lowerarm_l_Armature", "lower_arm", "left"),
])
def test_exporter_noise_leaves_the_class_and_side(raw, cls, side):
    from rigbench.semantics.labels import name_class

    n = normalize_name(raw)
    assert name_class(n, "humanoid")[0] == cls and n.side == side


def test_mixamo_numbered_prefix_keeps_its_family():
    assert normalize_name("mixamorig1:LeftForeArm").family == "mixamo"
    assert normalize_name("mixamorig:Hips").family == "mixamo"
