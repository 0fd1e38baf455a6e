"""Array maths of the USD loader: joint-path topology, bind poses, merging
skeletons, triangulation, skin influences and the assembly of the record.

Nothing here imports pxr: the functions take the plain arrays that
``usd.py`` read from the stage, so they can be tested on their own.
Matrices are USD's (4, 4) row-vector matrices (translation in row 3), as
pxr hands them over. Errors are raised without a path (``path=None``);
``rigbench.load`` adds the file's.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...constants import TOL
from ...errors import CorruptFileError, CyclicHierarchyError, InvalidSkeletonError, NonFiniteError
from ...skeleton import RiggedAsset, Skeleton, SkinWeights, apply_matrix, axis_conversion, topological_order

__all__ = [
    "MeshArrays",
    "SceneArrays",
    "SkelArrays",
    "assemble",
    "common_ancestor",
    "compose_rest",
    "fan_triangulate",
    "join_trees",
    "joint_parents",
    "merge_skeletons",
    "sparse_influences",
]


@dataclass
class SkelArrays:
    """One Skeleton prim as read off the stage."""

    path: str
    names: list[str]
    parents: np.ndarray  # (J,) -1 for roots
    world: np.ndarray  # (J, 4, 4) world bind matrices, stage units and up axis


@dataclass
class MeshArrays:
    """One skinned Mesh prim in bind pose."""

    path: str
    skel: str  # Skeleton prim path
    points: np.ndarray  # (V, 3) world bind-pose points, stage units and up axis
    faces: np.ndarray  # (T, 3)
    vertex: np.ndarray  # (N,) sparse influences, joint indices into the skeleton's joints
    joint: np.ndarray
    weight: np.ndarray


@dataclass
class SceneArrays:
    """Everything the loader takes from a stage."""

    up: str
    meters_per_unit: float
    skels: list[SkelArrays]
    meshes: list[MeshArrays]
    anchor_name: str  # where several bone trees are joined
    anchor: np.ndarray  # (3,) its world position, stage units
    warnings: list[str] = field(default_factory=list)


def joint_parents(names: Sequence[str], where: str) -> tuple[np.ndarray, bool]:
    """Parent index per joint from UsdSkel joint paths (the ``joints`` tokens).

    The parent of joint ``A/B`` is the joint named ``A``; a joint whose
    parent path is not a joint is a root (the UsdSkel rule). Returns
    ((J,) int64 parents with -1 for roots, ``ordered``): ``ordered`` is
    False when a child precedes its parent, which UsdSkel rejects but a
    topological sort repairs. Raises ``InvalidSkeletonError`` for empty,
    absolute, malformed or repeated paths and ``CyclicHierarchyError`` for
    ``.``/``..`` components, with which a joint could name its own ancestor.
    """
    index: dict[str, int] = {}
    for k, name in enumerate(names):
        if not name:
            raise InvalidSkeletonError(None, f"{where}: joint {k} has an empty path")
        if name.startswith("/"):
            raise InvalidSkeletonError(None, f"{where}: joint path {name!r} is absolute (must be relative)")
        parts = name.split("/")
        if any(p in (".", "..") for p in parts):
            raise CyclicHierarchyError(
                None, f"{where}: joint path {name!r} has a '.' or '..' component (a joint cannot name its own ancestor)"
            )
        if "" in parts:
            raise InvalidSkeletonError(None, f"{where}: joint path {name!r} has an empty component")
        if name in index:
            raise InvalidSkeletonError(None, f"{where}: duplicate joint path {name!r} (joints {index[name]} and {k})")
        index[name] = k
    parents = np.array([index.get(n.rpartition("/")[0], -1) for n in names], dtype=np.int64)
    ordered = bool((parents < np.arange(len(parents))).all())
    return parents, ordered


def compose_rest(rest: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """Skeleton-space joint matrices from joint-local ``restTransforms``.

    rest: (J, 4, 4) parent-relative row-vector matrices; parents: (J,) with
    -1 for roots, any order without cycles. Returns (J, 4, 4):
    ``skel[k] = rest[k] @ skel[parent[k]]``.
    """
    out = np.array(rest, dtype=np.float64)
    for k in topological_order(parents):
        p = parents[k]
        if p >= 0:
            out[k] = rest[k] @ out[p]
    return out


def merge_skeletons(
    parts: Sequence[tuple[Sequence[str], np.ndarray, np.ndarray]], tol: float
) -> tuple[list[str], np.ndarray, np.ndarray, list[np.ndarray]]:
    """Merge several skeletons into one joint list, sharing common joints.

    parts: per skeleton (names (J,), joints (J, 3), parents (J,)). A joint
    is shared when an earlier skeleton has a joint of the same path within
    ``tol`` (absolute, same units as ``joints``) of it; otherwise it is new.
    A joint that is a root in one skeleton but has a parent in another gets
    that parent. Returns (names (N,), joints (N, 3), parents (N,) int64,
    per-part (J,) index maps into the merged list).
    """
    names: list[str] = []
    joints: list[np.ndarray] = []
    by_name: dict[str, list[int]] = {}
    maps = []
    for part_names, part_joints, _ in parts:
        m = np.empty(len(part_names), dtype=np.int64)
        for k, (name, pos) in enumerate(zip(part_names, part_joints, strict=True)):
            match = next(
                (i for i in by_name.get(name, ()) if np.linalg.norm(joints[i] - pos) <= tol), None
            )
            if match is None:
                match = len(names)
                names.append(name)
                joints.append(np.asarray(pos, dtype=np.float64))
                by_name.setdefault(name, []).append(match)
            m[k] = match
        maps.append(m)
    parents = np.full(len(names), -1, dtype=np.int64)
    for (_, _, part_parents), m in zip(parts, maps, strict=True):
        for k, p in enumerate(part_parents):
            # First skeleton to give a joint a parent wins; shared joints
            # have the same path in every skeleton, so the parent paths agree.
            if p >= 0 and parents[m[k]] < 0 and m[p] != m[k]:
                parents[m[k]] = m[p]
    return names, np.asarray(joints, dtype=np.float64).reshape(-1, 3), parents, maps


def join_trees(
    names: list[str], joints: np.ndarray, parents: np.ndarray, anchor_name: str, anchor: np.ndarray
) -> tuple[list[str], np.ndarray, np.ndarray, int]:
    """Join several root trees under one new joint 0 named ``anchor_name`` at ``anchor`` (3,).

    Returns (names, joints, parents, n_trees); a single tree is returned
    unchanged. Merged indices shift by one when a joint is added.
    """
    n_trees = int((parents < 0).sum())
    if n_trees <= 1:
        return names, joints, parents, max(n_trees, 1)
    new_parents = np.concatenate([[-1], np.where(parents < 0, 0, parents + 1)]).astype(np.int64)
    new_joints = np.vstack([np.asarray(anchor, dtype=np.float64).reshape(1, 3), joints])
    return [anchor_name, *names], new_joints, new_parents, n_trees


def common_ancestor(paths: Sequence[str]) -> str:
    """The deepest prim path that is an ancestor of (or equal to) every absolute path in ``paths``."""
    split = [p.strip("/").split("/") for p in paths]
    common: list[str] = []
    for parts in zip(*split):
        if any(x != parts[0] for x in parts):
            break
        common.append(parts[0])
    return "/" + "/".join(common)


def fan_triangulate(counts: np.ndarray, indices: np.ndarray, n_points: int, where: str) -> tuple[np.ndarray, int]:
    """Fan-triangulate ``faceVertexCounts`` (F,) / ``faceVertexIndices`` (sum(counts),).

    Returns ((T, 3) int64 triangles, number of faces with < 3 vertices
    dropped). Raises ``CorruptFileError`` when the arrays disagree or an
    index is outside [0, n_points).
    """
    counts = np.asarray(counts, dtype=np.int64).reshape(-1)
    indices = np.asarray(indices, dtype=np.int64).reshape(-1)
    if (counts < 0).any():
        raise CorruptFileError(None, f"{where}: negative faceVertexCounts entry {int(counts.min())}")
    if int(counts.sum()) != len(indices):
        raise CorruptFileError(
            None, f"{where}: faceVertexCounts sum to {int(counts.sum())} but faceVertexIndices has {len(indices)}"
        )
    if len(indices) and (indices.min() < 0 or indices.max() >= n_points):
        bad = int(indices[(indices < 0) | (indices >= n_points)][0])
        raise CorruptFileError(None, f"{where}: face vertex index {bad} out of range [0, {n_points})")
    starts = np.cumsum(counts) - counts
    keep = counts >= 3
    n_tri = np.where(keep, counts - 2, 0)
    face = np.repeat(np.arange(len(counts)), n_tri)
    # k-th triangle of a face: (v0, v_k+1, v_k+2), k counted within the face.
    k = np.arange(len(face)) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri)
    s = starts[face]
    tris = np.stack([indices[s], indices[s + k + 1], indices[s + k + 2]], axis=1)
    return tris.reshape(-1, 3), int((~keep).sum())


def sparse_influences(
    indices: np.ndarray,
    weights: np.ndarray,
    per_point: int,
    constant: bool,
    n_points: int,
    joint_map: np.ndarray,
    where: str,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Sparse (vertex, joint, weight) from UsdSkel ``jointIndices``/``jointWeights``.

    indices, weights: flat primvar values, ``per_point`` (the elementSize)
    influences per point, or per prim when ``constant`` (rigid binding: every
    point gets the same ones). joint_map: (L,) index into the output joint
    list of each joint of the prim's joint order, -1 for joints the skeleton
    lacks. Zero weights are dropped. Returns (vertex (N,), joint (N,),
    weight (N,), number of non-zero influences dropped for unknown joints).
    """
    indices = np.asarray(indices).reshape(-1)
    weights = np.asarray(weights, dtype=np.float32).reshape(-1)
    if per_point < 1:
        raise CorruptFileError(None, f"{where}: skin primvars have elementSize {per_point}")
    expected = per_point * (1 if constant else n_points)
    if len(indices) != expected or len(weights) != expected:
        unit = "prim (constant)" if constant else f"point x {n_points} points"
        raise CorruptFileError(
            None,
            f"{where}: jointIndices has {len(indices)} and jointWeights {len(weights)} entries, "
            f"expected {expected} ({per_point} per {unit})",
        )
    if not np.isfinite(weights).all():
        raise NonFiniteError(None, f"{where}: jointWeights has non-finite values")
    shape = (n_points, per_point)
    keep = np.broadcast_to(weights.reshape(-1, per_point) > 0, shape)
    vertex = np.nonzero(keep)[0]
    idx = np.broadcast_to(indices.reshape(-1, per_point), shape)[keep]
    w = np.broadcast_to(weights.reshape(-1, per_point), shape)[keep]
    out_of_range = (idx < 0) | (idx >= len(joint_map))
    if out_of_range.any():
        raise CorruptFileError(
            None, f"{where}: jointIndices value {int(idx[out_of_range][0])} out of range [0, {len(joint_map)})"
        )
    joint = np.asarray(joint_map, dtype=np.int64)[idx]
    known = joint >= 0
    return vertex[known], joint[known], w[known], int((~known).sum())


