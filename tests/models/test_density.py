import pytest

torch = pytest.importorskip("torch")

from rigbench.models.density import DensityInterval  # noqa: E402

EDGES = (0.0, 50.0, 150.0, 1024.0)


def test_initial_levels_are_the_papers():
    d = DensityInterval(EDGES, 8, tau=4.0)
    assert torch.allclose(d.edges(), torch.tensor(EDGES), atol=1e-3)
    levels = d.level(torch.tensor([5.0, 49.0, 51.0, 149.0, 151.0, 400.0])).tolist()
    assert levels == [0, 0, 1, 1, 2, 2]


def test_cutpoints_stay_monotone_and_outer_edges_fixed_for_any_parameters():
    d = DensityInterval(EDGES, 8)
    g = torch.Generator().manual_seed(0)
    for _ in range(50):
        with torch.no_grad():
            d.theta.copy_(torch.randn(3, generator=g) * 10)
        e = d.edges()
        assert (e[1:] > e[:-1]).all()
        assert e[0].item() == 0.0 and e[-1].item() == pytest.approx(1024.0)


def test_probabilities_sum_to_one_and_peak_in_the_right_bin():
    d = DensityInterval(EDGES, 8, tau=4.0)
    n = torch.tensor([0.0, 25.0, 100.0, 300.0, 2000.0, -10.0])
    p = d.probs(n)
    assert p.shape == (6, 3)
    assert torch.allclose(p.sum(-1), torch.ones(6), atol=1e-6)
    assert (p >= 0).all()
    assert p[1, 0] > 0.99 and p[2, 1] > 0.99 and p[3, 2] > 0.99
    # At a cutpoint the two neighbouring bins share the mass evenly.
    assert torch.allclose(d.probs(torch.tensor([50.0]))[0, :2], torch.tensor([0.5, 0.5]), atol=1e-3)


def test_gradients_reach_the_cutpoints_through_the_embedding():
    d = DensityInterval(EDGES, 8, tau=4.0)
    emb = d(torch.tensor([48.0, 52.0, 148.0]))  # near the cutpoints, where sigmoids have slope
    emb.pow(2).sum().backward()
    assert d.theta.grad is not None
    assert d.theta.grad.abs().sum() > 0
    assert d.emb.weight.grad.abs().sum() > 0


def test_hard_mode_is_the_argmax_level_and_still_passes_gradients():
    d = DensityInterval(EDGES, 8, tau=20.0)
    n = torch.tensor([10.0, 60.0, 149.0, 700.0])
    hard = d(n, hard=True)
    want = d.emb.weight[d.probs(n).argmax(-1)]
    assert torch.allclose(hard, want, atol=1e-6)
    soft = d(n, hard=False)
    assert not torch.allclose(soft, hard, atol=1e-4)  # tau 20 blurs 149 across two bins
    hard.sum().backward()
    assert d.theta.grad.abs().sum() > 0  # straight-through


def test_embed_level_is_the_level_embedding():
    d = DensityInterval(EDGES, 8)
    assert torch.equal(d.embed_level(torch.tensor([2, 0])), d.emb.weight[[2, 0]])


def test_bad_edges_are_rejected():
    with pytest.raises(ValueError, match="increasing"):
        DensityInterval((0.0, 50.0, 50.0, 100.0), 8)
