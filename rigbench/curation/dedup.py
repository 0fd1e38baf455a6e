"""Duplicates: exact by content hash, near by a geometry + skeleton fingerprint.

``fingerprint(asset)`` is a short string built from a coarse descriptor
of the asset in the normalized frame (mesh bbox centred, longest side 1),
so it does not change with translation, uniform scale, vertex or face
order, joint order or names, or small noise:

- skeleton topology: joint count, leaf count, branching-joint count, depth;
- joints: mean and standard deviation of positions per axis;
- mesh: the area-weighted surface centroid and spread per axis (exact
  integrals over the triangles, so independent of tessellation order),
  and the bbox extents;
- total bone length (log-quantised, 5% steps).

It is also invariant to a quarter turn about the up axis (Y) and to a
mirror across a vertical plane: the same character exported from two tools
often faces +Z in one file and +X in the other (CesiumMan as GLB and as
USDZ). The horizontal (x, z) parts of the position features are quantised
under each of the 8 symmetries of the square (swap x/z, flip either sign;
the spreads and extents only swap) and the lexicographically smallest
variant is kept, so every member of the orbit gets the same descriptor.
Arbitrary angles are not covered: the normalization's bounding box itself
changes with them.

Positions are quantised to ``_STEP`` (2.5% of the size). Assets that
differ by less than that usually share a fingerprint; two values that
straddle a quantisation edge can still split a near-duplicate pair, so
near-duplicate grouping is high-precision, not perfect recall. Group ids
derive from the fingerprint alone, so adding assets never changes an
existing asset's group (the split's stability rule relies on it).
"""

from __future__ import annotations

import hashlib

import numpy as np

from ..formats.reading import asset_id_of
from ..skeleton import RiggedAsset
from .mesh import TriangleTerms, row_norms, triangle_terms

__all__ = ["content_hash", "descriptor", "fingerprint", "group_id", "group_ids"]

_VERSION = "fp2"  # fp2: canonical under quarter turns about Y and mirrors
_STEP = 0.025  # position quantum in the normalized frame (fraction of the longest side)
_LOG_STEP = np.log(1.05)  # bone length quantum: 5% relative


def content_hash(data: bytes) -> str:
    """sha256 hex of file bytes: the exact-duplicate key (the same as the asset id)."""
    return asset_id_of(data)


