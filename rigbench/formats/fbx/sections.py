"""The ``Objects`` and ``Connections`` sections of a binary FBX, read in bulk.

An animated file's ``Objects`` holds thousands of ``AnimationCurve`` /
``AnimationCurveNode`` records (one per animated channel) that a skeleton
reader skips, and its ``Connections`` thousands of ``C: "OP", curve, node,
"d|X"`` records linking them; the reader keeps a few hundred. Instead of the
generic parser's pass per record, the sibling chain is walked reading only
each record's ``endOffset``, then the headers, names, first ids and ``C``
fields of every sibling are decoded and checked together with numpy:
skipped objects and links touching them are dropped there, plain ``C: "xx",
L, L`` records become nodes directly, and only the other records go through
the generic parser. The result is the tree the generic parser builds;
anything unusual (a broken chain, a bad header) is left to the generic
parser, which reads it the same way or raises its usual ``CorruptFileError``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .nodes import FbxNode

if TYPE_CHECKING:
    from .binary import _Parser

__all__ = ["read_connections", "read_objects", "skip_table"]


def _layout(size: int) -> np.dtype:
    """One connection record as it lies in the file, for ``size``-byte header fields (4 before 7.5, 8 after)."""
    head = 3 * size + 1
    u = f"<u{size}"
    return np.dtype({
        "names": ["end", "n_props", "props_len", "name_len", "name", "s", "s_len", "kind", "l1", "src", "l2", "dst"],
        "formats": [u, u, u, "u1", "u1", "u1", "<u4", "<u2", "u1", "<i8", "u1", "<i8"],
        "offsets": [0, size, 2 * size, 3 * size, head, head + 1, head + 2, head + 6, head + 8, head + 9,
                    head + 17, head + 18],
        "itemsize": head + 26,
    })


_LAYOUTS = {4: _layout(4), 8: _layout(8)}
_C_PROPS_LEN = 25  # S"xx" L L: 7 + 9 + 9 bytes


def _rows(a: np.ndarray, at: np.ndarray, width: int) -> np.ndarray:
    """(N, width) uint8: the ``width`` bytes at each offset in ``at`` (which must leave ``width`` bytes)."""
    windows = np.ndarray((len(a) - width + 1, width), np.uint8, buffer=a, strides=(1, 1))
    return windows[at]  # a fancy index on the first axis: one row copy each


def _siblings(p: _Parser, pos: int, end: int) -> list[int] | None:
    """Start offsets of the records in ``[pos, end)``, or None unless they chain cleanly to a null record at the end."""
    data, first = p.data, p.first_field
    starts: list[int] = []
    push = starts.append
    last = end - p.head_len  # where the closing null record must start
    while pos < last:
        (rec_end,) = first(data, pos)
        if not pos < rec_end <= last:
            return None
        push(pos)
        pos = rec_end
    if pos != last or any(data[last:end]):
        return None
    return starts


_NAME = 32  # bytes of a name compared in bulk; longer names go through the generic parser
_HASH = np.array([0x9E3779B97F4A7C15, 0xC2B2AE3D27D4EB4F, 0x165667B19E3779F9, 0x27D4EB2F165667C5], np.uint64)


def _word_masks() -> np.ndarray:
    """(256, 4) uint64: for a name of n bytes, the masks keeping its bytes in each 8-byte word."""
    raw = (np.arange(_NAME)[None, :] < np.arange(256)[:, None]).astype(np.uint8) * np.uint8(255)
    return raw.view("<u8")


_MASKS = _word_masks()


def _name_words(raw: np.ndarray, name_len: np.ndarray) -> np.ndarray:
    """(N, 32) uint8 name bytes (anything past ``name_len`` read) -> (N, 4) uint64, the bytes past it zeroed."""
    return np.ascontiguousarray(raw).view("<u8") & _MASKS[name_len]


def _hash(words: np.ndarray, name_len: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore"):
        return (words * _HASH).sum(axis=1, dtype=np.uint64) + name_len.astype(np.uint64)


def skip_table(skip: frozenset[bytes]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The skipped names as (sorted hashes (K,), their words (K, 4), their lengths (K,))."""
    names = sorted(n for n in skip if 0 < len(n) <= _NAME)
    lens = np.array([len(n) for n in names], np.int64)
    raw = np.zeros((len(names), _NAME), np.uint8)
    for k, n in enumerate(names):
        raw[k, :len(n)] = np.frombuffer(n, np.uint8)
    words = _name_words(raw, lens)
    hashes = _hash(words, lens)
    order = np.argsort(hashes)
    return hashes[order], words[order], lens[order]


def _skipped(p: _Parser, a: np.ndarray, at: np.ndarray, name_len: np.ndarray) -> np.ndarray:
    """(N,) bool: which records at ``at`` (with names of ``name_len`` bytes) bear a skipped name."""
    hashes, skip_words, skip_lens = p.skip_table
    if not len(hashes):
        return np.zeros(len(at), bool)
    words = _name_words(_rows(a, at + p.head_len, _NAME), name_len)
    h = _hash(words, name_len)
    k = np.minimum(np.searchsorted(hashes, h), len(hashes) - 1)
    # The hash only narrows it down: the name bytes decide.
    return (hashes[k] == h) & (skip_lens[k] == name_len) & (skip_words[k] == words).all(axis=1)


