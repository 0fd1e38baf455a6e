"""Blender ``Mesh`` datablocks: positions, polygons and vertex-group weights, any layout since 2.7x.

Layouts read (chosen by what the file's DNA and layers hold, not by version):
- positions: ``MVert.co`` (``Mesh.mvert`` or a CD_MVERT layer, before 3.5),
  the ``position`` float3 attribute (a CustomData layer, 3.5+), or the
  ``position`` entry of ``Mesh.attribute_storage`` (5.0);
- polygons: ``MPoly`` + ``MLoop.v`` (2.63 to 3.5),
  ``Mesh.poly_offset_indices`` + the ``.corner_vert`` int attribute (3.6+),
  or the legacy ``MFace`` list when a mesh has no polygons (before 2.63);
- weights: ``MDeformVert``/``MDeformWeight`` (``Mesh.dvert`` or a
  CD_MDEFORMVERT layer), indexing the vertex groups on the mesh
  (``vertex_group_names``, 3.0+) or on the object (``defbase``, before).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import CorruptFileError, UnsupportedFeatureError
from .dna import BlendFile

__all__ = ["MeshData", "read_mesh"]

CD_MVERT, CD_MDEFORMVERT, CD_MPOLY, CD_MLOOP = 0, 2, 25, 26


@dataclass
class MeshData:
    """positions (V, 3) float64 in the object's space; faces (F, 3) int64;
    weights: (vertex, group index, weight) int64/int64/float64 arrays."""

    positions: np.ndarray
    faces: np.ndarray
    wv: np.ndarray
    wg: np.ndarray
    ww: np.ndarray


def _layers(bf: BlendFile, mesh: int, cd: str) -> list[tuple[int, str, int]]:
    """(type, name, data address) of a CustomData's layers."""
    if not bf.has("Mesh", cd):
        return []
    c = bf.get("Mesh", mesh, cd)
    n = bf.get("CustomData", c, "totlayer")
    hit = bf.resolve(bf.get("CustomData", c, "layers"))
    if not n or hit is None:
        return []
    recs = bf.records("CustomDataLayer", hit[1], n)
    name_f = bf.field("CustomDataLayer", "name")
    out = []
    for k in range(n):
        at = hit[1] + k * bf.sizes["CustomDataLayer"] + name_f.offset
        name = bf.data[at:at + name_f.size].split(b"\0", 1)[0].decode("utf-8", "replace")
        out.append((int(recs["type"][k]), name, int(recs["data"][k])))
    return out


def _attribute(bf: BlendFile, mesh: int, wanted: str) -> int:
    """Data address of a named array in ``Mesh.attribute_storage`` (5.0), 0 when absent."""
    if not bf.has("Mesh", "attribute_storage"):
        return 0
    st = bf.get("Mesh", mesh, "attribute_storage")
    n = bf.get("AttributeStorage", st, "dna_attributes_num")
    hit = bf.resolve(bf.get("AttributeStorage", st, "dna_attributes"))
    if not n or hit is None:
        return 0
    for a in bf.records("Attribute", hit[1], n):
        name = bf.resolve(int(a["name"]))
        if name is None or bf.data[name[1]:name[1] + name[0].length].split(b"\0", 1)[0] != wanted.encode():
            continue
        arr = bf.resolve(int(a["data"]))
        if arr is not None and bf.struct_of(arr[0]) == "AttributeArray":
            return int(bf.get("AttributeArray", arr[1], "data"))
    return 0


def _pointer_or_layer(bf: BlendFile, mesh: int, field: str, layers, cd_type: int, name: str | None = None) -> int:
    if bf.has("Mesh", field):
        ptr = bf.get("Mesh", mesh, field)
        if ptr and bf.resolve(ptr) is not None:  # deprecated pointers may be left stale (4.x)
            return ptr
    for t, n, ptr in layers:
        if (t == cd_type and name is None) or (name is not None and n == name):
            return ptr
    return 0


def read_mesh(bf: BlendFile, mesh: int, label: str) -> MeshData:
    """The mesh datablock at file offset ``mesh``; ``label`` names it in errors."""
    nv = bf.get("Mesh", mesh, "totvert")
    npoly = bf.get("Mesh", mesh, "totpoly") if bf.has("Mesh", "totpoly") else bf.get("Mesh", mesh, "faces_num")
    vdata, ldata, pdata = (_layers(bf, mesh, cd) for cd in ("vdata", "ldata", "pdata"))
    if nv < 0 or npoly < 0:
        raise CorruptFileError(None, f"mesh {label!r}: negative element counts")
    mvert = _pointer_or_layer(bf, mesh, "mvert", vdata, CD_MVERT)
    if mvert:
        hit = bf.resolve(mvert)
        pos = bf.records("MVert", hit[1], nv)["co"] if hit else None
    else:
        ptr = _pointer_or_layer(bf, mesh, "", vdata, -1, "position") or _attribute(bf, mesh, "position")
        pos = bf.array(ptr, "f4", 3 * nv, f"mesh {label!r} positions").reshape(nv, 3) if ptr else None
    if pos is None:
        if nv:
            raise UnsupportedFeatureError(None, f"mesh {label!r}: no vertex positions in a layout this reader knows")
        pos = np.zeros((0, 3))
    faces = _faces(bf, mesh, label, nv, npoly, ldata, pdata)
    wv, wg, ww = _weights(bf, mesh, label, nv, vdata)
    return MeshData(np.asarray(pos, np.float64), faces, wv, wg, ww)


