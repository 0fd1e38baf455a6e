"""FBX node transform math, pure numpy (column-vector convention, 4x4 matrices).

The FBX SDK documents a node's local matrix as::

    L = T * Roff * Rp * Rpre * R * Rpost^-1 * Rp^-1 * Soff * Sp * S * Sp^-1

with ``R`` the Euler rotation in the node's ``RotationOrder`` and ``Rpre`` /
``Rpost`` always in XYZ order. Its world matrix composes the parent's world
rotation and scale according to ``InheritType``:

- ``RrSs`` (0): world RS = Rparent * r * Sparent * s (scale not rotated)
- ``RSrs`` (1): world RS = Rparent * Sparent * r * s (plain matrix product)
- ``Rrs``  (2): like RSrs without the parent's own local scaling (Maya's
  segment scale compensate)

and the world translation is always the parent's world matrix applied to the
local translation. Matrices in files are stored column-major (the 16 values
of an FBX matrix are its columns, translation last), ``matrix_from_fbx``
turns them into ours.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "INHERIT_RRS",
    "INHERIT_RRSS",
    "INHERIT_RSRS",
    "NodeTransform",
    "axis_system_matrix",
    "euler_matrix",
    "geometric_matrix",
    "geometric_matrix_of",
    "local_matrices",
    "local_matrices_of",
    "local_matrix",
    "local_rotation",
    "matrix_from_fbx",
    "rotation_scale_split",
    "world_matrices",
]

INHERIT_RRSS, INHERIT_RSRS, INHERIT_RRS = 0, 1, 2

# FBX EFbxRotationOrder -> axes in the order they are applied. eSphericXYZ
# (6) is evaluated as XYZ by the SDK for static transforms.
_ORDERS = ("xyz", "xzy", "yzx", "yxz", "zxy", "zyx", "xyz")
_AXIS = {"x": 0, "y": 1, "z": 2}


def _axis_rotations(angles_deg: np.ndarray) -> list[np.ndarray]:
    """(..., 3) degrees -> [Rx, Ry, Rz], each (..., 3, 3)."""
    a = np.deg2rad(np.asarray(angles_deg, dtype=np.float64))
    c, s = np.cos(a), np.sin(a)
    out = []
    for k in range(3):
        m = np.zeros((*a.shape[:-1], 3, 3))
        i, j = (k + 1) % 3, (k + 2) % 3
        m[..., k, k] = 1.0
        m[..., i, i] = c[..., k]
        m[..., j, j] = c[..., k]
        m[..., i, j] = -s[..., k]
        m[..., j, i] = s[..., k]
        out.append(m)
    return out


def euler_matrix(angles_deg: np.ndarray, order: int = 0) -> np.ndarray:
    """Rotation matrix of FBX Euler angles.

    angles_deg: (..., 3) rotations about X, Y, Z in degrees; order: the
    EFbxRotationOrder value (0 = eEulerXYZ: X applied first, so the matrix
    is Rz @ Ry @ Rx). Returns (..., 3, 3).
    """
    if not 0 <= int(order) < len(_ORDERS):
        raise ValueError(f"unknown FBX rotation order {order}")
    rot = _axis_rotations(angles_deg)
    m = None
    for axis in _ORDERS[int(order)]:
        r = rot[_AXIS[axis]]
        m = r if m is None else r @ m
    return m


def _t(v: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = v
    return m


def _lin(m3: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = m3
    return m


@dataclass(frozen=True)
class NodeTransform:
    """The static transform properties of one FBX node (FBX units, degrees)."""

    translation: tuple = (0.0, 0.0, 0.0)
    rotation: tuple = (0.0, 0.0, 0.0)
    scaling: tuple = (1.0, 1.0, 1.0)
    pre_rotation: tuple = (0.0, 0.0, 0.0)
    post_rotation: tuple = (0.0, 0.0, 0.0)
    rotation_offset: tuple = (0.0, 0.0, 0.0)
    rotation_pivot: tuple = (0.0, 0.0, 0.0)
    scaling_offset: tuple = (0.0, 0.0, 0.0)
    scaling_pivot: tuple = (0.0, 0.0, 0.0)
    rotation_order: int = 0
    inherit_type: int = INHERIT_RRSS
    geometric_translation: tuple = (0.0, 0.0, 0.0)
    geometric_rotation: tuple = (0.0, 0.0, 0.0)
    geometric_scaling: tuple = (1.0, 1.0, 1.0)


def local_rotation(nt: NodeTransform) -> np.ndarray:
    """(3, 3) Rpre * R * Rpost^-1: the node's local rotation."""
    pre = euler_matrix(nt.pre_rotation, 0)
    post = euler_matrix(nt.post_rotation, 0)
    return pre @ euler_matrix(nt.rotation, nt.rotation_order) @ post.T


def local_matrix(nt: NodeTransform) -> np.ndarray:
    """(4, 4) local matrix of the SDK's formula (pivots and offsets included)."""
    rp, sp = np.asarray(nt.rotation_pivot, float), np.asarray(nt.scaling_pivot, float)
    r = local_rotation(nt)
    s = np.asarray(nt.scaling, dtype=np.float64)
    m = np.eye(4)
    m[:3, :3] = r * s  # r @ diag(s)
    # Translation part: T + Roff + Rp - R*Rp + R*(Soff + Sp - S*Sp).
    m[:3, 3] = (np.asarray(nt.translation, float) + np.asarray(nt.rotation_offset, float) + rp
                - r @ rp + r @ (np.asarray(nt.scaling_offset, float) + sp - s * sp))
    return m


