"""Split assignment: stratified, group-aware, deterministic and stable.

Pure logic over arrays; reading the dataset and writing split files is
``run.py``. The rules (docs/split.md):

* **Strata** are the product of the ``by`` keys (default category x
  joint-count bin, bins ``[5,50), [50,150), [150,inf)``); without
  ``stratify`` there is one stratum, ``all``.
* **Quotas** (controlled rounding): the global test (and val) count is fixed
  first (a fraction is rounded half up, and never below 1); it is then
  apportioned over categories and, inside each category, over its strata
  (``apportion_nested``: integer arithmetic, largest remainder, ties by
  name). Every stratum's quota is its exact proportional share rounded down
  or up, every category's quota (the sum of its strata) is too, and the
  quotas add up to the global count exactly. Rounding strata independently
  would let a category drift by up to one asset per joint bin.
* **Groups**: a near-duplicate group is placed whole. A group whose members
  fall in several strata lives in its *home* stratum: the one most of its
  members are in (ties: the smallest name).
* **Inside a stratum** groups are sorted by joint count (the group's lower
  median) and cut into ``quota`` consecutive cells of about ``n / quota``
  assets; each cell tops the running count up to its cumulative target,
  taking its groups in the order of a seeded hash of the group id. This is
  implicit stratification on joint count: train and test share the
  joint-count distribution inside every bin, not just the bin masses.
  Without ``stratify`` every group has the same key, so the cells simply
  follow the hash order: a seeded, group-aware random split.
* **One bin, all categories at once** (``quotas.fill_joint``): the strata of one
  joint bin (``humanoid/5-49``, ``tetrapod/5-49``, ...) are filled
  together: groups and singletons are walked over the whole bin's joint
  order, each stratum taking until its own quota is met. A group drawn at
  one end of a category's range is then balanced by the other categories'
  singletons, so the bin's joint-count distribution holds even where one
  stratum has no singletons left to compensate; every stratum's count is
  still its own quota.
* **Large groups**: multi-asset groups get their proportional share of the
  quota and are drawn among themselves (per group, so every asset has the
  same chance of test whatever its group's size); singletons then fill
  around them so the joint-count balance holds (see ``quotas.fill``). A stratum's
  quota is never exceeded: a group larger than the remaining quota is
  skipped and stays for the next split (val, then train). A final sweep in
  hash order fills what is left; any shortfall (only possible when every
  remaining group is too large) is reported as drift.
* **Small strata**: a stratum whose ideal share of the smallest requested
  split is below one asset is pooled with the other small strata of its
  category (``humanoid/*``); a pool still that small joins the global pool
  ``*``. Pools get quotas like any stratum, so no category is shut out of
  test and the global counts stay exact; the report lists every pooling.
* **Stability**: assets of a previous split keep their split. A new asset
  whose group already has placed members joins them (when those members
  disagree, the split most of them are in, ties towards train; the group is
  reported as a conflict). Only groups with no placed member are assigned,
  against the stratum's quota minus what it already holds (never negative),
  so growth never moves an asset and the drift from the quotas is reported.
"""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from itertools import pairwise

import numpy as np

from ..dataset.bins import bin_labels, joint_bins
from ..errors import SplitError
from .quotas import apportion, apportion_nested, fill, fill_joint

__all__ = [
    "BY_KEYS",
    "SPLITS",
    "Amount",
    "SplitConfig",
    "SplitResult",
    "apportion",
    "apportion_nested",
    "assign_splits",
    "bin_labels",
    "group_hash",
    "joint_bins",
    "parse_amount",
    "parse_bins",
    "parse_by",
]

SPLITS = ("train", "val", "test")
BY_KEYS = ("category", "bin", "format")
POOL = "*"


@dataclass(frozen=True)
class Amount:
    """A split size: a fraction of the dataset in (0, 1) or a whole count."""

    fraction: float | None = None
    count: int | None = None

    def resolve(self, n_assets: int) -> int:
        """Assets this amount asks for out of ``n_assets`` (a fraction gives at least 1)."""
        if self.count is not None:
            return self.count
        assert self.fraction is not None
        return max(1, math.floor(self.fraction * n_assets + 0.5))

    def __str__(self) -> str:
        return str(self.count) if self.count is not None else f"{self.fraction:g}"


