"""The procedural generator: distribution, determinism, labels, meshes, poses, defects."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from rigbench.constants import TOL
from rigbench.curation.filters.containment import check_leaf_containment
from rigbench.curation.mesh import mesh_components
from rigbench.resources import taxonomy
from rigbench.synth.assets import (
    CATEGORIES,
    DEFECTS,
    MAX_JOINTS,
    band_of,
    distribution,
    generate,
    random_pose,
    synthesize,
)


def containment(asset):
    sc = asset.normalization.scale
    sk, skin = asset.skeleton, asset.skin
    return check_leaf_containment(
        sk.joints, sk.parents, asset.vertices, asset.faces, skin.vertex, skin.joint, skin.weight,
        margin=TOL.containment_margin * sc, distance=TOL.containment_distance * sc, weld=1e-6 * sc,
    )


def test_distribution_of_1000():
    # The `rigbench synth --n 1000` distribution, on the generator alone.
    # Skeletons only (mesh=False): the same joints and labels, several times faster.
    assets = list(generate(1000, 0, mesh=False))
    d = distribution(assets)
    counts = [s.asset.skeleton.n_joints for s in assets]
    assert min(counts) >= 5 and max(counts) <= MAX_JOINTS and max(counts) >= 350
    assert set(d["category"]) == set(CATEGORIES)
    assert min(d["category"].values()) >= 40  # every category well represented
    assert d["category"]["humanoid"] == max(d["category"].values())
    assert set(d["band"]) == {"5-49", "50-149", "150+"}  # no "<5" without defects
    assert min(d["band"].values()) >= 150
    assert d["defect"] == Counter(clean=1000)
    humanoid, tetrapod = taxonomy()["humanoid"]["classes"], taxonomy()["tetrapod"]["classes"]
    assert set(d["label"]) <= set(humanoid) | set(tetrapod)
    for cls in ("hair", "skirt", "sleeve", "cape", "ribbon", "backpack", "accessory", "thumb", "pinky",
                "wing", "feather", "fin", "tentacle", "horn", "ear", "mane", "tail"):
        assert d["label"][cls] > 0, cls


def test_deterministic_and_prefix_stable():
    a = list(generate(6, 9, posed=0.5))
    b = list(generate(3, 9, posed=0.5))
    c = list(generate(6, 10, posed=0.5))
    for x, y in zip(a, b):
        assert x.name == y.name and x.asset.skeleton.names == y.asset.skeleton.names
        np.testing.assert_array_equal(x.asset.vertices, y.asset.vertices)
        assert (x.pose is None) == (y.pose is None)
    assert any(x.asset.skeleton.n_joints != z.asset.skeleton.n_joints for x, z in zip(a, c))


@pytest.mark.parametrize("category", CATEGORIES)
def test_records_are_well_formed(category):
    for band in (0, 1, 2):
        s = synthesize(band, 3, category, band=band)
        a, sk = s.asset, s.asset.skeleton
        classes = taxonomy()["humanoid" if category == "humanoid" else "tetrapod"]["classes"]
        assert a.category == category and s.defect is None and s.pose is None
        assert set(sk.labels) <= set(classes), set(sk.labels) - set(classes)
        assert len(set(sk.names)) == sk.n_joints and not any(" " in n for n in sk.names)
        assert sk.n_joints >= 5
        np.testing.assert_allclose(a.skin.per_vertex_sum(len(a.vertices)), 1.0, atol=1e-6)
        assert np.isin(np.arange(sk.n_joints), a.skin.joint).all()  # every joint skins something
        assert containment(a).ok.all(), s.name


def test_clean_assets_pass_containment_and_have_parts():
    n_parts = []
    for s in generate(60, 21):
        assert containment(s.asset).ok.all(), s.name
        sc = s.asset.normalization.scale
        n_parts.append(mesh_components(s.asset.vertices, s.asset.faces, 1e-6 * sc)[1])
    assert min(n_parts) >= 1 and max(n_parts) >= 5  # bodies, hair, clothes, wheels are separate parts


def test_humanoid_parts_hair_and_cloth_are_separate_components():
    s = next(x for x in (synthesize(i, 5, "humanoid", band=2) for i in range(20))
             if {"hair", "skirt"} <= set(x.asset.skeleton.labels))
    a, labels = s.asset, np.array(s.asset.skeleton.labels)
    comp, _ = mesh_components(a.vertices, a.faces, 1e-6 * a.normalization.scale)
    # The component each vertex's heaviest joint's label lives in.
    heavy = np.zeros(len(a.vertices), int)
    best = np.zeros(len(a.vertices))
    for v, j, w in zip(a.skin.vertex, a.skin.joint, a.skin.weight):
        if w > best[v]:
            best[v], heavy[v] = w, j
    hair = set(comp[labels[heavy] == "hair"].tolist())
    skirt = set(comp[labels[heavy] == "skirt"].tolist())
    body = set(comp[labels[heavy] == "spine"].tolist())
    assert hair and skirt and body and not (hair & body) and not (skirt & body) and not (hair & skirt)


def test_names_vary_across_conventions():
    names = [s.asset.skeleton.names for s in generate(80, 2, categories=["humanoid"], mesh=False)]
    flat = [n for ns in names for n in ns]
    assert any(n.startswith("mixamorig:") for n in flat)
    assert any(n.startswith("J_Bip_") for n in flat)
    assert any(n.endswith(".L") for n in flat)
    assert any(n.startswith("Bone.") for n in flat)
    assert len({ns[1] for ns in names}) >= 4


def test_pose_is_rotations_in_skeleton_order():
    s = synthesize(0, 1, "tetrapod", posed=True)
    r = s.pose
    assert r.shape == (s.asset.skeleton.n_joints, 3, 3)
    np.testing.assert_allclose(r @ np.swapaxes(r, 1, 2), np.broadcast_to(np.eye(3), r.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0)
    assert not np.allclose(r, np.eye(3))
    assert (np.abs(random_pose(np.random.default_rng(0), 50) - np.eye(3)).max(axis=(1, 2)) < 1e-12).sum() > 5


def test_defects():
    for i, defect in enumerate(DEFECTS):
        s = synthesize(i, 8, "humanoid", band=1, defect=defect)
        sk = s.asset.skeleton
        assert s.defect == defect and s.name.endswith(defect)
        if defect == "terminal_outside_mesh":
            check = containment(s.asset)
            assert (~check.ok).sum() == 1
        elif defect == "multiple_roots":
            assert s.asset.n_trees == 2 and sk.names[0] == "__root__" and (sk.parents == 0).sum() == 2
        elif defect == "too_few_joints":
            assert sk.n_joints < 5
        elif defect == "duplicate_joint_names":
            assert len(set(sk.names)) == sk.n_joints - 1
        else:  # non_finite: the record stays finite; the writer puts the NaN in (test_synth_write)
            assert np.isfinite(sk.joints).all()
    rates = Counter(s.defect for s in generate(400, 6, defect_rate=0.25, mesh=False))
    assert 60 <= sum(v for k, v in rates.items() if k) <= 140 and len(rates) == len(DEFECTS) + 1


def test_band_labels_match_split_bins():
    from rigbench.split.assign import bin_labels, joint_bins

    labels = bin_labels((5, 50, 150))
    for n in (3, 5, 49, 50, 149, 150, 400):
        assert band_of(n) == labels[int(joint_bins(np.array([n]), (5, 50, 150))[0])]


def test_bad_arguments():
    with pytest.raises(ValueError, match="dragon"):
        list(generate(2, 0, categories=["dragon"]))
    with pytest.raises(ValueError, match="fractions"):
        list(generate(2, 0, defect_rate=1.5))
    with pytest.raises(ValueError, match="unknown defect"):
        synthesize(0, 0, "bird", defect="broken")
