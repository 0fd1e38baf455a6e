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
for each chunk of ``CHUNK`` consecutive nodes of a bone, on the stretch of
the bone from the chunk's first node to the next chunk's first (the last
node for a bone's last chunk), where d_b is also at least the distance to
b's line at its nearest point of the stretch; this leaves ~2.1 bones to try
per node on noisy predictions. Everything past the bone level comes from five scalars of
each (query bone, candidate) pair, the projection m(s) = alpha + beta s and
the squared distance to b's line R(s), a quadratic, for the point at s along
the query bone (``nearest_distances``): d_b^2 = R(s) + |u_b|^2 (mu - m)^2,
mu the rule's clamped or rounded m. The chunk boundaries' distances to every
candidate are one (boundary, pair) array of it; a chunk's nodes are s = s0 +
j step, so its (node, pair) squared distances are two small matrix products
of per-pair coefficients, and the minimum over a chunk's pairs is taken
layer by layer (chunks sorted by their number of pairs). These expanded
forms err by ~1e-16 absolute (hence ``SLACK`` in the bounds); a nearest
distance below ``EXACT_BELOW`` is recomputed from the node's coordinates
against every pair its chunk kept, so the values equal a direct computation
to ~1e-16.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "RULES",
    "SegmentSet",
    "candidates",
    "joint_distances",
    "nearest_distances",
    "point_candidates",
    "segment_distance_matrix",
]

RULES = ("segment", "grid")
# Query points are evaluated in chunks of this many points of one query bone:
# large enough that numpy's per-call cost is spread, small enough to waste
# little padding at the end of a bone.
CHUNK = 20
# The bounds come from expanded-form distances (|x - h - m u|^2 expanded,
# ~1e-15 absolute error); widening them by this keeps the pruning safe.
SLACK = 1e-6
# (chunk boundary, candidate pair) values handled at once: bounds the memory of
# a pathological skeleton (every bone near every other) to ~PAIRS * CHUNK floats an array.
PAIRS = 1 << 16
# Nearest distances below this are recomputed from coordinates (the expanded
# form's ~1e-16 error in d^2 is then no longer below 1e-9 in d).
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

    def __getitem__(self, part: slice) -> SegmentSet:
        """The segments ``part`` (a slice), their arrays views of these."""
        out = object.__new__(SegmentSet)
        for name, value in self.__dict__.items():
            out.__dict__[name] = value[:, part] if name.endswith("_by_axis") else value[part]
        return out


def segment_distance_matrix(points: np.ndarray, segs: SegmentSet) -> np.ndarray:
    """(N, B) distances from points (N, 3) to each segment, by the expanded form (~1e-8 absolute near 0).

    |x - a - t u|^2 = |x - a|^2 - t (2 (x - a).u - t |u|^2) with
    t = clip((x - a).u / |u|^2, 0, 1); |x - a|^2 = |x|^2 - 2 x.a + |a|^2 and
    2 (x - a).u are each one matrix product of the points' and the segments'
    coordinates augmented by those scalars: no (N, B, 3) array.
    """
    h, u = segs.heads, segs.u
    x = np.empty((len(points), 5))
    x[:, :3], x[:, 3], x[:, 4] = points, np.einsum("nk,nk->n", points, points), 1.0
    y = np.empty((5, len(h)))
    y[:3], y[3], y[4] = -2.0 * h.T, 1.0, np.einsum("bk,bk->b", h, h)
    z = np.empty((4, len(h)))
    z[:3], z[3] = 2.0 * u.T, -2.0 * np.einsum("bk,bk->b", h, u)
    d2 = x @ y  # |x - a|^2
    xu2 = x[:, [0, 1, 2, 4]] @ z  # 2 (x - a).u
    t = xu2 * (0.5 * segs.inv_uu)
    np.clip(t, 0.0, 1.0, out=t)
    xu2 -= t * segs.uu
    xu2 *= t
    d2 -= xu2
    np.maximum(d2, 0.0, out=d2)
    return np.sqrt(d2, out=d2)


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


