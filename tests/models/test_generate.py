import numpy as np
import pytest

torch = pytest.importorskip("torch")

from rigbench.models.config import get_config  # noqa: E402
from rigbench.models.decoder import SkeletonModel  # noqa: E402
from rigbench.models.generate import JointGrammar, generate, sample_next  # noqa: E402
from rigbench.skeleton import Skeleton  # noqa: E402
from rigbench.tokenization import get_tokenizer  # noqa: E402
from rigbench.tokenization.quantize import HALF  # noqa: E402


def _model(tok, seed=0, **kw):
    torch.manual_seed(seed)
    cfg = get_config("tiny", vocab_size=tok.vocab.size, n_points=64, n_embd=64, n_latents=8, block_size=400, **kw)
    return SkeletonModel(cfg).eval()


def _cond(model, B, seed=0):
    g = torch.Generator().manual_seed(seed)
    pts = torch.rand(B, 64, 3, generator=g) - 0.5
    nrm = torch.nn.functional.normalize(torch.randn(B, 64, 3, generator=g), dim=-1)
    with torch.no_grad():
        return model.condition(pts, nrm, torch.tensor([0, 2, 1][:B]), None, torch.tensor([0, 1, 2][:B]))[0]


def _bos(tok, B):
    return torch.full((B, 1), tok.vocab.bos, dtype=torch.int64)


def test_cached_greedy_equals_uncached_greedy():
    tok = get_tokenizer("semantic")
    model = _model(tok)
    cond = _cond(model, 2)
    for grammar in (None, JointGrammar(tok)):
        a = generate(model, cond, _bos(tok, 2), 60, grammar=grammar, greedy=True, use_cache=True)
        b = generate(model, cond, _bos(tok, 2), 60, grammar=grammar, greedy=True, use_cache=False)
        assert [x.tolist() for x in a] == [x.tolist() for x in b]
        assert all(len(x) > 0 for x in a)


