"""FBX node trees and their two encodings: binary 7400 and ASCII 7400.

A tree is ``Node(name, props, children)``. Property types follow the Python
value: ``bool`` -> C, ``int`` -> I (int32), ``Id`` -> L (int64: object ids),
``float`` -> D, ``str`` -> S, ``bytes`` -> R, ``ObjName`` -> S (``Name\\0\\1Class``
in binary, ``Class::Name`` in ASCII), 1-D ``np.ndarray`` -> typed array
(float64 d, float32 f, int32 i, int64 l). Binary arrays of 1 KiB or more
are zlib-compressed (encoding 1), as the FBX SDK writes big arrays. Binary files
end with the SDK's footer; the ``FileId``/``CreationTime`` pair the writer
puts at the top level is the fixed pair the SDK accepts for that footer.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field

import numpy as np

__all__ = ["CREATION_TIME", "FILE_ID", "Id", "Node", "ObjName", "encode_ascii", "encode_binary"]

VERSION = 7400
_MAGIC = b"Kaydara FBX Binary  \x00\x1a\x00"
_NULL = b"\x00" * 13  # the null record closing a child list (32-bit offsets, < 7500)
_FOOTER_ID = bytes.fromhex("fabcab09d0c8d466b176fb831cf7267e")
_FOOTER_MAGIC = bytes.fromhex("f85a8c6adef5d97eece90ce3758f290b")
FILE_ID = bytes.fromhex("28b32aebb624ccc2bfc8b02aa92bfcf1")
CREATION_TIME = "1970-01-01 10:00:00:000"
# Bytes; smaller arrays (matrices, short clusters) stay raw: deflating them
# costs more time than the few bytes it saves.
_COMPRESS_FROM = 1024
_ARRAY_CODES = {np.dtype("<f8"): b"d", np.dtype("<f4"): b"f", np.dtype("<i4"): b"i", np.dtype("<i8"): b"l"}


class Id(int):
    """An int64 property (object ids and connection ends)."""


@dataclass(frozen=True)
class ObjName:
    """An object's name property: ``Class::Name`` in ASCII, ``Name\\0\\1Class`` in binary."""

    cls: str
    name: str


@dataclass(eq=False)
class Node:
    name: str
    props: list = field(default_factory=list)
    children: list[Node] = field(default_factory=list)

    def add(self, name: str, *props, children: list[Node] | None = None) -> Node:
        """Append a child record and return it."""
        child = Node(name, list(props), children or [])
        self.children.append(child)
        return child


# -- binary ------------------------------------------------------------------


def _prop_binary(p) -> bytes:
    if isinstance(p, bool):
        return b"C" + (b"\x01" if p else b"\x00")
    if isinstance(p, Id):
        return b"L" + struct.pack("<q", p)
    if isinstance(p, int):
        return b"I" + struct.pack("<i", p)
    if isinstance(p, float):
        return b"D" + struct.pack("<d", p)
    if isinstance(p, ObjName):
        raw = p.name.encode("utf-8") + b"\x00\x01" + p.cls.encode("utf-8")
        return b"S" + struct.pack("<I", len(raw)) + raw
    if isinstance(p, str):
        raw = p.encode("utf-8")
        return b"S" + struct.pack("<I", len(raw)) + raw
    if isinstance(p, bytes):
        return b"R" + struct.pack("<I", len(p)) + p
    if isinstance(p, np.ndarray):
        a = np.ascontiguousarray(p, dtype=p.dtype.newbyteorder("<"))
        code = _ARRAY_CODES.get(a.dtype)
        if code is None or a.ndim != 1:
            raise TypeError(f"no FBX array type for {a.dtype} of shape {a.shape}")
        raw = a.tobytes()
        encoding = 0
        if len(raw) >= _COMPRESS_FROM:
            packed = zlib.compress(raw, 1)
            if len(packed) < len(raw):
                raw, encoding = packed, 1
        return code + struct.pack("<III", len(a), encoding, len(raw)) + raw
    raise TypeError(f"no FBX property type for {type(p).__name__}")


def _node_binary(node: Node, out: bytearray) -> None:
    start = len(out)
    name = node.name.encode("ascii")
    props = b"".join(_prop_binary(p) for p in node.props)
    out += struct.pack("<IIIB", 0, len(node.props), len(props), len(name)) + name + props
    # The SDK closes a child list with a null record, and writes one for a
    # record with neither properties nor children (Properties70: {} empty).
    if node.children or not node.props:
        for child in node.children:
            _node_binary(child, out)
        out += _NULL
    struct.pack_into("<I", out, start, len(out))  # end offsets are absolute


def encode_binary(top: list[Node]) -> bytes:
    """A binary FBX 7400 file of the top-level records ``top``."""
    out = bytearray(_MAGIC + struct.pack("<I", VERSION))
    for node in top:
        _node_binary(node, out)
    out += _NULL
    out += _FOOTER_ID
    pad = -len(out) % 16 or 16
    out += b"\x00" * pad + struct.pack("<I", VERSION) + b"\x00" * 120 + _FOOTER_MAGIC
    return bytes(out)


# -- ASCII -------------------------------------------------------------------


def _quote(s: str) -> str:
    # The ASCII grammar has no escapes but &quot;; a newline would end the token.
    return '"' + s.replace('"', "&quot;").replace("\n", " ").replace("\r", " ") + '"'


def _prop_ascii(p) -> str:
    if isinstance(p, bool):
        return "T" if p else "F"
    if isinstance(p, int):
        return str(int(p))
    if isinstance(p, float):
        return repr(p)  # shortest text that reads back to the same double
    if isinstance(p, ObjName):
        return _quote(f"{p.cls}::{p.name}")
    if isinstance(p, str):
        return _quote(p)
    if isinstance(p, bytes):
        return _quote(p.decode("latin-1"))
    raise TypeError(f"no ASCII FBX spelling for {type(p).__name__}")


def _array_ascii(a: np.ndarray) -> str:
    values = a.tolist()
    text = ",".join(map(repr, values)) if a.dtype.kind == "f" else ",".join(map(str, values))
    return f"*{len(values)} {{\n\ta: {text}\n}}"


def _node_ascii(node: Node, depth: int, lines: list[str]) -> None:
    tab = "\t" * depth
    arrays = [p for p in node.props if isinstance(p, np.ndarray)]
    if arrays:  # 7.x arrays stand alone: Name: *N { a: ... }
        body = _array_ascii(arrays[0]).replace("\n", "\n" + tab)
        lines.append(f"{tab}{node.name}: {body}")
        return
    head = f"{tab}{node.name}: " + ", ".join(_prop_ascii(p) for p in node.props)
    if node.children or not node.props:
        lines.append(head.rstrip() + " {")
        for child in node.children:
            _node_ascii(child, depth + 1, lines)
        lines.append(tab + "}")
    else:
        lines.append(head)


def encode_ascii(top: list[Node]) -> bytes:
    """An ASCII FBX 7400 file of the top-level records ``top``."""
    lines = ["; FBX 7.4.0 project file", "; Created by rigbench", "; " + "-" * 50, ""]
    for node in top:
        _node_ascii(node, 0, lines)
    return ("\n".join(lines) + "\n").encode("utf-8")
