"""The canonical records: ``Skeleton``, ``SkinWeights``, ``RiggedAsset``.

Coordinates in a record are world-space bind pose in the canonical frame:
Y up, right-handed, metres. ``Normalization`` maps that frame into the
normalized one used by models and metrics (mesh bbox centred at the origin,
longest side 1)::

    normalized = (x - center) / scale

Records are frozen and their arrays read-only; invariants are checked once,
at construction, so code that holds a record can rely on them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .errors import CyclicHierarchyError, InvalidSkeletonError, NonFiniteError

__all__ = [
    "Normalization",
    "RiggedAsset",
    "Skeleton",
    "SkinWeights",
    "apply_matrix",
    "axis_conversion",
    "topological_order",
]


def _frozen(a: np.ndarray) -> np.ndarray:
    # Copy writeable inputs so that freezing never changes the caller's array.
    if a.flags.writeable or not a.flags.c_contiguous:
        a = np.array(a, order="C")
        a.flags.writeable = False
    return a


def _frozen_copy(a: np.ndarray, dtype: type) -> np.ndarray:
    """``a`` as a fresh read-only C array of ``dtype`` (one copy: ``astype`` then ``_frozen`` would make two)."""
    out = np.asarray(a).astype(dtype, order="C")
    out.flags.writeable = False
    return out


def topological_order(parents: np.ndarray) -> np.ndarray:
    """Order joints so that every parent comes before its children.

    parents: (J,) ints, -1 for roots, any order. Returns (J,) int64 indices:
    the identity when every parent already precedes its children (so a
    valid order is never disturbed), else a depth-first preorder from the
    roots in index order, children in index order. Raises
    ``CyclicHierarchyError`` if some joints are on a cycle (never reached
    from a root) and ``InvalidSkeletonError`` for out-of-range parents.
    """
    parents = np.asarray(parents, dtype=np.int64)
    n = len(parents)
    bad = (parents < -1) | (parents >= n)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise InvalidSkeletonError(None, f"joint {k} has parent {parents[k]} out of range [0, {n})")
    if (parents < np.arange(n)).all():
        return np.arange(n, dtype=np.int64)
    children: list[list[int]] = [[] for _ in range(n)]
    roots = []
    for k, p in enumerate(parents.tolist()):
        (roots if p < 0 else children[p]).append(k)
    order: list[int] = []
    stack = roots[::-1]
    while stack:
        k = stack.pop()
        order.append(k)
        stack.extend(children[k][::-1])
    if len(order) != n:
        seen = np.zeros(n, bool)
        seen[order] = True
        k = int(np.flatnonzero(~seen)[0])
        raise CyclicHierarchyError(None, f"joint hierarchy has a cycle through joint {k}")
    return np.asarray(order, dtype=np.int64)


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A joint tree in bind pose.

    joints:  (J, 3) float64 world-space bind-pose positions (bone heads;
             leaf "end" joints are kept as joints)
    parents: (J,) int32, parents[0] == -1 is the only root, parents[k] < k
    names:   (J,) str, as in the source file (may repeat; filters check)
    labels:  optional (J,) str semantic class per joint
    """

    joints: np.ndarray
    parents: np.ndarray
    names: tuple[str, ...]
    labels: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        joints = np.asarray(self.joints, dtype=np.float64)
        parents = np.asarray(self.parents)
        if joints.ndim != 2 or joints.shape[1] != 3 or len(joints) == 0:
            raise InvalidSkeletonError(None, f"joints must be (J>=1, 3), got {joints.shape}")
        if not np.isfinite(joints).all():
            k = int(np.flatnonzero(~np.isfinite(joints).all(1))[0])
            raise NonFiniteError(None, f"joint {k} has non-finite coordinates {joints[k].tolist()}")
        if parents.shape != (len(joints),) or not np.issubdtype(parents.dtype, np.integer):
            raise InvalidSkeletonError(
                None, f"parents must be ({len(joints)},) integers, got {parents.shape} {parents.dtype}"
            )
        parents = parents.astype(np.int32)
        if parents[0] != -1 or (parents[1:] < 0).any():
            raise InvalidSkeletonError(
                None, f"skeleton must have exactly one root at index 0, got {int((parents < 0).sum())}"
            )
        idx = np.arange(len(parents))
        if (parents[1:] >= idx[1:]).any():
            k = int(np.flatnonzero(parents[1:] >= idx[1:])[0]) + 1
            raise InvalidSkeletonError(None, f"parents not topological: parents[{k}] = {parents[k]}")
        names = tuple(str(n) for n in self.names)
        if len(names) != len(joints):
            raise InvalidSkeletonError(None, f"{len(names)} names for {len(joints)} joints")
        labels = None if self.labels is None else tuple(str(x) for x in self.labels)
        if labels is not None and len(labels) != len(joints):
            raise InvalidSkeletonError(None, f"{len(labels)} labels for {len(joints)} joints")
        object.__setattr__(self, "joints", _frozen(joints))
        object.__setattr__(self, "parents", _frozen(parents))
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "labels", labels)

    @classmethod
    def from_parents(
        cls,
        joints: np.ndarray,
        parents: Sequence[int] | np.ndarray,
        names: Sequence[str],
        labels: Sequence[str] | None = None,
    ) -> Skeleton:
        """Build a skeleton from joints in any order (parents index the input order)."""
        parents = np.asarray(parents, dtype=np.int64)
        order = topological_order(parents)
        if (parents < 0).sum() != 1:
            raise InvalidSkeletonError(
                None, f"skeleton must have exactly one root, got {int((parents < 0).sum())}"
            )
        inverse = np.empty_like(order)
        inverse[order] = np.arange(len(order))
        new_parents = np.where(parents[order] < 0, -1, inverse[np.maximum(parents[order], 0)])
        names = list(names)
        return cls(
            joints=np.asarray(joints, dtype=np.float64)[order],
            parents=new_parents.astype(np.int32),
            names=tuple(names[k] for k in order),
            labels=None if labels is None else tuple(list(labels)[k] for k in order),
        )

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def bones(self) -> np.ndarray:
        """(J-1, 2) int (parent, child) pairs; the root has no bone."""
        child = np.arange(1, self.n_joints)
        return np.stack([self.parents[1:], child], axis=1)

    def transformed(self, matrix: np.ndarray) -> Skeleton:
        """The same tree with every joint mapped by a (4, 4) affine matrix."""
        return dataclasses.replace(self, joints=apply_matrix(matrix, self.joints))


