"""A small curated + split dataset built by the real pipeline from synth assets (label/tokenize tests)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from rigbench.curation.pipeline import CurateConfig, curate
from rigbench.split.assign import SplitConfig, parse_amount
from rigbench.split.run import run_split
from rigbench.synth.write import write_synth


def build(root: Path) -> Path:
    """root/raw (14 synth files, glb + RigNet) curated into root/out (2 shards) and split 80/20."""
    write_synth(root / "raw", 14, seed=3, formats=("glb", "rignet"), posed=0.0)
    curate(root / "raw", root / "out", CurateConfig(workers=2, shard_bytes=3 << 20))
    run_split(root / "out", SplitConfig(test=parse_amount("0.2", "--test"),
                                        val=parse_amount("0", "--val", allow_zero=True)))
    return root


@pytest.fixture(scope="session")
def built(tmp_path_factory) -> Path:
    """The pristine build (raw/ and out/); never modified by tests: copy it (``fresh_out``)."""
    return build(tmp_path_factory.mktemp("labelled"))


@pytest.fixture
def fresh_out(built, tmp_path) -> Path:
    """A private copy of the unlabelled curated dataset, safe to modify."""
    out = tmp_path / "out"
    shutil.copytree(built / "out", out, ignore=shutil.ignore_patterns(".cache", ".lock"))
    return out
