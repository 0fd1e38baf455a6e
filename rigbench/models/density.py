"""The learnable density interval (docs/models.md).

K bins over the bone count n with fixed outer edges e_0, e_K and learnable
cutpoints c_1 < ... < c_{K-1}. Monotonicity is built in: the K bin widths
are softplus of free parameters, and the cutpoints are their cumulative
sum, rescaled so the widths fill [e_0, e_K] exactly::

    w_k = softplus(theta_k) + 0.001   (a floor: strictly increasing in float32)
    c_k = e_0 + (e_K - e_0) * (w_1 + ... + w_k) / (w_1 + ... + w_K)

Bin k spans [left_k, right_k] = [c_{k-1}, c_k] (c_0 = e_0, c_K = e_K); its
soft membership is::

    p_k(n) = sigmoid((n - left_k) / tau) - sigmoid((n - right_k) / tau)

normalised over k, and the density embedding is sum_k p_k(n) e_k. Hard mode
uses the one-hot of argmax_k p_k(n) (straight-through, so gradients still
reach the cutpoints). At inference a level is chosen directly
(``embed_level``).
"""

from __future__ import annotations

import math
from itertools import pairwise

import torch
import torch.nn as nn
import torch.nn.functional as F

__all__ = ["DensityInterval"]


def _inverse_softplus(y: float) -> float:
    return y + math.log(-math.expm1(-y))  # log(exp(y) - 1), stable for large y


class DensityInterval(nn.Module):
    """edges: (K + 1,) initial edges (outer two fixed); tau: sigmoid temperature in bones."""

    def __init__(self, edges: tuple[float, ...], n_embd: int, tau: float = 4.0, hard: bool = False) -> None:
        super().__init__()
        e = [float(x) for x in edges]  # plain floats: the module also builds on the meta device
        if len(e) < 3 or any(b <= a for a, b in pairwise(e)):
            raise ValueError(f"density edges must be >= 3 strictly increasing values, got {list(edges)}")
        self.register_buffer("outer", torch.tensor([e[0], e[-1]], dtype=torch.float32))
        # Widths as fractions of K (about 1 each) keep theta in softplus' linear-ish range.
        frac = [(b - a) / (e[-1] - e[0]) * (len(e) - 1) for a, b in pairwise(e)]
        init = [_inverse_softplus(f - 1e-3) for f in frac]
        self.theta = nn.Parameter(torch.tensor(init, dtype=torch.float32))
        self.tau = float(tau)
        self.hard = hard
        self.emb = nn.Embedding(len(e) - 1, n_embd)  # e_k

    @property
    def n_levels(self) -> int:
        return self.theta.numel()

    def edges(self) -> torch.Tensor:
        """(K + 1,) current edges [e_0, c_1, ..., c_{K-1}, e_K], strictly increasing."""
        # The floor keeps bins strictly ordered in float32 even when a softplus underflows.
        w = F.softplus(self.theta) + 1e-3
        cum = torch.cumsum(w, 0) / w.sum()
        lo, hi = self.outer[0], self.outer[1]
        inner = lo + (hi - lo) * cum[:-1]
        return torch.cat([lo[None], inner, hi[None]])

    def probs(self, n: torch.Tensor) -> torch.Tensor:
        """(B,) bone counts -> (B, K) bin probabilities (rows sum to 1)."""
        e = self.edges()
        n = n.float()[:, None]  # (B, 1)
        p = torch.sigmoid((n - e[None, :-1]) / self.tau) - torch.sigmoid((n - e[None, 1:]) / self.tau)
        # Clamp: far outside [e_0, e_K] every p_k underflows; the floor keeps the normalisation finite.
        p = p.clamp_min(1e-12)
        return p / p.sum(-1, keepdim=True)

    def level(self, n: torch.Tensor) -> torch.Tensor:
        """(B,) bone counts -> (B,) int64 hard level, argmax_k p_k(n)."""
        return self.probs(n).argmax(-1)

    def forward(self, n: torch.Tensor, hard: bool | None = None) -> torch.Tensor:
        """(B,) bone counts -> (B, C) density embedding sum_k p_k(n) e_k (one-hot p in hard mode)."""
        p = self.probs(n)
        if self.hard if hard is None else hard:
            one_hot = F.one_hot(p.argmax(-1), self.n_levels).to(p.dtype)
            p = one_hot + p - p.detach()  # straight-through: value one-hot, gradient of p
        return p @ self.emb.weight

    def embed_level(self, level: torch.Tensor) -> torch.Tensor:
        """(B,) int64 levels 0..K-1 -> (B, C): e_k, the embedding a user picks at inference."""
        return self.emb(level)
