"""End to end: ``rigbench curate`` on real files, garbage, resume after kill -9, readers, Ray."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from rigbench.cli import main
from rigbench.curation.pipeline import CurateConfig, curate
from rigbench.curation.work import WorkConfig
from rigbench.dataset.reader import open_dataset
from rigbench.errors import RigbenchError
from rigbench.schema import MANIFEST_SCHEMA, SHARD_SCHEMA
from tests.conftest import CORPUS

# A small cross-section of the corpus: accepted files of every format and
# rejections of several kinds (too few joints, several trees, no mesh).
SUBSET = {
    "khronos/CesiumMan.glb": ("accepted", None),
    "khronos/RiggedFigure.glb": ("accepted", None),
    "khronos/RiggedSimple.glb": ("rejected", "too_few_joints"),
    "quaternius-fbx/Easy_Animated_Enemy_Pack_-_Jan_2019/Spider.fbx": ("accepted", None),
    "quaternius-glb/animals_pack/Wolf.glb": ("rejected", "multiple_roots"),
    "bad/Astronaut_BarbaraTheBee-transformed.glb": ("accepted", None),  # Draco: decoded since issue 15
    "openusd/testUsdImagingGLSkeleton__skeleton.usda": ("rejected", "no_mesh"),
    "usd-wg/RiggedFigure.usdz": ("accepted", None),
    "ufbx/maya_kenney_character_7700_binary.fbx": ("accepted", None),
}


def make_raw(root: Path, subset=SUBSET) -> Path:
    """Symlinks to corpus files (never copies) under ``root``, in their corpus folders."""
    for rel in subset:
        dst = root / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.symlink_to(CORPUS / rel)
    return root


def add_garbage(root: Path) -> dict[str, str]:
    """Bad files of every kind; returns path -> expected status."""
    glb = (CORPUS / "khronos/RiggedFigure.glb").read_bytes()
    (root / "zjunk").mkdir()
    (root / "zjunk" / "random.fbx").write_bytes(os.urandom(2048))
    (root / "zjunk" / "truncated.glb").write_bytes(glb[: len(glb) // 3])
    (root / "zjunk" / "empty.usda").write_bytes(b"")
    (root / "zjunk" / "loop").symlink_to(root, target_is_directory=True)
    (root / "zjunk" / "texture.png").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(32))
    disguised = (CORPUS / "quaternius-glb/fish_pack/Fish2.glb").read_bytes()
    (root / "zjunk" / "glb_named.fbx").write_bytes(disguised)  # a GLB in disguise: loaded by content
    (root / "zjunk" / "copy.glb").symlink_to(CORPUS / "khronos/CesiumMan.glb")  # an exact duplicate
    return {"zjunk/random.fbx": "rejected", "zjunk/truncated.glb": "rejected", "zjunk/empty.usda": "rejected",
            "zjunk/loop": "not_an_asset", "zjunk/texture.png": "not_an_asset", "zjunk/copy.glb": "duplicate",
            "zjunk/glb_named.fbx": "accepted"}


def manifest(out: Path) -> dict[str, dict]:
    return {r["path"]: r for r in pq.read_table(out / "manifest.parquet").to_pylist()}


@pytest.fixture(scope="module")
def curated(tmp_path_factory):
    """One CLI run over the subset plus garbage, shared by the read-only checks below."""
    if not (CORPUS / "goldens.jsonl").is_file():
        pytest.skip(f"shared corpus not found at {CORPUS}")
    raw = make_raw(tmp_path_factory.mktemp("raw"))
    expected = add_garbage(raw)
    out = tmp_path_factory.mktemp("out") / "ds"
    code = main(["curate", str(raw), str(out), "--workers", "2", "--timeout", "60"])
    return raw, out, expected, code


def test_every_file_is_in_the_manifest_with_a_reason(curated):
    raw, out, expected, code = curated
    assert code == 0
    rows = manifest(out)
    files = {p.relative_to(raw).as_posix() for p in raw.rglob("*") if p.is_file() and "loop" not in p.parts}
    assert files <= set(rows)
    for path, (status, reason) in SUBSET.items():
        assert (rows[path]["status"], rows[path]["reason"]) == (status, reason), (path, rows[path]["detail"])
    for path, status in expected.items():
        assert rows[path]["status"] == status, (path, rows[path]["detail"])
    for r in rows.values():
        if r["status"] != "accepted":
            assert r["reason"] and r["detail"], r
    assert rows["zjunk/copy.glb"]["duplicate_of"] == "khronos/CesiumMan.glb"
    assert rows["zjunk/copy.glb"]["group_id"] == rows["khronos/CesiumMan.glb"]["group_id"]
    assert "content is gltf" in rows["zjunk/glb_named.fbx"]["detail"]
    assert rows["zjunk/loop"]["reason"] == "symlink_loop"


def test_shards_follow_the_layout_contract(curated):
    _, out, _, _ = curated
    ds = open_dataset(out, verify=True)
    table = ds.table()
    assert table.schema.equals(SHARD_SCHEMA, check_metadata=True)
    ids = table.column("asset_id").to_pylist()
    assert ids == sorted(ids) and len(ids) == 7 == ds.counts["accepted"]  # 6 of SUBSET + the disguised GLB
    rows = manifest(out)
    accepted = {p for p, r in rows.items() if r["status"] == "accepted"}
    assert set(table.column("source").to_pylist()) == accepted
    row = table.slice(0, 1).to_pylist()[0]
    assert len(row["points"]) == len(row["normals"]) == 8192
    import numpy as np

    joints, verts = np.array(row["joints"]), np.array(row["vertices"])
    assert abs((verts.max(0) - verts.min(0)).max() - 1.0) < 1e-6  # normalized: longest bbox side is 1
    assert np.abs(verts).max() <= 0.5 + 1e-6 and np.isfinite(joints).all()
    assert pq.read_table(out / "manifest.parquet").schema.equals(MANIFEST_SCHEMA)
    for name in ("report.md", "report.html", "bones.png"):
        assert (out / name).stat().st_size > 0
    assert "data:image/png;base64," in (out / "report.html").read_text()
    assert "too_few_joints" in (out / "report.md").read_text()


def test_shards_open_in_duckdb_and_datasets_with_no_glue(curated, tmp_path):
    _, out, _, _ = curated
    duckdb = pytest.importorskip("duckdb")
    datasets = pytest.importorskip("datasets")
    pattern = str(out / "shards" / "*.parquet")
    got = dict(duckdb.sql(f"SELECT category, count(*) FROM '{pattern}' GROUP BY category").fetchall())
    assert sum(got.values()) == 7
    ds = datasets.load_dataset("parquet", data_files=pattern, split="train", cache_dir=str(tmp_path))
    assert ds.num_rows == 7 and len(ds[0]["points"]) == 8192 and len(ds[0]["points"][0]) == 3


def test_rerun_reuses_the_cache_and_option_changes_invalidate_it(curated, tmp_path):
    raw, out, _, _ = curated
    before = {p.name: p.read_bytes() for p in (out / "shards").iterdir()}
    # A finished run leaves no resume cache (the shards are the one copy of the rows) ...
    assert not (out / ".cache").exists()
    again = curate(raw, out, CurateConfig(workers=2, keep_cache=True))
    # ... so a rerun redoes every file, says so, and writes the same bytes; --keep-cache keeps it.
    kept = sum(again.counts[s] for s in ("accepted", "rejected", "failed"))
    assert again.processed == kept and again.cached == 0 and "processed again" in again.line()
    assert {p.name: p.read_bytes() for p in (out / "shards").iterdir()} == before
    assert any((out / ".cache").glob("*/*.row"))
    again = curate(raw, out, CurateConfig(workers=2))
    assert again.processed == 0 and again.cached > 0 and again.note is None
    assert {p.name: p.read_bytes() for p in (out / "shards").iterdir()} == before
    assert not (out / ".cache").exists()
    changed = curate(raw, tmp_path / "other", CurateConfig(workers=1, work=WorkConfig(min_joints=2)))
    assert changed.cached == 0
    assert manifest(tmp_path / "other")["khronos/RiggedSimple.glb"]["reason"] != "too_few_joints"


def test_category_mapping_overrides_inference(corpus, tmp_path):
    raw = make_raw(tmp_path / "raw", {"khronos/CesiumMan.glb": None, "khronos/RiggedFigure.glb": None})
    mapping = tmp_path / "cats.csv"
    mapping.write_text("path,category\nkhronos/CesiumMan.glb,vehicle\n")
    out = tmp_path / "out"
    assert main(["curate", str(raw), str(out), "--workers", "1", "--categories", str(mapping)]) == 0
    rows = {r["source"]: r for r in open_dataset(out).rows(columns=["source", "category", "category_source"])}
    assert rows["khronos/CesiumMan.glb"]["category"] == "vehicle"
    assert rows["khronos/CesiumMan.glb"]["category_source"] == "mapping"
    assert rows["khronos/RiggedFigure.glb"]["category_source"] == "inferred"


def test_bad_arguments_are_one_line_errors(tmp_path, capsys):
    assert main(["curate", str(tmp_path / "nope"), str(tmp_path / "out")]) == 1
    assert capsys.readouterr().err.strip() == f"rigbench: error: {tmp_path / 'nope'}: no such folder"
    (tmp_path / "raw").mkdir()
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "thesis.tex").write_text("x")
    assert main(["curate", str(tmp_path / "raw"), str(tmp_path / "foreign")]) == 1
    assert "not a rigbench dataset" in capsys.readouterr().err
    assert main(["curate", str(tmp_path / "raw"), str(tmp_path / "o"), "--shard-size", "huge"]) == 1
    assert "not a size" in capsys.readouterr().err


def crashy_load(path: str):
    """Loader hook: segfaults on files named crash*, hangs on hang*, else the real loader."""
    import rigbench

    name = Path(path).name
    if name.startswith("crash"):
        os.kill(os.getpid(), signal.SIGSEGV)
    if name.startswith("hang"):
        time.sleep(3600)
    return rigbench.load(path)


def slow_load(path: str):
    """Loader hook: the real loader, slowed so a test can kill the run mid-way."""
    import rigbench

    time.sleep(0.25)
    return rigbench.load(path)


def test_a_crashing_or_hanging_loader_costs_one_file(corpus, tmp_path):
    raw = make_raw(tmp_path / "raw", {"khronos/RiggedFigure.glb": None, "khronos/CesiumMan.glb": None})
    (raw / "crash.glb").symlink_to(CORPUS / "khronos/RiggedSimple.glb")
    (raw / "hang.glb").symlink_to(CORPUS / "quaternius-glb/tank_pack/Tank.glb")
    config = CurateConfig(workers=2, timeout=3.0, work=WorkConfig(loader=f"{__name__}:crashy_load"))
    summary = curate(raw, tmp_path / "out", config)
    rows = manifest(tmp_path / "out")
    assert (rows["crash.glb"]["status"], rows["crash.glb"]["reason"]) == ("failed", "loader_crash")
    assert (rows["hang.glb"]["status"], rows["hang.glb"]["reason"]) == ("failed", "timeout")
    assert summary.counts["accepted"] == 2


_RUN = ("import sys; from rigbench.curation.pipeline import CurateConfig, curate; "
        "from rigbench.curation.work import WorkConfig; "
        "curate(sys.argv[1], sys.argv[2], CurateConfig(workers=1, work=WorkConfig(loader=sys.argv[3])))")
RESUME_SUBSET = ("khronos/CesiumMan.glb", "khronos/RiggedFigure.glb", "khronos/RiggedSimple.glb",
                 "quaternius-fbx/Easy_Animated_Enemy_Pack_-_Jan_2019/Spider.fbx",
                 "ufbx/maya_kenney_character_7700_binary.fbx", "quaternius-glb/fish_pack/Fish2.glb")


def test_resume_after_kill_9_gives_identical_shards(corpus, tmp_path):
    raw = make_raw(tmp_path / "raw", dict.fromkeys(RESUME_SUBSET))
    hook = f"{__name__}:slow_load"
    config = CurateConfig(workers=1, work=WorkConfig(loader=hook))
    clean, killed = tmp_path / "clean", tmp_path / "killed"
    curate(raw, clean, config)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).resolve().parents[2]),
                                                          os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-c", _RUN, str(raw), str(killed), hook], env=env)
    deadline, cached = time.monotonic() + 60, []
    while time.monotonic() < deadline and proc.poll() is None:
        cached = list((killed / ".cache").glob("*/*.row")) if (killed / ".cache").is_dir() else []
        if len(cached) >= 2:
            break
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    assert proc.wait() == -signal.SIGKILL
    assert 2 <= len(cached) < len(RESUME_SUBSET) and not (killed / "index.json").exists()
    resumed = curate(raw, killed, config)
    assert resumed.cached >= 2 and resumed.processed <= len(RESUME_SUBSET) - 2
    shards = sorted(p.name for p in (clean / "shards").iterdir())
    assert shards == sorted(p.name for p in (killed / "shards").iterdir())
    for name in shards:
        assert (clean / "shards" / name).read_bytes() == (killed / "shards" / name).read_bytes()
    drop = {"load_s", "total_s"}  # measured, so they differ run to run
    a = {p: {k: v for k, v in r.items() if k not in drop} for p, r in manifest(clean).items()}
    b = {p: {k: v for k, v in r.items() if k not in drop} for p, r in manifest(killed).items()}
    assert a == b


def renamed_load(path: str) -> list:
    """rigbench.load, with asset ids that are not the content ids (and sort in another order)."""
    import dataclasses

    import rigbench

    return [dataclasses.replace(a, asset_id=a.asset_id[::-1]) for a in rigbench.load(path)]


def _shard_bytes(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((out / "shards").iterdir())}


@pytest.mark.parametrize("loader", [None, f"{__name__}:renamed_load"])
def test_shards_written_during_the_run_equal_shards_written_at_the_end(corpus, tmp_path, monkeypatch, loader):
    from rigbench.curation import pipeline

    raw = make_raw(tmp_path / "raw", dict.fromkeys(RESUME_SUBSET))
    config = CurateConfig(workers=1, work=WorkConfig(loader=loader))
    streamed = {}
    finish = pipeline._Shards.finish

    def spy(self):
        streamed["files"] = finish(self)
        return streamed["files"]

    monkeypatch.setattr(pipeline._Shards, "finish", spy)
    curate(raw, tmp_path / "during", config)
    # The built-in loaders stream; asset ids other than the content ids fall back to the end.
    assert (streamed["files"] is None) == (loader is not None)
    monkeypatch.setattr(pipeline._Shards, "finish", lambda self: self.abort())
    curate(raw, tmp_path / "after", config)
    assert _shard_bytes(tmp_path / "during") == _shard_bytes(tmp_path / "after")
    ids = pq.read_table(tmp_path / "during" / "shards", columns=["asset_id"]).column(0).to_pylist()
    assert ids == sorted(ids) and len(ids) == 5  # RiggedSimple has too few joints


def test_ray_executor_writes_the_same_shards(corpus, tmp_path):
    ray = pytest.importorskip("ray", reason="ray is an optional extra: pip install 'rigbench[ray]'")
    raw = make_raw(tmp_path / "raw", {"khronos/CesiumMan.glb": None, "khronos/RiggedFigure.glb": None,
                                      "khronos/RiggedSimple.glb": None})
    local = curate(raw, tmp_path / "local", CurateConfig(workers=2))
    try:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    except Exception as err:  # no Ray runtime here: say so instead of failing
        pytest.skip(f"ray cannot start here: {err}")
    try:
        remote = curate(raw, tmp_path / "ray", CurateConfig(executor="ray"))
    finally:
        ray.shutdown()
    assert remote.counts == local.counts and remote.processed == 3
    for p in (tmp_path / "local" / "shards").iterdir():
        assert p.read_bytes() == (tmp_path / "ray" / "shards" / p.name).read_bytes()


def test_a_second_run_on_the_same_out_is_refused(tmp_path):
    import fcntl

    (tmp_path / "raw").mkdir()
    out = tmp_path / "out"
    out.mkdir()
    (out / ".cache").mkdir()
    with open(out / ".lock", "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        with pytest.raises(RigbenchError, match=r"writing this folder \(rigbench curate needs it alone\)"):
            curate(tmp_path / "raw", out)
    assert curate(tmp_path / "raw", out).counts["inputs"] == 0  # free again: an empty RAW is an empty dataset


def _labels(out: Path) -> dict:
    table = open_dataset(out).table(["asset_id", "labels", "groups"])
    return {r["asset_id"]: (r["labels"], r["groups"]) for r in table.to_pylist()}


def test_recurating_a_labelled_dataset_keeps_its_labels(tmp_path, capsys, monkeypatch):
    """Re-running curate used to drop the labels from every main-shard row (the split shards kept theirs)."""
    from rigbench.curation import pipeline
    from rigbench.dataset.generations import StaleError, check_labels_current, check_split_current
    from rigbench.synth.write import write_synth
    from rigbench.tokenization.token_shards import tokenize_dataset

    raw, out = tmp_path / "raw", tmp_path / "out"
    write_synth(raw / "a", 10, seed=4, formats=("glb",), posed=0.0)
    config = CurateConfig(workers=1)
    curate(raw, out, config)
    assert main(["split", str(out), "--test", "0.2"]) == 0
    assert main(["label", str(out)]) == 0
    labelled, fp = _labels(out), open_dataset(out).index["fingerprint"]
    assert all(lab is not None for lab, _ in labelled.values())

    summary = curate(raw, out, config)  # the same content again
    assert not summary.split_stale and "stale" not in summary.line()
    assert _labels(out) == labelled
    index = open_dataset(out).index
    assert index["fingerprint"] == fp and index["labels"]["unlabelled"] == 0 and summary.labels_kept == 10
    check_split_current(out)  # nothing changed: the split and its labels stay current
    check_labels_current(out)

    # Interrupted after the old index is gone: the saved labels survive to the next run.
    def stop(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(pipeline, "write_manifest", stop)
    with pytest.raises(KeyboardInterrupt):
        curate(raw, out, config)
    monkeypatch.undo()
    assert not (out / "index.json").exists() and (out / ".labels-carry.parquet").is_file()
    curate(raw, out, config)
    assert _labels(out) == labelled and not (out / ".labels-carry.parquet").exists()

    # New assets: the unchanged ones keep their labels; the dataset says `rigbench label` must rerun.
    write_synth(raw / "b", 3, seed=9, formats=("glb",), posed=0.0)
    capsys.readouterr()
    assert main(["curate", str(raw), str(out), "--workers", "1"]) == 0
    line = capsys.readouterr().out
    assert (f"the split is now stale: run `rigbench split {out}`; labels kept for 10 asset(s), 3 without: "
            f"then run `rigbench label {out}`") in line
    now = _labels(out)
    assert {a: v for a, v in now.items() if a in labelled} == labelled
    assert sum(lab is None for lab, _ in now.values()) == 3
    with pytest.raises(StaleError, match=re.escape(f"3 asset(s) have no labels since it was re-curated; "
                                                   f"run `rigbench label {out}`")):
        check_labels_current(out)
    with pytest.raises(StaleError, match="rigbench label"):
        tokenize_dataset(out, ["dfs"])
    with pytest.raises(StaleError, match="rigbench split"):
        check_split_current(out)
    assert main(["split", str(out)]) == 0 and main(["label", str(out)]) == 0
    check_labels_current(out)
    assert all(lab is not None for lab, _ in _labels(out).values())