def test_cached_logits_match_a_full_forward():
    tok = get_tokenizer("semantic")
    model = _model(tok)
    cond = _cond(model, 2)
    idx = torch.randint(0, 128, (2, 20), generator=torch.Generator().manual_seed(1))
    full = model.decode(cond, idx)
    from rigbench.models.decoder import KVCache

    cache = KVCache()
    first = model.decode(cond, idx[:, :5], cache)  # prefill of 5, then 5 + 1 + 9 (several at once, with a mask)
    mid = model.decode(cond, idx[:, 5:6], cache)
    rest = model.decode(cond, idx[:, 6:], cache)
    torch.testing.assert_close(torch.cat([first, mid, rest], 1), full, atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("scheme", ["semantic", "dfs", "semantic-bfs"])
def test_constrained_sampling_from_a_random_model_always_decodes_to_a_valid_tree(scheme):
    tok = get_tokenizer(scheme)
    grammar = JointGrammar(tok)
    gen = torch.Generator().manual_seed(0)
    n_joints = []
    for seed in range(4):
        model = _model(tok, seed=seed)
        cond = _cond(model, 3, seed)
        # High temperature: a random model then wanders over every token the mask lets through.
        for budget in (13, 50, 150):
            outs = generate(model, cond, _bos(tok, 3), budget, grammar=grammar, temperature=3.0, top_p=1.0,
                            generator=gen)
            for ids in outs:
                assert len(ids) <= budget
                assert ids[-1] == tok.vocab.eos  # EOS always reached, at a tuple boundary
                res = tok.decode(np.concatenate([[tok.vocab.bos], ids]), strict=True)  # raises on any guess
                assert res.ok and res.skeleton.parents[0] == -1
                n_joints.append(res.skeleton.n_joints)
    assert max(n_joints) > 5  # not trivially one-joint outputs


@pytest.mark.parametrize("scheme", ["semantic", "dfs"])
def test_joint_range_bounds_the_joint_count(scheme):
    tok = get_tokenizer(scheme)
    grammar = JointGrammar(tok)
    gen = torch.Generator().manual_seed(0)
    counts = {}
    for lo, hi in ((6, 9), (2, 3), (12, None)):
        model = _model(tok, seed=lo)
        cond = _cond(model, 3, lo)
        outs = generate(model, cond, _bos(tok, 3), 300, grammar=grammar, temperature=3.0, top_p=1.0,
                        generator=gen, joint_ranges=[(lo, hi)] * 3)
        n = [tok.decode(np.concatenate([[tok.vocab.bos], ids]), strict=True).skeleton.n_joints for ids in outs]
        assert all(ids[-1] == tok.vocab.eos for ids in outs)
        assert all(lo <= k and (hi is None or k <= hi) for k in n), (lo, hi, n)
        counts[(lo, hi)] = n
    # The masks themselves: below the floor no EOS, at the cap nothing but EOS.
    joint = [10, 10, 10, 10, 10, 10]
    prompt = [tok.vocab.bos] + ([tok.vocab.group] if tok.grouped else []) + joint
    s = grammar.start(prompt, (2, 3))
    assert not grammar.allowed(s, 100)[tok.vocab.eos] and grammar.allowed(s, 100)[: tok.bins].any()
    for t in [11, 10, 10, 10, 10, 10]:
        grammar.advance(s, t)
    assert grammar.allowed(s, 100)[tok.vocab.eos] and grammar.allowed(s, 100)[: tok.bins].any()
    for t in [12, 10, 10, 10, 10, 10]:
        grammar.advance(s, t)
    assert np.flatnonzero(grammar.allowed(s, 100)).tolist() == [tok.vocab.eos]


def test_constrained_continuation_of_a_main_bone_prefix_keeps_the_prefix():
    tok = get_tokenizer("semantic")
    joints = np.array([[0, 0, 0], [0, 0.1, 0], [0, 0.2, 0], [0.1, 0.2, 0]], float)
    main = Skeleton(joints, np.array([-1, 0, 1, 2], np.int32), tuple("abcd"))
    prefix = tok.encode_prefix(main)
    model = _model(tok, seed=3)
    cond = _cond(model, 2)
    prompt = torch.from_numpy(np.stack([prefix, prefix]))
    outs = generate(model, cond, prompt, 80, grammar=JointGrammar(tok), temperature=3.0,
                    generator=torch.Generator().manual_seed(0))
    for ids in outs:
        res = tok.continue_from_prefix(prefix, ids, strict=True)
        assert res.n_prefix == 4
        np.testing.assert_allclose(res.skeleton.joints[:4], joints, atol=HALF / 128)


def test_grammar_masks_follow_the_tuple_rules():
    tok = get_tokenizer("semantic")
    g = JointGrammar(tok)
    v = tok.vocab
    s = g.start([v.bos])
    assert np.flatnonzero(g.allowed(s, 100)).tolist() == [v.group]  # a grouped sequence opens with GROUP
    g.advance(s, v.group)
    m = g.allowed(s, 100)
    assert not m[v.group] and not m[v.eos] and m[:128].all()
    for t in (5, 6, 7):
        g.advance(s, t)
    assert np.flatnonzero(g.allowed(s, 100)).tolist() == [5]  # the root repeats its x
    for t in (5, 6, 7):
        g.advance(s, t)
    m = g.allowed(s, 100)
    assert m[v.eos] and m[v.group] and m[:128].all()
    for t in (9, 6):
        g.advance(s, t)
    assert g.allowed(s, 100)[7]  # (9, 6, 7) is a new voxel
    g.advance(s, 7)
    assert np.flatnonzero(g.allowed(s, 100)).tolist() == [5]  # parent x of an emitted joint
    assert np.flatnonzero(g.allowed(g.start([v.bos, v.group, 5, 6, 7, 5, 6, 7]), 6)).tolist() == [v.eos]
    with pytest.raises(ValueError, match="6-token"):
        JointGrammar(get_tokenizer("bones"))


def test_top_p_keeps_only_the_nucleus():
    logits = torch.log(torch.tensor([[0.6, 0.3, 0.05, 0.05]]))
    g = torch.Generator().manual_seed(0)
    picks = {int(sample_next(logits, top_p=0.5, generator=g)) for _ in range(50)}
    assert picks == {0}
    picks = {int(sample_next(logits, top_p=0.85, generator=g)) for _ in range(200)}
    assert picks == {0, 1}
    assert int(sample_next(logits, greedy=True)) == 0
