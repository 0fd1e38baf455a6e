from collections import defaultdict

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import ks_2samp

from rigbench.errors import SplitError
from rigbench.split.assign import (
    Amount,
    SplitConfig,
    apportion,
    assign_splits,
    bin_labels,
    joint_bins,
    parse_amount,
    parse_bins,
    parse_by,
)
from tests.split.split_synth import CATEGORIES, synth_assets


def _split(cols, config, previous=None):
    return assign_splits(cols["asset_id"], cols["category"], cols["n_joints"], cols["group_id"], config,
                         fmt=cols["format"], previous=previous)


def _groups_straddling(group_id, split) -> int:
    seen = defaultdict(set)
    for g, s in zip(group_id, split):
        seen[g].add(s)
    return sum(len(v) > 1 for v in seen.values())


@pytest.fixture(scope="module")
def cols():
    return synth_assets(2000, seed=0)


@pytest.mark.parametrize("test, val", [("0.1", "0"), ("0.1", "0.05"), ("300", "100")])
def test_acceptance_stratified_2000(cols, test, val):
    config = SplitConfig(test=parse_amount(test, "--test"), val=parse_amount(val, "--val", allow_zero=True),
                         stratify=True)
    r = _split(cols, config)
    split, cat, nj = r.split, cols["category"], cols["n_joints"]
    n_test = int(np.count_nonzero(split == "test"))
    assert n_test == r.targets["test"] == (300 if test == "300" else 200)
    assert int(np.count_nonzero(split == "val")) == r.targets["val"]
    # Every stratum within 1 of its largest-remainder quota ...
    for stratum, quota in r.quotas.items():
        assert abs(r.counts[stratum]["test"] - quota["test"]) <= 1, stratum
        assert abs(r.counts[stratum]["val"] - quota["val"]) <= 1, stratum
    # ... and every unpooled natural stratum within 1 of its exact proportional share.
    for stratum in set(r.natural.tolist()) - set(r.pooled):
        members = r.natural == stratum
        ideal = n_test * np.count_nonzero(members) / len(split)
        assert abs(np.count_nonzero(members & (split == "test")) - ideal) <= 1, stratum
    gap = max(abs(np.mean(cat[split == "train"] == c) - np.mean(cat[split == "test"] == c)) for c in CATEGORIES)
    assert gap <= 0.01
    assert ks_2samp(nj[split == "train"], nj[split == "test"]).statistic <= 0.05
    assert _groups_straddling(cols["group_id"], split) == 0
    # Asset 0's group straddles the 50-joint edge: all of it is drawn in its home stratum.
    assert r.natural[0] != r.natural[1] and r.stratum[0] == r.stratum[1] == r.natural[0]


def test_groups_are_drawn_fairly(cols):
    """Assets of near-duplicate groups reach test at about the overall rate, not never."""
    r = _split(cols, SplitConfig(stratify=True))
    sizes = defaultdict(int)
    for g in cols["group_id"]:
        sizes[g] += 1
    in_group = np.array([sizes[g] > 1 for g in cols["group_id"]])
    assert 300 < in_group.sum() < 900
    rate = np.mean(r.split[in_group] == "test")
    assert 0.04 < rate < 0.16


def test_deterministic_and_seeded(cols):
    config = SplitConfig(stratify=True, seed=3)
    a, b = _split(cols, config), _split(cols, config)
    assert a.split.tolist() == b.split.tolist()
    c = _split(cols, SplitConfig(stratify=True, seed=4))
    changed = np.mean(a.split != c.split)
    assert 0.05 < changed < 0.4


