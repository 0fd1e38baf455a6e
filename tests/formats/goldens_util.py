"""Matching a loaded asset against an independent golden record (shared by the goldens tests).

A file passes when the loaded skeleton names >= 95% of the golden joints,
every matched joint is within 1e-3 x the golden mesh bbox's longest side,
and each matched joint's nearest matched ancestor is the golden parent.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

import rigbench
from tests.conftest import CORPUS

__all__ = ["compare", "load_and_compare", "longtail_goldens"]


def longtail_goldens() -> list[dict]:
    """Records of the corpus's ``longtail/goldens.jsonl`` (empty when the corpus is absent)."""
    path = CORPUS / "longtail" / "goldens.jsonl"
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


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


def load_and_compare(golden: dict, root: Path = CORPUS) -> list[str]:
    """Load ``root / golden['corpus_path']`` and compare its first asset; a load error is one problem."""
    try:
        assets = rigbench.load(root / golden["corpus_path"])
        return compare(assets[0], golden)
    except rigbench.RigbenchError as err:
        return [f"load failed: {err}"]
