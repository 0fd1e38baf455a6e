"""The curation report: ``OUT/report.md`` and a self-contained ``OUT/report.html``.

Counts per status, per rejection reason, per category and per format, a
histogram of bone counts of the accepted assets (PNG written next to the
reports and embedded in the HTML as a data URI, so the HTML file stands
alone), and the accepted assets whose inferred category is uncertain
(confidence below ``LOW_CONFIDENCE``), with the signals that decided it, so
a curator can pin them with ``--categories FILE``.
"""

from __future__ import annotations

import base64
import html
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..dataset.shards import atomic_path

__all__ = ["bone_histogram_png", "review_categories", "summarize", "write_report"]


def review_categories(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Accepted assets with an inferred category below ``LOW_CONFIDENCE``, least confident first."""
    from ..semantics.categories import LOW_CONFIDENCE

    low = [r for r in records if r["status"] == "accepted" and r.get("category_source") == "inferred"
           and r.get("category_confidence") is not None and r["category_confidence"] < LOW_CONFIDENCE]
    return sorted(low, key=lambda r: (r["category_confidence"], r["path"]))


def summarize(records: Sequence[dict[str, Any]]) -> dict[str, list[tuple[str, int]]]:
    """Tables of (key, count), most frequent first: status, reasons, categories, formats."""
    def table(counter: Counter) -> list[tuple[str, int]]:
        return sorted(counter.items(), key=lambda kv: (-kv[1], kv[0]))

    accepted = [r for r in records if r["status"] == "accepted"]
    return {
        "status": table(Counter(r["status"] for r in records)),
        "rejected or failed, by reason": table(Counter(
            f"{r['status']}: {r.get('reason')}" for r in records if r["status"] in ("rejected", "failed"))),
        "accepted, by category": table(Counter(r.get("category") or "unknown" for r in accepted)),
        "accepted / loaded, by format": table(Counter(
            f"{r.get('format')}: {r['status']}" for r in records if r.get("format"))),
        "not assets, by kind": table(Counter(r.get("reason") for r in records if r["status"] == "not_an_asset")),
    }


# The histogram is drawn straight into pixels (numpy) and written as a PNG by hand:
# matplotlib took ~0.6 s of every curation run to import for one bar chart. Its
# title and axis names are the report's text around the image.
_W, _H, _PAD = 600, 240, 24
_BAR, _EDGE, _AXIS = (0x44, 0x77, 0xAA), (0xAA, 0x33, 0x77), (0x33, 0x33, 0x33)


def _png(rgb: np.ndarray) -> bytes:
    """(H, W, 3) uint8 -> PNG bytes (8-bit RGB, no metadata: the bytes depend on the pixels only)."""
    import struct
    import zlib

    h, w, _ = rgb.shape
    raw = np.concatenate([np.zeros((h, 1), np.uint8), rgb.reshape(h, w * 3)], axis=1)  # filter 0 per row

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    head = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", head) + chunk(b"IDAT", zlib.compress(raw.tobytes(), 9)) \
        + chunk(b"IEND", b"")


def bone_histogram_png(bone_counts: Sequence[int]) -> bytes:
    """PNG bytes of a histogram of bone counts: up to 60 bins from 0, dashed marks at 50 and 150 bones."""
    img = np.full((_H, _W, 3), 255, np.uint8)
    counts = np.asarray(bone_counts, dtype=float)
    hi = max(10.0, float(counts.max()) + 1) if len(counts) else 10.0
    edges = np.linspace(0, hi, min(60, int(hi) + 1))
    x0, x1, y0, y1 = _PAD, _W - _PAD, _PAD, _H - _PAD  # plot box; y grows downwards

    def px(v: float) -> int:
        return round(x0 + (x1 - x0) * v / hi)

    if len(counts):
        hist, _ = np.histogram(counts, bins=edges)
        top = max(1, int(hist.max()))
        for k, n in enumerate(hist.tolist()):
            if n:
                left, right = px(edges[k]), max(px(edges[k]) + 1, px(edges[k + 1]) - 1)
                img[y1 - round((y1 - y0) * n / top):y1, left:right] = _BAR
    for edge in (50, 150):
        if edge < hi:
            x = px(edge)
            for y in range(y0, y1, 8):  # dashed
                img[y:y + 4, x] = _EDGE
    img[y1, x0:x1] = _AXIS
    img[y0:y1 + 1, x0] = _AXIS
    return _png(img)


def _md_table(title: str, rows: list[tuple[str, int]]) -> str:
    lines = [f"## {title}", "", "| | count |", "|---|---:|"]
    lines += [f"| {k} | {v} |" for k, v in rows] or ["| (none) | 0 |"]
    return "\n".join(lines) + "\n"


def _html_table(title: str, rows: list[tuple[str, int]]) -> str:
    body = "".join(f"<tr><td>{html.escape(str(k))}</td><td>{v}</td></tr>" for k, v in rows)
    body = body or "<tr><td>(none)</td><td>0</td></tr>"
    return f"<h2>{html.escape(title)}</h2><table><tr><th></th><th>count</th></tr>{body}</table>"


_CAPTION = ("Bones per accepted asset ({n} assets): x from 0 to the largest count, bar height = assets; "
            "dashed lines at 50 and 150 bones (the density bins).")


def _audit_files(out: Path, audit: Any) -> tuple[dict[str, str], dict[str, str]]:
    """Write the audit PNGs under ``out/audit/``; returns {path: file}, {category: file} (relative to ``out``)."""
    thumbs, sheets = {}, {}
    for k, path in enumerate(sorted(audit.rejected)):
        thumbs[path] = f"audit/rejected-{k:04d}.png"
    for cat in sorted(audit.sheets):
        sheets[cat] = f"audit/accepted-{cat}.png"
    pngs = [(thumbs[p], audit.rejected[p]) for p in thumbs] + [(sheets[c], audit.sheets[c]) for c in sheets]
    for rel, png in pngs:
        with atomic_path(out / rel) as tmp:
            tmp.write_bytes(png)
    return thumbs, sheets


def _data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode()


def _audit_md(audit: Any, thumbs: dict[str, str], sheets: dict[str, str], problems: list) -> list[str]:
    md = ["", "## visual audit: rejected assets", "",
          "Mesh in grey, skeleton in green; magenta: the joints the verdict blames (leaves outside the mesh for "
          "`terminal_outside_mesh`, the roots for `multiple_roots`).", ""]
    for r in problems:
        if r["path"] in thumbs:
            md += [f"### {r['path']} ({r.get('reason')}, {audit.marked.get(r['path'], 0)} joints marked)", "",
                   f"![{r['path']}]({thumbs[r['path']]})", ""]
        elif r["path"] in audit.missing:
            md += [f"### {r['path']} ({r.get('reason')})", "", audit.missing[r["path"]], ""]
    md += ["## visual audit: accepted assets by category", ""]
    for cat, rel in sheets.items():
        drawn, total = audit.sheet_counts[cat]
        md += [f"### {cat} ({drawn} of {total} drawn)", "", f"![{cat}]({rel})", ""]
    return md


def _audit_html(audit: Any, problems: list) -> str:
    cells = []
    for r in problems:
        p = r["path"]
        if p in audit.rejected:
            cells.append(f"<figure><img alt='{html.escape(p)}' src='{_data_uri(audit.rejected[p])}'>"
                         f"<figcaption>{html.escape(p)}<br>{html.escape(str(r.get('reason')))}: "
                         f"{audit.marked.get(p, 0)} joints marked</figcaption></figure>")
        elif p in audit.missing:
            cells.append(f"<figure class='none'><div>{html.escape(audit.missing[p])}</div>"
                         f"<figcaption>{html.escape(p)}<br>{html.escape(str(r.get('reason')))}</figcaption></figure>")
    sheets = "".join(f"<h3>{html.escape(c)} ({audit.sheet_counts[c][0]} of {audit.sheet_counts[c][1]} drawn)</h3>"
                     f"<img alt='{html.escape(c)}' src='{_data_uri(png)}'>" for c, png in sorted(audit.sheets.items()))
    return ("<h2>visual audit: rejected assets</h2><p>Mesh in grey, skeleton in green; magenta: the joints the "
            "verdict blames (leaves outside the mesh, extra roots).</p>"
            f"<div class='thumbs'>{''.join(cells)}</div><h2>visual audit: accepted assets by category</h2>{sheets}")


def write_report(out: Path, records: Sequence[dict[str, Any]], audit: Any = None) -> tuple[Path, Path]:
    """Write ``report.md``, ``report.html`` and ``bones.png`` under ``out``; returns the two reports.

    ``audit``: a ``curation.audit.Audit`` to show (thumbnails of rejected
    assets, contact sheets per category); its PNGs go to ``out/audit/`` and
    are embedded in the HTML.
    """
    tables = summarize(records)
    bones = [int(r["n_joints"]) - 1 for r in records if r["status"] == "accepted" and r.get("n_joints")]
    png = bone_histogram_png(bones)
    with atomic_path(out / "bones.png") as tmp:
        tmp.write_bytes(png)
    problems = sorted((r for r in records if r["status"] in ("rejected", "failed")), key=lambda r: r["path"])
    md = ["# rigbench curation report", "",
          f"{len(records)} files; {sum(r['status'] == 'accepted' for r in records)} accepted.", ""]
    md += [_md_table(title, rows) for title, rows in tables.items()]
    review = review_categories(records)
    md += [f"## categories to review ({len(review)}: inferred with low confidence)", "",
           "Pin them with `rigbench curate ... --categories FILE` (path,category).", "",
           "| path | category | confidence | signals |", "|---|---|---:|---|"]
    md += [f"| {r['path']} | {r['category']} | {r['category_confidence']:.2f} | "
           f"{'; '.join(r.get('category_signals') or []).replace('|', '/')} |" for r in review] or ["| (none) | | | |"]
    md += ["", "## bone counts", "", _CAPTION.format(n=len(bones)), "", "![bone-count histogram](bones.png)", "",
           "## rejected and failed files", "",
           "| path | status | reason | detail |", "|---|---|---|---|"]
    md += [f"| {r['path']} | {r['status']} | {r.get('reason')} | {(r.get('detail') or '').replace('|', '/')} |"
           for r in problems]
    if audit is not None:
        thumbs, sheet_files = _audit_files(out, audit)
        md += _audit_md(audit, thumbs, sheet_files, problems)
    md_path, html_path = out / "report.md", out / "report.html"
    with atomic_path(md_path) as tmp:
        tmp.write_text("\n".join(md) + "\n")
    rows = "".join(f"<tr><td>{html.escape(r['path'])}</td><td>{r['status']}</td><td>{html.escape(str(r.get('reason')))}"
                   f"</td><td>{html.escape(r.get('detail') or '')}</td></tr>" for r in problems)
    page = ("<!doctype html><html><head><meta charset='utf-8'><title>rigbench curation report</title><style>"
            "body{font-family:sans-serif;max-width:60em;margin:2em auto}table{border-collapse:collapse;margin:1em 0}"
            "td,th{border:1px solid #ccc;padding:2px 8px;text-align:left}"
            ".thumbs{display:flex;flex-wrap:wrap;gap:8px}figure{margin:0;width:240px;font-size:11px}"
            "figure.none div{height:120px;border:1px dashed #aaa;padding:4px}</style></head><body>"
            f"<h1>rigbench curation report</h1><p>{len(records)} files.</p>"
            + "".join(_html_table(t, r) for t, r in tables.items())
            + f"<h2>categories to review ({len(review)}: inferred with low confidence)</h2>"
            + "<table><tr><th>path</th><th>category</th><th>confidence</th><th>signals</th></tr>"
            + ("".join(f"<tr><td>{html.escape(r['path'])}</td><td>{html.escape(r['category'])}</td>"
                       f"<td>{r['category_confidence']:.2f}</td>"
                       f"<td>{html.escape('; '.join(r.get('category_signals') or []))}</td></tr>" for r in review)
               or "<tr><td>(none)</td><td></td><td></td><td></td></tr>") + "</table>"
            + f"<h2>bone counts</h2><p>{_CAPTION.format(n=len(bones))}</p>"
              f"<img alt='bone-count histogram' src='data:image/png;base64,"
              f"{base64.b64encode(png).decode()}'>"
            + f"<h2>rejected and failed files</h2><table><tr><th>path</th><th>status</th><th>reason</th>"
              f"<th>detail</th></tr>{rows}</table>"
            + (_audit_html(audit, problems) if audit is not None else "") + "</body></html>\n")
    with atomic_path(html_path) as tmp:
        tmp.write_text(page)
    return md_path, html_path
