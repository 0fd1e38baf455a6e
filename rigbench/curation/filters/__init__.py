"""Curation filters (docs/filters.md): every verdict with a machine-readable reason.

``filter_asset(asset, config)`` cleans the asset (drops control bones,
optionally unused joints, renormalises skin weights) and runs every check
on the cleaned asset; ``run_filters`` returns just the findings. The
pipeline should store ``FilterResult.asset`` (the cleaned asset) for the
accepted ones, since the verdicts are about it.

Reason codes (``Finding.code``; ``REJECT_CODES`` reject, ``REPORT_CODES``
are reported and kept):

- ``non_finite``, ``cyclic_hierarchy``, ``multiple_roots``,
  ``invalid_skeleton``: the single-tree and sanity checks
  (``multiple_roots`` also covers several disconnected skeletons: a file
  whose skinned bones form more than one tree, ``asset.n_trees > 1``
  after control bones are dropped; there is no separate code);
- ``too_few_joints`` (``min_joints``, default 5), ``duplicate_joint_names``;
- ``no_mesh`` (nothing to sample points from), ``no_skin`` (a curated
  skeleton dataset needs the mesh-skeleton link: containment and skinning
  both read it), ``bad_skin_weights``;
- ``terminal_outside_mesh``: terminal-joint containment.
- reported: ``unused_joints``, ``unnormalized_skin_weights``,
  ``control_bones_dropped``, ``unused_joints_removed``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ...constants import TOL
from ...skeleton import RiggedAsset
from .checks import (
    Finding,
    check_finite,
    check_hierarchy,
    check_joint_count,
    check_mesh,
    check_names,
    check_skin,
    check_unused_joints,
)
from .containment import check_leaf_containment
from .prune import control_joints, drop_joints, renormalize_weights, unused_subtrees

__all__ = [
    "REJECT_CODES",
    "REPORT_CODES",
    "FilterConfig",
    "FilterResult",
    "Finding",
    "check_containment",
    "clean_asset",
    "filter_asset",
    "outside_leaves",
    "run_filters",
]

# In this order: the first rejecting finding is the manifest's reason, so
# the most basic defect (unusable data) names the rejection.
REJECT_CODES = (
    "non_finite", "invalid_skeleton", "cyclic_hierarchy", "multiple_roots", "too_few_joints",
    "duplicate_joint_names", "no_mesh", "no_skin", "bad_skin_weights", "terminal_outside_mesh",
)
REPORT_CODES = ("control_bones_dropped", "unused_joints_removed", "unused_joints", "unnormalized_skin_weights")


@dataclass(frozen=True)
class FilterConfig:
    """Filter settings; lengths are fractions of the mesh's longest bbox side."""

    min_joints: int = 5
    weight_sum_tol: float = TOL.weight_sum
    min_weight_sum: float = TOL.min_weight_sum
    max_bad_weight_fraction: float = TOL.max_bad_weight_fraction
    renormalize_weights: bool = True
    containment_margin: float = TOL.containment_margin
    containment_distance: float = TOL.containment_distance
    containment_share: float = TOL.containment_share
    drop_control_bones: bool = True
    remove_unused_joints: bool = False


@dataclass(frozen=True)
class FilterResult:
    """The cleaned asset, every finding, and the verdict."""

    asset: RiggedAsset
    findings: list[Finding] = field(default_factory=list)

    @property
    def rejected(self) -> bool:
        return any(f.reject for f in self.findings)

    @property
    def reason(self) -> str | None:
        """The first rejecting code, or None when accepted."""
        return next((f.code for f in self.findings if f.reject), None)


def _joint_weight(asset: RiggedAsset) -> np.ndarray:
    n = asset.skeleton.n_joints
    if asset.skin is None or len(asset.skin) == 0:
        return np.zeros(n)
    return np.bincount(asset.skin.joint, weights=np.abs(asset.skin.weight.astype(np.float64)), minlength=n)


