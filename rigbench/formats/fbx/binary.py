"""Binary FBX -> ``FbxNode`` tree.

Layout (public format notes): a 23-byte magic ``Kaydara FBX Binary  \\0\\x1a\\0``,
a uint32 version, then node records. A record is ``endOffset, numProperties,
propertyListLen`` (uint32 each, uint64 from version 7500), a uint8 name
length, the name, the properties, then nested records closed by a null
record (13 zero bytes, 25 from 7500). ``endOffset`` is absolute, which lets
the parser check every record against its parent and jump over whole
subtrees (``skip``) without reading them.

Property codes: ``Y`` int16, ``C`` bool, ``I`` int32, ``F`` float32, ``D``
float64, ``L`` int64, ``S`` string, ``R`` raw bytes; ``f d l i b`` typed
arrays (``count, encoding, byteLength``; encoding 1 is zlib). Arrays are
kept undecoded (``LazyArray``) until a reader touches the record's props.

Speed (the reader keeps a few hundred of an animated file's many thousand
records): ``sections.py`` reads ``Objects`` and ``Connections`` in bulk,
dropping animation objects and their links there; each kept object parses
its own records on first read (``DeferredFbxNode``), and ``lazy.py`` builds
the common objects and picks wanted ``Properties70`` entries without the
generic record loop.

Every inconsistency raises ``CorruptFileError(None, reason)``; lengths are
checked against the bytes that are really there before anything is sliced,
allocated or inflated, and nesting depth is capped.
"""

from __future__ import annotations

import gc
import struct
import zlib
from collections.abc import Collection
from functools import partial

import numpy as np

from ...errors import CorruptFileError
from .lazy import LazyReads
from .lazy import decode_text as _text
from .nodes import DeferredFbxNode, FbxDocument, FbxNode, LazyArray, LazyFbxNode
from .sections import read_connections, read_objects, skip_table

__all__ = ["MAGIC", "MAX_DEPTH", "is_binary_fbx", "parse_binary"]

MAGIC = b"Kaydara FBX Binary  \x00"
_HEADER_LEN = 27  # magic (21) + b"\x1a\x00" + uint32 version
# Last 16 bytes of every binary FBX (SDK, Blender and 3ds Max writers alike).
_FOOTER_MAGIC = b"\xf8\x5a\x8c\x6a\xde\xf5\xd9\x7e\xec\xe9\x0c\xe3\x75\x8f\x29\x0b"
# Real files nest about 6 deep; anything far deeper is a corrupt offset
# chain, and capping it keeps recursion bounded.
MAX_DEPTH = 64

_ARRAY_DTYPES = {
    "f": np.dtype("<f4"),
    "d": np.dtype("<f8"),
    "l": np.dtype("<i8"),
    "i": np.dtype("<i4"),
    "b": np.dtype("u1"),  # bool arrays: one byte each; kept as 0/1
}
_HEAD32 = struct.Struct("<IIIB").unpack_from
_HEAD64 = struct.Struct("<QQQB").unpack_from
_ARRAY_HEAD = struct.Struct("<III").unpack_from
_CONNECTION = struct.Struct("<BI2sBqBq").unpack_from
_I16 = struct.Struct("<h").unpack_from
_I32 = struct.Struct("<i").unpack_from
_U32 = struct.Struct("<I").unpack_from
_U64 = struct.Struct("<Q").unpack_from
_I64 = struct.Struct("<q").unpack_from
_F32 = struct.Struct("<f").unpack_from
_F64 = struct.Struct("<d").unpack_from


def is_binary_fbx(data: bytes) -> bool:
    """True when ``data`` starts like a binary FBX (or a cut copy of one)."""
    head = bytes(data[:21])
    if len(head) < 21:
        return len(head) > 0 and MAGIC.startswith(head)
    return head == MAGIC


