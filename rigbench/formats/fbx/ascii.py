"""ASCII FBX -> ``FbxNode`` tree (the same tree ``parse_binary`` gives).

Grammar: ``; comment`` to the end of a line; a record is ``Name: prop, prop,
... { children }`` where the brace block is optional; properties are
``"strings"`` (``&quot;`` stands for a quote), numbers, bare words (``Y``,
``T``, ``W`` of ``Shading:``) and, from 7.x on, arrays ``*N { a: v,v,... }``.
6.x spells arrays as long property lists that wrap over many lines (a line
that ends with a comma continues). Newlines carry no meaning otherwise, so
the text is one stream of regex tokens.

Numbers: a token with ``.``, ``e`` or ``E`` (or ``nan``/``inf``) is a float,
else an int; a run of numbers in one record is all floats if any is, which
matches the binary encoding's ``D`` lists. 7.x arrays decode lazily
(``LazyArray``) to float64 or int64 as their text dictates.

Every syntax error raises ``CorruptFileError(None, reason)`` naming the line.
"""

from __future__ import annotations

import gc
import re
from collections.abc import Collection

import numpy as np

from ...errors import CorruptFileError
from .binary import MAX_DEPTH
from .nodes import FbxDocument, FbxNode, LazyArray, LazyFbxNode

__all__ = ["is_ascii_fbx", "parse_ascii"]

_NUM = r"[-+]?(?:\d|\.\d)[\w.+\-#]*"  # loose: float() / int() judge it
# Alternatives in order of frequency (punctuation, strings, names): Python's
# re tries them in turn, and this order tokenises ~2x faster than grammar order.
_TOKEN = re.compile(
    r"[ \t\r\n]*(?:"
    r"([{},])"  # 1: punctuation
    r'|"([^"]*)"'  # 2: string
    r"|([A-Za-z_][\w|.\-]*)[ \t]*:"  # 3: record name
    rf"|({_NUM}(?:\s*,\s*{_NUM})*)"  # 4: number, or a run of them (6.x arrays, P values)
    r"|\*(\d+)\s*\{\s*(?:a\s*:)?([^{}]*)\}"  # 5, 6: 7.x array *N { a: ... }
    r"|([A-Za-z_][\w|.+\-]*)"  # 7: bare word
    r"|;[^\n]*"  # comment: no group
    r")"
)
_FLOAT_CHARS = re.compile(r"[.eEnN]")  # nan / inf / 1e5 / 1.0 are floats
_HEADER_VERSION = re.compile(rb";\s*FBX\s+(\d+)\.(\d+)\.(\d+)")
_SPACE = re.compile(r"\s*")


def is_ascii_fbx(data: bytes) -> bool:
    """True when ``data`` opens like an ASCII FBX (header comment or FBXHeaderExtension)."""
    head = bytes(data[:4096]).lstrip(b"\xef\xbb\xbf \t\r\n")
    if b"\x00" in head:
        return False
    return (head.startswith(b";") and b"FBX" in head[:512]) or head.startswith(b"FBXHeaderExtension")


def decode_text(data: bytes) -> tuple[str, str]:
    """(text, encoding) of an ASCII FBX: UTF-8, else the legacy code page its bytes fit.

    The FBX SDK writes ASCII files in the system's ANSI code page, so names
    in files from Japanese systems are Shift-JIS (cp932) and in Western ones
    cp1252. Shift-JIS text is told apart by its two-byte characters: most of
    its high bytes sit next to another high byte, while an accented Latin
    letter is one high byte between ASCII ones.
    """
    try:
        return data.decode("utf-8"), "utf-8"
    except UnicodeDecodeError:
        pass
    high = np.frombuffer(data, np.uint8) >= 0x80
    paired = high[1:] & high[:-1]
    share = 2 * float(paired.sum()) / max(int(high.sum()), 1)
    if share >= 0.5:
        try:
            return data.decode("cp932"), "cp932"
        except UnicodeDecodeError:
            pass
    try:
        return data.decode("cp1252"), "cp1252"
    except UnicodeDecodeError:
        return data.decode("latin-1"), "latin-1"  # never fails: every byte is a character


