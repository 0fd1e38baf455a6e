"""The leaderboard's renders: ``rigbench.curation.render`` (moved there so the curation report can use it).

Kept as a module so ``rigbench.benchmark.render.renderer`` / ``render_pair``
still resolve (and tests can patch the backend choice here).
"""

from __future__ import annotations

from ..curation.render import GT_COLOR, PRED_COLOR, render_pair, renderer

__all__ = ["GT_COLOR", "PRED_COLOR", "render_pair", "renderer"]
