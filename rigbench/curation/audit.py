"""Visual audit for the curation report: thumbnails of rejected assets, contact sheets of accepted ones.

A curator checks the verdicts by looking: every rejected asset that loads
is drawn (mesh, skeleton) with the joints its verdict blames in magenta:
the leaves outside the mesh for ``terminal_outside_mesh``, every root (or
the top of every joined bone tree) for ``multiple_roots``. Accepted assets
are drawn small, up to ``per_category`` per category (first by path), on
one contact sheet per category. Nothing is read twice: a rejected asset's
thumbnail is drawn by the worker that judged it, while the cleaned asset
is loaded (``thumbnail``; kept in its ``FileResult`` and so in the resume
cache), and an accepted asset's tile is drawn from its shard row (the
normalized mesh and joints the dataset holds). Only a rejected result
without a thumbnail (a cache written by an older rigbench) is re-read from
``raw`` with the loader the run used. Files that do not load get no
picture (the report says why). Rendering: ``curation.render``'s raster
backend (numpy scanlines and PIL, about a millisecond a picture, the same bytes on every machine).
"""

from __future__ import annotations

import base64
import io
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import RigbenchError

__all__ = ["Audit", "blamed_joints", "build_audit", "contact_sheet", "thumbnail"]

_MAX_FACES = 1000  # thumbnails: a face subsample is enough to see the shape
# Not pyvista nor matplotlib: the same PNG bytes on every machine (no GL stack, no probe), ~1.5 ms a picture
# against ~300 ms for a matplotlib 3D axes (and ~0.6 s to import it).
_BACKEND = "raster"
_SIZE = 240  # rejected thumbnails; accepted tiles are 3/4 of it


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


def _few(faces: Any) -> np.ndarray:
    faces = np.asarray(faces)
    if len(faces) > _MAX_FACES:
        faces = faces[np.linspace(0, len(faces) - 1, _MAX_FACES).astype(np.int64)]
    return faces


def _frame(asset: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices, faces, joints) in the normalized frame, faces subsampled evenly for speed."""
    norm = asset.normalization
    return norm.apply(asset.vertices), _few(asset.faces), norm.apply(asset.skeleton.joints)


def _draw_rejected(asset: Any, reason: str, filter_config: Any, size: int) -> tuple[bytes, int]:
    from .render import render_asset

    v, f, j = _frame(asset)
    blamed = blamed_joints(asset, reason, filter_config)
    # The title names the verdict; the caption under it names the file.
    png = render_asset(v, f, (j, asset.skeleton.parents), marks=j[blamed], title=str(reason), size=size,
                       backend=_BACKEND)
    return png, len(blamed)


def thumbnail(asset: Any, reason: str, filter_config: Any, size: int = _SIZE) -> tuple[str | None, int | None]:
    """(base64 PNG, joints marked) of a rejected, cleaned asset; (None, None) when it cannot be drawn.

    Run by the curation worker that judged the asset; never raises (a
    picture must not change a verdict).
    """
    try:
        png, marked = _draw_rejected(asset, reason, filter_config, size)
    except Exception:
        return None, None
    return base64.b64encode(png).decode("ascii"), marked


def _load_clean(raw: Path, rec: dict[str, Any], work: Any) -> Any:
    from .filters import filter_asset
    from .work import FileTask, _load

    task = FileTask(rec["path"], str(raw / rec["path"]), rec.get("format") or "", rec.get("asset_id") or "")
    assets = _load(task, work)
    if not assets:
        raise RigbenchError(f"{rec['path']}: no rigged asset in the file")
    return filter_asset(assets[0], work.filter_config()).asset


def contact_sheet(tiles: Sequence[tuple[str, Any]], columns: int = 4) -> bytes:
    """One PNG of ``tiles`` (caption, png bytes or a PIL image) in a grid, captions under each tile."""
    from PIL import Image, ImageDraw

    images = [(Image.open(io.BytesIO(t)) if isinstance(t, bytes) else t).convert("RGB") for _, t in tiles]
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
    sheet.save(buf, format="PNG", compress_level=1)
    return buf.getvalue()


def build_audit(raw: Path, records: Sequence[dict[str, Any]], work: Any, *,
                thumbs: Mapping[str, tuple[str | None, int | None]] | None = None,
                rows: Mapping[str, Callable[[], dict[str, Any]]] | None = None, max_rejected: int = 200,
                per_category: int = 12, size: int = _SIZE) -> Audit:
    """Render the audit of one curation run; never raises for a bad file (it is noted instead).

    thumbs: path -> (base64 PNG, joints marked) the workers drew for
    rejected assets; rows: path -> loader of an accepted asset's shard row
    (its tile is drawn from it). An accepted path without a row, or a
    rejected one that loaded but has no thumbnail, is read from ``raw``.
    """
    from .render import GT_COLOR, raster_image

    thumbs, rows = thumbs or {}, rows or {}
    audit = Audit()
    rejected = sorted((r for r in records if r["status"] == "rejected"), key=lambda r: r["path"])
    accepted = sorted((r for r in records if r["status"] == "accepted"), key=lambda r: r["path"])
    for k, rec in enumerate(rejected):
        path = rec["path"]
        if k >= max_rejected:
            audit.missing[path] = f"not drawn: the report draws the first {max_rejected} rejected files"
            continue
        b64, marked = thumbs.get(path) or (None, None)
        if b64 is not None:
            audit.rejected[path], audit.marked[path] = base64.b64decode(b64), int(marked or 0)
            continue
        if rec.get("n_joints") is None:  # rejected while loading: the verdict's detail says why
            why = f"{path}: {rec.get('detail') or rec.get('reason')}".replace(str(raw / path), path)[:160]
            audit.missing[path] = f"no thumbnail: the file does not load ({why})"
            continue
        try:
            asset = _load_clean(raw, rec, work)
            audit.rejected[path], audit.marked[path] = _draw_rejected(asset, rec.get("reason") or "",
                                                                      work.filter_config(), size)
        except Exception as err:  # a file that does not load has nothing to draw
            why = str(err).replace(str(raw / path), path)[:160]
            audit.missing[path] = f"no thumbnail: the file does not load ({why})"
    by_cat: dict[str, list[dict[str, Any]]] = {}
    for rec in accepted:
        by_cat.setdefault(rec.get("category") or "unknown", []).append(rec)
    for cat in sorted(by_cat):
        tiles = []
        for rec in by_cat[cat][:per_category]:
            try:
                v, f, j, parents = _tile_arrays(raw, rec, work, rows.get(rec["path"]))
            except Exception:  # accepted once, unreadable now (moved or changed): skip the tile
                continue
            # As render_asset's raster, kept as an image: the sheet is its only use.
            tiles.append((Path(rec["path"]).name, raster_image(v, f, [(j, parents, GT_COLOR)], size=size // 4 * 3)))
        if tiles:
            audit.sheets[cat] = contact_sheet(tiles)
            audit.sheet_counts[cat] = (len(tiles), len(by_cat[cat]))
    return audit


def _tile_arrays(raw: Path, rec: dict[str, Any], work: Any,
                 row: Callable[[], dict[str, Any]] | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(vertices, faces, joints, parents) of an accepted asset, normalized: from its row, else from the file."""
    if row is not None:
        r = row()
        return r["vertices"], _few(r["faces"]), r["joints"], r["parents"]
    asset = _load_clean(raw, rec, work)
    v, f, j = _frame(asset)
    return v, f, j, asset.skeleton.parents
