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
    bu, bv = np.where(fold, 1.0 - bu, bu)[:, None], np.where(fold, 1.0 - bv, bv)[:, None]
    # points = a + ab * u + ac * v per pick, as in-place steps on the gathered
    # rows (the same operations in the same order, so the same floats). (b -
    # a)[tri] is b[tri] - a[tri] bit for bit: gathering after the per-face
    # arithmetic gives the same floats with fewer gathers.
    points = np.take(t.a, tri, axis=0)
    step = np.take(t.ab, tri, axis=0)
    step *= bu
    points += step
    step = np.take(t.ac, tri, axis=0, out=step)
    step *= bv
    points += step
    normals = np.take(cross, tri, axis=0) / (2.0 * np.take(area, tri))[:, None]  # picked faces have area > 0
    return points.astype(np.float32), normals.astype(np.float32)


def _pick_faces(cum: np.ndarray, pick: np.ndarray) -> np.ndarray:
    """(n,) ``np.searchsorted(cum, pick, side="right")`` for a nondecreasing ``cum`` (F,), faster.

    side="right" never lands on a zero-area face: its cumulative value
    equals its predecessor's, so no draw falls strictly inside it. Rather
    than n bisections (random queries make every step a mispredicted
    branch), the draws are sorted and merged with ``cum``: the face of the
    j-th smallest draw is the number of faces whose ``cum`` no draw
    before it reaches, i.e. #{i: below[i] <= j} with below[i] the count of
    draws under cum[i]; F bisections into the sorted draws and a running
    count give exactly the same integers.
    """
    order = np.argsort(pick)
    below = np.searchsorted(pick[order], cum, side="left")
    tri = np.empty(len(pick), np.intp)
    tri[order] = np.cumsum(np.bincount(below, minlength=len(pick) + 1))[: len(pick)]
    return tri
