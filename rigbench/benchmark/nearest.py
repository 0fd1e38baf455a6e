"""Distances from points on bones to the nearest of another skeleton's bones, in closed form.

The chamfers of protocols ``exact`` and ``unirig`` need, for every query
point x (a joint, or a sample on a bone of one skeleton), the distance to the
nearest bone of the other skeleton, each target bone b (head h_b, tail t_b,
u_b = t_b - h_b) measured by one of two rules:

- ``"segment"`` (protocol ``exact``): the segment itself,
  ``d_b(x) = |x - h_b - m u_b|`` with ``m = clip((x - h_b).u_b / |u_b|^2, 0, 1)``.
- ``"grid"`` (protocol ``unirig``): UniRig's n samples of the bone,
  ``t_b (1 - i / n) + h_b i / n`` for i = 0..n-1, that is ``h_b + (k / n) u_b``
  for k = 1..n. |x - h_b - (k / n) u_b|^2 is a convex quadratic in k with its
  minimum at ``n (x - h_b).u_b / |u_b|^2``, so the nearest sample is that
  value rounded and clamped to [1, n]: ``d_b(x)`` in O(1), no KD-tree.

``d(x) = min_b d_b(x)`` is then found without trying every bone: a query
point lies on a query bone a, and a target bone b is tried for a's points only
when its lower bound ``LB(a, b)`` is at most a's upper bound ``U(a)``:

- ``e0, e1``: the distances from a's two ends to segment b. Distance to a
  segment is convex along a, so ``max(e0, e1) + g_b`` bounds d_b on all of a,
  where ``g_b`` is the farthest a point of segment b is from b's nearest
  sample (0 for ``segment``, ``|u_b| / n`` for ``grid``); ``U(a) = min_b`` of it.
- Along a (length L_a) the distance to segment b is 1-Lipschitz with ends
  e0, e1, so it is at least ``(e0 + e1 - L_a) / 2``; the same holds with the
  roles of a and b swapped (both bound the segment-to-segment distance), and
  d_b is at least the distance to segment b. ``LB(a, b)`` is the larger of
  the two (and 0).

The nearest bone of every point of a is among the bones tried, so ``d`` is
exact: the winning distance is computed directly from the coordinates.
"""

from __future__ import annotations

import numpy as np

__all__ = ["RULES", "SegmentSet", "candidates", "nearest_distances", "segment_distance_matrix"]

RULES = ("segment", "grid")
# Query points are evaluated in chunks of this many points of one query bone:
# large enough that numpy's per-call cost is spread, small enough to waste
# little padding at the end of a bone.
CHUNK = 16
# The bounds come from expanded-form distances (|x - h - m u|^2 expanded,
# ~1e-15 absolute error); widening them by this keeps the pruning safe.
SLACK = 1e-6
# Chunk-bone pairs evaluated at once (memory: PAIRS * CHUNK * 3 floats per array).
PAIRS = 4096


class SegmentSet:
    """Segments (B, 3) ``heads`` and ``tails`` with what every distance to them reuses."""

    def __init__(self, heads: np.ndarray, tails: np.ndarray):
        self.heads, self.tails = heads, tails
        self.u = tails - heads
        self.uu = np.einsum("bk,bk->b", self.u, self.u)
        self.inv_uu = np.divide(1.0, self.uu, out=np.zeros_like(self.uu), where=self.uu > 0)
        self.length = np.sqrt(self.uu)
        # coordinates by axis, for the (pairs, points) arrays of ``nearest_distances``
        self.heads_by_axis, self.tails_by_axis, self.u_by_axis = heads.T.copy(), tails.T.copy(), self.u.T.copy()

    def __len__(self) -> int:
        return len(self.heads)


