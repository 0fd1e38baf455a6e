"""Terminal-joint containment (docs/filters.md 1), as pure array code.

For each leaf joint, take the connected mesh component that its chain
skins most (skin weights of the leaf and its ancestors up to, not
including, the first branching joint; the nearest component when the chain
skins nothing). The leaf must lie inside that component's bounding box
expanded by a margin, or within a distance tolerance of its surface. This
rejects skeletons that drift off their mesh or poke through it into empty
space, and leaves that sit in the wrong part (a finger tip inside the
torso's box but far from the hand it skins).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mesh import (
    component_bboxes,
    mesh_components,
    point_triangle_distance,
    points_surface_distance,
    vertex_areas,
)

__all__ = ["LeafCheck", "chain_ids", "check_leaf_containment", "leaf_components"]


@dataclass(frozen=True)
class LeafCheck:
    """Per-leaf result of the containment test (all arrays (L,), one entry per leaf).

    leaves: joint index; component: chosen mesh component (-1: no mesh);
    skinned: True when chosen by skin weight, False when by proximity;
    outside: how far the leaf is outside the expanded box (0 inside);
    distance: distance to the parts' surface (exact up to the tolerance, a
    lower bound beyond it; 0 when inside the box); ok: the verdict.
    """

    leaves: np.ndarray
    component: np.ndarray
    skinned: np.ndarray
    outside: np.ndarray
    distance: np.ndarray
    ok: np.ndarray


def chain_ids(parents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Leaves and the chain each joint belongs to.

    parents: (J,) topologically ordered (parents[k] < k), -1 for the root.
    Returns ``(leaves (L,), chain (J,))``: chain[j] = i when joint j is on
    leaf i's chain (the leaf and its ancestors below the first joint with
    two or more children), -1 for joints on no chain. A joint with at most
    one child has at most one leaf below it without branching, so the map
    is well defined.
    """
    parents = np.asarray(parents, np.int64)
    n = len(parents)
    n_children = np.bincount(parents[parents >= 0], minlength=n)
    leaves = np.flatnonzero(n_children == 0)
    chain = [-1] * n
    kids, par = n_children.tolist(), parents.tolist()  # lists: cheaper to walk than arrays
    for i, leaf in enumerate(leaves.tolist()):
        k = leaf
        while k >= 0 and kids[k] <= 1:
            chain[k] = i
            k = par[k]
    return leaves, np.array(chain, np.int64)


