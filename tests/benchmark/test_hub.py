"""The benchmark hub end to end: export inputs, simulated peers, their native outputs scored (docs/benchmark.md).

Each simulated peer reads the exported input files as the peer would, applies
that peer's normalisation as PEERS documents it, and writes the ground-truth
skeleton in that peer's frame, format and naming; ``rigbench score`` must then
give F1 = 1 and chamfers < 1e-6 on every test asset with nothing unmatched or
ignored. The recipe's commands are run as quoted in docs/benchmark.md (``run_doc``
fails when the page no longer has them); variants are run directly.
"""

from __future__ import annotations

import json
import shlex
import struct
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from rigbench.benchmark.hub.inputs import read_inputs
from rigbench.benchmark.metrics import score_pair
from rigbench.benchmark.scoring import read_ground_truth
from rigbench.cli import main

from .conftest import asset, chain, write_dataset

DOC = (Path(__file__).resolve().parents[2] / "docs" / "benchmark.md").read_text()


def run_doc(command: str, paths: dict[str, Path]) -> int:
    """Run a command quoted verbatim from docs/benchmark.md, its example paths mapped to ``paths``."""
    assert command in DOC, f"not in docs/benchmark.md: {command}"
    args = [str(paths.get(a, a)) for a in shlex.split(command)]
    assert args[0] == "rigbench"
    return main(args[1:])


def _rows(sources: dict[str, str]) -> list[dict]:
    shapes = [chain(6), chain(12, fork_at=3), chain(60, offset=(0.0, -0.45, 0.0), step=(0.0, 0.015, 0.0)),
              chain(9, offset=(0.1, -0.2, 0.05), step=(0.01, 0.03, 0.0), fork_at=2)]
    rows = []
    for k, (asset_id, src) in enumerate(sources.items()):
        joints, parents = shapes[k % len(shapes)]
        row = asset(asset_id, joints, parents, center=(0.3 * k, 1.0 + k, -0.5), scale=0.5 + k,
                    extents=(0.6, 1.0, 0.4 + 0.1 * k), seed=k, split="train" if src.startswith("train/") else "test")
        row["source"] = src
        rows.append(row)
    return rows


@pytest.fixture
def hub(tmp_path: Path) -> dict[str, Path]:
    sources = {"a" * 64: "animals/Cow.glb", "b" * 64: "people/Knight.fbx", "c" * 64: "robots/Robot_rig.txt",
               "d" * 64: "bugs/Spider Queen.gltf", "e" * 64: "train/Horse.fbx"}
    gt = write_dataset(tmp_path / "out", _rows(sources))
    names = ["inputs/", "inputs_pc/", "inputs_glb/", "rignet_out/", "ma_out/", "pp_out/", "unirig_out/", "mine/",
             "rignet.parquet", "magicarticulate.parquet", "puppeteer.parquet", "unirig.parquet", "mine.parquet",
             "board/"]
    return {"out/": gt, **{n: tmp_path / n.rstrip("/") for n in names}}


# --------------------------------------------------------------- peer inputs
def _read_input(path: Path) -> np.ndarray:
    """The geometry a peer reads from an exported file: (N, 3) float64 vertices or points."""
    if path.suffix == ".obj":
        return np.array([[float(x) for x in line.split()[1:4]] for line in path.read_text().splitlines()
                         if line.startswith("v ")])
    if path.suffix == ".npz":
        return np.load(path)["points"].astype(np.float64)
    if path.suffix == ".glb":
        import pygltflib

        g = pygltflib.GLTF2().load(str(path))
        acc = g.accessors[g.meshes[0].primitives[0].attributes.POSITION]
        view = g.bufferViews[acc.bufferView]
        return np.frombuffer(g.binary_blob(), "<f4", acc.count * 3, view.byteOffset).reshape(-1, 3).astype(float)
    if path.suffix == ".ply":
        data = path.read_bytes()
        head, body = data.split(b"end_header\n", 1)
        n = int(next(line.split()[2] for line in head.decode().splitlines() if line.startswith("element vertex")))
        return np.frombuffer(body, "<f4", n * 6).reshape(n, 6)[:, :3].astype(float)
    raise AssertionError(path)