def local_matrices(nts: list[NodeTransform]) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised ``local_matrix`` and ``local_rotation`` of many nodes.

    Returns (N, 4, 4) local matrices and (N, 3, 3) local rotations.
    """
    if not nts:
        return np.zeros((0, 4, 4)), np.zeros((0, 3, 3))
    cols = np.array([(t.translation, t.rotation, t.scaling, t.pre_rotation, t.post_rotation,
                      t.rotation_offset, t.rotation_pivot, t.scaling_offset, t.scaling_pivot)
                     for t in nts], dtype=np.float64)  # (N, 9, 3)
    return local_matrices_of(cols, np.array([t.rotation_order for t in nts]))


def local_matrices_of(cols: np.ndarray, orders: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``local_matrices`` of nodes given as arrays: cols (N, 9+, 3) float64, the vectors in
    ``NodeTransform`` field order (translation ... scaling_pivot; later columns ignored), and
    orders (N,) int rotation orders. Returns (N, 4, 4) local matrices and (N, 3, 3) rotations."""
    n = len(cols)
    if n == 0:
        return np.zeros((0, 4, 4)), np.zeros((0, 3, 3))
    tr, rot, sc, pre, post, roff, rp, soff, sp = (cols[:, i] for i in range(9))
    r = np.empty((n, 3, 3))
    for order in sorted(set(orders.tolist())):  # np.unique costs more than the few rotations
        sel = orders == order
        r[sel] = euler_matrix(rot[sel], int(order))
    r = euler_matrix(pre, 0) @ r @ np.swapaxes(euler_matrix(post, 0), -1, -2)
    m = np.zeros((n, 4, 4))
    m[:, 3, 3] = 1.0
    m[:, :3, :3] = r * sc[:, None, :]
    inner = soff + sp - sc * sp
    m[:, :3, 3] = tr + roff + rp + np.einsum("nij,nj->ni", r, inner - rp)
    return m, r


def geometric_matrix(nt: NodeTransform) -> np.ndarray:
    """(4, 4) geometric transform: mesh-only offset, not inherited by children."""
    return geometric_matrix_of(nt.geometric_translation, nt.geometric_rotation, nt.geometric_scaling)


def geometric_matrix_of(translation, rotation, scaling) -> np.ndarray:
    """``geometric_matrix`` of the three (3,) geometric vectors."""
    m = np.eye(4)
    m[:3, :3] = euler_matrix(rotation, 0) * np.asarray(scaling, float)
    m[:3, 3] = translation
    return m


def rotation_scale_split(m3: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split a (3, 3) linear map into rotation R and the rest: m3 = R @ rest.

    R is the nearest rotation (polar decomposition); a mirroring map keeps
    its reflection in ``rest`` so that R stays a proper rotation.
    """
    u, _, vt = np.linalg.svd(m3)
    r = u @ vt
    if np.linalg.det(r) < 0:
        u = u.copy()
        u[:, -1] *= -1
        r = u @ vt
    return r, r.T @ m3


def world_matrices(
    locals_: np.ndarray, parents: np.ndarray, inherit: np.ndarray, scalings: np.ndarray,
    rotations: np.ndarray,
) -> np.ndarray:
    """World matrices of a node forest with per-node inherit types.

    locals_: (N, 4, 4) local matrices; parents: (N,) parent index or -1,
    every parent listed before its children; inherit: (N,) InheritType;
    scalings: (N, 3) local scaling; rotations: (N, 3, 3) local rotations
    (``local_rotation``). Returns (N, 4, 4) world matrices.
    """
    n = len(locals_)
    world = np.empty((n, 4, 4))
    split: list[tuple[np.ndarray, np.ndarray] | None] = [None] * n
    for k in range(n):
        p = int(parents[k])
        if p < 0:
            world[k] = locals_[k]
            continue
        pw = world[p]
        mode = int(inherit[k])
        if mode == INHERIT_RSRS or mode not in (INHERIT_RRSS, INHERIT_RRS):
            world[k] = pw @ locals_[k]
            continue
        if split[p] is None:
            split[p] = rotation_scale_split(pw[:3, :3])
        pr, ps = split[p]
        if mode == INHERIT_RRS:
            ps = ps / np.where(scalings[p] == 0, 1.0, scalings[p])[None, :]
        m = np.eye(4)
        m[:3, :3] = pr @ rotations[k] @ ps * scalings[k]
        m[:3, 3] = pw[:3, :3] @ locals_[k][:3, 3] + pw[:3, 3]
        world[k] = m
    return world


def matrix_from_fbx(values: np.ndarray) -> np.ndarray:
    """16 FBX matrix values (column-major, translation in 12..14) -> (4, 4)."""
    v = np.asarray(values, dtype=np.float64)
    if v.shape != (16,):
        raise ValueError(f"FBX matrix needs 16 values, got {v.size}")
    return v.reshape(4, 4).T.copy()


def axis_system_matrix(up: int, up_sign: int, front: int, front_sign: int,
                       coord: int, coord_sign: int) -> np.ndarray:
    """(3, 3) map from an FBX axis system to Y-up (+X right, +Z front).

    The file's coord (right) axis goes to +X, its up axis to +Y and its
    front axis to +Z, which is how the FBX SDK converts to its Y-up
    ``MayaYUp`` system. Raises ValueError for axes that are not a
    permutation of X, Y, Z.
    """
    axes = (int(coord), int(up), int(front))
    if sorted(axes) != [0, 1, 2]:
        raise ValueError(f"axis system coord/up/front = {axes} is not a permutation of X, Y, Z")
    m = np.zeros((3, 3))
    for row, (axis, sign) in enumerate(zip(axes, (coord_sign, up_sign, front_sign))):
        m[row, axis] = -1.0 if sign < 0 else 1.0
    return m
