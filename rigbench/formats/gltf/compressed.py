"""Decoders for compressed glTF: KHR_draco_mesh_compression and EXT/KHR_meshopt_compression.

Draco (DracoPy) replaces a primitive's accessors: the decoded attributes and
faces are stored on the ``Document`` as accessor overrides, cast to each
accessor's component type so that ``normalized`` and the rest of the reader
treat them exactly like plain data. meshopt (the ``meshopt`` package)
replaces a bufferView's bytes: the decoded rows are what the uncompressed
file would hold in that view. KHR_mesh_quantization needs no decoder
(integer positions and normals are ordinary accessors).

Both libraries are imported on first use; errors carry no path (the loader adds it).
"""

from __future__ import annotations

import numpy as np

from ...errors import CorruptFileError, UnsupportedFeatureError

__all__ = ["DRACO", "MESHOPT", "decode_draco_primitive", "decode_meshopt_view"]

DRACO = "KHR_draco_mesh_compression"
MESHOPT = ("EXT_meshopt_compression", "KHR_meshopt_compression")

_MODES = {"ATTRIBUTES", "TRIANGLES", "INDICES"}
_FILTERS = {"NONE", "OCTAHEDRAL", "QUATERNION", "EXPONENTIAL", "COLOR"}
# A decoded view may be far larger than its compressed bytes; cap what one
# header can make us allocate (1 GiB).
_MAX_DECODED = 2**30


def _library(name: str, ext: str):
    try:
        return __import__(name)
    except ImportError as err:
        raise UnsupportedFeatureError(None, f"requires {ext} and the {name} decoder is not installed") from err


def decode_meshopt_view(view: dict, ext: dict, buffers: list, where: str) -> bytes:
    """The plain bytes of a meshopt-compressed bufferView (``count * byteStride`` bytes)."""
    name = next(e for e in MESHOPT if e in (view.get("extensions") or {}))
    meshopt = _library("meshopt", name)
    fields = {}
    for key in ("buffer", "byteLength", "byteStride", "count"):
        value = ext.get(key)
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise CorruptFileError(None, f"{where}.extensions.{name}.{key} is {value!r}")
        fields[key] = value
    offset = ext.get("byteOffset", 0)
    if not isinstance(offset, int) or isinstance(offset, bool) or offset < 0:
        raise CorruptFileError(None, f"{where}.extensions.{name}.byteOffset is {offset!r}")
    mode, filt = ext.get("mode"), ext.get("filter", "NONE")
    if mode not in _MODES or filt not in _FILTERS:
        raise CorruptFileError(None, f"{where}.extensions.{name} mode {mode!r} / filter {filt!r} unknown")
    b = fields["buffer"]
    if b >= len(buffers) or buffers[b] is None:
        raise CorruptFileError(None, f"{where}.extensions.{name}.buffer {b} is not a loaded buffer")
    src = buffers[b]
    end = offset + fields["byteLength"]
    if end > len(src):
        raise CorruptFileError(None, f"{where} meshopt data spans bytes {offset}..{end}, past buffer {b} ({len(src)})")
    count, stride = fields["count"], fields["byteStride"]
    if count * stride > _MAX_DECODED or (stride == 0 and count):
        raise CorruptFileError(None, f"{where} meshopt count {count} x byteStride {stride} is absurd")
    try:
        out = meshopt.decode_gltf_buffer(bytes(src[offset:end]), count, stride, mode,
                                         None if filt == "NONE" else filt)
    except (ValueError, RuntimeError) as err:
        raise CorruptFileError(None, f"{where} meshopt data does not decode: {err}") from err
    raw = np.ascontiguousarray(out).tobytes()
    if len(raw) != count * stride:
        raise CorruptFileError(None, f"{where} meshopt decoded {len(raw)} bytes, expected {count * stride}")
    return raw


def decode_draco_primitive(doc, prim: dict, where: str) -> None:
    """Decode a Draco primitive into ``doc.overrides`` (accessor index -> (count, n) array).

    ``doc`` is a ``container.Document``; its ``view_bytes`` gives the compressed bytes.
    """
    ext = (prim.get("extensions") or {}).get(DRACO)
    if not isinstance(ext, dict):
        raise CorruptFileError(None, f"{where}.extensions.{DRACO} is not an object")
    attrs = prim.get("attributes") or {}
    targets = [prim.get("indices"), *(attrs.get(name) for name in ext.get("attributes") or {})]
    if all(t in doc.overrides for t in targets if t is not None):
        return  # another primitive shared these accessors and already decoded them
    dracopy = _library("DracoPy", DRACO)
    raw, _ = doc.view_bytes(ext.get("bufferView"), f"{where}.extensions.{DRACO}")
    try:
        mesh = dracopy.decode(bytes(raw))
    except Exception as err:  # DracoPy raises its own exception types for a bad stream
        raise CorruptFileError(None, f"{where} Draco data does not decode: {type(err).__name__}: {err}") from err
    n = len(mesh.points)
    ids = ext.get("attributes")
    if not isinstance(ids, dict):
        raise CorruptFileError(None, f"{where}.extensions.{DRACO}.attributes is not an object")
    for name, uid in ids.items():
        if name not in attrs:
            continue
        attr = mesh.get_attribute_by_unique_id(uid) if isinstance(uid, int) and not isinstance(uid, bool) else None
        if attr is None:
            raise CorruptFileError(None, f"{where} Draco attribute {name} (id {uid!r}) is not in the stream")
        data = np.asarray(attr["data"])
        data = data.reshape(n, -1) if data.size else np.zeros((n, 0))
        doc.overrides[attrs[name]] = _as_accessor(doc, attrs[name], data, f"{where} {name}")
    if prim.get("indices") is not None:
        faces = np.asarray(mesh.faces, np.int64).reshape(-1, 1)
        doc.overrides[prim["indices"]] = _as_accessor(doc, prim["indices"], faces, f"{where} indices")


def _as_accessor(doc, index: object, data: np.ndarray, where: str) -> np.ndarray:
    """Decoded ``data`` shaped and typed as accessor ``index`` declares it."""
    dtype, width, count = doc.layout(index)
    if data.shape[1] != width or count != len(data):
        raise CorruptFileError(
            None, f"{where}: Draco gives {data.shape[0]} x {data.shape[1]}, accessor {index} says {count} x {width}"
        )
    if dtype.kind in "iu" and data.dtype.kind == "f":
        raise CorruptFileError(None, f"{where}: Draco gives floats for integer accessor {index}")
    return data.astype(dtype, copy=False)
