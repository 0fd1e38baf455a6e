"""Procedural rigged, skinned assets with known ground truth, pure numpy and seeded.

``generate(n, seed)`` yields ``SynthAsset``s: a ``RiggedAsset`` in the
canonical frame (Y up, metres, bind pose) whose skeleton carries a semantic
label per joint (classes of ``manifests/taxonomy.json``) and a category,
an optional current pose, and the defect injected (if any) with the reason
code curation must report for it. Asset ``i`` of seed ``s`` depends on
``(s, i)`` only, so a run of 10 assets is the first 10 of a run of 1,000.

Categories: humanoid, tetrapod, bird, aquatic, weapon, vehicle, other. Joint
counts span 5..400 over the density bands [5, 50), [50, 150), [150, 400];
each asset first draws a band, then a joint budget inside it, and its
builder spends the budget on main bones and auxiliary chains.

Pose convention (shared with ``rigbench.formats.writing``): bind joint
world transforms are pure translations; the current pose of joint k is
``W_k = W_parent(k) @ T(joints[k] - joints[parent]) @ R_k`` with
``R_k = pose[k]`` (root: ``T(joints[0]) @ R_0``).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from ..skeleton import RiggedAsset, Skeleton, SkinWeights
from .creatures import build_aquatic, build_bird, build_tetrapod
from .defects import DEFECTS, detach_subtree, drift_leaf, duplicate_name
from .humanoid import build_humanoid
from .mesh import tube_mesh
from .props import build_other, build_small, build_vehicle, build_weapon
from .rig import HUMANOID_ONLY, STYLES, RigBuilder, name_joints

__all__ = [
    "BANDS",
    "CATEGORIES",
    "DEFECTS",
    "MAX_JOINTS",
    "SynthAsset",
    "band_of",
    "distribution",
    "generate",
    "random_pose",
    "synthesize",
]

CATEGORIES = ("humanoid", "tetrapod", "bird", "aquatic", "weapon", "vehicle", "other")
# Humanoids dominate real rig collections (Mixamo, VRoid); the rest share the remainder.
_CATEGORY_WEIGHTS = {"humanoid": 0.34, "tetrapod": 0.18, "bird": 0.1, "aquatic": 0.1, "weapon": 0.09,
                     "vehicle": 0.09, "other": 0.1}
# The paper's density levels: the docs' default joint-count bins.
BANDS = ((5, 50), (50, 150), (150, 401))
_BAND_WEIGHTS = (0.4, 0.35, 0.25)
MAX_JOINTS = 400

_BUILDERS = {"humanoid": build_humanoid, "tetrapod": build_tetrapod, "bird": build_bird,
             "aquatic": build_aquatic, "weapon": build_weapon, "vehicle": build_vehicle, "other": build_other}


@dataclass(frozen=True, eq=False)
class SynthAsset:
    """One generated asset.

    asset:  the bind-pose ``RiggedAsset`` (skeleton.labels set, category set;
            ``n_trees == 2`` for ``multiple_roots``)
    pose:   (J, 3, 3) local rotation per joint in the skeleton's order, or
            None for a file saved in bind pose
    defect: the injected defect = the reason code curation must give, or None
    name:   a file-name stem, unique within a run
    """

    asset: RiggedAsset
    pose: np.ndarray | None
    defect: str | None
    name: str


def band_of(n_joints: int) -> str:
    """The density band label of a joint count, as ``dataset.bins.bin_labels`` spells them:
    ``"5-49"``, ``"50-149"``, ``"150+"`` (``"<5"`` below)."""
    if n_joints < BANDS[0][0]:
        return "<5"
    if n_joints < BANDS[1][0]:
        return "5-49"
    return "50-149" if n_joints < BANDS[2][0] else "150+"


def random_pose(rng: np.random.Generator, n_joints: int, max_deg: float = 35.0) -> np.ndarray:
    """(J, 3, 3) rotations: a random turn of the root about Y, about half the joints bent."""
    axis = rng.normal(size=(n_joints, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = np.deg2rad(np.clip(rng.normal(0, max_deg / 2, n_joints), -max_deg, max_deg))
    angle *= rng.random(n_joints) < 0.5
    axis[0], angle[0] = (0.0, 1.0, 0.0), rng.uniform(-np.pi, np.pi)
    k = np.zeros((n_joints, 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    k -= np.swapaxes(k, 1, 2)
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)  # Rodrigues


def _asset(b: RigBuilder, rng: np.random.Generator, category: str, name: str, mesh: bool) -> RiggedAsset:
    joints = np.asarray(b.joints, float).reshape(-1, 3)
    parents = np.asarray(b.parents, np.int32)
    styles = STYLES if category == "humanoid" else tuple(s for s in STYLES if s not in HUMANOID_ONLY)
    names = name_joints(b.parts, str(rng.choice(styles)), rng)
    sides = int(rng.choice([6, 8])) if len(joints) < 150 else 6
    if mesh:
        vertices, faces, (sv, sj, sw) = tube_mesh(joints, parents, np.asarray(b.comps), np.asarray(b.radii), sides)
    else:
        vertices, faces, sv = np.zeros((0, 3)), np.zeros((0, 3), np.int32), None
    return RiggedAsset(
        asset_id=name,
        source=name,
        format="synth",
        vertices=vertices,
        faces=faces,
        skeleton=Skeleton(joints, parents, tuple(names), tuple(b.labels)),
        skin=None if sv is None else SkinWeights(sv, sj, sw),
        category=category,
    )


def synthesize(index: int, seed: int, category: str, *, band: int | None = None, defect: str | None = None,
               posed: bool = False, mesh: bool = True) -> SynthAsset:
    """Asset ``index`` of ``seed`` in ``category`` (band 0/1/2 or drawn), with ``defect`` injected.

    mesh=False skips the mesh and skin (vertices empty, skin None): the same
    skeleton, labels and pose, several times faster, for statistics (a
    ``terminal_outside_mesh`` leaf needs the mesh to drift from, so stays put).
    """
    if category not in _BUILDERS:
        raise ValueError(f"unknown category {category!r} (known: {', '.join(CATEGORIES)})")
    if defect is not None and defect not in DEFECTS:
        raise ValueError(f"unknown defect {defect!r} (known: {', '.join(DEFECTS)})")
    # Its own stream: generate() draws the category from (seed, index, 1); sharing it would tie band to category.
    rng = np.random.default_rng([seed, index, 100 + CATEGORIES.index(category)])
    if band is None:
        band = int(rng.choice(3, p=_BAND_WEIGHTS))
    lo, hi = BANDS[band]
    budget = int(rng.integers(lo, min(hi, MAX_JOINTS + 1)))
    name = f"{category}_{seed}_{index:06d}"
    if defect == "too_few_joints":
        b = build_small(rng, int(rng.integers(2, 5)))
    else:
        b = _BUILDERS[category](rng, budget)
    asset = _asset(b, rng, category, name, mesh)
    pose = random_pose(rng, asset.skeleton.n_joints) if posed else None
    if defect == "terminal_outside_mesh" and mesh:
        asset = drift_leaf(asset, rng)
    elif defect == "duplicate_joint_names":
        asset = duplicate_name(asset, rng)
    elif defect == "multiple_roots":
        asset, _ = detach_subtree(asset, rng)
        pose = None  # written as RigNet, which has no pose
    elif defect == "non_finite":
        pose = None
    return SynthAsset(asset, pose, defect, name if defect is None else f"{name}_{defect}")


def generate(n: int, seed: int, categories: Sequence[str] | None = None, defect_rate: float = 0.0, *,
             posed: float = 0.0, mesh: bool = True) -> Iterator[SynthAsset]:
    """Yield ``n`` assets of the given categories (all by default).

    defect_rate: fraction of assets with one injected defect (drawn
    uniformly from ``DEFECTS``); posed: fraction saved in a random current pose;
    mesh: False for skeletons only (see ``synthesize``).
    """
    cats = tuple(categories or CATEGORIES)
    unknown = [c for c in cats if c not in _BUILDERS]
    if unknown:
        raise ValueError(f"unknown categories {unknown} (known: {', '.join(CATEGORIES)})")
    if not (0.0 <= defect_rate <= 1.0 and 0.0 <= posed <= 1.0):
        raise ValueError(f"defect_rate and posed are fractions in [0, 1], got {defect_rate}, {posed}")
    p = np.array([_CATEGORY_WEIGHTS[c] for c in cats])
    p /= p.sum()
    for i in range(n):
        rng = np.random.default_rng([seed, i, 1])
        category = cats[int(rng.choice(len(cats), p=p))]
        defect = str(rng.choice(DEFECTS)) if rng.random() < defect_rate else None
        yield synthesize(i, seed, category, defect=defect, posed=bool(rng.random() < posed), mesh=mesh)


def distribution(assets: Iterable[SynthAsset]) -> dict[str, Counter]:
    """Counts per category, per joint-count band, per semantic label and per defect."""
    out = {"category": Counter(), "band": Counter(), "label": Counter(), "defect": Counter()}
    for s in assets:
        out["category"][s.asset.category] += 1
        out["band"][band_of(s.asset.skeleton.n_joints)] += 1
        out["label"].update(s.asset.skeleton.labels or ())
        out["defect"][s.defect or "clean"] += 1
    return out
