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
