"""Hand-labelled corpus assets through curation's per-file step (shared by the test and bench/bench_categories.py)."""

from __future__ import annotations

import csv
import hashlib
from collections import Counter
from pathlib import Path

from rigbench.curation.work import FileTask, WorkConfig, process_file


def infer_all(corpus: Path, labels: Path, names: bool = True) -> list[tuple[str, str, str, float, list[str]]]:
    """(path, hand label, inferred, confidence, signals) per labelled asset, as curation infers them."""
    rows = list(csv.DictReader(labels.open(encoding="utf-8")))
    out = []
    for row in rows:
        path = corpus / row["path"]
        fmt = {".glb": "gltf", ".gltf": "gltf", ".fbx": "fbx", ".usda": "usd", ".usdz": "usd", ".usd": "usd",
               ".usdc": "usd"}[path.suffix.lower()]
        rel = row["path"] if names else f"asset{path.suffix}"
        task = FileTask(rel, str(path), fmt, hashlib.sha256(path.read_bytes()).hexdigest())
        r = process_file(task, WorkConfig(points=64))
        assert r.category is not None, (row["path"], r.reason, r.detail)
        signals = getattr(r, "category_signals", None) or []  # (older versions have none)
        out.append((row["path"], row["category"], r.category, r.category_confidence or 0.0, signals))
    return out


def per_category(results) -> dict[str, tuple[int, int]]:
    """true category -> (right, assets)."""
    right, total = Counter(), Counter()
    for _, truth, got, _, _ in results:
        total[truth] += 1
        right[truth] += got == truth
    return {c: (right[c], total[c]) for c in sorted(total, key=lambda c: (-total[c], c))}
