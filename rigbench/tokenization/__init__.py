"""Skeleton tokenization (docs/tokenization.md): orderings, quantized tokenizers, decoding, dataset ops.

The labelers live in ``rigbench.semantics``; they are re-exported here for callers of 0.1.
"""

from ..semantics.labels import Labeler, RuleLabeler, label_skeleton
from .tokenizers import SCHEMES, DecodeResult, Tokenizer, Vocab, get_tokenizer

__all__ = ["SCHEMES", "DecodeResult", "Labeler", "RuleLabeler", "Tokenizer", "Vocab", "get_tokenizer", "label_skeleton"]
