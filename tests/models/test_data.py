from itertools import islice

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from rigbench.errors import RigbenchError  # noqa: E402
from rigbench.models.data import (  # noqa: E402
    Augment,
    ShardStream,
    StreamState,
    cls_of,
    example_from_row,
    iter_rows,
    split_files,
)
from rigbench.tokenization import get_tokenizer  # noqa: E402

from .shards import write_split_dataset  # noqa: E402


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return write_split_dataset(tmp_path_factory.mktemp("ds"), 8, 2)


def _stream(ds, **kw):
    return ShardStream(split_files(ds, "train"), get_tokenizer("semantic"), n_points=64, block_size=1536, seed=0, **kw)


def test_stream_is_seeded_and_resumes_at_its_state(dataset):
    ids = [(ex.asset_id, ex.ids.tolist()) for ex, _ in islice(_stream(dataset).rows(StreamState()), 11)]
    again = [(ex.asset_id, ex.ids.tolist()) for ex, _ in islice(_stream(dataset).rows(StreamState()), 11)]
    assert ids == again
    assert len({a for a, _ in ids[:8]}) == 8  # one epoch visits every row once
    rows = list(islice(_stream(dataset).rows(StreamState()), 5))
    state = rows[4][1]
    resumed = [(ex.asset_id, ex.ids.tolist()) for ex, _ in islice(_stream(dataset).rows(state), 6)]
    assert resumed == ids[5:11]


def test_ranks_read_disjoint_shards(dataset):
    a = {ex.asset_id for ex, _ in islice(_stream(dataset, rank=0, world=2).rows(StreamState()), 4)}
    b = {ex.asset_id for ex, _ in islice(_stream(dataset, rank=1, world=2).rows(StreamState()), 4)}
    assert len(a) == len(b) == 4 and not a & b
    # 2 shards of one 4-row group each: with 4 ranks every rank reads its own rows of each group.
    seen = [{ex.asset_id for ex, _ in islice(_stream(dataset, rank=r, world=4).rows(StreamState()), 2)}
            for r in range(4)]
    assert all(len(s) == 2 for s in seen) and len(set().union(*seen)) == 8
    with pytest.raises(RigbenchError, match="rank 8 of 9"):
        _stream(dataset, rank=8, world=9)  # 8 rows cannot feed 9 ranks


def test_augmentation_rotates_about_y_and_keeps_heights(dataset):
    row = next(iter_rows(split_files(dataset, "train")))
    tok = get_tokenizer("semantic")
    rng = np.random.default_rng(0)
    plain = example_from_row(row, tok, 64, np.random.default_rng(0), Augment.none())
    turned = example_from_row(row, tok, 64, rng, Augment(scale=(1.0, 1.0), translate=0.0, rotate_deg=90.0))
    assert plain.points.shape == (64, 3) and plain.ids[0] == tok.vocab.bos and plain.ids[-1] == tok.vocab.eos
    np.testing.assert_allclose(turned.points[:, 1], plain.points[:, 1], atol=1e-6)  # Y untouched
    np.testing.assert_allclose(np.linalg.norm(turned.points[:, [0, 2]], axis=1),
                               np.linalg.norm(plain.points[:, [0, 2]], axis=1), atol=1e-5)
    assert not np.allclose(turned.points, plain.points)
    np.testing.assert_allclose(np.linalg.norm(turned.normals, axis=1), 1.0, atol=1e-5)


def test_cls_classes():
    assert cls_of("humanoid", ("pelvis", "spine", "head"), "humanoid") == 0
    assert cls_of("humanoid", ("pelvis", "spine", "hair"), "humanoid") == 1
    assert cls_of("tetrapod", ("pelvis", "spine"), "tetrapod") == 2


def test_long_sequences_are_skipped_and_counted(dataset):
    s = ShardStream(split_files(dataset, "train"), get_tokenizer("semantic"), n_points=64, block_size=200, seed=0)
    kept = [ex for ex, _ in islice(s.rows(StreamState()), 3)]
    assert all(len(ex.ids) <= 200 for ex in kept) and s.skipped > 0
    tiny = ShardStream(split_files(dataset, "train"), get_tokenizer("semantic"), n_points=64, block_size=10, seed=0)
    with pytest.raises(RigbenchError, match="every row was skipped"):
        next(tiny.rows(StreamState()))


def test_length_buckets_cut_padding_and_resume_inside_a_pool(dataset):
    def run(state, n, pool):
        out = list(islice(_stream(dataset).batches(2, state, pool=pool), n))
        return [b["idx"].tolist() for b, _ in out], [s for _, s in out]

    plain, _ = run(StreamState(), 8, 1)
    bucketed, states = run(StreamState(), 8, 4)
    pad = get_tokenizer("semantic").vocab.pad
    waste = lambda batches: sum(sum(t == pad for t in row) for b in batches for row in b)  # noqa: E731
    assert waste(bucketed) < waste(plain)
    assert states[1].batch == 2 and states[3].batch == 0  # inside the first pool of 4 batches, then past it
    again, _ = run(states[1], 6, 4)
    assert again == bucketed[2:]
