import pytest

torch = pytest.importorskip("torch")

from rigbench.errors import RigbenchError  # noqa: E402
from rigbench.models.config import get_config  # noqa: E402
from rigbench.models.decoder import SkeletonModel  # noqa: E402
from rigbench.models.encoder import FourierFeatures, ShapeEncoder  # noqa: E402

CFG = get_config("tiny", n_points=32, n_embd=32, n_latents=4, n_head=2)


def test_encoder_maps_a_point_cloud_to_latent_tokens_independent_of_point_order():
    enc = ShapeEncoder(CFG).eval()
    g = torch.Generator().manual_seed(0)
    pts, nrm = torch.rand(2, 32, 3, generator=g) - 0.5, torch.randn(2, 32, 3, generator=g)
    out = enc(pts, nrm)
    assert out.shape == (2, 4, 32)
    perm = torch.randperm(32, generator=g)
    torch.testing.assert_close(enc(pts[:, perm], nrm[:, perm]), out, atol=1e-5, rtol=1e-5)
    assert not torch.allclose(out[0], out[1])  # two shapes, two encodings


def test_fourier_features():
    f = FourierFeatures(2)
    x = torch.tensor([[[0.25, 0.0, -0.5]]])
    y = f(x)
    assert y.shape == (1, 1, 3 + 12) and f.out_dim == 15
    torch.testing.assert_close(y[0, 0, :3], x[0, 0])
    assert y[0, 0, 3].item() == pytest.approx(torch.sin(torch.tensor(0.25 * torch.pi)).item())


def test_local_encoder_checkpoint_is_loaded_at_build(tmp_path):
    from safetensors.torch import save_file

    torch.manual_seed(1)
    source = ShapeEncoder(CFG)
    path = tmp_path / "encoder.safetensors"
    save_file({k: v.contiguous() for k, v in source.state_dict().items()}, str(path))
    torch.manual_seed(2)
    model = SkeletonModel(get_config("tiny", n_points=32, n_embd=32, n_latents=4, n_head=2,
                                     encoder_checkpoint=str(path)))
    for k, v in source.state_dict().items():
        assert torch.equal(model.encoder.state_dict()[k], v)
    (tmp_path / "bad.safetensors").write_bytes(b"not a checkpoint")
    with pytest.raises(RigbenchError, match=r"bad\.safetensors"):
        model.encoder.load_checkpoint(tmp_path / "bad.safetensors")
    other = get_config("tiny", n_points=32, n_embd=64, n_latents=4, n_head=2)
    with pytest.raises(RigbenchError, match="does not fit"):
        ShapeEncoder(other).load_checkpoint(path)
