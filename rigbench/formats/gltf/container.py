"""glTF 2.0 containers and accessors: GLB chunks, JSON, buffers, typed arrays.

Parses the JSON with ``jsondoc.decode_json`` (only the parts the loader
reads) and the buffers with numpy rather than pygltflib: pygltflib builds a dataclass per JSON object
and copies buffers (about 1.6 s for a 2.4 MB character), while this reads the
same file in a few milliseconds and lets every bounds check name the
offending value.

Errors carry no path (``CorruptFileError(None, ...)``); the loader adds it.
"""

from __future__ import annotations

import base64
import binascii
import struct
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from ...errors import CorruptFileError, UnsupportedFeatureError, UnsupportedFormatError
from ..archive import sibling_bytes
from .compressed import MESHOPT, decode_meshopt_view
from .jsondoc import decode_json

__all__ = ["DTYPES", "SHAPES", "Document", "parse"]

GLB_MAGIC = b"glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942

DTYPES = {
    5120: np.dtype("i1"),
    5121: np.dtype("u1"),
    5122: np.dtype("<i2"),
    5123: np.dtype("<u2"),
    5125: np.dtype("<u4"),
    5126: np.dtype("<f4"),
}
# type -> (columns, rows); a column of a matrix starts on a 4-byte boundary.
SHAPES = {
    "SCALAR": (1, 1),
    "VEC2": (1, 2),
    "VEC3": (1, 3),
    "VEC4": (1, 4),
    "MAT2": (2, 2),
    "MAT3": (3, 3),
    "MAT4": (4, 4),
}
# An accessor with no bufferView is all zeros of its count; cap what such a
# header can make us allocate (2**28 components = 1 GiB of float32).
_MAX_ZERO_COMPONENTS = 2**28


@dataclass
class Document:
    """A parsed glTF: the JSON object and the bytes of each buffer (None if not loaded).

    overrides: accessor index -> decoded (count, n) array (Draco primitives);
    views: bufferView index -> decoded bytes (meshopt views), filled on first read.
    """

    json: dict
    buffers: list[bytes | memoryview | None]
    overrides: dict[int, np.ndarray] = field(default_factory=dict)
    views: dict[int, bytes] = field(default_factory=dict)

    def list(self, key: str) -> list:
        value = self.json.get(key, [])
        if not isinstance(value, list):
            raise CorruptFileError(None, f"glTF {key!r} is {type(value).__name__}, not a list")
        return value

    def item(self, key: str, index: object) -> dict:
        """``json[key][index]`` with the index checked."""
        items = self.list(key)
        if type(index) is int and 0 <= index < len(items) and type(items[index]) is dict:
            return items[index]  # (the common case, checked in one go: this runs per accessor)
        if not isinstance(index, int) or isinstance(index, bool) or not 0 <= index < len(items):
            raise CorruptFileError(None, f"{key} index {index!r} out of range [0, {len(items)})")
        item = items[index]
        if not isinstance(item, dict):
            raise CorruptFileError(None, f"{key}[{index}] is not an object")
        return item

    def accessor(self, index: object) -> np.ndarray:
        """Accessor ``index`` as an (count, n) array (matrices: (count, 4, 4) etc.).

        The array may be a read-only view of the buffer: copy it to change it.
        Integer data stays integer unless ``normalized``, which maps it to
        float32 in [0, 1] or [-1, 1]; sparse substitution is applied.
        """
        return _read_accessor(self, index)

    def layout(self, index: object) -> tuple[np.dtype, int, int]:
        """(component dtype, components per element, count) that accessor ``index`` declares."""
        acc = self.item("accessors", index)
        dtype = DTYPES.get(_key(acc.get("componentType")))
        shape = SHAPES.get(_key(acc.get("type")))
        if dtype is None or shape is None:
            raise CorruptFileError(None, f"accessors[{index}] has an unknown componentType or type")
        return dtype, shape[0] * shape[1], _int_field(acc, "count", f"accessors[{index}]")

    def view_bytes(self, index: object, where: str) -> tuple[memoryview, int | None]:
        """(bytes of bufferView ``index``, its byteStride or None), decoded and bounds checked."""
        return _view_bytes(self, index, where)


