"""The asset's own names as a category signal: file, folder and node names through a lexicon.

``manifests/lexicon/categories.csv`` maps words (``word,category,language``)
to a category: animal species, vehicles, weapons, kinds of characters, in
English plus the languages the alias tables carry. A word matches a whole
word of a name (``rigbench.semantics.names.split_words``: camelCase,
separators and digits split); ``*fish`` matches a word ending in ``fish``
(``catfish``); CJK entries match anywhere in the name (Japanese names have
no separators). Deterministic, pure.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import PurePosixPath

from ..errors import RigbenchError
from ..resources import manifest_path

__all__ = ["Lexicon", "NameHit", "lexicon", "name_hits", "source_names"]


@dataclass(frozen=True)
class NameHit:
    """One lexicon word found in one of the asset's names."""

    word: str
    category: str
    name: str  # the name it was found in
    rank: int  # 0 = the file's own name, 1 = its folder, 2 = the folder above, ...


@dataclass(frozen=True)
class Lexicon:
    words: dict[str, str]  # whole word -> category
    suffixes: tuple[tuple[str, str], ...]  # (suffix, category), longest first
    cjk: tuple[tuple[str, str], ...]  # (substring, category)

    def lookup(self, name: str) -> list[tuple[str, str]]:
        """(word, category) for each lexicon word in ``name``, in reading order."""
        from .names import split_words

        hits = []
        for w in split_words(name):
            cat = self.words.get(w)
            if cat is None and len(w) > 4:
                cat = next((c for s, c in self.suffixes if w.endswith(s) and len(w) > len(s)), None)
            if cat is not None:
                hits.append((w, cat))
        hits += [(s, c) for s, c in self.cjk if s in name]
        return hits


def _is_cjk(word: str) -> bool:
    return any(ord(ch) >= 0x2E80 for ch in word)


@cache
def lexicon() -> Lexicon:
    """The lexicon of ``manifests/lexicon/categories.csv`` (read once)."""
    from .categories import CATEGORIES

    path = manifest_path("lexicon/categories.csv")
    words: dict[str, str] = {}
    suffixes, cjk = [], []
    with path.open(encoding="utf-8", newline="") as f:
        for i, row in enumerate(csv.DictReader(f), start=2):
            word, cat = (row.get("word") or "").strip().lower(), (row.get("category") or "").strip()
            if not word or cat not in CATEGORIES:
                raise RigbenchError(f"{path}: line {i}: expected a word and one of {', '.join(CATEGORIES)}")
            if word.startswith("*"):
                suffixes.append((word[1:], cat))
            elif _is_cjk(word):
                cjk.append((word, cat))
            else:
                words[word] = cat
    suffixes.sort(key=lambda sc: (-len(sc[0]), sc[0]))
    return Lexicon(words, tuple(suffixes), tuple(sorted(cjk)))


# Folder names that say nothing about the asset's kind but can look like lexicon words.
_NEUTRAL_DIRS = frozenset({"raw", "assets", "models", "fbx", "glb", "gltf", "usd", "blend", "characters"})


def source_names(path: str) -> tuple[str, ...]:
    """The asset's own names from its path: file stem first, then folders, nearest first.

    ``"Fish_Pack/FBX/Fish1.fbx"`` -> ``("Fish1", "FBX", "Fish_Pack")``.
    """
    p = PurePosixPath(str(path).replace("\\", "/"))
    stem = p.name.split(".")[0] if p.name else ""
    return (stem, *[d for d in reversed(p.parent.parts) if d not in ("", ".", "/")])


def name_hits(names: Sequence[str]) -> list[NameHit]:
    """Lexicon hits in ``names`` (ranked as given: 0 = the file's own name); deterministic."""
    lex = lexicon()
    out = []
    for rank, name in enumerate(names):
        if rank and name.lower() in _NEUTRAL_DIRS:
            continue
        out += [NameHit(w, c, name, rank) for w, c in lex.lookup(name)]
    return out