def leaf_components(
    parents: np.ndarray, leaves: np.ndarray, chain: np.ndarray, comp: np.ndarray, n_comp: int,
    skin_vertex: np.ndarray, skin_joint: np.ndarray, skin_weight: np.ndarray,
    vertex_area: np.ndarray | None = None, share: float = 1.0,
) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """(component (L,), skinned (L,) bool, parts): the component each leaf's chain skins most.

    "Most" is weight times the vertex's share of surface area
    (``vertex_area`` (V,), a third of each incident triangle's area) when
    given, so that a densely tessellated eye does not outvote the head it
    sits in; plain weight sums otherwise.

    The chain is read nearest-first: the leaf's own weights decide; when
    the leaf skins nothing (a bone tail, an end joint) its parent's do, and
    so on up the chain. Summing the whole chain instead would send the tip
    of a mechanical arm built of rigid parts to the shoulder plate, the
    part with the most vertices. Ties go to the lowest component index;
    leaves whose chain skins no mesh component get -1 and skinned=False.
    ``parts[i]`` lists every component holding at least ``share`` of the
    deciding joint's mass (the chosen one included): a pivot joint between two
    rigid halves it moves together lies in neither half but in their union.
    """
    n_leaves = len(leaves)
    out = np.full(n_leaves, -1, np.int64)
    skinned = np.zeros(n_leaves, bool)
    parts = [np.zeros(0, np.int64) for _ in range(n_leaves)]
    if n_comp == 0 or n_leaves == 0 or len(skin_vertex) == 0:
        return out, skinned, parts
    c = comp[skin_vertex]
    keep = (c >= 0) & (skin_weight > 0) & (chain[skin_joint] >= 0)
    key = skin_joint[keep] * n_comp + c[keep]
    w = skin_weight[keep] if vertex_area is None else skin_weight[keep] * vertex_area[skin_vertex[keep]]
    n_keys = len(chain) * n_comp
    if n_keys <= max(4 * len(key), 1 << 16):
        # A dense (joint, component) table instead of np.unique's sort: the same sorted keys, and
        # bincount adds each key's weights in input order either way, so the same masses.
        uniq = np.flatnonzero(np.bincount(key, minlength=n_keys))
        mass = np.bincount(key, weights=w, minlength=n_keys)[uniq]
    else:
        uniq, inv = np.unique(key, return_inverse=True)
        mass = np.bincount(inv.reshape(-1), weights=w)
    joint_of, comp_of = uniq // n_comp, uniq % n_comp
    # Best component per joint: sort by (joint, -mass, comp) and take the first.
    order = np.lexsort((comp_of, -mass, joint_of))
    joint_sorted = joint_of[order]
    first = np.ones(len(order), bool)
    first[1:] = joint_sorted[1:] != joint_sorted[:-1]
    best = dict(zip(joint_sorted[first].tolist(), comp_of[order[first]].tolist(), strict=True))
    total = np.bincount(joint_of, weights=mass)
    # Each joint's parts at once: ``uniq`` is sorted by (joint, comp), so a
    # joint's entries are one run with its components ascending.
    member = mass >= share * total[joint_of]
    member[order[first]] = True  # the best part always counts
    starts = np.flatnonzero(np.concatenate(([True], joint_of[1:] != joint_of[:-1])))
    run_of = dict(zip(joint_of[starts].tolist(), zip(starts.tolist(), [*starts[1:].tolist(), len(uniq)]),
                      strict=True))
    chain_l, parents_l = chain.tolist(), np.asarray(parents).tolist()
    for i, leaf in enumerate(leaves.tolist()):
        k = leaf
        while k >= 0 and chain_l[k] == i:
            if k in best:
                out[i], skinned[i] = best[k], True
                lo, hi = run_of[k]
                parts[i] = comp_of[lo:hi][member[lo:hi]]
                break
            k = parents_l[k]
    return out, skinned, parts


def check_leaf_containment(
    joints: np.ndarray, parents: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
    skin_vertex: np.ndarray, skin_joint: np.ndarray, skin_weight: np.ndarray,
    *, margin: float, distance: float, weld: float, share: float = 0.25,
) -> LeafCheck:
    """Containment of every leaf joint in its mesh component.

    joints (J, 3), parents (J,) topological, vertices (V, 3), faces (F, 3),
    sparse skin (N,) arrays. ``margin``, ``distance`` and ``weld`` are
    absolute lengths in the frame of the inputs (callers pass fractions of
    the mesh's longest bbox side); ``share`` picks the parts of the
    deciding joint that count (see ``leaf_components``).
    """
    joints = np.asarray(joints, np.float64).reshape(-1, 3)
    vertices = np.asarray(vertices, np.float64).reshape(-1, 3)
    faces = np.asarray(faces, np.int64).reshape(-1, 3)
    leaves, chain = chain_ids(parents)
    n_leaves = len(leaves)
    comp, n_comp = mesh_components(vertices, faces, weld)
    if n_comp == 0:
        z = np.zeros(n_leaves)
        return LeafCheck(leaves, np.full(n_leaves, -1), np.zeros(n_leaves, bool), z, z,
                         np.zeros(n_leaves, bool))
    chosen, skinned, parts = leaf_components(
        np.asarray(parents, np.int64), leaves, chain, comp, n_comp,
        np.asarray(skin_vertex, np.int64), np.asarray(skin_joint, np.int64), np.asarray(skin_weight, np.float64),
        vertex_area=vertex_areas(vertices, faces), share=share,
    )
    face_comp = comp[faces[:, 0]]
    pts = joints[leaves]
    # Unskinned chains: the nearest component (by exact surface distance).
    free = np.flatnonzero(~skinned)
    if len(free):
        _, nearest_face = points_surface_distance(pts[free], vertices, faces)
        chosen[free] = face_comp[nearest_face]
        for i in free:
            parts[i] = chosen[i : i + 1]
    lo, hi = component_bboxes(vertices, comp, n_comp)
    # The union box of each leaf's parts (every leaf has at least one part here).
    sizes = np.fromiter(map(len, parts), np.int64, n_leaves)
    flat = np.concatenate(parts).astype(np.int64) if n_leaves else np.zeros(0, np.int64)
    at = np.cumsum(sizes) - sizes
    box_lo = np.minimum.reduceat(lo[flat], at, axis=0) if n_leaves else np.zeros((0, 3))
    box_hi = np.maximum.reduceat(hi[flat], at, axis=0) if n_leaves else np.zeros((0, 3))
    outside = np.linalg.norm(np.maximum(box_lo - margin - pts, 0) + np.maximum(pts - box_hi - margin, 0), axis=1)
    # The surface lies inside the box, so a leaf farther than ``distance``
    # from the grown box is farther than that from the surface: it fails
    # without a query, with ``outside`` as its (lower-bound) distance.
    dist = np.where(outside > distance, outside, 0.0)
    query = np.flatnonzero((outside > 0) & (outside <= distance))
    if len(query):
        dist[query] = _part_distances(pts[query], [parts[i] for i in query.tolist()], vertices, faces, face_comp,
                                      distance)
    ok = (outside == 0) | (dist <= distance)
    return LeafCheck(leaves, chosen, skinned, outside, dist, ok)



