"""FBX mesh and skin-cluster arrays, pure numpy over ``FbxNode`` records.

A mesh is ``Vertices`` (x, y, z, x, y, z, ...) and ``PolygonVertexIndex``
(corner vertex indices; a negative value ``~i`` is vertex ``i`` closing its
polygon). A skin cluster holds ``Indexes``/``Weights`` (the vertices it
moves and by how much) and its bind matrices ``TransformLink`` (the bone's
world matrix at bind time) and ``Transform`` (bone-bind^-1 * mesh-bind).
"""

from __future__ import annotations

import numpy as np

from ...errors import CorruptFileError, NonFiniteError
from .nodes import DeferredFbxNode, FbxNode
from .transform import matrix_from_fbx

__all__ = ["child_arrays", "cluster_arrays", "clusters_arrays", "mesh_arrays", "pose_nodes", "triangulate"]


def triangulate(pvi: np.ndarray, n_vertices: int, what: str = "mesh") -> np.ndarray:
    """Fan-triangulate FBX polygons.

    pvi: (C,) int PolygonVertexIndex; n_vertices: number of control points.
    Returns (F, 3) int32, one triangle per polygon corner after the second.
    An unterminated last polygon is closed; polygons with fewer than three
    corners give no triangle. Raises ``CorruptFileError`` for indices out of
    range.
    """
    pvi = np.asarray(pvi, dtype=np.int64)
    if len(pvi) == 0:
        return np.zeros((0, 3), np.int32)
    ends = pvi < 0
    idx = np.where(ends, ~pvi, pvi)
    if idx.max() >= n_vertices:
        k = int(np.argmax(idx >= n_vertices))
        raise CorruptFileError(
            None, f"{what}: polygon corner {k} indexes vertex {int(idx[k])}, only {n_vertices} vertices")
    ends[-1] = True
    # Polygon of each corner, the position where it starts, and how far
    # into it the corner is; corners 2.. of a polygon close a fan triangle.
    poly = np.concatenate(([0], np.cumsum(ends[:-1])))
    starts = np.concatenate(([0], np.flatnonzero(ends[:-1]) + 1))
    first = starts[poly]
    k = np.flatnonzero(np.arange(len(idx)) - first >= 2)
    tris = np.stack([idx[first[k]], idx[k - 1], idx[k]], axis=1)
    return tris.astype(np.int32)


def child_arrays(node: FbxNode, names: frozenset[str]) -> dict[str, np.ndarray]:
    """``node.child_array(name)`` (float64 or int64 as stored: callers cast) of each of ``names`` it
    has; a lazily parsed binary object reads just those records."""
    if isinstance(node, DeferredFbxNode):
        found = node.arrays(names)
        if found is not None:
            return found
    out = {}
    for name in names:
        child = node.find(name)
        if child is not None:
            out[name] = child.array(np.float64 if name in _FLOATS else np.int64)
    return out


_MESH = frozenset({"Vertices", "PolygonVertexIndex"})
_CLUSTER = frozenset({"Indexes", "Weights", "TransformLink", "Transform"})
_FLOATS = frozenset({"Vertices", "Weights", "TransformLink", "Transform"})


