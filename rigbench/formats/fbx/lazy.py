"""The binary parser's shortcuts for what is read lazily (a mixin of ``binary._Parser``).

Objects under ``Objects`` of the common shape (props ``L id, S name, S
subtype``) are built without the record loop, their records parsed on first
read; a ``Properties70`` block, or an object's ``Properties70`` children,
can give just the properties a reader asks for (``select``), stepping over
the others' records by their extents. Whatever these do not handle goes
through the record loop (``records``), which reads it or raises its
``CorruptFileError``.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Collection
from functools import partial

import numpy as np

from ...errors import CorruptFileError
from .nodes import DeferredFbxNode, FbxNode

__all__ = ["LazyReads", "decode_text", "scalars"]

_I32 = struct.Struct("<i").unpack_from
_U32 = struct.Struct("<I").unpack_from
_I64 = struct.Struct("<q").unpack_from
_F64 = struct.Struct("<d").unpack_from


class LazyReads:
    """Methods of ``binary._Parser`` (which holds ``data``, ``head``, ``head_len``, the caches and ``records``)."""

    def object_record(self, pos: int, rec_end: int, depth: int, out: list) -> None:
        """Append the record ``[pos, rec_end)`` directly under ``Objects`` to ``out``.

        The common shape (props ``L id, S name, S subtype`` and children,
        parsed lazily) is read here without the record loop; any other
        shape goes through it. The caller has checked the header.
        """
        data, head_len = self.data, self.head_len
        _, n_props, props_len, name_len = self.head(data, pos)
        name_at = pos + head_len
        at = name_at + name_len
        props_end = at + props_len
        raw_name = data[name_at:at]
        if (self.lazy and n_props == 3 and props_len >= 19 and props_end < rec_end and data[at] == 76
                and data[at + 9] == 83 and raw_name != b"C" and raw_name != b"Connect"):
            (length,) = _U32(data, at + 10)
            second = at + 14 + length
            if second + 5 <= props_end and data[second] == 83 and second + 5 + _U32(data, second + 1)[0] == props_end:
                name = self.name(raw_name)
                props = [_I64(data, at + 1)[0], self.string(data[at + 14:second]),
                         self.string(data[second + 5:props_end])]
                parse = partial(self.subtree, props_end, rec_end, depth + 1, "Objects")
                out.append(DeferredFbxNode(name, props, parse,
                                           partial(self.object_select, props_end, rec_end, depth + 1, "Objects")))
                return
        self.records(pos, rec_end, depth, out, "Objects", single=True)

    def chain(self, pos: int, end: int) -> list[tuple[int, int, int, int, int, bytes]] | None:
        """The records in ``[pos, end)`` up to their null record, each as ``(start, end, n_props,
        props_len, props_at, raw name)``, read from the headers alone. None when they do not chain
        cleanly to that null record: the caller then leaves the block to the record loop, which
        names what is wrong.
        """
        data, head, head_len = self.data, self.head, self.head_len
        out = []
        while pos + head_len <= end:
            rec_end, n_props, props_len, name_len = head(data, pos)
            if rec_end == 0:
                if n_props or props_len or name_len or pos + head_len != end:
                    return None
                return out
            props_at = pos + head_len + name_len
            if not (pos < rec_end <= end and props_at + props_len <= rec_end):
                return None
            out.append((pos, rec_end, n_props, props_len, props_at, data[pos + head_len:props_at]))
            pos = rec_end
        return None

    def name(self, raw: bytes) -> str:
        """A record name's text, through the parser's cache of names."""
        name = self.names.get(raw)
        if name is None:
            name = self.names[raw] = raw.decode("latin-1")
        return name

    def string(self, raw: bytes) -> str:
        """A string property's text, through the cache of short strings (as the record loop does)."""
        text = self.strings.get(raw)
        if text is None:
            text = decode_text(raw)
            if len(raw) < 64:
                self.strings[raw] = text
        return text

    def select(self, pos: int, end: int, depth: int, top_name: str, names: Collection[str],
               read: str = "select") -> list[FbxNode] | None:
        """The records in ``[pos, end)`` whose first property is a string in ``names`` (a
        ``Properties70`` block's wanted properties); the others are stepped over, not read.
        None when the block's records do not chain cleanly to its null record: the
        caller then reads every record, which names what is wrong.
        """
        if read != "select":  # a Properties70 block holds no arrays or pose nodes
            return None
        # Its own walk rather than ``chain``: a Properties70 block is mostly records nobody wants,
        # and building a tuple for each of them made the whole FBX load measurably slower
        # (bench/bench_fbx.py, A/B).
        data, head, head_len, strings = self.data, self.head, self.head_len, self.strings
        out: list[FbxNode] = []
        while pos + head_len <= end:
            rec_end, n_props, props_len, name_len = head(data, pos)
            if rec_end == 0:
                if n_props or props_len or name_len or pos + head_len != end:
                    return None
                return out
            props_at = pos + head_len + name_len
            if not (pos < rec_end <= end and props_at + props_len <= rec_end):
                return None
            if n_props and props_len >= 5 and data[props_at] == 83:  # S
                (length,) = _U32(data, props_at + 1)
                raw = data[props_at + 5:props_at + 5 + length]
                text = strings.get(raw)
                if text is None:
                    text = decode_text(raw)
                if text in names:
                    props = None
                    if props_at + props_len == rec_end and n_props <= props_len:  # a leaf: read here
                        props = scalars(data, props_at, rec_end, n_props, self.string)
                    raw_name = data[pos + head_len:props_at]
                    if props is None or raw_name in self.skip_raw or raw_name in (b"C", b"Connect"):
                        self.records(pos, rec_end, depth, out, top_name, single=True)
                    else:
                        out.append(FbxNode(self.name(raw_name), props, []))
            pos = rec_end
        return None

    def object_select(self, pos: int, end: int, depth: int, top_name: str,
                      names: Collection[str], read: str = "select") -> list | dict | None:
        """``select`` over every ``Properties70`` record among the records in ``[pos, end)`` (an
        object's children), the others stepped over; None where a record does not chain
        cleanly or a ``Properties60`` block needs the plain reader.
        ``read``: ``"arrays"`` for ``object_arrays``, ``"pose"`` for ``pose_nodes`` instead."""
        if read == "arrays":
            return self.object_arrays(pos, end, names)
        if read == "pose":
            return self.pose_nodes(pos, end)
        chain = self.chain(pos, end)
        if chain is None:
            return None
        out: list[FbxNode] = []
        for _, rec_end, _, props_len, props_at, raw_name in chain:
            if raw_name == b"Properties60":
                return None
            if raw_name == b"Properties70" and raw_name not in self.skip_raw and props_at + props_len < rec_end:
                found = self.select(props_at + props_len, rec_end, depth + 1, top_name, names)
                if found is None:
                    return None
                out.extend(found)
        return out

    def object_arrays(self, pos: int, end: int, names: Collection[str]) -> dict[str, np.ndarray] | None:
        """The array of the first record called each of ``names`` among the records in ``[pos, end)``
        (an object's children), as ``find(name).array()`` reads it; the other records stepped over.

        A name with no record is absent. None, for the plain reader, where the records do not
        chain cleanly or a wanted record is not a leaf holding one well-formed typed array.
        """
        found = self.leaves(pos, end, names)
        if found is None:
            return None
        out = {}
        for name, props in found.items():
            if len(props) != 1 or not isinstance(props[0], np.ndarray):
                return None
            out[name] = props[0]
        return out

    def pose_nodes(self, pos: int, end: int) -> list[tuple[object, np.ndarray | None]] | None:
        """``(first prop of Node, Matrix array or None)`` of each ``PoseNode`` record among the records
        in ``[pos, end)`` (a Pose object's children) that has a ``Node`` record with props, in file
        order; None, for the plain reader, where ``leaves`` gives None for one of them."""
        chain = self.chain(pos, end)
        if chain is None:
            return None
        out: list[tuple[object, np.ndarray | None]] = []
        for _, rec_end, _, props_len, props_at, raw_name in chain:
            if raw_name != b"PoseNode":
                continue
            if raw_name in self.skip_raw:
                return None
            if props_at + props_len < rec_end:
                found = self.leaves(props_at + props_len, rec_end, _POSE_NODE)
                if found is None:
                    return None
                node, matrix = found.get("Node"), found.get("Matrix")
                if matrix is not None and any(isinstance(v, str) for v in matrix):
                    return None  # the plain reader's array() raises for it
                if node:  # a 6.x Matrix is 16 scalar props, array() reads both spellings
                    out.append((node[0], None if matrix is None else FbxNode("Matrix", matrix).array()))
        return out

    def leaves(self, pos: int, end: int, names: Collection[str]) -> dict[str, list] | None:
        """The props of the first record called each of ``names`` among the records in ``[pos, end)``,
        the others stepped over; absent names are left out. None, for the plain reader, where the
        records do not chain cleanly or a wanted record is not a leaf holding either one
        well-formed typed array or scalars and strings only (``scalars``)."""
        chain = self.chain(pos, end)
        if chain is None:
            return None
        data = self.data
        out: dict[str, list] = {}
        for _, rec_end, n_props, props_len, props_at, raw_name in chain:
            name = self.name(raw_name)
            if name not in names or name in out:
                continue
            if raw_name in self.skip_raw or props_at + props_len != rec_end or n_props > props_len:
                return None
            if n_props == 1 and props_len >= 13 and data[props_at] in _ARRAY_CODES:
                try:
                    prop, after = self.array(data[props_at], props_at + 1, rec_end, False)
                except CorruptFileError:
                    return None  # the plain reader raises it, or an earlier record's error
                if after != rec_end:
                    return None
                out[name] = [prop]
            else:
                props = scalars(data, props_at, rec_end, n_props, self.string)
                if props is None:
                    return None
                out[name] = props
        return out

