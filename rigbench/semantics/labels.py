"""Per-joint semantic classes and groups: the ``Labeler`` interface and the rule-based labeler.

``RuleLabeler`` reads bone names first (``names.normalize_name``, then the
alias tables of ``manifests/aliases``, then keyword rules for hair, skirt,
sleeve, cape, ribbon, tail, ear, horn, wing, fin, ...), and topology plus
geometry second (``structure.structural_classes``): a name decides where it
is informative; a generic name (``Leg1``, ``arm_joint_2``) only fixes the
limb and lets the structure pick the segment; joints whose names say
nothing (``Bone.012``) hanging under a named auxiliary chain inherit its
class, the others take the structural class. Classes and groups come from
``manifests/taxonomy.json``: humanoid classes for category ``humanoid``,
tetrapod classes for every other category. A learned labeler implements
the same ``Labeler`` protocol.

A file's own map decides before names (``RuleLabeler.explain``'s ``hints``:
the VRM humanoid map and spring groups the glTF reader puts in
``RiggedAsset.label_hints``; ``label_asset`` passes them), and for humanoids
``resolve.resolve_humanoid`` lets the body plan overrule names that
contradict it (one pelvis, two arms, limbs off auxiliary parts). ``explain``
says per joint which signal decided: name, structure, file map or learned.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from ..errors import RigbenchError
from ..resources import taxonomy
from ..skeleton import RiggedAsset, Skeleton
from .names import NormalizedName, alias_table, normalize_name
from .resolve import resolve_humanoid
from .structure import structural_classes

__all__ = ["SIGNALS", "Explained", "Labeler", "RuleLabeler", "label_asset", "label_skeleton", "name_class"]


class Labeler(Protocol):
    def label(self, skeleton: Skeleton, category: str | None = None) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """(per-joint class, per-joint group), each of length J."""
        ...


def _words(*groups: str) -> frozenset[str]:
    return frozenset(w for g in groups for w in g.split())


_CONTROL = _words("ik pole ctrl control target helper roll pt locator dummy")
_ROOT = _words("root armature skeleton master center centre groove world reference origin all parent rig")
_HAIR = _words("hair ponytail pony bang bangs fringe ahoge twintail tress forelock sidelock")
_CLOTH = {
    "skirt": _words("skirt dress hem kilt loincloth pagne"),
    "sleeve": _words("sleeve cuff"),
    "cape": _words("cape cloak mantle"),
    "ribbon": _words("ribbon necktie tie string lace sash scarf"),
    "coat_tail": _words("coattail tailcoat coat"),
    "backpack": _words("backpack bag pack quiver satchel"),
}
_ACCESSORY = _words("accessory acc prop weapon sword gun shield hat helmet cap earring necklace glasses bell bust "
                    "breast jewel arme jiggle")
_ANIMAL = {"ear": _words("ear ears"), "horn": _words("horn horns"), "antler": _words("antler antlers"),
           "mane": _words("mane"), "wing": _words("wing wings"), "feather": _words("feather feathers"),
           "fin": _words("fin fins flipper"), "tentacle": _words("tentacle"), "whisker": _words("whisker whiskers"),
           "trunk": _words("trunk"), "spike": _words("spike spikes")}
_FACE = _words("eye eyes eyebrow brow lid eyelid lip lips mouth jaw teeth tooth tongue cheek nose chin face eyelash "
               "forehead temple pupil beak")
_FINGERS = {"thumb": "thumb", "index": "index", "pointer": "index", "middle": "middle", "ring": "ring",
            "pinky": "pinky", "pinkie": "pinky", "little": "pinky"}
_HIND = _words("back hind rear")
_GENERIC = _words("leg legs arm arms finger fingers limb joint bone")
_FRONT = _words("front fore")

# Classes a generic name ("Leg", "arm_2", "Finger") may be refined to by the structure.
FAMILIES = (
    frozenset({"shoulder", "upper_arm", "lower_arm", "hand"}),
    frozenset({"upper_leg", "lower_leg", "foot", "toe"}),
    frozenset({"thumb", "index", "middle", "ring", "pinky"}),
    frozenset({"root", "pelvis", "spine", "chest"}),
    frozenset({"neck", "head"}),
    frozenset({"front_shoulder", "front_upper_leg", "front_lower_leg", "front_foot", "front_toe",
               "hind_upper_leg", "hind_lower_leg", "hind_foot", "hind_toe"}),
)


# Weapons, vehicles and other props (tetrapod taxonomy): the rigid main chain vs parts hanging off it.
_PROP_MAIN = _words("blade limb body trunk rope arm spine chassis hull shaft handle frame mast stem")
_PROP_PART = _words("wheel track suspension door turret barrel steering guard string link branch cable gripper "
                    "edge axe hinge flap leaf chain tread rotor propeller antenna hatch")


def _prop_class(n: NormalizedName) -> tuple[str | None, bool]:
    w = frozenset(n.words)
    if not w:
        return None, False
    if w <= _ROOT or (w & _ROOT and not (w & (_PROP_PART | _CONTROL | _PROP_MAIN))):
        return "root", True
    if w & _PROP_PART or w & _CONTROL:
        return "accessory", True
    if w & _PROP_MAIN:
        return "spine", True
    return None, False


def _humanoid_body(w: frozenset[str], n: NormalizedName) -> tuple[str | None, bool]:
    """Humanoid main-body class from words: (class, specific); None when nothing matched."""
    if n.words[-1] in ("hand", "palm"):  # MiddleHand, a metacarpal: the hand, not the middle finger
        return "hand", True
    for word, cls in _FINGERS.items():
        if word in w and (n.side or w & {"finger", "fingers", "hand", "f"} or word in ("thumb", "pinky", "index")):
            return cls, True
    if w & {"finger", "fingers", "digit"}:
        return "index", False
    if w & {"hand", "wrist", "palm", "fist", "paw", "metacarpal", "carpal"} or ("main" in w and n.side):
        return "hand", True
    if w & {"toe", "toes", "ball", "toebase"}:
        return "toe", True
    if w & {"foot", "feet", "ankle", "heel", "pied"}:
        return "foot", True
    if "shoulders" in w and not n.side:  # "Shoulders": the body between them, not one shoulder
        return "spine", True
    if w & {"shoulder", "clavicle", "collar", "shldr", "collarbone", "scapula"}:
        return "shoulder", True
    if w & {"forearm", "elbow"} or ("arm" in w and w & {"fore", "lower", "low"}):
        return "lower_arm", True
    if "arm" in w or "bras" in w:
        return "upper_arm", bool(w & {"upper", "up"})
    if w & {"shin", "calf", "knee", "horselink", "tibia"} or ("leg" in w and w & {"lower", "low", "down"}):
        return "lower_leg", True
    if w & {"thigh", "femur", "upleg", "jambe"} or ("leg" in w and w & {"upper", "up"}) or ("hip" in w and n.side):
        return "upper_leg", True
    if "leg" in w:
        return "lower_leg", False
    if w & {"pelvis", "hips", "pelvic", "waist", "bassin"} or (w >= {"lower", "body"}):
        return "pelvis", True
    if w & {"spine", "chest", "abdomen", "belly", "stomach", "thorax", "upchest"} or w >= {"upper", "body"}:
        return "spine", True
    if w & {"body", "back", "hip", "trunk", "torso", "torse"}:  # the root, pelvis or spine, as the shape says
        return "spine", False
    if "neck" in w:
        return "neck", True
    if w & {"head", "skull", "headtop", "tete"}:
        return "head", True
    return None, False


_TO_TETRAPOD = {"shoulder": "front_shoulder", "upper_arm": "front_upper_leg", "lower_arm": "front_lower_leg",
                "hand": "front_foot", "upper_leg": "hind_upper_leg", "lower_leg": "hind_lower_leg",
                "foot": "hind_foot", "toe": "hind_toe"}


def name_class(n: NormalizedName, kind: str) -> tuple[str | None, bool]:
    """Class of one normalised name in taxonomy ``kind`` ("humanoid"/"tetrapod"): (class, specific).

    ``specific`` is False for generic names the structure may refine within
    their family (``FAMILIES``); (None, False) when the name says nothing.
    """
    w = frozenset(n.words)
    if not w:
        return None, False
    if w & _CONTROL:
        return "accessory", True
    if w <= _ROOT:
        return "root", True
    if w & _ROOT:
        # Exporters add "Armature", "Root", "Rig" to names (pelvis_Armature, RobotArmature): such a
        # word decides only when the rest of the name says nothing.
        core = tuple(x for x in n.words if x not in _ROOT)
        cls, specific = name_class(dataclasses.replace(n, words=core), kind)
        return (cls, specific) if cls is not None else ("root", True)
    hum = kind == "humanoid"
    if w & _HAIR or (w >= {"pony", "tail"}):
        return ("hair" if hum else "mane"), True
    if w & {"braid", "plait"}:
        return ("braid" if hum else "hair"), True
    for cls, words in _CLOTH.items():
        if w & words and (hum or "mantle" not in w):
            return (cls if hum else "accessory"), True
    if "tops" in w:
        return ("sleeve" if hum and "arm" in w else "skirt" if hum else "accessory"), True
    if w & _ACCESSORY:
        return "accessory", True
    for cls, words in _ANIMAL.items():  # before "tail": a TailFin is a fin, a TailFeather a feather
        if w & words:
            return (("hair" if cls == "mane" else "face" if cls == "whisker" else "accessory") if hum else cls), True
    if "tail" in w:
        return "tail", True
    if w & _FACE:
        if hum:
            return "face", True
        return ("tongue" if "tongue" in w else "jaw" if w & _words("jaw mouth chin beak lip teeth") else "head"), True
    if hum:
        alias, _ = alias_table().lookup(n)
        if alias is not None:
            # A specific name, numbered or not (f_pinky.003, Little4), decides; a generic one
            # only fixes the limb: Mixamo's "Leg" is the shin, OpenUSD's "LLeg" the thigh.
            # "LowerArm", "ForeArm", "UpLeg" name their segment whatever side they are on.
            return alias, not (w <= _GENERIC)
    cls, specific = _humanoid_body(w, n)
    if cls is None or hum:
        return cls, specific
    if cls in ("thumb", "index", "middle", "ring", "pinky"):
        return ("hind_toe" if w & _HIND else "front_toe"), False
    if cls == "spine" and w & {"chest", "thorax", "shoulders"}:
        return "chest", True
    if cls in _TO_TETRAPOD:
        if cls == "shoulder" and w & {"shoulders"}:
            return "chest", True
        front = (bool(w & _FRONT) and "forearm" not in w) or cls in ("shoulder", "upper_arm", "lower_arm", "hand")
        if w & _HIND and not (w & _FRONT):
            front = False
        tet = _TO_TETRAPOD[cls]
        tet = tet.replace("hind_", "front_") if front else tet.replace("front_", "hind_")
        if tet == "hind_shoulder":
            tet = "hind_upper_leg"
        return tet, specific
    return cls, specific


# A limb segment -> the segment after it: where a named bone's end joint sits.
_NEXT = {"shoulder": "upper_arm", "upper_arm": "lower_arm", "lower_arm": "hand", "upper_leg": "lower_leg",
         "lower_leg": "foot", "foot": "toe", "front_upper_leg": "front_lower_leg", "front_lower_leg": "front_foot",
         "hind_upper_leg": "hind_lower_leg", "hind_lower_leg": "hind_foot", "hind_foot": "hind_toe",
         "front_foot": "front_toe"}


_END_NEXT = frozenset({"lower_leg", "foot", "lower_arm", "front_lower_leg", "front_foot", "hind_lower_leg",
                       "hind_foot"})
_COPY = re.compile(r"^(.*)\.\d{3}((?:[._ ]end)?)$", re.I)


def _control_copies(skeleton: Skeleton) -> set[int]:
    """Joints named like another joint plus Blender's duplicate suffix (``pied.001`` beside ``pied``)
    that hang straight off the root while their twin hangs in the body: copies made for IK
    targets and poles, not body parts. (Rigify's ``spine.001`` continues ``spine``'s chain, and
    a duplicated leg reused as an arm hangs off the body: neither is a copy.)"""
    index = {name: k for k, name in enumerate(skeleton.names)}
    par = skeleton.parents.tolist()

    def above(a: int, b: int) -> bool:  # a is an ancestor of b (or b itself)
        while b >= 0 and b != a:
            b = par[b]
        return b == a

    out: set[int] = set()
    for k, name in enumerate(skeleton.names):
        m = _COPY.match(name)
        twin = index.get(m.group(1) + m.group(2)) if m else None
        if twin is not None and par[k] == 0 and par[twin] != 0 and not above(twin, k) and not above(k, twin):
            out.add(k)
    for k in range(1, len(par)):  # the copies' end joints
        if par[k] in out:
            out.add(k)
    return out


def _same_family(a: str, b: str) -> bool:
    return any(a in f and b in f for f in FAMILIES)


SIGNALS = ("name", "structure", "file map", "learned")  # what decided a joint's class (``RuleLabeler.explain``)


@dataclass(frozen=True)
class Explained:
    """Per-joint classes, groups and the signal that decided each (one of ``SIGNALS``).

    details: per joint, where the signal came from: the file map's source
    ("vrm0 humanoid", "vrm1 spring hair"), the rule that overrode a name
    ("structure: one pelvis"), or "".
    """

    category: str
    classes: tuple[str, ...]
    groups: tuple[str, ...]
    signals: tuple[str, ...]
    details: tuple[str, ...]


@dataclass(frozen=True)
class RuleLabeler:
    """Names + topology labeler (module doc). ``use_names=False`` ignores names entirely.

    ``fallback``: a labeler (the learned one) used instead of the rules for skeletons
    whose names say nothing and whose file carries no map; None: the rules always.
    """

    use_names: bool = True
    fallback: Labeler | None = None

    def label(self, skeleton: Skeleton, category: str | None = None,
              hints: Sequence[tuple[str, str, str]] = ()) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """(J class names, J group names); ``category`` None: ``infer_category`` picks it.

        hints: (joint name, class, source) triples a file states (``RiggedAsset.label_hints``).
        """
        out = self.explain(skeleton, category, hints)
        return out.classes, out.groups

    def explain(self, skeleton: Skeleton, category: str | None = None,
                hints: Sequence[tuple[str, str, str]] = ()) -> Explained:
        """Classes, groups and per joint the deciding signal (``Explained``)."""
        from .categories import CATEGORIES, infer_category

        if category is None:
            category = infer_category(skeleton)[0]
        elif category not in CATEGORIES:
            raise RigbenchError(f"unknown category {category!r} (expected one of {', '.join(CATEGORIES)})")
        kind = "humanoid" if category == "humanoid" else "tetrapod"
        classes = taxonomy()[kind]["classes"]
        n_j = skeleton.n_joints
        by_name = {name: (cls, src) for name, cls, src in hints if cls in classes or cls == "auxiliary"}
        named = [normalize_name(skeleton.names[k]) for k in range(n_j)] if self.use_names else []
        prop = category in ("weapon", "vehicle", "other")
        from_names = [(_prop_class(n) if prop else name_class(n, kind)) for n in named] or [(None, False)] * n_j
        if self.fallback is not None and not by_name and all(c is None for c, _ in from_names):
            cls_l, grp_l = self.fallback.label(skeleton, category)
            return Explained(category, tuple(cls_l), tuple(grp_l), ("learned",) * n_j, ("",) * n_j)
        structural = structural_classes(skeleton.joints, skeleton.parents, category)
        from_name_end = [n.is_end for n in named] or [False] * n_j
        skeleton_children = [0] * n_j
        for q in skeleton.parents[1:].tolist():
            skeleton_children[q] += 1
        copies = _control_copies(skeleton) if self.use_names else set()
        out: list[str] = []
        signal: list[str] = []
        detail: list[str] = []
        from_name: list[bool] = []
        for k in range(n_j):
            s = structural[k]
            p = int(skeleton.parents[k])
            hint = by_name.get(skeleton.names[k])
            if hint is not None:
                cls = hint[0]
                if cls == "auxiliary":  # a spring chain the file does not name: an auxiliary class by shape
                    cls = s if classes[s] != "main" else "accessory"
                out.append(cls)
                signal.append("file map")
                detail.append(hint[1])
                from_name.append(True)
                continue
            cls, specific = from_names[k]
            if cls is not None and cls not in classes:
                cls = None
            if cls is None:
                inherited = out[p] if p >= 0 and from_name[p] and classes[out[p]] != "main" else None
                out.append(inherited or s)
                from_name.append(inherited is not None)
                signal.append(signal[p] if inherited else "structure")
                detail.append("hangs off " + skeleton.names[p] if inherited else "")
                continue
            if from_name_end[k] and cls in _END_NEXT and not skeleton_children[k]:
                cls, specific = _NEXT[cls], True  # Foot_end sits at the toes, LowerLeg_end at the ankle
            if cls == "upper_arm" and not specific and s == "shoulder":
                specific = True  # a generic "arm" bone leaving the body is the arm, not a clavicle
            if cls in classes and classes[cls] == "main" and k in copies:
                cls, specific = "accessory", True  # "Foot.001" beside "Foot" elsewhere: a control copy
            if not specific and _same_family(cls, s):
                cls = s
                signal.append("structure")
                detail.append("generic name, segment by shape")
            else:
                signal.append("name")
                detail.append("")
            out.append(cls)
            from_name.append(True)
        if kind == "humanoid":
            resolve_humanoid(skeleton, out, signal, detail, structural)
        return Explained(category, tuple(out), tuple(classes[c] for c in out), tuple(signal), tuple(detail))


def label_skeleton(skeleton: Skeleton, category: str | None = None) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """``RuleLabeler().label(skeleton, category)``: (per-joint class, per-joint group)."""
    return RuleLabeler().label(skeleton, category)


def label_asset(asset: RiggedAsset, category: str | None = None, labeler: Labeler | None = None) -> Explained:
    """Label one loaded asset with its file's own map (``asset.label_hints``) where it has one.

    ``category`` None: the asset's, else inferred. A labeler other than ``RuleLabeler``
    (the learned one) labels every joint itself: signal "learned".
    """
    from .categories import infer_category

    sk = asset.skeleton
    category = category or asset.category or infer_category(sk)[0]
    if labeler is None or isinstance(labeler, RuleLabeler):
        return (labeler or RuleLabeler()).explain(sk, category, asset.label_hints)
    cls, grp = labeler.label(sk, category)
    return Explained(category, tuple(cls), tuple(grp), ("learned",) * sk.n_joints, ("",) * sk.n_joints)
