"""Folders of per-asset predictions (``predict``, ``baseline``, read by ``score``): what is bookkeeping.

A predictions folder holds ``<asset_id>.json`` files and, beside them, the
files the commands write about them: ``failures.jsonl`` (``rigbench
predict``: assets whose generation could not be decoded) and a score's
``<name>.summary.json`` next to its ``<name>.parquet``. Those are never
predictions: ``score`` skips them and the overwrite guard does not count
them. ``prepare_predictions_dir`` is the guard ``predict`` and ``baseline``
share: a folder that already holds predictions would be scored together
with the new ones, so it is an error unless ``overwrite``.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import RigbenchError

__all__ = ["FAILURES", "is_bookkeeping", "prediction_files", "prepare_predictions_dir"]

FAILURES = "failures.jsonl"
_SUMMARY = ".summary.json"  # rigbench score: results.summary.json beside results.parquet


def is_bookkeeping(path: Path) -> bool:
    """Whether ``path`` (in a predictions folder) is a file the commands write about predictions."""
    name = path.name
    if name == FAILURES:
        return True
    return name.endswith(_SUMMARY) and path.with_name(name[: -len(_SUMMARY)] + ".parquet").exists()


def prediction_files(folder: Path) -> list[Path]:
    """The JSON predictions in ``folder`` (what predict and baseline write), bookkeeping excluded; sorted."""
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.glob("*.json") if p.is_file() and not p.name.startswith(".")
                  and not is_bookkeeping(p))


def prepare_predictions_dir(out: Path, overwrite: bool) -> None:
    """Create ``out`` for new predictions; refuse one that holds some unless ``overwrite``, which removes them
    (and the old ``failures.jsonl``) first."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise RigbenchError(f"{out}: exists and is not a folder")
    old = prediction_files(out)
    if old and not overwrite:
        raise RigbenchError(f"{out}: already holds {len(old)} prediction file(s); choose an empty folder "
                            "or pass --overwrite to replace them")
    for p in [*old, out / FAILURES]:
        p.unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)
