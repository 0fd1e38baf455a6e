"""Transformer building blocks shared by the encoder and the decoder.

Attention goes through ``F.scaled_dot_product_attention`` (fused kernels on
GPU). ``SelfAttention`` takes an optional per-layer cache (``LayerCache``)
so generation feeds one token at a time; ``CrossAttention`` caches its
keys/values, which depend on the conditioning only.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

__all__ = ["MLP", "CrossAttention", "LayerCache", "SelfAttention"]


@dataclass
class LayerCache:
    """One decoder layer's cache: self-attention k/v so far, cross-attention k/v once."""

    k: torch.Tensor | None = None  # (B, nh, L, hs)
    v: torch.Tensor | None = None
    xk: torch.Tensor | None = None  # (B, nh, Lc, hs)
    xv: torch.Tensor | None = None


class SelfAttention(nn.Module):
    """Multi-head self-attention; causal unless ``causal=False`` (the encoder's latents)."""

    def __init__(self, n_embd: int, n_head: int, dropout: float = 0.0, causal: bool = True) -> None:
        super().__init__()
        assert n_embd % n_head == 0, "n_embd must be a multiple of n_head"
        self.qkv = nn.Linear(n_embd, 3 * n_embd)
        self.proj = nn.Linear(n_embd, n_embd)
        self.n_head, self.dropout, self.causal = n_head, dropout, causal

    def forward(self, x: torch.Tensor, cache: LayerCache | None = None) -> torch.Tensor:
        B, T, C = x.shape
        q, k, v = self.qkv(x).split(C, dim=2)
        q, k, v = (t.view(B, T, self.n_head, C // self.n_head).transpose(1, 2) for t in (q, k, v))  # (B, nh, T, hs)
        past = 0
        if cache is not None:
            if cache.k is not None:
                past = cache.k.shape[2]
                k, v = torch.cat([cache.k, k], 2), torch.cat([cache.v, v], 2)
            cache.k, cache.v = k, v
        mask, is_causal = None, self.causal
        if self.causal and past:
            # New queries sit at positions past .. past+T-1 and see every key up to themselves.
            is_causal = False
            if T > 1:
                mask = torch.ones(T, past + T, dtype=torch.bool, device=x.device).tril(past)
        y = F.scaled_dot_product_attention(q, k, v, attn_mask=mask, is_causal=is_causal,
                                           dropout_p=self.dropout if self.training else 0.0)
        return self.proj(y.transpose(1, 2).reshape(B, T, C))  # (B, T, C)


class CrossAttention(nn.Module):
    """Queries from ``x`` (B, T, C), keys/values from ``ctx`` (B, L, Cc); no mask."""

    def __init__(self, n_embd: int, n_head: int, ctx_embd: int | None = None, dropout: float = 0.0) -> None:
        super().__init__()
        assert n_embd % n_head == 0, "n_embd must be a multiple of n_head"
        self.q = nn.Linear(n_embd, n_embd)
        self.kv = nn.Linear(ctx_embd or n_embd, 2 * n_embd)
        self.proj = nn.Linear(n_embd, n_embd)
        self.n_head, self.dropout = n_head, dropout

    def forward(self, x: torch.Tensor, ctx: torch.Tensor, cache: LayerCache | None = None) -> torch.Tensor:
        B, T, C = x.shape
        hs = C // self.n_head
        q = self.q(x).view(B, T, self.n_head, hs).transpose(1, 2)  # (B, nh, T, hs)
        if cache is not None and cache.xk is not None:
            k, v = cache.xk, cache.xv
        else:
            L = ctx.shape[1]
            k, v = self.kv(ctx).split(C, dim=2)
            k, v = (t.view(B, L, self.n_head, hs).transpose(1, 2) for t in (k, v))  # (B, nh, L, hs)
            if cache is not None:
                cache.xk, cache.xv = k, v
        y = F.scaled_dot_product_attention(q, k, v, dropout_p=self.dropout if self.training else 0.0)
        return self.proj(y.transpose(1, 2).reshape(B, T, C))


class MLP(nn.Module):
    """OPT's feed-forward: Linear(C, 4C) -> GELU -> Linear(4C, C) -> dropout."""

    def __init__(self, n_embd: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.fc = nn.Linear(n_embd, 4 * n_embd)
        self.proj = nn.Linear(4 * n_embd, n_embd)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.drop(self.proj(F.gelu(self.fc(x))))
