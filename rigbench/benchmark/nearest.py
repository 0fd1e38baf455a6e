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
the same minimum as over every bone. The same bounds are then taken again
for each run of ``CHUNK`` consecutive nodes of a bone (its stretch of the
bone in place of a), which leaves ~2.5 bones to try per node on noisy
predictions. A node's squared distance to a bone comes from a few per-pair
scalars (``nearest_distances``); below ``EXACT_BELOW`` it is recomputed from
the coordinates, so the values equal a direct computation to ~1e-16.
"""

from __future__ import annotations

import numpy as np

__all__ = ["RULES", "SegmentSet", "candidates", "joint_distances", "nearest_distances", "segment_distance_matrix"]

RULES = ("segment", "grid")
# Query points are evaluated in chunks of this many points of one query bone:
# large enough that numpy's per-call cost is spread, small enough to waste
# little padding at the end of a bone.
CHUNK = 20
# The bounds come from expanded-form distances (|x - h - m u|^2 expanded,
# ~1e-15 absolute error); widening them by this keeps the pruning safe.
SLACK = 1e-6
# (chunk, bone) pairs handled at once: bounds the memory of a pathological
# skeleton (every bone near every other) to ~PAIRS * CHUNK floats an array.
PAIRS = 16384
# Nearest distances below this are recomputed from coordinates (the expanded
# form's ~1e-17 error in d^2 is then no longer below 1e-9 in d).
EXACT_BELOW = 1e-4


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
    t = np.minimum(np.maximum(xu * segs.inv_uu, 0.0), 1.0)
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


def _chunks(owner: np.ndarray, n_owners: int) -> tuple[np.ndarray, np.ndarray]:
    """Point indices in (C, CHUNK) chunks of consecutive points of one owner, and the chunks' owners.

    ``owner`` is sorted (points come bone by bone); padding repeats the
    chunk's first point, so a chunk's largest index is its last point.
    """
    counts = np.bincount(owner, minlength=n_owners)
    if not (counts % CHUNK).any():  # whole chunks (UniRig's 100 samples a bone): no padding
        return np.arange(len(owner)).reshape(-1, CHUNK), np.repeat(np.arange(n_owners), counts // CHUNK)
    n_chunks = -(-counts // CHUNK)
    first_chunk = np.cumsum(n_chunks) - n_chunks
    first_point = np.cumsum(counts) - counts
    rank = np.arange(len(owner)) - first_point[owner]
    idx = np.full((int(n_chunks.sum()), CHUNK), -1, dtype=np.int64)
    idx[first_chunk[owner] + rank // CHUNK, rank % CHUNK] = np.arange(len(owner))
    pad = idx < 0
    if pad.any():
        idx[pad] = np.broadcast_to(idx[:, :1], idx.shape)[pad]
    return idx, np.repeat(np.arange(n_owners), n_chunks)


def _point_segment(xs: tuple, segs: SegmentSet, b: np.ndarray) -> np.ndarray:
    """(P,) distances from points (3 arrays (P,), by axis) to segments b (P,), directly."""
    w = [x - c[b] for x, c in zip(xs, segs.heads_by_axis)]
    u = [c[b] for c in segs.u_by_axis]
    t = np.minimum(np.maximum((w[0] * u[0] + w[1] * u[1] + w[2] * u[2]) * segs.inv_uu[b], 0.0), 1.0)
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
    nodes: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    coords,
    allowed: np.ndarray,
    target: SegmentSet,
    gap: np.ndarray,
    rule: str,
    n: int = 0,
) -> np.ndarray:
    """(N,) distance from each of N nodes on the query bones to the nearest target bone under ``rule``.

    ``nodes = (origin (Bq, 3), direction (Bq, 3), along (N,), owner (N,))``:
    node i is ``origin[o] + along[i] direction[o]`` for o = owner[i], nodes
    bone by bone (owner sorted) and in order along each bone, so a run of
    them spans the stretch between its first and last. ``coords(sel)`` gives
    the exact (len(sel), 3) coordinates of the nodes ``sel``. ``allowed``
    (Bq, Bt) from ``candidates``; ``gap`` (Bt,) as there; ``n`` the samples
    per bone of rule ``grid``. The bone-level candidates are narrowed again
    for each chunk of nodes by the same bounds taken on the chunk's stretch.

    For node x = o + s v and bone b: w = x - h_b, m = w.u_b / |u_b|^2 = alpha +
    beta s, and |w - mu u_b|^2 = |o - h_b|^2 + s (2 (o - h_b).v + s |v|^2) +
    mu |u_b|^2 (mu - 2 m) for the rule's mu: a few products of per-pair
    scalars, no coordinates. That expanded form errs by ~1e-17 absolute, so a
    nearest distance below ``EXACT_BELOW`` is recomputed from ``coords``.
    """
    origin, direction, along, owner = nodes
    idx, chunk_owner = _chunks(owner, len(allowed))
    rows, cols = np.nonzero(allowed)
    per_owner = np.bincount(rows, minlength=len(allowed))
    owner_first = np.cumsum(per_owner) - per_owner
    ends = np.cumsum(per_owner[chunk_owner])
    out = np.empty(len(along))
    start = 0
    while start < len(idx):  # blocks of whole chunks with at most PAIRS candidate pairs (memory)
        limit = ends[start] - per_owner[chunk_owner[start]] + PAIRS
        stop = max(start + 1, int(np.searchsorted(ends, limit, side="right")))
        c_own = chunk_owner[start:stop]
        counts = per_owner[c_own]
        pair_chunk = np.repeat(np.arange(stop - start), counts)
        first = np.cumsum(counts) - counts
        bones = cols[owner_first[c_own][pair_chunk] + np.arange(len(pair_chunk)) - first[pair_chunk]]
        chunks = (origin[c_own], direction[c_own], along, idx[start:stop])
        _block(out, chunks, coords, pair_chunk, bones, target, gap, rule, n)
        start = stop
    return out


def _block(out, chunks, coords, pair_chunk, bones, target: SegmentSet, gap, rule: str, n: int) -> None:
    """``nearest_distances`` for a block of chunks and their bone-level (chunk, bone) pairs, written into ``out``.

    ``chunks = (origin (C, 3), direction (C, 3), along, idx (C, K))``: each chunk's bone and its nodes.
    """
    origin, direction, along, idx = chunks
    counts = np.bincount(pair_chunk, minlength=len(idx))
    first = np.cumsum(counts) - counts
    # the chunk's stretch of its bone (first to last node), its ends' distances to each candidate
    o, v = origin.T, direction.T
    s_lo, s_hi = along[idx[:, 0]], along[idx.max(axis=1)]
    e0 = _point_segment([(ok + s_lo * vk)[pair_chunk] for ok, vk in zip(o, v)], target, bones)
    e1 = _point_segment([(ok + s_hi * vk)[pair_chunk] for ok, vk in zip(o, v)], target, bones)
    upper = np.minimum.reduceat(np.maximum(e0, e1) + gap[bones], first) + SLACK
    stretch = np.abs(s_hi - s_lo) * np.sqrt(np.einsum("kc,kc->c", v, v))
    keep = (e0 + e1 - stretch[pair_chunk]) * 0.5 <= upper[pair_chunk]
    pair_chunk, bones = pair_chunk[keep], bones[keep]
    counts = np.bincount(pair_chunk, minlength=len(idx))
    first = np.cumsum(counts) - counts
    # per-pair scalars of the expanded form
    w0 = origin[pair_chunk] - target.heads[bones]
    va, ub = direction[pair_chunk], target.u[bones]
    inv = target.inv_uu[bones]
    alpha, beta = np.einsum("pk,pk->p", w0, ub) * inv, np.einsum("pk,pk->p", va, ub) * inv
    c0, c1, c2 = np.einsum("pk,pk->p", w0, w0), 2.0 * np.einsum("pk,pk->p", w0, va), np.einsum("pk,pk->p", va, va)
    uu = target.uu[bones]
    s = along[idx][pair_chunk]  # (P, K)
    if rule == "grid":  # in units of 1 / n: k = clip(rint(n m), 1, n), mu = k / n
        alpha, beta, uu = alpha * n, beta * n, uu / (n * n)
    m = beta[:, None] * s
    m += alpha[:, None]
    mu = np.maximum(m, 0.0) if rule == "segment" else np.maximum(np.rint(m), 1.0)
    np.minimum(mu, 1.0 if rule == "segment" else float(n), out=mu)
    d2 = c2[:, None] * s
    d2 += c1[:, None]
    d2 *= s
    d2 += c0[:, None]
    m *= -2.0
    m += mu
    m *= mu
    m *= uu[:, None]
    d2 += m
    best = np.minimum.reduceat(d2, first, axis=0)  # (C, K)
    out[idx] = np.sqrt(np.maximum(best, 0.0))
    near = best < EXACT_BELOW**2
    if near.any():
        # the winning pair of each near node, its distance from the exact coordinates
        hit = np.flatnonzero(near.any(axis=1))
        sub_first = np.cumsum(counts[hit]) - counts[hit]
        pairs = np.arange(int(counts[hit].sum())) + np.repeat(first[hit] - sub_first, counts[hit])
        winner = np.where(d2[pairs] <= best[pair_chunk[pairs]], pairs[:, None], -1)
        winner = np.maximum.reduceat(winner, sub_first, axis=0)[near[hit]]
        sel = idx[hit][near[hit]]
        xs = list(coords(sel).T)
        out[sel] = np.sqrt(_squared_distances([x[:, None] for x in xs], target, bones[winner], rule, n)[:, 0])


def joint_distances(points: np.ndarray, d: np.ndarray, target: SegmentSet, rule: str, n: int = 0) -> np.ndarray:
    """(N,) exact distance of points (N, 3) to the nearest target bone, given ``d`` (N, Bt) their expanded-form
    distances (``segment_distance_matrix``): the nearest by ``d`` (rule ``segment``) or every bone (``grid``)
    is measured directly.
    """
    if rule == "segment":
        return _point_segment(list(points.T), target, np.argmin(d, axis=1))
    bones = np.tile(np.arange(len(target)), len(points))
    xs = [np.repeat(c, len(target))[:, None] for c in points.T]
    return np.sqrt(_squared_distances(xs, target, bones, rule, n).reshape(len(points), -1).min(axis=1))
