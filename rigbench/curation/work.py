"""The per-file work of a curation run: one picklable function.

``process_file(task, config) -> FileResult`` loads one input, runs the
filters, infers a category, samples the model-input point cloud and takes
the near-duplicate fingerprint. It never raises for a bad file: every
outcome is a ``FileResult`` with a status and a reason code. The local
process pool and the Ray executor run exactly this function.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import LoadError, RigbenchError

__all__ = ["FileResult", "FileTask", "WorkConfig", "failure", "process_file", "warm_up"]

# Bump when what a cached verdict means changes (new columns, new rules):
# old caches are then recomputed instead of reused.
CACHE_FORMAT = 3  # 2: raw-buffer entries (cache.py); 3: categories from the asset's names, fp2 fingerprints


@dataclass(frozen=True)
class WorkConfig:
    """Everything that decides one file's verdict and row (so: the cache key).

    min_joints: the min-joints filter threshold
    points: surface points (and normals) sampled per accepted asset
    loader: "module:function" replacing ``rigbench.load`` (a hook for tests
            and custom ingest); None for the built-in loaders
    thumbnails: draw a rejected asset's report thumbnail in the worker (the
            run turns it off when its report draws none); a picture decides
            no verdict, so it is not part of the key
    """

    min_joints: int = 5
    points: int = 8192
    loader: str | None = None
    thumbnails: bool = True

    def key(self) -> str:
        """Hex digest naming this configuration, for the results cache."""
        from ..version import __version__

        work = asdict(self)
        del work["thumbnails"]  # a cached verdict drawn or not is the same verdict (the report redraws a missing one)
        blob = json.dumps({"work": work, "filters": repr(self.filter_config()),
                           "version": __version__, "cache": CACHE_FORMAT}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def filter_config(self) -> Any:
        from .filters import FilterConfig

        return FilterConfig(min_joints=self.min_joints)


@dataclass(frozen=True)
class FileTask:
    """One input to process: ``path`` relative to the raw root, ``abspath`` to open."""

    path: str
    abspath: str
    format: str
    content_id: str
    by_content: bool = False
    note: str | None = None  # what discovery decided (kept in the row's warnings)


@dataclass
class FileResult:
    """The outcome for one input. ``row`` holds the shard columns of an accepted asset.

    status: "accepted" | "rejected" | "failed"; reason: machine-readable code
    (None when accepted); row: column name -> value (numpy arrays for the
    list columns, normalized frame) without ``source``/``group_id``, which the
    run fills in.
    """

    path: str
    content_id: str
    status: str
    reason: str | None = None
    detail: str | None = None
    asset_id: str | None = None
    format: str | None = None
    category: str | None = None
    category_confidence: float | None = None
    category_source: str | None = None
    category_signals: list[str] | None = None  # what decided an inferred category (the report shows it)
    n_joints: int | None = None
    n_vertices: int | None = None
    fingerprint: str | None = None
    load_s: float | None = None
    total_s: float | None = None
    row_bytes: int | None = None  # in-memory size of the shard row (sizes shards)
    # A rejected asset that loaded: the report's thumbnail (base64 PNG, so the cache's JSON header keeps it)
    # and how many joints it marks as the ones the verdict blames (curation/audit.py).
    thumbnail: str | None = field(default=None, repr=False)
    marked: int | None = None
    row: dict[str, Any] | None = field(default=None, repr=False)

    def meta(self) -> dict[str, Any]:
        """Everything but the row, JSON-ready."""
        # Not dataclasses.asdict: it would deep-copy the row's arrays first.
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "row"}


def failure(task: FileTask, reason: str, detail: str, **extra: Any) -> FileResult:
    """A ``failed`` result: the file could not be processed at all."""
    return FileResult(task.path, task.content_id, "failed", reason, detail, format=task.format, **extra)


def _load(task: FileTask, config: WorkConfig) -> list:
    if config.loader:
        module, _, name = config.loader.partition(":")
        return getattr(importlib.import_module(module), name)(task.abspath)
    if task.by_content:
        # The name says one format, the bytes another: ask the loader of the
        # content directly (the loader table dispatches by name).
        from ..formats.reading import loader_module, read_input

        path = Path(task.abspath)
        data = read_input(path)  # a file or an archive member

        module = loader_module(task.format)
        try:
            # content_id is the sha256 of these bytes (pipeline._hash_input): not hashed again
            return module.load(path, data, task.content_id)
        except RigbenchError:
            raise
        except Exception as err:  # a loader fed a file it was not named for
            raise LoadError(path, f"malformed {task.format} file ({type(err).__name__}: {err})") from err
    from ..formats.reading import load

    return load(task.abspath, asset_id=task.content_id)


def _xyz(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(a, dtype=np.float32).reshape(-1, 3))


def process_file(task: FileTask, config: WorkConfig) -> FileResult:
    """Load, filter, categorise, sample and fingerprint one input; never raises for bad input."""
    t0 = time.perf_counter()
    try:
        try:
            assets = _load(task, config)
        except LoadError as err:
            return FileResult(task.path, task.content_id, "rejected", err.code, err.reason, format=task.format,
                              load_s=time.perf_counter() - t0, total_s=time.perf_counter() - t0)
        except RigbenchError as err:
            return FileResult(task.path, task.content_id, "rejected", err.code, str(err), format=task.format,
                              load_s=time.perf_counter() - t0, total_s=time.perf_counter() - t0)
        load_s = time.perf_counter() - t0
        if not assets:
            return FileResult(task.path, task.content_id, "rejected", "no_skeleton", "no rigged asset in the file",
                              format=task.format, load_s=load_s, total_s=time.perf_counter() - t0)
        result, clean = _judge(task, config, assets[0], load_s)
        if len(assets) > 1 and result.status == "accepted":
            result.status, result.reason = "rejected", "multiple_skeletons"
            result.detail, result.row = f"the file holds {len(assets)} separate rigged assets", None
        if result.status == "rejected" and config.thumbnails:
            # Drawn here, while the asset is loaded: the report never reads the file again.
            from .audit import thumbnail

            result.thumbnail, result.marked = thumbnail(clean, result.reason or "", config.filter_config())
        result.total_s = time.perf_counter() - t0
        return result
    except MemoryError:
        return failure(task, "out_of_memory", "ran out of memory while processing",
                       total_s=time.perf_counter() - t0)
    except Exception as err:  # a bug, not the file's fault: still one record, never the run
        return failure(task, "internal_error", f"{type(err).__name__}: {err}", total_s=time.perf_counter() - t0)


def _curate_asset(task: FileTask, config: WorkConfig, asset: Any, load_s: float) -> FileResult:
    """The verdict (and row) of one loaded asset."""
    return _judge(task, config, asset, load_s)[0]


def _judge(task: FileTask, config: WorkConfig, asset: Any, load_s: float) -> tuple[FileResult, Any]:
    """(the verdict and row, the cleaned asset the verdict is about)."""
    from ..semantics.categories import explain_category
    from ..semantics.lexicon import source_names
    from .dedup import fingerprint
    from .filters import filter_asset
    from .mesh import triangle_terms
    from .sampling import sample_surface, seed_for

    verdict = filter_asset(asset, config.filter_config())
    asset, findings = verdict.asset, verdict.findings  # the cleaned asset: the verdicts are about it
    sk = asset.skeleton
    # The asset's own names (file stem, folders) are a signal too: "Piranha.fbx" with bones "Bone.001".
    guess = explain_category(sk, source_names(task.path), asset.vertices)
    category, confidence = guess.category, guess.confidence
    result = FileResult(task.path, task.content_id, "accepted", asset_id=asset.asset_id, format=asset.format,
                        category=category, category_confidence=float(confidence),
                        category_source="inferred", category_signals=list(guess.signals), n_joints=sk.n_joints,
                        n_vertices=len(asset.vertices), load_s=load_s)
    rejects = [f for f in findings if f.reject]
    if rejects:
        result.status, result.reason = "rejected", rejects[0].code
        more = f" (+{len(rejects) - 1} more: {', '.join(f.code for f in rejects[1:])})" if len(rejects) > 1 else ""
        result.detail = rejects[0].detail + more
        return result, asset
    # The normalized frame (the floats of ``asset.normalized()``, without building a record),
    # and the per-face terms that sampling and the fingerprint share.
    joints, vertices = (asset.normalization.apply(x) for x in (sk.joints, asset.vertices))
    terms = triangle_terms(vertices, asset.faces) if len(asset.faces) and np.isfinite(vertices).all() else None
    try:
        # Seeded by the asset id, so a rerun or a resumed run samples the same points.
        points, normals = sample_surface(vertices, asset.faces, n=config.points, seed=seed_for(asset.asset_id),
                                         terms=terms)
    except RigbenchError as err:
        result.status, result.reason, result.detail = "rejected", err.code, str(err)
        return result, asset
    result.fingerprint = str(fingerprint(asset, frame=(joints, vertices), terms=terms))
    skin = asset.skin
    warnings = list(asset.warnings) + ([task.note] if task.note else [])
    result.row = {
        "asset_id": asset.asset_id,
        "format": asset.format,
        "category": category,
        "category_confidence": float(confidence),
        "category_source": "inferred",
        "n_joints": sk.n_joints,
        "joints": _xyz(joints),
        "parents": np.asarray(sk.parents, np.int32),
        "names": list(sk.names),
        "labels": None if sk.labels is None else list(sk.labels),
        "groups": None,
        "vertices": _xyz(vertices),
        "faces": np.ascontiguousarray(np.asarray(asset.faces, np.int32).reshape(-1, 3)),
        "skin_vertex": None if skin is None else np.asarray(skin.vertex, np.int32),
        "skin_joint": None if skin is None else np.asarray(skin.joint, np.int32),
        "skin_weight": None if skin is None else np.asarray(skin.weight, np.float32),
        "center": [float(c) for c in asset.normalization.center],
        "scale": float(asset.normalization.scale),
        "points": _xyz(points),
        "normals": _xyz(normals),
        "n_trees": int(asset.n_trees),
        "flags": [f.code for f in findings],
        "warnings": warnings,
    }
    return result, asset


def warm_up(config: WorkConfig) -> None:
    """Run the post-load stages once on a tiny built-in asset.

    Workers call this before taking files, so lazy imports and table
    loading (alias tables, scipy) are paid at start-up and never count
    against the first real file's timeout. Never raises.
    """
    try:
        from ..skeleton import RiggedAsset, Skeleton, SkinWeights

        verts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float) * 0.5
        faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], np.int32)
        joints = np.array([[0.1, 0.1, 0.1], [0.12, 0.15, 0.1], [0.14, 0.2, 0.1], [0.15, 0.25, 0.1], [0.16, 0.3, 0.1]])
        sk = Skeleton(joints, np.array([-1, 0, 1, 2, 3], np.int32), ("Hips", "Spine", "Chest", "Neck", "Head"))
        skin = SkinWeights(np.arange(4), np.array([0, 1, 2, 4]), np.ones(4, np.float32))
        asset = RiggedAsset("0" * 64, "warm-up", "rignet", verts, faces, sk, skin)
        _curate_asset(FileTask("warm-up", "", "rignet", "0" * 64), config, asset, 0.0)
        from .audit import thumbnail

        thumbnail(asset, "multiple_roots", config.filter_config(), size=16)  # PIL's PNG writer and fonts
    except Exception:  # warming is an optimisation: a failure here must not stop a worker
        pass
