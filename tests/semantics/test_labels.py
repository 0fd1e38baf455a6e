"""The rule-based labeler: names per convention, names hidden, creatures, props, robustness."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigbench.errors import RigbenchError
from rigbench.resources import taxonomy
from rigbench.semantics.labels import Labeler, RuleLabeler, label_skeleton, name_class
from rigbench.semantics.names import normalize_name
from rigbench.skeleton import Skeleton
from tests.semantics.humanoid_fixture import NAMERS, build_humanoid

HUMANOID = taxonomy()["humanoid"]["classes"]
TETRAPOD = taxonomy()["tetrapod"]["classes"]


@pytest.mark.parametrize("convention", sorted(NAMERS))
@pytest.mark.parametrize("extras", [False, True])
def test_humanoid_per_convention(convention, extras):
    skeleton, expected = build_humanoid(convention, extras)
    classes, groups = label_skeleton(skeleton, "humanoid")
    assert list(classes) == expected
    assert list(groups) == [HUMANOID[c] for c in expected]


@pytest.mark.parametrize("extras", [False, True])
def test_humanoid_with_names_hidden(extras):
    # Bone.001-style names: topology and geometry alone give every class.
    skeleton, expected = build_humanoid(None, extras)
    classes, groups = RuleLabeler().label(skeleton, "humanoid")
    assert list(classes) == expected
    if extras:
        assert {groups[i] for i, c in enumerate(expected) if c == "hair"} == {"hair"}
        assert {groups[i] for i, c in enumerate(expected) if c in ("skirt", "cape")} == {"cloth"}


def test_use_names_false_ignores_names():
    named, expected = build_humanoid("mixamo", True)
    # Shuffle the meaning of the names: a names-blind labeler must not care.
    liar = Skeleton(named.joints, named.parents, tuple(reversed(named.names)))
    assert list(RuleLabeler(use_names=False).label(liar, "humanoid")[0]) == expected
    assert list(RuleLabeler().label(liar, "humanoid")[0]) != expected


def test_unnamed_children_inherit_a_named_auxiliary_chain():
    skeleton, _expected = build_humanoid("vrm", True)
    classes, _ = label_skeleton(skeleton, "humanoid")
    hair = next(i for i, n in enumerate(skeleton.names) if n == "Hair_01")
    below = [k for k in range(skeleton.n_joints) if skeleton.parents[k] == hair]
    assert below and skeleton.names[below[0]].startswith("Bone.")
    assert classes[below[0]] == "hair"


def test_unknown_category_is_a_clear_error():
    skeleton, _ = build_humanoid("mixamo")
    with pytest.raises(RigbenchError, match="unknown category 'dragon'"):
        label_skeleton(skeleton, "dragon")


def test_rule_labeler_implements_the_protocol():
    def run(labeler: Labeler, skeleton: Skeleton) -> tuple[tuple[str, ...], tuple[str, ...]]:
        return labeler.label(skeleton)

    skeleton, expected = build_humanoid("unreal")
    classes, groups = run(RuleLabeler(), skeleton)  # category inferred: humanoid
    assert list(classes) == expected and len(groups) == skeleton.n_joints


def _quadruped(named: bool) -> tuple[Skeleton, list[str]]:
    """A dog-like tetrapod facing +Z: pelvis root, spine, neck, head with jaw and ears, four legs, tail."""
    rows = [("Pelvis", None, (0, 0.6, -0.5), "pelvis"), ("Spine1", "Pelvis", (0, 0.62, -0.15), "spine"),
            ("Spine2", "Spine1", (0, 0.63, 0.2), "spine"), ("Chest", "Spine2", (0, 0.64, 0.45), "chest"),
            ("Neck", "Chest", (0, 0.8, 0.6), "neck"), ("Head", "Neck", (0, 0.95, 0.72), "head"),
            ("HeadEnd", "Head", (0, 0.95, 0.95), "head"), ("Jaw", "Head", (0, 0.88, 0.8), "jaw"),
            ("JawEnd", "Jaw", (0, 0.87, 0.93), "jaw")]
    for s, sx in (("L", 1), ("R", -1)):
        rows += [(f"Ear.{s}", "Head", (sx * 0.06, 1.03, 0.7), "ear"),
                 (f"EarTip.{s}", f"Ear.{s}", (sx * 0.08, 1.1, 0.69), "ear"),
                 (f"FrontShoulder.{s}", "Chest", (sx * 0.1, 0.6, 0.45), "front_shoulder"),
                 (f"FrontThigh.{s}", f"FrontShoulder.{s}", (sx * 0.12, 0.5, 0.45), "front_upper_leg"),
                 (f"FrontShin.{s}", f"FrontThigh.{s}", (sx * 0.12, 0.28, 0.42), "front_lower_leg"),
                 (f"FrontFoot.{s}", f"FrontShin.{s}", (sx * 0.12, 0.06, 0.45), "front_foot"),
                 (f"FrontToe.{s}", f"FrontFoot.{s}", (sx * 0.12, 0.0, 0.5), "front_toe"),
                 (f"HindThigh.{s}", "Pelvis", (sx * 0.12, 0.55, -0.5), "hind_upper_leg"),
                 (f"HindShin.{s}", f"HindThigh.{s}", (sx * 0.12, 0.3, -0.45), "hind_lower_leg"),
                 (f"HindFoot.{s}", f"HindShin.{s}", (sx * 0.12, 0.06, -0.52), "hind_foot"),
                 (f"HindToe.{s}", f"HindFoot.{s}", (sx * 0.12, 0.0, -0.47), "hind_toe")]
    rows += [("Tail1", "Pelvis", (0, 0.62, -0.7), "tail"), ("Tail2", "Tail1", (0, 0.6, -0.9), "tail"),
             ("Tail3", "Tail2", (0, 0.55, -1.1), "tail")]
    index = {r[0]: i for i, r in enumerate(rows)}
    parents = [-1 if r[1] is None else index[r[1]] for r in rows]
    names = [r[0] if named else f"Bone.{i:03d}" for i, r in enumerate(rows)]
    return Skeleton(np.array([r[2] for r in rows], float), np.array(parents, np.int32), tuple(names)), \
        [r[3] for r in rows]


def test_tetrapod_with_names():
    skeleton, expected = _quadruped(True)
    classes, groups = label_skeleton(skeleton, "tetrapod")
    assert list(classes) == expected
    assert {g for c, g in zip(classes, groups) if c == "ear"} == {"auxiliary"}


def test_tetrapod_with_names_hidden():
    skeleton, expected = _quadruped(False)
    classes, _ = label_skeleton(skeleton, "tetrapod")
    # The front girdle is "chest" only by name; by shape it is spine (as the synth generator labels it).
    want = ["spine" if c == "chest" else c for c in expected]
    assert list(classes) == want


def test_props_by_name():
    joints = np.array([[0, 0, 0], [0, 0.5, 0], [0, 0.5, 1], [0.5, 0.3, 1], [-0.5, 0.3, 1], [0, 1.0, 0]], float)
    names = ("Root", "Body", "BodyFront", "Wheel_L", "Wheel_R", "Turret")
    skeleton = Skeleton(joints, np.array([-1, 0, 1, 1, 1, 1], np.int32), names)
    classes, groups = label_skeleton(skeleton, "vehicle")
    assert classes == ("root", "spine", "spine", "accessory", "accessory", "accessory")
    assert groups == ("main", "main", "main", "auxiliary", "auxiliary", "auxiliary")


@pytest.mark.parametrize(
    ("raw", "kind", "cls"),
    [("Hair_Front_02", "humanoid", "hair"), ("J_Sec_L_SkirtBack0_01", "humanoid", "skirt"),
     ("SleeveUpper.L", "humanoid", "sleeve"), ("Cape3", "humanoid", "cape"), ("ribbon_l_01", "humanoid", "ribbon"),
     ("Tail.005", "humanoid", "tail"), ("Tail.005", "tetrapod", "tail"), ("Ear2.L", "tetrapod", "ear"),
     ("Horn.R", "tetrapod", "horn"), ("Wing3.L", "tetrapod", "wing"), ("TopFlipper.L", "tetrapod", "fin"),
     ("TailFin1", "tetrapod", "fin"), ("FrontUpperLeg.R", "tetrapod", "front_upper_leg"),
     ("BackLowerLeg.L", "tetrapod", "hind_lower_leg"), ("IKBackLeg.L", "tetrapod", "accessory"),
     ("AnimalArmature", "tetrapod", "root"), ("MiddleHand.L", "humanoid", "hand"), ("Eyebrow.R", "humanoid", "face"),
     ("LowerMouth", "tetrapod", "jaw"), ("左スカート1", "humanoid", "skirt"), ("前髪1", "humanoid", "hair")],
)
def test_keyword_rules(raw, kind, cls):
    assert name_class(normalize_name(raw), kind)[0] == cls


def test_generic_names_only_fix_the_limb():
    assert name_class(normalize_name("Leg2.L"), "humanoid") == ("lower_leg", False)
    assert name_class(normalize_name("arm_joint_L_2"), "humanoid") == ("upper_arm", False)
    assert name_class(normalize_name("Bone.012"), "humanoid") == (None, False)


@settings(max_examples=150, deadline=None)
@given(st.integers(1, 60), st.integers(0, 2**31 - 1), st.sampled_from(
    [None, "humanoid", "tetrapod", "bird", "aquatic", "weapon", "vehicle", "other"]))
def test_random_trees_always_get_valid_labels(n, seed, category):
    rng = np.random.default_rng(seed)
    parents = np.array([-1] + [int(rng.integers(0, k)) for k in range(1, n)], np.int32)
    joints = rng.normal(size=(n, 3)) * (0.0 if seed % 7 == 0 else 1.0)  # sometimes all joints coincide
    names = tuple(str(rng.choice(["Bone", "Hair", "LeftArm", "Tail", "左腕", ""])) + str(k) for k in range(n))
    skeleton = Skeleton(joints, parents, names)
    classes, groups = RuleLabeler().label(skeleton, category)
    kind = "humanoid" if (category or "") == "humanoid" else None
    assert len(classes) == len(groups) == n
    table = HUMANOID if kind else (TETRAPOD if category else {**HUMANOID, **TETRAPOD})
    assert all(c in table for c in classes)
    assert RuleLabeler().label(skeleton, category) == (classes, groups)  # deterministic


def test_synth_accuracy_with_and_without_names():
    synth = pytest.importorskip("rigbench.synth.assets")
    named = [0, 0]
    hidden = [0, 0]
    for s in synth.generate(40, seed=11):
        sk = s.asset.skeleton
        # Braids are hair strands the generator names "Hair": no rule can tell them apart.
        keep = [i for i, g in enumerate(sk.labels) if g != "braid"]
        if not re.match(r"(Bone|joint|jnt_|bone_)[.\d]", sk.names[1]):  # skip the generator's name-less styles
            classes, _ = RuleLabeler().label(sk, s.asset.category)
            named[0] += sum(classes[i] == sk.labels[i] for i in keep)
            named[1] += len(keep)
        blind, _ = RuleLabeler(use_names=False).label(sk, s.asset.category)
        hidden[0] += sum(blind[i] == sk.labels[i] for i in keep)
        hidden[1] += len(keep)
    assert named[1] > 500 and hidden[1] > 1000
    assert named[0] / named[1] >= 0.95
    assert hidden[0] / hidden[1] >= 0.9  # topology and geometry alone
