"""glTF JSON text to the document object, decoding only what the loader reads.

``decode_json`` uses msgspec with a struct of the top-level properties the
loader reads: the others (animations, materials, ...) are skipped without
being decoded, and accessors and bufferViews are kept as raw JSON per
element until read. Whatever msgspec refuses goes to ``decode_any``:
orjson, else the standard ``json`` module, so that errors and the odd
non-standard file read as before.
"""

from __future__ import annotations

import json
from typing import Any

import msgspec
import orjson

from ...errors import CorruptFileError

__all__ = ["decode_any", "decode_json"]

_UNSET: Any = msgspec.UNSET


class _Top(msgspec.Struct):
    """The top-level glTF properties the loader reads (others, e.g. animations and materials, are
    skipped undecoded). Accessors and bufferViews stay raw JSON per element until read: in an
    animated character most of them belong to the animations."""

    asset: Any = _UNSET
    scene: Any = _UNSET
    scenes: Any = _UNSET
    nodes: Any = _UNSET
    meshes: Any = _UNSET
    skins: Any = _UNSET
    buffers: Any = _UNSET
    accessors: list[msgspec.Raw] = _UNSET
    bufferViews: list[msgspec.Raw] = _UNSET
    extensions: Any = _UNSET
    extensionsUsed: Any = _UNSET
    extensionsRequired: Any = _UNSET
    extras: Any = _UNSET


_TOP = msgspec.json.Decoder(_Top)
_ELEMENT = msgspec.json.Decoder()


class _LazyItems(list):
    """A JSON array of raw elements, each decoded (once) when it is first read."""

    def __getitem__(self, i: Any) -> Any:
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        value = super().__getitem__(i)
        if type(value) is msgspec.Raw:
            try:
                value = _ELEMENT.decode(value)
            except msgspec.DecodeError as err:  # (the document as a whole was valid JSON)
                raise CorruptFileError(None, f"bad glTF JSON: {err}") from err
            super().__setitem__(i, value)
        return value

    def __iter__(self) -> Any:
        return (self[k] for k in range(len(self)))


def decode_json(raw: bytes) -> object:
    """The glTF JSON object: the properties of ``_Top`` when msgspec reads the document
    (accessors and bufferViews decoded on first access), else all of it by orjson or json."""
    # 270 -> 95 us on a Quaternius GLB's 130 KB chunk (its 13 animations and their 400
    # accessors are never decoded). Whatever msgspec refuses or reads differently from
    # json (a BOM, NaN, a top level that is not an object, a property of another type)
    # goes the general way below, with its errors.
    if not raw.isascii():
        try:  # msgspec does not check the text of the properties it skips
            raw.decode("utf-8")
        except UnicodeDecodeError:
            return decode_any(raw)
    try:
        top = _TOP.decode(raw)
    except (msgspec.DecodeError, msgspec.ValidationError):
        return decode_any(raw)
    out = {}
    for name in _Top.__struct_fields__:
        value = getattr(top, name)
        if value is not _UNSET:
            out[name] = _LazyItems(value) if name in ("accessors", "bufferViews") else value
    return out


def decode_any(raw: bytes) -> object:
    # orjson is 2-3x faster than json on the large JSON chunks of animated
    # characters (a 280 KB chunk: 1.0 ms against 2.8 ms). It refuses what
    # json accepts (NaN, a BOM, lone surrogates, integers over 64 bits,
    # nesting over 1024) and gives other messages: any refusal is parsed
    # again by json, so results and errors are json's.
    try:
        return orjson.loads(raw)
    except orjson.JSONDecodeError:
        pass
    try:
        return json.loads(raw.decode("utf-8-sig"))
    except UnicodeDecodeError as err:
        raise CorruptFileError(None, f"glTF JSON is not UTF-8 (byte {err.start})") from err
    except json.JSONDecodeError as err:
        raise CorruptFileError(None, f"bad glTF JSON: {err.msg} at line {err.lineno} column {err.colno}") from err
    except RecursionError as err:
        raise CorruptFileError(None, "glTF JSON nested too deeply") from err
