"""glTF node graph and skins: transforms, joint hierarchy, skin grouping, bind frames.

Pure functions over the parsed JSON lists and numpy arrays; no file access.
"""

from __future__ import annotations

import numpy as np

from ...constants import TOL
from ...errors import CorruptFileError

__all__ = [
    "bind_frame",
    "group_skins",
    "node_name",
    "node_parents",
    "quat_matrix",
    "world_transforms",
]


def quat_matrix(q: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of a unit quaternion (x, y, z, w); renormalised first
    because exporters round quaternions to float32."""
    q = np.asarray(q, np.float64)
    n = float(np.dot(q, q))
    if n == 0.0:
        return np.eye(3)
    x, y, z, w = q * np.sqrt(2.0 / n)
    return np.array([
        [1 - y * y - z * z, x * y - z * w, x * z + y * w],
        [x * y + z * w, 1 - x * x - z * z, y * z - x * w],
        [x * z - y * w, y * z + x * w, 1 - x * x - y * y],
    ])


def _vector(node: dict, key: str, default: list[float], k: int) -> np.ndarray:
    value = node.get(key, default)
    try:
        v = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise CorruptFileError(None, f"nodes[{k}].{key} is not numeric: {str(value)[:60]}") from err
    if v.shape != (len(default),) or not np.isfinite(v).all():
        raise CorruptFileError(None, f"nodes[{k}].{key} is {str(value)[:80]}")
    return v


def local_matrix(node: dict, k: int) -> np.ndarray:
    """(4, 4) local transform of node ``k``: its ``matrix`` (column-major) or T @ R @ S."""
    if "matrix" in node:
        return _vector(node, "matrix", [0.0] * 16, k).reshape(4, 4).T
    m = np.eye(4)
    m[:3, :3] = quat_matrix(_vector(node, "rotation", [0, 0, 0, 1], k)) * _vector(node, "scale", [1, 1, 1], k)
    m[:3, 3] = _vector(node, "translation", [0, 0, 0], k)
    return m


def node_parents(nodes: list) -> np.ndarray:
    """(N,) int64 parent node of each node (-1 for roots), from ``children``.

    Raises ``CorruptFileError`` for a bad child index, a node with two
    parents, or a cycle.
    """
    n = len(nodes)
    parents = np.full(n, -1, np.int64)
    for k, node in enumerate(nodes):
        if not isinstance(node, dict):
            raise CorruptFileError(None, f"nodes[{k}] is not an object")
        children = node.get("children", [])
        if not isinstance(children, list):
            raise CorruptFileError(None, f"nodes[{k}].children is {str(children)[:40]}, not a list")
        for c in children:
            if not isinstance(c, int) or isinstance(c, bool) or not 0 <= c < n:
                raise CorruptFileError(None, f"nodes[{k}] has child {c!r} out of range [0, {n})")
            if parents[c] != -1 or c == k:
                raise CorruptFileError(None, f"node {c} has two parents ({parents[c]} and {k})")
            parents[c] = k
    return parents


def _stacked(values: list, width: int) -> np.ndarray | None:
    """(N, width) float64 of N ``width``-number lists, or None when one is anything else.

    Converts as ``local_matrix`` does (``float`` of each value); None values
    become NaN, which the caller's finiteness check refuses.
    """
    if not values:
        return np.zeros((0, width))
    a = np.array(values, np.float64)
    return a if a.shape == (len(values), width) else None


def _batched_locals(nodes: list) -> np.ndarray | None:
    """(N, 4, 4) local transforms of all nodes at once, or None when some node's
    values are malformed (the per-node ``local_matrix`` then names the bad one)."""
    n = len(nodes)
    t, r, s = np.zeros((n, 3)), np.zeros((n, 4)), np.ones((n, 3))
    r[:, 3] = 1.0
    # One conversion per key over the nodes that have it (a Python check per node and key
    # cost more than the rest of the scene graph on 60-node rigs).
    try:
        mat_nodes = [k for k, node in enumerate(nodes) if "matrix" in node]
        m16 = _stacked([nodes[k]["matrix"] for k in mat_nodes], 16)
        if m16 is None:
            return None
        is_mat = set(mat_nodes)
        for key, out, width in (("translation", t, 3), ("rotation", r, 4), ("scale", s, 3)):
            have = [k for k, node in enumerate(nodes) if key in node and k not in is_mat]
            if have:
                got = _stacked([nodes[k][key] for k in have], width)
                if got is None:
                    return None
                out[have] = got
    except (TypeError, ValueError, OverflowError):
        return None
    if not (np.isfinite(t).all() and np.isfinite(r).all() and np.isfinite(s).all() and np.isfinite(m16).all()):
        return None
    # quat_matrix for every node: renormalised (x, y, z, w), zero quaternions as identity.
    norm = np.einsum("ij,ij->i", r, r)
    zero = norm == 0.0
    x, y, z, w = (r * np.sqrt(2.0 / np.where(zero, 1.0, norm))[:, None]).T
    rot = np.stack([
        1 - y * y - z * z, x * y - z * w, x * z + y * w,
        x * y + z * w, 1 - x * x - z * z, y * z - x * w,
        x * z - y * w, y * z + x * w, 1 - x * x - y * y,
    ], axis=1).reshape(n, 3, 3)
    rot[zero] = np.eye(3)
    local = np.zeros((n, 4, 4))
    local[:, :3, :3] = rot * s[:, None, :]
    local[:, :3, 3] = t
    local[:, 3, 3] = 1.0
    if mat_nodes:
        local[mat_nodes] = m16.reshape(-1, 4, 4).transpose(0, 2, 1)
    return local


def world_transforms(nodes: list, parents: np.ndarray) -> np.ndarray:
    """(N, 4, 4) world matrices of the nodes in their current (non-animated) pose."""
    n = len(nodes)
    plist = parents.tolist()
    children: list[list[int]] = [[] for _ in range(n)]
    for k, p in enumerate(plist):
        if p >= 0:
            children[p].append(k)
    # Nodes by depth from the roots; a node never reached is on a cycle.
    levels: list[list[int]] = []
    level = [k for k, p in enumerate(plist) if p < 0]
    seen = len(level)
    while level:
        levels.append(level)
        level = [c for k in level for c in children[k]]
        seen += len(level)
        if seen > n:
            break
    order = [k for level in levels for k in level]
    if len(order) != n:
        done = np.zeros(n, bool)
        done[order] = True
        raise CorruptFileError(None, f"node hierarchy has a cycle through node {int(np.flatnonzero(~done)[0])}")
    local = _batched_locals(nodes)
    if local is None:
        local = np.stack([local_matrix(node, k) for k, node in enumerate(nodes)]) if n else np.zeros((0, 4, 4))
    # Parents before children, one batched product per depth (45-node rigs:
    # 0.15 ms instead of 2 ms for a matrix product per node), over the nodes
    # sorted by depth so that each depth is one slice (the same products).
    by_depth = np.array(order, np.int64)
    where = np.empty(n, np.int64)
    where[by_depth] = np.arange(n)
    parent_at = where[parents[by_depth]]  # (roots: unused)
    lo = local[by_depth]
    w = lo.copy()
    a = len(levels[0]) if levels else 0
    for level in levels[1:]:
        b = a + len(level)
        w[a:b] = w[parent_at[a:b]] @ lo[a:b]
        a = b
    world = np.empty_like(w)
    world[by_depth] = w
    return world


def node_name(nodes: list, k: int) -> str:
    """The node's name, or ``node_<index>`` for an unnamed node (as the goldens call it)."""
    name = nodes[k].get("name")
    return name if isinstance(name, str) and name else f"node_{k}"


def nearest_joint_ancestor(k: int, parents: np.ndarray, is_joint: set[int]) -> int:
    """Nearest proper ancestor of node ``k`` that is in ``is_joint``, or -1."""
    p = int(parents[k])
    while p >= 0 and p not in is_joint:
        p = int(parents[p])
    return p


def group_skins(skin_joints: list[list[int]], skeleton_nodes: list[int | None],
                parents: np.ndarray) -> list[list[int]]:
    """Skins that share one skeleton, as lists of skin indices (each sorted, by first skin).

    Two skins share a skeleton when their joint sets overlap, when a joint
    of one descends from a joint of the other (hair bones under the body's
    head bone), or when both name the same ``skeleton`` root node.
    """
    n_skins = len(skin_joints)
    owner: dict[int, int] = {}  # joint node -> first skin that lists it
    root = list(range(n_skins))

    def find(a: int) -> int:
        while root[a] != a:
            root[a] = root[root[a]]
            a = root[a]
        return a

    def union(a: int, b: int) -> None:
        ra, rb = find(a), find(b)
        if ra != rb:
            root[max(ra, rb)] = min(ra, rb)

    for s, joints in enumerate(skin_joints):
        for j in joints:
            union(s, owner.setdefault(j, s))
    all_joints = set(owner)
    for j in all_joints:
        p = nearest_joint_ancestor(j, parents, all_joints)
        if p >= 0:
            union(owner[j], owner[p])
    by_root: dict[int, int] = {}
    for s, node in enumerate(skeleton_nodes):
        if node is not None:
            union(s, by_root.setdefault(node, s))
    groups: dict[int, list[int]] = {}
    for s in range(n_skins):
        groups.setdefault(find(s), []).append(s)
    return sorted(groups.values())


def _coincide(a: np.ndarray, b: np.ndarray, extent: float) -> bool:
    return bool(np.abs(a - b).max() <= TOL.pose_match * extent) if len(a) else True


def bind_frame(bind_local: np.ndarray, current: np.ndarray, mesh_world: np.ndarray | None) -> tuple[np.ndarray, str]:
    """(4, 4) matrix placing a skin's mesh-data frame in the scene, and why.

    bind_local: (J, 3) joint positions from inv(IBM), in the mesh-data frame.
    current:    (J, 3) the same joints' world positions in the scene's pose.
    mesh_world: (4, 4) world matrix of the mesh node using the skin, or None.

    The mesh node's world transform is used unless it is not the identity
    and the joints coincide with the current pose without it but not with
    it: then the IBMs were written in scene space (the glTF spec ignores the
    mesh node's transform for skinned meshes) and the frame is the identity.
    The current pose never defines the frame otherwise: most files are posed.
    """
    if mesh_world is None:
        return np.eye(4), "no mesh node uses it: inverse bind matrices taken as scene space"
    if np.abs(mesh_world - np.eye(4)).max() <= TOL.identity:
        return np.eye(4), "mesh node transform is the identity"
    with_it = bind_local @ mesh_world[:3, :3].T + mesh_world[:3, 3]
    extent = float(np.ptp(current, axis=0).max()) if len(current) else 0.0
    extent = extent if extent > 0 else 1.0
    if _coincide(bind_local, current, extent) and not _coincide(with_it, current, extent):
        return np.eye(4), "mesh node transform ignored: bind joints already match the scene pose without it"
    return mesh_world, "placed by the mesh node's world transform"


def dequantization(bind_local: np.ndarray, posed: np.ndarray, mesh_world: np.ndarray | None,
                   quantized: bool) -> tuple[np.ndarray | None, str]:
    """(4, 4) dequantization folded into a skin's IBMs by KHR_mesh_quantization, or None.

    bind_local: (J, 4, 4) inv(IBM) of each joint; posed: (J, 4, 4) the
    joints' world matrices in the scene's pose. A quantizer that stores
    integer positions for a skinned mesh moves the dequantization ``Q``
    (scale and offset) into the IBMs: inv(IBM') = inv(Q) inv(IBM), so every
    joint's bind matrix carries the same uniform scale 1/q. ``Q`` is then
    recovered from the joints that sit at their bind pose in the scene
    (M^-1 posed_j = Q inv(IBM'_j)): the largest group of joints that agree.
    """
    if not quantized or not len(bind_local):
        return None, ""
    scales = np.linalg.svd(bind_local[:, :3, :3], compute_uv=False)
    s = float(np.median(scales))
    if abs(s - 1.0) < 1e-3 or np.abs(scales - s).max() > 1e-3 * s:
        return None, ""
    m = np.eye(4) if mesh_world is None else mesh_world
    q = np.linalg.inv(m) @ posed @ np.linalg.inv(bind_local)  # (J, 4, 4), all equal at the bind pose
    scale = float(np.median(np.linalg.svd(q[:, :3, :3], compute_uv=False)))
    tol = 1e-4 * max(1.0, float(np.abs(q[:, :3, 3]).max()), scale)
    flat = q.reshape(len(q), 16)
    agree = (np.abs(flat[:, None, :] - flat[None, :, :]).max(-1) <= tol).sum(1)
    best = int(agree.argmax())
    why = (f"KHR_mesh_quantization: dequantization (scale {scale:.6g}) recovered from the IBMs and "
           f"{int(agree[best])}/{len(q)} joints at their bind pose")
    return q[best], why