def _peer_frame(peer: str, verts: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Points x of the input's frame in the peer's normalised frame, as the peer computes it from ``verts``."""
    lo, hi = verts.min(0), verts.max(0)
    c, length = (lo + hi) / 2, float((hi - lo).max())
    if peer == "rignet":  # normalize_obj: pivot (x centre, y min, z centre), scale 1 / longest side
        return (x - np.array([c[0], lo[1], c[2]])) / length
    if peer == "unirig":  # the [-1, 1] cube
        return (x - c) * 2 / length
    return (x - c) / length  # MagicArticulate / Puppeteer: the [-0.5, 0.5] box


def _rig_text(joints, parents, names, skin: bool) -> str:
    lines = [f"joints {n} {x:.8f} {y:.8f} {z:.8f}" for n, (x, y, z) in zip(names, joints)]
    lines.append(f"root {names[0]}")
    lines += [f"hier {names[p]} {names[k]}" for k, p in enumerate(parents) if p >= 0]
    if skin:  # one vertex per joint, fully weighted: nothing is a control bone
        lines += [f"skin {k} {n} 1.0" for k, n in enumerate(names)]
    return "\n".join(lines) + "\n"


def _simulate(peer: str, gt_root: Path, inputs: Path, out: Path) -> None:
    """A model that "predicts" the ground truth, in ``peer``'s frame, format and naming."""
    from rigbench.formats.writing import save
    from rigbench.skeleton import RiggedAsset, Skeleton

    gt = read_ground_truth(gt_root)
    index = read_inputs(inputs)
    out.mkdir(parents=True, exist_ok=True)
    for i, asset_id in enumerate(gt.asset_ids):
        e = index.by_id[asset_id]
        verts = _read_input(inputs / e.file)
        x = gt.joints[i] * e.scale + np.asarray(e.center)  # the skeleton in the input file's frame
        j, p = _peer_frame(peer, verts, x), gt.parents[i]
        if peer == "rignet":
            names = [f"bone_{k}" for k in range(len(j))]
            (out / f"{e.name}_rig.txt").write_text(_rig_text(j, p, names, skin=i % 2 == 0))
        elif peer in ("magicarticulate", "puppeteer"):
            (out / f"{e.name}_pred.txt").write_text(_rig_text(j, p, [f"joint{k}" for k in range(len(j))], False))
        else:  # UniRig: a skeleton-only FBX (no mesh, no skin), as its examples/skeleton/*.fbx
            sk = Skeleton.from_parents(j, p, [f"bone_{k}" for k in range(len(j))])
            save(RiggedAsset(asset_id, e.file, "fbx", np.zeros((0, 3)), np.zeros((0, 3), np.int32), sk),
                 out / f"{e.name}.fbx")


def _assert_perfect(results: Path, n: int = 4) -> dict:
    t = pq.read_table(results).to_pydict()
    assert len(t["asset_id"]) == n and all(t["ok"])
    assert min(t["f1@0.01"]) == 1.0
    for c in ("cd_j2j", "cd_j2b", "cd_b2b"):
        assert max(t[c]) < 1e-6, c
    summary = json.loads(results.with_name(results.stem + ".summary.json").read_text())
    assert summary["files"] == {"scored": n, "failed": 0, "unmatched": 0, "ignored": 0}
    return summary


# -------------------------------------------------------------------- tests
def test_export_inputs_writes_mesh_only_files_and_the_index(hub):
    assert run_doc("rigbench export-inputs out/ --split test --out inputs/ --format obj", hub) == 0
    index = read_inputs(hub["inputs/"])
    assert sorted(index.by_name) == ["Cow", "Knight", "Robot", "Spider_Queen"]  # short, human, file-safe
    gt = read_ground_truth(hub["out/"])
    for i, asset_id in enumerate(gt.asset_ids):
        e = index.by_id[asset_id]
        text = (hub["inputs/"] / e.file).read_text()
        assert text.startswith("v ") and "joints" not in text  # mesh only
        assert e.frame == "normalized" and e.scale == 1.0 and e.n_joints == len(gt.joints[i])
    row = next(r for r in pq.read_table(next((hub["out/"] / "splits").glob("test-*"))).to_pylist())
    assert run_doc("rigbench export-inputs out/ --split test --out inputs_glb/ --format glb", hub) == 0
    assert main(["export-inputs", str(hub["out/"]), "--out", str(hub["inputs_glb/"]), "--frame", "original"]) == 0
    e = read_inputs(hub["inputs_glb/"]).by_id[row["asset_id"]]
    v = _read_input(hub["inputs_glb/"] / e.file)  # metres; the index's transform gives back the stored frame
    assert e.frame == "original" and e.scale == pytest.approx(row["scale"])
    np.testing.assert_allclose(e.to_normalized(v), np.asarray(row["vertices"]), atol=1e-6)
    raw = (hub["inputs_glb/"] / e.file).read_bytes()
    doc = json.loads(raw[20 : 20 + struct.unpack("<I", raw[12:16])[0]])
    assert "skins" not in doc and doc["nodes"] == [{"mesh": 0}]
    assert run_doc("rigbench export-inputs out/ --split test --out inputs_pc/ --format npz", hub) == 0
    pts = np.load(hub["inputs_pc/"] / "Cow.npz")
    assert pts["points"].shape == (256, 3) and pts["normals"].shape == (256, 3)
    assert main(["export-inputs", str(hub["out/"]), "--out", str(hub["inputs_pc/"] / "ply"), "--format", "ply",
                 "--split", "train"]) == 0
    assert _read_input(hub["inputs_pc/"] / "ply" / "Horse.ply").shape == (256, 3)
    assert main(["export-inputs", str(hub["out/"]), "--out", str(hub["inputs/"]), "--format", "stl"]) == 1


def test_rignet_outputs_in_its_frame_score_perfectly(hub):
    run_doc("rigbench export-inputs out/ --split test --out inputs/ --format obj", hub)
    _simulate("rignet", hub["out/"], hub["inputs/"], hub["rignet_out/"])
    cmd = "rigbench score rignet_out/ --gt out/ --inputs inputs/ --frame rignet --out rignet.parquet"
    assert run_doc(cmd, hub) == 0
    summary = _assert_perfect(hub["rignet.parquet"])
    assert summary["frame"] == "rignet" and summary["dataset_fingerprint"] and summary["split_fingerprint"]
    # a peer frame without the export-inputs index is one line, not a guess
    assert main(["score", str(hub["rignet_out/"]), "--gt", str(hub["out/"]), "--frame", "rignet",
                 "--out", str(hub["rignet.parquet"])]) == 1


def test_skeleton_only_files_load_as_predictions(corpus, tmp_path):
    """UniRig's outputs are skeleton-only FBX / GLB: no mesh, no skin. So are some corpus files."""
    from rigbench.benchmark.hub.readers import read_file
    from rigbench.formats.writing import save
    from rigbench.skeleton import RiggedAsset, Skeleton

    for rel, n in (("ufbx/maya_human_ik_7400_binary.fbx", 62), ("openusd/testUsdImagingGLSkeleton__skeleton.usda", 66)):
        p = read_file("x", "asset", corpus / rel)
        assert p.ok and len(p.joints) == n, rel
    sk = Skeleton.from_parents(np.array([[0, 0, 0], [0, 1, 0], [0, 2, 0], [1, 1, 0.0]]), [-1, 0, 1, 1], list("abcd"))
    for ext in ("glb", "fbx"):
        save(RiggedAsset("x", "x", "gltf", np.zeros((0, 3)), np.zeros((0, 3), np.int32), sk), tmp_path / f"s.{ext}")
        p = read_file("x", "asset", tmp_path / f"s.{ext}")
        assert p.ok
        np.testing.assert_allclose(p.joints, sk.joints, atol=1e-6)


def test_magicarticulate_and_puppeteer_outputs_score_perfectly(hub):
    run_doc("rigbench export-inputs out/ --split test --out inputs/ --format obj", hub)
    _simulate("magicarticulate", hub["out/"], hub["inputs/"], hub["ma_out/"])
    assert run_doc("rigbench score ma_out/ --gt out/ --inputs inputs/ --frame magicarticulate "
                   "--peer-preprocess magicarticulate --out magicarticulate.parquet", hub) == 0
    assert _assert_perfect(hub["magicarticulate.parquet"])["peer_preprocess"] == "magicarticulate"
    run_doc("rigbench export-inputs out/ --split test --out inputs_pc/ --format npz", hub)
    _simulate("puppeteer", hub["out/"], hub["inputs_pc/"], hub["pp_out/"])
    assert run_doc("rigbench score pp_out/ --gt out/ --inputs inputs_pc/ --frame puppeteer "
                   "--peer-preprocess magicarticulate --out puppeteer.parquet", hub) == 0
    _assert_perfect(hub["puppeteer.parquet"])


def test_demo_outputs_beside_the_inputs_in_the_input_frame(hub):
    """MagicArticulate's demo denormalises to the input mesh and writes next to it: index.csv is found there."""
    run_doc("rigbench export-inputs out/ --split test --out inputs/ --format obj", hub)
    gt = read_ground_truth(hub["out/"])
    index = read_inputs(hub["inputs/"])
    for i, asset_id in enumerate(gt.asset_ids):
        e = index.by_id[asset_id]
        x = gt.joints[i] * e.scale + np.asarray(e.center)
        names = [f"joint{k}" for k in range(len(x))]
        (hub["inputs/"] / f"{e.name}_pred.txt").write_text(_rig_text(x, gt.parents[i], names, False))
    out = hub["magicarticulate.parquet"]
    assert main(["score", str(hub["inputs/"]), "--gt", str(hub["out/"]), "--frame", "input", "--out", str(out)]) == 0
    t = pq.read_table(out).to_pydict()
    assert min(t["f1@0.01"]) == 1.0 and max(t["cd_b2b"]) < 1e-6
    s = json.loads(out.with_name(out.stem + ".summary.json").read_text())
    # the four meshes, index.csv and inputs.json are not predictions
    assert s["files"] == {"scored": 4, "failed": 0, "unmatched": 0, "ignored": 6}
    assert s["inputs"] == str(hub["inputs/"])


def test_unirig_skeleton_only_fbx_scores_perfectly(hub):
    run_doc("rigbench export-inputs out/ --split test --out inputs_glb/ --format glb", hub)
    _simulate("unirig", hub["out/"], hub["inputs_glb/"], hub["unirig_out/"])
    assert main(["score", str(hub["unirig_out/"]), "--gt", str(hub["out/"]), "--inputs", str(hub["inputs_glb/"]),
                 "--frame", "unirig", "--out", str(hub["unirig.parquet"])]) == 0
    _assert_perfect(hub["unirig.parquet"])
    cmd = ("rigbench score unirig_out/ --gt out/ --inputs inputs_glb/ --frame unirig --protocol unirig "
           "--out unirig.parquet")
    assert run_doc(cmd, hub) == 0
    # UniRig's protocol does not sample a bone's parent end, so even the ground truth against itself has a
    # J2B > 0 (the root is 1/100 of its bone from the nearest sample): the prediction must score exactly that.
    t = pq.read_table(hub["unirig.parquet"]).to_pydict()
    gt = read_ground_truth(hub["out/"])
    for i in range(len(gt)):
        own = score_pair(gt.joints[i], gt.parents[i], gt.joints[i], gt.parents[i], protocol="unirig")
        assert t["f1@0.01"][i] == 1.0 and t["cd_j2j"][i] < 1e-6 and t["cd_b2b"][i] < 1e-6
        assert t["cd_j2b"][i] == pytest.approx(own["cd_j2b"], abs=1e-6) and own["cd_j2b"] > 0


def test_own_model_in_metres_named_by_source_stem(hub, capsys):
    gt = read_ground_truth(hub["out/"])
    mine = hub["mine/"]
    mine.mkdir()
    for i, src in enumerate(gt.source):
        stem = Path(src).name.split(".")[0].removesuffix("_rig")
        metres = gt.joints[i] * gt.scale[i] + gt.center[i]
        (mine / f"{stem}.json").write_text(json.dumps({"joints": metres.tolist(), "parents": gt.parents[i].tolist()}))
    assert run_doc("rigbench score mine/ --gt out/ --frame original --out mine.parquet", hub) == 0
    _assert_perfect(hub["mine.parquet"])
    capsys.readouterr()
    # scored as normalized instead: every prediction is flagged, and the warning names the frame they fit
    assert main(["score", str(mine), "--gt", str(hub["out/"]), "--out", str(hub["mine.parquet"])]) == 0
    err = capsys.readouterr().err
    assert "predictions do not fit the 'normalized' frame; they fit --frame original" in err


def test_every_file_is_scored_failed_unmatched_or_ignored(hub, capsys):
    rows = _rows({"a" * 64: "animals/Cow.glb", "b" * 64: "farm/Cow.fbx", "c" * 64: "people/Knight.fbx",
                  "e" * 64: "train/Horse.fbx"})
    gt_root = write_dataset(hub["out/"].parent / "amb", rows)
    preds = hub["mine/"]
    preds.mkdir()
    gt = read_ground_truth(gt_root)
    good = {"joints": gt.joints[2].tolist(), "parents": gt.parents[2].tolist()}
    (preds / "Knight.json").write_text(json.dumps(good))  # unique stem: scored
    (preds / "Cow.json").write_text(json.dumps(good))  # two accepted assets have this stem: unmatched
    (preds / "Horse.json").write_text(json.dumps(good))  # a train asset: unmatched, named
    (preds / "Nobody_pred.txt").write_text("joints a 0 0 0\n")  # no such name: unmatched
    (preds / ("a" * 64 + ".npz")).write_bytes(b"")  # matched by id, empty: failed
    (preds / "Knight_skel.obj").write_text("v 0 0 0\n")  # a mesh: ignored
    (preds / "render.png").write_bytes(b"\x89PNG")  # ignored
    out = preds.parent / "r.parquet"
    assert main(["score", str(preds), "--gt", str(gt_root), "--out", str(out)]) == 0
    s = json.loads(out.with_name("r.summary.json").read_text())
    assert s["files"] == {"scored": 1, "failed": 1, "unmatched": 3, "ignored": 2}
    why = dict(s["unmatched"])
    assert "ambiguous" in why["Cow.json"] and "animals/Cow.glb" in why["Cow.json"] and "farm/Cow.fbx" in why["Cow.json"]
    assert "train/Horse.fbx" in why["Horse.json"] and "not in split 'test'" in why["Horse.json"]
    text = capsys.readouterr().out
    assert "files: 1 scored, 1 failed, 3 unmatched, 2 ignored" in text
    # with the export-inputs index the two cows have short names and both match
    assert main(["export-inputs", str(gt_root), "--out", str(hub["inputs/"])]) == 0
    (preds / "Cow.json").rename(preds / "Cow-2.json")
    (preds / "Cow_pred.txt").write_text("joints a 0 0 0\njoints b 0 0.1 0\nroot a\nhier a b\n")
    assert main(["score", str(preds), "--gt", str(gt_root), "--inputs", str(hub["inputs/"]), "--out", str(out)]) == 0
    s = json.loads(out.with_name("r.summary.json").read_text())
    # Cow (short name) is asset a, which the empty .npz also names: both files fail as duplicates
    assert s["files"] == {"scored": 2, "failed": 2, "unmatched": 2, "ignored": 2}
    assert s["counts"]["failures"] == {"duplicate_prediction": 1}
    (preds / ("a" * 64 + ".npz")).unlink()
    assert main(["score", str(preds), "--gt", str(gt_root), "--inputs", str(hub["inputs/"]), "--out", str(out)]) == 0
    s = json.loads(out.with_name("r.summary.json").read_text())
    assert s["files"] == {"scored": 3, "failed": 0, "unmatched": 2, "ignored": 2}


def test_leaderboard_refuses_results_of_different_datasets(hub, tmp_path, capsys):
    other = write_dataset(tmp_path / "other", _rows({"a" * 64: "animals/Cow.glb", "f" * 64: "x/Fox.glb"}))
    a, b = tmp_path / "a.parquet", tmp_path / "b.parquet"
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["score", str(empty), "--gt", str(hub["out/"]), "--out", str(a), "--name", "A"]) == 0
    assert main(["score", str(empty), "--gt", str(other), "--out", str(b), "--name", "B"]) == 0
    capsys.readouterr()
    board = tmp_path / "board"
    assert main(["leaderboard", str(a), str(b), "--out", str(board), "--no-gallery"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot rank these results together" in err[0] and "dataset" in err[0]
    assert main(["compare", str(a), str(b)]) == 1
    assert main(["leaderboard", str(a), str(b), "--out", str(board), "--no-gallery", "--force"]) == 0
    assert "FORCED (--force)" in (board / "leaderboard.md").read_text()
    assert "FORCED (--force)" in (board / "index.html").read_text()


def test_corpus_files_scored_as_their_own_predictions(corpus, tmp_path):
    """Acceptance: every accepted corpus asset, its source file as prediction, --frame original: F1 1, CD 0."""
    from rigbench.curation.pipeline import CurateConfig, curate
    from rigbench.dataset.reader import open_dataset

    out = tmp_path / "out"
    curate(corpus, out, CurateConfig(workers=1))
    assert main(["split", str(out), "--test", "0.5"]) == 0
    manifest = open_dataset(out).manifest().to_pylist()
    accepted = [r for r in manifest if r["status"] == "accepted"]
    preds = tmp_path / "preds"
    preds.mkdir()
    for r in accepted:  # named by asset id (stems repeat in the corpus), the source file itself
        (preds / f"{r['asset_id']}{''.join(Path(r['path']).suffixes[-1:])}").symlink_to(corpus / r["path"])
    seen = 0
    for split in ("test", "train"):
        res = tmp_path / f"{split}.parquet"
        assert main(["score", str(preds), "--gt", str(out), "--split", split, "--frame", "original",
                     "--out", str(res), "--bootstrap", "0"]) == 0
        t = pq.read_table(res).to_pydict()
        bad = [(n, f, d) for n, f, ok, d in zip(t["name"], t["f1@0.01"], t["ok"], t["detail"]) if not ok or f < 1]
        assert not bad
        assert max(max(t[c]) for c in ("cd_j2j", "cd_j2b", "cd_b2b")) < 1e-6
        seen += len(t["asset_id"])
    assert seen == len(accepted) > 40
    names = set(pq.read_table(tmp_path / "test.parquet").column("name").to_pylist()) | set(
        pq.read_table(tmp_path / "train.parquet").column("name").to_pylist())
    assert {"Dog.fbx", "Stan.glb", "maya_kenney_character_7700_binary.fbx"} <= names
