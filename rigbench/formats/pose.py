"""Posed-saving math shared by the writers, pure numpy (column-vector 4x4 matrices).

Convention (the synth generator uses the same): a joint's bind world
transform is a pure translation to its bind position; its current pose is

    W_k = W_parent(k) @ T(joints[k] - joints[parent(k)]) @ R_k,   W_0 = T(joints[0]) @ R_0

with ``R_k`` (3, 3) its local rotation. Files carry the current pose in their
node transforms and the bind pose in their bind data, so loaders that read
the bind data return the bind pose whatever the pose.
"""

from __future__ import annotations

import numpy as np

from ..skeleton import Skeleton

__all__ = ["bind_matrices", "check_pose", "euler_xyz_degrees", "pose_locals", "pose_world", "quaternions"]

# A pose rotation must be orthonormal with det +1 within this (entries):
# float32 round trips and composed rotations drift by ~1e-7.
_ORTHO = 1e-5


def check_pose(pose: np.ndarray | None, n_joints: int) -> np.ndarray:
    """(J, 3, 3) float64 rotations (identity when ``pose`` is None); ValueError when not rotations."""
    if pose is None:
        return np.broadcast_to(np.eye(3), (n_joints, 3, 3)).copy()
    r = np.asarray(pose, dtype=np.float64)
    if r.shape != (n_joints, 3, 3):
        raise ValueError(f"pose must be ({n_joints}, 3, 3) local rotations, got {r.shape}")
    if not np.isfinite(r).all():
        raise ValueError("pose has non-finite rotations")
    err = np.abs(r @ np.swapaxes(r, 1, 2) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(r)
    bad = (err > _ORTHO) | (det < 0)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(f"pose of joint {k} is not a rotation (|R R^T - I| = {err[k]:.2g}, det = {det[k]:.3g})")
    return r


def pose_locals(skeleton: Skeleton, rotations: np.ndarray) -> np.ndarray:
    """(J, 4, 4) parent-relative matrices T(joints[k] - joints[parent]) @ R_k (root: T(joints[0]) @ R_0)."""
    j, p = skeleton.joints, skeleton.parents
    offset = j - np.where(p[:, None] >= 0, j[np.maximum(p, 0)], 0.0)
    m = np.zeros((len(j), 4, 4))
    m[:, :3, :3] = rotations
    m[:, :3, 3] = offset
    m[:, 3, 3] = 1.0
    return m


def pose_world(skeleton: Skeleton, rotations: np.ndarray) -> np.ndarray:
    """(J, 4, 4) current-pose world matrices W_k (parents precede children)."""
    local = pose_locals(skeleton, rotations)
    world = np.empty_like(local)
    for k, parent in enumerate(skeleton.parents.tolist()):
        world[k] = local[k] if parent < 0 else world[parent] @ local[k]
    return world


def bind_matrices(skeleton: Skeleton) -> np.ndarray:
    """(J, 4, 4) bind world matrices: pure translations to the bind joint positions."""
    m = np.broadcast_to(np.eye(4), (skeleton.n_joints, 4, 4)).copy()
    m[:, :3, 3] = skeleton.joints
    return m


def quaternions(r: np.ndarray) -> np.ndarray:
    """(J, 4) unit quaternions (x, y, z, w) of (J, 3, 3) rotations, w >= 0 (glTF order)."""
    r = np.asarray(r, dtype=np.float64)
    tr = np.trace(r, axis1=1, axis2=2)
    # Shepperd's method: divide by the largest of 4w^2, 4x^2, 4y^2, 4z^2 for stability.
    cand = np.stack([tr, r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]], axis=1)
    pick = cand.argmax(axis=1)
    q = np.empty((len(r), 4))
    for case in range(4):
        s = pick == case
        if not s.any():
            continue
        m = r[s]
        if case == 0:
            t = np.sqrt(1.0 + tr[s]) * 2
            q[s] = np.stack([(m[:, 2, 1] - m[:, 1, 2]) / t, (m[:, 0, 2] - m[:, 2, 0]) / t,
                             (m[:, 1, 0] - m[:, 0, 1]) / t, 0.25 * t], axis=1)
        else:
            i = case - 1
            a, b = (i + 1) % 3, (i + 2) % 3
            t = np.sqrt(np.maximum(1.0 + m[:, i, i] - m[:, a, a] - m[:, b, b], 0.0)) * 2
            v = np.empty((len(m), 4))
            v[:, i] = 0.25 * t
            v[:, a] = (m[:, a, i] + m[:, i, a]) / t
            v[:, b] = (m[:, b, i] + m[:, i, b]) / t
            v[:, 3] = (m[:, b, a] - m[:, a, b]) / t
            q[s] = v
    q *= np.where(q[:, 3:] < 0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def euler_xyz_degrees(r: np.ndarray) -> np.ndarray:
    """(J, 3) FBX eEulerXYZ angles in degrees of (J, 3, 3) rotations: R = Rz @ Ry @ Rx."""
    r = np.asarray(r, dtype=np.float64)
    sy = np.clip(-r[:, 2, 0], -1.0, 1.0)
    y = np.arcsin(sy)
    cy = np.hypot(r[:, 2, 1], r[:, 2, 2])
    lock = cy < 1e-9
    x = np.where(lock, np.arctan2(-r[:, 1, 2], r[:, 1, 1]), np.arctan2(r[:, 2, 1], r[:, 2, 2]))
    z = np.where(lock, 0.0, np.arctan2(r[:, 1, 0], r[:, 0, 0]))
    return np.rad2deg(np.stack([x, y, z], axis=1))
