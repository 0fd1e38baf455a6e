"""The long-tail samples (corpus ``longtail/``) against their independent goldens.

Every ``ok`` golden must match (tests/formats/goldens_util.compare). One test
per file, so a failure names it; formats whose reader is not in this tree
yet are skipped by ``READERS`` (each reader adds its format when it lands).
For the .blend, MMD and COLLADA readers the mesh must also sit in the
golden's frame, and the hard ``ok: false`` cases must be rejected with a
one-line reason or load to a flagged asset.
"""

from __future__ import annotations

import numpy as np
import pytest

import rigbench
from rigbench.errors import LoadError
from rigbench.formats.reading import loaders
from tests.conftest import CORPUS
from tests.formats.goldens_util import load_and_compare, longtail_goldens

OK = [g for g in longtail_goldens() if g["ok"]]
# golden "format" -> a suffix its loader must be registered for
READERS = {"gltf": ".glb", "blend": ".blend", "pmx": ".pmx", "dae": ".dae"}
OWN_FRAME = [g for g in OK if g["format"] in ("blend", "pmx", "dae")]


@pytest.mark.parametrize("golden", OK, ids=[g["corpus_path"].rsplit("/", 1)[-1] for g in OK])
def test_longtail_golden(corpus, golden):
    suffix = READERS.get(golden["format"])
    if suffix not in loaders():
        pytest.skip(f"no {golden['format']} reader in this tree")
    problems = load_and_compare(golden)
    assert not problems, f"{golden['corpus_path']}: {'; '.join(problems)}"


def test_longtail_goldens_present(corpus):
    counts = {fmt: sum(g["format"] == fmt for g in OK) for fmt in READERS}
    assert counts == {"gltf": 3, "blend": 16, "pmx": 5, "dae": 3}


@pytest.mark.parametrize("golden", OWN_FRAME, ids=[g["corpus_path"].rsplit("/", 1)[-1] for g in OWN_FRAME])
def test_mesh_bbox_matches(corpus, golden):
    """The mesh (not only the joints) is in the golden's frame: bbox corners within 1e-4 of its size."""
    lo, hi = rigbench.load(CORPUS / golden["corpus_path"])[0].bbox
    glo, ghi = np.asarray(golden["mesh_bbox"][0]), np.asarray(golden["mesh_bbox"][1])
    tol = 1e-4 * float((ghi - glo).max())
    assert np.abs(lo - glo).max() <= tol and np.abs(hi - ghi).max() <= tol


def test_not_ok_records_reject_or_load_cleanly(corpus):
    """Hard cases: several armatures (joined, flagged), no deforming armature, bone-only, broken skins."""
    outcomes = {}
    for g in (g for g in longtail_goldens() if not g["ok"] and g["format"] in ("blend", "pmx", "dae")):
        try:
            asset = rigbench.load(CORPUS / g["corpus_path"])[0]
            outcomes[g["corpus_path"].split("/")[-1]] = asset.n_trees
        except LoadError as err:
            assert str(CORPUS / g["corpus_path"]) in str(err) and "\n" not in str(err)
            outcomes[g["corpus_path"].split("/")[-1]] = type(err).__name__
    assert outcomes["babylon-mmd__bone_flag_test.pmx"] == "EmptyAssetError"
    assert outcomes["magnum-plugins__skin-multiple-sets.dae"] == "CorruptFileError"
    assert outcomes["vrm-addon__empty_material.blend"] == "EmptyAssetError"
    assert outcomes["quaternius__Cowboy.blend"] == 2  # body and hat armatures: one asset, two trees
    assert outcomes["magnum-plugins__skin.blend"] == 2
