"""Mesh geometry for curation: welding, connected components, point-to-surface distance.

Pure numpy (+ scipy's sparse graph and KD-tree). Inputs are ``vertices
(V, 3) float64`` and ``faces (F, 3) int`` triangle indices.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = [
    "TriangleTerms",
    "component_bboxes",
    "cross_rows",
    "face_areas",
    "face_normals",
    "mesh_components",
    "point_triangle_distance",
    "points_surface_distance",
    "row_norms",
    "triangle_terms",
    "vertex_areas",
    "weld_vertices",
]


def weld_vertices(vertices: np.ndarray, tol: float) -> np.ndarray:
    """(V,) int64 weld id per vertex: vertices within ~``tol`` share an id.

    Exporters split vertices at UV and normal seams (a glTF character is
    hundreds of index-space islands), so topology is read on positions
    rounded to a ``tol`` grid. Two copies of one seam vertex differ by
    float noise (~1e-7 relative), far below ``tol``; only a whole seam whose
    every pair straddled a grid line could split, which does not happen.
    """
    v = np.asarray(vertices, np.float64).reshape(-1, 3)
    if len(v) == 0:
        return np.zeros(0, np.int64)
    keys = np.floor(v / max(tol, np.finfo(float).tiny) + 0.5)
    # Per-column reductions: an axis-0 reduction of an (V, 3) array runs ~6x slower.
    kmin = [float(keys[:, k].min()) for k in range(3)]
    dims = [float(keys[:, k].max()) - kmin[k] + 1 for k in range(3)]
    if dims[0] * dims[1] * dims[2] < 2.0**62:  # np.prod's product, in Python floats (np.prod of a list is slow)
        # One int64 per vertex: a 1-D sort is ~20x faster than unique(axis=0).
        # Column by column: broadcasting a (3,) row over (V, 3) runs a 3-long inner loop per vertex.
        k0, k1, k2 = ((keys[:, c] - kmin[c]).astype(np.int64) for c in range(3))
        flat = (k0 * int(dims[1]) + k1) * int(dims[2]) + k2
        # np.unique(flat, return_inverse=True)'s inverse from one argsort: each key's rank among the distinct ones.
        order = np.argsort(flat)
        s = flat[order]
        new = np.empty(len(s), np.int64)
        new[0] = 0
        np.not_equal(s[1:], s[:-1], out=new[1:])
        inverse = np.empty(len(s), np.int64)
        inverse[order] = np.cumsum(new)
        return inverse
    _, inverse = np.unique(keys.astype(np.int64), axis=0, return_inverse=True)
    return inverse.reshape(-1).astype(np.int64)


def mesh_components(vertices: np.ndarray, faces: np.ndarray, tol: float) -> tuple[np.ndarray, int]:
    """Connected components of the triangle mesh after welding.

    Returns ``(comp (V,) int64, n)``: the component of each vertex, -1 for
    vertices no face uses (they have no surface), components numbered
    0..n-1 in order of their smallest vertex index (deterministic).
    """
    faces = np.asarray(faces, np.int64).reshape(-1, 3)
    n_v = len(np.asarray(vertices).reshape(-1, 3))
    comp = np.full(n_v, -1, np.int64)
    if len(faces) == 0 or n_v == 0:
        return comp, 0
    weld = weld_vertices(vertices, tol)
    n_w = int(weld.max()) + 1
    wf = weld[faces]
    labels = _edge_components(n_w, np.concatenate([wf[:, 0], wf[:, 1]]), np.concatenate([wf[:, 1], wf[:, 2]]))
    used = np.zeros(n_v, bool)
    used[faces.reshape(-1)] = True
    raw = labels[weld]
    # Renumber by first vertex so the numbering never depends on scipy internals (the first vertex
    # of each label by an unbuffered minimum rather than a sort).
    idx = np.flatnonzero(used)
    r = raw[idx]
    first = np.full(int(raw.max()) + 1, len(idx), np.int64)
    np.minimum.at(first, r, np.arange(len(idx)))
    present = np.flatnonzero(first < len(idx))
    lut = np.full(len(first), -1, np.int64)
    lut[present[np.argsort(first[present], kind="stable")]] = np.arange(len(present))
    comp[idx] = lut[r]
    return comp, len(present)


def _edge_components(n: int, u: np.ndarray, v: np.ndarray, max_rounds: int = 64) -> np.ndarray:
    """(n,) component label per node of the undirected graph with edges (u[i], v[i]).

    Labels are node ids (the smallest of each component's hooked roots), not
    0..k-1; callers renumber. Hook-and-jump label propagation in numpy: each
    round hooks every edge's larger root onto the smaller one, then pointer
    jumping flattens the trees. A mesh settles in a few rounds and this is
    ~6x faster than building a scipy sparse graph for each asset; a graph
    still unsettled after ``max_rounds`` goes to scipy instead.
    """
    lab = np.arange(n)
    for _ in range(max_rounds):
        lu, lv = lab[u], lab[v]
        differ = lu != lv
        if not differ.any():
            return lab
        lu, lv = lu[differ], lv[differ]
        np.minimum.at(lab, np.maximum(lu, lv), np.minimum(lu, lv))
        while True:
            nxt = lab[lab]
            if (nxt == lab).all():  # np.array_equal without its argument checks
                break
            lab = nxt
    # scipy is imported where it is used: importing it is ~0.3 s that `rigbench --help`, the
    # parent of a curation run and most assets (the fast path above) never need.
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    graph = coo_matrix((np.ones(len(u), np.int8), (u, v)), shape=(n, n))
    return connected_components(graph, directed=False)[1]


class TriangleTerms(NamedTuple):
    """Per-face corners (F, 3) ``a``, ``b``, ``c``, edges ``ab = b - a``, ``ac = c - a``, and
    ``cross = ab x ac`` (twice the area-weighted normal), all float64."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    ab: np.ndarray
    ac: np.ndarray
    cross: np.ndarray


def triangle_terms(vertices: np.ndarray, faces: np.ndarray) -> TriangleTerms:
    """The per-face terms that surface sampling and the near-duplicate fingerprint both read, computed once."""
    v = np.asarray(vertices, np.float64).reshape(-1, 3)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    a, b, c = (np.take(v, f[:, k], axis=0) for k in range(3))  # take: ~4x faster than v[idx]
    ab, ac = b - a, c - a
    return TriangleTerms(a, b, c, ab, ac, cross_rows(ab, ac))


def component_bboxes(vertices: np.ndarray, comp: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(lo (n, 3), hi (n, 3)) bounding boxes of the components (vertices with comp -1 ignored)."""
    v = np.asarray(vertices, np.float64).reshape(-1, 3)
    lo = np.full((n, 3), np.inf)
    hi = np.full((n, 3), -np.inf)
    keep = np.flatnonzero(comp >= 0)
    if len(keep) == 0:
        return lo, hi
    order = keep[np.argsort(comp[keep], kind="stable")]
    c = comp[order]
    starts = np.flatnonzero(np.concatenate(([True], c[1:] != c[:-1])))  # np.r_'s index tricks cost more
    for k in range(3):  # per column: an axis-0 reduceat over (V, 3) runs a 3-long inner loop per row
        col = v[order, k]
        lo[c[starts], k] = np.minimum.reduceat(col, starts)
        hi[c[starts], k] = np.maximum.reduceat(col, starts)
    return lo, hi


def face_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) float64 triangle areas."""
    return 0.5 * row_norms(_cross(vertices, faces))


def row_norms(x: np.ndarray) -> np.ndarray:
    """(N,) Euclidean norms of the rows of ``x`` (N, 3) float64, bit-identical to ``np.linalg.norm(x, axis=1)``.

    That is ``sqrt((x0*x0 + x1*x1) + x2*x2)`` per row (a reduction over
    three elements adds them in order); spelled out on the columns it runs
    ~4x faster than the axis reduction's length-3 inner loops.
    """
    x = np.asarray(x, np.float64).reshape(-1, 3)
    return np.sqrt(x[:, 0] * x[:, 0] + x[:, 1] * x[:, 1] + x[:, 2] * x[:, 2])


def vertex_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V,) float64: a third of the area of every triangle using the vertex."""
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    return np.bincount(f.reshape(-1), weights=np.repeat(face_areas(vertices, f) / 3.0, 3),
                       minlength=len(np.asarray(vertices).reshape(-1, 3)))


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) float64 unit normals by the right-hand rule; zero rows for degenerate faces."""
    c = _cross(vertices, faces)
    norm = np.linalg.norm(c, axis=1, keepdims=True)
    return np.divide(c, norm, out=np.zeros_like(c), where=norm > 0)


def _cross(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    v = np.asarray(vertices, np.float64).reshape(-1, 3)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    a, b, c = (np.take(v, f[:, k], axis=0) for k in range(3))  # take: ~4x faster than v[idx]
    return cross_rows(b - a, c - a)


def cross_rows(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(N, 3) row-wise cross products of (N, 3) float64 arrays, bit-identical to ``np.cross``.

    np.cross's own arithmetic (the same products and differences, so the
    same floats) without its axis shuffling, which costs more than the math.
    """
    out = np.empty_like(x)
    out[:, 0] = x[:, 1] * y[:, 2] - x[:, 2] * y[:, 1]
    out[:, 1] = x[:, 2] * y[:, 0] - x[:, 0] * y[:, 2]
    out[:, 2] = x[:, 0] * y[:, 1] - x[:, 1] * y[:, 0]
    return out


def point_triangle_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Euclidean distance from points to triangles, elementwise.

    p, a, b, c: (N, 3) (broadcastable). Returns (N,) float64. Closest point
    by Voronoi regions of the triangle (Ericson, Real-Time Collision
    Detection §5.1.5), vectorised; degenerate triangles fall back to their
    edges through the same region tests.
    """
    p, a, b, c = (np.asarray(x, np.float64) for x in (p, a, b, c))
    p, a, b, c = np.broadcast_arrays(p, a, b, c)
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = _dot(ab, ap), _dot(ac, ap)
    bp = p - b
    d3, d4 = _dot(ab, bp), _dot(ac, bp)
    cp = p - c
    d5, d6 = _dot(ab, cp), _dot(ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    # Interior by default; each region test below overrides where it holds.
    denom = va + vb + vc
    safe = np.where(np.abs(denom) > 0, denom, 1.0)
    v = vb / safe
    w = vc / safe
    closest = a + ab * v[:, None] + ac * w[:, None]
    regions = [
        # edge BC
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0),
         lambda: b + (c - b) * _ratio(d4 - d3, (d4 - d3) + (d5 - d6))[:, None]),
        # edge AC
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), lambda: a + ac * _ratio(d2, d2 - d6)[:, None]),
        # edge AB
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), lambda: a + ab * _ratio(d1, d1 - d3)[:, None]),
        ((d6 >= 0) & (d5 <= d6), lambda: c),  # vertex C
        ((d3 >= 0) & (d4 <= d3), lambda: b),  # vertex B
        ((d1 <= 0) & (d2 <= 0), lambda: a),  # vertex A
    ]
    for mask, point in regions:
        if mask.any():
            closest = np.where(mask[:, None], point(), closest)
    return np.linalg.norm(p - closest, axis=1)


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", x, y)


