"""Exact and near-duplicate keys."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rigbench.curation.dedup import content_hash, descriptor, fingerprint, group_ids
from rigbench.formats.reading import asset_id_of
from rigbench.skeleton import RiggedAsset, Skeleton, SkinWeights
from tests.curation.test_filters import figure


def test_content_hash_is_the_asset_id():
    assert content_hash(b"abc") == asset_id_of(b"abc")
    assert content_hash(b"abc") == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"


def _reorder(a: RiggedAsset, seed: int) -> RiggedAsset:
    """Same asset with shuffled vertices, faces and joints (and renamed joints)."""
    rng = np.random.default_rng(seed)
    vp = rng.permutation(len(a.vertices))
    inv = np.argsort(vp)
    faces = inv[a.faces][rng.permutation(len(a.faces))]
    sk = a.skeleton
    jp = np.concatenate([[0], 1 + rng.permutation(sk.n_joints - 1)])
    jinv = np.argsort(jp)
    parents = np.where(sk.parents[jp] < 0, -1, jinv[np.maximum(sk.parents[jp], 0)])
    skel = Skeleton.from_parents(sk.joints[jp], parents, [f"bone{k}" for k in range(sk.n_joints)])
    skin = SkinWeights(inv[a.skin.vertex], a.skin.joint, a.skin.weight)  # joint ids unused by the fingerprint
    return dataclasses.replace(a, vertices=a.vertices[vp], faces=faces, skeleton=skel, skin=skin,
                               normalization=None)


def _transform(a: RiggedAsset, scale: float, shift, noise: float, seed: int) -> RiggedAsset:
    rng = np.random.default_rng(seed)
    v = a.vertices * scale + shift + rng.normal(0, noise, a.vertices.shape)
    j = a.skeleton.joints * scale + shift + rng.normal(0, noise, a.skeleton.joints.shape)
    return dataclasses.replace(a, vertices=v, skeleton=dataclasses.replace(a.skeleton, joints=j),
                               normalization=None)


def test_same_asset_reexported_gets_the_same_fingerprint():
    a = figure()
    fp = fingerprint(a)
    assert fp.startswith("fp2-J6-")
    assert fingerprint(_reorder(a, 0)) == fp
    assert fingerprint(_transform(a, 100.0, (3, -2, 7), 0.0, 0)) == fp  # cm, moved
    assert fingerprint(_transform(a, 1.0, (0, 0, 0), 1e-4, 1)) == fp  # float noise
    assert fingerprint(_transform(_reorder(a, 2), 0.01, (1, 1, 1), 1e-6, 2)) == fp


def test_different_assets_get_different_fingerprints():
    a = figure()
    others = [
        figure(leaf=(0.0, 0.6, 0.0)),  # head moved by 12% of the size
        _transform(a, 1.0, 0, 0.0, 0),  # control: identical
    ]
    assert fingerprint(others[0]) != fingerprint(a)
    assert fingerprint(others[1]) == fingerprint(a)
    # Stretch the mesh along z: shape differs.
    v = a.vertices * [1, 1, 3]
    assert fingerprint(dataclasses.replace(a, vertices=v, normalization=None)) != fingerprint(a)
    # One more joint: differs in the topology part.
    sk = a.skeleton
    more = Skeleton(np.concatenate([sk.joints, [[0, 0.95, 0]]]), np.append(sk.parents, 2), (*sk.names, "top"))
    assert fingerprint(dataclasses.replace(a, skeleton=more)) != fingerprint(a)


def test_descriptor_values():
    d = descriptor(figure())
    assert d.shape == (20,) and d.dtype == np.int64
    assert d[:4].tolist() == [6, 2, 1, 4]  # joints, leaves, branching joints, depth


def test_group_ids_are_shared_and_stable():
    ids = group_ids(["fp1-a", "fp1-b", "fp1-a"])
    assert ids[0] == ids[2] != ids[1]
    assert group_ids(["fp1-b"]) == [ids[1]]  # independent of the other inputs


def test_depth_matches_a_parent_walk():
    from rigbench.curation.dedup import _depth

    rng = np.random.default_rng(2)
    for n in (1, 2, 3, 17, 200):
        for _ in range(5):
            # Mostly chains (deep trees), some branching.
            parents = np.array([-1] + [k - 1 if rng.random() < 0.8 else int(rng.integers(0, k))
                                       for k in range(1, n)], np.int64)
            depth = np.zeros(n, np.int64)
            for k in range(1, n):
                depth[k] = depth[parents[k]] + 1
            assert _depth(parents) == int(depth.max())


def test_fingerprint_with_the_normalized_asset_is_the_same():
    asset = figure()
    assert fingerprint(asset, asset.normalized()) == fingerprint(asset)


def test_fingerprint_from_the_frame_and_shared_terms_is_the_same():
    from rigbench.curation.dedup import _surface_moments
    from rigbench.curation.mesh import triangle_terms

    asset = figure()
    norm = asset.normalized()
    frame = (norm.skeleton.joints, norm.vertices)
    terms = triangle_terms(norm.vertices, asset.faces)
    assert fingerprint(asset, frame=frame, terms=terms) == fingerprint(asset)
    f = asset.faces.astype(np.int64)
    for got, want in zip(_surface_moments(norm.vertices, f, terms), _surface_moments(norm.vertices, f)):
        assert got.tobytes() == want.tobytes()


def _turn(a: RiggedAsset, quarter: int = 1, mirror: bool = False) -> RiggedAsset:
    """``a`` turned by ``quarter`` quarter turns about the up axis (Y), then mirrored across x = 0."""
    rot = np.linalg.matrix_power(np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]), quarter % 4)
    if mirror:
        rot = np.diag([-1.0, 1, 1]) @ rot
    v, j = a.vertices @ rot.T, a.skeleton.joints @ rot.T
    faces = a.faces[:, ::-1] if mirror else a.faces  # keep the winding outward
    return dataclasses.replace(a, vertices=v, faces=faces, skeleton=dataclasses.replace(a.skeleton, joints=j),
                               normalization=None)


def test_fingerprint_ignores_quarter_turns_about_up_and_mirrors():
    a = _transform(figure(), 1.0, (0.3, 0.0, -0.2), 0.0, 0)
    fp = fingerprint(a)
    assert {fingerprint(_turn(a, q, m)) for q in range(4) for m in (False, True)} == {fp}
    # A turn about another axis is a different pose: not merged.
    tipped = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    other = dataclasses.replace(a, vertices=a.vertices @ tipped.T, normalization=None,
                                skeleton=dataclasses.replace(a.skeleton, joints=a.skeleton.joints @ tipped.T))
    assert fingerprint(other) != fp


@pytest.mark.parametrize("name", ["CesiumMan", "RiggedFigure"])
def test_glb_and_usdz_of_the_same_character_share_a_group(corpus, name):
    from rigbench.curation.filters import filter_asset
    from rigbench.curation.work import WorkConfig
    from rigbench.formats.reading import load

    fps = [fingerprint(filter_asset(load(corpus / p)[0], WorkConfig().filter_config()).asset)
           for p in (f"khronos/{name}.glb", f"usd-wg/{name}.usdz")]
    assert fps[0] == fps[1]
    assert group_ids(fps)[0] == group_ids(fps)[1]


def _moments_reference(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The (F, 3) form of the surface moments that fp2 fingerprints were first computed with."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    total = area.sum()
    if total <= 0:
        return np.zeros(3), np.zeros(3)
    mean = (area[:, None] * (a + b + c) / 3.0).sum(axis=0) / total
    second = (area[:, None] * (a * a + b * b + c * c + a * b + b * c + c * a) / 6.0).sum(axis=0) / total
    return mean, np.sqrt(np.maximum(second - mean * mean, 0.0))


def test_surface_moments_and_canonical_form_keep_their_floats():
    # Fingerprints name near-duplicate groups: the faster forms must give the same bits.
    from rigbench.curation.dedup import _STEP, _canonical_quantized, _surface_moments

    rng = np.random.default_rng(11)
    for n_f in (1, 7, 5000, 70000):
        v = rng.normal(size=(max(3, n_f // 2), 3))
        f = rng.integers(0, len(v), (n_f, 3))
        got, want = _surface_moments(v, f), _moments_reference(v, f)
        assert got[0].tobytes() == want[0].tobytes() and got[1].tobytes() == want[1].tobytes(), n_f
    for _ in range(50):
        pos = rng.normal(size=(5, 3)) * 0.3
        best = None
        for p in (pos, pos[:, [2, 1, 0]]):
            for sx in (1.0, -1.0):
                for sz in (1.0, -1.0):
                    w = p.copy()
                    w[[0, 2], 0] *= sx
                    w[[0, 2], 2] *= sz
                    q = tuple(np.floor(w.reshape(-1) / _STEP + 0.5).astype(np.int64).tolist())
                    best = q if best is None or q < best else best
        assert tuple(_canonical_quantized(pos).tolist()) == best