def assemble(path: Path, asset_id: str, scene: SceneArrays) -> RiggedAsset:
    """The canonical-frame (Y up, metres) RiggedAsset of a stage's arrays.

    Skeletons are merged (shared joints once), several bone trees joined
    under ``scene.anchor_name``, meshes concatenated with skin joint indices
    mapped into the final, topologically sorted joint order.
    """
    warnings = scene.warnings
    conv = axis_conversion(scene.up, scene.meters_per_unit)
    parts = [(s.names, apply_matrix(conv, s.world[:, 3, :3]), s.parents) for s in scene.skels]
    every = np.concatenate([p[1] for p in parts])
    extent = float((every.max(0) - every.min(0)).max())
    names, joints, parents, maps = merge_skeletons(parts, TOL.same_point * max(extent, 1e-9))
    if len(parts) > 1:
        warnings.append(
            f"{len(parts)} skeletons merged into {len(names)} joints (joints of the same path and place shared)"
        )
    anchor = apply_matrix(conv, scene.anchor[None])[0]
    names, joints, parents, n_trees = join_trees(names, joints, parents, scene.anchor_name, anchor)
    shift = 1 if n_trees > 1 else 0
    if n_trees > 1:
        warnings.append(f"{n_trees} bone trees joined under {scene.anchor_name!r}")
    order = topological_order(parents)
    final = np.empty_like(order)
    final[order] = np.arange(len(order))  # merged index -> index in the sorted skeleton
    skeleton = Skeleton.from_parents(joints, parents, names)

    index = {s.path: k for k, s in enumerate(scene.skels)}
    vertices, faces, sv, sj, sw = [], [], [], [], []
    offset = 0
    for m in scene.meshes:
        vertices.append(apply_matrix(conv, m.points))
        faces.append(m.faces + offset)
        sv.append(m.vertex + offset)
        sj.append(final[maps[index[m.skel]][m.joint] + shift])
        sw.append(m.weight)
        offset += len(m.points)
    if scene.meshes:
        skin = SkinWeights(np.concatenate(sv), np.concatenate(sj), np.concatenate(sw))
        v, f = np.concatenate(vertices), np.concatenate(faces)
    else:
        warnings.append("no skinned mesh bound to the skeleton(s): skeleton only, empty mesh")
        skin, v, f = None, np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return RiggedAsset(
        asset_id=asset_id,
        source=str(path),
        format="usd",
        vertices=v,
        faces=f,
        skeleton=skeleton,
        skin=skin,
        n_trees=n_trees,
        warnings=tuple(warnings),
    )