def _surface_moments(v: np.ndarray, f: np.ndarray, terms: TriangleTerms | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Area-weighted centroid (3,) and per-axis std (3,) of the triangle surface."""
    if len(f) == 0:
        return np.zeros(3), np.zeros(3)
    a, b, c, _, _, cross = triangle_terms(v, f) if terms is None else terms
    area = 0.5 * row_norms(cross)
    total = area.sum()
    if total <= 0:
        return np.zeros(3), np.zeros(3)
    # Per axis, on 1-D columns (broadcasting area over (F, 3) runs a 3-long inner loop per face):
    # the same products in the same order as the (F, 3) form, and an (F, 3) array's axis-0 sum adds
    # its rows one after another, which is what the last entry of a cumulative sum holds.
    mean, second = np.empty(3), np.empty(3)
    for k in range(3):
        x, y, z = a[:, k], b[:, k], c[:, k]
        mean[k] = np.cumsum(area * (x + y + z) / 3.0)[-1]
        # E[x^2] over a triangle = (a^2 + b^2 + c^2 + ab + bc + ca) / 6, per axis.
        second[k] = np.cumsum(area * (x * x + y * y + z * z + x * y + y * z + z * x) / 6.0)[-1]
    mean /= total
    second /= total
    return mean, np.sqrt(np.maximum(second - mean * mean, 0.0))


def descriptor(asset: RiggedAsset, normalized: RiggedAsset | None = None, *,
               frame: tuple[np.ndarray, np.ndarray] | None = None, terms: TriangleTerms | None = None) -> np.ndarray:
    """(20,) int64 quantised descriptor of ``asset`` (see the module docstring).

    ``normalized``: ``asset.normalized()`` when the caller has it already, or
    ``frame``: its (joints (J, 3), vertices (V, 3)) alone; ``terms``:
    ``triangle_terms`` of those vertices and ``asset.faces`` (the same floats
    as computing them here, without computing them twice).
    """
    sk = asset.skeleton
    n_map = asset.normalization
    parents = sk.parents.astype(np.int64)
    n = sk.n_joints
    n_children = np.bincount(parents[1:], minlength=n)
    topo = [n, int((n_children == 0).sum()), int((n_children >= 2).sum()), _depth(parents)]
    if frame is not None:
        j, v = (np.asarray(x, np.float64) for x in frame)
    elif normalized is None:
        # The normalized frame, without building a normalized copy of the whole record.
        j, v = n_map.apply(sk.joints), n_map.apply(asset.vertices)
    else:
        j, v = np.asarray(normalized.skeleton.joints, np.float64), np.asarray(normalized.vertices, np.float64)
    mean_j, std_j = j.mean(axis=0), j.std(axis=0)
    f = asset.faces.astype(np.int64)
    mean_s, std_s = _surface_moments(v, f, terms)
    w = v if len(v) else j
    # max - min per column: np.ptp's floats, without its ~6x slower axis-0 reduction.
    extent = np.array([w[:, k].max() - w[:, k].min() for k in range(3)]) if len(w) else np.ptp(w, axis=0)
    bone = float(np.linalg.norm(j[1:] - j[parents[1:]], axis=1).sum()) if n > 1 else 0.0
    length_q = int(np.floor(np.log(bone) / _LOG_STEP + 0.5)) if bone > 0 else -(10**6)
    q = _canonical_quantized(np.stack([mean_j, std_j, mean_s, std_s, extent]))
    return np.concatenate([np.asarray(topo, np.int64), q, [length_q]])


_SIGNED_ROWS = np.array([True, False, True, False, False])  # the centroids flip sign under a mirror


def _canonical_quantized(pos: np.ndarray) -> np.ndarray:
    """(5, 3) position features -> (15,) int64: the smallest quantised variant over the square's symmetries.

    Rows: joint mean, joint std, surface mean, surface std, extent. Each
    variant swaps x and z or not and flips their signs (means only), then
    quantises; lexicographic order picks one, so a quarter turn about Y or a
    mirror of the same asset lands on the same vector.
    """
    # All 8 variants at once: (swap, sx, sz) in the order of the loops they replace (ties keep the first).
    variants = np.stack([pos, pos[:, [2, 1, 0]]]).repeat(4, axis=0)  # (8, 5, 3)
    signs = np.array([[sx, sz] for _ in range(2) for sx in (1.0, -1.0) for sz in (1.0, -1.0)])
    variants[:, _SIGNED_ROWS, 0] *= signs[:, 0:1]
    variants[:, _SIGNED_ROWS, 2] *= signs[:, 1:2]
    q = np.floor(variants.reshape(8, -1) / _STEP + 0.5).astype(np.int64).tolist()
    return np.asarray(min(q), np.int64)


def _depth(parents: np.ndarray) -> int:
    """Depth of a topologically ordered tree (parents[k] < k), one level per numpy step."""
    n = len(parents)
    if n <= 1:
        return 0
    # Jump pointers: after i rounds every joint knows its 2^i-th ancestor and
    # how far up it has climbed; log2(J) rounds instead of a J-step Python loop.
    up = np.where(parents >= 0, parents, np.arange(n))
    depth = (parents >= 0).astype(np.int64)
    while True:
        nxt = up[up]
        moved = nxt != up
        if not moved.any():
            return int(depth.max())
        depth = depth + np.where(moved, depth[up], 0)
        up = nxt


def fingerprint(asset: RiggedAsset, normalized: RiggedAsset | None = None, *,
                frame: tuple[np.ndarray, np.ndarray] | None = None, terms: TriangleTerms | None = None) -> str:
    """``fp2-J<joints>-<16 hex>``: the near-duplicate key of ``asset`` (the options: see ``descriptor``)."""
    d = descriptor(asset, normalized, frame=frame, terms=terms)
    digest = hashlib.sha256(d.astype("<i8").tobytes()).hexdigest()[:16]
    return f"{_VERSION}-J{int(d[0])}-{digest}"


def group_id(fp: str) -> str:
    """The near-duplicate group id of a fingerprint (stable: a function of it alone)."""
    return "g-" + hashlib.sha256(fp.encode()).hexdigest()[:16]


def group_ids(fingerprints: list[str]) -> list[str]:
    """Group id per fingerprint: equal fingerprints share one; order and other inputs never matter."""
    return [group_id(fp) for fp in fingerprints]
