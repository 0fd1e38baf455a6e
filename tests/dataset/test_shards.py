"""Shard, manifest and index writing; the results cache; the dataset reader."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from rigbench.curation.cache import ResultCache
from rigbench.curation.work import FileResult, WorkConfig
from rigbench.dataset.reader import open_dataset
from rigbench.dataset.rows import row_batch, row_nbytes, rows_table
from rigbench.dataset.shards import ROW_GROUP_ROWS, ShardStream, parse_size, write_index, write_manifest, write_shards
from rigbench.errors import RigbenchError
from rigbench.schema import MANIFEST_SCHEMA, SCHEMA_VERSION, SHARD_SCHEMA


def fake_row(k: int, n_points: int = 16) -> dict:
    rng = np.random.default_rng(k)
    j = 6
    return {
        "asset_id": f"{k:064x}", "format": "gltf", "category": "humanoid", "category_confidence": 0.5,
        "category_source": "inferred", "n_joints": j, "joints": rng.random((j, 3)) - 0.5,
        "parents": np.array([-1, 0, 1, 2, 3, 4], np.int32), "names": [f"j{i}" for i in range(j)],
        "labels": None, "groups": None, "vertices": rng.random((8, 3)) - 0.5,
        "faces": np.array([[0, 1, 2], [2, 3, 4]], np.int32), "skin_vertex": np.arange(8, dtype=np.int32),
        "skin_joint": np.zeros(8, np.int32), "skin_weight": np.ones(8, np.float32), "center": [0.0, 1.0, 0.0],
        "scale": 1.8, "points": rng.random((n_points, 3)) - 0.5, "normals": rng.random((n_points, 3)),
        "n_trees": 1, "flags": ["unused_joints"], "warnings": [],
    }


def test_row_batch_matches_the_shard_schema_and_values():
    row = fake_row(1)
    batch = row_batch(row, source="a/b.glb", group_id="g")
    assert batch.schema.equals(SHARD_SCHEMA, check_metadata=True)
    got = batch.to_pylist()[0]
    assert got["source"] == "a/b.glb" and got["group_id"] == "g" and got["labels"] is None
    np.testing.assert_allclose(np.array(got["joints"]), row["joints"], rtol=1e-6)
    assert got["faces"] == [[0, 1, 2], [2, 3, 4]]


def _variants() -> list[dict]:
    """Fake rows with every nullable column null in some rows, set in others, and unicode names."""
    rows = []
    for k in range(7):
        row = fake_row(k, n_points=3 + k)
        if k % 2:
            row.update(labels=[f"l{i}" for i in range(6)], category_source=None, category_confidence=None)
        if k % 3 == 1:
            row.update(skin_vertex=None, skin_joint=None, skin_weight=None, flags=None)
        if k == 4:
            row.update(names=["腰", "左ひじ", "tête", "j3", "", "j5"], warnings=["dropped 2 bones"],
                       groups=["main"] * 6)
        rows.append(row)
    return rows


def test_row_nbytes_is_the_batch_size():
    for row in _variants():
        assert row_nbytes(row, "a/b.glb", "g-1") == row_batch(row, "a/b.glb", "g-1").nbytes


def test_rows_table_equals_the_concatenated_row_batches_and_writes_the_same_bytes(tmp_path):
    import pyarrow as pa

    rows = _variants()
    full = [{**r, "source": f"s{i}", "group_id": "g"} for i, r in enumerate(rows)]
    want = pa.Table.from_batches([row_batch(r, f"s{i}", "g") for i, r in enumerate(rows)])
    got = rows_table(full)
    assert got.schema.equals(SHARD_SCHEMA, check_metadata=True) and got.equals(want)
    for part in ([full[0], full[2]], [full[1], full[3]]):  # all set, all null: the one-array paths
        assert rows_table(part).equals(pa.Table.from_batches([row_batch(r, r["source"], "g") for r in part]))
    a = write_shards(tmp_path / "a", [(1, lambda r=r: r, {}) for r in full], 1 << 30)
    b = write_shards(tmp_path / "b", [(1, lambda i=i, r=r: pa.Table.from_batches([row_batch(r, f"s{i}", "g")]), {})
                                      for i, r in enumerate(rows)], 1 << 30)
    assert a == b


def test_cache_round_trip_and_key_depends_on_config(tmp_path):
    cache = ResultCache(tmp_path, WorkConfig().key())
    r = FileResult("x.glb", "c" * 64, "accepted", asset_id="c" * 64, n_joints=6, row=fake_row(2))
    cache.put(r)
    got = cache.get("c" * 64)
    assert got.status == "accepted" and got.n_joints == 6 and got.row_bytes > 0 and got.row is None
    row = cache.row("c" * 64)
    for name, value in fake_row(2).items():  # every value back, arrays bit for bit
        got = row[name]
        assert (got.tobytes() == np.ascontiguousarray(value).tobytes() and got.shape == np.shape(value)
                if isinstance(value, np.ndarray) else got == value), name
    assert row_nbytes(row) == r.row_bytes == row_batch(fake_row(2)).nbytes
    assert cache.get("d" * 64) is None
    (cache.dir / ("e" * 64 + ".row")).write_bytes(b"half a file")
    assert cache.get("e" * 64) is None  # damaged entries are recomputed, not trusted
    assert WorkConfig(min_joints=5).key() != WorkConfig(min_joints=6).key()
    assert WorkConfig().key() == WorkConfig().key()


def _write(out, n, target):
    import pyarrow as pa

    rows = [(row_batch(fake_row(k)).nbytes, (lambda k=k: pa.Table.from_batches([row_batch(fake_row(k), f"f{k}", "g")])))
            for k in range(n)]
    return write_shards(out, rows, target)


def test_shards_split_by_size_small_row_groups_and_identical_bytes(tmp_path):
    one = row_batch(fake_row(0)).nbytes
    entries = _write(tmp_path / "a", 70, target=one * 40)
    assert [e["rows"] for e in entries] == [40, 30]
    assert [e["path"] for e in entries] == ["shards/data-00000.parquet", "shards/data-00001.parquet"]
    meta = pq.ParquetFile(tmp_path / "a" / entries[0]["path"]).metadata
    assert max(meta.row_group(i).num_rows for i in range(meta.num_row_groups)) == ROW_GROUP_ROWS
    table = pq.read_table(tmp_path / "a" / entries[0]["path"])
    assert table.schema.equals(SHARD_SCHEMA, check_metadata=True)
    assert table.column("source").to_pylist()[:2] == ["f0", "f1"]
    again = _write(tmp_path / "b", 70, target=one * 40)
    assert [e["sha256"] for e in again] == [e["sha256"] for e in entries]
    # A smaller rerun into the same folder removes the shard it no longer writes.
    fewer = _write(tmp_path / "a", 10, target=one * 40)
    assert len(fewer) == 1 and not (tmp_path / "a" / "shards" / "data-00001.parquet").exists()


def test_row_batch_builds_the_arrays_pa_array_builds():
    import pyarrow as pa

    row = fake_row(3)
    row["labels"] = ["spine"] * 6
    batch = row_batch(row, source="a/b.glb", group_id="g")
    want = pa.RecordBatch.from_pylist([{**{k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in row.items()},
                                        "source": "a/b.glb", "group_id": "g"}], schema=SHARD_SCHEMA)
    assert batch.equals(want)


def test_shard_stream_writes_the_bytes_of_write_shards_and_abort_leaves_no_temporary(tmp_path):
    import pyarrow as pa

    one = row_batch(fake_row(0)).nbytes
    entries = _write(tmp_path / "a", 70, target=one * 40)
    stream = ShardStream(tmp_path / "b", one * 40)
    for k in range(70):
        stream.put((one, lambda k=k: pa.Table.from_batches([row_batch(fake_row(k), f"f{k}", "g")])))
    assert stream.finish() == entries
    stopped = ShardStream(tmp_path / "c", one * 40)
    stopped.put((one, lambda: pa.Table.from_batches([row_batch(fake_row(0), "f0", "g")])))
    stopped.abort()
    assert list((tmp_path / "c" / "shards").iterdir()) == []
    broken = ShardStream(tmp_path / "d", one * 40)
    broken.put((one, lambda: 1 / 0))  # the writer's error reaches the caller
    with pytest.raises(ZeroDivisionError):
        broken.finish()


def test_open_dataset_checks_the_index(tmp_path):
    with pytest.raises(RigbenchError, match="no such dataset folder"):
        open_dataset(tmp_path / "nope")
    entries = _write(tmp_path, 3, target=1 << 30)
    manifest = write_manifest(tmp_path, [{"path": "b", "status": "rejected", "reason": "x"},
                                         {"path": "a", "status": "accepted"}])
    with pytest.raises(RigbenchError, match=f"{tmp_path}: not a complete rigbench dataset"):
        open_dataset(tmp_path)
    write_index(tmp_path, {"inputs": 2}, entries, manifest)
    ds = open_dataset(tmp_path, verify=True)
    assert ds.table(columns=["asset_id"]).num_rows == 3
    assert [r["n_joints"] for r in ds.rows(columns=["n_joints"])] == [6, 6, 6]
    m = ds.manifest()
    assert m.schema.equals(MANIFEST_SCHEMA) and m.column("path").to_pylist() == ["a", "b"]
    index = json.loads((tmp_path / "index.json").read_text())
    assert index["kind"] == "curated" and index["schema_version"] == SCHEMA_VERSION == 2
    assert index["files"][0]["rows"] == 3
    (tmp_path / entries[0]["path"]).write_bytes(b"truncated")
    with pytest.raises(RigbenchError, match=r"half-written dataset: shards/data-00000\.parquet has 9 bytes"):
        open_dataset(tmp_path)


@pytest.mark.parametrize(("text", "value"), [("256MB", 256 << 20), ("1.5GiB", 3 << 29), ("4096", 4096),
                                             ("2k", 2048)])
def test_parse_size(text, value):
    assert parse_size(text) == value


def test_parse_size_rejects_garbage():
    with pytest.raises(ValueError, match="not a size"):
        parse_size("lots")


@pytest.mark.parametrize(("values", "type_"), [
    (["a", None, "ünï", ""], "string"), ([], "string"), ([1, None, -3], "int32"), ([0.5, None], "float64"),
    ([1.25, 2.0], "float32"), ([None, None], "string"),
])
def test_py_array_equals_pa_array(values, type_):
    import pyarrow as pa

    from rigbench.dataset.shards import py_array

    t = getattr(pa, type_)()
    got, want = py_array(values, t), pa.array(values, t)
    assert got.equals(want) and got.null_count == want.null_count
    assert (got.buffers()[0] is None) == (want.buffers()[0] is None)  # no bitmap without nulls, as pa.array


def test_py_table_writes_the_same_manifest_bytes_as_from_pylist(tmp_path):
    import pyarrow as pa

    from rigbench.dataset.shards import py_table

    records = [{"path": "b.fbx", "asset_id": "ab", "format": "fbx", "status": "accepted", "n_joints": 7,
                "load_s": 0.25, "total_s": 0.5},
               {"path": "a.txt", "status": "not_an_asset", "reason": "not_an_asset", "detail": "a texture ✓"}]
    for name, table in (("ours", py_table(records, MANIFEST_SCHEMA)),
                        ("arrow", pa.Table.from_pylist(records, schema=MANIFEST_SCHEMA))):
        pq.write_table(table, tmp_path / f"{name}.parquet", compression="zstd")
    assert (tmp_path / "ours.parquet").read_bytes() == (tmp_path / "arrow.parquet").read_bytes()


def test_building_and_writing_rows_never_imports_pandas(tmp_path):
    # pa.array's first call imports pandas (~0.5 s in each worker process).
    import subprocess
    import sys

    code = ("import sys, pathlib; from tests.dataset.test_shards import fake_row; "
            "from rigbench.curation.cache import ResultCache; from rigbench.dataset.shards import write_shards; "
            "from rigbench.curation.work import FileResult; "
            f"c = ResultCache(pathlib.Path({str(tmp_path)!r}), 'k'); "
            "c.put(FileResult('a', 'c1', 'accepted', row=fake_row(1))); "
            "write_shards(pathlib.Path(%r), [(1, lambda: c.row('c1'), {'source': 'a', 'group_id': 'g'})], 1 << 20); "
            "print('pandas' in sys.modules)") % str(tmp_path)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
    assert len(pq.read_table(tmp_path / "shards" / "data-00000.parquet")) == 1
