"""Skeleton semantics and tokenization (DESIGN §Tokenization)."""

from .tokenizers import SCHEMES, DecodeResult, Tokenizer, Vocab, get_tokenizer

__all__ = ["SCHEMES", "DecodeResult", "Tokenizer", "Vocab", "get_tokenizer"]
