"""Quotas and draws: how many assets each stratum gets, and which groups fill a quota.

Pure integer and numpy code under ``assign.assign_splits``. ``apportion`` is
largest-remainder rounding; ``apportion_nested`` rounds two levels at once
(categories, then the strata inside each), so every category and every
stratum is within one asset of its exact share while the total stays exact
(docs/split.md, "Controlled rounding"). ``fill`` and ``fill_joint`` pick
the groups of one stratum (or of the strata of one joint bin, together) in
seeded hash order without exceeding the quota.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["apportion", "apportion_nested", "fill", "fill_joint"]


def apportion(total: int, sizes: Mapping[str, int]) -> dict[str, int]:
    """Largest-remainder apportionment of ``total`` over ``sizes`` (exact integer arithmetic).

    Each key gets ``floor(total * n / N)``; the leftover units go to the
    largest remainders, ties broken by key. The result sums to ``total``.
    """
    n_all = sum(sizes.values())
    if n_all == 0:
        return dict.fromkeys(sizes, 0)
    base = {k: total * n // n_all for k, n in sizes.items()}
    rem = {k: total * n % n_all for k, n in sizes.items()}
    for k in sorted(sizes, key=lambda k: (-rem[k], k))[: total - sum(base.values())]:
        base[k] += 1
    return base


def apportion_nested(total: int, sizes: Mapping[str, int], parent: Mapping[str, str]) -> dict[str, int]:
    """Apportion ``total`` over ``sizes`` so that every key *and* every parent sum is a rounding of its share.

    ``parent``: key -> parent key (e.g. stratum -> category). With ideal
    shares ``x_k = total * n_k / N``, the result gives each key ``floor(x_k)``
    or ``ceil(x_k)``, each parent ``floor`` or ``ceil`` of the sum of its
    keys' shares, and sums to ``total`` (a two-level controlled rounding,
    always possible for nested groups). Parents first: the units left after
    the floors go to the parents by largest remainder of their fractional
    mass, then inside each parent to its keys' largest remainders; ties by
    name. Exact integer arithmetic.
    """
    n_all = sum(sizes.values())
    if n_all == 0:
        return dict.fromkeys(sizes, 0)
    base = {k: total * n // n_all for k, n in sizes.items()}
    rem = {k: total * n % n_all for k, n in sizes.items()}  # fractional part, in units of 1 / n_all
    children: dict[str, list[str]] = {}
    for k in sorted(sizes):
        children.setdefault(parent[k], []).append(k)
    # A parent's fractional mass sum(rem) / n_all: its extra units are floor or ceil of that.
    mass = {p: sum(rem[k] for k in ks) for p, ks in children.items()}
    extra = {p: m // n_all for p, m in mass.items()}
    left = total - sum(base.values()) - sum(extra.values())
    for p in sorted(children, key=lambda p: (-(mass[p] % n_all), p))[:left]:
        extra[p] += 1
    for p, ks in children.items():
        for k in sorted(ks, key=lambda k: (-rem[k], k))[: extra[p]]:
            base[k] += 1
    return base


def _cells(s: np.ndarray, quota: int) -> np.ndarray:
    """(U,) sizes in sorted order -> (U,) cell of each unit's midpoint among ``quota`` equal cells."""
    total = int(s.sum())
    start = np.cumsum(s) - s
    return np.minimum((2 * start + s) * quota // (2 * total), quota - 1)


def _draw(s: np.ndarray, hashes: np.ndarray, targets: np.ndarray, cell: np.ndarray, cap: int) -> np.ndarray:
    """Walk units cell by cell (hash order inside a cell): take while below the cell's target, within ``cap``."""
    take = np.zeros(len(s), dtype=bool)
    taken = 0
    for pos in np.lexsort((hashes, cell)):
        if taken < targets[cell[pos]] and taken + s[pos] <= cap:
            take[pos] = True
            taken += int(s[pos])
    return take


def _ramp_sum(b: np.ndarray, a: np.ndarray) -> np.ndarray:
    """(B,) points, (A,) knots -> (B,) sum_i max(b - a_i, 0), by sorting (no B x A matrix)."""
    a = np.sort(a)
    k = np.searchsorted(a, b, side="left")
    prefix = np.concatenate([[0.0], np.cumsum(a)])
    return k * b - prefix[k]


def fill(sizes: np.ndarray, keys: np.ndarray, hashes: np.ndarray, quota: int) -> np.ndarray:
    """Pick units for one split: (U,) sizes, keys, hashes -> (U,) bool, sum of picked sizes <= quota.

    Units sorted by (key, hash) are cut into ``quota`` cells of equal asset
    mass (a unit belongs to the cell of its midpoint). Multi-asset groups are
    drawn first, among themselves, with their proportional share of the
    quota: cell j of theirs takes groups in hash order while the count is
    below j + 1 (a group may overshoot; later cells then owe nothing), so
    every asset has the same chance whatever its group's size. Each drawn
    group of size g then counts as g assets spread evenly over the g cells
    around its midpoint, and singletons fill each cell up to the remaining
    cumulative target, in hash order: the drawn groups' joint counts are
    balanced on both sides instead of showing as a bump. A final sweep in
    hash order fills what is left; the total never exceeds ``quota``.
    """
    take = np.zeros(len(sizes), dtype=bool)
    total = int(sizes.sum())
    if quota <= 0 or total == 0:
        return take
    order = np.lexsort((hashes, keys))
    s, h = sizes[order].astype(np.int64), hashes[order]
    cell = _cells(s, quota)
    multi = s >= 2
    picked = np.zeros(len(s), dtype=bool)
    n_multi = int(s[multi].sum())
    if n_multi:
        q_multi = min(quota, (2 * n_multi * quota + total) // (2 * total))
        if q_multi:
            sub = np.flatnonzero(multi)
            targets = np.arange(1, q_multi + 1)
            picked[sub] = _draw(s[sub], h[sub], targets, _cells(s[sub], q_multi), q_multi)
    # Drawn groups as ramps in cell coordinates: g assets spread over [c - g/2, c + g/2].
    start = np.cumsum(s) - s
    centre = (start + s / 2.0) * quota / total
    lo = centre[picked] - s[picked] / 2.0
    bounds = np.arange(1, quota + 1, dtype=np.float64)
    spread = _ramp_sum(bounds, lo) - _ramp_sum(bounds, lo + s[picked])
    held = int(s[picked].sum())
    single = np.flatnonzero(~multi)
    targets = np.maximum(np.floor(bounds - spread + 0.5), 0).astype(np.int64)
    picked[single] = _draw(s[single], h[single], targets, cell[single], quota - held)
    taken = int(s[picked].sum())
    for pos in np.argsort(h, kind="stable"):  # final sweep: whatever still fits
        if taken < quota and not picked[pos] and s[pos] <= quota - taken:
            picked[pos] = True
            taken += int(s[pos])
    take[order[picked]] = True
    return take


def fill_joint(sizes: np.ndarray, keys: np.ndarray, hashes: np.ndarray, part: np.ndarray,
                quotas: np.ndarray) -> np.ndarray:
    """``_fill`` for several strata of one joint bin at once: (U,) sizes, keys, hashes, part (stratum
    index into ``quotas``) -> (U,) bool, each stratum taking exactly min(its quota, what fits).

    Groups are drawn over the whole bin as ``_fill`` draws them in one
    stratum (fair chances, proportional share), within each stratum's
    quota. Singletons are then walked in joint-count order over the whole
    bin, against the bin's cumulative target minus the drawn groups' ramps,
    each stratum taking while it still needs assets; a sweep in hash order
    tops up any stratum still short. A group drawn at the low end of one
    category's bin is thus balanced by the other categories' singletons too,
    not only by its own stratum's (which may have none left there).
    """
    take = np.zeros(len(sizes), dtype=bool)
    quotas = np.asarray(quotas, dtype=np.int64)
    q_all = int(quotas.sum())
    total = int(sizes.sum())
    if q_all <= 0 or total == 0:
        return take
    order = np.lexsort((hashes, keys))
    s, h, pt = sizes[order].astype(np.int64), hashes[order], part[order]
    multi = s >= 2
    picked = np.zeros(len(s), dtype=bool)
    need = quotas.copy()
    n_multi = int(s[multi].sum())
    if n_multi:
        # Groups drawn over the whole bin (their proportional share of its quota), so two
        # categories do not both draw a group from the same end of the joint range.
        q_multi = min(q_all, (2 * n_multi * q_all + total) // (2 * total))
        sub = np.flatnonzero(multi)
        g_cell = _cells(s[sub], max(q_multi, 1))
        drawn = 0
        for k in np.lexsort((h[sub], g_cell)):
            pos = sub[k]
            if q_multi and drawn < g_cell[k] + 1 and s[pos] <= need[pt[pos]] and drawn + s[pos] <= q_multi:
                picked[pos] = True
                need[pt[pos]] -= int(s[pos])
                drawn += int(s[pos])
    start = np.cumsum(s) - s
    centre = (start + s / 2.0) * q_all / total
    lo = centre[picked] - s[picked] / 2.0
    bounds = np.arange(1, q_all + 1, dtype=np.float64)
    spread = _ramp_sum(bounds, lo) - _ramp_sum(bounds, lo + s[picked])
    targets = np.maximum(np.floor(bounds - spread + 0.5), 0).astype(np.int64)
    cell = _cells(s, q_all)
    taken = 0  # singletons only: ``targets`` already discount the drawn groups
    for pos in np.lexsort((h, cell)):
        if not multi[pos] and need[pt[pos]] > 0 and taken < targets[cell[pos]]:
            picked[pos] = True
            need[pt[pos]] -= 1
            taken += 1
    for pos in np.argsort(h, kind="stable"):  # top-up sweep: whatever still fits its stratum
        if not picked[pos] and 0 < s[pos] <= need[pt[pos]]:
            picked[pos] = True
            need[pt[pos]] -= int(s[pos])
    take[order[picked]] = True
    return take
