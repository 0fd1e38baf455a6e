"""Learned semantic labeler: a small graph transformer over a skeleton's joints.

Each joint is a token. Its features come from the joint positions only
(names are never read), in the skeleton's own normalised frame (joint-box
centre at the origin, longest box side 1): position, |x| (sides mirror),
offset and direction to the parent, bone length, height above the root,
depth, child / sibling / subtree counts, a leaf flag, and Fourier features
of the position. The category (one of ``CATEGORIES``) is added as an
embedding. Attention is biased by the skeleton graph, Graphormer-style: a
learned per-head scalar for every (tree distance, relation) pair, where the
relation says whether the key is an ancestor, a descendant or neither of
the query. Two heads predict the class: the humanoid classes for category
``humanoid`` and the tetrapod classes for every other category, as in
``manifests/taxonomy.json``.

``LearnedLabeler`` implements ``rigbench.semantics.labels.Labeler``;
``train_labeler`` fits one on ``Sample`` s (built by ``labeler_data``);
``save_labeler`` /
``load_labeler`` write and read ``RUN/labeler.safetensors`` plus
``RUN/labeler.json`` (config and class lists).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from ..errors import RigbenchError
from ..resources import taxonomy
from ..semantics.categories import CATEGORIES
from ..skeleton import Skeleton
from .labeler_data import Sample

__all__ = ["LabelerConfig", "LearnedLabeler", "features", "graph_relations", "load_labeler", "save_labeler",
           "train_labeler"]

MAX_SPD = 15  # tree distances above this share one bias: far joints are told apart by geometry
N_FREQS = 4  # Fourier octaves per coordinate
N_FEATURES = 18 + 3 * 2 * N_FREQS


@dataclass(frozen=True)
class LabelerConfig:
    """Size and training knobs of the labeler (the checkpoint's ``labeler.json`` keeps them)."""

    n_layer: int = 3
    n_head: int = 4
    n_embd: int = 64
    dropout: float = 0.0
    steps: int = 1500
    batch_size: int = 16
    lr: float = 3e-3
    warmup: int = 50
    noise: float = 0.005  # joint jitter in the normalised frame (box side 1)
    seed: int = 0


def _kind(category: str) -> str:
    return "humanoid" if category == "humanoid" else "tetrapod"


# -- graph features (numpy) ---------------------------------------------------
def features(joints: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """(J, N_FEATURES) float32 per-joint features from (J, 3) positions and (J,) parents (parents[k] < k)."""
    J = len(parents)
    lo, hi = joints.min(0), joints.max(0)
    p = (joints - (lo + hi) / 2) / max(float((hi - lo).max()), 1e-9)  # normalised frame, box side 1
    par = np.where(parents < 0, np.arange(J), parents)
    off = p - p[par]
    length = np.linalg.norm(off, axis=1, keepdims=True)
    direction = off / np.maximum(length, 1e-9)
    depth = np.zeros(J)
    for k in range(1, J):
        depth[k] = depth[parents[k]] + 1
    children = np.bincount(parents[1:], minlength=J).astype(float)
    siblings = np.where(parents < 0, 0, children[par] - 1)
    subtree = np.ones(J)
    for k in range(J - 1, 0, -1):  # children come after their parent
        subtree[parents[k]] += subtree[k]
    freqs = (2.0 ** np.arange(N_FREQS)) * math.pi
    ang = (p[:, :, None] * freqs).reshape(J, -1)
    f = np.concatenate([
        p, np.abs(p[:, :1]), off * 4, length * 4, direction, p[:, 1:2] - p[0, 1], depth[:, None] / 10,
        np.minimum(children, 8)[:, None] / 4, np.minimum(siblings, 8)[:, None] / 4,
        np.log1p(subtree)[:, None] / math.log(401), (children == 0)[:, None], (depth / max(depth.max(), 1))[:, None],
        np.sin(ang), np.cos(ang)], axis=1)
    return f.astype(np.float32)


def graph_relations(parents: np.ndarray) -> np.ndarray:
    """(J, J) int64 bias index: relation * (MAX_SPD + 1) + min(tree distance, MAX_SPD).

    relation 0: neither ancestor nor descendant (or itself), 1: the key j is an
    ancestor of the query i, 2: j is a descendant of i. Distances come from the
    ancestor matrix: i and j share depth(lca) + 1 ancestors (self included).
    """
    J = len(parents)
    anc = np.zeros((J, J), dtype=np.float32)  # anc[i, k]: k is i or an ancestor of i
    anc[0, 0] = 1
    for k in range(1, J):
        anc[k] = anc[parents[k]]
        anc[k, k] = 1
    depth = anc.sum(1) - 1
    lca_depth = anc @ anc.T - 1
    spd = depth[:, None] + depth[None, :] - 2 * lca_depth
    rel = np.where(anc > 0, 1, np.where(anc.T > 0, 2, 0))
    np.fill_diagonal(rel, 0)
    return (rel * (MAX_SPD + 1) + np.minimum(spd, MAX_SPD)).astype(np.int64)


# -- model --------------------------------------------------------------------
class GraphAttention(nn.Module):
    """Full self-attention over the joints with an additive (B, nh, J, J) graph bias / padding mask."""

    def __init__(self, c: LabelerConfig) -> None:
        super().__init__()
        self.qkv = nn.Linear(c.n_embd, 3 * c.n_embd)
        self.proj = nn.Linear(c.n_embd, c.n_embd)
        self.n_head, self.dropout = c.n_head, c.dropout

    def forward(self, x: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
        B, J, C = x.shape
        q, k, v = (t.view(B, J, self.n_head, C // self.n_head).transpose(1, 2) for t in self.qkv(x).split(C, 2))
        y = F.scaled_dot_product_attention(q, k, v, attn_mask=bias, dropout_p=self.dropout if self.training else 0.0)
        return self.proj(y.transpose(1, 2).reshape(B, J, C))


class Block(nn.Module):
    def __init__(self, c: LabelerConfig) -> None:
        super().__init__()
        self.ln1, self.ln2 = nn.LayerNorm(c.n_embd), nn.LayerNorm(c.n_embd)
        self.attn = GraphAttention(c)
        self.mlp = nn.Sequential(nn.Linear(c.n_embd, 4 * c.n_embd), nn.GELU(), nn.Linear(4 * c.n_embd, c.n_embd))

    def forward(self, x: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
        x = x + self.attn(self.ln1(x), bias)
        return x + self.mlp(self.ln2(x))


class GraphTransformer(nn.Module):
    """features (B, J, F), relations (B, J, J), category (B,), mask (B, J) -> two logit sets (B, J, n_kind)."""

    def __init__(self, c: LabelerConfig, n_humanoid: int, n_tetrapod: int) -> None:
        super().__init__()
        self.config = c
        self.inp = nn.Linear(N_FEATURES, c.n_embd)
        self.cat = nn.Embedding(len(CATEGORIES), c.n_embd)
        self.rel_bias = nn.ModuleList(nn.Embedding(3 * (MAX_SPD + 1), c.n_head) for _ in range(c.n_layer))
        self.blocks = nn.ModuleList(Block(c) for _ in range(c.n_layer))
        self.ln_f = nn.LayerNorm(c.n_embd)
        self.head_humanoid = nn.Linear(c.n_embd, n_humanoid)
        self.head_tetrapod = nn.Linear(c.n_embd, n_tetrapod)

    def forward(self, feats: torch.Tensor, rel: torch.Tensor, cat: torch.Tensor, mask: torch.Tensor
                ) -> tuple[torch.Tensor, torch.Tensor]:
        x = self.inp(feats) + self.cat(cat)[:, None, :]
        pad = torch.zeros(mask.shape, dtype=x.dtype, device=x.device).masked_fill(~mask, float("-inf"))
        for emb, block in zip(self.rel_bias, self.blocks, strict=True):
            bias = emb(rel).permute(0, 3, 1, 2) + pad[:, None, None, :]  # (B, nh, J, J): padded keys never seen
            x = block(x, bias)
        x = self.ln_f(x)
        return self.head_humanoid(x), self.head_tetrapod(x)


def _classes() -> dict[str, list[str]]:
    tax = taxonomy()
    return {k: list(tax[k]["classes"]) for k in ("humanoid", "tetrapod")}


def _batch(items: Sequence[tuple[np.ndarray, np.ndarray, str]], rels: Sequence[np.ndarray] | None = None
           ) -> tuple[torch.Tensor, ...]:
    """Pad (joints, parents, category) items to (B, Jmax) tensors: features, relations, category, mask.

    rels: the items' ``graph_relations`` when already computed (training reuses them every epoch).
    """
    jmax = max(len(p) for _, p, _ in items)
    B = len(items)
    feats = np.zeros((B, jmax, N_FEATURES), np.float32)
    rel = np.zeros((B, jmax, jmax), np.int64)
    mask = np.zeros((B, jmax), bool)
    for b, (joints, parents, _) in enumerate(items):
        J = len(parents)
        feats[b, :J] = features(joints, parents)
        rel[b, :J, :J] = graph_relations(parents) if rels is None else rels[b]
        mask[b, :J] = True
    cat = torch.tensor([CATEGORIES.index(c) for _, _, c in items])
    return torch.from_numpy(feats), torch.from_numpy(rel), cat, torch.from_numpy(mask)


@dataclass
class LearnedLabeler:
    """A trained ``GraphTransformer`` behind the ``Labeler`` protocol (names are ignored)."""

    model: GraphTransformer
    classes: dict[str, list[str]]

    @torch.no_grad()
    def label(self, skeleton: Skeleton, category: str | None = None) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """(J class names, J group names); ``category`` None: ``infer_category`` picks it."""
        from ..semantics.categories import infer_category

        if category is None:
            category = infer_category(skeleton)[0]
        elif category not in CATEGORIES:
            raise RigbenchError(f"unknown category {category!r} (expected one of {', '.join(CATEGORIES)})")
        self.model.eval()
        feats, rel, cat, mask = _batch([(skeleton.joints, np.asarray(skeleton.parents), category)])
        hum, tet = self.model(feats, rel, cat, mask)
        kind = _kind(category)
        idx = (hum if kind == "humanoid" else tet)[0].argmax(-1).tolist()
        names = tuple(self.classes[kind][i] for i in idx)
        groups = taxonomy()[kind]["classes"]
        return names, tuple(groups[c] for c in names)


# -- training -----------------------------------------------------------------
def train_labeler(samples: Sequence[Sample], config: LabelerConfig = LabelerConfig(),
                  progress: Callable[[int, float], None] | None = None) -> LearnedLabeler:
    """Fit a labeler on ``samples`` (AdamW, warm-up + cosine, mirror + jitter augmentation), seeded."""
    if not samples:
        raise RigbenchError("train_labeler: no samples")
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    classes = _classes()
    index = {k: {c: i for i, c in enumerate(v)} for k, v in classes.items()}
    model = GraphTransformer(config, len(classes["humanoid"]), len(classes["tetrapod"]))
    opt = torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=0.01)
    targets = [np.array([index[_kind(s.category)].get(c, -100) for c in s.classes]) for s in samples]
    # Batches of similar size: padding a 10-joint skeleton to 400 would waste the step.
    order = np.argsort([s.skeleton.n_joints for s in samples], kind="stable")
    chunks = [order[i:i + config.batch_size] for i in range(0, len(order), config.batch_size)]
    rel_cache: dict[int, np.ndarray] = {}
    model.train()
    for step in range(config.steps):
        lr = config.lr * min(1.0, (step + 1) / config.warmup)
        lr *= 0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * step / config.steps))
        for g in opt.param_groups:
            g["lr"] = lr
        chunk = chunks[int(rng.integers(len(chunks)))]
        items, tgt = [], []
        for i in chunk:
            sk = samples[i].skeleton
            j = sk.joints * np.array([-1.0 if rng.random() < 0.5 else 1.0, 1.0, 1.0])  # left/right mirror
            j = j + rng.normal(0, config.noise, j.shape) * np.ptp(j, 0).max()
            items.append((j, np.asarray(sk.parents), samples[i].category))
            tgt.append(targets[i])
        for i in chunk:
            if i not in rel_cache:
                rel_cache[i] = graph_relations(np.asarray(samples[i].skeleton.parents))
        feats, rel, cat, mask = _batch(items, [rel_cache[i] for i in chunk])
        hum, tet = model(feats, rel, cat, mask)
        is_hum = torch.tensor([c == "humanoid" for _, _, c in items])
        y = torch.full(mask.shape, -100, dtype=torch.long)
        for b, t in enumerate(tgt):
            y[b, :len(t)] = torch.from_numpy(t)
        y_h = y.masked_fill(~is_hum[:, None], -100)
        y_t = y.masked_fill(is_hum[:, None], -100)
        loss = hum.new_zeros(())
        n = (y != -100).sum().clamp(min=1)
        if (y_h != -100).any():
            loss = loss + F.cross_entropy(hum.flatten(0, 1), y_h.flatten(), ignore_index=-100, reduction="sum")
        if (y_t != -100).any():
            loss = loss + F.cross_entropy(tet.flatten(0, 1), y_t.flatten(), ignore_index=-100, reduction="sum")
        loss = loss / n
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        if progress is not None:
            progress(step + 1, loss.item())
    model.eval()
    return LearnedLabeler(model, classes)


# -- checkpoints --------------------------------------------------------------
def save_labeler(labeler: LearnedLabeler, run: str | Path, trained_on: dict | None = None) -> Path:
    """Write ``run/labeler.safetensors`` and ``run/labeler.json``; returns ``run``.

    ``trained_on``: a JSON-able record of the training data, kept in labeler.json.
    """
    from safetensors.torch import save_model

    run = Path(run)
    run.mkdir(parents=True, exist_ok=True)
    save_model(labeler.model, str(run / "labeler.safetensors"))
    meta = {"kind": "labeler", "config": dataclasses.asdict(labeler.model.config), "classes": labeler.classes,
            "n_features": N_FEATURES, "max_spd": MAX_SPD}
    if trained_on is not None:
        meta["trained_on"] = trained_on
    (run / "labeler.json").write_text(json.dumps(meta, indent=1), encoding="utf-8")
    return run


def load_labeler(run: str | Path) -> LearnedLabeler:
    """The labeler saved in ``run`` by ``save_labeler``; a one-line ``RigbenchError`` when it is not one."""
    from safetensors import SafetensorError
    from safetensors.torch import load_model

    run = Path(run)
    meta_path, weights = run / "labeler.json", run / "labeler.safetensors"
    if not meta_path.is_file() or not weights.is_file():
        raise RigbenchError(f"{run}: not a labeler run (needs labeler.json and labeler.safetensors)")
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
        config = LabelerConfig(**meta["config"])
        classes = {k: list(meta["classes"][k]) for k in ("humanoid", "tetrapod")}
        if meta.get("n_features") != N_FEATURES or meta.get("max_spd") != MAX_SPD:
            raise ValueError("features of another rigbench version")
        sizes = (config.n_layer, config.n_head, config.n_embd)
        if not all(isinstance(v, int) and v > 0 for v in sizes) or config.n_embd % config.n_head:
            raise ValueError(f"bad model size n_layer, n_head, n_embd = {sizes}")
        tax = taxonomy()
        unknown = [c for k, v in classes.items() for c in v if c not in tax[k]["classes"]]
        if unknown:  # labels outside the taxonomy would have no group
            raise ValueError(f"classes not in the taxonomy: {', '.join(map(str, unknown[:3]))}")
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise RigbenchError(f"{meta_path}: unreadable labeler config ({err})") from err
    model = GraphTransformer(config, len(classes["humanoid"]), len(classes["tetrapod"]))
    try:
        load_model(model, str(weights))
    except (RuntimeError, OSError, SafetensorError) as err:
        why = " ".join(str(err).split())[:160]  # torch's message spans lines: one line, the first mismatches
        raise RigbenchError(f"{weights}: weights do not fit the labeler config ({why})") from err
    if not all(bool(torch.isfinite(t).all()) for t in model.state_dict().values()):
        raise RigbenchError(f"{weights}: corrupt labeler weights (NaN or infinite values)")
    model.eval()
    return LearnedLabeler(model, classes)
