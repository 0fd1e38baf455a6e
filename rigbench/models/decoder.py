"""The skeleton generator: shape encoder + conditioning + OPT-style decoder.

Sequence layout (docs/models.md)::

    [shape tokens (n_latents), CLS, density] BOS GROUP x y z px py pz ... EOS
     \\________ conditioning prefix ______/ \\______ skeleton tokens ______/

Each skeleton token's embedding is its token embedding plus (``token_features``)
a slot embedding (x, y, z, px, py, pz of its joint tuple; BOS; GROUP; other)
and, for coordinates, a projection of Fourier features of the bin value, so
the model knows what it is predicting at any position and that neighbouring
bins are near. The decoder is pre-LN with learned positions over the whole layout; every
block is causal self-attention, then cross-attention whose keys/values are
the conditioning prefix, then the MLP. Main-bone conditioning needs no extra
slot: the given main bones are the head of the skeleton tokens (the
semantic tokenizer's ``encode_prefix``), and generation continues from them.

An auxiliary head on the mean shape token predicts CLS and the density
level, so both can be inferred at inference (``--cls auto``, ``--density
auto``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch
import torch.nn as nn
import torch.nn.functional as F

from .config import ModelConfig
from .density import DensityInterval
from .encoder import FourierFeatures, ShapeEncoder
from .layers import MLP, CrossAttention, LayerCache, SelfAttention

__all__ = ["AUX_WEIGHT", "Block", "KVCache", "SkeletonModel"]

AUX_WEIGHT = 0.1  # the CLS / density-level head is a side task; keep it from dominating the token loss
N_SLOTS = 9  # x y z px py pz, BOS, GROUP (any group token), other (EOS, PAD)
BIN_FREQS = 6  # Fourier octaves of a coordinate's bin value: the finest resolves ~1/64 of the range


@dataclass
class KVCache:
    """Per-layer caches and how many positions (conditioning included) they hold."""

    layers: list[LayerCache] = field(default_factory=list)
    length: int = 0
    n_coord: torch.Tensor | None = None  # (B,) coordinate tokens fed so far (the tuple slot of the next)


class Block(nn.Module):
    """Pre-LN: x += SelfAttn(LN x); x += CrossAttn(LN x, cond); x += MLP(LN x)."""

    def __init__(self, c: ModelConfig) -> None:
        super().__init__()
        self.ln1, self.ln2, self.ln3 = nn.LayerNorm(c.n_embd), nn.LayerNorm(c.n_embd), nn.LayerNorm(c.n_embd)
        self.attn = SelfAttention(c.n_embd, c.n_head, c.dropout)
        self.xattn = CrossAttention(c.n_embd, c.n_head, dropout=c.dropout)
        self.mlp = MLP(c.n_embd, c.dropout)

    def forward(self, x: torch.Tensor, cond: torch.Tensor, cache: LayerCache | None = None) -> torch.Tensor:
        x = x + self.attn(self.ln1(x), cache)
        x = x + self.xattn(self.ln2(x), cond, cache)
        return x + self.mlp(self.ln3(x))


class SkeletonModel(nn.Module):
    """Shape-conditioned autoregressive skeleton generator."""

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        c = self.config = config
        self.encoder = ShapeEncoder(c)
        self.cls_emb = nn.Embedding(c.n_cls, c.n_embd)
        self.density = DensityInterval(c.density_edges, c.n_embd, c.density_tau)
        self.aux_head = nn.Linear(c.n_embd, c.n_cls + c.n_density)
        self.wte = nn.Embedding(c.vocab_size, c.n_embd)
        self.wpe = nn.Embedding(c.n_cond + c.block_size, c.n_embd)
        if c.token_features:
            self.slot_emb = nn.Embedding(N_SLOTS, c.n_embd)
            self.bin_fourier = FourierFeatures(BIN_FREQS)
            self.bin_in = nn.Linear(1 + 2 * BIN_FREQS, c.n_embd)
        self.drop = nn.Dropout(c.dropout)
        self.blocks = nn.ModuleList(Block(c) for _ in range(c.n_layer))
        self.ln_f = nn.LayerNorm(c.n_embd)
        self.lm_head = nn.Linear(c.n_embd, c.vocab_size, bias=False)
        self.lm_head.weight = self.wte.weight  # tied, as in OPT
        self.apply(self._init_weights)
        for name, p in self.named_parameters():
            if name.endswith("proj.weight"):  # residual projections (GPT-2 scaling)
                nn.init.normal_(p, 0.0, 0.02 / math.sqrt(2 * (c.n_layer + c.enc_layers + 1)))
        if c.encoder_checkpoint:
            self.encoder.load_checkpoint(c.encoder_checkpoint)

    @staticmethod
    def _init_weights(m: nn.Module) -> None:
        if isinstance(m, nn.Linear):
            nn.init.normal_(m.weight, 0.0, 0.02)
            if m.bias is not None:
                nn.init.zeros_(m.bias)
        elif isinstance(m, nn.Embedding):
            nn.init.normal_(m.weight, 0.0, 0.02)

    def n_params(self) -> int:
        """Parameter count (the tied head counted once)."""
        return sum(p.numel() for p in self.parameters())

    # -- conditioning -----------------------------------------------------------
    def condition(
        self,
        points: torch.Tensor,
        normals: torch.Tensor,
        cls: torch.Tensor | None = None,
        n_joints: torch.Tensor | None = None,
        level: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Conditioning prefix and aux logits.

        points, normals: (B, N, 3); cls: (B,) int64 or None (inferred);
        n_joints: (B,) bone counts (training: soft density) or None; level:
        (B,) int64 density levels (inference) or None (inferred when
        n_joints is None too). Returns (cond (B, n_cond, C), aux (B, n_cls + K)).
        """
        shape = self.encoder(points, normals)  # (B, L, C)
        aux = self.aux_head(shape.mean(1))  # (B, n_cls + K)
        if cls is None:
            cls = aux[:, : self.config.n_cls].argmax(-1)
        if n_joints is not None:
            dens = self.density(n_joints)  # (B, C)
        else:
            if level is None:
                level = aux[:, self.config.n_cls :].argmax(-1)
            dens = self.density.embed_level(level)
        cond = torch.cat([shape, self.cls_emb(cls)[:, None], dens[:, None]], 1)  # (B, n_cond, C)
        return cond, aux

    # -- decoding ---------------------------------------------------------------
    def decode(self, cond: torch.Tensor, idx: torch.Tensor, cache: KVCache | None = None) -> torch.Tensor:
        """Logits of the next token after each of ``idx``.

        cond: (B, n_cond, C); idx: (B, T) token ids. Without a cache (or
        with an empty one) the prefix is run first; with a filled cache only
        ``idx`` is, at the positions after it. Returns (B, T, vocab_size).
        """
        T = idx.shape[1]
        start = 0 if cache is None else cache.length
        tok = self.wte(idx)  # (B, T, C)
        if self.config.token_features:
            tok = tok + self._token_features(idx, cache)
        if start == 0:
            x = torch.cat([cond, tok], 1)
        else:
            x = tok
        L = x.shape[1]
        if start + L > self.wpe.num_embeddings:
            raise ValueError(f"sequence of {start + L} positions exceeds the model's {self.wpe.num_embeddings}")
        pos = torch.arange(start, start + L, device=idx.device)
        x = self.drop(x + self.wpe(pos))
        if cache is not None and not cache.layers:
            cache.layers = [LayerCache() for _ in self.blocks]
        for i, block in enumerate(self.blocks):
            x = block(x, cond, None if cache is None else cache.layers[i])
        if cache is not None:
            cache.length = start + L
        x = self.ln_f(x[:, L - T :])  # skeleton-token positions only
        return self.lm_head(x)

    def _token_features(self, idx: torch.Tensor, cache: KVCache | None) -> torch.Tensor:
        """(B, T) ids -> (B, T, C): slot embedding + bin-value features (coordinates only)."""
        c = self.config
        is_coord = idx < c.bins
        before = cache.n_coord if cache is not None and cache.n_coord is not None else idx.new_zeros(idx.shape[0])
        count = before[:, None] + is_coord.long().cumsum(1)  # coordinates up to and including each token
        special = torch.where(idx == c.bins + 1, 6, torch.where(idx >= c.bins + 3, 7, 8))  # BOS, GROUP*, other
        slot = torch.where(is_coord, (count - 1) % 6, special)
        if cache is not None:
            cache.n_coord = count[:, -1]
        value = ((idx.clamp(max=c.bins - 1).float() + 0.5) / c.bins - 0.5)[..., None]  # (B, T, 1)
        feats = self.bin_in(self.bin_fourier(value)) * is_coord[..., None]
        return self.slot_emb(slot) + feats

    def forward(
        self,
        points: torch.Tensor,
        normals: torch.Tensor,
        cls: torch.Tensor,
        n_joints: torch.Tensor,
        idx: torch.Tensor,
        targets: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor | None, dict[str, torch.Tensor]]:
        """Teacher-forced pass. idx, targets: (B, T), targets -1 where ignored (padding).

        Returns (logits (B, T, V), loss or None, {"lm": token loss, "aux": aux loss}).
        """
        cond, aux = self.condition(points, normals, cls, n_joints)
        logits = self.decode(cond, idx)
        if targets is None:
            return logits, None, {}
        lm = F.cross_entropy(logits.float().reshape(-1, logits.size(-1)), targets.reshape(-1), ignore_index=-1)
        n_cls = self.config.n_cls
        level = self.density.level(n_joints).detach()
        aux_loss = F.cross_entropy(aux[:, :n_cls].float(), cls) + F.cross_entropy(aux[:, n_cls:].float(), level)
        return logits, lm + AUX_WEIGHT * aux_loss, {"lm": lm.detach(), "aux": aux_loss.detach()}
