"""Pure tests of the FBX transform math (rigbench/curation/loaders/fbx_transform.py)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rigbench.formats.fbx.transform import (
    INHERIT_RRS,
    INHERIT_RRSS,
    INHERIT_RSRS,
    NodeTransform,
    axis_system_matrix,
    euler_matrix,
    geometric_matrix,
    geometric_matrix_of,
    local_matrices,
    local_matrix,
    local_rotation,
    matrix_from_fbx,
    rotation_scale_split,
    world_matrices,
)
from rigbench.skeleton import apply_matrix, axis_conversion

ORDERS = ["xyz", "xzy", "yzx", "yxz", "zxy", "zyx"]


@pytest.mark.parametrize("order", range(6))
def test_euler_orders_match_scipy_extrinsic(order):
    seq = ORDERS[order]
    rng = np.random.default_rng(order)
    for angles in rng.uniform(-180, 180, (5, 3)):
        # FBX eEulerXYZ applies X first: scipy's extrinsic "xyz" (angles in sequence order).
        expected = Rotation.from_euler(seq, [angles["xyz".index(a)] for a in seq], degrees=True).as_matrix()
        np.testing.assert_allclose(euler_matrix(angles, order), expected, atol=1e-12)


def test_spheric_xyz_is_evaluated_as_xyz():
    a = np.array([10.0, -20.0, 30.0])
    np.testing.assert_allclose(euler_matrix(a, 6), euler_matrix(a, 0))
    with pytest.raises(ValueError):
        euler_matrix(a, 7)


def test_euler_matrix_batches():
    a = np.array([[90.0, 0, 0], [0, 90.0, 0]])
    m = euler_matrix(a, 0)
    assert m.shape == (2, 3, 3)
    np.testing.assert_allclose(m[0] @ [0, 1, 0], [0, 0, 1], atol=1e-12)  # +90 about X: Y -> Z
    np.testing.assert_allclose(m[1] @ [0, 0, 1], [1, 0, 0], atol=1e-12)  # +90 about Y: Z -> X


def _t(v):
    m = np.eye(4)
    m[:3, 3] = v
    return m


def _r(angles, order=0):
    m = np.eye(4)
    m[:3, :3] = euler_matrix(angles, order)
    return m


def _s(v):
    return np.diag([*v, 1.0])


def test_local_matrix_is_the_sdk_product():
    rng = np.random.default_rng(1)
    vals = [tuple(rng.uniform(-3, 3, 3)) for _ in range(9)]
    vals[1] = tuple(rng.uniform(-180, 180, 3))
    vals[2] = tuple(rng.uniform(0.5, 2, 3))
    nt = NodeTransform(*vals, rotation_order=4)
    t, r, s, pre, post, roff, rp, soff, sp = vals
    inv = np.linalg.inv
    expected = (_t(t) @ _t(roff) @ _t(rp) @ _r(pre) @ _r(r, 4) @ inv(_r(post)) @ inv(_t(rp))
                @ _t(soff) @ _t(sp) @ _s(s) @ inv(_t(sp)))
    np.testing.assert_allclose(local_matrix(nt), expected, atol=1e-12)
    batch, rot = local_matrices([nt, NodeTransform()])
    np.testing.assert_allclose(batch[0], expected, atol=1e-12)
    np.testing.assert_allclose(batch[1], np.eye(4))
    np.testing.assert_allclose(rot[0], local_rotation(nt), atol=1e-12)


def test_rotation_pivot_stays_fixed():
    nt = NodeTransform(rotation=(0, 0, 90), rotation_pivot=(1, 0, 0))
    m = local_matrix(nt)
    np.testing.assert_allclose(apply_matrix(m, [[1, 0, 0]]), [[1, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(apply_matrix(m, [[0, 0, 0]]), [[1, -1, 0]], atol=1e-12)


def test_scaling_pivot_and_offsets():
    m = local_matrix(NodeTransform(scaling=(2, 2, 2), scaling_pivot=(0, 1, 0)))
    np.testing.assert_allclose(apply_matrix(m, [[0, 1, 0], [0, 0, 0]]), [[0, 1, 0], [0, -1, 0]], atol=1e-12)
    m = local_matrix(NodeTransform(translation=(1, 0, 0), rotation_offset=(0, 2, 0), scaling_offset=(0, 0, 3)))
    np.testing.assert_allclose(m[:3, 3], [1, 2, 3])


def test_pre_and_post_rotation_are_xyz_and_post_is_inverted():
    nt = NodeTransform(pre_rotation=(0, 0, 90), post_rotation=(0, 0, 90), rotation_order=5)
    np.testing.assert_allclose(local_rotation(nt), np.eye(3), atol=1e-12)
    nt = NodeTransform(pre_rotation=(30, 40, 50), rotation_order=5)
    np.testing.assert_allclose(local_rotation(nt), euler_matrix([30, 40, 50], 0), atol=1e-12)


def test_geometric_matrix():
    nt = NodeTransform(geometric_translation=(1, 2, 3), geometric_rotation=(0, 90, 0), geometric_scaling=(2, 2, 2))
    np.testing.assert_allclose(apply_matrix(geometric_matrix(nt), [[1, 0, 0]]), [[1, 2, 1]], atol=1e-12)


def _two_nodes(inherit: int):
    parent = NodeTransform(scaling=(2, 1, 1))
    child = NodeTransform(translation=(1, 0, 0), rotation=(0, 0, 90), inherit_type=inherit)
    locs, rots = local_matrices([parent, child])
    return world_matrices(locs, np.array([-1, 0]), np.array([1, inherit]),
                          np.array([parent.scaling, child.scaling], float), rots)


def test_inherit_types():
    rsrs = _two_nodes(INHERIT_RSRS)[1]
    rrss = _two_nodes(INHERIT_RRSS)[1]
    rrs = _two_nodes(INHERIT_RRS)[1]
    # The child's position is scaled by the parent in every mode.
    for w in (rsrs, rrss, rrs):
        np.testing.assert_allclose(w[:3, 3], [2, 0, 0], atol=1e-12)
    rz = euler_matrix([0, 0, 90], 0)
    np.testing.assert_allclose(rsrs[:3, :3], np.diag([2, 1, 1]) @ rz, atol=1e-12)  # parent scale after r
    np.testing.assert_allclose(rrss[:3, :3], rz @ np.diag([2, 1, 1]), atol=1e-12)  # scale not rotated
    np.testing.assert_allclose(rrs[:3, :3], rz, atol=1e-12)  # parent scale dropped


def test_rotation_scale_split():
    r = Rotation.from_euler("xyz", [10, 20, 30], degrees=True).as_matrix()
    rot, rest = rotation_scale_split(r @ np.diag([1, 2, 3]))
    np.testing.assert_allclose(rot, r, atol=1e-12)
    np.testing.assert_allclose(rest, np.diag([1, 2, 3]), atol=1e-12)


def test_matrix_from_fbx_is_column_major():
    m = matrix_from_fbx(np.r_[1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 5, 6, 7, 1])
    np.testing.assert_allclose(m[:3, 3], [5, 6, 7])
    with pytest.raises(ValueError):
        matrix_from_fbx(np.zeros(9))


def test_axis_system():
    np.testing.assert_allclose(axis_system_matrix(1, 1, 2, 1, 0, 1), np.eye(3))
    # 3ds Max / Blender Z-up: up +Z, front -Y, coord +X.
    z_up = axis_system_matrix(2, 1, 1, -1, 0, 1)
    np.testing.assert_allclose(z_up, axis_conversion("Z")[:3, :3])
    np.testing.assert_allclose(z_up @ [0, 0, 1], [0, 1, 0])
    assert np.linalg.det(axis_system_matrix(1, 1, 2, -1, 0, 1)) < 0  # left-handed: a mirror
    with pytest.raises(ValueError):
        axis_system_matrix(1, 1, 1, 1, 0, 1)


def test_transform_table_is_node_transform_as_arrays(corpus):
    from rigbench.errors import LoadError
    from rigbench.formats.fbx.read import parse_document
    from rigbench.formats.fbx.scene import build_scene, node_transform, transform_table
    from rigbench.formats.fbx.transform import local_matrices_of

    files = sorted((corpus / "quaternius-fbx").glob("*/*.fbx"))[:8] + sorted((corpus / "ufbx").glob("*.fbx"))[:20]
    checked = 0
    for path in files:
        try:
            scene = build_scene(parse_document(path.read_bytes()))
        except LoadError:  # files the reader refuses have nothing to compare
            continue
        models = [o for o in scene.objects.values() if o.cls == "Model"]
        nts = [node_transform(m) for m in models]
        vecs, orders, inherit = transform_table(models)
        expect = [(t.translation, t.rotation, t.scaling, t.pre_rotation, t.post_rotation, t.rotation_offset,
                   t.rotation_pivot, t.scaling_offset, t.scaling_pivot, t.geometric_translation,
                   t.geometric_rotation, t.geometric_scaling) for t in nts]
        assert np.array_equal(vecs, np.array(expect, float).reshape(-1, 12, 3)), path.name
        assert orders.tolist() == [t.rotation_order for t in nts], path.name
        assert inherit.tolist() == [t.inherit_type for t in nts], path.name
        for got, want in zip(local_matrices_of(vecs, orders), local_matrices(nts), strict=True):
            assert np.array_equal(got, want), path.name
        for k, t in enumerate(nts):
            assert np.array_equal(geometric_matrix_of(*vecs[k, 9:]), geometric_matrix(t)), path.name
        checked += len(nts)
    assert checked > 200
