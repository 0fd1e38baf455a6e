"""Visual audit for the curation report: thumbnails of rejected assets, contact sheets of accepted ones.

A curator checks the verdicts by looking: every rejected asset that loads
is drawn (mesh, skeleton) with the joints its verdict blames in magenta:
the leaves outside the mesh for ``terminal_outside_mesh``, every root (or
the top of every joined bone tree) for ``multiple_roots``. Accepted assets
are drawn small, up to ``per_category`` per category (first by path), on
one contact sheet per category. Assets are re-read from ``raw`` with the
loader the run used and cleaned by the same filters, so the picture shows
what was judged. Files that do not load get no picture (the report says
why). Rendering: ``curation.render`` with its matplotlib backend (the same
bytes on every machine).
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import RigbenchError

__all__ = ["Audit", "blamed_joints", "build_audit", "contact_sheet"]

_MAX_FACES = 1500  # thumbnails: a face subsample is enough to see the shape
# matplotlib, not pyvista: the same PNG bytes on every machine (no GL stack, no probe) and faster here.
_BACKEND = "matplotlib"


@dataclass
class Audit:
    """What the report shows: {path: png bytes} of rejected assets, {category: png} sheets, notes."""

    rejected: dict[str, bytes] = field(default_factory=dict)
    marked: dict[str, int] = field(default_factory=dict)  # path -> joints marked
    missing: dict[str, str] = field(default_factory=dict)  # path -> why there is no thumbnail
    sheets: dict[str, bytes] = field(default_factory=dict)
    sheet_counts: dict[str, tuple[int, int]] = field(default_factory=dict)  # category -> (drawn, accepted)


def blamed_joints(asset: Any, reason: str, filter_config: Any) -> np.ndarray:
    """Joint indices the ``reason`` verdict is about (empty when it names no joint)."""
    from .filters import outside_leaves

    sk = asset.skeleton
    if reason == "terminal_outside_mesh":
        return outside_leaves(asset, filter_config)
    if reason == "multiple_roots":
        roots = np.flatnonzero(sk.parents < 0)
        if len(roots) > 1:
            return roots
        # The loader joined the trees under one root: mark each tree's top.
        return np.flatnonzero(sk.parents == roots[0]) if len(roots) else roots
    return np.zeros(0, np.int64)


def _frame(asset: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices, faces, joints) in the normalized frame, faces subsampled evenly for speed."""
    norm = asset.normalization
    faces = np.asarray(asset.faces)
    if len(faces) > _MAX_FACES:
        faces = faces[np.linspace(0, len(faces) - 1, _MAX_FACES).astype(np.int64)]
    return norm.apply(asset.vertices), faces, norm.apply(asset.skeleton.joints)


def _load_clean(raw: Path, rec: dict[str, Any], work: Any) -> Any:
    from .filters import filter_asset
    from .work import FileTask, _load

    task = FileTask(rec["path"], str(raw / rec["path"]), rec.get("format") or "", rec.get("asset_id") or "")
    assets = _load(task, work)
    if not assets:
        raise RigbenchError(f"{rec['path']}: no rigged asset in the file")
    return filter_asset(assets[0], work.filter_config()).asset


def contact_sheet(tiles: Sequence[tuple[str, bytes]], columns: int = 4) -> bytes:
    """One PNG of ``tiles`` (caption, png bytes) in a grid, captions under each tile."""
    from PIL import Image, ImageDraw

    images = [Image.open(io.BytesIO(png)).convert("RGB") for _, png in tiles]
    w = max(im.width for im in images)
    h = max(im.height for im in images)
    cap = 16
    rows = (len(images) + columns - 1) // columns
    sheet = Image.new("RGB", (columns * w, rows * (h + cap)), "white")
    draw = ImageDraw.Draw(sheet)
    for k, ((caption, _), im) in enumerate(zip(tiles, images)):
        x, y = (k % columns) * w, (k // columns) * (h + cap)
        sheet.paste(im, (x, y))
        draw.text((x + 4, y + h + 2), caption[: w // 7], fill="black")
    buf = io.BytesIO()
    sheet.save(buf, format="PNG")
    return buf.getvalue()


def build_audit(raw: Path, records: Sequence[dict[str, Any]], work: Any, *, max_rejected: int = 200,
                per_category: int = 12, size: int = 240) -> Audit:
    """Render the audit of one curation run; never raises for a bad file (it is noted instead)."""
    from .render import render_asset

    audit = Audit()
    rejected = sorted((r for r in records if r["status"] == "rejected"), key=lambda r: r["path"])
    accepted = sorted((r for r in records if r["status"] == "accepted"), key=lambda r: r["path"])
    if not rejected and not accepted:
        return audit
    backend = _BACKEND
    for k, rec in enumerate(rejected):
        if k >= max_rejected:
            audit.missing[rec["path"]] = f"not drawn: the report draws the first {max_rejected} rejected files"
            continue
        try:
            asset = _load_clean(raw, rec, work)
        except Exception as err:  # a file that does not load has nothing to draw
            why = str(err).replace(str(raw / rec["path"]), rec["path"])[:160]
            audit.missing[rec["path"]] = f"no thumbnail: the file does not load ({why})"
            continue
        v, f, j = _frame(asset)
        blamed = blamed_joints(asset, rec.get("reason") or "", work.filter_config())
        audit.marked[rec["path"]] = len(blamed)
        title = str(rec.get("reason"))  # the caption under it names the file
        audit.rejected[rec["path"]] = render_asset(v, f, (j, asset.skeleton.parents), marks=j[blamed],
                                                   title=title, size=size, backend=backend)
    by_cat: dict[str, list[dict[str, Any]]] = {}
    for rec in accepted:
        by_cat.setdefault(rec.get("category") or "unknown", []).append(rec)
    for cat in sorted(by_cat):
        tiles = []
        for rec in by_cat[cat][:per_category]:
            try:
                asset = _load_clean(raw, rec, work)
            except Exception:  # accepted once, unreadable now (moved or changed): skip the tile
                continue
            v, f, j = _frame(asset)
            tiles.append((Path(rec["path"]).name, render_asset(v, f, (j, asset.skeleton.parents), size=size // 4 * 3,
                                                               backend=backend)))
        if tiles:
            audit.sheets[cat] = contact_sheet(tiles)
            audit.sheet_counts[cat] = (len(tiles), len(by_cat[cat]))
    return audit