def _part_distances(pts: np.ndarray, parts: list[np.ndarray], vertices: np.ndarray, faces: np.ndarray,
                    face_comp: np.ndarray, within: float) -> np.ndarray:
    """(Q,) distance from each point (Q, 3) to the surface of its parts: ``points_surface_distance``
    with ``within`` on the faces of those components, for all points at once.

    Each point's candidates are the faces of its parts whose box, grown by
    ``within``, holds it (``points_surface_distance``'s own first step, the
    same test on the same floats); every candidate distance is computed in
    one call. A point whose nearest candidate is within the tolerance has
    its distance (the nearest of all faces); the others, and points with no
    candidate, take ``points_surface_distance`` itself, grouped by part set,
    so every value is the one it returns.
    """
    order = np.argsort(face_comp, kind="stable")
    sorted_comp = face_comp[order]
    a, b, c = (np.take(vertices, faces[order, k], axis=0) for k in range(3))
    pad = float(within) * (1 + 1e-6) + 1e-300
    glo = [np.minimum(np.minimum(a[:, k], b[:, k]), c[:, k]) - pad for k in range(3)]
    ghi = [np.maximum(np.maximum(a[:, k], b[:, k]), c[:, k]) + pad for k in range(3)]
    starts = np.searchsorted(sorted_comp, np.arange(int(sorted_comp.max()) + 2) if len(sorted_comp) else [0])
    owner, cands = [], []
    for q, (p, key) in enumerate(zip(pts.tolist(), parts)):
        for comp in key.tolist():
            lo, hi = int(starts[comp]), int(starts[comp + 1])
            box = (glo[0][lo:hi] <= p[0]) & (ghi[0][lo:hi] >= p[0]) & (glo[1][lo:hi] <= p[1])
            box &= (ghi[1][lo:hi] >= p[1]) & (glo[2][lo:hi] <= p[2]) & (ghi[2][lo:hi] >= p[2])
            hit = lo + np.flatnonzero(box)
            if len(hit):
                cands.append(hit)
                owner.append(np.full(len(hit), q))
    out = np.full(len(pts), np.inf)
    if cands:
        cand, who = np.concatenate(cands), np.concatenate(owner)
        d = point_triangle_distance(pts[who], a[cand], b[cand], c[cand])
        np.minimum.at(out, who, d)
    missed: dict[tuple[int, ...], list[int]] = {}
    for q in np.flatnonzero(~(out <= within)).tolist():
        missed.setdefault(tuple(parts[q].tolist()), []).append(q)
    for key, members in missed.items():  # beyond the tolerance: the exact lower bound the KD-tree path gives
        sel = faces[np.isin(face_comp, key)]
        out[members] = points_surface_distance(pts[members], vertices, sel, within=within)[0]
    return out
