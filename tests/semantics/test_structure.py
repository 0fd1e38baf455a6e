"""The shared tree tools of ``tokenization.structure``: fast forms equal to the plain ones, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from rigbench.semantics.tree import Tree, _asymmetry, longest_path, norms


def _random_tree(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    parents = np.array([-1] + [int(rng.integers(0, k)) for k in range(1, n)], np.int32)
    return rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-3, 3), parents


def test_norms_are_the_floats_of_np_linalg_norm_per_row():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(20000, 3)) * 10.0 ** rng.uniform(-4, 4, size=(20000, 1))
    want = np.array([np.linalg.norm(r) for r in x])
    assert norms(x).tobytes() == want.tobytes()
    assert norms(x[::2]).tobytes() == want[::2].tobytes()  # a strided view too
    assert norms(np.zeros((0, 3))).shape == (0,)


def test_tree_extents_subtrees_and_farthest():
    rng = np.random.default_rng(1)
    joints, parents = _random_tree(rng, 40)
    tree = Tree(joints, parents)
    for k in range(40):
        sub = tree.subtree(k)
        inside = [j for j in range(40) if k in tree.chain_to(0, j)]
        assert sorted(sub) == inside and sub[0] == k and tree.size[k] == len(sub)
        assert tree.min_y[k] == joints[sub, 1].min() and tree.max_y[k] == joints[sub, 1].max()
        want = max(sub, key=lambda j: (float(np.linalg.norm(joints[j] - joints[0])), -j))
        assert tree.farthest(sub, joints[0]) == want
    same = np.zeros((3, 3))  # ties go to the lowest index, as the key (distance, -j) says
    assert Tree(same, np.array([-1, 0, 0])).farthest([2, 1, 0], np.ones(3)) == 0


def _longest_path_reference(tree: Tree, allowed: np.ndarray, weight: np.ndarray) -> list[int]:
    """The one-norm-per-step form the fast path replaced."""
    n = len(tree.parents)
    adj: list[list[int]] = [[] for _ in range(n)]
    for k in range(1, n):
        q = int(tree.parents[k])
        if allowed[k] and allowed[q]:
            adj[k].append(q)
            adj[q].append(k)

    def far(src: int) -> tuple[int, dict[int, int]]:
        dist, prev, stack = {src: 0.0}, {src: -1}, [src]
        while stack:
            u = stack.pop()
            for v in adj[u]:
                if v not in dist:
                    dist[v] = dist[u] + float(np.linalg.norm((tree.p[u] - tree.p[v]) * weight))
                    prev[v] = u
                    stack.append(v)
        return max(dist, key=lambda k: (dist[k], -k)), prev

    a, _ = far(next(k for k in range(n) if allowed[k]))
    b, prev = far(a)
    path = [b]
    while prev[path[-1]] != -1:
        path.append(prev[path[-1]])
    return path


@pytest.mark.parametrize("seed", range(6))
def test_longest_path_matches_the_reference(seed):
    rng = np.random.default_rng(seed)
    joints, parents = _random_tree(rng, int(rng.integers(2, 120)))
    if seed % 2:
        joints = np.round(joints)  # many equal lengths: the ties must break the same way
    tree = Tree(joints, parents)
    allowed = rng.random(len(parents)) < 0.8
    allowed[0] = True
    weight = np.array([1.0, 0.5, 0.0])
    assert longest_path(tree, allowed, weight) == _longest_path_reference(tree, allowed, weight)


def test_asymmetry_brute_force_equals_the_kd_tree():
    rng = np.random.default_rng(2)
    for n in (1, 2, 7, 150, 200, 260):
        joints = rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-3, 3)
        for axis in (0, 2):
            mirrored = joints.copy()
            mirrored[:, axis] = 2 * np.median(joints[:, axis]) - mirrored[:, axis]
            assert _asymmetry(joints, axis) == float(cKDTree(joints).query(mirrored)[0].mean())


def test_median_is_numpys_bit_for_bit():
    # tree.median replaces np.median in the symmetry and lateral-axis rules: every tie those rules
    # break depends on its floats, so odd and even counts, infinities, NaN and -0.0 must all match.
    from rigbench.semantics.tree import median

    rng = np.random.default_rng(7)
    for n in range(1, 80):
        for _ in range(8):
            x = rng.normal(size=n) * 10.0 ** rng.uniform(-6, 6)
            if rng.random() < 0.2:
                x[rng.integers(n)] = rng.choice([np.inf, -np.inf, -0.0])
            if rng.random() < 0.05:
                x[rng.integers(n)] = np.nan
            want, got = np.median(x), median(x)
            assert (np.isnan(want) and np.isnan(got)) or (want == got and np.signbit(want) == np.signbit(got))
    assert median(np.array([3.0, 1.0])) == 2.0 and median(np.array([5.0, 1.0, 2.0])) == 2.0
    assert not np.signbit(median(np.array([-0.0]))) and not np.signbit(median(np.array([-0.0, -0.0])))