def test_stable_when_the_dataset_grows(cols):
    config = SplitConfig(test=Amount(fraction=0.1), val=Amount(fraction=0.05), stratify=True)
    first = _split(cols, config)
    extra = synth_assets(200, seed=1, start=2000)
    # Two of the new assets are near-duplicates of old test and train assets.
    old_test, old_train = (int(np.flatnonzero(first.split == s)[0]) for s in ("test", "train"))
    extra["group_id"][0], extra["group_id"][1] = cols["group_id"][old_test], cols["group_id"][old_train]
    grown = {k: np.concatenate([cols[k], extra[k]]) for k in cols}
    previous = dict(zip(cols["asset_id"], first.split))
    second = _split(grown, config, previous=previous)
    assert np.array_equal(second.split[:2000], first.split)  # 0 old assets move
    assert second.split[2000] == "test" and second.split[2001] == "train"
    assert (second.kept, second.joined, second.placed) == (2000, 2, 198)
    drift = second.drift()
    assert second.targets["test"] == 220 and abs(drift["test"]) <= 3 and abs(drift["val"]) <= 3
    assert _groups_straddling(grown["group_id"], second.split) == 0
    # Removing assets is reported, never an error.
    third = _split(cols, config, previous=dict(zip(grown["asset_id"], second.split)))
    assert third.removed == 200 and np.array_equal(third.split, first.split)


def test_previous_conflicts_keep_old_assets_and_are_reported():
    ids = np.array([f"a{i}" for i in range(40)], dtype=object)
    cols = {"asset_id": ids, "category": np.array(["humanoid"] * 40, dtype=object),
            "n_joints": np.full(40, 20), "group_id": ids.copy(), "format": np.array(["fbx"] * 40, dtype=object)}
    cols["group_id"][:3] = "g"
    previous = {f"a{i}": "train" for i in range(3, 40)} | {"a0": "test", "a1": "train"}
    r = _split(cols, SplitConfig(test=Amount(count=4), stratify=True), previous=previous)
    assert r.conflicts == ("g",)
    assert r.split[0] == "test" and r.split[1] == "train"
    assert r.split[2] == "train"  # the new member joins the majority; a tie prefers train


def test_group_larger_than_quota_goes_to_train():
    ids = np.array([f"a{i:02d}" for i in range(30)], dtype=object)
    group = ids.copy()
    group[:20] = "big"
    cols = {"asset_id": ids, "category": np.array(["bird"] * 30, dtype=object), "n_joints": np.full(30, 30),
            "group_id": group, "format": np.array(["fbx"] * 30, dtype=object)}
    r = _split(cols, SplitConfig(test=Amount(count=3), stratify=True))
    assert set(r.split[:20]) == {"train"}
    assert np.count_nonzero(r.split == "test") == 3
    everything = dict(cols, group_id=np.array(["one"] * 30, dtype=object))
    with pytest.raises(SplitError, match="larger than the test quota"):
        _split(everything, SplitConfig(test=Amount(count=3), stratify=True))


def test_small_strata_are_pooled_and_counts_stay_exact(cols):
    small = {k: v.copy() for k, v in cols.items()}
    small["category"][small["category"] == "aquatic"] = "other"
    counts = defaultdict(int)
    for g in small["group_id"]:
        counts[g] += 1
    singles = [i for i, g in enumerate(small["group_id"]) if counts[g] == 1][:3]
    small["category"][singles] = "aquatic"  # 3 aquatic assets: ideal test share 0.3 each stratum
    small["n_joints"][singles] = [10, 20, 200]
    r = _split(small, SplitConfig(stratify=True))
    assert r.pooled == {"aquatic/5-49": "*", "aquatic/150+": "*"}  # aquatic/* (3) is still small: global pool
    assert set(r.stratum[singles]) == {"*"}
    assert np.count_nonzero(r.split == "test") == 200
    assert sum(q["test"] for q in r.quotas.values()) == 200
    # 3 * 200 / 2000 = 0.3: a rounding (down or up) of the pool's share; categories are rounded first, and the
    # pool's 0.3 remainder is larger than what the categories left, so here it earns the unit.
    assert r.quotas["*"]["test"] in (0, 1)
    assert np.count_nonzero((small["category"] == "aquatic") & (r.split == "test")) == r.quotas["*"]["test"]
    # With a larger test share the pool earns a test asset: no category is shut out.
    r = _split(small, SplitConfig(test=Amount(fraction=0.4), stratify=True))
    # Each aquatic stratum is still small (2 * 800 / 2000 < 1), their category pool is not (1.2).
    assert r.pooled == {"aquatic/5-49": "aquatic/*", "aquatic/150+": "aquatic/*"}
    assert r.quotas["aquatic/*"]["test"] in (1, 2)
    assert np.count_nonzero((small["category"] == "aquatic") & (r.split == "test")) == r.quotas["aquatic/*"]["test"]


