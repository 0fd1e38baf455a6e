"""Procedural rigged, skinned assets: generator, defects, writers and the embedded sample.

``generate(n, seed)`` builds assets in memory (``assets``), ``write``
saves them in every format with a manifest, ``sample.sample_dir()`` is
the fixed sample the CLI runs on by default.
"""

from .assets import generate

__all__ = ["generate"]
