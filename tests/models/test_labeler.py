from collections import Counter

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("safetensors")

from rigbench.errors import RigbenchError  # noqa: E402
from rigbench.models.labeler import (  # noqa: E402
    MAX_SPD,
    N_FEATURES,
    LabelerConfig,
    features,
    graph_relations,
    load_labeler,
    save_labeler,
    train_labeler,
)
from rigbench.models.labeler_data import Sample  # noqa: E402
from rigbench.resources import taxonomy  # noqa: E402
from rigbench.skeleton import Skeleton  # noqa: E402
from rigbench.synth.assets import synthesize  # noqa: E402

# root(0) -> 1 -> 2, root -> 3 -> 4
PARENTS = np.array([-1, 0, 1, 0, 3], dtype=np.int32)
JOINTS = np.array([[0, 0, 0], [0, 1, 0], [0, 2, 0], [1, 0, 0], [2, 0, 0]], dtype=float)
TINY = LabelerConfig(n_layer=2, n_head=2, n_embd=32, steps=60, batch_size=4, lr=5e-3, warmup=5)


def _samples(n: int, seed: int) -> list[Sample]:
    out = []
    for i in range(n):
        a = synthesize(i, seed, "humanoid", band=0, mesh=False).asset
        out.append(Sample(a.skeleton, "humanoid", tuple(a.skeleton.labels)))
    return out


@pytest.fixture(scope="module")
def trained():
    samples = _samples(8, seed=3)
    return train_labeler(samples, TINY), samples


def test_graph_relations_encode_tree_distance_and_direction():
    rel = graph_relations(PARENTS)
    spd, kind = rel % (MAX_SPD + 1), rel // (MAX_SPD + 1)
    assert spd[2, 4] == 4 and spd[4, 2] == 4 and spd[1, 2] == 1 and spd[3, 3] == 0
    assert kind[2, 0] == 1 and kind[2, 1] == 1  # keys 0 and 1 are ancestors of 2
    assert kind[0, 2] == 2 and kind[3, 4] == 2  # descendants
    assert kind[2, 4] == 0 and kind[1, 3] == 0 and kind[2, 2] == 0


def test_graph_relations_clip_long_distances():
    chain = np.arange(-1, 39, dtype=np.int32)  # a 40-joint chain
    rel = graph_relations(chain)
    assert rel[39, 0] == 1 * (MAX_SPD + 1) + MAX_SPD


def test_features_ignore_translation_and_scale_and_see_mirrors_only_in_x():
    f = features(JOINTS, PARENTS)
    assert f.shape == (5, N_FEATURES) and f.dtype == np.float32
    np.testing.assert_allclose(features(JOINTS * 3.7 + [5, -2, 1], PARENTS), f, atol=1e-5)
    mirrored = features(JOINTS * [-1, 1, 1], PARENTS)
    assert np.allclose(mirrored[:, 3], f[:, 3]) and not np.allclose(mirrored[:, 0], f[:, 0])
    assert f[:, 16].tolist() == [0, 0, 1, 0, 1]  # leaf flag


def test_learns_a_tiny_synthetic_set_above_chance(trained):
    labeler, samples = trained
    truth = [c for s in samples for c in s.classes]
    majority = Counter(truth).most_common(1)[0][1] / len(truth)
    pred = [c for s in samples for c in labeler.label(s.skeleton, "humanoid")[0]]
    acc = float(np.mean([p == t for p, t in zip(pred, truth, strict=True)]))
    assert acc > max(0.5, majority + 0.2), (acc, majority)  # 1 step: ~7%, 60 steps: ~89%


def test_implements_the_labeler_protocol(trained):
    labeler, samples = trained
    sk = samples[0].skeleton
    classes, groups = labeler.label(sk, "humanoid")
    hum = taxonomy()["humanoid"]["classes"]
    assert len(classes) == len(groups) == sk.n_joints
    assert all(hum[c] == g for c, g in zip(classes, groups, strict=True))
    tet_classes, tet_groups = labeler.label(sk, "tetrapod")  # other categories: the tetrapod classes
    assert set(tet_classes) <= set(taxonomy()["tetrapod"]["classes"])
    assert set(tet_groups) <= {"main", "auxiliary"}
    inferred, _ = labeler.label(sk)  # category None: inferred from the skeleton
    assert len(inferred) == sk.n_joints
    with pytest.raises(RigbenchError, match="unknown category"):
        labeler.label(sk, "robot")
    # Names are never read: renaming every joint changes nothing.
    blind = Skeleton(sk.joints, sk.parents, tuple(f"Bone.{i:03d}" for i in range(sk.n_joints)), None)
    assert labeler.label(blind, "humanoid") == (classes, groups)


def test_save_load_round_trip(trained, tmp_path):
    labeler, samples = trained
    save_labeler(labeler, tmp_path / "run")
    assert (tmp_path / "run" / "labeler.safetensors").is_file() and (tmp_path / "run" / "labeler.json").is_file()
    back = load_labeler(tmp_path / "run")
    assert back.model.config == labeler.model.config
    for s in samples[:3]:
        assert back.label(s.skeleton, "humanoid") == labeler.label(s.skeleton, "humanoid")


def test_load_errors_name_the_folder(tmp_path):
    with pytest.raises(RigbenchError, match="not a labeler run"):
        load_labeler(tmp_path)
    (tmp_path / "labeler.json").write_text("{not json")
    (tmp_path / "labeler.safetensors").write_bytes(b"junk")
    with pytest.raises(RigbenchError, match="unreadable labeler config"):
        load_labeler(tmp_path)


def test_train_without_samples_is_a_clear_error():
    with pytest.raises(RigbenchError, match="no samples"):
        train_labeler([], TINY)


def test_load_rejects_configs_that_cannot_build_or_label(trained, tmp_path):
    import json

    labeler, _ = trained
    for name, edit, needle in (
        ("size", lambda m: m["config"].update(n_layer="two"), "bad model size"),
        ("heads", lambda m: m["config"].update(n_head=3), "bad model size"),  # 32 % 3: attention cannot split
        ("classes", lambda m: m["classes"]["humanoid"].append("tentacle"), "not in the taxonomy: tentacle"),
    ):
        run = save_labeler(labeler, tmp_path / name, trained_on={"synth": 8})
        meta = json.loads((run / "labeler.json").read_text())
        assert meta["trained_on"] == {"synth": 8}
        edit(meta)
        (run / "labeler.json").write_text(json.dumps(meta))
        with pytest.raises(RigbenchError, match=needle):
            load_labeler(run)


def test_folder_samples_take_a_vrm_files_own_map(corpus, tmp_path):
    """A VRM whose node names mislead ("Head" on the left hand): its training labels come from
    the file's humanoid map, not from the names."""
    import json
    import struct

    from rigbench.models.labeler_data import folder_samples

    data = (corpus / "longtail/gltf-compressed/vrm-addon__extensions_required.vrm").read_bytes()
    n = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + n])
    for node in doc["nodes"]:
        node["name"] = {"hand.L": "Head", "chest": "Hair"}.get(node.get("name"), node.get("name"))
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + data[20 + n:]
    (tmp_path / "a.vrm").write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)
    [s] = folder_samples(tmp_path)
    got = dict(zip(s.skeleton.names, s.classes))
    assert s.category == "humanoid" and got["Head"] == "hand" and got["Hair"] == "spine" and got["hips"] == "pelvis"
