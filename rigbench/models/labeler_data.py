"""Training sets of the learned labeler: ``Sample`` s of skeletons with per-joint class names.

``synth_samples``: generator labels; ``rule_samples``: real skeletons
labelled by the names-and-topology ``RuleLabeler``, read from curated
datasets by ``dataset_samples`` or from rigged files by ``folder_samples``.
``rigbench train-labeler`` and ``bench/bench_labeler.py`` build their
training sets with these.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..errors import RigbenchError
from ..semantics.categories import CATEGORIES
from ..skeleton import Skeleton

__all__ = ["Sample", "dataset_samples", "folder_samples", "rule_samples", "synth_samples"]


@dataclass(frozen=True)
class Sample:
    """One training skeleton: its category and its J per-joint class names."""

    skeleton: Skeleton
    category: str
    classes: tuple[str, ...]



def synth_samples(n: int, seed: int, categories: Sequence[str] | None = None) -> list[Sample]:
    """``n`` procedural skeletons with their generator labels (``synth.generate(..., mesh=False)``)."""
    from ..synth.assets import generate

    return [Sample(s.asset.skeleton, s.asset.category, tuple(s.asset.skeleton.labels))
            for s in generate(n, seed, categories, mesh=False)]


def rule_samples(skeletons: Iterable[tuple[Skeleton, str | None]]) -> list[Sample]:
    """Real (skeleton, category) pairs labelled by the names-and-topology ``RuleLabeler``."""
    from ..semantics.labels import RuleLabeler

    rule = RuleLabeler()
    return [_rule_sample(rule, sk, cat) for sk, cat in skeletons]


def _rule_sample(rule, skeleton: Skeleton, category: str | None) -> Sample:
    from ..semantics.categories import infer_category

    category = category or infer_category(skeleton)[0]
    return Sample(skeleton, category, rule.label(skeleton, category)[0])


def dataset_samples(outs: Iterable[str | Path]) -> tuple[list[Sample], list[str]]:
    """Every row of the curated datasets ``outs``, rule-labelled with its own category.

    The shards' stored labels are not used (they may come from a learned
    labeler: training on them would learn that labeler back). Returns
    (samples, one reason per skipped row: unreadable skeleton, unknown
    category, rule labeler refusal). A missing or half-written dataset is
    a one-line ``RigbenchError`` naming it, before anything is read.
    """
    from ..dataset.reader import open_dataset
    from ..semantics.labels import RuleLabeler
    from ..tokenization.dataset_ops import read_skeletons

    datasets = [open_dataset(out) for out in outs]  # every folder checked before any training data is read
    rule = RuleLabeler()
    samples: list[Sample] = []
    skipped: list[str] = []
    for ds in datasets:
        for row, sk, error in read_skeletons(ds):
            where = f"{ds.root}: {str(row['asset_id'])[:12]}"
            if sk is None:
                skipped.append(f"{where}: {error}")
            elif row["category"] is not None and row["category"] not in CATEGORIES:
                skipped.append(f"{where}: unknown category {row['category']!r}")
            else:
                try:
                    samples.append(_rule_sample(rule, sk, row["category"]))
                except RigbenchError as err:
                    skipped.append(f"{where}: {err}")
    return samples, skipped


def folder_samples(folder: str | Path, min_joints: int = 5) -> list[Sample]:
    """The rule-labelled single-tree skeletons (>= ``min_joints``) of the rigged files under ``folder``.

    Files found as curation finds them (``discover``: a RigNet pair is one
    input), sorted by path; unreadable files and multi-tree assets are
    skipped. Categories are inferred from the skeletons (raw files carry none).
    A file's own label map (a VRM humanoid map: ``RiggedAsset.label_hints``)
    labels the joints it covers.
    """
    from ..curation.discover import discover
    from ..formats.reading import load
    from ..semantics.labels import label_asset

    out: list[Sample] = []
    for inp in discover(folder).inputs:
        try:
            assets = load(inp.abspath)
        except RigbenchError:
            continue
        for a in assets:
            if a.n_trees == 1 and a.skeleton.n_joints >= min_joints:
                e = label_asset(a)
                out.append(Sample(a.skeleton, e.category, e.classes))
    return out