def parse(path: Path, data: bytes) -> Document:
    """Split GLB or JSON glTF bytes into a ``Document`` with its buffers loaded."""
    head = data[:4]
    if head == GLB_MAGIC or (len(data) < 4 and GLB_MAGIC.startswith(data)):
        doc_json, bin_chunk = _split_glb(data)
    elif data.lstrip(b"\xef\xbb\xbf \t\r\n")[:1] == b"{":
        doc_json, bin_chunk = decode_json(data), None
    else:
        raise UnsupportedFormatError(None, f"not a glTF file: starts with {head!r}, not 'glTF' or '{{'")
    if not isinstance(doc_json, dict):
        raise CorruptFileError(None, "glTF JSON is not an object")
    asset = doc_json.get("asset")
    version = str(asset.get("version", "2.0")) if isinstance(asset, dict) else "2.0"
    if not version.startswith("2"):
        raise UnsupportedFeatureError(None, f"glTF version {version!r} (only 2.x is supported)")
    doc = Document(doc_json, [])
    doc.buffers = [_load_buffer(path, k, b, bin_chunk) for k, b in enumerate(doc.list("buffers"))]
    return doc


def _split_glb(data: bytes) -> tuple[object, memoryview | None]:
    """(JSON object, BIN chunk bytes or None) of a GLB; every length checked."""
    if len(data) < 12:
        raise CorruptFileError(None, f"truncated GLB: {len(data)} bytes, header needs 12")
    _, version, length = struct.unpack_from("<4sII", data, 0)
    if version != 2:
        raise UnsupportedFeatureError(None, f"GLB container version {version} (only 2 is supported)")
    if length > len(data):
        raise CorruptFileError(None, f"truncated GLB: header says {length} bytes, file has {len(data)}")
    pos, chunks = 12, []
    while pos < length:
        if pos + 8 > length:
            raise CorruptFileError(None, f"truncated GLB chunk header at byte {pos}")
        size, kind = struct.unpack_from("<II", data, pos)
        if pos + 8 + size > length:
            raise CorruptFileError(None, f"GLB chunk at byte {pos} claims {size} bytes, past the end ({length})")
        # A view, not a copy: the BIN chunk is most of the file.
        chunks.append((kind, memoryview(data)[pos + 8 : pos + 8 + size]))
        pos += 8 + size
        # Chunk lengths should include the padding to 4 bytes; some writers
        # leave it out, so skip it when the next header is found after it.
        pad = -size % 4
        if pad and pos + pad + 8 <= length and struct.unpack_from("<I", data, pos + pad + 4)[0] == CHUNK_BIN:
            pos += pad
    if not chunks or chunks[0][0] != CHUNK_JSON:
        raise CorruptFileError(None, "GLB does not start with a JSON chunk")
    bin_chunk = next((c for kind, c in chunks[1:] if kind == CHUNK_BIN), None)
    return decode_json(bytes(chunks[0][1])), bin_chunk


def _load_buffer(path: Path, k: int, buf: object, bin_chunk: memoryview | None) -> bytes | memoryview | None:
    if not isinstance(buf, dict):
        raise CorruptFileError(None, f"buffers[{k}] is not an object")
    length = buf.get("byteLength", 0)
    if not isinstance(length, int) or length < 0:
        raise CorruptFileError(None, f"buffers[{k}].byteLength is {length!r}")
    uri = buf.get("uri")
    if uri is None:
        ext = (buf.get("extensions") or {})
        if any((ext.get(e) or {}).get("fallback") for e in MESHOPT):
            return None  # a placeholder for meshopt data: its views are decoded from another buffer
        if k != 0 or bin_chunk is None:
            raise CorruptFileError(None, f"buffers[{k}] has no uri and there is no GLB BIN chunk for it")
        data = bin_chunk
    elif not isinstance(uri, str):
        raise CorruptFileError(None, f"buffers[{k}].uri is {type(uri).__name__}, not a string")
    elif uri.startswith("data:"):
        header, _, payload = uri.partition(",")
        if not header.endswith(";base64"):
            raise UnsupportedFeatureError(None, f"buffers[{k}] data URI is not base64 ({header[:40]!r})")
        try:
            data = base64.b64decode(payload, validate=True)
        except (binascii.Error, ValueError) as err:
            raise CorruptFileError(None, f"buffers[{k}] data URI is not valid base64") from err
    else:
        data = _read_external(path, k, uri)
    if len(data) < length:
        raise CorruptFileError(None, f"buffers[{k}] has {len(data)} bytes, byteLength says {length}")
    return data


