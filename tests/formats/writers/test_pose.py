"""rigbench/curation/writers/pose.py: the posed-saving convention and rotation conversions."""

from __future__ import annotations

import numpy as np
import pytest

from rigbench import Skeleton
from rigbench.formats.fbx.transform import euler_matrix
from rigbench.formats.gltf.scene import quat_matrix
from rigbench.formats.pose import check_pose, euler_xyz_degrees, pose_world, quaternions

from . import random_pose


def test_pose_world_follows_the_convention():
    sk = Skeleton(np.array([[1.0, 0, 0], [1, 1, 0], [1, 2, 0]]), np.array([-1, 0, 1]), ("a", "b", "c"))
    quarter = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])  # +90 degrees about Z
    r = np.stack([quarter, np.eye(3), np.eye(3)])
    w = pose_world(sk, r)
    # The root turns in place; its children swing about it: +Y offsets become -X.
    np.testing.assert_allclose(w[:, :3, 3], [[1, 0, 0], [0, 0, 0], [-1, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(pose_world(sk, check_pose(None, 3))[:, :3, 3], sk.joints)


def test_quaternions_and_euler_reproduce_the_rotations():
    r = random_pose(3, 500)
    # Near-degenerate cases: half turns (w = 0) and gimbal lock (Y = +-90 degrees).
    r[0] = np.diag([1.0, -1, -1])
    r[1] = np.diag([-1.0, 1, -1])
    r[2] = euler_matrix(np.array([30.0, 90.0, 0.0]))
    r[3] = euler_matrix(np.array([-20.0, -90.0, 0.0]))
    q = quaternions(r)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.stack([quat_matrix(x) for x in q]), r, atol=1e-9)
    np.testing.assert_allclose(euler_matrix(euler_xyz_degrees(r)), r, atol=1e-9)


def test_check_pose_rejects_non_rotations():
    with pytest.raises(ValueError, match=r"\(2, 3, 3\)"):
        check_pose(np.zeros((3, 3, 3)), 2)
    with pytest.raises(ValueError, match="joint 1 is not a rotation"):
        check_pose(np.stack([np.eye(3), 2 * np.eye(3)]), 2)
    with pytest.raises(ValueError, match="joint 0 is not a rotation"):
        check_pose(np.stack([np.diag([1.0, 1, -1]), np.eye(3)]), 2)  # a mirror
    with pytest.raises(ValueError, match="non-finite"):
        check_pose(np.full((1, 3, 3), np.nan), 1)
