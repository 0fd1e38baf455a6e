"""Coordinate quantization shared by every tokenizer.

B bins of width ``1 / B`` tile [-0.5, 0.5] (the normalized frame: mesh bbox
centred at the origin, longest side 1). Bin ``k`` covers
``[-0.5 + k / B, -0.5 + (k + 1) / B)`` and decodes to its centre, so a
coordinate inside the range comes back within half a bin (``0.5 / B``).
The upper edge 0.5 itself falls in the last bin.
"""

from __future__ import annotations

import numpy as np

from ..errors import TokenizationError

__all__ = ["dequantize", "find_collisions", "quantize", "voxel_keys"]


def quantize(points: np.ndarray, bins: int, clip: bool = True) -> np.ndarray:
    """Bin indices of normalized coordinates.

    points: (..., 3) float. Returns (..., 3) int64 in [0, bins). Coordinates
    outside [-0.5, 0.5] (joints may stick out of the mesh bbox) land in the
    edge bins when ``clip``; otherwise they raise ``TokenizationError``
    naming the first offending point.
    """
    points = np.asarray(points, dtype=np.float64)
    # Truncation equals floor for the non-negative values that survive the
    # clip below (negative ones all clip to bin 0), and is cheaper.
    q = ((points + 0.5) * bins).astype(np.int64)
    if not clip and ((points < -0.5) | (points > 0.5)).any():
        flat = points.reshape(-1, points.shape[-1])
        k = int(np.flatnonzero(((flat < -0.5) | (flat > 0.5)).any(1))[0])
        raise TokenizationError(
            f"joint {k} at {flat[k].tolist()} lies outside the normalized range [-0.5, 0.5]"
            " (normalize the asset, or tokenize with clip=True)"
        )
    np.minimum(q, bins - 1, out=q)
    np.maximum(q, 0, out=q)
    return q


def dequantize(q: np.ndarray, bins: int) -> np.ndarray:
    """Bin centres: (..., 3) ints in [0, bins) -> (..., 3) float64 in (-0.5, 0.5)."""
    return (np.asarray(q, dtype=np.float64) + 0.5) / bins - 0.5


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