def _read_external(path: Path, k: int, uri: str) -> bytes:
    if "://" in uri or uri.startswith(("/", "\\")):
        raise UnsupportedFeatureError(None, f"buffers[{k}] uri {uri!r} is not a relative file path")
    try:
        # Next to the file on disk, or inside the same archive for a member.
        return sibling_bytes(path, unquote(uri))
    except FileNotFoundError as err:
        raise CorruptFileError(None, f"external buffer {uri!r} not found next to the file") from err
    except OSError as err:
        raise CorruptFileError(None, f"cannot read external buffer {uri!r}: {err.strerror or err}") from err


def _key(value: object) -> object:
    """``value`` if it can be a dict key, else None (JSON may hold a list anywhere)."""
    return value if isinstance(value, (int, str)) else None


def _int_field(obj: dict, key: str, where: str, default: int | None = None) -> int:
    value = obj.get(key, default)
    if type(value) is int and value >= 0:
        return value
    if not isinstance(value, int) or isinstance(value, bool) or value < 0:
        raise CorruptFileError(None, f"{where}.{key} is {value!r}, not a non-negative integer")
    return value


def _view_bytes(doc: Document, index: object, where: str) -> tuple[memoryview, int | None]:
    """(bytes of bufferView ``index``, its byteStride or None), bounds checked."""
    view = doc.item("bufferViews", index)
    name = f"bufferViews[{index}]"
    exts = view.get("extensions")
    ext = next((exts[e] for e in MESHOPT if e in exts), None) if isinstance(exts, dict) else None
    if ext is not None:
        # The plain bytes exist only compressed: decode once, keep for later accessors.
        if index not in doc.views:
            if not isinstance(ext, dict):
                raise CorruptFileError(None, f"{name} meshopt extension is not an object")
            doc.views[index] = decode_meshopt_view(view, ext, doc.buffers, name)
        stride = view.get("byteStride") or ext.get("byteStride")
        return memoryview(doc.views[index]), stride
    b = _int_field(view, "buffer", name)
    if b >= len(doc.buffers):
        raise CorruptFileError(None, f"{name}.buffer {b} out of range [0, {len(doc.buffers)})")
    buf = doc.buffers[b]
    if buf is None:
        # Only meshopt fallback buffers are left unloaded: a view of one
        # without the extension has no data anywhere.
        raise CorruptFileError(None, f"{where} reads meshopt fallback buffer {b} through a plain bufferView")
    offset = _int_field(view, "byteOffset", name, 0)
    length = _int_field(view, "byteLength", name)
    if offset + length > len(buf):
        raise CorruptFileError(
            None, f"{name} spans bytes {offset}..{offset + length}, past the end of buffer {b} ({len(buf)})"
        )
    stride = view.get("byteStride")
    if stride is not None and (not isinstance(stride, int) or stride <= 0):
        raise CorruptFileError(None, f"{name}.byteStride is {stride!r}")
    return memoryview(buf)[offset : offset + length], stride


def _strided(raw: memoryview, offset: int, stride: int | None, count: int, dtype: np.dtype,
             cols: int, rows: int, where: str) -> np.ndarray:
    """(count, cols*rows) array of ``dtype`` over ``raw`` (a read-only view where the layout allows; bounds checked)."""
    col_bytes = rows * dtype.itemsize
    col_stride = col_bytes if cols == 1 else (col_bytes + 3) // 4 * 4
    elem = col_stride * (cols - 1) + col_bytes
    stride = stride or col_stride * cols
    if stride < elem:
        raise CorruptFileError(None, f"{where} byteStride {stride} is smaller than its element ({elem} bytes)")
    if count and offset + stride * (count - 1) + elem > len(raw):
        raise CorruptFileError(
            None,
            f"{where} needs bytes {offset}..{offset + stride * (count - 1) + elem} "
            f"of a {len(raw)}-byte bufferView",
        )
    if count == 0:
        return np.zeros((0, cols * rows), dtype)
    out = np.ndarray(
        (count, cols, rows), dtype, buffer=raw, offset=offset,
        strides=(stride, col_stride, dtype.itemsize),
    )
    # No copy: every reader converts (astype, concatenate) what it keeps, and the view
    # saves a copy of each vertex attribute (a third of a small character's load).
    return out.reshape(count, cols * rows)


