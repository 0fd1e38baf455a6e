"""glTF mesh primitives: positions, triangles and skin influences of one mesh."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import CorruptFileError, NonFiniteError
from .compressed import DRACO, decode_draco_primitive
from .container import Document

__all__ = ["MeshData", "read_mesh", "triangles"]

_MODE_NAMES = {0: "points", 1: "lines", 2: "line loop", 3: "line strip"}


@dataclass
class MeshData:
    """One mesh's triangles in its POSITION frame.

    positions: (V, 3) float64; faces: (F, 3) int64 into positions;
    joints: (V, K) int64 skin-local joint indices; weights: (V, K) float32
    (K = 0 when the mesh has no JOINTS_0/WEIGHTS_0).
    """

    positions: np.ndarray
    faces: np.ndarray
    joints: np.ndarray
    weights: np.ndarray


def triangles(indices: np.ndarray, mode: int) -> np.ndarray:
    """(F, 3) triangles from an index list of a triangle list (4), strip (5) or fan (6)."""
    indices = np.asarray(indices, np.int64)
    if mode == 4:
        return indices[: len(indices) // 3 * 3].reshape(-1, 3)
    n = len(indices) - 2
    if n <= 0:
        return np.zeros((0, 3), np.int64)
    i = np.arange(n)
    if mode == 5:
        # Every other strip triangle is flipped to keep one winding.
        odd = (i % 2).astype(bool)
        a, b, c = indices[i], indices[i + 1], indices[i + 2]
        return np.stack([a, np.where(odd, c, b), np.where(odd, b, c)], axis=1)
    return np.stack([np.full(n, indices[0]), indices[i + 1], indices[i + 2]], axis=1)


def _weights(doc: Document, index: object, where: str, warnings: list[str]) -> np.ndarray:
    w = doc.accessor(index)
    if w.dtype.kind in "iu":
        # WEIGHTS_n must be float or normalized; an integer accessor without
        # the flag is still meant as fractions of the type's maximum.
        warnings.append(f"{where} weights are integers without 'normalized': treated as normalized")
        w = w.astype(np.float32) / np.float32(np.iinfo(w.dtype).max)
    return w


def _influences(doc: Document, attrs: dict, n: int, where: str,
                warnings: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(joints (n, K) unsigned, weights (n, K) float) as stored (``read_mesh`` converts them once per mesh)."""
    joints, weights = [], []
    for set_index in range(8):
        j_key, w_key = f"JOINTS_{set_index}", f"WEIGHTS_{set_index}"
        if j_key not in attrs and w_key not in attrs:
            break
        if j_key not in attrs or w_key not in attrs:
            raise CorruptFileError(None, f"{where} has {j_key if j_key in attrs else w_key} without its pair")
        j = doc.accessor(attrs[j_key])
        w = _weights(doc, attrs[w_key], where, warnings)
        if j.dtype.kind not in "iu":
            raise CorruptFileError(None, f"{where} {j_key} is {j.dtype}, not unsigned integers")
        if j.shape != (n, 4) or w.shape != (n, 4):
            raise CorruptFileError(
                None, f"{where} {j_key}/{w_key} shapes {j.shape}/{w.shape} do not match {n} vertices"
            )
        joints.append(j)
        weights.append(w)
    if not joints:
        return np.zeros((n, 0), np.int64), np.zeros((n, 0), np.float32)
    if len(joints) == 1:
        return joints[0], weights[0]
    return np.concatenate(joints, axis=1), np.concatenate(weights, axis=1)


def _decode(doc: Document, prim: dict, where: str) -> None:
    """Decode a Draco primitive's accessors (KHR_draco_mesh_compression) before they are read."""
    if DRACO in (prim.get("extensions") or {}):
        decode_draco_primitive(doc, prim, where)


def read_mesh(doc: Document, mesh_index: int, warnings: list[str]) -> MeshData:
    """All triangle primitives of mesh ``mesh_index`` merged; other modes skipped with a warning."""
    mesh = doc.item("meshes", mesh_index)
    parts: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    prims = mesh.get("primitives", [])
    if not isinstance(prims, list):
        raise CorruptFileError(None, f"meshes[{mesh_index}].primitives is not a list")
    for p, prim in enumerate(prims):
        where = f"meshes[{mesh_index}].primitives[{p}]"
        if not isinstance(prim, dict) or not isinstance(prim.get("attributes"), dict):
            raise CorruptFileError(None, f"{where} has no attributes object")
        mode = prim.get("mode", 4)
        if not isinstance(mode, int) or isinstance(mode, bool) or mode not in (4, 5, 6):
            kind = _MODE_NAMES.get(mode, f"mode {mode!r}") if isinstance(mode, int) else f"mode {mode!r}"
            warnings.append(f"{where}: {kind} primitive skipped")
            continue
        _decode(doc, prim, where)
        attrs = prim["attributes"]
        if "POSITION" not in attrs:
            warnings.append(f"{where}: no POSITION, skipped")
            continue
        pos = doc.accessor(attrs["POSITION"])
        if pos.shape[1:] != (3,) or pos.dtype.kind not in "fiu":
            raise CorruptFileError(None, f"{where} POSITION has shape {pos.shape[1:]}, not VEC3")
        if pos.dtype.kind == "f" and not np.isfinite(pos).all():
            k = int(np.flatnonzero(~np.isfinite(pos).all(1))[0])
            raise NonFiniteError(None, f"{where} POSITION {k} is {pos[k].tolist()}")
        n = len(pos)
        if "indices" in prim:
            idx = doc.accessor(prim["indices"])
            if idx.shape[1:] != (1,) or idx.dtype.kind != "u":
                raise CorruptFileError(None, f"{where} indices are not unsigned integer scalars")
            idx = idx[:, 0]
            if len(idx) and idx.max() >= n:
                raise CorruptFileError(None, f"{where} index {int(idx.max())} >= vertex count {n}")
            idx = idx.astype(np.int64)
        else:
            idx = np.arange(n, dtype=np.int64)
        j, w = _influences(doc, attrs, n, where, warnings)
        parts.append((pos, triangles(idx, mode), j, w))
    if not parts:
        z = np.zeros((0, 3))
        return MeshData(z, z.astype(np.int64), np.zeros((0, 0), np.int64), np.zeros((0, 0), np.float32))
    k = max(part[2].shape[1] for part in parts)
    if any(part[2].shape[1] == 0 for part in parts) and k:
        warnings.append(f"meshes[{mesh_index}]: some primitives have no JOINTS_0/WEIGHTS_0")
    # One conversion per mesh into arrays of the final dtypes (not per primitive and
    # attribute): the primitives' influences fill the first columns, the rest stay 0.
    sizes = [len(part[0]) for part in parts]
    total = sum(sizes)
    joints = np.zeros((total, k), np.int64)
    weights = np.zeros((total, k), np.float32)
    faces = []
    o = 0
    for (_, tri, j, w), n in zip(parts, sizes):
        joints[o : o + n, : j.shape[1]] = j
        weights[o : o + n, : w.shape[1]] = w
        faces.append(tri + o if o else tri)
        o += n
    return MeshData(
        positions=np.concatenate([part[0] for part in parts], dtype=np.float64),
        faces=np.concatenate(faces) if len(faces) > 1 else faces[0],
        joints=joints,
        weights=weights,
    )
