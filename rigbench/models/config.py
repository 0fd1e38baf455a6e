"""Model configurations as frozen dataclasses (nanoGPT's ``GPTConfig`` form).

Three named sizes: ``tiny`` (CPU; trains in minutes, used by the tests),
``small`` (one GPU) and ``opt-350m`` (the paper's decoder size: 24 layers,
d = 1024, 16 heads; plus a cross-attention layer per block and the shape
encoder). ``get_config(name, **overrides)`` returns one with fields
replaced, e.g. ``get_config("tiny", vocab_size=tok.vocab.size)``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ..errors import RigbenchError

__all__ = ["CONFIGS", "ModelConfig", "get_config"]


@dataclass(frozen=True)
class ModelConfig:
    """Every size knob of the encoder, the decoder and the conditioning."""

    name: str = "tiny"
    # -- decoder (OPT-style: pre-LN, learned positions, GELU MLP)
    vocab_size: int = 132  # tokenizer vocab (bins + PAD, BOS, EOS, GROUP); set from the tokenizer
    bins: int = 128  # coordinate bins (ids 0 .. bins-1 of the vocab); set from the tokenizer
    # Token features added to the token embedding: the token's slot in its 6-token joint tuple
    # (x y z px py pz, or BOS / GROUP / other) and Fourier features of a coordinate's bin value.
    # Learned absolute positions alone make the model learn "which coordinate comes next" again at
    # every position, and positions past the typical length are seldom trained.
    token_features: bool = True
    block_size: int = 2560  # most skeleton tokens per sequence (BOS ... EOS): 400 joints; longer are skipped
    n_layer: int = 2
    n_head: int = 4
    n_embd: int = 128
    dropout: float = 0.0
    # -- shape encoder (Fourier features -> cross-attention into latents -> self-attention)
    n_points: int = 1024  # points drawn from the shard's 8,192 per sample
    n_latents: int = 32  # shape tokens handed to the decoder
    enc_layers: int = 1  # self-attention blocks over the latents
    n_freqs: int = 8  # Fourier octaves per coordinate
    encoder_checkpoint: str | None = None  # a local encoder state dict (.safetensors) loaded at build
    # -- conditioning
    n_cls: int = 3  # humanoid main-only / humanoid with auxiliary / non-humanoid
    # Fixed outer edges and initial cutpoints of the density interval (bones):
    # the paper's levels [0, 50], (50, 150], > 150. 1024 is above any skeleton
    # a block of 4,096 tokens can hold, so the last level is open in practice.
    density_edges: tuple[float, ...] = (0.0, 50.0, 150.0, 1024.0)
    density_tau: float = 4.0  # sigmoid temperature (bones): soft enough to pass gradients to the cutpoints

    @property
    def n_density(self) -> int:
        """K, the number of density levels."""
        return len(self.density_edges) - 1

    @property
    def n_cond(self) -> int:
        """Length of the conditioning prefix: shape tokens, CLS, density."""
        return self.n_latents + 2

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> ModelConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise RigbenchError(f"unknown model config field(s) {unknown}")
        data = dict(data)
        data.setdefault("token_features", False)  # runs saved before the field existed had none
        if "density_edges" in data:
            data["density_edges"] = tuple(float(e) for e in data["density_edges"])
        return cls(**data)


CONFIGS: dict[str, ModelConfig] = {
    "tiny": ModelConfig(),
    "small": ModelConfig(
        name="small", block_size=3072, n_layer=6, n_head=8, n_embd=384, dropout=0.0,
        n_points=4096, n_latents=64, enc_layers=2,
    ),
    # OPT-350M's decoder (24 x 1024, 16 heads, FFN 4 x d); a Michelangelo-sized
    # encoder (256 latents + 8 self-attention blocks over all 8,192 points).
    "opt-350m": ModelConfig(
        name="opt-350m", block_size=4096, n_layer=24, n_head=16, n_embd=1024, dropout=0.1,
        n_points=8192, n_latents=256, enc_layers=8,
    ),
}


def get_config(name: str, **overrides) -> ModelConfig:
    """The named config (``CONFIGS``) with ``overrides`` replaced; one-line error for a bad name."""
    if name not in CONFIGS:
        raise RigbenchError(f"unknown model config {name!r}; expected one of {sorted(CONFIGS)}")
    try:
        return dataclasses.replace(CONFIGS[name], **overrides)
    except TypeError as err:
        raise RigbenchError(f"bad model config override: {err}") from err