def parse_binary(data: bytes, *, skip: Collection[str] = (), lazy: bool = True) -> FbxDocument:
    """Parse a binary FBX file.

    ``skip``: record names whose whole subtree is jumped over (absent from
    the tree), e.g. ``{"Takes", "AnimationCurve", "AnimationCurveNode"}``;
    connections (``C`` / 6.x ``Connect``) from or to a skipped record directly
    under ``Objects`` are left out too.
    ``lazy``: keep arrays compressed until their record's props are read
    (a corrupt zlib stream then raises ``CorruptFileError`` at that read),
    and parse the records inside each object under ``Objects`` on their
    first read (``DeferredFbxNode``; the object's own header and extent are
    checked now, a corrupt record inside raises at that read);
    ``lazy=False`` decodes and checks everything now.
    Returns an ``FbxDocument`` whose root's children are the top-level
    records; ``version`` is ``FBXHeaderExtension/FBXVersion`` when present
    (3ds Max 7 writes 3000 in the header of its 5000 files), else the header's.
    """
    data = bytes(data)
    if len(data) < _HEADER_LEN:
        raise CorruptFileError(None, f"truncated binary FBX header ({len(data)} bytes)")
    if data[:21] != MAGIC:
        raise CorruptFileError(None, f"bad binary FBX magic {data[:21]!r}")
    (header_version,) = _U32(data, 23)
    if not 1000 <= header_version < 100000:
        raise CorruptFileError(None, f"implausible binary FBX version {header_version}")
    wide = header_version >= 7500
    root = FbxNode("")
    parser = _Parser(data, wide, frozenset(skip), lazy)
    # The tree is acyclic, so the cyclic collector has nothing to find; left
    # on, it rescans the growing tree every few hundred nodes (~30% of the time).
    gc_was_on = gc.isenabled()
    gc.disable()
    try:
        parser.records(_HEADER_LEN, len(data), 0, root.children, None)
    finally:
        if gc_was_on:
            gc.enable()
    if not data.endswith(_FOOTER_MAGIC):
        # The records parsed but the footer is cut: still a truncated file.
        raise CorruptFileError(None, "truncated binary FBX: footer missing")
    version = header_version
    ext = root.find("FBXHeaderExtension")
    fbx_version = ext.find("FBXVersion") if ext is not None else None
    if fbx_version is not None and fbx_version.props and isinstance(fbx_version.props[0], int):
        version = int(fbx_version.props[0])
    return FbxDocument(version=version, binary=True, root=root)


def _decode_array(data: bytes, start: int, count: int, encoding: int, nbytes: int,
                  dtype: np.dtype) -> np.ndarray:
    """One typed array property -> writable 1-D array of ``count`` items."""
    want = count * dtype.itemsize
    if encoding == 0 and nbytes == want:  # raw: one copy straight out of the file bytes
        return np.frombuffer(data, dtype, count, start).copy()
    raw = data[start:start + nbytes]
    if encoding == 1:
        inflater = zlib.decompressobj()
        try:
            # max_length: a corrupt count cannot make us inflate more than it claims.
            raw = inflater.decompress(raw, want or 1)  # 0 would mean "no limit"
        except zlib.error as err:
            raise CorruptFileError(None, f"bad zlib stream in array at byte {start} ({err})") from err
        if inflater.unconsumed_tail:
            raise CorruptFileError(None, f"array at byte {start} inflates past its {count} items")
    if len(raw) != want:
        raise CorruptFileError(
            None, f"array at byte {start} holds {len(raw)} bytes, expected {count} x {dtype.itemsize}")
    return np.frombuffer(bytearray(raw), dtype)


