"""Cleaning before the verdicts: control bones, unused joints, weight renormalisation.

Real rigs carry bones that are not part of the deforming skeleton: IK and
pole targets (Quaternius ``PoleTarget.L``, ``PT.R``, ``IKBackLeg.L``…),
control handles (``LeftFootCtrl``) and gun/eye sockets. They skin no
vertex and sit wherever the animator found them convenient, often far
outside the mesh (12-90% of the asset's size in the corpus), so keeping
them would fail terminal containment and teach a model to place joints in
empty space.

Rule (``control_joints``): a maximal subtree in which no joint skins any
vertex, hanging off a joint with two or more children, is a control
subtree and is dropped. A bone tail (``Head_end``), an unskinned leaf that
is the only child of its bone, is kept: the project keeps leaf end joints.
Disconnected bone trees that loaders joined under one extra root
(``n_trees > 1``) are subtrees of that root, so control-only trees (the
Dog's four IK chains, Stan's feet targets) go by the same rule; when one
tree is left, the join root goes too and the skeleton is a single tree.
Trees that do skin vertices stay and the asset fails ``multiple_roots``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ...skeleton import RiggedAsset, Skeleton, SkinWeights

__all__ = ["control_joints", "drop_joints", "renormalize_weights", "unused_subtrees"]


def _subtree_weight(parents: np.ndarray, joint_weight: np.ndarray) -> np.ndarray:
    """(J,) total weight of each joint's subtree; parents topological (parents[k] < k)."""
    # Python floats and ints: the same additions in the same order, without
    # numpy's per-element indexing cost.
    total = np.asarray(joint_weight, np.float64).tolist()
    par = np.asarray(parents).tolist()
    for k in range(len(par) - 1, 0, -1):
        total[par[k]] += total[k]
    return np.array(total, np.float64)


def control_joints(parents: np.ndarray, joint_weight: np.ndarray) -> np.ndarray:
    """(J,) bool: joints in unskinned subtrees hanging off a branching joint.

    parents: (J,) topological with the root at 0; joint_weight: (J,) skin
    weight summed per joint. Nothing is dropped when nothing is skinned
    (``no_skin`` decides those assets).
    """
    parents = np.asarray(parents, np.int64)
    n = len(parents)
    drop = np.zeros(n, bool)
    if n < 2 or not (np.asarray(joint_weight) > 0).any():
        return drop
    sub = _subtree_weight(parents, joint_weight).tolist()
    n_children = np.bincount(parents[1:], minlength=n).tolist()
    par, out = parents.tolist(), [False] * n
    for k in range(1, n):
        p = par[k]
        out[k] = out[p] or (sub[k] <= 0 and n_children[p] >= 2)
    return np.array(out, bool)


def unused_subtrees(parents: np.ndarray, joint_weight: np.ndarray) -> np.ndarray:
    """(J,) bool: every non-root joint whose whole subtree skins nothing.

    The ``remove_unused_joints`` option: like Articulation-XL's removal of
    joints that influence no vertex, but never breaking the tree (an
    unskinned joint with skinned descendants stays as their link).
    """
    parents = np.asarray(parents, np.int64)
    drop = _subtree_weight(parents, joint_weight) <= 0
    drop[0] = False
    if not (np.asarray(joint_weight) > 0).any():
        drop[:] = False
    return drop


def drop_joints(asset: RiggedAsset, drop: np.ndarray, note: str) -> RiggedAsset:
    """The asset without the joints in ``drop`` (J,) bool; children move to the nearest kept ancestor.

    When ``asset.n_trees > 1`` the root is the loaders' join joint: the
    tree count becomes the number of its remaining children, and the root
    is dropped as well when a single tree is left. Skin entries of dropped
    joints (all zero weight by the rules above) are removed and joint
    indices remapped. ``note`` is appended to the asset's warnings.
    """
    sk = asset.skeleton
    drop = np.asarray(drop, bool).copy()
    n_trees = asset.n_trees
    if n_trees > 1:
        n_trees = int(((sk.parents == 0) & ~drop).sum())
        if n_trees == 1:
            drop[0] = True
            n_trees = 1
    if not drop.any():
        return asset
    keep = np.flatnonzero(~drop)
    new_index = np.full(sk.n_joints, -1, np.int64)
    new_index[keep] = np.arange(len(keep))
    parents = np.empty(len(keep), np.int64)
    for i, k in enumerate(keep.tolist()):
        p = int(sk.parents[k])
        while p >= 0 and drop[p]:
            p = int(sk.parents[p])
        parents[i] = new_index[p] if p >= 0 else -1
    skeleton = Skeleton.from_parents(
        sk.joints[keep], parents, [sk.names[k] for k in keep],
        None if sk.labels is None else [sk.labels[k] for k in keep],
    )
    # from_parents keeps an already topological order (the identity), so
    # new_index maps old joint indices to the new skeleton's.
    skin = asset.skin
    if skin is not None:
        live = ~drop[skin.joint]
        skin = SkinWeights(skin.vertex[live], new_index[skin.joint[live]], skin.weight[live])
    return dataclasses.replace(asset, skeleton=skeleton, skin=skin, n_trees=max(n_trees, 1),
                               warnings=(*asset.warnings, note))


def renormalize_weights(skin: SkinWeights, n_vertices: int) -> SkinWeights:
    """Weights divided by their per-vertex sum (vertices with no weight unchanged)."""
    sums = skin.per_vertex_sum(n_vertices)
    s = sums[skin.vertex]
    w = np.where(s > 0, skin.weight / np.where(s > 0, s, 1.0), skin.weight)
    return SkinWeights(skin.vertex, skin.joint, w.astype(np.float32))
