"""Leaderboards: several methods' results -> ``leaderboard.md`` and a self-contained ``index.html``.

Methods are ranked by F1 (at the first tau every result has; higher first),
ties broken by CD-J2J (lower first); both with their bootstrap 95% CIs and
failures penalised. The page also has per-category and per-joint-count-bin
tables, plots (``plots``) and a gallery of each method's best and worst assets
(``render``). Images are embedded in the HTML as data URIs, so the page opens
from disk with no server; ``leaderboard.md`` links the same PNGs in ``img/``.
"""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from ..dataset.reader import split_files
from ..errors import RigbenchError
from .aggregate import mismatches, summarize
from .scoring import ResultsMeta, read_results

__all__ = ["Report", "build_leaderboard", "markdown_table", "rank"]


@dataclass(frozen=True)
class Report:
    """What ``build_leaderboard`` wrote."""

    methods: list[str]  # in rank order
    markdown: Path
    html: Path
    n_images: int
    renderer: str  # "pyvista", "matplotlib" or "none" (no gallery)
    forced: list[str]  # what differs between results ranked with force=True


def rank(summaries: list[dict], f1: str) -> list[int]:
    """Indices of ``summaries`` best first: F1 ``f1`` mean descending, then CD-J2J mean ascending."""
    def key(i: int) -> tuple[float, float]:
        m = summaries[i]["metrics"]
        return (-(m[f1]["mean"] or 0.0), m["cd_j2j"]["mean"] if m["cd_j2j"]["mean"] is not None else np.inf)

    return sorted(range(len(summaries)), key=key)


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """A GitHub-flavoured Markdown table (first column left-aligned, others right)."""
    def cell(s: str) -> str:
        return str(s).replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(cell(h) for h in header) + " |",
             "|" + "|".join([":---"] + ["---:"] * (len(header) - 1)) + "|"]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def _v(m: dict | None, key: str = "mean", chamfer: bool = False) -> str:
    if not m or m.get(key) is None:
        return "-"
    return f"{100 * m[key]:.3f}" if chamfer else f"{m[key]:.4f}"


def _ci(m: dict, chamfer: bool = False) -> str:
    lo, hi = m["ci"]
    if lo is None:
        return _v(m, chamfer=chamfer)
    s = 100 if chamfer else 1
    digits = 3 if chamfer else 4
    return f"{m['mean'] * s:.{digits}f} [{lo * s:.{digits}f}, {hi * s:.{digits}f}]"


def _main_rows(summaries: list[dict], order: list[int], tau: str) -> tuple[list[str], list[list[str]]]:
    header = ["rank", "method", f"F1@{tau} [95% CI]", f"P@{tau}", f"R@{tau}", f"Acc@{tau}",
              "CD-J2J x1e-2 [95% CI]", "CD-J2B x1e-2", "CD-B2B x1e-2", f"F1@{tau} valid-only", "failed"]
    rows = []
    for r, i in enumerate(order, 1):
        s, m = summaries[i], summaries[i]["metrics"]
        c = s["counts"]
        rows.append([str(r), s["method"], _ci(m[f"f1@{tau}"]), _v(m[f"precision@{tau}"]), _v(m[f"recall@{tau}"]),
                     _v(m[f"accuracy@{tau}"]), _ci(m["cd_j2j"], True), _v(m["cd_j2b"], chamfer=True),
                     _v(m["cd_b2b"], chamfer=True), _v(m[f"f1@{tau}"], "valid_mean"), f"{c['failed']}/{c['assets']}"])
    return header, rows


def _breakdown_rows(summaries: list[dict], order: list[int], key: str, tau: str) -> tuple[list[str], list[list[str]]]:
    groups = sorted({g for s in summaries for g in s[key]}, key=_group_key)
    header = [key.removeprefix("by_").replace("_", " ")] + [
        f"{summaries[i]['method']}: F1 / CD-J2J (n)" for i in order
    ]
    rows = []
    for g in groups:
        row = [g]
        for i in order:
            b = summaries[i][key].get(g)
            if b is None:
                row.append("-")
                continue
            m = b["metrics"]
            row.append(f"{_v(m[f'f1@{tau}'])} / {_v(m['cd_j2j'], chamfer=True)} ({b['n']})")
        rows.append(row)
    return header, rows


def _group_key(g: str) -> tuple[float, str]:
    # Joint bins ("<5", "5-49", "150+") sort by their lower edge; other labels alphabetically.
    head = g.lstrip("<").split("-")[0].rstrip("+")
    try:
        return (float(head) - (0.5 if g.startswith("<") else 0.0), g)
    except ValueError:
        return np.inf, g


