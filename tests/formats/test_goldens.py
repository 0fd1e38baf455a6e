"""Every loader against the independent goldens of the shared corpus.

A file passes when the loaded skeleton names >= 95% of the golden joints,
every matched joint is within 1e-3 x the golden mesh bbox's longest side,
and each matched joint's nearest matched ancestor is the golden parent.
At least 95% of the files of each format must pass, and every Quaternius
and Khronos file.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import pytest

import rigbench
from tests.conftest import CORPUS, goldens

OK = [g for g in goldens() if g["ok"]]


def compare(asset: rigbench.RiggedAsset, golden: dict) -> list[str]:
    """Problems with ``asset`` against ``golden``; empty when it matches."""
    sk = asset.skeleton
    index = {}
    for k, name in enumerate(sk.names):
        index.setdefault(name, k)
    gj = golden["joints"]
    matched = [n for n in gj if n in index]
    problems = []
    if len(matched) < 0.95 * len(gj):
        missing = [n for n in gj if n not in index][:5]
        problems.append(f"names cover {len(matched)}/{len(gj)} golden joints (missing e.g. {missing})")
    lo, hi = np.asarray(golden["mesh_bbox"][0]), np.asarray(golden["mesh_bbox"][1])
    extent = float((hi - lo).max())
    if matched:
        ours = sk.joints[[index[n] for n in matched]]
        theirs = np.asarray([gj[n] for n in matched])
        err = np.linalg.norm(ours - theirs, axis=1)
        worst = int(err.argmax())
        if err[worst] > 1e-3 * extent:
            problems.append(
                f"max joint error {err[worst]:.4g} m at {matched[worst]!r} "
                f"(limit {1e-3 * extent:.3g}; ours {ours[worst].round(4).tolist()}, "
                f"golden {theirs[worst].round(4).tolist()})"
            )
    golden_names = set(gj)
    bad_parents = []
    for name in matched:
        k = sk.parents[index[name]]
        while k >= 0 and sk.names[k] not in golden_names:
            k = sk.parents[k]
        ours_parent = None if k < 0 else sk.names[k]
        if ours_parent != golden["parents"].get(name):
            bad_parents.append((name, ours_parent, golden["parents"].get(name)))
    if bad_parents:
        problems.append(f"{len(bad_parents)} parents differ, e.g. (joint, ours, golden) {bad_parents[:3]}")
    return problems


def run_format(fmt: str) -> tuple[int, dict[str, list[str]]]:
    failures: dict[str, list[str]] = {}
    cases = [g for g in OK if g["format"] == fmt]
    for g in cases:
        try:
            assets = rigbench.load(CORPUS / g["corpus_path"])
            problems = compare(assets[0], g)
        except rigbench.RigbenchError as err:
            problems = [f"load failed: {err}"]
        if problems:
            failures[g["corpus_path"]] = problems
    return len(cases), failures


@pytest.mark.parametrize("fmt", ["fbx", "gltf", "usd"])
def test_goldens_per_format(corpus, fmt):
    n, failures = run_format(fmt)
    assert n > 0
    for path, problems in failures.items():
        print(f"FAIL {path}: {'; '.join(problems)}")
    must = [p for p in failures if p.startswith(("quaternius", "khronos"))]
    assert not must, f"Quaternius/Khronos files must all pass: {must}"
    assert (n - len(failures)) >= 0.95 * n, f"{len(failures)}/{n} {fmt} files fail: {sorted(failures)}"


def test_goldens_cover_all_formats(corpus):
    by_fmt = defaultdict(int)
    for g in OK:
        by_fmt[g["format"]] += 1
    assert set(by_fmt) == {"fbx", "gltf", "usd"}
