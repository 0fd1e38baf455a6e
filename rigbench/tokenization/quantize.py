"""Coordinate quantization shared by every tokenizer.

The normalized frame puts the mesh bbox at [-0.5, 0.5] (centred, longest
side 1), but joints may stick out of the mesh: end joints above the head,
IK targets, a tail tip. The quantization range is therefore the mesh box
plus a margin of ``MARGIN`` (1/16 of the size) on every side:
``[-HALF, HALF]`` with ``HALF = 0.5 + MARGIN``. B bins of width
``2 * HALF / B`` tile it; bin ``k`` covers
``[-HALF + k * w, -HALF + (k + 1) * w)`` and decodes to its centre, so a
coordinate inside the range comes back within half a bin (``HALF / B``).
The upper edge itself falls in the last bin. Joints further out than the
margin are clipped to the edge bins (or refused with ``clip=False``). The
metric frame is untouched: rows keep their ``center`` and ``scale``.

Measured on the corpus (bench/bench_tokenize_range.py): 11 of 52 accepted
assets have a joint outside the mesh box, at most 0.029 of the size out;
with the margin none is clipped, for a bin 12.5% wider.
"""

from __future__ import annotations

import numpy as np

from ..errors import RigbenchError, TokenizationError

__all__ = ["HALF", "MARGIN", "check_range", "dequantize", "find_collisions", "quant_range", "quantize", "voxel_keys"]

MARGIN = 0.0625  # quantization range beyond the mesh box, per side (fraction of the size)
HALF = 0.5 + MARGIN  # half-width of the quantization range


def quant_range() -> list[float]:
    """The quantization range ``[-HALF, HALF]`` as token sets and training runs record it."""
    return [-HALF, HALF]


def check_range(recorded: object, what: str, refresh: str) -> None:
    """Refuse tokens (or a model) made under another quantization range: bins would decode to other places.

    ``recorded``: the ``range`` an artifact saved (None: saved before ranges
    were recorded, taken as made by this rigbench; anything but two numbers
    counts as another range); ``what``: the artifact in words, ending in a
    verb ("OUT: token shards tokens/semantic-128 were"); ``refresh``: what
    rebuilds it.
    """
    if recorded is None:
        return
    ok = isinstance(recorded, list) and all(isinstance(x, (int, float)) for x in recorded)
    if not ok or [float(x) for x in recorded] != quant_range():
        raise RigbenchError(f"{what} quantized over {recorded!r}, this rigbench quantizes over {quant_range()}: "
                            f"{refresh}")


def quantize(points: np.ndarray, bins: int, clip: bool = True, *, half: float = HALF) -> np.ndarray:
    """Bin indices of normalized coordinates.

    points: (..., 3) float. Returns (..., 3) int64 in [0, bins). Coordinates
    outside [-half, half] (joints further out of the mesh bbox than the
    margin) land in the edge bins when ``clip``; otherwise they raise
    ``TokenizationError`` naming the first offending point.
    """
    points = np.asarray(points, dtype=np.float64)
    # Truncation equals floor for the non-negative values that survive the
    # clip below (negative ones all clip to bin 0), and is cheaper.
    q = ((points + half) * (bins / (2.0 * half))).astype(np.int64)
    if not clip and ((points < -half) | (points > half)).any():
        flat = points.reshape(-1, points.shape[-1])
        k = int(np.flatnonzero(((flat < -half) | (flat > half)).any(1))[0])
        raise TokenizationError(
            f"joint {k} at {flat[k].tolist()} lies outside the quantization range [-{half:g}, {half:g}]"
            " (the mesh box plus its margin; normalize the asset, or tokenize with clip=True)"
        )
    np.minimum(q, bins - 1, out=q)
    np.maximum(q, 0, out=q)
    return q


def dequantize(q: np.ndarray, bins: int, *, half: float = HALF) -> np.ndarray:
    """Bin centres: (..., 3) ints in [0, bins) -> (..., 3) float64 in (-half, half)."""
    return ((np.asarray(q, dtype=np.float64) + 0.5) / bins - 0.5) * (2.0 * half)


def voxel_keys(q: np.ndarray, bins: int) -> np.ndarray:
    """One int64 per voxel: (N, 3) bin indices -> (N,) keys, equal iff the voxels are equal."""
    q = np.asarray(q, dtype=np.int64)
    return (q[..., 0] * bins + q[..., 1]) * bins + q[..., 2]


def find_collisions(q: np.ndarray, bins: int) -> list[tuple[int, ...]]:
    """Sets of joints that share a voxel.

    q: (N, 3) bin indices. Returns one ascending tuple of row indices per
    voxel holding two or more rows, ordered by their first row; empty when
    every voxel holds at most one joint (the case in which decoding is exact).
    """
    keys = voxel_keys(q, bins)
    if len(keys) < 2:
        return []
    _uniq, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    if counts.max() < 2:
        return []
    groups: dict[int, list[int]] = {}
    for row, u in enumerate(inverse.tolist()):
        if counts[u] > 1:
            groups.setdefault(u, []).append(row)
    return sorted((tuple(rows) for rows in groups.values()), key=lambda t: t[0])