def segment_distance_matrix(points: np.ndarray, segs: SegmentSet) -> np.ndarray:
    """(N, B) distances from points (N, 3) to each segment, by the expanded form (~1e-8 absolute near 0).

    |x - a - t u|^2 = |x|^2 - 2 x.a + |a|^2 - t (2 (x - a).u - t |u|^2) with
    t = clip((x - a).u / |u|^2, 0, 1): two matrix products, no (N, B, 3) array.
    """
    h, u = segs.heads, segs.u
    xu = points @ u.T - np.einsum("bk,bk->b", h, u)  # (x - a).u
    t = np.clip(xu * segs.inv_uu, 0.0, 1.0)
    d2 = np.einsum("nk,nk->n", points, points)[:, None] - 2.0 * (points @ h.T) + np.einsum("bk,bk->b", h, h)
    d2 -= t * (2.0 * xu - t * segs.uu)
    return np.sqrt(np.maximum(d2, 0.0))


def candidates(query: SegmentSet, target: SegmentSet, e_qt: tuple, e_tq: tuple, gap: np.ndarray) -> np.ndarray:
    """(Bq, Bt) bool: the target bones that may be nearest to some point of each query bone.

    ``e_qt = (E0, E1)``: (Bq, Bt) distances from the query bones' heads and
    tails to the target segments; ``e_tq``: (Bt, Bq) the reverse; ``gap``
    (Bt,): each target bone's g_b. See the module docstring for the bounds.
    """
    e0, e1 = e_qt
    f0, f1 = e_tq
    upper = (np.maximum(e0, e1) + gap).min(axis=1) + SLACK
    lower = np.maximum((e0 + e1 - query.length[:, None]) * 0.5, ((f0 + f1 - target.length[:, None]) * 0.5).T)
    return lower <= upper[:, None]


def _chunks(owner: np.ndarray, along: np.ndarray, n_owners: int) -> tuple[np.ndarray, np.ndarray]:
    """Point indices in (C, CHUNK) chunks, each of consecutive points (by ``along``) of one owner, and their owners.

    Padding repeats the chunk's first point.
    """
    order = np.argsort(owner + 0.5 * along)  # along in [0, 1]: by owner, then along it
    counts = np.bincount(owner, minlength=n_owners)
    n_chunks = -(-counts // CHUNK)
    first_chunk = np.cumsum(n_chunks) - n_chunks
    first_point = np.cumsum(counts) - counts
    sorted_owner = owner[order]
    rank = np.arange(len(owner)) - first_point[sorted_owner]
    chunk = first_chunk[sorted_owner] + rank // CHUNK
    idx = np.full((int(n_chunks.sum()), CHUNK), -1, dtype=np.int64)
    idx[chunk, rank % CHUNK] = order
    pad = idx < 0
    idx[pad] = np.broadcast_to(idx[:, :1], idx.shape)[pad]
    return idx, np.repeat(np.arange(n_owners), n_chunks)


def _point_segment(xs: tuple, segs: SegmentSet, b: np.ndarray) -> np.ndarray:
    """(P,) distances from points (3 arrays (P,), by axis) to segments b (P,), directly."""
    w = [x - c[b] for x, c in zip(xs, segs.heads_by_axis)]
    u = [c[b] for c in segs.u_by_axis]
    t = np.clip((w[0] * u[0] + w[1] * u[1] + w[2] * u[2]) * segs.inv_uu[b], 0.0, 1.0)
    r = [wk - t * uk for wk, uk in zip(w, u)]
    return np.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])


