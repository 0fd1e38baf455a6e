import pytest

torch = pytest.importorskip("torch")

from rigbench.errors import RigbenchError  # noqa: E402
from rigbench.models.config import CONFIGS, ModelConfig, get_config  # noqa: E402
from rigbench.models.decoder import SkeletonModel  # noqa: E402


def test_opt_350m_is_the_papers_decoder_and_builds():
    c = CONFIGS["opt-350m"]
    assert (c.n_layer, c.n_embd, c.n_head, c.n_points) == (24, 1024, 16, 8192)
    with torch.device("meta"):  # no memory: parameter count only
        model = SkeletonModel(c)
    n_decoder = sum(p.numel() for name, p in model.named_parameters() if name.startswith("blocks."))
    # OPT-350M's 24 blocks hold ~302M; each of ours adds a 4.2M-parameter cross-attention.
    assert 24 * (12 * 1024**2 + 4 * 1024**2) * 0.99 < n_decoder < 24 * 17 * 1024**2
    assert 450e6 < model.n_params() < 600e6


def test_sizes_grow_and_conditioning_length():
    sizes = [SkeletonModel(CONFIGS[n]).n_params() for n in ("tiny", "small")]
    assert sizes[0] < 2e6 < sizes[1]
    assert CONFIGS["tiny"].n_cond == CONFIGS["tiny"].n_latents + 2
    assert CONFIGS["tiny"].n_density == 3


def test_get_config_overrides_and_round_trips():
    c = get_config("tiny", n_embd=64)
    assert c.n_embd == 64 and c.n_layer == CONFIGS["tiny"].n_layer
    assert ModelConfig.from_dict(c.to_dict()) == c
    with pytest.raises(RigbenchError, match="unknown model config 'huge'"):
        get_config("huge")
    with pytest.raises(RigbenchError, match="bad model config override"):
        get_config("tiny", n_embed=3)
    with pytest.raises(RigbenchError, match="unknown model config field"):
        ModelConfig.from_dict({"n_embed": 3})
    # A run saved before token features existed loads as it was trained: without them.
    old = {k: v for k, v in c.to_dict().items() if k != "token_features"}
    assert c.token_features and not ModelConfig.from_dict(old).token_features