def clean_asset(asset: RiggedAsset, config: FilterConfig = FilterConfig()) -> tuple[RiggedAsset, list[Finding]]:
    """Drop control bones (and unused joints when asked), renormalise weights; report each change."""
    findings: list[Finding] = []
    for enabled, rule, code, what in (
        (config.drop_control_bones, control_joints, "control_bones_dropped", "unskinned control bones"),
        (config.remove_unused_joints, unused_subtrees, "unused_joints_removed", "unskinned joints"),
    ):
        if not enabled:
            continue
        sk = asset.skeleton
        drop = rule(sk.parents, _joint_weight(asset))
        if drop.any() or (code == "control_bones_dropped" and asset.n_trees > 1):
            names = [sk.names[k] for k in np.flatnonzero(drop)]
            shown = ", ".join(repr(x) for x in names[:6]) + (f" (+{len(names) - 6} more)" if len(names) > 6 else "")
            before = asset.n_trees
            asset = drop_joints(asset, drop, f"filters: dropped {len(names)} {what}")
            if names:
                trees = f"; bone trees {before} -> {asset.n_trees}" if before > 1 else ""
                findings.append(Finding(code, f"dropped {len(names)} {what}: {shown}{trees}", False))
    if config.renormalize_weights and asset.skin is not None and len(asset.skin) and len(asset.vertices):
        sums = asset.skin.per_vertex_sum(len(asset.vertices))
        if (np.abs(sums[sums > 0] - 1.0) > config.weight_sum_tol).any():
            asset = dataclasses.replace(asset, skin=renormalize_weights(asset.skin, len(asset.vertices)))
    return asset, findings


def outside_leaves(asset: RiggedAsset, config: FilterConfig = FilterConfig()) -> np.ndarray:
    """Joint indices of the leaves ``terminal_outside_mesh`` blames (the curation report marks them)."""
    if len(asset.faces) == 0:
        return np.zeros(0, np.int64)
    res = _containment(asset, config)
    return np.asarray(res.leaves, np.int64)[~res.ok]


def _containment(asset: RiggedAsset, config: FilterConfig):
    scale = asset.normalization.scale
    sk, skin = asset.skeleton, asset.skin
    empty = np.zeros(0, np.int64)
    return check_leaf_containment(
        sk.joints, sk.parents, asset.vertices, asset.faces,
        empty if skin is None else skin.vertex, empty if skin is None else skin.joint,
        np.zeros(0) if skin is None else skin.weight,
        margin=config.containment_margin * scale, distance=config.containment_distance * scale,
        weld=TOL.same_point * scale, share=config.containment_share,
    )


def check_containment(asset: RiggedAsset, config: FilterConfig = FilterConfig()) -> list[Finding]:
    """``terminal_outside_mesh`` for leaves outside their skinned mesh part (see filters_containment)."""
    if len(asset.faces) == 0:
        return []
    scale = asset.normalization.scale
    sk = asset.skeleton
    res = _containment(asset, config)
    bad = np.flatnonzero(~res.ok)
    if len(bad) == 0:
        return []
    worst = bad[np.argsort(-res.distance[bad], kind="stable")]
    shown = ", ".join(f"{sk.names[res.leaves[i]]!r} {res.distance[i] / scale:.1%} off"
                      + ("" if res.skinned[i] else " (unskinned chain)") for i in worst[:4])
    more = f" (+{len(bad) - 4} more)" if len(bad) > 4 else ""
    return [Finding("terminal_outside_mesh",
                    f"{len(bad)} of {len(res.leaves)} leaf joints lie outside their mesh part "
                    f"(limit {config.containment_distance:.0%} of the size): {shown}{more}", True)]


def filter_asset(asset: RiggedAsset, config: FilterConfig = FilterConfig()) -> FilterResult:
    """Clean ``asset`` and run every filter on the cleaned asset."""
    cleaned, findings = clean_asset(asset, config)
    sk, skin = cleaned.skeleton, cleaned.skin
    checks = [
        *check_finite(sk.joints, cleaned.vertices, None if skin is None else skin.weight),
        *check_hierarchy(sk.parents, cleaned.n_trees, sk.names),
        *check_joint_count(sk.n_joints, config.min_joints),
        *check_names(sk.names),
        *check_mesh(cleaned.vertices, cleaned.faces),
        # Judge the weights as authored, not after renormalisation.
        *check_skin(len(cleaned.vertices), None if asset.skin is None else asset.skin.vertex,
                    None if asset.skin is None else asset.skin.weight, tol=config.weight_sum_tol,
                    min_sum=config.min_weight_sum, max_bad_fraction=config.max_bad_weight_fraction,
                    renormalize=config.renormalize_weights),
        *check_containment(cleaned, config),
        *check_unused_joints(sk.n_joints, None if skin is None else skin.joint,
                             None if skin is None else skin.weight, sk.names),
    ]
    rank = {code: i for i, code in enumerate(REJECT_CODES)}
    rejects = sorted((f for f in checks if f.reject), key=lambda f: rank.get(f.code, len(rank)))
    reports = [f for f in checks if not f.reject]
    return FilterResult(cleaned, [*rejects, *findings, *reports])


def run_filters(asset: RiggedAsset, config: FilterConfig = FilterConfig()) -> list[Finding]:
    """Every finding for ``asset`` (rejecting ones first, most basic first), as ``filter_asset``."""
    return filter_asset(asset, config).findings
