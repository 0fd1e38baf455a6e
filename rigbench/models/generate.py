"""Sampling skeleton tokens: KV cache, batches, greedy / temperature / top-p, grammar.

``JointGrammar`` is the grammar of the 6-token joint-pair schemes
(semantic, semantic-nodfs, semantic-bfs, dfs, bfs), applied as a mask on
the logits at every step so every output decodes to a valid tree:

- tokens come in whole tuples ``x y z px py pz``; EOS only after a complete
  tuple and after at least one joint;
- grouped schemes open with a GROUP token and put further GROUP tokens only
  between joints (never two in a row, never inside a tuple);
- the first joint is the root: its parent coordinates repeat its own;
- every later joint's parent coordinates are those of an already emitted
  joint, and its own voxel is not one already emitted (so decoding never
  has to guess: no collision, no dangling parent);
- when the token budget leaves no room for another tuple, EOS is forced at
  the next tuple boundary;
- optionally (``joint_ranges``, e.g. the interval of the chosen density
  level) EOS only once the sequence holds ``lo`` joints, and forced at ``hi``.

``generate`` returns the generated ids per sequence (prompt excluded);
``decode_outputs`` turns them into skeletons through the tokenizer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from ..tokenization.tokenizers import JointPairTokenizer, Tokenizer
from .decoder import KVCache, SkeletonModel

__all__ = ["GrammarState", "JointGrammar", "generate", "sample_next"]


@dataclass
class GrammarState:
    """Where one sequence stands: position in its tuple and the voxels emitted so far."""

    pos: int = 0  # 0..5 inside a tuple
    cur: list[int] = field(default_factory=list)  # the current tuple's tokens
    n_joints: int = 0
    after_group: bool = False
    opened: bool = False  # a grouped sequence has emitted its first GROUP
    voxels: dict[int, dict[int, set[int]]] = field(default_factory=dict)  # x -> y -> {z}
    done: bool = False
    min_joints: int = 1  # EOS allowed from this many joints on (prompt joints included)
    max_joints: int | None = None  # EOS forced at this many


class JointGrammar:
    """Logit mask of the joint-pair grammar (module doc) for one tokenizer."""

    def __init__(self, tokenizer: Tokenizer) -> None:
        if not isinstance(tokenizer, JointPairTokenizer):
            raise ValueError(f"grammar-constrained decoding needs a 6-token joint scheme, not {tokenizer.name!r}")
        v = tokenizer.vocab
        self.bins, self.size, self.grouped = tokenizer.bins, v.size, tokenizer.grouped
        self.bos, self.eos, self.pad = v.bos, v.eos, v.pad
        self.group_ids = list(range(v.group, v.size))

    def start(self, prompt: list[int] | np.ndarray, joint_range: tuple[int, int | None] | None = None) -> GrammarState:
        """State after a prompt (BOS, or BOS + a main-bone prefix of whole joints).

        joint_range: (lo, hi) joints the finished sequence must hold (hi None: no cap).
        """
        s = GrammarState()
        if joint_range is not None:
            s.min_joints, s.max_joints = max(1, int(joint_range[0])), joint_range[1]
        for t in list(np.asarray(prompt).tolist()):
            if t != self.bos:
                self.advance(s, int(t))
        return s

    def advance(self, s: GrammarState, t: int) -> None:
        if s.done or t == self.pad:
            return
        if t == self.eos:
            s.done = True
        elif t >= self.group_ids[0]:
            s.after_group, s.opened = True, True
        else:
            s.cur.append(t)
            s.pos += 1
            s.after_group = False
            if s.pos == 6:
                x, y, z = s.cur[:3]
                s.voxels.setdefault(x, {}).setdefault(y, set()).add(z)
                s.n_joints += 1
                s.pos, s.cur = 0, []

    def allowed(self, s: GrammarState, budget: int) -> np.ndarray:
        """(V,) bool: tokens allowed next; ``budget`` = tokens that may still be generated."""
        m = np.zeros(self.size, dtype=bool)
        if s.done:
            m[self.pad] = True
            return m
        b = self.bins
        if s.pos == 0:
            if self.grouped and not s.opened:
                m[self.group_ids] = True
                return m
            # Room for a whole tuple and the EOS after it; otherwise end here.
            room = budget >= 7
            full = s.max_joints is not None and s.n_joints >= s.max_joints
            if s.n_joints and not s.after_group:
                if full:
                    m[self.eos] = True
                    return m
                m[self.eos] = s.n_joints >= s.min_joints or not room
                if self.grouped and budget >= 8:
                    m[self.group_ids] = True
            if room or not m.any():
                m[:b] = True
            return m
        if s.pos < 3:
            m[:b] = True
            if s.pos == 2 and s.n_joints:  # own voxel must be new
                taken = s.voxels.get(s.cur[0], {}).get(s.cur[1], set())
                m[list(taken)] = False
                if not m.any():
                    m[:b] = True
            return m
        if s.n_joints == 0:  # the root repeats its own voxel
            m[s.cur[s.pos - 3]] = True
            return m
        if s.pos == 3:
            m[list(s.voxels)] = True
        elif s.pos == 4:
            m[list(s.voxels[s.cur[3]])] = True
        else:
            m[list(s.voxels[s.cur[3]][s.cur[4]])] = True
        return m


def sample_next(logits: torch.Tensor, temperature: float = 1.0, top_p: float = 1.0, greedy: bool = False,
                generator: torch.Generator | None = None) -> torch.Tensor:
    """(B, V) logits (masked entries -inf) -> (B,) next ids."""
    if greedy or temperature <= 0:
        return logits.argmax(-1)
    probs = torch.softmax(logits.float() / temperature, -1)
    if top_p < 1.0:
        sorted_p, order = probs.sort(-1, descending=True)
        # Keep the smallest prefix whose mass reaches top_p (always the first token).
        drop = sorted_p.cumsum(-1) - sorted_p >= top_p
        sorted_p = sorted_p.masked_fill(drop, 0.0)
        probs = torch.zeros_like(probs).scatter(-1, order, sorted_p)
    return torch.multinomial(probs, 1, generator=generator)[:, 0]


@torch.no_grad()
def generate(
    model: SkeletonModel,
    cond: torch.Tensor,
    prompt: torch.Tensor,
    max_new_tokens: int,
    *,
    grammar: JointGrammar | None = None,
    greedy: bool = False,
    temperature: float = 1.0,
    top_p: float = 1.0,
    use_cache: bool = True,
    generator: torch.Generator | None = None,
    eos_id: int | None = None,
    joint_ranges: list[tuple[int, int | None]] | None = None,
) -> list[np.ndarray]:
    """Generate after ``prompt`` for a batch.

    cond: (B, n_cond, C) from ``model.condition``; prompt: (B, T0) ids, the
    same length for every row (BOS, or BOS + a main-bone prefix). joint_ranges:
    per row (lo, hi) joints for the grammar (``JointGrammar.start``). Stops at
    EOS per row (the grammar's, else ``eos_id``; rows already done are fed
    on but ignored) or after ``max_new_tokens``.
    Returns one (n_i,) int64 array per row: the generated ids, EOS included
    when reached, PAD excluded.
    """
    model.eval()
    B = prompt.shape[0]
    limit = model.config.block_size - prompt.shape[1]
    max_new = min(max_new_tokens, limit)
    ranges = joint_ranges or [None] * B
    states = [grammar.start(p, r) for p, r in zip(prompt.cpu().numpy(), ranges)] if grammar is not None else None
    cache = KVCache() if use_cache else None
    seq = prompt
    feed = prompt
    out: list[list[int]] = [[] for _ in range(B)]
    done = np.zeros(B, dtype=bool)
    eos = grammar.eos if grammar is not None else eos_id
    for step in range(max_new):
        logits = model.decode(cond, feed if use_cache else seq, cache)[:, -1, :]  # (B, V)
        if states is not None:
            budget = max_new - step
            mask = torch.from_numpy(np.stack([grammar.allowed(s, budget) for s in states])).to(logits.device)
            logits = logits.masked_fill(~mask, float("-inf"))
        nxt = sample_next(logits, temperature, top_p, greedy, generator)  # (B,)
        ids = nxt.cpu().numpy()
        for i in range(B):
            if done[i]:
                continue
            out[i].append(int(ids[i]))
            if states is not None:
                grammar.advance(states[i], int(ids[i]))
            if eos is not None and ids[i] == eos:
                done[i] = True
        if done.all():
            break
        feed = nxt[:, None]
        seq = torch.cat([seq, feed], 1)
    return [np.asarray(o, dtype=np.int64) for o in out]