def _squared_distances(xs: list, segs: SegmentSet, bones: np.ndarray, rule: str, n: int) -> np.ndarray:
    """(P, K) squared distance from points (3 arrays (P, K), by axis) to each pair's bone under ``rule``.

    Arrays by axis rather than (P, K, 3): numpy's fast path for broadcasting
    a (P, 1) column, about 3x faster here.
    """
    h = [c[bones][:, None] for c in segs.heads_by_axis]
    u = [c[bones][:, None] for c in segs.u_by_axis]
    w = [x - hk for x, hk in zip(xs, h)]
    m = (w[0] * u[0] + w[1] * u[1] + w[2] * u[2]) * segs.inv_uu[bones][:, None]
    if rule == "segment":
        np.clip(m, 0.0, 1.0, out=m)
        r = [wk - m * uk for wk, uk in zip(w, u)]
    else:
        # the sample itself, as UniRig computes it: t (1 - l) + h l with l = i / n, i = n - k
        lam = (n - np.clip(np.rint(m * n), 1.0, float(n))) / n
        one = 1.0 - lam
        r = [x - (c[bones][:, None] * one + hk * lam) for x, c, hk in zip(xs, segs.tails_by_axis, h)]
    return r[0] * r[0] + r[1] * r[1] + r[2] * r[2]


def nearest_distances(
    points: np.ndarray,
    owner: np.ndarray,
    query: SegmentSet,
    allowed: np.ndarray,
    target: SegmentSet,
    gap: np.ndarray,
    rule: str,
    n: int = 0,
) -> np.ndarray:
    """(N,) distance from each point to the nearest target bone under ``rule``.

    points (N, 3); owner (N,) the query segment each point lies on; ``allowed``
    (Bq, Bt) from ``candidates``; ``gap`` (Bt,) as there; ``n`` the samples
    per bone of rule ``grid``. The bone-level candidates are narrowed again
    for each chunk of points by the same bounds taken on the chunk's stretch
    of its bone.
    """
    along = np.clip(np.einsum("nk,nk->n", points - query.heads[owner], query.u[owner]) * query.inv_uu[owner], 0.0, 1.0)
    idx, chunk_owner = _chunks(owner, along, len(allowed))
    rows, cols = np.nonzero(allowed)
    per_owner = np.bincount(rows, minlength=len(allowed))
    owner_first = np.cumsum(per_owner) - per_owner
    # (chunk, bone) pairs, chunk by chunk
    counts = per_owner[chunk_owner]
    pair_chunk = np.repeat(np.arange(len(idx)), counts)
    first = np.cumsum(counts) - counts
    bones = cols[owner_first[chunk_owner][pair_chunk] + np.arange(len(pair_chunk)) - first[pair_chunk]]
    # the chunk's stretch [lo, hi] of its bone, its ends' distances to each candidate
    l_chunk = along[idx]
    lo, hi = l_chunk.min(axis=1), l_chunk.max(axis=1)
    h, u = query.heads[chunk_owner].T, query.u[chunk_owner].T
    e0 = _point_segment([(hk + lo * uk)[pair_chunk] for hk, uk in zip(h, u)], target, bones)
    e1 = _point_segment([(hk + hi * uk)[pair_chunk] for hk, uk in zip(h, u)], target, bones)
    upper = np.minimum.reduceat(np.maximum(e0, e1) + gap[bones], first) + SLACK
    stretch = (hi - lo) * query.length[chunk_owner]
    keep = (e0 + e1 - stretch[pair_chunk]) * 0.5 <= upper[pair_chunk]
    pair_chunk, bones = pair_chunk[keep], bones[keep]
    counts = np.bincount(pair_chunk, minlength=len(idx))
    ends = np.cumsum(counts)
    by_axis = points.T.copy()
    out = np.empty(len(points))
    start = 0
    while start < len(idx):
        # a block of whole chunks with at most PAIRS pairs (at least one chunk)
        stop = max(start + 1, int(np.searchsorted(ends, ends[start] - counts[start] + PAIRS, side="right")))
        p0, p1 = ends[start] - counts[start], ends[stop - 1]
        block = idx[start:stop]
        at = idx[pair_chunk[p0:p1]]
        d2 = _squared_distances([c[at] for c in by_axis], target, bones[p0:p1], rule, n)
        starts = (np.cumsum(counts[start:stop]) - counts[start:stop])
        out[block] = np.sqrt(np.minimum.reduceat(d2, starts, axis=0))
        start = stop
    return out