def mesh_arrays(node: FbxNode, what: str = "mesh") -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) float64 control points and (F, 3) int32 triangles of a mesh record."""
    found = child_arrays(node, _MESH)
    verts = found.get("Vertices")
    if verts is None:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int32)
    verts = verts.astype(np.float64, copy=False)
    if verts.size % 3:
        raise CorruptFileError(None, f"{what}: {verts.size} vertex coordinates, not a multiple of 3")
    verts = verts.reshape(-1, 3)
    if not np.isfinite(verts).all():
        raise NonFiniteError(None, f"{what}: non-finite vertex coordinates")
    pvi = found.get("PolygonVertexIndex")
    faces = triangulate(pvi if pvi is not None else np.zeros(0, np.int64), len(verts), what)
    return verts, faces


def _matrix(node: FbxNode, name: str, what: str) -> np.ndarray | None:
    values = node.child_array(name)
    if values is None:
        return None
    if values.size != 16:
        raise CorruptFileError(None, f"{what}: {name} has {values.size} values, expected 16")
    if not np.isfinite(values).all():
        raise NonFiniteError(None, f"{what}: {name} matrix has non-finite values")
    return matrix_from_fbx(values)


def clusters_arrays(nodes: list[FbxNode], n_vertices: int
                    ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]] | None:
    """``cluster_arrays`` of several clusters of one mesh, checked together.

    Returns what ``cluster_arrays`` returns for each node, or None when any
    of them would raise: the caller then calls ``cluster_arrays`` one by
    one, which raises for the first bad cluster with its reason.
    """
    try:
        idxs, weights, mats = [], [], []
        for node in nodes:
            found = child_arrays(node, _CLUSTER)
            idx, w = found.get("Indexes"), found.get("Weights")
            idxs.append(np.zeros(0, np.int64) if idx is None else idx.astype(np.int64, copy=False))
            weights.append(np.zeros(0) if w is None else w.astype(np.float64, copy=False))
            if len(idxs[-1]) != len(weights[-1]):
                return None
            for name in ("TransformLink", "Transform"):
                values = found.get(name)
                if values is not None and values.size != 16:
                    return None
                mats.append(None if values is None else values.astype(np.float64, copy=False))
    except (CorruptFileError, NonFiniteError):
        return None
    if not nodes:
        return []
    flat = np.concatenate(idxs)
    if len(flat) and (flat.min() < 0 or flat.max() >= n_vertices):
        return None
    if not np.isfinite(np.concatenate(weights)).all():
        return None
    present = [m for m in mats if m is not None]
    turned: list[np.ndarray | None] = [None] * len(mats)
    if present:
        stacked = np.stack(present)
        if not np.isfinite(stacked).all():
            return None
        # Column-major FBX matrices -> ours, all at once (matrix_from_fbx one by one).
        done = iter(np.ascontiguousarray(stacked.reshape(-1, 4, 4).transpose(0, 2, 1)))
        turned = [None if m is None else next(done) for m in mats]
    return [(idxs[k], weights[k], turned[2 * k], turned[2 * k + 1]) for k in range(len(nodes))]


def cluster_arrays(node: FbxNode, n_vertices: int, what: str = "cluster"
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """Vertex indices (N,) int64, weights (N,) float64, TransformLink, Transform.

    The matrices are (4, 4) or None when the cluster has none. Raises
    ``CorruptFileError`` when indices and weights disagree in length or
    index past ``n_vertices``, ``NonFiniteError`` for NaN weights/matrices.
    """
    idx = node.child_array("Indexes", np.int64)
    w = node.child_array("Weights")
    idx = np.zeros(0, np.int64) if idx is None else idx
    w = np.zeros(0) if w is None else w
    if len(idx) != len(w):
        raise CorruptFileError(None, f"{what}: {len(idx)} indexes but {len(w)} weights")
    if len(idx) and (idx.min() < 0 or idx.max() >= n_vertices):
        bad = int(idx.max() if idx.max() >= n_vertices else idx.min())
        raise CorruptFileError(None, f"{what}: weights vertex {bad}, mesh has {n_vertices} vertices")
    if not np.isfinite(w).all():
        raise NonFiniteError(None, f"{what}: non-finite skin weights")
    return idx, w, _matrix(node, "TransformLink", what), _matrix(node, "Transform", what)


def pose_nodes(node: FbxNode) -> list[tuple[object, np.ndarray | None]]:
    """(Node's first prop, Matrix (float64) or None) of each ``PoseNode`` of a Pose record whose
    ``Node`` has props, in file order; a lazily parsed binary Pose reads just those records."""
    found = node.pose_nodes() if isinstance(node, DeferredFbxNode) else None
    if found is not None:
        return found
    out = []
    for pn in node.find_all("PoseNode"):
        key, matrix = pn.find("Node"), pn.child_array("Matrix")
        if key is not None and key.props:
            out.append((key.props[0], matrix))
    return out
