"""glTF 2.0 writer: a ``RiggedAsset`` as one skinned mesh with one skin (``.glb`` or ``.gltf``).

Layout: joint ``k`` is node ``k`` (its ``translation``/``rotation`` are the
current pose's local transform, see ``pose.py``), the mesh node is node
``J``, both at the scene's top level, the mesh node's transform the
identity. The skin's inverse bind matrices are the inverses of the bind
matrices (pure translations), so bind joints and POSITION data share one
frame: the scene's. Every influence is written: ``JOINTS_n``/``WEIGHTS_n``
sets of 4 (as many as the vertex with the most influences needs; zero
padded), rather than pruned to 4 and renormalised, so weights survive
exactly. A ``.gltf`` embeds its buffer as a base64 data URI: one file.
"""

from __future__ import annotations

import base64
import json
import struct

import numpy as np

from ...skeleton import RiggedAsset
from ..pose import pose_locals, quaternions

__all__ = ["encode"]

_FLOAT, _USHORT, _UINT = 5126, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_GLB_MAGIC, _JSON_CHUNK, _BIN_CHUNK = 0x46546C67, 0x4E4F534A, 0x004E4942


class _Buffer:
    """Accumulates buffer views and accessors over one binary buffer (4-byte aligned)."""

    def __init__(self) -> None:
        self.parts: list[bytes] = []
        self.size = 0
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, array: np.ndarray, kind: str, component: int, target: int | None = None,
            bounds: bool = False) -> int:
        data = np.ascontiguousarray(array).tobytes()
        view = {"buffer": 0, "byteOffset": self.size, "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self.views.append(view)
        pad = -len(data) % 4
        self.parts.append(data + b"\x00" * pad)
        self.size += len(data) + pad
        acc = {"bufferView": len(self.views) - 1, "componentType": component,
               "count": len(array), "type": kind}
        if bounds:  # the spec requires min/max on POSITION
            flat = np.asarray(array).reshape(len(array), -1)
            acc["min"] = flat.min(0).tolist() if len(flat) else [0.0] * flat.shape[1]
            acc["max"] = flat.max(0).tolist() if len(flat) else [0.0] * flat.shape[1]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def bytes(self) -> bytes:
        return b"".join(self.parts)


def _influence_sets(asset: RiggedAsset) -> tuple[np.ndarray, np.ndarray]:
    """(V, 4n) uint16 joint indices and float32 weights: every influence, zero padded."""
    n_vert = len(asset.vertices)
    skin = asset.skin
    if skin is None or not len(skin):
        return np.zeros((n_vert, 0), np.uint16), np.zeros((n_vert, 0), np.float32)
    order = np.lexsort((-skin.weight, skin.vertex))  # per vertex, heaviest first
    v, j, w = skin.vertex[order], skin.joint[order], skin.weight[order]
    counts = np.bincount(v, minlength=n_vert)
    width = max(4, -(-int(counts.max()) // 4) * 4)
    slot = np.arange(len(v)) - np.repeat(np.cumsum(counts) - counts, counts)
    joints = np.zeros((n_vert, width), np.uint16)
    weights = np.zeros((n_vert, width), np.float32)
    joints[v, slot] = j
    weights[v, slot] = w
    return joints, weights


def _document(asset: RiggedAsset, rotations: np.ndarray) -> tuple[dict, bytes]:
    sk = asset.skeleton
    n = sk.n_joints
    if n > 65535:
        raise ValueError(f"{n} joints: glTF JOINTS_n holds at most 65535 as unsigned shorts")
    local = pose_locals(sk, rotations)
    quats = quaternions(rotations)
    children: list[list[int]] = [[] for _ in range(n)]
    for k, p in enumerate(sk.parents.tolist()):
        if p >= 0:
            children[p].append(k)
    nodes: list[dict] = []
    for k in range(n):
        node: dict = {"name": sk.names[k], "translation": local[k, :3, 3].tolist()}
        if np.abs(quats[k] - (0, 0, 0, 1)).max() > 0:
            node["rotation"] = quats[k].tolist()
        if children[k]:
            node["children"] = children[k]
        nodes.append(node)
    buf = _Buffer()
    ibm = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
    ibm[:, :3, 3] = -sk.joints
    # Accessor matrices are column-major: the transpose's rows are our columns.
    ibm_acc = buf.add(np.swapaxes(ibm, 1, 2).astype(np.float32), "MAT4", _FLOAT)
    doc: dict = {
        "asset": {"version": "2.0", "generator": "rigbench"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": nodes,
        "skins": [{"joints": list(range(n)), "skeleton": 0, "inverseBindMatrices": ibm_acc}],
    }
    if len(asset.vertices):
        attrs = {"POSITION": buf.add(asset.vertices.astype(np.float32), "VEC3", _FLOAT, _ARRAY_BUFFER, True)}
        joints, weights = _influence_sets(asset)
        for s in range(joints.shape[1] // 4):
            attrs[f"JOINTS_{s}"] = buf.add(joints[:, 4 * s:4 * s + 4], "VEC4", _USHORT, _ARRAY_BUFFER)
            attrs[f"WEIGHTS_{s}"] = buf.add(weights[:, 4 * s:4 * s + 4], "VEC4", _FLOAT, _ARRAY_BUFFER)
        prim = {"attributes": attrs, "mode": 4}
        if len(asset.faces):
            prim["indices"] = buf.add(asset.faces.astype(np.uint32).reshape(-1), "SCALAR", _UINT,
                                      _ELEMENT_ARRAY_BUFFER)
        doc["meshes"] = [{"name": "mesh", "primitives": [prim]}]
        nodes.append({"name": "mesh", "mesh": 0, "skin": 0})
        doc["scenes"][0]["nodes"].append(n)
    doc["accessors"] = buf.accessors
    doc["bufferViews"] = buf.views
    data = buf.bytes()
    doc["buffers"] = [{"byteLength": len(data)}]
    return doc, data


def encode(asset: RiggedAsset, rotations: np.ndarray, *, binary: bool = True) -> bytes:
    """The bytes of a GLB (``binary``) or a self-contained ``.gltf`` of ``asset``.

    rotations: (J, 3, 3) local rotations of the current pose (identity: bind pose).
    """
    doc, data = _document(asset, rotations)
    if not binary:
        doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(data).decode("ascii")
        return json.dumps(doc, separators=(",", ":")).encode("utf-8")
    text = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)  # chunks are 4-byte aligned; JSON pads with spaces
    total = 12 + 8 + len(text) + 8 + len(data)
    return b"".join([
        struct.pack("<III", _GLB_MAGIC, 2, total),
        struct.pack("<II", len(text), _JSON_CHUNK), text,
        struct.pack("<II", len(data), _BIN_CHUNK), data,
    ])
