"""Category mapping files and category inference from names and shape."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import rigbench
from rigbench.errors import RigbenchError
from rigbench.semantics.categories import CATEGORIES, infer_category, load_mapping
from rigbench.skeleton import Skeleton
from tests.semantics.humanoid_fixture import NAMERS, build_humanoid
from tests.semantics.test_labels import _quadruped


def test_load_mapping_csv_by_path_and_asset_id(tmp_path):
    f = tmp_path / "cats.csv"
    f.write_text("path,asset_id,category\nchars/a.fbx,,Humanoid\n,abc123,tetrapod\nb.glb,def456, bird \n",
                 encoding="utf-8")
    assert load_mapping(f) == {"chars/a.fbx": "humanoid", "abc123": "tetrapod", "b.glb": "bird", "def456": "bird"}


def test_load_mapping_parquet(tmp_path):
    f = tmp_path / "cats.parquet"
    pq.write_table(pa.table({"asset_id": ["x1", "x2"], "category": ["vehicle", "weapon"]}), f)
    assert load_mapping(f) == {"x1": "vehicle", "x2": "weapon"}


def test_load_mapping_unknown_category_names_file_and_value(tmp_path):
    f = tmp_path / "cats.csv"
    f.write_text("path,category\na.fbx,humanoid\nb.fbx,dragon\n", encoding="utf-8")
    with pytest.raises(RigbenchError) as err:
        load_mapping(f)
    message = str(err.value)
    assert str(f) in message and "'dragon'" in message and "row 2" in message and "\n" not in message


@pytest.mark.parametrize(
    ("content", "needle"),
    [("name,category\na,humanoid\n", "needs a 'category' column"), ("path,kind\na,humanoid\n", "needs a 'category'"),
     (b"PAR1\x00\x00garbage", "cannot read")],
)
def test_load_mapping_bad_files(tmp_path, content, needle):
    f = tmp_path / ("m.parquet" if isinstance(content, bytes) else "m.csv")
    f.write_bytes(content) if isinstance(content, bytes) else f.write_text(content, encoding="utf-8")
    with pytest.raises(RigbenchError, match=needle):
        load_mapping(f)
    with pytest.raises(RigbenchError, match="not found"):
        load_mapping(tmp_path / "missing.csv")


@pytest.mark.parametrize("convention", [*sorted(NAMERS), None])
def test_hand_built_humanoid_is_humanoid(convention):
    skeleton, _ = build_humanoid(convention, extras=True)
    category, confidence = infer_category(skeleton)
    assert category == "humanoid"
    assert (confidence >= 0.8) if convention else (0.5 <= confidence < 0.8)  # names make it surer


@pytest.mark.parametrize("named", [True, False])
def test_hand_built_tetrapod_is_tetrapod(named):
    skeleton, _ = _quadruped(named)
    assert infer_category(skeleton)[0] == "tetrapod"


def _chain(n: int, names: list[str] | None = None) -> Skeleton:
    joints = np.stack([np.zeros(n), np.linspace(0, 1, n), np.zeros(n)], axis=1)
    return Skeleton(joints, np.arange(-1, n - 1, dtype=np.int32), tuple(names or [f"joint{i}" for i in range(n)]))


def test_shapes_and_names_of_other_categories():
    assert infer_category(_chain(3, ["Shoulder", "Elbow", "Hand"])) == ("other", 0.5)  # an arm alone is no humanoid
    assert infer_category(_chain(8))[0] == "other"  # a rigid chain, no limbs
    fish = ["Root", "Spine1", "Spine2", "Spine3", "Tail", "Fin.L", "Fin.R", "DorsalFin"]
    joints = np.array([[0, 0, 1], [0, 0, 0.5], [0, 0, 0], [0, 0, -0.5], [0, 0, -1], [0.4, -0.1, 0.4],
                       [-0.4, -0.1, 0.4], [0, 0.4, 0]], float)
    sk = Skeleton(joints, np.array([-1, 0, 1, 2, 3, 1, 1, 2], np.int32), tuple(fish))
    assert infer_category(sk)[0] == "aquatic"
    car = ["Root", "Body", "Wheel_FL", "Wheel_FR", "Wheel_RL", "Wheel_RR", "Door_L"]
    sk = Skeleton(np.arange(21, dtype=float).reshape(7, 3), np.array([-1, 0, 1, 1, 1, 1, 1], np.int32), tuple(car))
    assert infer_category(sk)[0] == "vehicle"
    for cat, conf in (infer_category(_chain(6)), infer_category(sk)):
        assert cat in CATEGORIES and 0.0 <= conf <= 1.0


def test_inference_is_deterministic():
    skeleton, _ = build_humanoid(None, extras=True)
    assert len({infer_category(skeleton) for _ in range(3)}) == 1


CORPUS_EXPECTED = {
    "quaternius-fbx/Animated_Men_Characters_-_Feb_2019/Male_LongSleeve.fbx": "humanoid",
    "quaternius-glb/modular_women/Casual.glb": "humanoid",
    "khronos/CesiumMan.glb": "humanoid",
    "usd-wg/CesiumMan.usdz": "humanoid",
    "ufbx/maya_character_7500_ascii.fbx": "humanoid",
    "openusd/testUsdImagingGLSkeleton__skeleton.usda": "humanoid",
    "quaternius-fbx/Farm_Animals_Animated__-_Jun_2018/Cow.fbx": "tetrapod",
    "quaternius-glb/animals_pack/Horse.glb": "tetrapod",
    "quaternius-fbx/Animal_Pack_Vol.2_-_Jul_2017/Dog.fbx": "tetrapod",  # bones named Bone.0xx: shape alone
    "quaternius-glb/dinosaurs_pack/Triceratops.glb": "tetrapod",
    "quaternius-glb/fish_pack/Whale.glb": "aquatic",
    "quaternius-glb/fish_pack/Dolphin.glb": "aquatic",
    "quaternius-fbx/Monster_Pack_Animated_-_Aug_2018/Bat.fbx": "bird",  # wings and legs, no arms
    "quaternius-glb/tank_pack/Tank.glb": "vehicle",
    "ufbx/maya_game_sausage_7500_binary.fbx": "other",
}


@pytest.mark.parametrize(("path", "expected"), sorted(CORPUS_EXPECTED.items()))
def test_corpus_categories(corpus, path, expected):
    asset = rigbench.load(corpus / path)[0]
    assert infer_category(asset.skeleton)[0] == expected


def _random_tree(rng: np.random.Generator, n: int) -> Skeleton:
    parents = np.array([-1] + [int(rng.integers(0, k)) for k in range(1, n)], np.int32)
    joints = np.cumsum(rng.normal(size=(n, 3)), axis=0)
    return Skeleton(joints, parents, tuple(f"Bone.{k:03d}" for k in range(n)))


def test_partial_shape_features_agree_with_body_plan():
    # infer_category computes only the body_plan feature its answer needs;
    # those shortcuts must give body_plan's values exactly.
    from rigbench.semantics.categories import _biped, _n_legs
    from rigbench.semantics.structure import body_plan

    rng = np.random.default_rng(3)
    skeletons = [build_humanoid(c, extras=e)[0] for c in (None, *NAMERS) for e in (False, True)]
    skeletons += [_quadruped(named)[0] for named in (False, True)]
    skeletons += [_random_tree(rng, int(rng.integers(5, 60))) for _ in range(30)]
    bipeds = 0
    for sk in skeletons:
        plan = body_plan(sk.joints, sk.parents)
        assert int(_biped(sk.joints, sk.parents)) == plan["biped"]
        assert _n_legs(sk.joints, sk.parents) == plan["legs"]
        bipeds += plan["biped"]
    assert bipeds >= len(NAMERS)  # the humanoids are bipeds: the biped branch is exercised