def _faces(bf: BlendFile, mesh: int, label: str, nv: int, npoly: int, ldata, pdata) -> np.ndarray:
    if not npoly:
        return _tessfaces(bf, mesh, label, nv)
    nloop = bf.get("Mesh", mesh, "totloop") if bf.has("Mesh", "totloop") else bf.get("Mesh", mesh, "corners_num")
    offsets_ptr = bf.get("Mesh", mesh, "poly_offset_indices") if bf.has("Mesh", "poly_offset_indices") else 0
    if offsets_ptr:
        offsets = bf.array(offsets_ptr, "i4", npoly + 1, f"mesh {label!r} face offsets").astype(np.int64)
    else:
        mpoly = _pointer_or_layer(bf, mesh, "mpoly", pdata, CD_MPOLY)
        hit = bf.resolve(mpoly)
        if hit is None:
            raise UnsupportedFeatureError(None, f"mesh {label!r}: no polygons in a layout this reader knows")
        rec = bf.records("MPoly", hit[1], npoly)
        start, count = rec["loopstart"].astype(np.int64), rec["totloop"].astype(np.int64)
        if (start[1:] != start[:-1] + count[:-1]).any():
            order = np.argsort(start, kind="stable")
            start, count = start[order], count[order]
        offsets = np.append(start, start[-1] + count[-1])
    mloop = _pointer_or_layer(bf, mesh, "mloop", ldata, CD_MLOOP)
    if mloop:
        hit = bf.resolve(mloop)
        if hit is None:
            raise CorruptFileError(None, f"mesh {label!r}: loop data block missing")
        corner = bf.records("MLoop", hit[1], nloop)["v"].astype(np.int64)
    else:
        ptr = _pointer_or_layer(bf, mesh, "", ldata, -1, ".corner_vert") or _attribute(bf, mesh, ".corner_vert")
        if not ptr:
            raise UnsupportedFeatureError(None, f"mesh {label!r}: no face corners in a layout this reader knows")
        corner = bf.array(ptr, "i4", nloop, f"mesh {label!r} corners").astype(np.int64)
    counts = np.diff(offsets)
    if offsets[0] != 0 or (counts < 0).any() or offsets[-1] > len(corner):
        raise CorruptFileError(None, f"mesh {label!r}: face offsets do not index its {len(corner)} corners")
    if len(corner) and (corner.min() < 0 or corner.max() >= nv):
        raise CorruptFileError(None, f"mesh {label!r}: corner vertex index out of range [0, {nv})")
    n_tri = np.maximum(counts - 2, 0)
    first = np.repeat(offsets[:-1], n_tri)
    k = np.arange(int(n_tri.sum())) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri)
    return np.stack([corner[first], corner[first + k + 1], corner[first + k + 2]], axis=1)


def _tessfaces(bf: BlendFile, mesh: int, label: str, nv: int) -> np.ndarray:
    """Triangles of the legacy ``MFace`` list (files saved before 2.63 have no polygons)."""
    nface = bf.get("Mesh", mesh, "totface") if bf.has("Mesh", "totface") else 0
    hit = bf.resolve(bf.get("Mesh", mesh, "mface")) if nface > 0 and bf.has("Mesh", "mface") else None
    if hit is None:
        return np.zeros((0, 3), np.int64)
    rec = bf.records("MFace", hit[1], nface)
    v = np.stack([rec[k].astype(np.int64) for k in ("v1", "v2", "v3", "v4")], axis=1)
    if v.max() >= nv:
        raise CorruptFileError(None, f"mesh {label!r}: face vertex index out of range [0, {nv})")
    quads = v[v[:, 3] != 0]  # v4 == 0 marks a triangle
    return np.concatenate([v[:, :3], quads[:, [0, 2, 3]]])


def _weights(bf: BlendFile, mesh: int, label: str, nv: int, vdata):
    empty = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
    ptr = _pointer_or_layer(bf, mesh, "dvert", vdata, CD_MDEFORMVERT)
    hit = bf.resolve(ptr)
    if hit is None or not nv:
        return empty
    dv = bf.records("MDeformVert", hit[1], nv)
    tot = dv["totweight"].astype(np.int64)
    # Each vertex's weights are their own block: map every dw address to
    # its file offset, then gather all (group, weight) pairs at once.
    starts = np.zeros(nv, np.int64)
    for k, (addr, n) in enumerate(zip(dv["dw"].tolist(), tot.tolist())):
        if n <= 0 or not addr:
            tot[k] = 0
            continue
        w = bf.resolve(addr)
        if w is None or w[1] + 8 * n > w[0].offset + w[0].length:
            raise CorruptFileError(None, f"mesh {label!r}: vertex {k} weights point outside the file's blocks")
        starts[k] = w[1]
    if not tot.sum():
        return empty
    vertex = np.repeat(np.arange(nv), tot)
    at = np.repeat(starts, tot) + 8 * (np.arange(int(tot.sum())) - np.repeat(np.cumsum(tot) - tot, tot))
    raw = np.frombuffer(bf.data, np.uint8)
    rows = np.ascontiguousarray(raw[at[:, None] + np.arange(8)])
    group = rows[:, :4].copy().view(bf.endian + "i4").ravel().astype(np.int64)
    weight = rows[:, 4:].copy().view(bf.endian + "f4").ravel().astype(np.float64)
    return vertex, group, weight
