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
    # Curation filters (rigbench.curation.filters). Skin weights are relative:
    # the FBX SDK's default cluster link mode "Normalize" and glTF engines
    # divide by the per-vertex sum at deform time, and Blender FBX exports
    # store sums from 0.85 to 2.0 (the Quaternius corpus). A vertex whose sum
    # is under ``min_weight_sum`` carries too little authored influence to
    # renormalise (x4 or more amplification of a partial paint); an asset is
    # rejected when more than ``max_bad_weight_fraction`` of its vertices
    # are like that (real files: <= 4.9%; half-skinned test files: 33-50%).
    min_weight_sum: float = 0.25
    max_bad_weight_fraction: float = 0.05
    # Terminal-joint containment, as fractions of the longest mesh bbox
    # side: the part's box is grown by ``containment_margin``; a leaf outside
    # it still passes within ``containment_distance`` of the part's surface.
    # Measured on the corpus: bone tails ("_end") and hard-surface pivots
    # sit up to 6.3% off their part (Banana toes, Tank track links), while
    # IK/pole targets and drifted skeletons are 12-90% off.
    containment_margin: float = 0.02
    containment_distance: float = 0.08
    # A part counts towards a leaf's box when it holds at least this share of
    # the deciding joint's (area-weighted) skin: a pivot between two rigid
    # halves lies in neither half but in their union.
    containment_share: float = 0.25
    # Largest loaded file rigbench will read into memory, in bytes.
    max_file_bytes: int = 2 * 1024**3


TOL = Tolerances()