def _ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    return np.clip(num / np.where(den != 0, den, 1.0), 0.0, 1.0)


# Points x vertices up to which the KD-tree fallback tries every vertex instead (no scipy import, no tree
# build: a few leaves outside a mesh of ~10k vertices cost well under a millisecond).
BRUTE_FORCE_PAIRS = 4_000_000


def points_surface_distance(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                            within: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Distance from each point to the triangle surface, and the nearest face.

    points: (P, 3). Returns ``(distance (P,) float64, face (P,) int64)``.
    With ``within=None`` both are exact. With a tolerance, distances <=
    ``within`` are exact; larger ones are a lower bound > ``within`` (face
    -1 when no triangle was examined), which is all a tolerance test needs.
    With a tolerance, each point first tries the triangles whose bounding
    box, grown by ``within``, holds it (a triangle within ``within`` of a
    point always is one): when the nearest of them is within the tolerance
    it is the nearest of all, found without a KD-tree (the containment
    test's usual case, a leaf just outside its part's box). Other points
    take the KD-tree path: a triangle within r of a point has every vertex
    within r + longest edge of it, and the nearest vertex distance bounds
    the surface distance from above. Both paths compute each distance with
    ``point_triangle_distance`` and break ties towards the lower face
    index, so they return the same floats and faces.
    """
    points = np.asarray(points, np.float64).reshape(-1, 3)
    v = np.asarray(vertices, np.float64).reshape(-1, 3)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    out = np.full(len(points), np.inf)
    face = np.full(len(points), -1, np.int64)
    if len(f) == 0 or len(points) == 0:
        return out, face
    rest = np.arange(len(points))
    if within is not None:
        a, b, c = (np.take(v, f[:, k], axis=0) for k in range(3))
        # Per-coordinate face boxes, grown by a hair more than ``within`` so that rounding never drops a
        # triangle at the tolerance (an extra candidate changes nothing: only the nearest counts).
        pad = float(within) * (1 + 1e-6) + 1e-300
        lo = [np.minimum(np.minimum(a[:, k], b[:, k]), c[:, k]) for k in range(3)]
        hi = [np.maximum(np.maximum(a[:, k], b[:, k]), c[:, k]) for k in range(3)]
        glo, ghi = [x - pad for x in lo], [x + pad for x in hi]
        missed = []
        for i, p in enumerate(points.tolist()):
            box = (glo[0] <= p[0]) & (ghi[0] >= p[0]) & (glo[1] <= p[1]) & (ghi[1] >= p[1])
            box &= (glo[2] <= p[2]) & (ghi[2] >= p[2])
            cand = np.flatnonzero(box)
            if len(cand) > 8:
                # Only triangles whose box is no farther than the nearest candidate corner can be nearest
                # (a corner is a surface point); a relative hair of slack keeps rounding from dropping one.
                gap = [np.maximum(np.maximum(lo[k][cand] - p[k], p[k] - hi[k][cand]), 0.0) for k in range(3)]
                low = gap[0] * gap[0] + gap[1] * gap[1] + gap[2] * gap[2]
                ac = a[cand]
                corner = ((ac[:, 0] - p[0]) ** 2 + (ac[:, 1] - p[1]) ** 2 + (ac[:, 2] - p[2]) ** 2).min()
                cand = cand[low <= corner * (1 + 1e-6) + 1e-300]
            if len(cand):
                d = point_triangle_distance(points[i][None], a[cand], b[cand], c[cand])
                k = int(np.argmin(d))
                if d[k] <= within:
                    out[i], face[i] = float(d[k]), int(cand[k])
                    continue
            missed.append(i)
        rest = np.asarray(missed, np.int64)
        if len(rest) == 0:
            return out, face
    out[rest], face[rest] = _kdtree_surface_distance(points[rest], v, f, within)
    return out, face


def _kdtree_surface_distance(points: np.ndarray, v: np.ndarray, f: np.ndarray,
                             within: float | None) -> tuple[np.ndarray, np.ndarray]:
    """``points_surface_distance`` by a KD-tree on the vertices (any point; the exact path for within=None)."""
    face = np.full(len(points), -1, np.int64)
    used = np.unique(f)
    tri = v[f]
    edge = float(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max())
    if len(points) * len(used) <= BRUTE_FORCE_PAIRS:
        return _brute_surface_distance(points, v[used], used, f, tri, edge, within)
    from scipy.spatial import cKDTree

    tree = cKDTree(v[used])
    nearest, _ = tree.query(points)
    # Any surface point is within one edge length of a vertex of its triangle.
    out = np.maximum(nearest - edge, 0.0)
    radius = nearest if within is None else np.minimum(nearest, within)
    # Vertex -> faces incidence (CSR) for the candidate lookup.
    order = np.argsort(f.reshape(-1), kind="stable")
    flat_f = order // 3
    starts = np.searchsorted(f.reshape(-1)[order], np.arange(len(v) + 1))
    for i in range(len(points)):
        hits = tree.query_ball_point(points[i], float(radius[i]) + edge)
        if not hits:
            continue  # every vertex is beyond within + edge: the lower bound exceeds within
        verts = used[np.asarray(hits)]
        lo, n = starts[verts], starts[verts + 1] - starts[verts]
        idx = np.repeat(lo - np.cumsum(n) + n, n) + np.arange(int(n.sum()))
        cand = np.unique(flat_f[idx])
        d = point_triangle_distance(points[i][None], tri[cand, 0], tri[cand, 1], tri[cand, 2])
        k = int(np.argmin(d))
        out[i], face[i] = float(d[k]), int(cand[k])
    return out, face


def _brute_surface_distance(points: np.ndarray, uv: np.ndarray, used: np.ndarray, f: np.ndarray, tri: np.ndarray,
                            edge: float, within: float | None) -> tuple[np.ndarray, np.ndarray]:
    """``_kdtree_surface_distance`` for a few points, with every vertex tried instead of a KD-tree.

    The same floats: the nearest vertex distance is the square root of the
    squared differences summed in axis order, as the KD-tree computes it, and
    the candidate vertices are a superset of its ball query (a hair wider),
    which changes nothing since only the nearest triangle counts (ties to
    the lower face index either way). No scipy import (~0.4 s) for the
    handful of leaves most runs send here.
    """
    out = np.full(len(points), np.inf)
    face = np.full(len(points), -1, np.int64)
    cols = [uv[:, k] for k in range(3)]
    for i, p in enumerate(points.tolist()):
        d2 = (cols[0] - p[0]) ** 2
        d2 += (cols[1] - p[1]) ** 2
        d2 += (cols[2] - p[2]) ** 2
        nearest = float(np.sqrt(d2.min()))
        out[i] = max(nearest - edge, 0.0)  # any surface point is within one edge length of a vertex
        r = (nearest if within is None else min(nearest, within)) + edge
        verts = used[d2 <= (r * (1 + 1e-9)) ** 2]
        if not len(verts):
            continue  # every vertex is beyond within + edge: the lower bound exceeds within
        cand = np.flatnonzero(np.isin(f, verts).any(axis=1))
        d = point_triangle_distance(points[i][None], tri[cand, 0], tri[cand, 1], tri[cand, 2])
        k = int(np.argmin(d))
        out[i], face[i] = float(d[k]), int(cand[k])
    return out, face
