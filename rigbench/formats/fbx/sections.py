"""The ``Connections`` section of a binary FBX, read in bulk.

An animated file's ``Connections`` is thousands of ``C: "OP", curve, node,
"d|X"`` records that link the skipped animation objects; a skeleton reader
keeps a few hundred. Instead of the generic parser's pass per record, the
sibling chain is walked reading only each record's ``endOffset``, then the
headers and the ``S L L`` fields of every record are decoded and checked
together with numpy: links touching a skipped object are dropped there,
plain ``C: "xx", L, L`` records become nodes directly, and only the others
(a property link's fourth prop, an unusual shape) go through the generic
parser. The result is the tree the generic parser builds; anything unusual
(a broken chain, a bad header) is left to the generic parser, which reads
it the same way or raises its usual ``CorruptFileError``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from .nodes import FbxNode

if TYPE_CHECKING:
    from .binary import _Parser

__all__ = ["read_connections"]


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


def _member(values: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """(N,) bool: which of ``values`` are in the sorted ``ids``."""
    if not len(ids):
        return np.zeros(len(values), bool)
    at = np.minimum(np.searchsorted(ids, values), len(ids) - 1)
    return ids[at] == values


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
    rows = np.ascontiguousarray(sliding_window_view(a, layout.itemsize)[at]).view(layout)[:, 0]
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
    if p.skipped_ids:
        ids = np.sort(np.fromiter((k for k in p.skipped_ids if type(k) is int), np.int64))
        keep = ~(is_c & (_member(src, ids) | _member(dst, ids)))
    simple = (is_c & (n_props == 3) & (props_len == _C_PROPS_LEN) & (props_at + _C_PROPS_LEN == rec_end)).tolist()
    kinds, strings, text = rows["kind"].tolist(), p.strings, p.text
    src_l, dst_l, end_l = src.tolist(), dst.tolist(), rec_end.tolist()
    append = out.append
    for k in np.flatnonzero(keep).tolist():
        if simple[k]:
            raw = kinds[k].to_bytes(2, "little")
            kind = strings.get(raw)
            if kind is None:
                kind = strings[raw] = text(raw)
            append(FbxNode("C", [kind, src_l[k], dst_l[k]], []))
        else:
            p.records(starts[k], end_l[k], depth, out, "Connections", single=True)
    return True
