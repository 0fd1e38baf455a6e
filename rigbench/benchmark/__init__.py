"""The benchmark: the pinned metric protocol (pure functions), later scoring and leaderboards."""

from .metrics import (
    DEFAULT_TAU,
    METRICS,
    PROTOCOLS,
    MetricSpec,
    accuracy,
    cd_b2b,
    cd_j2b,
    cd_j2j,
    check_skeleton,
    f1,
    precision,
    recall,
    score_pair,
)

__all__ = [
    "DEFAULT_TAU",
    "METRICS",
    "PROTOCOLS",
    "MetricSpec",
    "accuracy",
    "cd_b2b",
    "cd_j2b",
    "cd_j2j",
    "check_skeleton",
    "f1",
    "precision",
    "recall",
    "score_pair",
]