def point_candidates(d: np.ndarray, gap: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(point, bone) index pairs, by point: the bones that may hold the nearest sample of each of N points.

    ``d`` (N, Bt): the points' distances to the segments; a bone's nearest
    sample is at most ``gap`` (Bt,) farther than its segment, so a bone
    farther than min_b (d + gap) is never nearest.
    """
    bound = (d + gap).min(axis=1) + 2.0 * SLACK
    return np.nonzero(d <= bound[:, None])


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
    nodes: tuple[np.ndarray, ...],
    coords,
    pairs: tuple[np.ndarray, np.ndarray],
    target: SegmentSet,
    gap: np.ndarray,
    rule: str,
    n: int = 0,
) -> np.ndarray:
    """(N,) distance from each of N nodes on the query bones to the nearest target bone under ``rule``.

    ``nodes = (origin (Bq, 3), direction (Bq, 3), start (Bq,), step (Bq,),
    count (Bq,))``: query bone o carries count[o] nodes, node j at
    ``origin[o] + (start[o] + j step[o]) direction[o]`` (step >= 0); the N =
    sum(count) results come bone by bone, in node order. ``coords(sel)``
    gives the exact (len(sel), 3) coordinates of the nodes ``sel`` (indices
    into the N). ``pairs = (rows, cols)``: the (query bone, target bone)
    candidates (``np.nonzero`` of ``candidates``), sorted by query bone, at
    least one per query bone; ``gap`` (Bt,) as there; ``n`` the samples per
    bone of rule ``grid``. The bone-level
    candidates are narrowed again for each chunk of ``CHUNK`` nodes by the
    same bounds taken on the chunk's stretch.

    For node x = o + s v and bone b: w = x - h_b, m = w.u_b / |u_b|^2 = alpha +
    beta s and R(s) = |w|^2 - |u_b|^2 m^2 = r0 + s (r1 + s r2) (the squared
    distance to b's line): five scalars of the (query bone, bone) pair. With
    mu the rule's clamped (``segment``) or rounded and clamped (``grid``) m,
    |w - mu u_b|^2 = R(s) + |u_b|^2 (mu - m)^2. A chunk's nodes are s = s0 +
    j step, j = 0..CHUNK-1, so
    m and R of all its nodes are two small matrix products of per-pair
    coefficients. That expanded form errs by ~1e-16 absolute, so a nearest
    squared distance below ``EXACT_BELOW``^2 is recomputed from ``coords``.
    """
    origin, direction, start, step, count = nodes
    k_len = CHUNK
    rows, cols = pairs
    # the pairs' scalars, one row each: alpha, beta, r0, r1, r2, |u_b|^2, g_b
    # (np.take: row gathers several times faster than fancy indexing)
    w0 = np.take(origin, rows, axis=0) - np.take(target.heads, cols, axis=0)
    v, ub = np.take(direction, rows, axis=0), np.take(target.u, cols, axis=0)
    inv, uu = target.inv_uu[cols], target.uu[cols]
    alpha, beta = np.einsum("pk,pk->p", w0, ub) * inv, np.einsum("pk,pk->p", v, ub) * inv
    ua = uu * alpha
    scal = np.stack([
        alpha, beta, np.einsum("pk,pk->p", w0, w0) - ua * alpha, 2.0 * (np.einsum("pk,pk->p", w0, v) - ua * beta),
        np.einsum("pk,pk->p", v, v) - uu * beta * beta, uu, gap[cols],
    ])
    per_owner = np.bincount(rows, minlength=len(origin))
    pair_end = np.cumsum(per_owner)
    # chunks: CHUNK consecutive nodes of one bone (the last of a bone may be shorter)
    count = np.asarray(count, dtype=np.int64)
    n_chunks = -(-count // k_len)
    chunk_end = np.cumsum(n_chunks)
    chunk_bone = np.repeat(np.arange(len(count)), n_chunks)
    j0 = (np.arange(chunk_end[-1]) - (chunk_end - n_chunks)[chunk_bone]) * k_len
    length = np.minimum(count[chunk_bone] - j0, k_len)
    d_s = step[chunk_bone]
    s_lo = start[chunk_bone] + j0 * d_s
    node_first = (np.cumsum(count) - count)[chunk_bone] + j0
    v_len = np.sqrt(np.einsum("bk,bk->b", direction, direction))
    buf = np.empty((len(chunk_bone), k_len))  # squared distances, chunk by chunk
    b0 = 0
    while b0 < len(count):  # blocks of whole bones, at most PAIRS (chunk boundary, pair) values (memory)
        size = np.maximum.accumulate(n_chunks[b0:] + 1) * (pair_end[b0:] - (pair_end[b0] - per_owner[b0]))
        b1 = b0 + max(1, int(np.searchsorted(size, PAIRS, side="right")))
        p0, p1 = pair_end[b0] - per_owner[b0], pair_end[b1 - 1]
        c0, c1 = chunk_end[b0] - n_chunks[b0], chunk_end[b1 - 1]
        bones = (n_chunks[b0:b1], count[b0:b1], start[b0:b1], step[b0:b1], v_len[b0:b1])
        chunks = (s_lo[c0:c1], d_s[c0:c1], length[c0:c1], node_first[c0:c1])
        pairs = (scal[:, p0:p1], cols[p0:p1], rows[p0:p1] - b0, pair_end[b0:b1] - per_owner[b0:b1] - p0)
        _block(buf[c0:c1], bones, chunks, pairs, coords, target, rule, n)
        b0 = b1
    out = buf.reshape(-1) if (length == k_len).all() else buf[np.arange(k_len) < length[:, None]]
    np.maximum(out, 0.0, out=out)
    return np.sqrt(out, out=out)


def _block(buf, bones, chunks, pairs, coords, target: SegmentSet, rule: str, n: int) -> None:
    """``nearest_distances`` for a block of whole query bones: their chunks' squared distances into ``buf`` (C, CHUNK).

    ``bones = (chunks, nodes, start, step, |direction|)``, each (Bb,);
    ``chunks = (s0, step, length, first node)``, each (C,), bone by bone;
    ``pairs = (scalars (7, P), target bone, query bone, first pair of each
    query bone)``: the bone-level candidate pairs, grouped by query bone.
    """
    n_chunks, count, start, step, v_len = bones
    s0, d_s, length, node_first = chunks
    scal, cols, rows, owner_first = pairs
    k_len = buf.shape[1]
    chunk_first = np.cumsum(n_chunks) - n_chunks
    # chunk l of a bone spans its nodes l CHUNK .. (l + 1) CHUNK (the last node for its last chunk): those
    # boundaries' distances to each candidate, (boundary, pair) arrays from the pair scalars
    n_max = int(n_chunks.max())
    s = start + np.minimum(np.arange(n_max + 1)[:, None] * k_len, count - 1) * step  # (n_max + 1, Bb)
    alpha, beta, r0, r1, r2, uu, gap = scal
    sp = np.take(s, rows, axis=1)
    m = beta * sp
    m += alpha
    e = np.clip(m, 0.0, 1.0)
    e -= m
    e *= e
    e *= uu
    e += (r2 * sp + r1) * sp + r0
    np.sqrt(np.maximum(e, 0.0, out=e), out=e)
    lo, hi = e[:-1], e[1:]
    top = np.maximum(lo, hi)
    top += gap
    upper = np.minimum.reduceat(top, owner_first, axis=1)  # (n_max, Bb); rows past a bone's chunks unused
    upper += SLACK
    upper *= 2.0
    low = lo + hi
    low -= np.take((s[1:] - s[:-1]) * v_len, rows, axis=1)
    # d_b is at least the distance to b's line: sqrt(R) at R's minimum on the stretch (R is convex in s)
    vertex = np.divide(-0.5 * r1, r2, out=np.zeros_like(r2), where=r2 > 0)
    line = np.clip(vertex, sp[:-1], sp[1:])
    line = (r2 * line + r1) * line + r0
    np.sqrt(np.maximum(line, 0.0, out=line), out=line)
    line *= 2.0
    np.maximum(low, line, out=low)
    keep = low <= np.take(upper, rows, axis=1)  # the bounds, doubled
    keep &= np.take(np.arange(n_max)[:, None] < n_chunks, rows, axis=1)
    lk, pk = np.nonzero(keep)  # by chunk number, then pair: grouped by (chunk number, bone)
    ck = chunk_first[rows[pk]] + lk
    key = lk * len(n_chunks) + rows[pk]
    group = np.flatnonzero(np.concatenate([[True], key[1:] != key[:-1]]))
    rank = np.arange(len(key)) - np.repeat(group, np.diff(np.append(group, len(key))))
    counts = np.bincount(ck, minlength=len(buf))  # >= 1: a chunk keeps the pair of its upper bound
    # layers: chunks sorted by their number of pairs, layer r holds the r-th pair of every chunk that has one,
    # so that the minimum over a chunk's pairs is a few elementwise minima of contiguous slices
    by_count = np.argsort(-counts, kind="stable")
    pos = np.empty(len(counts), dtype=np.int64)
    pos[by_count] = np.arange(len(counts))
    per_layer = np.bincount(rank)
    layer_first = np.cumsum(per_layer) - per_layer
    src = np.empty(len(rank), dtype=np.int64)
    src[layer_first[rank] + pos[ck]] = np.arange(len(rank))
    lp, lc = pk[src], ck[src]
    alpha, beta, r0, r1, r2, uu, _ = np.take(scal, lp, axis=1)
    # the pair's coefficients in the chunk's node number j: m = A + B j, R = R0 + R1 j + R2 j^2
    sa, ds = s0[lc], d_s[lc]
    a = beta * sa + alpha
    b = beta * ds
    if rule == "grid":  # in units of 1 / n: k = clip(rint(n m), 1, n), mu = k / n
        a, b, uu = a * n, b * n, uu / (n * n)
    coef = np.stack([(r2 * sa + r1) * sa + r0, (2.0 * r2 * sa + r1) * ds, r2 * ds * ds])
    j = np.arange(k_len, dtype=np.float64)
    m = np.stack([np.ones(k_len), j], axis=1) @ np.stack([a, b])  # (CHUNK, P)
    if rule == "grid":
        mu = np.rint(m)
        np.clip(mu, 1.0, float(n), out=mu)
    else:
        mu = np.clip(m, 0.0, 1.0)
    mu -= m
    mu *= mu
    mu *= uu
    d2 = np.stack([np.ones(k_len), j, j * j], axis=1) @ coef
    d2 += mu
    best = d2[:, : per_layer[0]]
    for r in range(1, len(per_layer)):
        lo, c = layer_first[r], per_layer[r]
        np.minimum(best[:, :c], d2[:, lo : lo + c], out=best[:, :c])
    np.take(best.T, pos, axis=0, out=buf)
    near = buf < EXACT_BELOW**2
    if near.any():
        near &= np.arange(k_len) < length[:, None]
        # every candidate of each near node, its distance from the exact coordinates
        c, k = np.nonzero(near)
        if not len(c):
            return
        reps = counts[c]
        run = np.cumsum(reps) - reps
        r = np.arange(int(reps.sum())) - np.repeat(run, reps)
        which = lp[layer_first[r] + np.repeat(pos[c], reps)]
        x = np.repeat(coords(node_first[c] + k), reps, axis=0)
        d2x = _squared_distances([col[:, None] for col in x.T], target, cols[which], rule, n)[:, 0]
        buf[c, k] = np.minimum.reduceat(d2x, run)


def joint_distances(points: np.ndarray, d: np.ndarray, target: SegmentSet) -> np.ndarray:
    """(N,) exact distance of points (N, 3) to the nearest target segment (rule ``segment``), given ``d``
    (N, Bt) their expanded-form distances (``segment_distance_matrix``): the nearest by ``d`` is measured
    directly. (Rule ``grid`` measures joints as nodes of ``nearest_distances``.)
    """
    return _point_segment(list(points.T), target, np.argmin(d, axis=1))
