"""Aggregating per-asset results: means, bootstrap CIs, breakdowns, paired comparison.

Everything here takes a results table (``scoring.score_predictions``) or
plain arrays and only accumulates; no metric is recomputed.

- **Headline means** are over every ground-truth asset, failures included
  with their penalised values; **valid-only** means skip failures (the peers'
  practice, for comparison with published numbers).
- **Bootstrap CI**: percentile 95% interval of the mean over ``n_boot``
  resamples of the assets with replacement, drawn once from
  ``numpy.random.default_rng(seed)`` as multinomial counts and shared by every
  metric, so the same table, ``n_boot`` and seed give the same intervals.
- **Paired bootstrap** (``paired_difference``): the same resampled assets for
  both methods; the difference is B - A; the two-sided p-value is that of the
  bootstrap under the null, ``(1 + #{|d*_b - mean d| >= |mean d|}) / (n_boot + 1)``
  (the bootstrap distribution shifted to mean 0).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pyarrow as pa

from ..errors import RigbenchError
from .metrics import METRICS
from .scoring import ResultsMeta, metric_columns

__all__ = [
    "BREAKDOWNS",
    "bootstrap_means",
    "compare_results",
    "higher_is_better",
    "mismatches",
    "paired_difference",
    "summarize",
]

BREAKDOWNS = ("category", "joint_bin", "format")
_LEVEL = 0.95


def higher_is_better(column: str) -> bool:
    """Direction of a result column (``f1@0.01`` -> f1's)."""
    return METRICS[column.split("@")[0]].higher_is_better


def _counts(n: int, n_boot: int, seed: int) -> np.ndarray:
    """(n_boot, n) resample counts: row b says how often each asset is drawn."""
    rng = np.random.default_rng(seed)
    return rng.multinomial(n, np.full(n, 1.0 / n), size=n_boot).astype(np.float64)


def bootstrap_means(values: np.ndarray, n_boot: int = 1000, seed: int = 0) -> dict[str, np.ndarray]:
    """Means and percentile 95% CIs of the columns of ``values`` (N, M).

    Returns ``{"mean": (M,), "lo": (M,), "hi": (M,)}``; N = 0 gives NaNs and
    ``n_boot = 0`` gives no interval (lo = hi = NaN).
    """
    v = np.asarray(values, dtype=np.float64)
    if v.ndim == 1:
        v = v[:, None]
    nan = np.full(v.shape[1], np.nan)
    if len(v) == 0:
        return {"mean": nan, "lo": nan, "hi": nan}
    mean = v.mean(axis=0)
    if n_boot <= 0:
        return {"mean": mean, "lo": nan, "hi": nan}
    boots = _counts(len(v), n_boot, seed) @ v / len(v)  # (n_boot, M)
    alpha = (1 - _LEVEL) / 2
    lo, hi = np.quantile(boots, [alpha, 1 - alpha], axis=0)
    return {"mean": mean, "lo": lo, "hi": hi}


def _block(values: np.ndarray, ok: np.ndarray, cols: Sequence[str], n_boot: int, seed: int) -> dict:
    allm = bootstrap_means(values, n_boot, seed)
    valid = bootstrap_means(values[ok], n_boot, seed)
    return {
        c: {
            "mean": _f(allm["mean"][k]),
            "ci": [_f(allm["lo"][k]), _f(allm["hi"][k])],
            "valid_mean": _f(valid["mean"][k]),
            "valid_ci": [_f(valid["lo"][k]), _f(valid["hi"][k])],
        }
        for k, c in enumerate(cols)
    }


def _f(x: float) -> float | None:
    return None if not np.isfinite(x) else float(x)


def _forest_share(table: pa.Table, ok: np.ndarray) -> float | None:
    if "n_trees" not in table.column_names or not ok.any():
        return None
    trees = np.asarray([t or 1 for t in table.column("n_trees").to_pylist()])
    return float((trees[ok] > 1).mean())


def summarize(table: pa.Table, meta: ResultsMeta, *, n_boot: int = 1000, seed: int = 0) -> dict:
    """The summary JSON of one results table.

    ``{"method", "protocol", "taus", "split", "frame", "peer_preprocess",
    "dataset_fingerprint", "split_fingerprint", "n_boot", "seed",
    "counts": {"assets", "valid", "failed", "failures": {reason: n}, "unknown_ids"},
    "files": {"scored", "failed", "unmatched", "ignored"}, "unmatched": [[file, why]],
    "forest_share" (share of valid predictions with several trees), "misfit", "likely_frame",
    "metrics": {column: {"higher_is_better", "mean", "ci", "valid_mean", "valid_ci"}},
    "by_category" / "by_joint_bin" / "by_format": {value: {"n", "failed", "metrics": {...}}}}``.
    """
    cols = metric_columns(meta.taus)
    values = np.column_stack([table.column(c).to_numpy() for c in cols]) if table.num_rows else np.zeros((0, len(cols)))
    ok = table.column("ok").to_numpy(zero_copy_only=False).astype(bool)
    failures = [f for f in table.column("failure").to_pylist() if f is not None]
    reasons = {r: failures.count(r) for r in sorted(set(failures))}
    metrics = _block(values, ok, cols, n_boot, seed)
    for c in cols:
        metrics[c] = {"higher_is_better": higher_is_better(c), **metrics[c]}
    out = {
        "method": meta.method,
        "protocol": meta.protocol,
        "taus": list(meta.taus),
        "split": meta.split,
        "frame": meta.frame,
        "peer_preprocess": meta.peer_preprocess,
        "gt": meta.gt,
        "dataset_fingerprint": meta.dataset_fingerprint,
        "split_fingerprint": meta.split_fingerprint,
        "inputs": meta.inputs,
        "n_boot": n_boot,
        "seed": seed,
        "counts": {
            "assets": table.num_rows,
            "valid": int(ok.sum()),
            "failed": int((~ok).sum()),
            "failures": reasons,
            "unknown_ids": len(meta.unknown_ids),
        },
        "files": dict(meta.files),
        "forest_share": _forest_share(table, ok),
        "misfit": meta.misfit,
        "likely_frame": meta.likely_frame,
        "metrics": metrics,
        "unknown_ids": list(meta.unknown_ids),
        "unmatched": [list(x) for x in meta.unmatched],
    }
    for key in BREAKDOWNS:
        labels = np.asarray(table.column(key).to_pylist(), dtype=object)
        groups = {}
        for value in sorted(set(labels.tolist())):
            sel = labels == value
            groups[value] = {
                "n": int(sel.sum()),
                "failed": int((~ok[sel]).sum()),
                "metrics": _block(values[sel], ok[sel], cols, n_boot, seed),
            }
        out[f"by_{key}"] = groups
    return out


def paired_difference(a: np.ndarray, b: np.ndarray, n_boot: int = 1000, seed: int = 0) -> dict[str, np.ndarray]:
    """Paired bootstrap of mean(B - A) for the columns of a, b (N, M), rows paired.

    Returns ``{"mean_a", "mean_b", "diff", "lo", "hi", "p"}``, each (M,):
    the percentile 95% CI of the mean difference and its two-sided p-value
    (module docstring). Columns where A and B agree on every asset get p = 1.
    """
    a = np.asarray(a, np.float64).reshape(len(a), -1)
    b = np.asarray(b, np.float64).reshape(len(b), -1)
    if a.shape != b.shape or len(a) == 0:
        raise RigbenchError(f"paired comparison needs two equal, non-empty sets of assets, got {a.shape} and {b.shape}")
    d = b - a
    diff = d.mean(axis=0)
    boots = _counts(len(d), max(n_boot, 1), seed) @ d / len(d)  # (n_boot, M)
    alpha = (1 - _LEVEL) / 2
    lo, hi = np.quantile(boots, [alpha, 1 - alpha], axis=0)
    extreme = np.abs(boots - diff) >= np.abs(diff) - 1e-15 * np.maximum(1.0, np.abs(diff))
    p = (1 + extreme.sum(axis=0)) / (len(boots) + 1)
    p = np.where(np.all(d == 0, axis=0), 1.0, p)
    return {"mean_a": a.mean(axis=0), "mean_b": b.mean(axis=0), "diff": diff, "lo": lo, "hi": hi, "p": p}


_SAME = (("dataset_fingerprint", "dataset"), ("split", "split"), ("split_fingerprint", "split assignment"),
         ("protocol", "protocol"), ("peer_preprocess", "peer preprocessing"))


def mismatches(metas: Sequence[ResultsMeta], labels: Sequence[str]) -> list[str]:
    """What keeps results from being ranked or paired: one phrase per differing field, [] when none.

    Results must share the ground-truth dataset (fingerprint), split (name
    and assignment fingerprint), protocol and peer preprocessing. A
    fingerprint that one side lacks (results from before they were
    recorded) is not held against it.
    """
    out = []
    first = metas[0]
    for meta, label in zip(metas[1:], labels[1:]):
        for key, what in _SAME:
            x, y = getattr(first, key), getattr(meta, key)
            if key.endswith("fingerprint") and (x is None or y is None):
                continue
            if x != y:
                show = (lambda v: str(v)[:12]) if key.endswith("fingerprint") else repr
                out.append(f"{label} has {what} {show(y)} but {labels[0]} {show(x)}")
    return out


def compare_results(
    a: tuple[pa.Table, ResultsMeta], b: tuple[pa.Table, ResultsMeta], *, n_boot: int = 1000, seed: int = 0,
    force: bool = False, labels: tuple[str, str] = ("A", "B"),
) -> dict:
    """Paired bootstrap of B - A per metric over the assets both tables scored.

    Both must be scored on the same dataset, split, protocol and
    preprocessing (``mismatches``), else a one-line ``RigbenchError``;
    ``force`` pairs them anyway and lists what differs under ``"forced"``.
    Metrics are those of the taus both have. Returns ``{"a", "b", "n", "only_a", "only_b", "metrics": {column:
    {"higher_is_better", "mean_a", "mean_b", "diff", "ci", "p", "better"}}}`` where
    ``better`` names the method the difference favours ("a" or "b") only
    when the paired 95% CI excludes zero, else "tie"; the CI and ``p`` come
    from the same bootstrap resamples.
    """
    (ta, ma), (tb, mb) = a, b
    differ = mismatches([ma, mb], list(labels))
    if differ and not force:
        raise RigbenchError(f"cannot pair these results: {differ[0]} (--force to pair them anyway)")
    taus = [t for t in ma.taus if any(f"{t:g}" == f"{u:g}" for u in mb.taus)]
    cols = metric_columns(taus)
    ids_a, ids_b = ta.column("asset_id").to_pylist(), tb.column("asset_id").to_pylist()
    pos_b = {k: i for i, k in enumerate(ids_b)}
    both = [(i, pos_b[k]) for i, k in enumerate(ids_a) if k in pos_b]
    if not both:
        raise RigbenchError("the two results have no asset in common")
    ia, ib = (np.asarray(x) for x in zip(*both))
    va = np.column_stack([ta.column(c).to_numpy()[ia] for c in cols])
    vb = np.column_stack([tb.column(c).to_numpy()[ib] for c in cols])
    r = paired_difference(va, vb, n_boot, seed)
    metrics = {}
    for k, c in enumerate(cols):
        hib = higher_is_better(c)
        lo, hi = r["lo"][k], r["hi"][k]
        clear = lo > 0 or hi < 0  # the interval excludes zero
        better = "tie" if not clear else ("b" if (r["diff"][k] > 0) == hib else "a")
        metrics[c] = {
            "higher_is_better": hib,
            "mean_a": float(r["mean_a"][k]),
            "mean_b": float(r["mean_b"][k]),
            "diff": float(r["diff"][k]),
            "ci": [float(r["lo"][k]), float(r["hi"][k])],
            "p": float(r["p"][k]),
            "better": better,
        }
    return {
        "a": ma.method,
        "b": mb.method,
        "n": len(both),
        "only_a": len(ids_a) - len(both),
        "only_b": len(ids_b) - len(both),
        "n_boot": n_boot,
        "seed": seed,
        "forced": differ,
        "metrics": metrics,
    }