def read_objects(p: _Parser, pos: int, end: int, depth: int, out: list) -> bool:
    """Append the kept children of the ``Objects`` record whose body is ``[pos, end)`` to ``out``.

    Skipped children are left out and their ids (an ``L`` or ``S`` first
    property) added to ``p.skipped_ids``, as the generic parser does.
    Returns False, having appended nothing, when the generic parser must
    read the section.
    """
    starts = _siblings(p, pos, end)
    if not starts:
        return False
    a = p.array_view
    size = 8 if p.head_len == 25 else 4
    if starts[-1] + p.head_len + _NAME + 9 > len(a):
        return False
    at = np.array(starts, np.int64)
    head = _rows(a, at, p.head_len)
    fields = head[:, :3 * size].view(f"<u{size}").astype(np.int64)  # endOffset, numProperties, propertyListLen
    rec_end, n_props, props_len = fields[:, 0], fields[:, 1], fields[:, 2]
    name_len = head[:, -1].astype(np.int64)
    props_at = at + p.head_len + name_len
    if (props_at + props_len > rec_end).any():
        return False  # the generic parser names the record and the reason
    skipped = _skipped(p, a, at, name_len)
    with_id = skipped & (n_props > 0) & (props_len >= 9)
    if with_id.any():
        id_at = props_at[with_id]
        codes = a[id_at]
        longs = id_at[codes == ord("L")]
        raw = _rows(a, longs + 1, 8).view("<i8").reshape(-1)
        p.skipped_longs.append(raw)
        for k in id_at[codes != ord("L")].tolist():  # 6.x names, or a first prop of another type
            p.skipped_ids.add(p.first_id(k))
    end_l = rec_end.tolist()
    record = p.object_record
    for k in np.flatnonzero(~skipped).tolist():
        record(starts[k], end_l[k], depth, out)
    return True


def _member(values: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """(N,) bool: which of ``values`` are in the sorted ``ids``."""
    if not len(ids):
        return np.zeros(len(values), bool)
    order = np.argsort(values)  # sorted queries: searchsorted runs several times faster
    ordered = values[order]
    at = np.minimum(np.searchsorted(ids, ordered), len(ids) - 1)
    out = np.empty(len(values), bool)
    out[order] = ids[at] == ordered
    return out


def read_connections(p: _Parser, pos: int, end: int, depth: int, out: list) -> bool:
    """Append the children of the ``Connections`` record whose body is ``[pos, end)`` to ``out``.

    Returns False, having appended nothing, when the generic parser must
    read the section.
    """
    starts = _siblings(p, pos, end)
    if not starts:
        return False
    layout = _LAYOUTS[8 if p.head_len == 25 else 4]
    a = p.array_view
    if starts[-1] + layout.itemsize > len(a):
        return False
    at = np.array(starts, np.int64)
    rows = _rows(a, at, layout.itemsize).view(layout)[:, 0]
    rec_end = rows["end"].astype(np.int64)
    props_len = rows["props_len"].astype(np.int64)
    n_props = rows["n_props"]
    props_at = at + p.head_len + rows["name_len"]
    if (props_at + props_len > rec_end).any() or (n_props > props_len).any():
        return False  # the generic parser names the record and the reason
    is_c = ((rows["name_len"] == 1) & (rows["name"] == ord("C")) & (n_props >= 3) & (rows["s"] == ord("S"))
            & (rows["s_len"] == 2) & (rows["l1"] == ord("L")) & (rows["l2"] == ord("L")))
    src, dst = rows["src"], rows["dst"]
    keep = np.ones(len(at), bool)
    ids = [*p.skipped_longs, np.fromiter((k for k in p.skipped_ids if type(k) is int), np.int64)]
    ids = np.sort(np.concatenate(ids))
    if len(ids):
        ends = _member(np.concatenate([src, dst]), ids)
        keep = ~(is_c & (ends[:len(at)] | ends[len(at):]))
    kept = np.flatnonzero(keep)
    simple = (is_c & (n_props == 3) & (props_len == _C_PROPS_LEN) & (props_at + _C_PROPS_LEN == rec_end))[kept]
    string, append = p.string, out.append
    for k, plain, c_shape, kind_code, child, parent, rec in zip(
            kept.tolist(), simple.tolist(), is_c[kept].tolist(), rows["kind"][kept].tolist(), src[kept].tolist(),
            dst[kept].tolist(), rec_end[kept].tolist(), strict=True):
        if plain:
            append(FbxNode("C", [string(kind_code.to_bytes(2, "little")), child, parent], []))
        else:
            if not c_shape:  # ids of another type: the generic parser tests them against the set
                p.merge_skipped()
            p.records(starts[k], rec, depth, out, "Connections", single=True)
    return True
