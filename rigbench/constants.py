"""Tolerances, in one place, each with the reason for its value."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["TOL", "Tolerances"]


@dataclass(frozen=True)
class Tolerances:
    # Relative length (of the longest mesh bbox side) under which two
    # positions count as the same point: float32 storage in every format
    # loses ~1e-7 relative, exporters round matrices to ~1e-6.
    same_point: float = 1e-5
    # Skin weights per vertex must sum to 1 within this: exporters quantize
    # weights to 8 or 16 bits (1/255 ~ 4e-3) and renormalise imperfectly.
    weight_sum: float = 1e-2
    # A glTF mesh node transform is "the identity" within this (matrix entries).
    identity: float = 1e-6
    # Bind joints coincide with the scene's current joints within this
    # (relative to the skeleton's extent) when deciding which frame a
    # glTF skin's inverse bind matrices live in.
    pose_match: float = 1e-4
    # Largest loaded file rigbench will read into memory, in bytes.
    max_file_bytes: int = 2 * 1024**3


TOL = Tolerances()