def test_random_split_is_group_aware(cols):
    r = _split(cols, SplitConfig(test=Amount(fraction=0.2), stratify=False))
    assert set(r.stratum.tolist()) == {"all"} and not r.pooled
    assert np.count_nonzero(r.split == "test") == 400
    assert _groups_straddling(cols["group_id"], r.split) == 0
    s = _split(cols, SplitConfig(test=Amount(fraction=0.2), stratify=True))
    assert np.mean(r.split != s.split) > 0.1


def test_size_errors(cols):
    with pytest.raises(SplitError, match="more test assets than the 2000"):
        _split(cols, SplitConfig(test=Amount(count=5000)))
    with pytest.raises(SplitError, match="leave no assets for train"):
        _split(cols, SplitConfig(test=Amount(count=1500), val=Amount(count=500)))


def test_apportion_is_exact_largest_remainder():
    assert apportion(7, {"a": 1, "b": 1, "c": 1}) == {"a": 3, "b": 2, "c": 2}  # ties by name
    assert apportion(10, {"x": 55, "y": 30, "z": 15}) == {"x": 6, "y": 3, "z": 1}  # 5.5, 3.0, 1.5
    assert apportion(5, {"a": 0, "b": 4}) == {"a": 0, "b": 5}


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(0, 500), min_size=1, max_size=25), st.integers(0, 2000))
def test_apportion_properties(sizes, total):
    named = {f"s{i:02d}": n for i, n in enumerate(sizes)}
    got = apportion(total, named)
    if sum(sizes) == 0:
        assert set(got.values()) == {0}
        return
    assert sum(got.values()) == total
    for k, n in named.items():
        assert abs(got[k] - total * n / sum(sizes)) < 1


@pytest.mark.parametrize("text, expected", [("0.1", Amount(fraction=0.1)), ("200", Amount(count=200)),
                                            ("1e-2", Amount(fraction=0.01))])
def test_parse_amount(text, expected):
    assert parse_amount(text, "--test") == expected


@pytest.mark.parametrize("text, needle", [("1.5", "must lie in (0, 1)"), ("0", "cannot be empty"),
                                          ("-0.1", "must lie in (0, 1)"), ("1.0", "must lie in (0, 1)"),
                                          ("nan", "must lie in (0, 1)"), ("ten", "expected a fraction")])
def test_parse_amount_rejects(text, needle):
    with pytest.raises(SplitError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        parse_amount(text, "--test")


def test_amount_resolve_rounds_half_up_and_never_to_zero():
    assert Amount(fraction=0.1).resolve(2005) == 201  # 200.5
    assert Amount(fraction=0.01).resolve(20) == 1  # 0.2 -> at least one
    assert Amount(count=0).resolve(100) == 0


def test_bins_and_by():
    assert parse_bins("5,50,150") == (5, 50, 150)
    assert bin_labels((5, 50, 150)) == ("<5", "5-49", "50-149", "150+")
    assert joint_bins(np.array([4, 5, 49, 50, 149, 150, 900]), (5, 50, 150)).tolist() == [0, 1, 1, 2, 2, 3, 3]
    assert parse_by("category,bin") == ("category", "bin")
    for bad in ("50,5", "0,10", "a,b"):
        with pytest.raises(SplitError, match="--bins"):
            parse_bins(bad)
    for bad in ("category,colour", "", "bin,bin"):
        with pytest.raises(SplitError, match="--by"):
            parse_by(bad)
