"""``rigbench curate RAW OUT``: raw folder -> sharded, audited dataset.

Stages: discover every file; hash the inputs (the asset id) and keep one
of each set of exact duplicates (the first in path order); look each
remaining input up in the results cache (resume); run the per-file work
(``work.process_file``) on the rest in isolated workers (local or Ray);
assign near-duplicate groups and mapped categories; write the shards (rows
sorted by asset id, built from the cache entries), the manifest, the report
and, last, ``index.json``.
"""

from __future__ import annotations

import hashlib
import os
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

import pyarrow as pa

from ..dataset.reader import dataset_lock
from ..dataset.shards import ShardStream, write_index, write_manifest, write_shards
from ..errors import LoadError, RigbenchError
from ..formats.archive import read_member, split_member
from ..schema import STATUSES
from .cache import ResultCache
from .discover import Discovery, Input, discover
from .work import FileResult, FileTask, WorkConfig

__all__ = ["CurateConfig", "CurateSummary", "curate"]

Progress = Callable[[int, int, str], None]


@dataclass(frozen=True)
class CurateConfig:
    """Options of one curation run (CLI flags map to fields).

    work: what decides verdicts and rows (keys the cache); workers: local
    processes (None: all cores); timeout: seconds per file (None: none);
    executor: "local" | "ray"; shard_bytes: target uncompressed shard size;
    categories: mapping file (path or asset id -> category); memory_limit:
    bytes of address space per local worker (None: no cap); audit: draw
    the report's thumbnails of rejected assets and per-category contact
    sheets (``curation/audit.py``), at most ``audit_rejected`` thumbnails;
    keep_cache: leave ``OUT/.cache`` after a finished run (it holds a
    second copy of every row: by default it is removed once ``index.json``
    is written).
    """

    work: WorkConfig = field(default_factory=WorkConfig)
    workers: int | None = None
    timeout: float | None = 120.0
    executor: str = "local"
    ray_address: str | None = None
    shard_bytes: int = 256 << 20
    categories: Path | None = None
    memory_limit: int | None = None
    audit: bool = True
    audit_rejected: int = 200
    keep_cache: bool = False


@dataclass
class CurateSummary:
    """What a run did: counts per status, shards written, seconds, processed vs cached."""

    out: Path
    counts: dict[str, int]
    shards: int
    seconds: float
    processed: int
    cached: int
    labels_kept: int | None = None  # a labelled dataset re-curated: rows that kept their labels
    labels_missing: int = 0  # ... and rows that could not (new or changed assets)
    split_stale: bool = False  # OUT/splits was made from the previous generation
    note: str | None = None  # e.g. that a finished dataset was found without its resume cache

    def line(self) -> str:
        c = self.counts
        text = (f"curated {c['inputs']} files in {self.seconds:.1f} s: {c['accepted']} accepted, "
                f"{c['rejected']} rejected, {c['duplicate']} duplicate, {c['failed']} failed, "
                f"{c['not_an_asset']} not assets ({self.cached} from cache) -> {self.shards} shard(s) in {self.out}")
        if self.split_stale:
            text += f"; the split is now stale: run `rigbench split {self.out}`"
        if self.labels_kept is not None:
            text += f"; labels kept for {self.labels_kept} asset(s)"
            if self.labels_missing:
                then = "then " if self.split_stale else ""
                text += f", {self.labels_missing} without: {then}run `rigbench label {self.out}`"
        return text if self.note is None else f"{text}\n{self.note}"


