"""Prediction frames: the affine map from a prediction's coordinates to rigbench's normalized frame.

Every frame is a uniform scale and a shift, ``normalized = a * p + b``:

- ``normalized``: the identity (mesh box centred at 0, longest side 1);
- ``original``: the canonical frame of the source (metres, Y up):
  ``(p - center) / scale`` with the asset's stored normalization;
- ``input``: the frame of the exported input files, as their
  ``index.csv`` records it (``inputs.InputEntry.to_normalized``);
- the peers' own output frames, each computed from the box ``[lo, hi]`` of
  the exported input file (``index.csv`` ``bbox_*``), ``c = (lo + hi) / 2``
  and ``L`` its longest side, then mapped as ``input``:

  - ``rignet`` (``quick_start.py::normalize_obj``): ``p = (x - pivot) / L``
    with ``pivot = (c_x, lo_y, c_z)``;
  - ``unirig``: the [-1, 1] cube, ``p = 2 (x - c) / L``;
  - ``magicarticulate`` / ``puppeteer``: the [-0.5, 0.5] box,
    ``p = (x - c) / L``.

``fit_problem`` tells whether joints mapped to the normalized frame fit
where a skeleton can be (a guard against scoring metres as normalized).
"""

from __future__ import annotations

import numpy as np

from ...errors import RigbenchError
from .inputs import InputEntry

__all__ = ["FRAMES", "INPUT_FRAMES", "PEER_FRAMES", "affine", "fit_problem", "peer_to_input"]

PEER_FRAMES = ("rignet", "unirig", "magicarticulate", "puppeteer")
INPUT_FRAMES = ("input", *PEER_FRAMES)  # frames that need the export-inputs index
FRAMES = ("normalized", "original", *INPUT_FRAMES)
# A skeleton in the normalized frame lies in the mesh box [-0.5, 0.5]^3 give or take;
# joints farther than this, or a skeleton smaller than the other bound, are in another frame.
_FIT_MAX = 1.0
_FIT_MIN_EXTENT = 0.05


def peer_to_input(frame: str, lo, hi) -> tuple[float, np.ndarray]:
    """``(a, b)`` with ``x_input = a * p + b`` for a peer frame of an input whose box is ``[lo, hi]``."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    c = (lo + hi) / 2
    length = float((hi - lo).max())
    length = length if length > 0 else 1.0
    if frame == "input":
        return 1.0, np.zeros(3)
    if frame == "rignet":
        return length, np.array([c[0], lo[1], c[2]])
    if frame == "unirig":
        return length / 2, c
    if frame in ("magicarticulate", "puppeteer"):
        return length, c
    raise RigbenchError(f"frame must be one of {', '.join(FRAMES)}, got {frame!r}")


def affine(frame: str, center, scale: float, entry: InputEntry | None = None) -> tuple[float, np.ndarray]:
    """``(a, b)`` with ``normalized = a * p + b`` for one asset.

    ``center`` (3,), ``scale``: the asset's stored normalization; ``entry``:
    its export-inputs row, needed by ``input`` and the peer frames.
    """
    if frame == "normalized":
        return 1.0, np.zeros(3)
    if frame == "original":
        return 1.0 / scale, -np.asarray(center, np.float64) / scale
    if frame not in INPUT_FRAMES:
        raise RigbenchError(f"frame must be one of {', '.join(FRAMES)}, got {frame!r}")
    if entry is None:
        raise RigbenchError(f"--frame {frame} needs the export-inputs index of the inputs the model read "
                            "(index.csv beside the predictions, or --inputs INPUTS/)")
    a1, b1 = peer_to_input(frame, entry.bbox_min, entry.bbox_max)
    a2, b2 = 1.0 / entry.scale, -np.asarray(entry.center, np.float64) / entry.scale
    return a1 * a2, b1 * a2 + b2


def fit_problem(joints: np.ndarray) -> str | None:
    """Why normalized-frame joints (J, 3) cannot be a skeleton of this asset, or None when they fit."""
    if len(joints) == 0:
        return None
    far = float(np.abs(joints).max())
    if far > _FIT_MAX:
        return f"a joint lies {far:.3g} box lengths from the centre"
    extent = float((joints.max(0) - joints.min(0)).max())
    if len(joints) > 1 and extent < _FIT_MIN_EXTENT:
        return f"the skeleton spans {extent:.3g} of the box"
    return None