def parse_amount(text: str, flag: str, *, allow_zero: bool = False) -> Amount:
    """``"0.1"`` -> fraction, ``"200"`` -> count; anything else raises ``SplitError``."""
    s = str(text).strip()
    if re.fullmatch(r"\+?\d+", s):
        count = int(s)
        if count == 0 and not allow_zero:
            raise SplitError(f"{flag} {text}: the split cannot be empty (give a fraction in (0, 1) or a count >= 1)")
        return Amount(count=count)
    try:
        value = float(s)
    except ValueError:
        raise SplitError(f"{flag} {text!r}: expected a fraction in (0, 1) or a whole count") from None
    if not (math.isfinite(value) and 0.0 < value < 1.0):
        raise SplitError(f"{flag} {text}: a fraction must lie in (0, 1) (or give a whole count)")
    return Amount(fraction=value)


def parse_bins(text: str) -> tuple[int, ...]:
    """``"5,50,150"`` -> ``(5, 50, 150)``: bin left edges, strictly increasing, >= 1."""
    try:
        edges = tuple(int(p) for p in str(text).split(","))
    except ValueError:
        raise SplitError(f"--bins {text!r}: expected comma-separated whole joint counts, e.g. 5,50,150") from None
    if not edges or edges[0] < 1 or any(b <= a for a, b in pairwise(edges)):
        raise SplitError(f"--bins {text}: edges must be >= 1 and strictly increasing")
    return edges


def parse_by(text: str) -> tuple[str, ...]:
    """``"category,bin"`` -> ``("category", "bin")``; keys from ``BY_KEYS``, no repeats."""
    keys = tuple(p.strip() for p in str(text).split(",") if p.strip())
    bad = [k for k in keys if k not in BY_KEYS]
    if not keys or bad or len(set(keys)) != len(keys):
        raise SplitError(f"--by {text!r}: expected distinct keys from {', '.join(BY_KEYS)}")
    return keys


def group_hash(group_id: str, seed: int) -> int:
    """Seeded 63-bit hash of a group id: the order groups are drawn in."""
    digest = hashlib.sha256(f"rigbench-split\0{seed}\0{group_id}".encode()).digest()
    return int.from_bytes(digest[:8], "big") >> 1


def _category_of(stratum: str, by: tuple[str, ...]) -> str:
    """The category part of a stratum name (the global pool and unstratified keys: themselves)."""
    if "category" not in by or stratum in (POOL, "all"):
        return stratum if "category" in by else "all"
    return stratum.split("/")[by.index("category")]


@dataclass(frozen=True)
class SplitConfig:
    """What ``rigbench split`` was asked for."""

    test: Amount = field(default_factory=lambda: Amount(fraction=0.1))
    val: Amount = field(default_factory=lambda: Amount(count=0))
    bins: tuple[int, ...] = (5, 50, 150)
    seed: int = 0
    stratify: bool = False
    by: tuple[str, ...] = ("category", "bin")

    def describe(self) -> dict:
        return {"stratify": self.stratify, "by": list(self.by) if self.stratify else [], "bins": list(self.bins),
                "test": str(self.test), "val": str(self.val), "seed": self.seed}


@dataclass(frozen=True)
class SplitResult:
    """Per-asset assignment plus the bookkeeping the report shows.

    ``split``, ``stratum`` (effective, after pooling) and ``natural`` (before
    pooling) are (N,) str arrays aligned with the inputs.
    """

    split: np.ndarray
    stratum: np.ndarray
    natural: np.ndarray
    targets: dict[str, int]  # split -> global quota
    quotas: dict[str, dict[str, int]]  # stratum -> split -> quota
    counts: dict[str, dict[str, int]]  # stratum -> split -> assets placed
    pooled: dict[str, str]  # natural stratum -> pool it joined
    kept: int  # assets whose split came from the previous assignment
    joined: int  # new assets placed with their group's existing members
    placed: int  # new assets assigned freshly
    removed: int  # previously assigned assets no longer in the dataset
    conflicts: tuple[str, ...]  # group ids already straddling splits before this run

    def totals(self) -> dict[str, int]:
        return {s: int(np.count_nonzero(self.split == s)) for s in SPLITS}

    def drift(self) -> dict[str, int]:
        """Placed minus quota, per split (0 everywhere on a fresh split of singletons)."""
        totals = self.totals()
        return {s: totals[s] - self.targets[s] for s in ("val", "test")}


