"""Semantic groups and joint orderings."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigbench.errors import TokenizationError
from rigbench.tokenization.orders import joint_groups, joint_order, resolve_taxonomy, taxonomy_groups


def test_taxonomy_detection():
    assert resolve_taxonomy(["spine", "upper_arm", "hair"]) == "humanoid"
    assert resolve_taxonomy(["spine", "front_foot", "ear"]) == "tetrapod"
    assert resolve_taxonomy(["main", "auxiliary"]) == "tetrapod"
    assert resolve_taxonomy(["spine", "tail"]) == "humanoid"  # both fit: humanoid, as documented
    assert resolve_taxonomy(["spine"], category="bird") == "tetrapod"
    assert resolve_taxonomy(None) == "humanoid"
    with pytest.raises(TokenizationError, match="unknown semantic label"):
        resolve_taxonomy(["upper_arm", "ear"])  # one from each: no taxonomy knows both
    assert taxonomy_groups("humanoid") == ("main", "hair", "cloth", "other")
    assert taxonomy_groups("tetrapod") == ("main", "auxiliary")


def test_joint_groups_classes_groups_and_forced_root():
    groups, name = joint_groups(["hair", "spine", "cloth", "backpack", "skirt"], 5)
    assert name == "humanoid" and groups.tolist() == [0, 0, 2, 3, 2]  # root forced into main
    groups, name = joint_groups(["root", "tail", "wing"], 3, category="tetrapod")
    assert groups.tolist() == [0, 0, 1]
    with pytest.raises(TokenizationError, match="not a class or group of the tetrapod"):
        joint_groups(["root", "skirt"], 2, category="tetrapod")
    assert joint_groups(None, 4)[0].tolist() == [0, 0, 0, 0]


def test_components_ordered_zyx_and_group_order():
    # 0 root; 1, 2 hair strands hanging off the root; 3 child of 1; 4 cloth; 5 main.
    parents = np.array([-1, 0, 0, 1, 0, 0])
    q = np.array([[5, 5, 5], [5, 5, 9], [5, 5, 2], [1, 1, 1], [0, 0, 0], [9, 9, 9]])
    groups = np.array([0, 1, 1, 1, 2, 0])
    assert joint_order(q, parents, groups, "dfs").tolist() == [0, 5, 2, 1, 3, 4]
    assert joint_order(q, parents, groups, "bfs").tolist() == [0, 5, 2, 1, 3, 4]
    assert joint_order(q, parents, groups, "index").tolist() == [0, 5, 1, 2, 3, 4]
    # Without groups: root's children zyx: 4 (z0), 2 (z2), 1 (z9, y5), 5 (z9, y9).
    assert joint_order(q, parents, None, "dfs").tolist() == [0, 4, 2, 1, 3, 5]
    with pytest.raises(TokenizationError, match="within-group order"):
        joint_order(q, parents, groups, "sideways")


def test_ties_broken_by_index():
    parents = np.array([-1, 0, 0, 0])
    q = np.zeros((4, 3), dtype=np.int64)
    assert joint_order(q, parents, None, "dfs").tolist() == [0, 1, 2, 3]


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 60), within=st.sampled_from(["dfs", "bfs", "index"]))
def test_orders_are_group_sorted_permutations_with_parents_first(seed, n, within):
    rng = np.random.default_rng(seed)
    parents = np.array([-1] + [int(rng.integers(0, k)) for k in range(1, n)])
    q = rng.integers(0, 8, (n, 3))
    groups = rng.integers(0, 4, n)
    groups[0] = 0
    order = joint_order(q, parents, groups, within)
    assert sorted(order.tolist()) == list(range(n)) and order[0] == 0
    assert (np.diff(groups[order]) >= 0).all()
    pos = np.empty(n, dtype=np.int64)
    pos[order] = np.arange(n)
    same = (parents >= 0) & (groups[np.maximum(parents, 0)] == groups)
    assert (pos[parents[same]] < pos[same]).all()  # in-group parents come first
    if within == "dfs":
        # Preorder: each in-group subtree is one contiguous run after its root.
        for k in range(n):
            sub = [k]
            for j in range(k + 1, n):
                if same[j] and parents[j] in sub:
                    sub.append(j)
            run = sorted(pos[sub].tolist())
            assert run == list(range(pos[k], pos[k] + len(sub)))
