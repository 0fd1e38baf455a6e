"""Asset categories: a user's mapping file, or inference from names and skeleton shape.

docs/filters.md: humanoid, tetrapod, bird, aquatic, weapon, vehicle,
other. ``load_mapping`` reads a CSV or Parquet file mapping a path or asset
id to a category; ``infer_category`` guesses one from the joint names
(``rigbench.semantics.names``: the alias tables and keyword words) and
the skeleton's shape (``rigbench.semantics.structure.body_plan``), with a
confidence in [0, 1]. Deterministic: the same skeleton always gives the
same answer.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import RigbenchError
from ..skeleton import Skeleton

__all__ = ["CATEGORIES", "LOW_CONFIDENCE", "CategoryGuess", "explain_category", "infer_category", "load_mapping"]

CATEGORIES = ("humanoid", "tetrapod", "bird", "aquatic", "weapon", "vehicle", "other")


def load_mapping(path: str | Path) -> dict[str, str]:
    """{path or asset id: category} from a CSV (header row) or Parquet file.

    Columns: ``path`` or ``asset_id`` (either or both), and ``category``.
    Unknown category values, a missing column or an unreadable file raise a
    one-line ``RigbenchError`` naming the file.
    """
    path = Path(path)
    if not path.is_file():
        raise RigbenchError(f"{path}: category mapping file not found")
    try:
        if path.suffix.lower() in (".parquet", ".pq"):
            import pyarrow.parquet as pq

            table = pq.read_table(path)
            columns = {name: [None if v is None else str(v) for v in table.column(name).to_pylist()]
                       for name in table.column_names}
        else:
            with path.open(encoding="utf-8-sig", newline="") as f:
                rows = list(csv.DictReader(f))
            names = list(rows[0].keys()) if rows else []
            columns = {name: [(r.get(name) or "").strip() or None for r in rows] for name in names}
    except (OSError, UnicodeDecodeError, csv.Error, ValueError) as err:
        raise RigbenchError(f"{path}: cannot read category mapping ({type(err).__name__}: {err})") from err
    except Exception as err:  # pyarrow's errors (ArrowInvalid ...) share no base we can import lazily
        raise RigbenchError(f"{path}: cannot read category mapping ({type(err).__name__})") from err
    keys = [c for c in ("path", "asset_id") if c in columns]
    if "category" not in columns or not keys:
        raise RigbenchError(f"{path}: category mapping needs a 'category' column and a 'path' or 'asset_id' column, "
                            f"got {sorted(columns)}")
    mapping: dict[str, str] = {}
    for i, category in enumerate(columns["category"]):
        value = (category or "").strip().lower()
        if value not in CATEGORIES:
            raise RigbenchError(f"{path}: unknown category {category!r} in row {i + 1} "
                                f"(expected one of {', '.join(CATEGORIES)})")
        for key in keys:
            if columns[key][i]:
                mapping[columns[key][i].strip()] = value
    return mapping


def _w(text: str) -> frozenset[str]:
    return frozenset(text.split())


# Spine, neck and head words are left out: every vertebrate has them.
_ARM = _w("arm forearm elbow hand wrist finger fingers thumb index pinky clavicle shldr palm fist")
_HUMAN = _ARM | _w("thigh calf shin knee upleg toebase hips pelvis bras jambe pied bassin torse")
_QUAD = _w("front back hind rear")
_LIMB = _w("leg legs foot feet paw hoof shoulder hip upleg thigh shin calf toe toes knee hock ankle")
_AQUA = _w("fin fins flipper tentacle tentacles mantle")
_BIRD = _w("wing wings feather feathers beak")
_WEAPON = _w("blade sword hilt handle guard barrel trigger magazine bow axe hammer spear staff gun pommel link string")
_OTHER = _w("rope branch cable gripper leaf stem vine plant")
_LEG_CHAIN = _w("leg legs thigh shin calf knee upleg")
_LEG = _LEG_CHAIN | _w("foot feet")
_VEHICLE = _w("wheel wheels track tire tyre turret door axle chassis suspension propeller rotor car tank hatch")


_SHARED = frozenset({None, "root", "accessory", "spine", "neck", "head", "face", "tail", "hair"})


@lru_cache(maxsize=1 << 16)  # rigs repeat names ("mixamorig:Hips") across assets
def _name_vote(name: str) -> tuple[str | None, bool]:
    """(category this joint name votes for or None, whether it names an arm part)."""
    from .names import alias_table, normalize_name

    n = normalize_name(name)
    w = frozenset(n.words)
    if not w:
        return None, False
    if w & _QUAD and w & _LIMB:
        return "tetrapod", False
    if w & _AQUA:
        return "aquatic", False
    if w & _BIRD:
        return "bird", False
    if w & _WEAPON:
        return "weapon", False
    if w & _VEHICLE:
        return "vehicle", False
    if w & _OTHER:
        return "other", False
    if w & _HUMAN or ("main" in w and n.side):
        return "humanoid", bool(w & _ARM)
    cls, found = alias_table().lookup(n)
    if found and cls not in _SHARED:
        return "humanoid", bool(w & _ARM)
    return None, False


def _name_votes(skeleton: Skeleton) -> dict[str, float]:
    votes = dict.fromkeys(CATEGORIES, 0.0)
    arms = 0
    for name in skeleton.names:
        category, arm = _name_vote(name)
        if category is not None:
            votes[category] += 1
            arms += arm
    votes["arms"] = arms
    return votes


def _biped(joints: np.ndarray, parents: np.ndarray) -> bool:
    """``body_plan(joints, parents)["biped"]`` without the features it does not need:
    half its cost, paid for every name-decided humanoid."""
    from .structure import is_biped
    from .tree import Tree, lateral_axes, symmetry_axis

    joints = np.asarray(joints, dtype=np.float64)
    return is_biped(joints, Tree(joints, np.asarray(parents)), *lateral_axes(joints, True, symmetry_axis(joints)))


def _n_legs(joints: np.ndarray, parents: np.ndarray) -> int:
    """``body_plan(joints, parents)["legs"]`` alone (a tenth of its cost)."""
    from .tree import Tree, ground_legs

    return len(ground_legs(Tree(np.asarray(joints, dtype=np.float64), np.asarray(parents))))


def _walker(skeleton: Skeleton) -> bool:
    """Two side-named leg chains (``Leg1.L`` ... ``Foot.R``), no front/back legs, no arms, wings or fins.

    A two-legged robot or creature named so: a biped walker, which the
    ground-leg shape test misses when its feet are splayed or its body hangs
    low.
    """
    from .names import normalize_name

    legs = [False] * skeleton.n_joints
    sides: dict[str, int] = {}
    for i, name in enumerate(skeleton.names):
        n = normalize_name(name)
        w = frozenset(n.words)
        if w & (_ARM | _BIRD | _AQUA | _QUAD):
            return False
        legs[i] = bool(w & _LEG) and n.side in ("left", "right")
        p = int(skeleton.parents[i])
        # A chain starts at a leg word (feet alone are often IK targets parented to the root).
        if legs[i] and w & _LEG_CHAIN and not (p >= 0 and legs[p]):
            sides[n.side] = sides.get(n.side, 0) + 1
    return sides == {"left": 1, "right": 1}


def _fish_body(joints: np.ndarray, vertices: np.ndarray | None) -> bool:
    """A swimmer's mesh: a body at least 1.5x longer than tall and than wide, the joints running along it.

    (V, 3) vertices and (J, 3) joints, Y up. Horizontal extents are taken
    along the mesh's principal horizontal axes, so the facing does not
    matter; the joints must spread further along the body than up it (a
    vertical test chain in a tube is not a fish).
    """
    if vertices is None or len(vertices) < 4:
        return False
    v = np.asarray(vertices, np.float64)
    flat = v[:, [0, 2]] - v[:, [0, 2]].mean(axis=0)
    _, vecs = np.linalg.eigh(flat.T @ flat)
    along, across = vecs[:, 1], vecs[:, 0]
    length, width = np.ptp(flat @ along), np.ptp(flat @ across)
    height = np.ptp(v[:, 1])
    if not (length >= 1.5 * height and length >= 1.5 * width and height > 0):
        return False
    j = np.asarray(joints, np.float64)
    return bool(np.ptp(j[:, [0, 2]] @ along) > np.ptp(j[:, 1]))


def _from_skeleton(skeleton: Skeleton, vertices: np.ndarray | None = None) -> tuple[str, float, str]:
    """(category, confidence, the signal that decided) from joint names, skeleton shape and mesh shape."""
    from .structure import body_plan

    n = skeleton.n_joints
    votes = _name_votes(skeleton)
    if n < 5:
        # A lone arm or a 4-bone sausage is no character (and the min-joints filter drops it).
        return "other", 0.5, f"{n} joints"
    arms = votes.pop("arms")
    best = max(CATEGORIES, key=lambda c: (votes[c], -CATEGORIES.index(c)))
    total = sum(votes.values())
    if votes["bird"] >= 2 and arms == 0 and votes["aquatic"] < votes["bird"]:
        # Wings and no arms make a bird (or a bat) even when its legs are named like a humanoid's.
        return "bird", round(min(1.0, 0.6 + 0.3 * votes["bird"] / total), 3), \
            f"joint names: {votes['bird']:g} wing/beak names, no arms"
    if votes[best] >= max(2.0, 0.2 * n):
        share = votes[best] / total
        agree = False
        # The shape (the costliest step) only where it changes the answer,
        # and only the feature that does.
        if best == "humanoid":
            biped = _biped(skeleton.joints, skeleton.parents)
            if votes["aquatic"] >= 2 and not biped:
                return "aquatic", 0.6, f"joint names: {votes['aquatic']:g} fin names, not a biped"
            agree = biped
        elif best == "tetrapod":
            agree = _n_legs(skeleton.joints, skeleton.parents) >= 4
        signal = f"joint names: {votes[best]:g} of {n} vote {best}" + ("; shape agrees" if agree else "")
        return best, round(min(1.0, 0.55 + 0.3 * share + (0.15 if agree else 0.0)), 3), signal
    if _walker(skeleton):
        return "humanoid", 0.5, "joint names: one left and one right leg chain, no arms"
    plan = body_plan(skeleton.joints, skeleton.parents)
    if plan["legs"] <= 1 and plan["wide"] == 0 and _fish_body(skeleton.joints, vertices):
        return "aquatic", 0.45, "mesh: a long, low body with the joints along it, no legs"
    if plan["branching"] == 0:
        return "other", 0.5, "shape: an unbranched chain"
    if plan["biped"]:
        return "humanoid", 0.6, "shape: biped"
    if plan["fan"] == 1 and plan["legs"] >= 6:
        return "aquatic", 0.45, "shape: chains fanning out, 6+ ground legs"
    if plan["fan"] == -1:
        return "other", 0.35, "shape: chains hanging side by side"
    if plan["legs"] >= 4:
        return "tetrapod", 0.6, f"shape: {plan['legs']} ground legs"
    if plan["wide"] >= 2:
        if plan["legs"] >= 2:
            return "bird", 0.45, "shape: wide side chains, 2+ legs"
        return "aquatic", 0.4, "shape: wide side chains, no legs"
    if plan["legs"] >= 2:
        return "tetrapod", 0.35, f"shape: {plan['legs']} ground legs"
    return "other", 0.3, "shape: no telling feature"


@dataclass(frozen=True)
class CategoryGuess:
    """An inferred category with its confidence in [0, 1] and the signals that decided it."""

    category: str
    confidence: float
    signals: tuple[str, ...]


# Below this an inferred category is listed for review in the curation report.
LOW_CONFIDENCE = 0.6


def _name_category(hits: list, skeleton_category: str) -> tuple[str, list] | None:
    """(category, deciding hits) from the asset's names: the file's own name first, else the nearest folder.

    Within one name, several categories can hit ("Character_Gun", "BlackLionFish"): the
    skeleton's category wins when it is one of them, else the last word (English compounds
    put the head noun last: a lion fish is a fish).
    """
    for rank in sorted({h.rank for h in hits}):
        at = [h for h in hits if h.rank == rank]
        cats = [h.category for h in at]
        cat = skeleton_category if skeleton_category in cats else cats[-1]
        return cat, [h for h in at if h.category == cat]
    return None


def explain_category(skeleton: Skeleton, names: Sequence[str] = (),
                     vertices: np.ndarray | None = None) -> CategoryGuess:
    """The category of a skeleton and the asset's own names, with confidence and deciding signals.

    ``names``: the asset's names, its own first (file stem, then folders
    nearest first: ``lexicon.source_names``); ``vertices``: (V, 3) mesh in
    the same frame (Y up), for the mesh-shape test. Joint names, skeleton
    shape and mesh shape give a first guess (``_from_skeleton``); a lexicon word in the
    file's own name then decides (it is the author's label for the asset),
    one in a folder name only when the skeleton's guess is weak (below
    0.6). Agreement raises the confidence.
    """
    from .lexicon import name_hits

    cat, conf, signal = _from_skeleton(skeleton, vertices)
    if skeleton.n_joints < 5:
        return CategoryGuess(cat, conf, (signal,))
    found = _name_category(name_hits(names), cat) if names else None
    if found is None:
        return CategoryGuess(cat, conf, (signal,))
    named, hits = found
    rank = hits[0].rank
    said = f"{'file' if rank == 0 else 'folder'} name {hits[0].name!r}: " + ", ".join(
        sorted({h.word for h in hits})) + f" -> {named}"
    if named == cat:
        return CategoryGuess(cat, round(min(1.0, conf + (0.3 if rank == 0 else 0.15)), 3), (said, signal))
    if rank == 0:
        return CategoryGuess(named, 0.7, (said, f"overrides {signal} -> {cat}"))
    if conf < LOW_CONFIDENCE:
        return CategoryGuess(named, 0.5, (said, f"overrides {signal} -> {cat}"))
    return CategoryGuess(cat, round(conf * 0.9, 3), (signal, f"disagrees: {said}"))


def infer_category(skeleton: Skeleton, names: Sequence[str] = (), vertices: np.ndarray | None = None
                   ) -> tuple[str, float]:
    """(category, confidence in [0, 1]) from joint names, skeleton shape and the asset's names.

    Names vote per joint (humanoid alias tables and limb words; front/back
    legs; fins; wings; weapon and vehicle parts). Shape: two legs and two
    arms found as for a humanoid (``biped``), the number of chains dropping
    to the ground (``legs``), paired wide side chains (``wide``). Names
    decide when at least a fifth of the joints (and two) vote for one
    category; otherwise the shape does: biped -> humanoid, >= 4 legs ->
    tetrapod, wide chains -> bird with legs, aquatic without, no branching
    -> other; a long, low mesh with no legs -> aquatic. The asset's own
    ``names`` (file, folders) then go through the lexicon
    (``explain_category``).
    """
    guess = explain_category(skeleton, names, vertices)
    return guess.category, guess.confidence
