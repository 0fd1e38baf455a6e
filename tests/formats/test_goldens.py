"""Every loader against the independent goldens of the shared corpus.

A file passes when the loaded skeleton names >= 95% of the golden joints,
every matched joint is within 1e-3 x the golden mesh bbox's longest side,
and each matched joint's nearest matched ancestor is the golden parent.
At least 95% of the files of each format must pass, and every Quaternius
and Khronos file.
"""

from __future__ import annotations

from collections import defaultdict

import pytest

from tests.conftest import goldens
from tests.formats.goldens_util import load_and_compare

OK = [g for g in goldens() if g["ok"]]


def run_format(fmt: str) -> tuple[int, dict[str, list[str]]]:
    failures: dict[str, list[str]] = {}
    cases = [g for g in OK if g["format"] == fmt]
    for g in cases:
        problems = load_and_compare(g)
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
