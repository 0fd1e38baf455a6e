"""Shape encoder: surface points + normals -> a sequence of shape tokens.

The Michelangelo-style perceiver the paper uses: Fourier features of each
point, one cross-attention from learned latent queries into the points,
then self-attention blocks over the latents. The paper starts from a
pretrained Michelangelo encoder; none can be downloaded here, so it trains
from scratch, and ``load_checkpoint`` takes a local state dict when one
exists (``ModelConfig.encoder_checkpoint``).
"""

from __future__ import annotations

import math
from pathlib import Path

import torch
import torch.nn as nn

from ..errors import RigbenchError
from .config import ModelConfig
from .layers import MLP, CrossAttention, SelfAttention

__all__ = ["FourierFeatures", "ShapeEncoder"]


class FourierFeatures(nn.Module):
    """(B, N, 3) xyz -> (B, N, 3 + 6F): xyz, sin and cos of 2^f * pi * xyz for f < F."""

    def __init__(self, n_freqs: int) -> None:
        super().__init__()
        self.register_buffer("freqs", (2.0 ** torch.arange(n_freqs)) * math.pi, persistent=False)

    @property
    def out_dim(self) -> int:
        return 3 + 6 * self.freqs.numel()

    def forward(self, xyz: torch.Tensor) -> torch.Tensor:
        x = (xyz[..., None] * self.freqs).flatten(-2)  # (B, N, 3F)
        return torch.cat([xyz, x.sin(), x.cos()], -1)


class _Block(nn.Module):
    """Pre-LN self-attention block over the latents (bidirectional)."""

    def __init__(self, c: ModelConfig) -> None:
        super().__init__()
        self.ln1, self.ln2 = nn.LayerNorm(c.n_embd), nn.LayerNorm(c.n_embd)
        self.attn = SelfAttention(c.n_embd, c.n_head, c.dropout, causal=False)
        self.mlp = MLP(c.n_embd, c.dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.attn(self.ln1(x))
        return x + self.mlp(self.ln2(x))


class ShapeEncoder(nn.Module):
    """points, normals (B, N, 3) -> shape tokens (B, n_latents, n_embd)."""

    def __init__(self, c: ModelConfig) -> None:
        super().__init__()
        self.fourier = FourierFeatures(c.n_freqs)
        self.point_in = nn.Linear(self.fourier.out_dim + 3, c.n_embd)  # + normals
        self.latents = nn.Parameter(torch.randn(c.n_latents, c.n_embd) * 0.02)
        self.ln_q, self.ln_kv = nn.LayerNorm(c.n_embd), nn.LayerNorm(c.n_embd)
        self.cross = CrossAttention(c.n_embd, c.n_head, dropout=c.dropout)
        self.ln_mlp = nn.LayerNorm(c.n_embd)
        self.mlp = MLP(c.n_embd, c.dropout)
        self.blocks = nn.ModuleList(_Block(c) for _ in range(c.enc_layers))
        self.ln_f = nn.LayerNorm(c.n_embd)

    def forward(self, points: torch.Tensor, normals: torch.Tensor) -> torch.Tensor:
        B = points.shape[0]
        feats = self.point_in(torch.cat([self.fourier(points), normals], -1))  # (B, N, C)
        x = self.latents.expand(B, -1, -1)  # (B, L, C)
        x = x + self.cross(self.ln_q(x), self.ln_kv(feats))
        x = x + self.mlp(self.ln_mlp(x))
        for block in self.blocks:
            x = block(x)
        return self.ln_f(x)  # (B, L, C)

    def load_checkpoint(self, path: str | Path, strict: bool = True) -> None:
        """Load a local encoder state dict (.safetensors, keys as in this module's ``state_dict``)."""
        from safetensors import SafetensorError
        from safetensors.torch import load_file

        path = Path(path)
        try:
            state = load_file(str(path))
        except (OSError, RuntimeError, ValueError, SafetensorError) as err:
            raise RigbenchError(f"{path}: cannot read encoder checkpoint ({err})") from err
        try:
            self.load_state_dict(state, strict=strict)
        except RuntimeError as err:
            first = str(err).splitlines()[0]
            raise RigbenchError(f"{path}: encoder checkpoint does not fit this encoder ({first})") from err