@dataclass(frozen=True, eq=False)
class SkinWeights:
    """Sparse skin weights: one entry per (vertex, joint) influence.

    vertex: (N,) int32 vertex index; joint: (N,) int32 joint index into the
    skeleton; weight: (N,) float32.
    """

    vertex: np.ndarray
    joint: np.ndarray
    weight: np.ndarray

    def __post_init__(self) -> None:
        v, j = _frozen_copy(self.vertex, np.int32), _frozen_copy(self.joint, np.int32)
        w = _frozen_copy(self.weight, np.float32)
        if not (v.shape == j.shape == w.shape) or v.ndim != 1:
            raise InvalidSkeletonError(None, f"skin arrays differ in shape: {v.shape} {j.shape} {w.shape}")
        if not np.isfinite(w).all():
            raise NonFiniteError(None, "skin weights contain non-finite values")
        object.__setattr__(self, "vertex", v)
        object.__setattr__(self, "joint", j)
        object.__setattr__(self, "weight", w)

    @classmethod
    def from_dense_pairs(cls, indices: np.ndarray, weights: np.ndarray) -> SkinWeights:
        """From (V, K) joint indices and (V, K) weights (glTF style), dropping zeros."""
        indices = np.asarray(indices)
        weights = np.asarray(weights, dtype=np.float32)
        v = np.broadcast_to(np.arange(len(indices))[:, None], indices.shape)
        keep = weights > 0
        return cls(v[keep], indices[keep], weights[keep])

    def __len__(self) -> int:
        return len(self.vertex)

    def dense(self, n_vertices: int, n_joints: int) -> np.ndarray:
        """(V, J) float32 dense matrix; repeated pairs are summed."""
        out = np.zeros((n_vertices, n_joints), np.float32)
        np.add.at(out, (self.vertex, self.joint), self.weight)
        return out

    def per_vertex_sum(self, n_vertices: int) -> np.ndarray:
        """(V,) float64 sum of weights at each vertex."""
        return np.bincount(self.vertex, weights=self.weight, minlength=n_vertices)


