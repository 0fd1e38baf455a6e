"""Skeleton semantics and tokenization (DESIGN §Tokenization)."""

from .labels import Labeler, RuleLabeler, label_skeleton
from .tokenizers import SCHEMES, DecodeResult, Tokenizer, Vocab, get_tokenizer

__all__ = ["SCHEMES", "DecodeResult", "Labeler", "RuleLabeler", "Tokenizer", "Vocab", "get_tokenizer", "label_skeleton"]
