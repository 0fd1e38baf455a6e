"""The split report: ``report.md`` + ``report.html`` with PNG histograms.

Shows each split's counts by category x joint-count bin side by side, the
quotas and their drift, the distribution checks (category share gap,
Kolmogorov-Smirnov distance of joint counts between train and test), what
the small-strata rule pooled and what stability kept. No timestamps or
absolute paths, so the report is byte-identical across identical runs.
"""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np

from ..dataset.bins import bin_labels, joint_bins
from .assign import SPLITS, SplitConfig, SplitResult

__all__ = ["category_share_gap", "ks_distance", "split_tables", "write_report"]


# Report rows follow the docs' category order; unknown categories come after, by name.
_CATEGORY_ORDER = ("humanoid", "tetrapod", "bird", "aquatic", "weapon", "vehicle", "other")


def _sorted_categories(category: np.ndarray) -> list[str]:
    known = {c: i for i, c in enumerate(_CATEGORY_ORDER)}
    return sorted(set(category.tolist()), key=lambda c: (known.get(c, len(known)), c))


def ks_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sample Kolmogorov-Smirnov statistic sup_x |F_a(x) - F_b(x)| of (n,) and (m,) samples."""
    a, b = np.sort(np.asarray(a, dtype=np.float64)), np.sort(np.asarray(b, dtype=np.float64))
    if len(a) == 0 or len(b) == 0:
        return float("nan")
    x = np.concatenate([a, b])
    fa = np.searchsorted(a, x, side="right") / len(a)
    fb = np.searchsorted(b, x, side="right") / len(b)
    return float(np.max(np.abs(fa - fb)))


def category_share_gap(category: np.ndarray, split: np.ndarray, a: str = "train", b: str = "test") -> float:
    """max over categories of |share in split a - share in split b| (a fraction, not percent)."""
    ca, cb = category[split == a], category[split == b]
    if len(ca) == 0 or len(cb) == 0:
        return float("nan")
    return float(max(abs(np.mean(ca == c) - np.mean(cb == c)) for c in np.unique(category)))


def split_tables(category: np.ndarray, n_joints: np.ndarray, split: np.ndarray,
                 bins: tuple[int, ...]) -> list[tuple[str, str, dict[str, int]]]:
    """(category, bin label, {split: count}) for every non-empty category x bin cell, sorted."""
    labels = np.asarray(bin_labels(bins), dtype=object)
    bin_of = labels[joint_bins(n_joints, bins)]
    rows = []
    for c in _sorted_categories(category):
        for lab in labels:
            cell = (category == c) & (bin_of == lab)
            if cell.any():
                rows.append((c, str(lab), {s: int(np.count_nonzero(cell & (split == s))) for s in SPLITS}))
    return rows


def _plots(folder: Path, category: np.ndarray, n_joints: np.ndarray, split: np.ndarray,
           config: SplitConfig, present: list[str]) -> list[Path]:
    # Figure + the Agg canvas directly: no pyplot state, no GUI backend, and faster to import.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    colors = {"train": "#1f77b4", "val": "#2ca02c", "test": "#d62728"}
    edges = np.histogram_bin_edges(n_joints.astype(np.float64), bins=min(60, max(10, len(np.unique(n_joints)))))
    fig = Figure(figsize=(8, 4), dpi=100)
    ax = fig.add_subplot()
    for s in present:
        density, _ = np.histogram(n_joints[split == s], bins=edges, density=True)
        ax.stairs(density, edges, linewidth=1.6, color=colors[s],
                  label=f"{s} (n={int(np.count_nonzero(split == s))})")
    for e in config.bins:
        ax.axvline(e, color="0.6", linestyle=":", linewidth=1)
    ax.set_xlabel("joints per asset")
    ax.set_ylabel("density")
    ax.set_title("Joint-count distribution per split (dotted: bin edges)")
    ax.legend()
    fig.tight_layout()
    joints_png = folder / "joint_counts.png"
    FigureCanvasAgg(fig).print_png(str(joints_png), metadata={"Software": None})

    cats = _sorted_categories(category)
    fig = Figure(figsize=(8, 4), dpi=100)
    ax = fig.add_subplot()
    width = 0.8 / max(1, len(present))
    for k, s in enumerate(present):
        shares = [100.0 * np.mean(category[split == s] == c) for c in cats]
        ax.bar(np.arange(len(cats)) + (k - (len(present) - 1) / 2) * width, shares, width, color=colors[s], label=s)
    ax.set_xticks(np.arange(len(cats)), cats)
    ax.set_ylabel("% of split")
    ax.set_title("Category share per split")
    ax.legend()
    fig.tight_layout()
    cats_png = folder / "categories.png"
    FigureCanvasAgg(fig).print_png(str(cats_png), metadata={"Software": None})
    return [joints_png, cats_png]


def _sections(result: SplitResult, category: np.ndarray, n_joints: np.ndarray, config: SplitConfig,
              previous_from: str | None) -> tuple[list[str], list[tuple[str, list[str], list[list[str]]]]]:
    """Summary lines and (title, header, rows) tables, shared by the md and html writers."""
    split = result.split
    totals = result.totals()
    present = [s for s in SPLITS if totals[s]]
    ks = ks_distance(n_joints[split == "train"], n_joints[split == "test"])
    gap = category_share_gap(category, split)
    cfg = config.describe()
    lines = [
        f"Mode: {'stratified by ' + ' x '.join(config.by) if config.stratify else 'group-aware random'}; "
        f"--test {cfg['test']}, --val {cfg['val']}, --bins {','.join(map(str, config.bins))}, --seed {config.seed}.",
        f"Assets: {sum(totals.values())} ({', '.join(f'{s} {totals[s]}' for s in SPLITS)}).",
        f"Train vs test: max category share gap {100 * gap:.2f} percentage points; "
        f"Kolmogorov-Smirnov distance of joint counts {ks:.4f}.",
        f"Stability: {result.kept} assets kept their split"
        + (f" (from {Path(previous_from).name})" if previous_from else " (no previous split)")
        + f", {result.joined} new assets joined their group's split, {result.placed} placed, "
        f"{result.removed} previously split assets no longer present, 0 moved.",
    ]
    if result.conflicts:
        lines.append(f"Warning: {len(result.conflicts)} near-duplicate groups already straddled splits in the "
                     f"previous assignment (kept as they were): {', '.join(result.conflicts[:10])}")
    if result.pooled:
        pools = sorted(set(result.pooled.values()))
        lines.append("Small strata (ideal share of the smallest split below one asset) were pooled: "
                     + "; ".join(f"{p} <- {', '.join(sorted(k for k, v in result.pooled.items() if v == p))}"
                                 for p in pools) + ".")
    else:
        lines.append("Small strata: none (every stratum's ideal share of the smallest split is >= 1 asset).")

    quota_rows = [[s, str(result.targets[s]), str(totals[s]), f"{totals[s] - result.targets[s]:+d}"] for s in SPLITS]
    side = []
    for c, lab, counts in split_tables(category, n_joints, split, config.bins):
        row = [c, lab]
        for s in present:
            row += [str(counts[s]), f"{100 * counts[s] / totals[s]:.1f}"]
        side.append(row)
    side_header = ["category", "joints"] + [h for s in present for h in (s, f"{s} %")]
    strata_rows = []
    for st in sorted(result.quotas):
        q, n = result.quotas[st], result.counts[st]
        strata_rows.append([st, str(sum(n.values()))] + [f"{n[s]} / {q[s]}" for s in ("test", "val")]
                           + [f"{(n['test'] - q['test']) + (n['val'] - q['val']):+d}"])
    tables = [
        ("Split sizes", ["split", "quota", "placed", "drift"], quota_rows),
        ("Counts by category x joint-count bin (share of each split, %)", side_header, side),
        ("Quotas per stratum (placed / quota)", ["stratum", "assets", "test", "val", "drift"], strata_rows),
    ]
    return lines, tables


def write_report(folder: Path, result: SplitResult, columns: dict[str, list], config: SplitConfig, *,
                 previous_from: str | None = None) -> list[Path]:
    """Write report.md, report.html and the PNGs into ``folder``; returns the paths written.

    ``columns``: the dataset's ``category`` and ``n_joints`` lists, aligned with ``result``.
    """
    category = np.asarray(columns["category"], dtype=object)
    n_joints = np.asarray(columns["n_joints"], dtype=np.int64)
    present = [s for s, n in result.totals().items() if n]
    pngs = _plots(folder, category, n_joints, result.split, config, present)
    lines, tables = _sections(result, category, n_joints, config, previous_from)

    md = ["# rigbench split report", ""] + [f"- {line}" for line in lines] + [""]
    for title, header, rows in tables:
        md += [f"## {title}", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        md += ["| " + " | ".join(r) + " |" for r in rows] + [""]
    md += ["## Distributions", ""] + [f"![{p.stem}]({p.name})" for p in pngs] + [""]
    md_path = folder / "report.md"
    md_path.write_text("\n".join(md))

    esc = html.escape
    body = ["<h1>rigbench split report</h1>", "<ul>"] + [f"<li>{esc(line)}</li>" for line in lines] + ["</ul>"]
    for title, header, rows in tables:
        body += [f"<h2>{esc(title)}</h2>", "<table>", "<tr>" + "".join(f"<th>{esc(h)}</th>" for h in header) + "</tr>"]
        body += ["<tr>" + "".join(f"<td>{esc(v)}</td>" for v in r) + "</tr>" for r in rows] + ["</table>"]
    body += ["<h2>Distributions</h2>"] + [f'<img src="{p.name}" alt="{p.stem}">' for p in pngs]
    style = ("body{font-family:sans-serif;max-width:60em;margin:2em auto}table{border-collapse:collapse}"
             "td,th{border:1px solid #ccc;padding:2px 8px;text-align:right}img{max-width:100%}")
    page = ["<!DOCTYPE html>", '<html><head><meta charset="utf-8"><title>rigbench split report</title>',
            f"<style>{style}</style></head><body>", *body, "</body></html>", ""]
    html_path = folder / "report.html"
    html_path.write_text("\n".join(page))
    return [md_path, html_path, *pngs]