@dataclass(frozen=True)
class Normalization:
    """normalized = (x - center) / scale; scale is the longest bbox side in metres."""

    center: tuple[float, float, float]
    scale: float

    @classmethod
    def of_points(cls, points: np.ndarray) -> Normalization:
        lo, hi = _box(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        scale = float((hi - lo).max())
        # A single point (or all coincident) has no extent: keep unit scale
        # rather than divide by zero.
        return cls(tuple(float(c) for c in (lo + hi) / 2), scale if scale > 0 else 1.0)

    def apply(self, points: np.ndarray) -> np.ndarray:
        return (np.asarray(points, np.float64) - np.asarray(self.center)) / self.scale

    def invert(self, points: np.ndarray) -> np.ndarray:
        return np.asarray(points, np.float64) * self.scale + np.asarray(self.center)


def _box(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) corners of (N, 3) points, one coordinate at a time.

    The same floats as ``min(axis=0)``, which over (N, 3) runs about ten
    times slower (a tenth of a GLB's load went there).
    """
    return (np.array([points[:, k].min() for k in range(3)]), np.array([points[:, k].max() for k in range(3)]))


@dataclass(frozen=True, eq=False)
class RiggedAsset:
    """One rigged mesh with its bind-pose skeleton, canonical frame (Y up, metres).

    asset_id:  sha256 hex of the source file bytes
    source:    path of the source file (relative to the raw root in datasets)
    format:    "fbx" | "gltf" | "usd" | "rignet" | ...
    vertices:  (V, 3) float64 bind-pose positions of all skinned meshes merged
    faces:     (F, 3) int32 triangles indexing ``vertices``
    skeleton:  the bind-pose ``Skeleton``
    skin:      optional ``SkinWeights`` (vertex index, joint index, weight)
    category:  optional category name (humanoid, tetrapod, ...)
    normalization: maps this frame to the normalized one; computed from the
               mesh bbox (the joints' when there is no mesh) unless given
    n_trees:   number of disconnected bone trees found in the file; >1 means
               they were joined under their common ancestor (or a synthetic
               root) and the asset fails the single-tree filter
    warnings:  what the loader noticed and decided, one line each
    label_hints: per-joint semantic classes the file itself states, as
               (joint name, class, source) triples: a VRM humanoid map or its
               spring-bone groups (source "vrm0 humanoid", "vrm1 spring hair",
               ...), MMD standard bone names (source "mmd standard"); empty for
               files that carry none. Not stored in shards.
    """

    asset_id: str
    source: str
    format: str
    vertices: np.ndarray
    faces: np.ndarray
    skeleton: Skeleton
    skin: SkinWeights | None = None
    category: str | None = None
    normalization: Normalization | None = None
    n_trees: int = 1
    warnings: tuple[str, ...] = field(default=())
    label_hints: tuple[tuple[str, str, str], ...] = field(default=())

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=np.float64).reshape(-1, 3)
        f = np.asarray(self.faces).reshape(-1, 3)
        if not np.isfinite(v).all():
            raise NonFiniteError(self.source, "mesh has non-finite vertex coordinates")
        if len(f) and (f.min() < 0 or f.max() >= len(v)):
            raise InvalidSkeletonError(
                self.source, f"face index out of range [0, {len(v)}): {int(f.min())}..{int(f.max())}"
            )
        if self.skin is not None and len(self.skin):
            if self.skin.vertex.max() >= len(v) or self.skin.vertex.min() < 0:
                raise InvalidSkeletonError(self.source, "skin weight vertex index out of range")
            if self.skin.joint.max() >= self.skeleton.n_joints or self.skin.joint.min() < 0:
                raise InvalidSkeletonError(self.source, "skin weight joint index out of range")
        object.__setattr__(self, "vertices", _frozen(v))
        object.__setattr__(self, "faces", _frozen_copy(f, np.int32))
        object.__setattr__(self, "warnings", tuple(self.warnings))
        object.__setattr__(self, "label_hints", tuple((str(n), str(c), str(s)) for n, c, s in self.label_hints))
        if self.normalization is None:
            pts = v if len(v) else self.skeleton.joints
            object.__setattr__(self, "normalization", Normalization.of_points(pts))

    @property
    def bbox(self) -> tuple[np.ndarray, np.ndarray]:
        """(min, max) corners of the mesh (of the joints when there is no mesh)."""
        return _box(self.vertices if len(self.vertices) else self.skeleton.joints)

    def normalized(self) -> RiggedAsset:
        """This asset in the normalized frame (bbox centred, longest side 1)."""
        n = self.normalization
        return dataclasses.replace(
            self,
            vertices=n.apply(self.vertices),
            skeleton=dataclasses.replace(self.skeleton, joints=n.apply(self.skeleton.joints)),
            normalization=Normalization((0.0, 0.0, 0.0), 1.0),
        )


def apply_matrix(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map (N, 3) points by a (4, 4) affine matrix (column-vector convention)."""
    m = np.asarray(matrix, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return p @ m[:3, :3].T + m[:3, 3]


def axis_conversion(up: str = "Y", meters_per_unit: float = 1.0) -> np.ndarray:
    """(4, 4) matrix from a right-handed ``up``-axis frame in some unit to Y-up metres.

    Z-up goes to Y-up by a -90 degree turn about X ((x, y, z) -> (x, z, -y)),
    the convention of Blender's, USD's and the FBX SDK's conversions.
    """
    m = np.eye(4)
    if up.upper() == "Z":
        m[:3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]
    elif up.upper() == "X":
        m[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    elif up.upper() != "Y":
        raise ValueError(f"up axis must be X, Y or Z, got {up!r}")
    m[:3, :3] *= meters_per_unit
    return m
