"""Tree tools shared by the structural rules: children lists, symmetry, limb chains.

``Tree`` indexes a topologically ordered skeleton; ``lateral_axes`` finds
the body's left-right and forward axes from its mirror symmetry;
``segment`` names the joints of a limb chain by height; ``ground_legs``
finds the chains that reach the ground; ``longest_path`` is the spine
finder. Pure numpy (and scipy's k-d tree for the symmetry test).
"""

from __future__ import annotations

import numpy as np

__all__ = ["Tree", "ground_legs", "lateral_axes", "longest_path", "median", "norms", "segment", "symmetry_axis"]

_PAW = 0.4         # an animal's leg chain ends this low (rigs often stop at the knee or hock)


class Tree:
    """Children lists and subtree extents of a topologically ordered tree.

    Built with Python lists, not numpy scalars: the rules visit joints one
    at a time, and indexing a list is ~10x cheaper than indexing an array.
    """

    def __init__(self, joints: np.ndarray, parents: np.ndarray) -> None:
        self.p = joints
        self.parents = parents
        n = len(parents)
        par = np.asarray(parents).tolist()
        self.par: list[int] = par  # parents as a list
        self.children: list[list[int]] = [[] for _ in range(n)]
        for k in range(1, n):
            self.children[par[k]].append(k)
        lo = joints[:, 1].tolist()
        hi = list(lo)
        size = [1] * n
        for k in range(n - 1, 0, -1):  # parents[k] < k: children are folded in first
            q = par[k]
            # The comparisons of min()/max() (first argument kept on ties and NaN).
            if lo[k] < lo[q]:
                lo[q] = lo[k]
            if hi[k] > hi[q]:
                hi[q] = hi[k]
            size[q] += size[k]
        self.min_y = np.array(lo, np.float64)
        self.max_y = np.array(hi, np.float64)
        self.size = np.array(size, np.int64)
        self._subtrees: dict[int, list[int]] = {}

    def subtree(self, k: int) -> list[int]:
        """Joints of ``k``'s subtree, ``k`` first (depth-first). Cached: callers must not mutate it."""
        out = self._subtrees.get(k)
        if out is None:
            out, stack = [], [k]
            while stack:
                j = stack.pop()
                out.append(j)
                stack.extend(self.children[j])
            self._subtrees[k] = out
        return out

    def farthest(self, ids: list[int], origin: np.ndarray) -> int:
        """``max(ids, key=lambda j: (|p[j] - origin|, -j))``: the farthest joint, the lowest index on ties."""
        d = norms(self.p[ids] - origin).tolist()
        return max(zip(d, ids), key=lambda t: (t[0], -t[1]))[1]

    def chain_to(self, top: int, leaf: int) -> list[int]:
        path, par = [leaf], self.par
        while path[-1] != top:
            path.append(par[path[-1]])
        return path[::-1]


def norms(x: np.ndarray) -> np.ndarray:
    """(N,) Euclidean norms of the rows of ``x`` (N, 3), bit for bit ``np.linalg.norm`` of each row.

    ``np.linalg.norm`` of a vector is ``sqrt(x.dot(x))`` (a BLAS dot, which
    may fuse multiply-adds); a stacked ``matmul`` of row by column runs the
    same dot per row, so the floats (and every tie the rules break on them)
    are the same as the one-at-a-time calls, at a fraction of the cost.
    """
    x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1, 3)
    return np.sqrt(np.matmul(x[:, None, :], x[:, :, None]).reshape(-1))


def median(x: np.ndarray) -> np.floating:
    """``np.median`` of a 1-D float64 array, bit for bit, at a fraction of its cost on a skeleton's joints.

    np.median partitions at the middle (and last) positions, returns NaN
    when the last is NaN, else the mean of the middle one or two values
    (an add-reduce, which starts from +0.0, divided by the count); the same
    calls on the same elements, without its axis and dispatch overhead.
    """
    n = len(x)
    if n == 0:
        return np.median(x)  # its NaN and warning
    h = n // 2
    part = np.partition(x, [h - 1, h, -1] if n % 2 == 0 else [h, -1])
    if np.isnan(part[-1]):
        return np.float64(np.nan)
    return np.add.reduce(part[h : h + 1]) / 1 if n % 2 else np.add.reduce(part[h - 1 : h + 1]) / 2


def _asymmetry(joints: np.ndarray, axis: int) -> float:
    """Mean distance from each joint, mirrored across ``axis`` about the median, to the nearest joint."""
    mirrored = joints.copy()
    mirrored[:, axis] = 2 * median(joints[:, axis]) - mirrored[:, axis]
    if 0 < len(joints) <= 200 and np.isfinite(joints).all():
        # Brute-force nearest joints: for a skeleton cheaper than building a KD-tree,
        # and the same floats (squared differences summed in axis order, then sqrt).
        d2 = (mirrored[:, None, 0] - joints[None, :, 0]) ** 2
        d2 += (mirrored[:, None, 1] - joints[None, :, 1]) ** 2
        d2 += (mirrored[:, None, 2] - joints[None, :, 2]) ** 2
        return float(np.sqrt(d2.min(axis=1)).mean())
    from scipy.spatial import cKDTree

    return float(cKDTree(joints).query(mirrored)[0].mean())


def symmetry_axis(joints: np.ndarray) -> int | None:
    """0 (X) or 2 (Z): the horizontal axis the joints are clearly more mirror-symmetric across; None if neither."""
    scale = max(float(np.ptp(joints, axis=0).max()), 1e-12)
    ax, az = _asymmetry(joints, 0), _asymmetry(joints, 2)
    return None if abs(ax - az) <= 0.02 * scale else (0 if ax < az else 2)


