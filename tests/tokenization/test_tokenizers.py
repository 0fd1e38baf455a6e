"""Tokenizers: round trips on random trees (hypothesis), the semantic order by hand, errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rigbench.errors import MalformedSequenceError, SequenceTooLongError, TokenizationError
from rigbench.resources import taxonomy
from rigbench.skeleton import Skeleton
from rigbench.tokenization import get_tokenizer
from rigbench.tokenization.quantize import HALF, dequantize, quantize
from rigbench.tokenization.tokenizers import SCHEMES

B = 128


def at_bins(*xyz: int, bins: int = B) -> list[float]:
    """Coordinates at the centre of the given bins, so expected tokens are the bins themselves."""
    return dequantize(np.array(xyz), bins).tolist()


def random_tree(seed: int, n: int, coarse: bool, category: str):
    rng = np.random.default_rng(seed)
    parents = [-1] + [int(rng.integers(0, k)) for k in range(1, n)]
    if coarse:  # few distinct values: collisions are likely
        joints = rng.integers(0, 3, (n, 3)) / 4 - 0.5 + 1e-3
    else:
        joints = rng.uniform(-0.5, 0.5, (n, 3))
    tax = taxonomy()[category]
    pool = sorted(tax["classes"]) + list(tax["groups"])
    labels = [pool[k] for k in rng.integers(0, len(pool), n)]
    return Skeleton(joints, parents, [f"j{k}" for k in range(n)]), labels


def check_roundtrip(tok, skeleton: Skeleton, labels, category) -> None:
    if tok.name == "bones" and skeleton.n_joints == 1:
        with pytest.raises(TokenizationError, match="no bone"):
            tok.encode(skeleton)
        return
    ids = tok.encode(skeleton, labels, category=category)
    assert ids.dtype == np.int64 and ids.min() >= 0 and ids.max() < tok.vocab.size
    res = tok.decode(ids)
    n = skeleton.n_joints
    collided = tok.collisions(skeleton)
    assert res.skeleton.n_joints == n
    if collided:
        assert not res.ok and res.collisions
        with pytest.raises(MalformedSequenceError):
            tok.decode(ids, strict=True)
        return
    assert res.ok, res.warnings
    # Decoded joint i is original joint m[i]: the scheme's order composed with decode's re-sort.
    m = tok.order(skeleton, labels, category=category)[res.seq_index]
    assert sorted(m.tolist()) == list(range(n))
    dec_parents = res.skeleton.parents
    mapped = np.where(dec_parents < 0, -1, m[np.maximum(dec_parents, 0)])
    np.testing.assert_array_equal(mapped, skeleton.parents[m])
    assert np.abs(res.skeleton.joints - skeleton.joints[m]).max() <= HALF / tok.bins + 1e-12


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    scheme=st.sampled_from(sorted(SCHEMES)),
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 60),
    coarse=st.booleans(),
    bins=st.sampled_from([8, 64, 128]),
    category=st.sampled_from(["humanoid", "tetrapod"]),
    typed=st.booleans(),
)
def test_roundtrip_random_trees(scheme, seed, n, coarse, bins, category, typed):
    tok = get_tokenizer(scheme, bins=bins, typed_groups=typed)
    skeleton, labels = random_tree(seed, min(n, bins - 1), coarse, category)
    check_roundtrip(tok, skeleton, labels, category)


@pytest.mark.parametrize("scheme", sorted(SCHEMES))
def test_every_scheme_roundtrips_many_trees(scheme):
    # A fixed sweep on top of hypothesis: many trees, fine and coarse.
    tok = get_tokenizer(scheme)
    for seed in range(40):
        skeleton, labels = random_tree(seed, 1 + seed % 50, seed % 4 == 0, "humanoid")
        check_roundtrip(tok, skeleton, labels, None)


def small_humanoid() -> tuple[Skeleton, list[str]]:
    # (name, label, parent, bins): zyx child order differs from index order on purpose.
    rows = [
        ("hips", "pelvis", -1, (64, 60, 64)),
        ("spine", "spine", 0, (64, 70, 62)),
        ("head", "head", 1, (64, 90, 63)),
        ("leg_l", "upper_leg", 0, (70, 50, 64)),
        ("leg_r", "upper_leg", 0, (58, 50, 64)),
        ("skirt_front", "skirt", 0, (64, 55, 70)),
        ("skirt_back", "skirt", 0, (64, 55, 58)),
        ("hair_a", "hair", 2, (64, 95, 60)),
        ("hair_a1", "hair", 7, (64, 85, 56)),
        ("hair_b", "braid", 2, (60, 95, 60)),
        ("foot_l", "foot", 3, (70, 30, 66)),
        ("hair_a2", "hair", 7, (66, 85, 56)),
        ("backpack", "backpack", 1, (64, 72, 50)),
    ]
    skeleton = Skeleton(
        np.array([at_bins(*r[3]) for r in rows]), [r[2] for r in rows], [r[0] for r in rows]
    )
    return skeleton, [r[1] for r in rows]


# The hand-written expected semantic sequence (bins 128: PAD 128, BOS 129, EOS 130, GROUP 131).
EXPECTED_SEMANTIC = [
    129,
    131,  # main: DFS from the root; root's children zyx: spine (z62), leg_r (z64 y50 x58), leg_l (x70)
    64, 60, 64, 64, 60, 64,  # hips (root repeats its own xyz)
    64, 70, 62, 64, 60, 64,  # spine
    64, 90, 63, 64, 70, 62,  # head
    58, 50, 64, 64, 60, 64,  # leg_r
    70, 50, 64, 64, 60, 64,  # leg_l
    70, 30, 66, 70, 50, 64,  # foot_l
    131,  # hair: component roots hair_b (x60) before hair_a (x64), then hair_a's children
    60, 95, 60, 64, 90, 63,  # hair_b
    64, 95, 60, 64, 90, 63,  # hair_a
    64, 85, 56, 64, 95, 60,  # hair_a1 (x64)
    66, 85, 56, 64, 95, 60,  # hair_a2 (x66)
    131,  # cloth: skirt_back (z58) before skirt_front (z70)
    64, 55, 58, 64, 60, 64,
    64, 55, 70, 64, 60, 64,
    131,  # other
    64, 72, 50, 64, 70, 62,  # backpack
    130,
]  # fmt: skip


def test_semantic_order_on_hand_built_humanoid():
    skeleton, labels = small_humanoid()
    tok = get_tokenizer("semantic")
    assert tok.encode(skeleton, labels).tolist() == EXPECTED_SEMANTIC
    assert tok.order(skeleton, labels).tolist() == [0, 1, 2, 4, 3, 10, 9, 7, 8, 11, 6, 5, 12]
    typed = get_tokenizer("semantic", typed_groups=True).encode(skeleton, labels).tolist()
    assert [t for t in typed if t > 130] == [132, 133, 134, 135]  # main, hair, cloth, other
    res = get_tokenizer("semantic", typed_groups=True).decode(typed)
    assert res.ok and res.groups == ("main",) * 6 + ("hair",) * 4 + ("cloth",) * 2 + ("other",)


def test_baseline_orders_on_hand_built_humanoid():
    skeleton, labels = small_humanoid()
    nodfs = get_tokenizer("semantic-nodfs").order(skeleton, labels)
    assert nodfs.tolist() == [0, 1, 2, 3, 4, 10, 7, 8, 9, 11, 5, 6, 12]
    assert get_tokenizer("semantic-bfs").order(skeleton, labels).tolist() == [0, 1, 4, 3, 2, 10, 9, 7, 8, 11, 6, 5, 12]
    # Global DFS: root's children zyx: backpack is not a root child; skirt_back z58 first.
    assert get_tokenizer("dfs").order(skeleton).tolist() == [0, 6, 1, 12, 2, 9, 7, 8, 11, 4, 3, 10, 5]
    assert get_tokenizer("bfs").order(skeleton).tolist() == [0, 6, 1, 4, 3, 5, 12, 2, 10, 9, 7, 8, 11]
    bones = get_tokenizer("bones", add_special=False).encode(skeleton).reshape(-1, 6)
    assert bones[0].tolist() == [64, 60, 64, 64, 55, 58]  # parent xyz then child xyz, first DFS child
    assert len(bones) == 12
    pi = get_tokenizer("parent-index", add_special=False).encode(skeleton).reshape(-1, 4)
    assert pi[:, 3].tolist() == [0, 1, 1, 1, 1, 1, 3, 3, 5, 8, 8, 11, 11]


def test_labels_none_puts_everything_in_main():
    skeleton, _ = small_humanoid()
    sem = get_tokenizer("semantic").encode(skeleton).tolist()
    dfs = get_tokenizer("dfs").encode(skeleton).tolist()
    assert sem == [dfs[0], 131, *dfs[1:]]


def test_skeleton_labels_used_when_labels_omitted():
    skeleton, labels = small_humanoid()
    labelled = Skeleton(skeleton.joints, skeleton.parents, skeleton.names, labels)
    assert get_tokenizer("semantic").encode(labelled).tolist() == EXPECTED_SEMANTIC


def test_main_bone_prefix_and_continuation():
    skeleton, labels = small_humanoid()
    tok = get_tokenizer("semantic")
    full = tok.encode(skeleton, labels)
    prefix = tok.encode_prefix(skeleton, labels)
    assert prefix.tolist() == EXPECTED_SEMANTIC[: 2 + 6 * 6]
    # An animator's main bones alone (no labels) give the same prefix.
    main = [0, 1, 2, 3, 4, 10]
    remap = {k: i for i, k in enumerate(main)}
    main_parents = [-1] + [remap[int(skeleton.parents[k])] for k in main[1:]]
    main_only = Skeleton(skeleton.joints[main], main_parents, [skeleton.names[k] for k in main])
    assert tok.encode_prefix(main_only).tolist() == prefix.tolist()
    res = tok.continue_from_prefix(np.r_[prefix, tok.vocab.eos], full[len(prefix) :])
    assert res.ok and res.n_prefix == 6 and res.skeleton.n_joints == 13
    assert (res.seq_index < res.n_prefix).sum() == 6
    assert res.skeleton.parents.tolist() == tok.decode(full).skeleton.parents.tolist()
    with pytest.raises(MalformedSequenceError, match="whole joints"):
        tok.continue_from_prefix(prefix[:-1], full[len(prefix) - 1 :])
    with pytest.raises(TokenizationError, match="no groups"):
        get_tokenizer("dfs").encode_prefix(skeleton, labels)


def test_tetrapod_taxonomy_and_detection():
    skeleton, _ = small_humanoid()
    labels = ["pelvis", "spine", "head", "hind_upper_leg", "hind_upper_leg", "tail", "tail",
              "ear", "ear", "horn", "hind_foot", "ear", "wing"]  # fmt: skip
    tok = get_tokenizer("semantic", typed_groups=True)
    ids = tok.encode(skeleton, labels)  # detected: tetrapod (front/hind, ear only there)
    assert [t for t in ids.tolist() if t > 130] == [132, 136]  # main, auxiliary
    # tail is main for tetrapods but "other" for humanoids.
    assert tok.decode(ids).groups.count("main") == 8
    human = tok.encode(skeleton, ["spine"] * 5 + ["tail"] * 8, category="humanoid")
    assert [t for t in human.tolist() if t > 130] == [132, 135]


def test_malformed_sequences_raise_typed_errors():
    skeleton, labels = small_humanoid()
    tok = get_tokenizer("semantic")
    ids = tok.encode(skeleton, labels)
    with pytest.raises(MalformedSequenceError, match="not a multiple of 6"):
        tok.decode(np.r_[ids[:-2], ids[-1]])
    with pytest.raises(MalformedSequenceError, match="outside the vocabulary"):
        tok.decode(np.r_[ids[:5], 999, ids[6:]])
    with pytest.raises(MalformedSequenceError, match="PAD inside"):
        tok.decode(np.r_[ids[:8], tok.vocab.pad, ids[9:]])
    with pytest.raises(MalformedSequenceError, match="open with a GROUP"):
        tok.decode(ids[2:])
    with pytest.raises(MalformedSequenceError, match="no groups"):
        get_tokenizer("dfs").decode(ids)
    with pytest.raises(MalformedSequenceError, match="no joints"):
        get_tokenizer("dfs").decode([tok.vocab.bos, tok.vocab.eos])
    # Trailing PAD and junk after EOS: decoded, junk reported.
    assert tok.decode(np.r_[ids, [tok.vocab.pad] * 5]).ok
    assert "after EOS" in tok.decode(np.r_[ids, 5, 6]).warnings[0]


def test_unemitted_parent_and_cycles_are_reported():
    tok = get_tokenizer("dfs", add_special=False)
    root, a, b = [10, 10, 10], [20, 20, 20], [30, 30, 30]
    # Joint a names a parent voxel nobody holds: attached to the nearest earlier joint.
    res = tok.decode(root + root + a + [21, 21, 21])
    assert not res.ok and "no joint holds" in res.warnings[0]
    assert res.skeleton.parents.tolist() == [-1, 0]
    # a -> b -> a: a cycle, broken and reported; the result is still a valid tree.
    res = tok.decode(root + root + a + b + b + a)
    assert any("cycle" in w for w in res.warnings)
    assert res.skeleton.n_joints == 3 and sorted(res.skeleton.parents.tolist()) == [-1, 0, 1]
    # No root at all: joint 0 is taken and that is said.
    assert "taken as the root" in tok.decode(a + b + b + a).warnings[0]
    pi = get_tokenizer("parent-index", add_special=False)
    res = pi.decode([1, 1, 1, 0, 2, 2, 2, 9, 3, 3, 3, 0])
    assert len(res.warnings) == 2 and res.skeleton.parents.tolist() == [-1, 0, 1]


def test_collisions_are_reported_not_hidden():
    joints = np.array([at_bins(5, 5, 5), at_bins(9, 9, 9), at_bins(9, 9, 9), at_bins(12, 3, 4)])
    skeleton = Skeleton(joints, [-1, 0, 1, 2], list("abcd"))
    for scheme in sorted(SCHEMES):
        tok = get_tokenizer(scheme)
        assert tok.collisions(skeleton) == [(1, 2)]
        res = tok.decode(tok.encode(skeleton))
        assert res.collisions and not res.ok, scheme


def test_shared_parent_voxel_resolves_to_nearest_earlier_joint():
    tok = get_tokenizer("dfs", add_special=False)
    r, v, w, u = [10, 10, 10], [20, 20, 20], [30, 30, 30], [40, 40, 40]
    # A and B both sit in voxel v; D names v as its parent: B, the latest joint before D, is taken.
    res = tok.decode(r + r + v + r + w + v + v + r + u + v)
    assert res.skeleton.parents.tolist() == [-1, 0, 1, 0, 3]
    assert res.collisions == ((1, 3),) and any("shared by joints [1, 3]; took 3" in x for x in res.warnings)


def test_parent_index_cap_and_other_errors():
    n = 128
    skeleton = Skeleton(np.zeros((n, 3)), [-1, *list(range(n - 1))], [str(k) for k in range(n)])
    with pytest.raises(SequenceTooLongError, match="at most 127 joints; skeleton has 128"):
        get_tokenizer("parent-index").encode(skeleton)
    assert get_tokenizer("parent-index", bins=256).encode(skeleton).shape == (4 * n + 2,)
    with pytest.raises(TokenizationError, match="unknown tokenization scheme"):
        get_tokenizer("nope")
    with pytest.raises(TokenizationError, match="bad option"):
        get_tokenizer("semantic", colour=3)
    small, labels = small_humanoid()
    with pytest.raises(TokenizationError, match="unknown semantic label"):
        get_tokenizer("semantic").encode(small, ["pelvis"] * 12 + ["wingding"])
    with pytest.raises(TokenizationError, match="13 labels"):
        get_tokenizer("semantic").encode(Skeleton(np.zeros((2, 3)), [-1, 0], "ab"), labels)
    far = Skeleton(np.array([[0.0, 0, 0], [0.7, 0, 0]]), [-1, 0], "ab")
    with pytest.raises(TokenizationError, match="outside the quantization range"):
        get_tokenizer("dfs", clip=False).encode(far)
    assert get_tokenizer("dfs").encode(far).tolist()[7] == 127  # clipped into the last bin


def test_vocab_layout():
    v = get_tokenizer("semantic").vocab
    assert (v.pad, v.bos, v.eos, v.group, v.size) == (128, 129, 130, 131, 132)
    t = get_tokenizer("semantic", bins=256, typed_groups=True).vocab
    assert t.size == 256 + 4 + 5 and t.group_id("auxiliary") == 264 and t.group_name(261) == "hair"


@settings(max_examples=80, deadline=None)
@given(
    scheme=st.sampled_from(sorted(SCHEMES)),
    ids=st.lists(st.integers(0, 8 + 4 + 5 - 1), max_size=80),
    whole=st.booleans(),
)
def test_garbage_decodes_to_a_tree_or_a_typed_error(scheme, ids, whole):
    tok = get_tokenizer(scheme, bins=8, typed_groups=True)
    if whole:  # coordinates only, whole tuples: always a sentence of the scheme, decoding must guess
        coords = [t % 8 for t in ids][: len(ids) // tok.tuple_size * tok.tuple_size]
        ids = ([tok.vocab.group_id("main")] if tok.grouped else []) + coords
    try:
        res = tok.decode(ids)
    except MalformedSequenceError:
        assert not whole or not ids or len(ids) <= 1
        return
    n = res.skeleton.n_joints
    assert n >= 1 and res.skeleton.parents[0] == -1 and sorted(res.seq_index.tolist()) == list(range(n))


def test_roundtrip_on_synth_skeletons():
    synth = pytest.importorskip("rigbench.synth.assets")
    checked = 0
    for item in synth.generate(40, seed=3):
        asset = item.asset.normalized()
        for scheme in sorted(SCHEMES):
            tok = get_tokenizer(scheme)
            if scheme == "parent-index" and asset.skeleton.n_joints > tok.max_joints:
                continue
            check_roundtrip(tok, asset.skeleton, list(asset.skeleton.labels), asset.category)
            checked += 1
    assert checked > 200


def test_joints_outside_the_mesh_box_round_trip_within_the_margin():
    # An end joint 3% above the mesh box (a head-top, an IK target): inside the margin, so it is not clipped.
    sk = Skeleton(np.array([[0.0, 0.0, 0.0], [0.0, 0.3, 0.1], [-0.2, 0.53, -0.54]]), [-1, 0, 1], "abc")
    for scheme in ("dfs", "bfs", "semantic"):
        tok = get_tokenizer(scheme, bins=128)
        labels = ["pelvis", "spine", "head"]
        res = tok.decode(tok.encode(sk, labels, category="humanoid"))
        m = tok.order(sk, labels, category="humanoid")[res.seq_index]
        assert res.ok and np.abs(res.skeleton.joints - sk.joints[m]).max() <= HALF / 128 + 1e-12, scheme
    # Beyond the margin it is clipped to the edge bin (or refused with clip=False).
    assert quantize(np.array([[0.0, 0.7, -0.7]]), 128).tolist() == [[64, 127, 0]]
    assert abs(dequantize(np.array([127]), 128)[0] - (HALF - HALF / 128)) < 1e-12