def _read_accessor(doc: Document, index: object) -> np.ndarray:
    acc = doc.item("accessors", index)
    where = f"accessors[{index}]"
    dtype = DTYPES.get(_key(acc.get("componentType")))
    if dtype is None:
        raise CorruptFileError(None, f"{where}.componentType {acc.get('componentType')!r} is not a glTF type")
    shape = SHAPES.get(_key(acc.get("type")))
    if shape is None:
        raise CorruptFileError(None, f"{where}.type {acc.get('type')!r} is not a glTF type")
    cols, rows = shape
    count = _int_field(acc, "count", where)
    if _key(index) in doc.overrides:
        values = doc.overrides[index].copy()
    elif "bufferView" in acc:
        raw, stride = _view_bytes(doc, acc["bufferView"], where)
        values = _strided(raw, _int_field(acc, "byteOffset", where, 0), stride, count, dtype, cols, rows, where)
    else:
        if count * cols * rows > _MAX_ZERO_COMPONENTS:
            raise CorruptFileError(None, f"{where} has count {count} and no bufferView")
        values = np.zeros((count, cols * rows), dtype)
    if "sparse" in acc:
        values = np.array(values)  # writable
        _apply_sparse(doc, acc["sparse"], values, dtype, cols, rows, where)
    if acc.get("normalized") and dtype.kind in "iu":
        values = _normalize(values)
    if cols > 1:
        # glTF matrices are column-major: element [c, r] is row r of column c.
        values = values.reshape(count, cols, rows).transpose(0, 2, 1)
    return values


def _apply_sparse(doc: Document, sparse: object, values: np.ndarray, dtype: np.dtype,
                  cols: int, rows: int, where: str) -> None:
    if not isinstance(sparse, dict):
        raise CorruptFileError(None, f"{where}.sparse is not an object")
    n = _int_field(sparse, "count", f"{where}.sparse")
    idx_spec, val_spec = sparse.get("indices"), sparse.get("values")
    if not isinstance(idx_spec, dict) or not isinstance(val_spec, dict):
        raise CorruptFileError(None, f"{where}.sparse lacks indices or values")
    idx_dtype = DTYPES.get(_key(idx_spec.get("componentType")))
    if idx_dtype is None or idx_dtype.kind != "u":
        raise CorruptFileError(None, f"{where}.sparse.indices.componentType {idx_spec.get('componentType')!r}")
    raw, _ = _view_bytes(doc, idx_spec.get("bufferView"), f"{where}.sparse.indices")
    idx = _strided(raw, _int_field(idx_spec, "byteOffset", where, 0), None, n, idx_dtype, 1, 1,
                   f"{where}.sparse.indices")[:, 0].astype(np.int64)
    raw, _ = _view_bytes(doc, val_spec.get("bufferView"), f"{where}.sparse.values")
    vals = _strided(raw, _int_field(val_spec, "byteOffset", where, 0), None, n, dtype, cols, rows,
                    f"{where}.sparse.values")
    if n and (idx.max() >= len(values)):
        raise CorruptFileError(None, f"{where}.sparse index {int(idx.max())} >= count {len(values)}")
    values[idx] = vals


def _normalize(values: np.ndarray) -> np.ndarray:
    """glTF normalized integers to float32: unsigned / max, signed / max clamped at -1."""
    info = np.iinfo(values.dtype)
    out = values.astype(np.float32) / np.float32(info.max)
    return np.maximum(out, -1.0) if info.min < 0 else out