def _natural_strata(category, n_joints, fmt, config: SplitConfig) -> np.ndarray:
    n = len(category)
    if not config.stratify:
        return np.full(n, "all", dtype=object)
    labels = np.asarray(bin_labels(config.bins), dtype=object)
    columns = {"category": np.asarray(category, dtype=object),
               "bin": labels[joint_bins(n_joints, config.bins)],
               "format": np.asarray(fmt if fmt is not None else ["?"] * n, dtype=object)}
    parts = [columns[k] for k in config.by]
    return np.array(["/".join(str(p[i]) for p in parts) for i in range(n)], dtype=object)


def _pool_small(sizes: Mapping[str, int], smallest: int, n_all: int, by: tuple[str, ...]) -> dict[str, str]:
    """Natural stratum -> pool, for strata whose ideal share of ``smallest`` is < 1 asset."""
    def small(n: int) -> bool:
        return n * smallest < n_all

    pooled: dict[str, str] = {}
    if len(by) > 1 and "category" in by:
        at = by.index("category")
        for s, n in sizes.items():
            if small(n):
                parts = [POOL] * len(by)
                parts[at] = s.split("/")[at]
                pooled[s] = "/".join(parts)
    else:
        pooled = {s: POOL for s, n in sizes.items() if small(n)}
    pool_sizes: dict[str, int] = {}
    for s, p in pooled.items():
        pool_sizes[p] = pool_sizes.get(p, 0) + sizes[s]
    for s, p in pooled.items():
        if small(pool_sizes[p]):
            pooled[s] = POOL
    if len(sizes) == 1:  # one stratum (no stratification): nothing to pool with
        return {}
    return pooled


def _bin_of(stratum: str, by: tuple[str, ...]) -> str | None:
    """The strata filled together: those differing only in category (None: fill alone)."""
    if POOL in stratum.split("/") or "category" not in by or len(by) < 2:
        return None
    parts = stratum.split("/")
    del parts[by.index("category")]
    return "/".join(parts)


def _mode(values: list[str]) -> str:
    best: dict[str, int] = {}
    for v in values:
        best[v] = best.get(v, 0) + 1
    return min(best, key=lambda v: (-best[v], v))


def _locked_split(old: list[str]) -> str:
    counts = {s: old.count(s) for s in SPLITS}
    return min(SPLITS, key=lambda s: (-counts[s], SPLITS.index(s)))


