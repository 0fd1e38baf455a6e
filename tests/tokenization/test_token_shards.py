"""``rigbench tokenize``: length statistics, collisions and token shards on a real curated dataset."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from rigbench.cli import main
from rigbench.dataset.reader import open_dataset
from rigbench.errors import RigbenchError, TokenizationError
from rigbench.schema import TOKEN_SCHEMA
from rigbench.tokenization import SCHEMES, get_tokenizer
from rigbench.tokenization.dataset_ops import label_dataset, row_skeleton
from rigbench.tokenization.quantize import quantize
from rigbench.tokenization.token_shards import parse_schemes, token_set, tokenize_dataset


@pytest.fixture
def labelled(fresh_out):
    label_dataset(fresh_out)
    return fresh_out


def _rows(out, split=None):
    ds = open_dataset(out, index_dir="splits") if split else open_dataset(out)
    rows = ds.table(["asset_id", "category", "joints", "parents", "names", "labels", "n_joints"]).to_pylist()
    if split:
        assignment = pq.read_table(out / "splits" / "split.parquet").to_pylist()
        ids = {a["asset_id"] for a in assignment if a["split"] == split}
        rows = [r for r in rows if r["asset_id"] in ids]
    return rows


def _edges(sk) -> set:
    q = [tuple(v) for v in quantize(sk.joints, 128).tolist()]
    return {(q[int(p)], q[k]) for k, p in enumerate(sk.parents) if p >= 0}


def test_parse_schemes():
    assert parse_schemes(["all"]) == list(SCHEMES)
    assert parse_schemes(["bones,dfs", "semantic"]) == ["semantic", "dfs", "bones"]  # SCHEMES order
    with pytest.raises(TokenizationError, match="unknown tokenization scheme 'bpe'"):
        parse_schemes(["semantic", "bpe"])


def test_stats_match_the_sequence_formulas(labelled):
    summary = tokenize_dataset(labelled, ["all"], 128, max_len=400)
    rows = _rows(labelled)
    n = np.array([r["n_joints"] for r in rows])
    d = {s["scheme"]: s for s in summary.describe()["schemes"]}
    assert summary.rows == 14 and summary.labelled_here == 0
    dfs = 6 * n + 2  # BOS + 6 per joint + EOS
    assert d["dfs"]["mean"] == pytest.approx(dfs.mean(), abs=0.01) and d["bfs"]["max"] == dfs.max()
    assert d["dfs"]["p50"] == np.median(dfs) and d["dfs"]["p95"] == pytest.approx(np.percentile(dfs, 95))
    assert d["dfs"]["too_long"] == int((dfs > 400).sum()) > 0
    assert d["bones"]["max"] == 6 * (n.max() - 1) + 2
    fits = n <= 127  # parent-index: at most B - 1 joints
    assert d["parent-index"]["sequences"] == fits.sum() < len(n)
    assert d["parent-index"]["mean"] == pytest.approx((4 * n[fits] + 2).mean(), abs=0.01)
    assert d["parent-index"]["too_long"] == (~fits).sum() + ((4 * n[fits] + 2) > 400).sum()
    sem = [len(get_tokenizer("semantic", 128).encode(row_skeleton(r), r["labels"], r["category"])) for r in rows]
    assert d["semantic"]["mean"] == pytest.approx(np.mean(sem), abs=0.01)
    assert d["semantic"]["mean"] > d["dfs"]["mean"]  # group tokens: at least one per skeleton
    # collisions: assets whose quantized joints repeat a voxel
    clash = sum(len(np.unique(quantize(np.asarray(r["joints"]), 128), axis=0)) < r["n_joints"] for r in rows)
    assert summary.collision_rate == pytest.approx(clash / len(rows))
    coarse = tokenize_dataset(labelled, ["dfs"], 8)
    assert coarse.collision_rate > summary.collision_rate



def test_unlabelled_dataset_gives_the_same_tokens(built, tmp_path):
    import shutil

    a, b = tmp_path / "a", tmp_path / "b"
    shutil.copytree(built / "out", a, ignore=shutil.ignore_patterns(".cache", ".lock"))
    shutil.copytree(a, b)
    label_dataset(b)
    s_a = tokenize_dataset(a, ["semantic"], 64, write=True)
    s_b = tokenize_dataset(b, ["semantic"], 64, write=True)
    assert s_a.labelled_here == 14 and s_b.labelled_here == 0
    ta = pq.read_table(a / "tokens" / "semantic-64" / "tokens-00000.parquet")
    tb = pq.read_table(b / "tokens" / "semantic-64" / "tokens-00000.parquet")
    assert ta.equals(tb)
    name = "semantic-64/tokens-00000.parquet"
    assert (a / "tokens" / name).read_bytes() == (b / "tokens" / name).read_bytes()  # byte-reproducible


def test_write_token_shards(labelled):
    summary = tokenize_dataset(labelled, ["semantic", "parent-index"], 128, split="train", write=True)
    rows = {r["asset_id"]: r for r in _rows(labelled, "train")}
    assert summary.rows == len(rows) == 11
    for scheme in ("semantic", "parent-index"):
        folder = labelled / "tokens" / f"{scheme}-128"
        index = json.loads((folder / "index.json").read_text())
        assert index["kind"] == "tokens" and index["tokenizer"]["scheme"] == scheme and index["split"] == "train"
        assert index["tokenizer"]["range"] == [-0.5625, 0.5625]  # the mesh box + 1/16 a side the bins span
        tables = []
        for f in index["files"]:
            p = folder / f["path"]
            assert hashlib.sha256(p.read_bytes()).hexdigest() == f["sha256"] and p.stat().st_size == f["bytes"]
            tables.append(pq.read_table(p))
        table = tables[0]
        assert table.schema.equals(TOKEN_SCHEMA) and str(table.schema.field("tokens").type) == "list<item: int16>"
        assert index["counts"]["rows"] == table.num_rows == summary.schemes[scheme].describe()["sequences"]
        tok = get_tokenizer(scheme, 128)
        checked = 0
        for r in table.to_pylist():
            assert r["split"] == "train" and r["n_tokens"] == len(r["tokens"])
            src = rows[r["asset_id"]]
            sk = row_skeleton(src)
            ids = np.asarray(r["tokens"], dtype=np.int64)
            assert np.array_equal(ids, tok.encode(sk, src["labels"], src["category"]))
            if not tok.collisions(sk):  # round trip: the same tree of voxels, up to the joint order
                dec = tok.decode(ids, strict=True).skeleton
                assert dec.n_joints == sk.n_joints
                assert _edges(dec) == _edges(sk)
                checked += 1
        assert checked >= 5
    assert not list((labelled / "tokens").glob(".*"))  # no temporaries left
    token_set(labelled, "semantic", 128)  # current: opens
    path = labelled / "tokens" / "semantic-128" / "index.json"
    index = json.loads(path.read_text())
    index["tokenizer"]["range"] = [-0.5, 0.5]
    path.write_text(json.dumps(index))
    with pytest.raises(RigbenchError, match=r"were quantized over \[-0.5, 0.5\].*run `rigbench tokenize"):
        token_set(labelled, "semantic", 128)
    index["tokenizer"]["range"] = "wide"  # a hand-edited index: refused the same way, no traceback
    path.write_text(json.dumps(index))
    with pytest.raises(RigbenchError, match=r"were quantized over 'wide'"):
        token_set(labelled, "semantic", 128)


def test_bad_input_is_one_line(labelled, tmp_path, capsys):
    cases = [
        (["tokenize", str(tmp_path / "nope")], "no such dataset folder"),
        (["tokenize", str(labelled), "--scheme", "bpe"], "unknown tokenization scheme 'bpe'"),
        (["tokenize", str(labelled), "--bins", "1"], "bins must be in [2, 32000], got 1"),
        (["tokenize", str(labelled), "--split", "holdout"], "split 'holdout' has no shards"),
        (["tokenize", str(labelled), "--max-len", "0"], "--max-len must be >= 1"),
    ]
    for argv, message in cases:
        assert main(argv) == 1, argv
        err = capsys.readouterr().err.strip()
        assert message in err and "\n" not in err, (argv, err)
    open_dataset(labelled).files[0].unlink()  # a split dataset's rows are its split shards
    assert main(["tokenize", str(labelled)]) == 1
    assert "half-written dataset" in capsys.readouterr().err
    with pytest.raises(RigbenchError, match="not a complete rigbench dataset"):
        tokenize_dataset(tmp_path, ["semantic"], 128)


def test_cli_table_and_json(labelled, capsys):
    assert main(["tokenize", str(labelled), "--scheme", "all", "--bins", "64"]) == 0
    out = capsys.readouterr().out
    for scheme in SCHEMES:
        assert f" {scheme} " in out
    assert out.rstrip().splitlines()[-1].startswith("tokenized 14 assets")
    assert main(["tokenize", str(labelled), "--scheme", "dfs", "--json", "--write"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["bins"] == 128 and [s["scheme"] for s in got["schemes"]] == ["dfs"]
    assert (labelled / "tokens" / "dfs-128" / "index.json").is_file()
