"""The embedded default sample: 24 assets across formats and categories, written once."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pyarrow.parquet as pq

import rigbench
from rigbench.synth.assets import CATEGORIES
from rigbench.synth.sample import SAMPLE_PLAN, sample_asset, sample_dir, sample_path


def test_sample_dir(tmp_path):
    root = sample_dir(tmp_path)
    rows = pq.read_table(root / "synth_manifest.parquet").to_pylist()
    assert len(rows) == len(SAMPLE_PLAN) == 24
    assert set(r["category"] for r in rows) == set(CATEGORIES)
    assert Counter(r["format"] for r in rows).keys() == {"gltf", "fbx", "usd", "rignet"}
    assert Counter(r["defect"] for r in rows) == Counter(
        {None: 21, "terminal_outside_mesh": 1, "multiple_roots": 1, "too_few_joints": 1})
    assert sum(r["posed"] for r in rows) >= 8
    assert {r["band"] for r in rows} >= {"5-49", "50-149", "150+"}
    for r in rows:
        (a,) = rigbench.load(root / r["file"])
        assert a.asset_id == r["asset_id"] and a.skeleton.n_joints == r["n_joints"]
    # Written once: a second call reuses the files.
    mtime = (root / rows[0]["file"]).stat().st_mtime_ns
    assert sample_dir(tmp_path) == root and (root / rows[0]["file"]).stat().st_mtime_ns == mtime


def test_sample_path_is_the_sample_asset(tmp_path):
    path = sample_path(tmp_path)
    assert path.suffix == ".obj" and path.parent == sample_dir(tmp_path)
    (got,) = rigbench.load(path)
    want = sample_asset()
    assert got.skeleton.names == want.skeleton.names and want.category == "humanoid"
    np.testing.assert_array_equal(got.skeleton.joints, want.skeleton.joints)
    assert want.skeleton.labels[0] == "pelvis" and "hand" in want.skeleton.labels
