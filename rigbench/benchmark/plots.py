"""Leaderboard plots (matplotlib, Agg), returned as PNG bytes.

- ``metric_vs_joints``: per method, a metric's mean over ground-truth
  joint-count bins (log-spaced) against the bin's mean joint count, with the
  per-asset values as faint dots; one panel per metric.
- ``category_bars``: per category, one bar per method (a metric's mean with
  failures penalised), with the bootstrap 95% CI as error bars.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence

import numpy as np

__all__ = ["category_bars", "joint_ticks", "metric_vs_joints"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def joint_ticks(lo: float, hi: float) -> list[int]:
    """Readable joint-count ticks for a log axis over [lo, hi]: 1-2-5 steps, at least the two ends."""
    nice = [m * 10**e for e in range(0, 5) for m in (1, 2, 5)]
    ticks = [t for t in nice if lo <= t <= hi]
    if len(ticks) < 3:  # short range (e.g. 50-150): add its ends, rounded
        ticks = sorted({round(lo), *ticks, round(hi)})
    return ticks


def _int_ticks(ax, lo: float, hi: float) -> None:
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator, StrMethodFormatter

    # Log axes label only decades by default: a 50-150 range would show one "10^2". Plain integers instead.
    ax.xaxis.set_major_locator(FixedLocator(joint_ticks(lo, hi)))
    ax.xaxis.set_major_formatter(StrMethodFormatter("{x:.0f}"))
    ax.xaxis.set_minor_locator(NullLocator())
    ax.xaxis.set_minor_formatter(NullFormatter())


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
    _plt().close(fig)
    return buf.getvalue()


def _label(metric: str) -> str:
    return f"{metric} (x1e-2)" if metric.startswith("cd_") else metric


def _scale(metric: str) -> float:
    return 100.0 if metric.startswith("cd_") else 1.0


def metric_vs_joints(
    data: Mapping[str, tuple[np.ndarray, Mapping[str, np.ndarray]]], metrics: Sequence[str], *, n_bins: int = 8
) -> bytes:
    """PNG of each metric against GT joint count.

    data: method -> (n_joints (N,), {metric: values (N,)}). Bins are
    log-spaced between the smallest and largest joint count over all methods.
    """
    plt = _plt()
    fig, axes = plt.subplots(1, len(metrics), figsize=(5 * len(metrics), 3.6), squeeze=False)
    counts = np.concatenate([np.asarray(n, float) for n, _ in data.values()]) if data else np.ones(1)
    lo, hi = max(1.0, counts.min()), max(2.0, counts.max())
    edges = np.unique(np.geomspace(lo, hi * 1.0001, n_bins + 1))
    for ax, metric in zip(axes[0], metrics):
        for k, (method, (n, values)) in enumerate(data.items()):
            n = np.asarray(n, float)
            v = np.asarray(values[metric], float) * _scale(metric)
            color = f"C{k % 10}"
            ax.scatter(n, v, s=6, alpha=0.2, color=color)
            which = np.clip(np.searchsorted(edges, n, side="right") - 1, 0, len(edges) - 2)
            xs, ys = [], []
            for b in range(len(edges) - 1):
                sel = which == b
                if sel.any():
                    xs.append(n[sel].mean())
                    ys.append(v[sel].mean())
            ax.plot(xs, ys, "-o", color=color, label=method, markersize=4)
        ax.set_xscale("log")
        _int_ticks(ax, lo, hi)
        ax.set_xlabel("ground-truth joints")
        ax.set_ylabel(_label(metric))
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.suptitle("metric vs joint count (bin means; dots: assets)", fontsize=10)
    return _png(fig)


def category_bars(summaries: Mapping[str, Mapping], metric: str, *, key: str = "by_category") -> bytes:
    """PNG of grouped bars: ``metric`` per category (``key`` of the summaries) and method, with CIs.

    summaries: method -> the ``aggregate.summarize`` dict.
    """
    plt = _plt()
    groups = sorted({g for s in summaries.values() for g in s[key]})
    methods = list(summaries)
    width = 0.8 / max(1, len(methods))
    fig, ax = plt.subplots(figsize=(max(5.0, 1.2 * len(groups) * max(1, len(methods)) / 2 + 2), 3.6))
    x = np.arange(len(groups))
    for k, method in enumerate(methods):
        means, err = [], [[], []]
        for g in groups:
            m = summaries[method][key].get(g, {}).get("metrics", {}).get(metric, {})
            mean = m.get("mean")
            ci = m.get("ci") or [None, None]
            s = _scale(metric)
            means.append(np.nan if mean is None else mean * s)
            err[0].append(0.0 if mean is None or ci[0] is None else max(0.0, (mean - ci[0]) * s))
            err[1].append(0.0 if mean is None or ci[1] is None else max(0.0, (ci[1] - mean) * s))
        ax.bar(x + (k - (len(methods) - 1) / 2) * width, means, width, yerr=err, capsize=2, label=method)
    ax.set_xticks(x, groups)
    ax.set_ylabel(_label(metric))
    ax.set_title(f"{_label(metric)} by {key.removeprefix('by_').replace('_', ' ')} (95% CI)", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    return _png(fig)