def _common(metas: list[ResultsMeta], paths: list[Path], force: bool) -> tuple[str, list[str]]:
    """The first tau all results share, and what differs between them (refused unless ``force``)."""
    first = metas[0]
    differ = mismatches(metas, [str(p) for p in paths])
    if differ and not force:
        raise RigbenchError(f"cannot rank these results together: {differ[0]} (--force to rank them anyway)")
    for t in first.taus:
        if all(any(f"{t:g}" == f"{u:g}" for u in m.taus) for m in metas):
            return f"{t:g}", differ
    raise RigbenchError("the results share no tau; score them with a common --tau")


def _gallery_assets(tables: list[pa.Table], tau: str) -> list[list[tuple[str, str, int]]]:
    """Per method: [("best"|"worst", asset_id, row)], by F1 then CD-J2J; worst among valid when any."""
    picks = []
    for t in tables:
        f1, cd = t.column(f"f1@{tau}").to_numpy(), t.column("cd_j2j").to_numpy()
        ok = t.column("ok").to_numpy(zero_copy_only=False).astype(bool)
        order = np.lexsort((cd, -f1))  # best first
        ids = t.column("asset_id").to_pylist()
        valid = order[ok[order]] if ok.any() else order
        chosen = [("best", int(valid[0])), ("worst", int(valid[-1]))] if len(valid) else []
        picks.append([(label, ids[r], r) for label, r in chosen if not (label == "worst" and len(valid) == 1)])
    return picks


def _read_gt_rows(root: Path, split: str, ids: set[str]) -> dict[str, dict]:
    cols = ["asset_id", "vertices", "faces", "joints", "parents"]
    out = {}
    for f in split_files(root, split):
        t = pq.read_table(f, columns=cols)
        t = t.filter(pc.is_in(t.column("asset_id"), value_set=pa.array(sorted(ids), pa.string())))
        for row in t.to_pylist():
            out[row["asset_id"]] = row
    return out


def _gallery(tables, metas, gt: Path | None, tau: str, img: Path, order: list[int]
             ) -> tuple[list[tuple[str, str, str]], str, str]:
    """Render the gallery in rank ``order``; returns ([(method, caption, png file name)], renderer, note)."""
    from .render import render_pair, renderer

    picks = _gallery_assets(tables, tau)
    root = Path(gt) if gt is not None else Path(metas[0].gt)
    try:
        rows = _read_gt_rows(root, metas[0].split, {a for p in picks for _, a, _ in p})
    except (RigbenchError, OSError, pa.ArrowException) as err:
        return [], "none", f"gallery skipped: ground truth not readable ({err})"
    backend = renderer()
    items = []
    for k in order:
        t, meta = tables[k], metas[k]
        for label, asset_id, r in picks[k]:
            g = rows.get(asset_id)
            if g is None:
                continue
            pj, pp = t.column("pred_joints")[r].as_py(), t.column("pred_parents")[r].as_py()
            f1 = t.column(f"f1@{tau}")[r].as_py()
            cd = t.column("cd_j2j")[r].as_py()
            failure = t.column("failure")[r].as_py()
            name = t.column("name")[r].as_py() if "name" in t.column_names else None
            caption = f"{meta.method} {label}: {name or asset_id[:12]} F1 {f1:.3f} CD-J2J {100 * cd:.2f}"
            caption += f" (failed: {failure})" if failure else ""
            png = render_pair(np.asarray(g["vertices"]), np.asarray(g["faces"]),
                              (np.asarray(g["joints"]), np.asarray(g["parents"])),
                              None if pj is None else (np.asarray(pj), np.asarray(pp)),
                              title=f"{meta.method} {label}", backend=backend)
            png_name = f"gallery-{k}-{label}.png"
            (img / png_name).write_bytes(png)
            items.append((meta.method, caption, png_name))
    note = "" if backend == "pyvista" else "renders drawn with matplotlib (pyvista could not render off-screen here)"
    return items, backend, note