def lateral_axes(joints: np.ndarray, humanoid: bool, symmetry: int | str | None = "auto") -> tuple[int, int, float]:
    """(lateral axis, forward axis, sign) among X and Z.

    Lateral is the axis the skeleton is mirror-symmetric across (left and right
    limbs, wings, fins; ``symmetry`` passes a precomputed ``symmetry_axis``);
    when X and Z are about equally symmetric, the widest horizontal axis for
    humanoids (arms) and the other for the rest (body length). ``sign`` makes
    +lateral the character's left: +1 for X (facing +Z), -1 for Z (facing +X).
    """
    spread = np.ptp(joints, axis=0)
    wide = 0 if spread[0] >= spread[2] else 2
    lat = wide if humanoid else 2 - wide
    sym = symmetry_axis(joints) if symmetry == "auto" else symmetry
    if sym is not None:
        lat = int(sym)
    return lat, 2 - lat, 1.0 if lat == 0 else -1.0


def segment(chain: list[int], y: np.ndarray, names: tuple[str, str, str, str, str]) -> dict[int, str]:
    """Classes of a limb chain top -> bottom: (girdle, upper, lower, foot, toe) by height.

    The foot is the first joint near the chain's bottom; what follows it are toes;
    the girdle (shoulder) is only used when three joints precede the foot.
    """
    girdle, upper, lower, end, toe = names
    out: dict[int, str] = {}
    top, bottom = y[chain[0]], y[chain[-1]]
    drop = max(top - bottom, 1e-9)
    foot = next((i for i, k in enumerate(chain) if y[k] <= bottom + 0.15 * drop), len(chain) - 1)
    foot = max(foot, min(2, len(chain) - 1))
    start = 0
    if girdle and foot >= 3:
        out[chain[0]] = girdle
        start = 1
    mid = y[chain[start]] - 0.3 * (y[chain[start]] - y[chain[foot]])  # knees sit 35-50% down
    for i in range(start, foot):
        out[chain[i]] = upper if (i == start or y[chain[i]] > mid) else lower
    if foot == len(chain) - 1 and len(chain) >= 2 and foot - start <= 1:
        out[chain[foot]] = lower if foot == start else end
    out.setdefault(chain[foot], end)
    for i in range(foot + 1, len(chain)):
        out[chain[i]] = toe
    return out


def ground_legs(tree: Tree) -> list[tuple[int, int]]:
    """(leg top, foot leaf) of every chain that drops to the ground on its own."""
    n = len(tree.parents)
    y = tree.p[:, 1]
    y0, height = y.min(), max(y.max() - y.min(), 1e-9)
    extent = max(float(np.ptp(tree.p, axis=0).max()), 1e-9)
    yl, par = y.tolist(), tree.par
    low = y0 + _PAW * height
    ground = [k for k in range(n) if not tree.children[k] and yl[k] < low]
    ground_set = set(ground)
    count = [0] * n
    for g in ground:
        k = g
        while k >= 0:
            count[k] += 1
            k = par[k]
    legs: dict[int, int] = {}
    for g in ground:
        k = g
        q = par[k]
        if q > 0 and all(c in ground_set for c in tree.children[q]):
            k = q  # several toes on one foot: the foot is the leg's end
        while par[k] > 0 and count[par[k]] == count[k]:
            k = par[k]
        chain = tree.chain_to(k, g)
        # A leg is long next to the body: a fish's fin rays pointing down are not legs
        # (the length, the costly test, last).
        if k != 0 and yl[k] - yl[g] > 0.25 * height and len(chain) >= 2 \
                and float(np.linalg.norm(np.diff(tree.p[chain], axis=0), axis=1).sum()) > 0.1 * extent:
            if k not in legs or yl[g] < yl[legs[k]]:
                legs[k] = g
    return sorted(legs.items())


def longest_path(tree: Tree, allowed: np.ndarray, weight: np.ndarray | None = None) -> list[int]:
    """Longest (bone-length weighted) path through the allowed joints, as a list of joints.

    ``weight``: (3,) per-axis factors on bone vectors; a zero lateral factor keeps
    sideways chains (a bird's wings) from winning over the head-to-tail body.
    """
    weight = np.ones(3) if weight is None else np.asarray(weight, float)
    n = len(tree.parents)
    par = np.asarray(tree.parents).tolist()
    # Weighted bone lengths, once per bone (the floats of a per-edge np.linalg.norm,
    # so the path sums and the ties between them are unchanged).
    length = [0.0, *norms((tree.p[1:] - tree.p[par[1:]]) * weight).tolist()] if n > 1 else [0.0]
    adj: list[list[tuple[int, float]]] = [[] for _ in range(n)]
    ok = np.asarray(allowed, bool).tolist()
    for k in range(1, n):
        q = par[k]
        if ok[k] and ok[q]:
            adj[k].append((q, length[k]))
            adj[q].append((k, length[k]))

    def far(src: int) -> tuple[int, dict[int, int]]:
        dist, prev, stack = {src: 0.0}, {src: -1}, [src]
        while stack:
            u = stack.pop()
            for v, w in adj[u]:
                if v not in dist:
                    dist[v] = dist[u] + w
                    prev[v] = u
                    stack.append(v)
        end = max(dist, key=lambda k: (dist[k], -k))
        return end, prev

    start = next(k for k in range(n) if allowed[k])
    a, _ = far(start)
    b, prev = far(a)
    path = [b]
    while prev[path[-1]] != -1:
        path.append(prev[path[-1]])
    return path  # b ... a
