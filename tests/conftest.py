"""Shared fixtures: the real corpus (``$RIGBENCH_CORPUS``, default ``../shared/corpus``) and its goldens."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

CORPUS = Path(os.environ.get("RIGBENCH_CORPUS") or Path(__file__).resolve().parents[1].parent / "shared" / "corpus")


def goldens() -> list[dict]:
    path = CORPUS / "goldens.jsonl"
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


@pytest.fixture(scope="session")
def corpus() -> Path:
    if not (CORPUS / "goldens.jsonl").is_file():
        pytest.skip(f"shared corpus not found at {CORPUS}")
    return CORPUS