def assign_splits(
    asset_id: Sequence[str],
    category: Sequence[str],
    n_joints: np.ndarray,
    group_id: Sequence[str],
    config: SplitConfig,
    *,
    fmt: Sequence[str] | None = None,
    previous: Mapping[str, str] | None = None,
) -> SplitResult:
    """Assign each of N assets to train / val / test.

    ``asset_id``, ``category``, ``group_id``, ``fmt``: (N,) str; ``n_joints``:
    (N,) int. ``previous``: asset id -> split of an earlier run (kept as is).
    Raises ``SplitError`` when the requested sizes do not fit the dataset.
    """
    asset_id = np.asarray(asset_id, dtype=object)
    n_all = len(asset_id)
    if n_all == 0:
        raise SplitError("the dataset has no accepted assets to split")
    if len(set(asset_id.tolist())) != n_all:
        raise SplitError("the dataset lists an asset id twice; re-run curation")
    n_test, n_val = config.test.resolve(n_all), config.val.resolve(n_all)
    if n_test > n_all:
        raise SplitError(f"--test {config.test} asks for more test assets than the {n_all} in the dataset")
    if n_test + n_val >= n_all:
        raise SplitError(f"--test {config.test} and --val {config.val} leave no assets for train "
                         f"(the dataset has {n_all})")
    targets = {"test": n_test, "val": n_val, "train": n_all - n_test - n_val}
    previous = previous or {}
    prev = np.array([previous.get(a, "") for a in asset_id], dtype=object)
    natural = _natural_strata(category, np.asarray(n_joints), fmt, config)

    # Groups: home stratum, joint key, hash, and a split fixed by earlier members.
    gids, inverse = np.unique(np.asarray(group_id, dtype=str), return_inverse=True)
    members: list[list[int]] = [[] for _ in gids]
    for i, g in enumerate(inverse):
        members[g].append(i)
    joints = np.asarray(n_joints, dtype=np.int64)
    home = [_mode([natural[i] for i in m]) for m in members]
    keys = np.array([np.sort(joints[m])[(len(m) - 1) // 2] for m in members], dtype=np.int64)
    if not config.stratify:
        keys[:] = 0  # one cell order: plain hash order
    hashes = np.array([group_hash(g, config.seed) for g in gids], dtype=np.int64)
    sizes = np.array([len(m) for m in members], dtype=np.int64)
    locked: list[str] = []
    conflicts = []
    for g, m in enumerate(members):
        old = [prev[i] for i in m if prev[i]]
        locked.append(_locked_split(old) if old else "")
        if len(set(old)) > 1:
            conflicts.append(str(gids[g]))

    natural_sizes: dict[str, int] = {}
    for g, h in enumerate(home):
        natural_sizes[h] = natural_sizes.get(h, 0) + int(sizes[g])
    smallest = min(n for n in (n_test, n_val) if n > 0)
    pooled = _pool_small(natural_sizes, smallest, n_all, config.by)
    stratum_of = [pooled.get(h, h) for h in home]
    strata_sizes: dict[str, int] = {}
    for g, st in enumerate(stratum_of):
        strata_sizes[st] = strata_sizes.get(st, 0) + int(sizes[g])
    parent = {st: _category_of(st, config.by if config.stratify else ()) for st in strata_sizes}
    quotas_by_split = {s: apportion_nested(targets[s], strata_sizes, parent) for s in ("test", "val")}
    quotas = {st: {"test": quotas_by_split["test"][st], "val": quotas_by_split["val"][st],
                   "train": strata_sizes[st] - quotas_by_split["test"][st] - quotas_by_split["val"][st]}
              for st in strata_sizes}

    group_split = np.array(locked, dtype=object)
    stratum_arr = np.array(stratum_of, dtype=object)
    by = config.by if config.stratify else ()
    batches: dict[str, list[str]] = {}
    for st in sorted(strata_sizes):
        batches.setdefault(_bin_of(st, by) or f"\0{st}", []).append(st)
    for split in ("test", "val"):
        for batch in (batches[k] for k in sorted(batches)):
            free_parts, quota_parts = [], []
            for st in batch:
                in_st = stratum_arr == st
                held = int(sizes[in_st & (group_split == split)].sum())
                free_parts.append(np.flatnonzero(in_st & (group_split == "")))
                quota_parts.append(max(0, quotas[st][split] - held))
            if len(batch) == 1:
                free = free_parts[0]
                pick = fill(sizes[free], keys[free], hashes[free], quota_parts[0])
            else:
                free = np.concatenate(free_parts)
                part = np.concatenate([np.full(len(f), k) for k, f in enumerate(free_parts)])
                pick = fill_joint(sizes[free], keys[free], hashes[free], part, np.array(quota_parts))
            group_split[free[pick]] = split
    group_split[group_split == ""] = "train"

    is_old = prev != ""
    # Old members of a conflicting group keep their own split, not the group's majority.
    split = np.where(is_old, prev, group_split[inverse]).astype(object)
    stratum = stratum_arr[inverse]
    if not np.any(split == "test"):
        raise SplitError(f"no test asset could be placed: every near-duplicate group is larger than the "
                         f"test quota ({n_test}); raise --test")
    counts = {st: {s: int(np.count_nonzero((stratum == st) & (split == s))) for s in SPLITS} for st in quotas}
    fresh_locked = np.array([locked[g] != "" for g in inverse]) & ~is_old
    present = set(asset_id.tolist())
    return SplitResult(
        split=split,
        stratum=stratum,
        natural=natural,
        targets=targets,
        quotas=quotas,
        counts=counts,
        pooled=pooled,
        kept=int(is_old.sum()),
        joined=int(fresh_locked.sum()),
        placed=int((~is_old & ~fresh_locked).sum()),
        removed=sum(1 for a in previous if a not in present),
        conflicts=tuple(conflicts),
    )
