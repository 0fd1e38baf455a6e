"""Controlled rounding: exact quotas at every stratified level (global, category, category x joint bin)."""

from collections import Counter

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import ks_2samp

from rigbench.split.assign import SplitConfig, apportion, apportion_nested, assign_splits, parse_amount
from tests.split.split_synth import synth_assets


def _split(cols, test):
    config = SplitConfig(test=parse_amount(test, "--test"), stratify=True)
    return assign_splits(cols["asset_id"], cols["category"], cols["n_joints"], cols["group_id"], config,
                         fmt=cols["format"])


def _worst(labels, split, n_test):
    """Largest |test count - exact proportional share| over the values of ``labels``."""
    n = len(split)
    return max(abs(np.count_nonzero((labels == v) & (split == "test")) - n_test * np.count_nonzero(labels == v) / n)
               for v in set(labels.tolist()))


@pytest.mark.parametrize("n, test", [(600, "0.2"), (2000, "0.1"), (82_633, "1491")])
def test_every_category_and_stratum_within_one(n, test):
    cols = synth_assets(n, seed=0)
    r = _split(cols, test)
    n_test = r.targets["test"]
    assert np.count_nonzero(r.split == "test") == n_test == (1491 if test == "1491" else round(n * float(test)))
    assert _worst(cols["category"], r.split, n_test) < 1
    # Strata as the split defines them: a group straddling a bin edge counts in its home stratum.
    assert _worst(r.stratum, r.split, n_test) < 1
    for stratum, quota in r.quotas.items():
        assert r.counts[stratum]["test"] == quota["test"], stratum
    nj = cols["n_joints"]
    assert ks_2samp(nj[r.split == "train"], nj[r.split == "test"]).statistic <= 0.05


def test_600_of_singletons_matches_the_joint_distribution():
    # Without near-duplicate groups (the hard part at this size: a group of 5 is 4% of the test set).
    cols = synth_assets(600, seed=0)
    cols["group_id"] = cols["asset_id"].copy()
    r = _split(cols, "0.2")
    nj = cols["n_joints"]
    assert ks_2samp(nj[r.split == "train"], nj[r.split == "test"]).statistic <= 0.05
    assert _worst(cols["category"], r.split, 120) < 1


def test_category_quota_no_longer_drifts_with_the_bins():
    # Category a: three bins of 0.6 of an asset each (1.8); b: three of 0.4 (1.2). Rounding the strata
    # alone gives a all 3 units (1.2 off) and b none; nested rounding gives 2 and 1.
    sizes = {"a/x": 3, "a/y": 3, "a/z": 3, "b/x": 2, "b/y": 2, "b/z": 2}
    parent = {k: k.split("/")[0] for k in sizes}
    flat = apportion(3, sizes)
    nested = apportion_nested(3, sizes, parent)
    assert sum(nested.values()) == 3
    assert nested["a/x"] + nested["a/y"] + nested["a/z"] == 2  # ideal 1.8
    assert nested["b/x"] + nested["b/y"] + nested["b/z"] == 1  # ideal 1.2
    assert sum(flat[k] for k in ("a/x", "a/y", "a/z")) == 3  # the old flat rounding


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.tuples(st.sampled_from("abcde"), st.sampled_from("xyz")), st.integers(0, 40),
                       min_size=1, max_size=15), st.integers(0, 200))
def test_apportion_nested_rounds_every_level(cells, total):
    sizes = {f"{c}/{b}": n for (c, b), n in cells.items()}
    n_all = sum(sizes.values())
    total = min(total, n_all)
    parent = {k: k.split("/")[0] for k in sizes}
    got = apportion_nested(total, sizes, parent)
    assert sum(got.values()) == total
    if n_all == 0:
        return
    for k, n in sizes.items():
        assert abs(got[k] - total * n / n_all) < 1
    for c in set(parent.values()):
        ks = [k for k in sizes if parent[k] == c]
        assert abs(sum(got[k] for k in ks) - total * sum(sizes[k] for k in ks) / n_all) < 1
    assert got == apportion_nested(total, dict(reversed(list(sizes.items()))), parent)  # order-free


def test_stable_under_growth_with_nested_quotas():
    cols = synth_assets(600, seed=3)
    first = _split(cols, "0.2")
    grown = synth_assets(200, seed=4, start=600)
    both = {k: np.concatenate([cols[k], grown[k]]) for k in cols}
    config = SplitConfig(test=parse_amount("0.2", "--test"), stratify=True)
    second = assign_splits(both["asset_id"], both["category"], both["n_joints"], both["group_id"], config,
                           fmt=both["format"], previous=dict(zip(cols["asset_id"], first.split)))
    assert (second.split[:600] == first.split).all()
    assert Counter(second.split.tolist())["test"] >= Counter(first.split.tolist())["test"]
