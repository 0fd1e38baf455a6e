"""The hand labels of real corpus rigs (``real_labels.json``) and the accuracy of a labeler on them.

Shared by ``test_real_rigs.py`` and ``bench/bench_labeler.py --hand``.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

from rigbench.resources import taxonomy

LABELS = Path(__file__).with_name("real_labels.json")


def hand_labels() -> dict[str, dict]:
    """corpus path -> {category, names?, by_index?, index?}."""
    return json.loads(LABELS.read_text(encoding="utf-8"))["assets"]


def truth(record: dict, names: tuple[str, ...]) -> list[str]:
    """Per-joint hand classes of one asset; KeyError names a joint nobody labelled."""
    if "by_index" in record:
        out = list(record["by_index"])
        if len(out) != len(names):
            raise KeyError(f"{len(out)} hand labels for {len(names)} joints")
    else:
        table = record["names"]
        out = []
        for n in names:
            key = n.split("/")[-1]
            if key not in table:
                raise KeyError(f"no hand label for joint {n!r}")
            out.append(table[key])
    for k, cls in record.get("index", {}).items():
        out[int(k)] = cls
    return out


def score(pairs: list[tuple[str, str, str]]) -> dict[str, tuple[int, int]]:
    """(category, predicted, true) per joint -> {"main": (right, total), "auxiliary": ..., "all": ...}.

    A joint is main or auxiliary by its true class's group (humanoid "main" vs hair/cloth/other;
    tetrapod "main" vs "auxiliary").
    """
    out: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    tax = taxonomy()
    for category, pred, true in pairs:
        kind = "humanoid" if category == "humanoid" else "tetrapod"
        group = "main" if tax[kind]["classes"][true] == "main" else "auxiliary"
        for key in (group, "all"):
            out[key][0] += pred == true
            out[key][1] += 1
    return {k: (v[0], v[1]) for k, v in out.items()}