def parse_ascii(data: bytes, *, skip: Collection[str] = (), lazy: bool = True) -> FbxDocument:
    """Parse an ASCII FBX file.

    ``skip``: record names whose whole subtree is left out (and, for records
    directly under ``Objects``, their connections too), as in ``parse_binary``.
    ``lazy``: decode 7.x arrays on first read of their record's props
    (``lazy=False`` decodes and checks them now).
    ``version``: ``FBXHeaderExtension/FBXVersion`` when present, else the
    header comment ``; FBX 7.5.0 project file`` (-> 7500).
    """
    data = bytes(data)
    text, encoding = decode_text(data)
    root = FbxNode("")
    skipped_ids: set = set()
    gc_was_on = gc.isenabled()
    gc.disable()  # the tree is acyclic; see parse_binary
    try:
        _parse(text.lstrip("\ufeff"), root, frozenset(skip), lazy, skipped_ids)
    finally:
        if gc_was_on:
            gc.enable()
    if skipped_ids:
        for conns in root.find_all("Connections"):
            conns.children = [c for c in conns.children if not _touches(c, skipped_ids)]
    version = _version(data, root)
    if version >= 6000:
        # Syntax alone cannot tell a file cut between two top-level records;
        # every 6.x/7.x writer puts Objects then Connections, so both present
        # means the scene part is whole (only Takes etc. may follow).
        for section in ("Objects", "Connections"):
            if root.find(section) is None:
                raise CorruptFileError(None, f"ASCII FBX has no {section} section (truncated file?)")
    return FbxDocument(version=version, binary=False, root=root, encoding=encoding)


def _parse(text: str, root: FbxNode, skip: frozenset[str], lazy: bool, skipped_ids: set) -> None:
    """Fill ``root`` from ``text``; the token loop of the parser."""
    stack: list[FbxNode] = [root]
    cur: FbxNode | None = None  # the record whose properties are being read
    # cur's props list, kept local: reading cur.props on a LazyFbxNode would
    # decode its arrays while the record is still being read.
    props: list = []
    need_sep = False  # a value was just read: the next value needs a comma first
    skipping = 0  # > 0: inside the braces of a skipped record
    discard = FbxNode("")  # collects the props of a skipped record
    pos = 0
    for m in _TOKEN.finditer(text):
        if m.start() != pos:
            _fail(text, pos, "unexpected character")
        pos = m.end()
        kind = m.lastindex
        if kind is None:  # comment
            continue
        if skipping:
            if kind == 1:
                tok = m.group(1)
                if tok == "{":
                    skipping += 1
                elif tok == "}":
                    skipping -= 1
            continue
        if kind == 1:
            tok = m.group(1)
            if tok == ",":
                if cur is None or (not need_sep and props):
                    _fail(text, m.start(1), "stray comma")
                need_sep = False  # "Content: ," opens with a comma
            elif tok == "{":
                if cur is None:
                    _fail(text, m.start(1), "'{' without a record")
                if cur is discard:
                    if len(stack) == 2 and stack[-1].name == "Objects" and props:
                        skipped_ids.add(props[0])
                    skipping = 1
                else:
                    stack.append(cur)
                    if len(stack) > MAX_DEPTH:
                        _fail(text, m.start(1), f"records nested deeper than {MAX_DEPTH}")
                cur = None
            else:
                if len(stack) == 1:
                    _fail(text, m.start(1), "unbalanced '}'")
                stack.pop()
                cur = None
        elif kind == 3:
            name = m.group(3)
            props = []
            if name in skip:
                cur = discard
                discard.props = props
            else:
                cur = FbxNode(name, props, [])
                stack[-1].children.append(cur)
            need_sep = False
        else:
            if cur is None:
                _fail(text, m.start(kind), "value outside a record")
            if need_sep:
                _fail(text, m.start(kind), "missing comma between values")
            need_sep = True
            if kind == 2:
                value = m.group(2)
                props.append(value.replace("&quot;", '"') if "&" in value else value)
            elif kind == 4:
                tok = m.group(4)
                if "," in tok:
                    props.extend(_numbers(tok, text, m.start(4)))
                else:
                    props.append(_number(tok, text, m.start(4)))
            elif kind == 6:
                count = int(m.group(5))
                if lazy:
                    props.append(LazyArray(_decode_array, m.group(6), count))
                    if type(cur) is FbxNode and cur is not discard:
                        # Its props now hold a LazyArray: let reads decode it.
                        cur.__class__ = LazyFbxNode
                        cur.__dict__["_lazy"] = True
                else:
                    props.append(_decode_array(m.group(6), count))
            else:
                props.append(m.group(7))
    if _SPACE.match(text, pos).end() != len(text):
        _fail(text, pos, "unexpected character")
    if skipping or len(stack) > 1:
        open_name = stack[-1].name if len(stack) > 1 else "a skipped record"
        raise CorruptFileError(None, f"unbalanced braces: {open_name!r} is never closed "
                                     "(truncated file?)")