class _Parser(LazyReads):
    """The state of one parse: the bytes, the options and the string caches."""

    def __init__(self, data: bytes, wide: bool, skip: frozenset[str], lazy: bool) -> None:
        self.data = data
        self.head = _HEAD64 if wide else _HEAD32
        self.head_len = 25 if wide else 13
        self.skip = skip
        self.skip_raw = frozenset(n.encode("latin-1") for n in skip)
        self.skip_table = skip_table(self.skip_raw)
        self.lazy = lazy
        self.first_field = _U64 if wide else _U32  # endOffset alone (sections.py)
        self.array_view = np.frombuffer(data, np.uint8)
        # Record names and short strings repeat thousands of times ("P",
        # "Lcl Translation", "OO"); decoding each once is a measurable win.
        self.names: dict[bytes, str] = {}
        self.strings: dict[bytes, str] = {}
        # Ids (7.x) or names (6.x) of skipped Objects: their connections are
        # dropped too, which spares building ~3 records per animated bone.
        self.skipped_ids: set[int | str] = set()
        # More of them, int ids found in bulk (sections.py); merge_skipped() moves them into the set.
        self.skipped_longs: list[np.ndarray] = []

    def records(self, pos: int, end: int, depth: int, out: list, top_name: str | None,
                single: bool = False) -> int:
        """Append the records in ``[pos, end)`` to ``out``, up to a null record.

        ``top_name``: the name of the top-level record these are under (None
        for the top level itself). Returns the position after the null
        record. ``single``: ``[pos, end)`` is exactly one record, with no
        null record after it. Raises ``CorruptFileError``.
        """
        try:
            return self._records(pos, end, depth, out, top_name, single)
        except (struct.error, IndexError) as err:
            # A length read past the end of the bytes: the record runs off the file.
            raise CorruptFileError(None, f"truncated binary FBX record ({err})") from err

    def subtree(self, pos: int, end: int, depth: int, top_name: str) -> list[FbxNode]:
        """The records in ``[pos, end)`` (a deferred object's children)."""
        out: list[FbxNode] = []
        self.records(pos, end, depth, out, top_name)
        return out

    def _records(self, pos: int, end: int, depth: int, out: list, top_name: str | None, single: bool) -> int:
        """``records`` without the error translation. This loop is the parser's
        hot path (one pass per record), hence the inlined property decoding."""
        if depth > MAX_DEPTH:
            raise CorruptFileError(None, f"records nested deeper than {MAX_DEPTH} at byte {pos}")
        data, head, head_len, skip = self.data, self.head, self.head_len, self.skip_raw
        names, strings, lazy = self.names, self.strings, self.lazy
        skipped = self.skipped_ids
        top = top_name is None
        # Objects' own children: their ids mark skipped objects; theirs and
        # Definitions' own children parse their records on first read when lazy.
        objects = top_name == "Objects" and depth == 1
        inside = lazy and (top_name == "Objects" or top_name == "Definitions")
        defer = inside and depth == 1
        append = out.append
        while pos < end:
            if pos + head_len > end:
                raise CorruptFileError(None, f"truncated record header at byte {pos}")
            rec_end, n_props, props_len, name_len = head(data, pos)
            if rec_end == 0:
                if n_props or props_len or name_len:
                    raise CorruptFileError(None, f"malformed null record at byte {pos}")
                pos += head_len
                if not top and pos != end:
                    raise CorruptFileError(None, f"null record at byte {pos - head_len} "
                                           f"is not the end of its parent (ends {end})")
                return pos
            name_at = pos + head_len
            pos = name_at + name_len
            props_end = pos + props_len
            if not props_end <= rec_end <= end:
                raise CorruptFileError(
                    None, f"record at byte {name_at - head_len} ends at {rec_end}, "
                    f"outside its parent (ends {end})")
            raw_name = data[name_at:pos]
            if raw_name in skip:  # latin-1 names: the same test as on the decoded name
                if objects and n_props and props_len >= 9:
                    skipped.add(_I64(data, pos + 1)[0] if data[pos] == 76 else _first_id(data, pos))
                pos = rec_end
                continue
            name = names.get(raw_name)
            if name is None:
                name = names[raw_name] = raw_name.decode("latin-1")
            if n_props > props_len:  # each property takes at least 2 bytes
                raise CorruptFileError(None, f"{n_props} properties in {props_len} bytes")
            has_array = False
            if name == "C" and n_props >= 3:
                # Connections are most of the records a skeleton reader keeps
                # (three per animated bone); the 7.x spelling S"OO" L L is
                # read with one unpack.
                c_s, c_len, c_kind, c_l1, c_src, c_l2, c_dst = _CONNECTION(data, pos)
                if c_s == 83 and c_len == 2 and c_l1 == 76 and c_l2 == 76:
                    if c_src in skipped or c_dst in skipped:
                        pos = rec_end  # a connection of a skipped object
                        continue
                    kind = strings.get(c_kind) or _text(c_kind)
                    props = [kind, c_src, c_dst]
                    pos += 25
                    n_rest = n_props - 3
                else:
                    props = []
                    n_rest = n_props
            else:
                props = []
                n_rest = n_props
            push = props.append
            for _ in range(n_rest):
                code = data[pos]
                pos += 1
                if code == 83:  # S
                    (length,) = _U32(data, pos)
                    pos += 4
                    raw = data[pos:pos + length]
                    pos += length
                    text = strings.get(raw)
                    if text is None:
                        text = _text(raw)
                        if length < 64:
                            strings[raw] = text
                    push(text)
                elif code == 76:  # L
                    push(_I64(data, pos)[0])
                    pos += 8
                elif code == 68:  # D
                    push(_F64(data, pos)[0])
                    pos += 8
                elif code == 73:  # I
                    push(_I32(data, pos)[0])
                    pos += 4
                elif code == 70:  # F
                    push(_F32(data, pos)[0])
                    pos += 4
                elif code == 67:  # C
                    push(data[pos] != 0)
                    pos += 1
                elif code == 89:  # Y
                    push(_I16(data, pos)[0])
                    pos += 2
                elif code == 82:  # R
                    (length,) = _U32(data, pos)
                    pos += 4
                    push(data[pos:pos + length])
                    pos += length
                else:
                    prop, pos = self.array(code, pos, props_end, lazy)
                    has_array = has_array or type(prop) is LazyArray
                    push(prop)
            if pos != props_end:
                raise CorruptFileError(
                    None, f"property list ends at byte {pos}, declared {props_end}")
            if (skipped and (name == "C" or name == "Connect") and len(props) >= 3
                    and (props[1] in skipped or props[2] in skipped)):
                pos = rec_end  # a 6.x connection of a skipped object
                continue
            if defer and props_end < rec_end and not has_array:
                append(DeferredFbxNode(name, props, partial(self.subtree, props_end, rec_end, depth + 1, top_name),
                                       partial(self.object_select, props_end, rec_end, depth + 1, top_name)))
                pos = rec_end
                continue
            if inside and name == "Properties70" and props_end < rec_end and not has_array:
                append(DeferredFbxNode(name, props, partial(self.subtree, props_end, rec_end, depth + 1, top_name),
                                       partial(self.select, props_end, rec_end, depth + 1, top_name)))
                pos = rec_end
                continue
            children: list[FbxNode] = []
            if props_end < rec_end:
                bulk = _BULK.get(name) if top else None
                if bulk is None or not bulk(self, props_end, rec_end, depth + 1, children):
                    self.merge_skipped()
                    self._records(props_end, rec_end, depth + 1, children,
                                  name if top else top_name, False)
            append(LazyFbxNode(name, props, children, True) if has_array
                   else FbxNode(name, props, children))
            pos = rec_end
        if single:
            return pos
        if top:  # every writer closes the top level with a null record
            raise CorruptFileError(None, "truncated binary FBX: no end of the top-level records")
        raise CorruptFileError(None, f"records overrun their parent (ends {end})")

    def merge_skipped(self) -> None:
        """Move the ids found in bulk into ``skipped_ids`` (before the record loop tests connections)."""
        for ids in self.skipped_longs:
            self.skipped_ids.update(ids.tolist())
        self.skipped_longs.clear()

    def first_id(self, pos: int) -> int | str | None:
        """The first property of the record whose props start at ``pos`` (see ``_first_id``)."""
        return _first_id(self.data, pos)

    def array(self, code: int, pos: int, end: int, lazy: bool) -> tuple[object, int]:
        """The typed array property whose header starts at ``pos``; and the position after it."""
        dtype = _ARRAY_DTYPES.get(chr(code))
        if dtype is None:
            raise CorruptFileError(None, f"unknown property type {chr(code)!r} at byte {pos - 1}")
        n, encoding, nbytes = _ARRAY_HEAD(self.data, pos)
        pos += 12
        if pos + nbytes > end:
            raise CorruptFileError(None, f"array of {nbytes} bytes overruns its record")
        if encoding == 0:
            if nbytes != n * dtype.itemsize:
                raise CorruptFileError(None, f"raw array of {n} items stored in {nbytes} bytes")
        elif encoding != 1:
            raise CorruptFileError(None, f"unknown array encoding {encoding}")
        if lazy and encoding == 1:
            prop: object = LazyArray(_decode_array, self.data, pos, n, encoding, nbytes, dtype)
        else:
            prop = _decode_array(self.data, pos, n, encoding, nbytes, dtype)
        return prop, pos + nbytes


_BULK = {"Objects": read_objects, "Connections": read_connections}


def _first_id(data: bytes, pos: int) -> int | str | None:
    """The first property (an object's id, or its name in 6.x) of the record whose props start at ``pos``."""
    code = data[pos]
    if code == 76:  # L
        return _I64(data, pos + 1)[0]
    if code == 83:  # S
        (length,) = _U32(data, pos + 1)
        return _text(data[pos + 5:pos + 5 + length])
    return None