_POSE_NODE = frozenset({"Node", "Matrix"})
_ARRAY_CODES = frozenset(b"fdlib")


def scalars(data: bytes, pos: int, end: int, n: int, string: Callable[[bytes], str]) -> list | None:
    """The ``n`` properties in ``[pos, end)`` when all are scalars or strings and fill it exactly
    (the record loop's decoding, for ``select``; ``string``: the parser's cached string decoder);
    None for anything else (arrays, raw bytes, a bad length)."""
    out: list = []
    push = out.append
    for _ in range(n):
        if pos >= end:
            return None
        code = data[pos]
        pos += 1
        if code == 83:  # S
            if pos + 4 > end:
                return None
            (length,) = _U32(data, pos)
            pos += 4
            push(string(data[pos:pos + length]))
            pos += length
        elif code == 68:  # D
            if pos + 8 > end:
                return None
            push(_F64(data, pos)[0])
            pos += 8
        elif code == 73:  # I
            if pos + 4 > end:
                return None
            push(_I32(data, pos)[0])
            pos += 4
        elif code == 76:  # L
            if pos + 8 > end:
                return None
            push(_I64(data, pos)[0])
            pos += 8
        else:
            return None
    return out if pos == end else None


def decode_text(raw: bytes) -> str:
    """A string property; object names ``Name\\0\\1Class`` become ``Class::Name``."""
    if b"\x00\x01" in raw:
        obj, cls = raw.split(b"\x00\x01", 1)
        return f"{cls.decode('utf-8', 'replace')}::{obj.decode('utf-8', 'replace')}"
    return raw.decode("utf-8", "replace")
