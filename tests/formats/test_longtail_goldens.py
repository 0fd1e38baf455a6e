"""The long-tail samples (corpus ``longtail/``) against their independent goldens.

Every ``ok`` golden must match (tests/formats/goldens_util.compare). One test
per file, so a failure names it; formats whose reader is not in this tree
yet are skipped by ``READERS`` (each reader adds its format when it lands).
"""

from __future__ import annotations

import pytest

from rigbench.formats.reading import loaders
from tests.formats.goldens_util import load_and_compare, longtail_goldens

OK = [g for g in longtail_goldens() if g["ok"]]
# golden "format" -> a suffix its loader must be registered for
READERS = {"gltf": ".glb", "blend": ".blend", "pmx": ".pmx", "dae": ".dae"}


@pytest.mark.parametrize("golden", OK, ids=[g["corpus_path"].rsplit("/", 1)[-1] for g in OK])
def test_longtail_golden(corpus, golden):
    suffix = READERS.get(golden["format"])
    if suffix not in loaders():
        pytest.skip(f"no {golden['format']} reader in this tree")
    problems = load_and_compare(golden)
    assert not problems, f"{golden['corpus_path']}: {'; '.join(problems)}"


def test_longtail_goldens_present(corpus):
    assert {g["format"] for g in OK} >= {"gltf"}
    assert sum(g["format"] == "gltf" for g in OK) == 3
