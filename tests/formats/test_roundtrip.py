"""generate -> write -> rigbench.load reproduces the asset, per format (issue 3 acceptance).

50 small generated assets (every category, half of them posed) per format:
names (USD: as joint paths), parents, joint and vertex positions within
1e-6 of the longest side, vertex and face counts, and skin weights within 1e-5.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import rigbench
from rigbench.synth.assets import CATEGORIES, synthesize
from rigbench.synth.write import FORMATS, write_asset

N_ASSETS = 50


@pytest.fixture(scope="module")
def assets():
    # Bands 0 and 1 only: small enough that 50 assets x 6 formats stay fast.
    out = [synthesize(i, 11, CATEGORIES[i % len(CATEGORIES)], band=i % 3 // 2, posed=i % 2 == 0)
           for i in range(N_ASSETS)]
    assert sum(s.pose is not None for s in out) == N_ASSETS // 2
    return out


def expected_names(fmt: str, sk) -> list[str]:
    if fmt == "usd":
        from rigbench.formats.usd.write import joint_paths

        return list(joint_paths(sk.names, sk.parents))
    return list(sk.names)


@pytest.mark.parametrize("key", ["glb", "fbx", "fbx-ascii", "usd", "usda", "rignet"])
def test_roundtrip(key, assets, tmp_path):
    fmt = FORMATS[key][2]
    for s in assets:
        row = write_asset(s, tmp_path, key)
        (got,) = rigbench.load(tmp_path / row["file"])
        want = s.asset
        where = f"{s.name} as {key}"
        assert got.format == fmt and got.asset_id == row["asset_id"], where
        scale = want.normalization.scale
        a, b = want.skeleton, got.skeleton
        assert list(b.names) == expected_names(fmt, a), where
        np.testing.assert_array_equal(b.parents, a.parents, err_msg=where)
        assert np.abs(b.joints - a.joints).max() <= 1e-6 * scale, where
        assert got.vertices.shape == want.vertices.shape and got.faces.shape == want.faces.shape, where
        assert np.abs(got.vertices - want.vertices).max() <= 1e-6 * scale, where
        dense_want = want.skin.dense(len(want.vertices), a.n_joints)
        dense_got = got.skin.dense(len(got.vertices), b.n_joints)
        assert np.abs(dense_got - dense_want).max() <= 1e-5, where
        assert got.n_trees == 1, where


def test_posed_file_differs_from_bind_file(assets, tmp_path):
    # The pose is really in the file: posed and bind-pose files differ, yet load to the same bind pose.
    s = next(x for x in assets if x.pose is not None)
    rows = {}
    for label, pose in (("posed", s.pose), ("bind", None)):
        (tmp_path / label).mkdir()
        rows[label] = write_asset(dataclasses.replace(s, pose=pose), tmp_path / label, "glb")
    assert rows["posed"]["asset_id"] != rows["bind"]["asset_id"]
    assert rows["posed"]["posed"] and not rows["bind"]["posed"]
    a, b = (rigbench.load(tmp_path / k / rows[k]["file"])[0].skeleton.joints for k in ("posed", "bind"))
    assert np.abs(a - b).max() <= 1e-6 * s.asset.normalization.scale
