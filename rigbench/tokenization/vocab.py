"""The token vocabulary shared by every scheme, so that ids are comparable across schemes."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["TYPED_GROUPS", "Vocab"]

# Every group name of both taxonomies, humanoid order first, then tetrapod's extra one.
TYPED_GROUPS = ("main", "hair", "cloth", "other", "auxiliary")


@dataclass(frozen=True)
class Vocab:
    """Token ids: bins ``0 .. bins-1``, then PAD, BOS, EOS, GROUP, then typed group tokens."""

    bins: int
    group_names: tuple[str, ...] = ()

    @property
    def pad(self) -> int:
        return self.bins

    @property
    def bos(self) -> int:
        return self.bins + 1

    @property
    def eos(self) -> int:
        return self.bins + 2

    @property
    def group(self) -> int:
        return self.bins + 3

    @property
    def size(self) -> int:
        return self.bins + 4 + len(self.group_names)

    def group_id(self, name: str) -> int:
        """Id of the typed group token ``name`` (``group`` when groups are untyped)."""
        if not self.group_names:
            return self.group
        return self.bins + 4 + self.group_names.index(name)

    def group_name(self, token: int) -> str | None:
        """Group name of a typed group token; None for the untyped GROUP."""
        return None if token == self.group else self.group_names[token - self.bins - 4]
