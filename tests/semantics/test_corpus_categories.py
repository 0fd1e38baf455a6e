"""Category inference on real assets, against hand labels (tests/semantics/corpus_categories.csv).

Each labelled file goes through curation's per-file step (load, filter, infer
from joint names, skeleton shape and the asset's own file and folder names),
exactly as ``rigbench curate`` feeds it.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from rigbench.semantics.categories import CATEGORIES, LOW_CONFIDENCE, explain_category
from rigbench.semantics.lexicon import name_hits, source_names
from rigbench.skeleton import Skeleton
from tests.semantics.corpus_eval import infer_all, per_category

LABELS = Path(__file__).with_name("corpus_categories.csv")


def test_hand_labels_are_well_formed():
    rows = list(csv.DictReader(LABELS.open(encoding="utf-8")))
    assert len(rows) >= 60
    assert all(r["category"] in CATEGORIES and r["reason"].strip() for r in rows)
    assert len({r["path"] for r in rows}) == len(rows)


@pytest.fixture(scope="module")
def results(corpus):
    return infer_all(corpus, LABELS)


def test_accuracy_on_the_hand_labelled_corpus(results):
    right = sum(truth == got for _, truth, got, _, _ in results)
    assert right / len(results) >= 0.95, [(p, t, g) for p, t, g, _, _ in results if t != g]
    for category, (ok, n) in per_category(results).items():
        if n >= 5:
            assert ok / n >= 0.90, category


@pytest.mark.parametrize("path, category", [
    ("quaternius-fbx/Animal_Pack_Vol.2_-_Jul_2017/Piranha.fbx", "aquatic"),  # bones "Bone.001": named by its file
    ("quaternius-glb/cute_fish_pack/BlackLionFish.glb", "aquatic"),  # "lion" and "fish": the head noun wins
    ("quaternius-fbx/Animals_Pack_-_Oct_2016/Chick.fbx", "bird"),
    ("quaternius-fbx/Animals_Pack_-_Oct_2016/Red_Fox.fbx", "tetrapod"),
    ("quaternius-fbx/Monster_Pack_Animated_-_Aug_2018/Skeleton.fbx", "humanoid"),
    ("quaternius-glb/cyberpunk_pack/Enemy_2Legs.glb", "humanoid"),  # a two-legged robot: the walker rule
    ("quaternius-glb/platformer_game_pack/Character_Gun.glb", "humanoid"),  # "gun" loses to the skeleton
])
def test_the_cases_the_issue_lists(results, path, category):
    got = {p: (g, sig) for p, _, g, _, sig in results}
    assert got[path][0] == category, got[path][1]


def test_names_decide_only_as_documented():
    chain = Skeleton.from_parents([[0, 0, 0], [0, 0.1, 0], [0, 0.2, 0], [0, 0.3, 0], [0, 0.4, 0], [0, 0.5, 0]],
                                  [-1, 0, 1, 2, 3, 4], [f"Bone.00{k}" for k in range(6)])
    assert explain_category(chain).category == "other"
    guess = explain_category(chain, source_names("pack/Piranha.fbx"))
    assert guess.category == "aquatic" and guess.confidence == 0.7
    assert any("Piranha" in s for s in guess.signals)
    # A folder name alone decides only a weak skeleton guess, at low confidence.
    folder = explain_category(chain, source_names("Fish_Pack/FBX/model.fbx"))
    assert folder.category == "aquatic" and folder.confidence < LOW_CONFIDENCE
    # Other languages of the lexicon, and CJK names without separators.
    assert explain_category(chain, ("poisson_rouge",)).category == "aquatic"
    assert explain_category(chain, ("犬モデル",)).category == "tetrapod"


def test_source_names_and_hits():
    assert source_names("Fish_Pack/FBX/Fish1.fbx") == ("Fish1", "FBX", "Fish_Pack")
    hits = name_hits(("ArmoredCatfish", "cute_fish_pack"))
    assert [(h.word, h.category, h.rank) for h in hits] == [("catfish", "aquatic", 0), ("fish", "aquatic", 1)]
    assert name_hits(("Manta_ray",))[0].word == "manta"
    assert name_hits(("Bouncer",)) == []


def test_without_the_asset_names_the_skeleton_and_mesh_still_carry_most(corpus):
    blind = infer_all(corpus, LABELS, names=False)
    assert sum(t == g for _, t, g, _, _ in blind) / len(blind) >= 0.90
    fish = [g for p, t, g, _, _ in blind if t == "aquatic"]
    assert fish.count("aquatic") >= 9  # the two six-bone chains and the Bone.00x piranha by mesh shape


def test_mesh_shape_tells_a_fish_chain_from_a_test_tube():
    joints = [[0.2 * k, 0.5, 0.0] for k in range(6)]  # a horizontal chain
    chain = Skeleton.from_parents(joints, [-1, 0, 1, 2, 3, 4], [f"Main{k}" for k in range(6)])
    body = np.array([[x, y, z] for x in (-0.1, 1.1) for y in (0.3, 0.7) for z in (-0.15, 0.15)])
    assert explain_category(chain, vertices=body).category == "aquatic"
    assert explain_category(chain).category == "other"  # no mesh: no mesh signal
    upright = Skeleton.from_parents([[0.0, 0.2 * k, 0.0] for k in range(6)], [-1, 0, 1, 2, 3, 4],
                                    [f"joint{k}" for k in range(6)])
    tube = body[:, [1, 0, 2]]  # the same box standing up
    assert explain_category(upright, vertices=tube).category == "other"