def _hash_input(item: Input) -> str:
    digest = hashlib.sha256()
    paths = [Path(item.abspath)]
    if item.companions:
        # RigNet pairs: the rig file's bytes, then the OBJ's (the loader's asset id).
        paths = [Path(item.abspath).parent / Path(c).name for c in item.companions] + paths
    for p in paths:
        member = split_member(p)
        if member is not None:  # an archive member: its bytes, read in memory
            try:
                digest.update(read_member(*member))
            except LoadError as err:
                raise OSError(err.reason) from err
            continue
        with open(p, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                digest.update(block)
    return digest.hexdigest()


def _prepare_out(raw: Path, out: Path) -> None:
    if not raw.is_dir():
        raise RigbenchError(f"{raw}: no such folder" if not raw.exists() else f"{raw}: not a folder")
    if out.exists() and not out.is_dir():
        raise RigbenchError(f"{out}: exists and is not a folder")
    ours = any((out / name).exists() for name in (".cache", ".lock", "index.json"))
    if out.is_dir() and any(out.iterdir()) and not ours:
        raise RigbenchError(f"{out}: folder is not empty and is not a rigbench dataset; choose another OUT")
    out.mkdir(parents=True, exist_ok=True)


def _group_ids(accepted: list[FileResult]) -> dict[str, str]:
    """asset id -> near-duplicate group id: a function of the fingerprint alone, so
    adding assets never changes an existing asset's group (docs/split.md stability)."""
    from .dedup import group_ids

    return dict(zip((r.asset_id for r in accepted), group_ids([r.fingerprint for r in accepted])))


def _manifest_record(r: FileResult, **extra: Any) -> dict[str, Any]:
    return {"path": r.path, "asset_id": r.asset_id or r.content_id, "format": r.format, "status": r.status,
            "reason": r.reason, "detail": r.detail, "category": r.category, "n_joints": r.n_joints,
            # Not manifest columns: the curation report's review list reads them.
            "category_confidence": r.category_confidence, "category_source": r.category_source,
            "category_signals": r.category_signals,
            "n_vertices": r.n_vertices, "group_id": None, "duplicate_of": None, "load_s": r.load_s,
            "total_s": r.total_s, **extra}


def _hash_all(disc: Discovery, workers: int) -> tuple[list[tuple[Input, str]], list[dict[str, Any]]]:
    def one(item: Input) -> str | OSError:
        try:
            return _hash_input(item)
        except OSError as err:
            return err

    with ThreadPoolExecutor(max(1, min(8, workers))) as pool:
        hashes = list(pool.map(one, disc.inputs))
    hashed, unreadable = [], []
    for item, h in zip(disc.inputs, hashes):
        if isinstance(h, OSError):
            unreadable.append({"path": item.path, "format": item.format, "status": "failed", "reason": "unreadable",
                               "detail": f"cannot read: {h.strerror or h}"})
        else:
            hashed.append((item, h))
    return hashed, unreadable


def curate(raw: str | Path, out: str | Path, config: CurateConfig | None = None,
           progress: Progress | None = None) -> CurateSummary:
    """Curate every file under ``raw`` into the dataset folder ``out``.

    Resumes when ``out`` holds an earlier (possibly killed) run: inputs
    whose content and work configuration match a cache entry are not
    processed again. Bad files never stop the run: each gets a manifest row
    with a status and a reason. Raises ``RigbenchError`` (one line) for a
    missing ``raw``, an unusable ``out`` or a missing category mapping.
    """
    t0 = time.perf_counter()
    config = config or CurateConfig()
    raw, out = Path(raw), Path(out)
    _prepare_out(raw, out)
    with dataset_lock(out, "rigbench curate"):
        return _curate(raw, out, config, progress, t0)


def _curate(raw: Path, out: Path, config: CurateConfig, progress: Progress | None, t0: float) -> CurateSummary:
    # A finished dataset whose resume cache was removed (the default): every file is redone.
    finished_without_cache = (out / "index.json").is_file() and not any((out / ".cache").glob("*/*.row"))
    from .carry import LabelCarry

    # Labels of a labelled dataset are saved before anything is removed (carry.py).
    carry = LabelCarry.prepare(out)
    # The dataset is incomplete from here until the new index is written.
    (out / "index.json").unlink(missing_ok=True)
    for folder in (out, out / "shards"):  # temporaries of a run that was killed (we hold the lock)
        for tmp in folder.glob(".*.tmp"):
            tmp.unlink(missing_ok=True)
    mapping = _load_mapping(config.categories)
    from .executors import make_executor

    executor = make_executor(config.executor, config.workers, config.timeout, config.ray_address,
                             config.memory_limit)
    disc = discover(raw, exclude=[out])
    if hasattr(executor, "prestart"):
        executor.prestart({item.format for item in disc.inputs}, len(disc.inputs))
    records: list[dict[str, Any]] = [
        {"path": s.path, "status": s.status, "reason": s.reason, "detail": s.detail, "format": s.format}
        for s in disc.skipped
    ]
    hashed, unreadable = _hash_all(disc, config.workers or os.cpu_count() or 1)
    records += unreadable
    # Exact duplicates: the first path of each content is kept.
    kept: dict[str, Input] = {}
    for item, cid in hashed:
        if cid in kept:
            records.append({"path": item.path, "asset_id": cid, "format": item.format, "status": "duplicate",
                            "reason": "exact_duplicate", "detail": f"same bytes as {kept[cid].path}",
                            "duplicate_of": kept[cid].path})
        else:
            kept[cid] = item
    cache = ResultCache(out, config.work.key())
    results: dict[str, FileResult] = {}
    tasks = []
    for cid, item in kept.items():
        hit = cache.get(cid)
        if hit is not None and hit.status != "failed":
            hit.path = item.path  # the same bytes may have moved since
            results[cid] = hit
        else:
            tasks.append(FileTask(item.path, item.abspath, item.format, cid, item.by_content, item.note))
    n_cached, total = len(results), len(kept)
    if progress:
        progress(n_cached, total, "")
    # Rows are written while the workers run (see _Shards), so hand out the
    # files in row order: then each result completes the written prefix.
    tasks.sort(key=lambda t: t.content_id)
    stream = _Shards(out, cache, config, mapping, kept, carry)
    thumbs = _Thumbs(config.audit_rejected if config.audit else 0)
    try:
        for r in list(results.values()):
            thumbs.add(r)
            stream.add(r)
        if tasks:
            # The workers draw rejected assets' thumbnails only for a report that shows some.
            work = replace(config.work, thumbnails=config.audit and config.audit_rejected > 0)
            for result in executor.map(tasks, work, cache=cache):
                if result.status != "failed" and not cache.has(result.content_id):
                    cache.put(result)  # failures are not cached: the next run retries them
                result.row = None
                results[result.content_id] = result
                thumbs.add(result)
                stream.add(result)
                if progress:
                    progress(len(results), total, result.path)
        files = stream.finish()
    finally:
        stream.abort()
    accepted = sorted((r for r in results.values() if r.status == "accepted"), key=lambda r: r.asset_id)
    groups = _group_ids(accepted)
    records += _verdict_records(results, groups, mapping, kept)
    by_path = {rec["path"]: rec.get("group_id") for rec in records}
    for rec in records:  # duplicates share the group of the copy that was kept
        if rec["status"] == "duplicate":
            rec["group_id"] = by_path.get(rec["duplicate_of"])
    if files is None:  # not streamed: write them now
        if carry is not None:
            carry.kept, carry.joints, carry.groups = 0, 0, type(carry.groups)()
        files = write_shards(out, (_shard_row(cache, r, groups[r.asset_id], carry) for r in accepted),
                             config.shard_bytes)
    manifest = write_manifest(out, records)
    counts = {"inputs": len(records), **{s: sum(rec["status"] == s for rec in records) for s in STATUSES},
              "shards": len(files)}
    from ..dataset.generations import curated_fingerprint
    from .report import write_report

    audit = None
    if config.audit:
        from .audit import build_audit

        rows = {r.path: partial(cache.row, r.content_id) for r in accepted}  # tiles drawn from the rows
        audit = build_audit(raw, records, config.work, thumbs=thumbs.kept, rows=rows,
                            max_rejected=config.audit_rejected)
    write_report(out, records, audit)
    fingerprint = curated_fingerprint(config.work.key(), ((r.asset_id, r.path, r.category, groups[r.asset_id])
                                                          for r in accepted))
    extra: dict[str, Any] = {"fingerprint": fingerprint}
    if carry is not None:
        extra["labels"] = carry.index_block(len(accepted), fingerprint)
    write_index(out, counts, files, manifest, **extra)
    if carry is not None:
        carry.done()
    if config.keep_cache:
        cache.prune()
    else:  # the shards hold every row now: a second copy is only worth keeping on request
        cache.remove()
    summary = CurateSummary(out, counts, len(files), time.perf_counter() - t0, len(tasks), n_cached)
    if finished_without_cache and tasks:
        summary.note = (f"note: {out} had no resume cache (a finished run removes it unless --keep-cache): "
                        f"{len(tasks)} file(s) were processed again")
    if carry is not None:
        summary.labels_kept, summary.labels_missing = carry.kept, len(accepted) - carry.kept
    summary.split_stale = _split_stale(out)
    return summary


def _split_stale(out: Path) -> bool:
    """Whether ``out/splits`` exists and was made from another generation (the summary says so)."""
    from ..dataset.generations import StaleError, check_split_current

    if not (out / "splits" / "index.json").is_file():
        return False
    try:
        check_split_current(out)
    except StaleError:
        return True
    except RigbenchError:  # a half-written split: its readers say so
        return False
    return False


def _verdict_records(results: dict[str, FileResult], groups: dict[str, str], mapping: dict[str, str] | None,
                     kept: dict[str, Input]) -> list[dict[str, Any]]:
    """Manifest records of the processed inputs; applies the category mapping to ``results`` in place."""
    records = []
    for r in results.values():
        _apply_mapping(r, mapping)
        detail, note = r.detail, kept[r.content_id].note
        if note:
            detail = note if detail is None else f"{detail} ({note})"
        gid = groups.get(r.asset_id) if r.status == "accepted" else None
        records.append(_manifest_record(r, group_id=gid, detail=detail))
    return records


def _apply_mapping(r: FileResult, mapping: dict[str, str] | None) -> None:
    """Give ``r`` the category the mapping file names for it, if any (in place)."""
    given = None if mapping is None else mapping.get(r.asset_id or r.content_id) or mapping.get(r.path)
    if given is not None:
        r.category, r.category_confidence, r.category_source = given, 1.0, "mapping"


class _Thumbs:
    """The workers' thumbnails of the first ``limit`` rejected paths (the ones the report draws).

    A result's thumbnail is moved here (the result keeps none), and only
    the ``limit`` smallest rejected paths keep theirs (trimmed whenever
    twice as many are held), so the parent holds O(limit) pictures however
    many files are rejected.
    """

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self._kept: dict[str, tuple[str | None, int | None]] = {}

    def add(self, r: FileResult) -> None:
        thumb, r.thumbnail = (r.thumbnail, r.marked), None
        if r.status != "rejected" or self.limit <= 0:
            return
        self._kept[r.path] = thumb
        if len(self._kept) >= 2 * self.limit:
            self._trim()

    def _trim(self) -> None:
        self._kept = {p: self._kept[p] for p in sorted(self._kept)[: self.limit]}

    @property
    def kept(self) -> dict[str, tuple[str | None, int | None]]:
        self._trim()
        return self._kept


class _Shards:
    """Writes the shards while the workers run, in row (asset id) order.

    The order is known up front: rows are sorted by asset id, which for the
    built-in loaders is the content id every kept input was hashed to. So
    once the results of every input up to some content id are in, the
    accepted ones among them are final rows, handed to a ``ShardStream``;
    the rest of the run no longer waits on the Parquet encoding. Same rows,
    same order, same ``write_shards`` call: the same bytes as writing them
    at the end. As soon as an accepted result's asset id is not its content
    id (a custom loader may name assets otherwise) the stream is dropped:
    ``finish`` returns None and the run writes the shards at the end.
    """

    def __init__(self, out: Path, cache: ResultCache, config: CurateConfig, mapping: dict[str, str] | None,
                 kept: dict[str, Input], carry: Any = None) -> None:
        self._cache, self._mapping, self._carry = cache, mapping, carry
        self._order = sorted(kept)
        self._next = 0
        self._done: dict[str, FileResult] = {}
        self._stream = ShardStream(out, config.shard_bytes) if kept else None

    def add(self, r: FileResult) -> None:
        """Record one input's result; queue every row the written prefix now reaches."""
        if self._stream is None:
            return
        self._done[r.content_id] = r
        while self._next < len(self._order) and self._order[self._next] in self._done:
            x = self._done.pop(self._order[self._next])
            self._next += 1
            if x.status != "accepted":
                continue
            if x.asset_id != x.content_id:  # the row order is not the content order: write at the end
                self.abort()
                return
            from .dedup import group_id

            _apply_mapping(x, self._mapping)
            self._stream.put(_shard_row(self._cache, x, group_id(x.fingerprint), self._carry))

    def finish(self) -> list[dict[str, Any]] | None:
        """The shards' index entries, or None when the rows were not (all) streamed."""
        if self._stream is None or self._next < len(self._order):
            self.abort()
            return None
        stream, self._stream = self._stream, None
        return stream.finish()

    def abort(self) -> None:
        if self._stream is not None:
            self._stream.abort()
            self._stream = None


def _shard_row(cache: ResultCache, r: FileResult, group_id: str,
               carry: Any = None) -> tuple[int, Callable[[], pa.Table], dict]:
    """(size estimate, loader of the cached row, this run's path, group and category for it).

    carry: a ``carry.LabelCarry`` when re-curating a labelled dataset: the
    loaded row gets back its asset's labels when the asset is unchanged.
    """
    overrides = {"source": r.path, "group_id": group_id, "category": r.category,
                 "category_confidence": r.category_confidence, "category_source": r.category_source}
    load = partial(cache.row, r.content_id)
    if carry is not None:
        load = partial(_with_labels, load, carry, r.category)
    return r.row_bytes or 0, load, overrides


def _with_labels(load: Callable[[], dict], carry: Any, category: str | None) -> dict:
    return carry.apply(load(), category)


def _load_mapping(path: Path | None) -> dict[str, str] | None:
    if path is None:
        return None
    if not Path(path).is_file():
        raise RigbenchError(f"{path}: no such category mapping file")
    from ..semantics.categories import load_mapping

    return load_mapping(path)
