"""Defect injection for filter tests: each defect has the reason code curation must report.

The codes are shared with the curation filters (issue 4):

- ``terminal_outside_mesh``: a leaf joint drifted out of its mesh;
- ``multiple_roots``: two bone trees, joined under ``__root__`` as loaders
  join them (``n_trees == 2``);
- ``too_few_joints``: fewer than 5 joints (built by the generator itself);
- ``non_finite``: a NaN coordinate. A ``RiggedAsset`` cannot hold one, so the
  asset stays finite and the file writer puts the NaN in (``write_defect_rignet``);
- ``duplicate_joint_names``: two joints share a name.

Not every format can carry every defect (USD joints are paths, so leaf names
never collide; the writers have no second root); ``DEFECT_FORMATS`` lists
the formats that do, in preference order (the first is the fallback when
none of the requested formats can).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ..skeleton import RiggedAsset, Skeleton, topological_order

__all__ = [
    "DEFECTS",
    "DEFECT_FORMATS",
    "detach_subtree",
    "drift_leaf",
    "duplicate_name",
    "write_defect_rignet",
]

DEFECTS = ("terminal_outside_mesh", "multiple_roots", "too_few_joints", "non_finite", "duplicate_joint_names")

_ALL = ("glb", "fbx", "usd", "rignet")
DEFECT_FORMATS: dict[str, tuple[str, ...]] = {
    "terminal_outside_mesh": _ALL,
    "too_few_joints": _ALL,
    "multiple_roots": ("rignet",),
    "non_finite": ("rignet",),
    # The RigNet loader refuses repeated names outright (invalid_skeleton), so not RigNet.
    "duplicate_joint_names": ("glb", "fbx"),
}


def drift_leaf(asset: RiggedAsset, rng: np.random.Generator) -> RiggedAsset:
    """Move one leaf joint outside the whole mesh's box by 30% of its longest side."""
    sk = asset.skeleton
    n_children = np.bincount(sk.parents[1:], minlength=sk.n_joints)
    leaves = np.flatnonzero(n_children == 0)
    leaf = int(rng.choice(leaves))
    lo, hi = asset.bbox
    center, half = (lo + hi) / 2, (hi - lo) / 2
    d = sk.joints[leaf] - center
    d = d / (np.linalg.norm(d) or 1.0)
    # Out past the box's corner along d: farther than the half-diagonal, plus a margin.
    joints = sk.joints.copy()
    joints[leaf] = center + d * (np.linalg.norm(half) + 0.3 * float((hi - lo).max()))
    return dataclasses.replace(asset, skeleton=dataclasses.replace(sk, joints=joints))


def detach_subtree(asset: RiggedAsset, rng: np.random.Generator) -> tuple[RiggedAsset, np.ndarray]:
    """Cut one subtree off its parent; the two trees hang off a synthetic ``__root__``.

    Returns the asset (``n_trees == 2``) and the (J + 1,) map from the
    new skeleton's joints to the old ones (-1 for ``__root__``).
    """
    sk = asset.skeleton
    candidates = np.flatnonzero(sk.parents > 0)
    cut = int(rng.choice(candidates if len(candidates) else np.arange(1, sk.n_joints)))
    parents = sk.parents.astype(np.int64).copy()
    parents[cut] = -1
    n = sk.n_joints
    # As the RigNet loader joins trees: a __root__ at the joints' centroid, appended.
    parents = np.append(np.where(parents < 0, n, parents), -1)
    joints = np.vstack([sk.joints, sk.joints.mean(0)])
    names = [*sk.names, "__root__"]
    labels = None if sk.labels is None else [*sk.labels, "root"]
    order = topological_order(parents)
    new = Skeleton.from_parents(joints, parents, names, labels)
    old_of_new = np.where(order == n, -1, order)
    inverse = np.empty(n + 1, np.int64)
    inverse[order] = np.arange(n + 1)
    skin = asset.skin
    if skin is not None:
        skin = dataclasses.replace(skin, joint=inverse[skin.joint])
    return dataclasses.replace(asset, skeleton=new, skin=skin, n_trees=2), old_of_new


def duplicate_name(asset: RiggedAsset, rng: np.random.Generator) -> RiggedAsset:
    """Give one leaf joint the name of another joint."""
    sk = asset.skeleton
    n_children = np.bincount(sk.parents[1:], minlength=sk.n_joints)
    leaves = np.flatnonzero(n_children == 0)
    a = int(rng.choice(leaves))
    b = int(rng.choice([k for k in range(sk.n_joints) if k != a]))
    names = list(sk.names)
    names[a] = names[b]
    return dataclasses.replace(asset, skeleton=dataclasses.replace(sk, names=tuple(names)))


def write_defect_rignet(asset: RiggedAsset, defect: str | None, path: Path) -> tuple[Path, Path]:
    """Write a RigNet pair that carries ``defect`` as written (the stock writer would repair it).

    ``non_finite``: the first leaf's x is ``nan``; ``multiple_roots``: the
    synthetic ``__root__`` is left out, so the file has two roots;
    ``duplicate_joint_names``: names are written as they are. Other defects
    (or None) are in the asset itself and written as is.
    """
    from ..formats.rignet import pair_paths, rig_lines, write_pair

    obj_path, rig_path = pair_paths(Path(path))
    sk = asset.skeleton
    keep = np.ones(sk.n_joints, bool)
    if defect == "multiple_roots" and sk.names[0] == "__root__":
        keep[0] = False
    names = list(sk.names)
    coords = [[repr(float(x)) for x in row] for row in sk.joints.tolist()]
    if defect == "non_finite":
        leaf = int(np.flatnonzero(np.bincount(sk.parents[1:], minlength=sk.n_joints) == 0)[0])
        coords[leaf][0] = "nan"
    root = 1 if not keep[0] else 0
    rig = rig_lines(names, coords, names[root], asset.skin, sk.bones, keep)
    return write_pair(obj_path, rig_path, asset.vertices, asset.faces, rig)