def _html_table(header: list[str], rows: list[list[str]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _data_uri(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode()


_CSS = """body{font-family:system-ui,sans-serif;margin:2em;max-width:1400px;color:#222}
table{border-collapse:collapse;margin:1em 0;font-size:13px}th,td{border:1px solid #ccc;padding:4px 8px}
th{background:#f0f0f0}td:not(:first-child){text-align:right}.plots img{max-width:100%;margin:.5em 0}
.gallery{display:flex;flex-wrap:wrap;gap:12px}.gallery figure{margin:0;width:360px}
figcaption{font-size:12px}.note{color:#555;font-size:13px}"""


def build_leaderboard(results: list[str | Path], out: str | Path, *, gt: str | Path | None = None,
                      n_boot: int = 1000, seed: int = 0, gallery: bool = True, force: bool = False) -> Report:
    """Write ``out/leaderboard.md``, ``out/index.html`` and ``out/img/*.png`` from results Parquets.

    Results from different datasets, splits, protocols or preprocessing are
    refused with one line; ``force`` ranks them anyway and the page says
    what differs.
    """
    from .plots import category_bars, metric_vs_joints

    if not results:
        raise RigbenchError("leaderboard needs at least one results file")
    paths = [Path(p) for p in results]
    loaded = [read_results(p) for p in paths]
    tables, metas = [t for t, _ in loaded], [m for _, m in loaded]
    tau, differ = _common(metas, paths, force)
    summaries = [summarize(t, m, n_boot=n_boot, seed=seed) for t, m in loaded]
    order = rank(summaries, f"f1@{tau}")
    out = Path(out)
    img = out / "img"
    img.mkdir(parents=True, exist_ok=True)
    f1 = f"f1@{tau}"
    by_method = {summaries[i]["method"]: summaries[i] for i in order}
    plots = {
        "metric-vs-joints.png": metric_vs_joints(
            {metas[i].method: (tables[i].column("n_joints").to_numpy(),
                               {c: tables[i].column(c).to_numpy() for c in (f1, "cd_j2j")}) for i in order},
            [f1, "cd_j2j"]),
        "f1-by-category.png": category_bars(by_method, f1),
        "cd-j2j-by-category.png": category_bars(by_method, "cd_j2j"),
    }
    for name, png in plots.items():
        (img / name).write_bytes(png)
    items, backend, note = _gallery(tables, metas, gt, tau, img, order) if gallery else ([], "none", "gallery off")
    main = _main_rows(summaries, order, tau)
    cats = _breakdown_rows(summaries, order, "by_category", tau)
    bins = _breakdown_rows(summaries, order, "by_joint_bin", tau)
    meta0 = metas[0]
    about = (f"split `{meta0.split}`, protocol `{meta0.protocol}`, tau {tau}, {summaries[0]['counts']['assets']} "
             f"assets; means include failures (F1 = 0, chamfers of one joint at the box centre); "
             f"95% bootstrap CIs ({n_boot} resamples, seed {seed}); chamfers in units of 1e-2 of the box.")
    if meta0.peer_preprocess != "none":
        about += f" Both sides preprocessed as {meta0.peer_preprocess}."
    if differ:
        about += (" FORCED (--force): these results are not comparable as scored: " + "; ".join(differ) + ".")
    md = ["# rigbench leaderboard", "", about, "", markdown_table(*main), "## By category", "",
          markdown_table(*cats), "## By joint count", "", markdown_table(*bins), "## Plots", ""]
    md += [f"![{n}](img/{n})" for n in plots]
    if items:
        md += ["", "## Gallery (green: ground truth, orange: prediction)", ""]
        md += [f"![{html.escape(c)}](img/{n})" for _, c, n in items]
    if note:
        md += ["", f"_{note}_"]
    (out / "leaderboard.md").write_text("\n".join(md) + "\n")
    figures = "".join(f'<figure><img src="{_data_uri(img / n)}" alt="{html.escape(c)}" width="360">'
                      f"<figcaption>{html.escape(c)}</figcaption></figure>" for _, c, n in items)
    page = [
        "<!doctype html><html><head><meta charset='utf-8'><title>rigbench leaderboard</title>",
        f"<style>{_CSS}</style></head><body><h1>rigbench leaderboard</h1>",
        f"<p class='note'>{html.escape(about.replace('`', ''))}</p>", _html_table(*main),
        "<h2>By category</h2>", _html_table(*cats), "<h2>By joint count</h2>", _html_table(*bins),
        "<h2>Plots</h2><div class='plots'>",
        *[f'<img src="{_data_uri(img / n)}" alt="{n}">' for n in plots], "</div>",
        "<h2>Gallery</h2><p class='note'>green: ground truth, orange: prediction. "
        f"{html.escape(note)}</p><div class='gallery'>{figures}</div></body></html>",
    ]
    (out / "index.html").write_text("\n".join(page))
    return Report([summaries[i]["method"] for i in order], out / "leaderboard.md", out / "index.html",
                  len(plots) + len(items), backend, differ)
