"""The embedded default sample: a small rigged humanoid made by code.

It ships as code rather than as files, so the package carries no third-party
asset; ``sample_path()`` writes it once as a RigNet pair and returns the path,
so that commands run on it through the same loaders as on any user file.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .skeleton import RiggedAsset, Skeleton, SkinWeights

__all__ = ["sample_asset", "sample_path"]

# name, parent, position (metres, Y up, facing +Z): a 1.7 m humanoid.
_JOINTS = [
    ("Hips", -1, (0.0, 0.95, 0.0)),
    ("Spine", 0, (0.0, 1.10, 0.0)),
    ("Chest", 1, (0.0, 1.28, 0.0)),
    ("Neck", 2, (0.0, 1.48, 0.0)),
    ("Head", 3, (0.0, 1.58, 0.0)),
    ("HeadTop_End", 4, (0.0, 1.72, 0.0)),
    ("LeftUpperArm", 2, (0.18, 1.42, 0.0)),
    ("LeftLowerArm", 6, (0.45, 1.42, 0.0)),
    ("LeftHand", 7, (0.70, 1.42, 0.0)),
    ("LeftHand_End", 8, (0.80, 1.42, 0.0)),
    ("RightUpperArm", 2, (-0.18, 1.42, 0.0)),
    ("RightLowerArm", 10, (-0.45, 1.42, 0.0)),
    ("RightHand", 11, (-0.70, 1.42, 0.0)),
    ("RightHand_End", 12, (-0.80, 1.42, 0.0)),
    ("LeftUpLeg", 0, (0.10, 0.90, 0.0)),
    ("LeftLeg", 14, (0.10, 0.50, 0.0)),
    ("LeftFoot", 15, (0.10, 0.08, 0.0)),
    ("LeftToe_End", 16, (0.10, 0.02, 0.15)),
    ("RightUpLeg", 0, (-0.10, 0.90, 0.0)),
    ("RightLeg", 18, (-0.10, 0.50, 0.0)),
    ("RightFoot", 19, (-0.10, 0.08, 0.0)),
    ("RightToe_End", 20, (-0.10, 0.02, 0.15)),
]

# A unit box's corners and its 12 outward-facing triangles.
_CORNERS = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
_BOX_FACES = np.array(
    [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
     [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
)


def sample_asset() -> RiggedAsset:
    """The sample humanoid: 22 joints, one box per bone, rigidly skinned."""
    names = [n for n, _, _ in _JOINTS]
    parents = np.array([p for _, p, _ in _JOINTS], np.int32)
    joints = np.array([xyz for _, _, xyz in _JOINTS], float)
    verts, faces, vid, jid = [], [], [], []
    for child in range(1, len(joints)):
        parent = parents[child]
        a, b = joints[parent], joints[child]
        # An axis-aligned box around the bone, 6 cm thick, owned by the parent.
        lo = np.minimum(a, b) - 0.03
        hi = np.maximum(a, b) + 0.03
        base = len(verts) * 8
        verts.append(lo + _CORNERS * (hi - lo))
        faces.append(_BOX_FACES + base)
        vid.append(np.arange(base, base + 8))
        jid.append(np.full(8, parent))
    return RiggedAsset(
        asset_id="sample",
        source="<embedded sample>",
        format="rignet",
        vertices=np.concatenate(verts),
        faces=np.concatenate(faces),
        skeleton=Skeleton(joints, parents, tuple(names)),
        skin=SkinWeights(np.concatenate(vid), np.concatenate(jid), np.ones(8 * len(vid))),
        category="humanoid",
    )


def sample_path(cache: str | Path | None = None) -> Path:
    """Path of the sample's ``.obj`` (written on first use under ``cache``).

    ``cache`` defaults to ``$RIGBENCH_CACHE`` or ``~/.cache/rigbench``.
    """
    from .curation.loaders.rignet import save_rignet

    root = Path(cache or os.environ.get("RIGBENCH_CACHE") or Path.home() / ".cache" / "rigbench")
    obj = root / "sample" / "sample_humanoid.obj"
    if not (obj.is_file() and obj.with_name("sample_humanoid_rig.txt").is_file()):
        save_rignet(sample_asset(), obj)
    return obj
