"""Skeleton tokenizers: the paper's semantic scheme and the baselines (docs/tokenization.md).

Every scheme has one interface::

    tok = get_tokenizer("semantic", bins=128)
    ids = tok.encode(skeleton, labels)       # (T,) int64, BOS ... EOS
    res = tok.decode(ids)                    # DecodeResult: skeleton + report

Vocabulary (shared by all schemes, so ids are comparable): coordinate bins
``0 .. B-1`` (the parent index of ``parent-index`` shares them), then PAD,
BOS, EOS, GROUP, then with ``typed_groups=True`` one token per group name
(main, hair, cloth, other, auxiliary). Input joints are in the normalized
frame; see ``quantize`` for the bins.

Schemes (joint orders from ``orders``; every child order is (z, y, x)):

==================  =====================================================
``semantic``        groups in taxonomy order, each opened by a GROUP token,
                    DFS per group; 6 tokens per joint: xyz, parent xyz (the
                    root repeats its own xyz)
``semantic-nodfs``  as semantic, joints in index order within a group
``semantic-bfs``    as semantic, BFS per group
``dfs`` / ``bfs``   one global DFS / BFS, no groups, 6 tokens per joint
``bones``           MagicArticulate: 6 tokens per bone (parent xyz, child
                    xyz) in DFS order of the child; the root is the parent
                    voxel that is never a child; a 1-joint skeleton has no
                    bone and raises ``TokenizationError``
``parent-index``    Puppeteer: x, y, z, parent per joint in BFS order,
                    parent token 0 for the root else parent position + 1,
                    so at most B - 1 joints (127 with 128 bins); longer
                    skeletons raise ``SequenceTooLongError``
==================  =====================================================

Labels: ``encode(skeleton, labels)`` takes per-joint class or group names;
``labels=None`` uses ``skeleton.labels``, and without those every joint is
in main (the grouped schemes then equal ``dfs`` / ``bfs`` plus one GROUP
token). The taxonomy comes from ``category`` (argument or tokenizer option)
or is detected from the labels (``orders.resolve_taxonomy``).

Decoding policy (``decoding`` module doc): malformed sequences raise
``MalformedSequenceError``; guesses are reported in ``DecodeResult``
(``collisions``, ``warnings``, ``ok``); ``strict=True`` raises instead.
``Tokenizer.collisions(skeleton)`` reports collisions on the encoder side.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import MalformedSequenceError, SequenceTooLongError, TokenizationError
from ..skeleton import Skeleton
from .decoding import DecodeResult, finalize, resolve_parents
from .orders import joint_groups, joint_order, taxonomy_groups
from .quantize import find_collisions, quantize, voxel_keys
from .vocab import TYPED_GROUPS, Vocab

__all__ = ["SCHEMES", "TYPED_GROUPS", "DecodeResult", "Tokenizer", "Vocab", "get_tokenizer"]


class Tokenizer:
    """Base: options, special tokens, sequence framing; subclasses order and pack joints.

    bins: coordinate bins over the mesh box plus its margin (``quantize.HALF``); add_special: wrap in BOS ... EOS;
    typed_groups: one GROUP token per group name; clip: clip joints outside
    the range into the edge bins (else ``TokenizationError``); category:
    default taxonomy choice for labels (``orders.resolve_taxonomy``).
    """

    name = ""
    tuple_size = 6
    grouped = False

    def __init__(
        self,
        bins: int = 128,
        *,
        add_special: bool = True,
        typed_groups: bool = False,
        clip: bool = True,
        category: str | None = None,
    ) -> None:
        # The cap keeps every id (bins + 9 at most) inside int16, the token shards' type.
        if not 2 <= bins <= 32000:
            raise TokenizationError(f"bins must be in [2, 32000], got {bins}")
        self.bins = int(bins)
        self.add_special = add_special
        self.clip = clip
        self.category = category
        self.vocab = Vocab(self.bins, TYPED_GROUPS if typed_groups else ())
        self._bos = np.array([self.vocab.bos], dtype=np.int64)
        self._eos = np.array([self.vocab.eos], dtype=np.int64)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, bins={self.bins})"

    # -- encoding -----------------------------------------------------------
    def order(self, skeleton: Skeleton, labels: Sequence[str] | None = None, category: str | None = None) -> np.ndarray:
        """(J,) joint indices in the order the scheme emits them."""
        q = quantize(skeleton.joints, self.bins, self.clip)
        return self._order(q, skeleton, labels, category)[0]

    def encode(
        self, skeleton: Skeleton, labels: Sequence[str] | None = None, category: str | None = None
    ) -> np.ndarray:
        """(T,) int64 token ids of ``skeleton`` (BOS ... EOS when ``add_special``)."""
        q = quantize(skeleton.joints, self.bins, self.clip)
        parts = self._encode(q, skeleton, labels, category)
        if self.add_special:
            parts = [self._bos, *parts, self._eos]
        return np.concatenate(parts)

    def collisions(self, skeleton: Skeleton) -> list[tuple[int, ...]]:
        """Encoder-side report: tuples of joint indices of ``skeleton`` that share a voxel."""
        return find_collisions(quantize(skeleton.joints, self.bins, self.clip), self.bins)

    def _order(self, q, skeleton, labels, category) -> tuple[np.ndarray, np.ndarray | None, str]:
        raise NotImplementedError

    def _encode(self, q, skeleton, labels, category) -> list[np.ndarray]:
        # The body as a list of int64 pieces; encode() concatenates once.
        raise NotImplementedError

    # -- decoding -----------------------------------------------------------
    def decode(self, ids: Sequence[int] | np.ndarray, strict: bool = False) -> DecodeResult:
        """Decode token ids (with or without BOS/EOS/trailing PAD) to a ``DecodeResult``.

        Raises ``MalformedSequenceError`` for sequences that are not of the
        scheme and, with ``strict``, for any reported guess.
        """
        warnings: list[str] = []
        body = self._body(ids, warnings)
        result = self._decode(body, warnings)
        if strict and not result.ok:
            first = result.warnings[0] if result.warnings else f"joints {result.collisions[0]} share a voxel"
            raise MalformedSequenceError(f"{self.name}: {first}")
        return result

    def _body(self, ids, warnings: list[str]) -> np.ndarray:
        # Validate ids and strip the framing: leading BOS, EOS and what follows.
        ids = np.asarray(ids)
        if ids.ndim != 1 or (len(ids) and not np.issubdtype(ids.dtype, np.integer)):
            raise MalformedSequenceError(f"{self.name}: expected a 1-D integer sequence, got {ids.dtype} {ids.shape}")
        ids = ids.astype(np.int64)
        bad = (ids < 0) | (ids >= self.vocab.size)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise MalformedSequenceError(
                f"{self.name}: id {ids[k]} at position {k} outside the vocabulary [0, {self.vocab.size})"
            )
        start = 1 if len(ids) and ids[0] == self.vocab.bos else 0
        eos = np.flatnonzero(ids == self.vocab.eos)
        if len(eos):
            tail = ids[eos[0] + 1 :]
            if (tail != self.vocab.pad).any():
                warnings.append(f"{int((tail != self.vocab.pad).sum())} non-PAD tokens after EOS ignored")
            body = ids[start : eos[0]]
        else:
            body = ids[start:]
            n = len(body)
            while n and body[n - 1] == self.vocab.pad:
                n -= 1
            body = body[:n]
        misplaced = (body >= self.bins) & (body < self.vocab.group)
        if misplaced.any():
            k = int(np.flatnonzero(misplaced)[0])
            word = {self.vocab.pad: "PAD", self.vocab.bos: "BOS", self.vocab.eos: "EOS"}[int(body[k])]
            raise MalformedSequenceError(f"{self.name}: {word} inside the sequence at body position {k}")
        if not self.grouped and (body >= self.vocab.group).any():
            k = int(np.flatnonzero(body >= self.vocab.group)[0])
            raise MalformedSequenceError(f"{self.name}: GROUP token at body position {k}; this scheme has no groups")
        return body

    def _tuples(self, coords: np.ndarray, what: str) -> np.ndarray:
        if len(coords) % self.tuple_size:
            raise MalformedSequenceError(
                f"{self.name}: {what} has {len(coords)} coordinate tokens, not a multiple of {self.tuple_size}"
            )
        if not len(coords):
            raise MalformedSequenceError(f"{self.name}: the sequence holds no joints")
        return coords.reshape(-1, self.tuple_size)

    def _decode(self, body: np.ndarray, warnings: list[str]) -> DecodeResult:
        raise NotImplementedError


class JointPairTokenizer(Tokenizer):
    """6 tokens per joint (xyz, parent xyz): semantic, semantic-nodfs, semantic-bfs, dfs, bfs."""

    def __init__(self, name: str, within: str, grouped: bool, bins: int = 128, **options) -> None:
        super().__init__(bins, **options)
        self.name, self.within, self.grouped = name, within, grouped

    def _order(self, q, skeleton, labels, category):
        if not self.grouped:
            return joint_order(q, skeleton.parents, None, self.within), None, ""
        labels = skeleton.labels if labels is None else labels
        groups, tax = joint_groups(labels, len(q), category or self.category)
        return joint_order(q, skeleton.parents, groups, self.within), groups, tax

    def _encode(self, q, skeleton, labels, category):
        order, groups, tax = self._order(q, skeleton, labels, category)
        qp = q[np.maximum(skeleton.parents, 0)]
        qp[0] = q[0]
        body = np.concatenate([q[order], qp[order]], axis=1).reshape(-1)
        if not self.grouped:
            return [body]
        g = groups[order].tolist()
        names = taxonomy_groups(tax)
        parts, start = [], 0
        for k in range(1, len(g) + 1):
            if k == len(g) or g[k] != g[start]:
                parts.append(np.array([self.vocab.group_id(names[g[start]])], dtype=np.int64))
                parts.append(body[6 * start : 6 * k])
                start = k
        return parts

    def _decode(self, body, warnings):
        segments = None
        groups = None
        coords = body
        if self.grouped:
            gmask = body >= self.vocab.group
            if len(body) and not gmask[0]:
                raise MalformedSequenceError(f"{self.name}: a grouped sequence must open with a GROUP token")
            seg_of = np.cumsum(gmask) - 1
            coords = body[~gmask]
            seg_tokens = body[gmask].tolist()
            lengths = np.bincount(seg_of[~gmask], minlength=len(seg_tokens))
            for s, n in enumerate(lengths.tolist()):
                if n % 6:
                    raise MalformedSequenceError(f"{self.name}: group segment {s} has {n} tokens, not a multiple of 6")
                if n == 0:
                    warnings.append(f"group segment {s} is empty")
            segments = seg_of[~gmask][::6]
            names = [self.vocab.group_name(t) for t in seg_tokens]
            if all(n is not None for n in names):
                groups = [names[s] for s in segments.tolist()]
        t = self._tuples(coords, "the sequence")
        parents = resolve_parents(t[:, :3], t[:, 3:], self.bins, warnings)
        return finalize(t[:, :3], parents, self.bins, warnings, segments, groups)

    # -- main-bone prefix (the docs: models continue from animator-made main bones)
    def encode_prefix(
        self, skeleton: Skeleton, labels: Sequence[str] | None = None, category: str | None = None
    ) -> np.ndarray:
        """Ids of the main group only: BOS, GROUP(main), main joints, no EOS.

        Equals the first tokens of ``encode`` on the same skeleton, since main
        is emitted first and its order ignores the other groups; a skeleton of
        main bones alone (labels None) gives the whole of it.
        """
        if not self.grouped:
            raise TokenizationError(f"{self.name} has no groups; use semantic, semantic-nodfs or semantic-bfs")
        q = quantize(skeleton.joints, self.bins, self.clip)
        _, groups, _ = self._order(q, skeleton, labels, category)
        n_main = int((groups == 0).sum())
        ids = self.encode(skeleton, labels, category)
        start = 1 if self.add_special else 0
        return ids[: start + 1 + 6 * n_main]

    def continue_from_prefix(
        self, prefix: Sequence[int] | np.ndarray, continuation: Sequence[int] | np.ndarray, strict: bool = False
    ) -> DecodeResult:
        """Decode a prefix (``encode_prefix``) plus a generated continuation as one skeleton.

        A trailing EOS on the prefix and a leading BOS on the continuation are
        dropped; the prefix must hold whole joints. ``n_prefix`` in the result
        counts the prefix's joints.
        """
        prefix = np.asarray(prefix, dtype=np.int64)
        continuation = np.asarray(continuation, dtype=np.int64)
        if len(prefix) and prefix[-1] == self.vocab.eos:
            prefix = prefix[:-1]
        if len(continuation) and continuation[0] == self.vocab.bos:
            continuation = continuation[1:]
        head = self._body(prefix, [])
        n_coords = int((head < self.bins).sum())
        if n_coords % 6 or not n_coords:
            raise MalformedSequenceError(
                f"{self.name}: prefix has {n_coords} coordinate tokens; need whole joints (6 each)"
            )
        result = self.decode(np.concatenate([prefix, continuation]), strict=strict)
        object.__setattr__(result, "n_prefix", n_coords // 6)
        return result


class BoneTokenizer(Tokenizer):
    """MagicArticulate: 6 tokens per bone, parent xyz then child xyz."""

    name = "bones"

    def __init__(self, bins: int = 128, *, order: str = "dfs", **options) -> None:
        super().__init__(bins, **options)
        self.within = order

    def _order(self, q, skeleton, labels, category):
        return joint_order(q, skeleton.parents, None, self.within), None, ""

    def _encode(self, q, skeleton, labels, category):
        order = self._order(q, skeleton, labels, category)[0]
        if len(order) == 1:
            # Emitting (root, root) would read back as two joints in one voxel.
            raise TokenizationError("bones: a 1-joint skeleton has no bone to encode")
        children = order[order != 0]
        return [np.concatenate([q[skeleton.parents[children]], q[children]], axis=1).reshape(-1)]

    def _decode(self, body, warnings):
        t = self._tuples(body, "the sequence")
        par, child = t[:, :3], t[:, 3:]
        child_keys = set(voxel_keys(child, self.bins).tolist())
        par_keys = voxel_keys(par, self.bins).tolist()
        roots = [k for k, key in enumerate(par_keys) if key not in child_keys]
        if not roots:
            warnings.append("every parent voxel is also a child voxel; the first bone's parent taken as the root")
        root = par[roots[0] if roots else 0]
        own = np.vstack([root, child])
        parents = resolve_parents(own, np.vstack([root, par]), self.bins, warnings)
        return finalize(own, parents, self.bins, warnings)


class ParentIndexTokenizer(Tokenizer):
    """Puppeteer: x, y, z, parent token (0 = root, else parent position + 1) per joint."""

    name = "parent-index"
    tuple_size = 4

    def __init__(self, bins: int = 128, *, order: str = "bfs", **options) -> None:
        super().__init__(bins, **options)
        self.within = order

    @property
    def max_joints(self) -> int:
        """Parent tokens share the bins, so positions up to bins - 2 can be parents."""
        return self.bins - 1

    def _order(self, q, skeleton, labels, category):
        return joint_order(q, skeleton.parents, None, self.within), None, ""

    def _encode(self, q, skeleton, labels, category):
        n = len(q)
        if n > self.max_joints:
            raise SequenceTooLongError(
                f"parent-index with {self.bins} bins encodes at most {self.max_joints} joints; skeleton has {n}"
            )
        order = self._order(q, skeleton, labels, category)[0]
        position = np.empty(n, dtype=np.int64)
        position[order] = np.arange(n)
        parent_tok = position[np.maximum(skeleton.parents[order], 0)] + 1
        parent_tok[0] = 0  # the root leads every BFS/DFS order
        return [np.concatenate([q[order], parent_tok[:, None]], axis=1).reshape(-1)]

    def _decode(self, body, warnings):
        t = self._tuples(body, "the sequence")
        own, tok = t[:, :3], t[:, 3]
        n = len(t)
        roots = np.flatnonzero(tok == 0).tolist()
        root = roots[0] if roots else 0
        if not roots:
            warnings.append("no joint has parent token 0; joint 0 taken as the root")
        parents = tok - 1
        parents[root] = -1
        for k in range(n):
            p = int(parents[k])
            if k == root or (0 <= p < n and p != k):
                continue
            pool = np.arange(k) if k > 0 else np.arange(1, n)
            d = ((own[pool] - own[k]) ** 2).sum(1)
            parents[k] = int(pool[int(np.argmin(d))])
            why = "is a second root" if p < 0 else f"has parent index {p} outside [0, {n}) or itself"
            warnings.append(f"joint {k} {why}; attached to nearest joint {parents[k]}")
        return finalize(own, parents, self.bins, warnings)


SCHEMES = {
    "semantic": lambda bins, **o: JointPairTokenizer("semantic", "dfs", True, bins, **o),
    "semantic-nodfs": lambda bins, **o: JointPairTokenizer("semantic-nodfs", "index", True, bins, **o),
    "semantic-bfs": lambda bins, **o: JointPairTokenizer("semantic-bfs", "bfs", True, bins, **o),
    "dfs": lambda bins, **o: JointPairTokenizer("dfs", "dfs", False, bins, **o),
    "bfs": lambda bins, **o: JointPairTokenizer("bfs", "bfs", False, bins, **o),
    "bones": lambda bins, **o: BoneTokenizer(bins, **o),
    "parent-index": lambda bins, **o: ParentIndexTokenizer(bins, **o),
}


def get_tokenizer(name: str, bins: int = 128, **options) -> Tokenizer:
    """A tokenizer by scheme name (``SCHEMES``); options as in ``Tokenizer`` (+ ``order`` for bones/parent-index)."""
    if name not in SCHEMES:
        raise TokenizationError(f"unknown tokenization scheme {name!r}; expected one of {sorted(SCHEMES)}")
    try:
        return SCHEMES[name](bins, **options)
    except TypeError as err:
        raise TokenizationError(f"bad option for tokenizer {name!r}: {err}") from err
