"""Model input: area-weighted surface samples with normals (docs/dataset.md).

Deterministic across runs and platforms: numpy's ``Generator(PCG64(seed))``
draws the same doubles everywhere, and the triangle choice is a
``searchsorted`` of those doubles in the float64 cumulative area, not a
library routine whose algorithm may change. The pipeline seeds each asset
from its id (``seed_for``), so a rerun or a resumed run stores the same
points for the same file.
"""

from __future__ import annotations

import numpy as np

from ..errors import DegenerateMeshError
from .mesh import TriangleTerms, triangle_terms

__all__ = ["sample_surface", "seed_for"]


def seed_for(asset_id: str, salt: int = 0) -> int:
    """Sampling seed of an asset: the first 48 bits of its sha256 id, plus ``salt``.

    48 bits fit every integer type numpy's seeding takes; the id is already
    a uniform hash, so no further mixing is needed.
    """
    return int(asset_id[:12], 16) + int(salt)


def sample_surface(vertices: np.ndarray, faces: np.ndarray, n: int = 8192,
                   seed: int = 0, terms: TriangleTerms | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points uniformly distributed over the surface, with their faces' unit normals.

    vertices: (V, 3); faces: (F, 3) int. Returns ``(points (n, 3) float32,
    normals (n, 3) float32)``. A triangle is picked with probability
    proportional to its area (zero-area triangles never), then a uniform
    point inside it by folded barycentric coordinates. Normals follow the
    right-hand rule of the face's vertex order (the same convention the
    loaders keep). ``terms``: ``triangle_terms(vertices, faces)`` when the
    caller has them (the fingerprint reads them too). Raises
    ``DegenerateMeshError`` when there is no face or no face has area, since
    nothing meaningful can be sampled.
    """
    v = np.asarray(vertices, np.float64).reshape(-1, 3)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    if len(f) == 0:
        raise DegenerateMeshError(f"cannot sample a surface: the mesh has no faces ({len(v)} vertices)")
    if not np.isfinite(v).all():
        raise DegenerateMeshError("cannot sample a surface: the mesh has non-finite vertices")
    t = triangle_terms(v, f) if terms is None else terms
    cross = t.cross
    area = 0.5 * np.sqrt(np.einsum("ij,ij->i", cross, cross))
    cum = np.cumsum(area)
    total = float(cum[-1])
    if not total > 0:
        raise DegenerateMeshError(f"cannot sample a surface: all {len(f)} faces have zero area")
    rng = np.random.Generator(np.random.PCG64(seed))
    pick = rng.random(n) * total
    tri = _pick_faces(cum, pick)
    np.minimum(tri, len(f) - 1, out=tri)
    uv = rng.random((n, 2))
    # Fold (u, v) -> (1 - u, 1 - v) where u + v > 1, on contiguous 1-D copies
    # (the same arithmetic; boolean row indexing of the (n, 2) array costs ~3x more).
    bu, bv = uv[:, 0].copy(), uv[:, 1].copy()
    fold = bu + bv > 1
    bu, bv = np.where(fold, 1.0 - bu, bu), np.where(fold, 1.0 - bv, bv)
    # points = a + ab * u + ac * v per pick and coordinate, on 1-D gathers of
    # each coordinate (contiguous, ~2x faster than gathering (n, 3) rows); the
    # same operations on the same floats, cast to float32 on assignment. (b -
    # a)[tri] is b[tri] - a[tri] bit for bit: gathering after the per-face
    # arithmetic gives the same floats with fewer gathers.
    points = np.empty((n, 3), np.float32)
    for k in range(3):
        x = np.take(t.ab[:, k], tri)
        x *= bu
        x += np.take(t.a[:, k], tri)
        y = np.take(t.ac[:, k], tri)
        y *= bv
        x += y
        points[:, k] = x
    # The unit normal of each picked face, as float32: an elementwise division and cast, so per
    # face then gathered (when there are fewer faces than picks) is the same floats as per pick.
    if len(f) <= n:
        with np.errstate(divide="ignore", invalid="ignore"):  # zero-area faces: never picked
            unit = (cross / (2.0 * area)[:, None]).astype(np.float32)
        normals = np.take(unit, tri, axis=0)
    else:
        normals = (np.take(cross, tri, axis=0) / (2.0 * np.take(area, tri))[:, None]).astype(np.float32)
    return points, normals


def _pick_faces(cum: np.ndarray, pick: np.ndarray, rounds: int = 6) -> np.ndarray:
    """(n,) ``np.searchsorted(cum, pick, side="right")`` for a nondecreasing ``cum`` (F,), faster.

    side="right" never lands on a zero-area face: its cumulative value
    equals its predecessor's, so no draw falls strictly inside it. Rather
    than n bisections (random queries make every step a mispredicted
    branch), values are put in ~4F buckets by ``floor(x * s)``, which is
    monotone in x: every ``cum`` in a lower bucket than a draw is below it
    and every one in a higher bucket above it, so the answer is the number
    of ``cum`` values in lower buckets plus those of the draw's own bucket
    that it reaches. A bucket rarely holds more than one; the few draws
    still undecided after ``rounds`` steps (long runs of tiny faces) are
    bisected. The same integers, exactly.
    """
    n_f = len(cum)
    n_b = 2 * n_f + 16
    s = n_b / float(cum[-1]) if cum[-1] > 0 else 0.0
    bucket_of_cum = np.minimum((cum * s).astype(np.intp), n_b - 1)
    first = np.zeros(n_b + 1, np.intp)  # first[b]: how many cum values lie in buckets below b
    np.cumsum(np.bincount(bucket_of_cum, minlength=n_b), out=first[1:])
    b = (pick * s).astype(np.intp)
    np.minimum(b, n_b - 1, out=b)
    tri = first[b]
    end = first[b + 1]
    todo = np.flatnonzero(end > tri)  # draws whose bucket holds cum values: count those they reach
    for _ in range(rounds):
        if len(todo) == 0:
            return tri
        g = tri[todo]
        step = cum[g] <= pick[todo]
        todo = todo[step]
        tri[todo] += 1
        todo = todo[end[todo] > tri[todo]]
    if len(todo):
        tri[todo] = np.searchsorted(cum, pick[todo], side="right")
    return tri