def _number(tok: str, text: str, at: int) -> int | float:
    try:
        return float(tok) if _FLOAT_CHARS.search(tok) else int(tok)
    except ValueError:
        return _msvc_float(tok, text, at)


def _numbers(run: str, text: str, at: int) -> list:
    """A comma-separated run of numbers: all floats when any is a float, else ints."""
    parts = run.split(",")
    try:
        return list(map(float if _FLOAT_CHARS.search(run) else int, parts))
    except ValueError:
        return [_number(part.strip(), text, at) for part in parts]


def _msvc_float(tok: str, text: str, at: int) -> float:
    """Old Windows exporters print non-finite floats as ``1.#INF`` / ``-1.#IND``."""
    upper = tok.upper()
    if "#INF" in upper:
        return float("-inf") if tok.startswith("-") else float("inf")
    if "#IND" in upper or "#QNAN" in upper or "#SNAN" in upper:
        return float("nan")
    _fail(text, at, f"bad number {tok[:20]!r}")


def _decode_array(body: str, count: int) -> np.ndarray:
    """The text of a 7.x ``*N { a: ... }`` array -> (N,) float64 or int64 array."""
    body = body.strip()
    if not body:
        values = np.zeros(0, np.int64)
    else:
        dtype = np.float64 if _FLOAT_CHARS.search(body) else np.int64
        try:
            values = np.array(body.split(","), dtype=dtype)
        except (ValueError, OverflowError) as err:
            raise CorruptFileError(None, f"bad number in array ({err})") from err
    if values.shape[0] != count:
        raise CorruptFileError(None, f"array declares {count} values but holds {values.shape[0]}")
    return values


def _touches(conn: FbxNode, ids: set) -> bool:
    props = conn.props
    return len(props) >= 3 and (props[1] in ids or props[2] in ids)


def _version(data: bytes, root: FbxNode) -> int:
    ext = root.find("FBXHeaderExtension")
    node = ext.find("FBXVersion") if ext is not None else None
    if node is not None and node.props and isinstance(node.props[0], int):
        return int(node.props[0])
    m = _HEADER_VERSION.search(data[:1024])
    if m is None:
        raise CorruptFileError(None, "ASCII FBX names no version (no FBXVersion, no header comment)")
    major, minor, patch = (int(g) for g in m.groups())
    return major * 1000 + minor * 100 + patch * 10


def _fail(text: str, at: int, what: str):
    line = text.count("\n", 0, at) + 1
    snippet = text[at:at + 20].split("\n", 1)[0]
    raise CorruptFileError(None, f"{what} at line {line}: {snippet!r}")
