"""Skeleton semantics: taxonomy, name normalisation and aliases, body plans, labelers, categories.

``label_skeleton`` / ``RuleLabeler`` give each joint a semantic class and
group (names first, then structure: ``structure``, ``humanoid``,
``animal``, ``tree``); ``categories.infer_category`` gives an asset its
category. Pure numpy over the core records; the alias tables and the
taxonomy come from ``manifests/`` through ``rigbench.resources``.
"""

from .labels import Labeler, RuleLabeler, label_skeleton

__all__ = ["Labeler", "RuleLabeler", "label_skeleton"]
