import re
import shutil

import pytest

from rigbench.dataset.generations import dataset_fingerprint, split_fingerprint
from rigbench.errors import RigbenchError
from rigbench.split.assign import Amount, SplitConfig
from rigbench.split.run import run_split

from ..split.split_synth import synth_assets, write_dataset


def test_fingerprints_follow_content_not_runs(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    write_dataset(a, synth_assets(40, seed=3))
    shutil.copytree(a, b)
    assert dataset_fingerprint(a) == dataset_fingerprint(b)
    assert len(dataset_fingerprint(a)) == 64
    with pytest.raises(RigbenchError, match="splits"):
        split_fingerprint(a)
    run_split(a, SplitConfig(test=Amount(fraction=0.25)))
    run_split(b, SplitConfig(test=Amount(fraction=0.25)))
    assert split_fingerprint(a) == split_fingerprint(b)
    run_split(b, SplitConfig(test=Amount(fraction=0.5)), fresh=True)
    assert split_fingerprint(a) != split_fingerprint(b)
    assert dataset_fingerprint(a) == dataset_fingerprint(b)


def _grow(root, n):
    """The same folder re-curated with more content (the first assets unchanged): new shards and index."""
    write_dataset(root, synth_assets(n, seed=3))


def test_a_stale_split_is_refused_by_every_reader_until_split_refreshes_it(tmp_path, capsys):
    from rigbench.cli import main
    from rigbench.dataset.generations import StaleError
    from rigbench.dataset.reader import split_files
    from rigbench.split.run import read_previous
    from rigbench.tokenization.dataset_ops import label_dataset
    from rigbench.tokenization.token_shards import tokenize_dataset

    root = tmp_path / "ds"
    write_dataset(root, synth_assets(40, seed=3))
    run_split(root, SplitConfig(test=Amount(fraction=0.25)))
    old = read_previous(root / "splits" / "split.parquet")
    split_files(root, "test")  # current
    assert main(["baseline", "centroid", str(root), "--out", str(tmp_path / "preds")]) == 0
    _grow(root, 52)
    refresh = f"run `rigbench split {root}`"
    for read in (lambda: split_files(root, "test"), lambda: tokenize_dataset(root, ["dfs"], split="train"),
                 lambda: label_dataset(root)):
        with pytest.raises(StaleError, match=re.escape(refresh)):
            read()
    capsys.readouterr()
    for argv in (["score", str(tmp_path / "preds"), "--gt", str(root), "--out", str(tmp_path / "r.parquet")],
                 ["baseline", "retrieval", str(root), "--out", str(tmp_path / "p2")],
                 ["tokenize", str(root), "--scheme", "dfs", "--split", "train"]):
        assert main(argv) == 1, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "stale split" in err[0] and refresh in err[0], argv
    assert not (tmp_path / "r.parquet").exists() and not (tmp_path / "p2").exists()
    assert main(["split", str(root)]) == 0  # keeps the old assignment of the assets still present
    new = read_previous(root / "splits" / "split.parquet")
    assert len(new) == 52 and all(new[a] == s for a, s in old.items())
    assert len(split_files(root, "train")) >= 1
    assert tokenize_dataset(root, ["dfs"], split="train").rows == sum(s == "train" for s in new.values())


def test_a_split_made_before_fingerprints_is_checked_by_its_index_checksum(tmp_path):
    import json

    from rigbench.dataset.generations import StaleError, check_split_current

    root = tmp_path / "ds"
    write_dataset(root, synth_assets(30, seed=1))
    run_split(root, SplitConfig(test=Amount(fraction=0.25)))
    index_path = root / "splits" / "index.json"
    index = json.loads(index_path.read_text())
    index["source"].pop("fingerprint")  # as an older rigbench wrote it
    index_path.write_text(json.dumps(index))
    check_split_current(root)
    _grow(root, 31)
    with pytest.raises(StaleError, match="rigbench split"):
        check_split_current(root)


def test_token_shards_record_their_generation_and_a_stale_set_is_refused(tmp_path):
    from rigbench.dataset.generations import StaleError, dataset_fingerprint, split_fingerprint
    from rigbench.tokenization.token_shards import token_set, tokenize_dataset

    root = tmp_path / "ds"
    write_dataset(root, synth_assets(30, seed=1))
    run_split(root, SplitConfig(test=Amount(fraction=0.25)))
    tokenize_dataset(root, ["dfs"], split="train", write=True)
    ds = token_set(root, "dfs")
    assert ds.index["source"]["dataset"] == dataset_fingerprint(root)
    assert ds.index["source"]["split"] == split_fingerprint(root)
    run_split(root, SplitConfig(test=Amount(fraction=0.5)), fresh=True)
    with pytest.raises(StaleError, match=re.escape(f"rigbench tokenize {root} --scheme dfs --bins 128 --split train")):
        token_set(root, "dfs")
    tokenize_dataset(root, ["dfs"], bins=64, write=True)  # the curated shards, no split
    assert token_set(root, "dfs", 64).index["source"]["split"] is None
    _grow(root, 33)
    with pytest.raises(StaleError, match="earlier curation"):
        token_set(root, "dfs", 64)


def test_labelling_keeps_the_fingerprint_and_the_split_current(tmp_path):
    from rigbench.dataset.generations import check_labels_current, check_split_current
    from rigbench.tokenization.dataset_ops import label_dataset

    root = tmp_path / "ds"
    write_dataset(root, synth_assets(30, seed=1))
    run_split(root, SplitConfig(test=Amount(fraction=0.25)))
    fp = dataset_fingerprint(root)
    label_dataset(root)  # rewrites every shard (new checksums)
    assert dataset_fingerprint(root) == fp
    index = check_split_current(root)
    assert index["labels"]["fingerprint"] == fp and index["source"]["fingerprint"] == fp
    check_labels_current(root)
