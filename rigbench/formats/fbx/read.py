"""FBX loader (binary and ASCII, versions 5000, 6100 and 7100-7700), on numpy.

No usable FBX binding exists on PyPI, so this is rigbench's own reader:
``fbx_binary`` / ``fbx_ascii`` parse the file into an ``FbxNode`` tree
(animation records skipped), ``fbx_scene`` (6.x/7.x) or ``fbx_legacy``
(5000) turn it into objects and connections, ``fbx_rig`` computes the
bind-pose joints and skinned meshes in the file's frame, and this module
converts them to the canonical frame (Y up, right-handed, metres) using
``GlobalSettings``: ``UnitScaleFactor`` is centimetres per file unit and
the Up/Front/Coord axes map to +Y/+Z/+X, as the FBX SDK converts to Y-up.
"""

from __future__ import annotations

import gc
from pathlib import Path

import numpy as np

from ...errors import NonFiniteError, UnsupportedFormatError
from ...skeleton import RiggedAsset, Skeleton, SkinWeights, topological_order
from .nodes import FbxDocument

__all__ = ["SKIP", "frame_matrix", "load", "parse_document"]

# Records a skeleton reader never needs: animation (most of a file's bytes),
# shading, and per-corner mesh layers. The parser jumps over them unread.
SKIP = frozenset({
    "Takes", "AnimationStack", "AnimationLayer", "AnimationCurveNode", "AnimationCurve",
    "Material", "Texture", "Video", "Implementation", "BindingTable", "Thumbnail",
    "LayerElementNormal", "LayerElementBinormal", "LayerElementTangent", "LayerElementUV",
    "LayerElementColor", "LayerElementSmoothing", "LayerElementMaterial", "LayerElementTexture",
    "LayerElementVisibility", "LayerElementEdgeCrease", "LayerElementPolygonGroup",
    "Edges", "Version5", "GeometryUVInfo", "TextureUV", "TextureUVVerticeIndex", "Normals",
    # Per-object bookkeeping no reader looks at (about a fifth of the records a parse keeps).
    "Version", "MultiLayer", "MultiTake", "Shading", "Culling", "UserData", "TypeFlags",
    "TransformAssociateModel", "SceneInfo",
})
_TEXT_HEAD = 4096


def parse_document(data: bytes) -> FbxDocument:
    """Binary or ASCII FBX bytes -> ``FbxDocument`` (dispatch on the magic bytes)."""
    from .binary import is_binary_fbx, parse_binary

    if is_binary_fbx(data):
        return parse_binary(data, skip=SKIP)
    head = bytes(data[:_TEXT_HEAD])
    if b"\x00" in head:
        raise UnsupportedFormatError(None, f"not an FBX file: no binary magic and not text (starts {head[:16]!r})")
    from .ascii import parse_ascii

    return parse_ascii(data, skip=SKIP)


def frame_matrix(settings: dict[str, list], warnings: list[str] | None = None) -> np.ndarray:
    """(4, 4) map from the file's frame and units to Y-up metres."""
    from .transform import axis_system_matrix

    def get(name: str, default: float) -> float:
        v = settings.get(name)
        try:
            return float(v[0]) if v else default
        except (TypeError, ValueError):
            return default

    unit = get("UnitScaleFactor", 1.0)
    if not np.isfinite(unit) or unit <= 0:
        unit = 1.0
    axes = axis_system_matrix(
        int(get("UpAxis", 1)), int(get("UpAxisSign", 1)), int(get("FrontAxis", 2)),
        int(get("FrontAxisSign", 1)), int(get("CoordAxis", 0)), int(get("CoordAxisSign", 1)))
    m = np.eye(4)
    m[:3, :3] = axes * (unit / 100.0)
    if warnings is not None:
        up = "XYZ"[int(np.abs(axes[1]).argmax())]
        warnings.append(f"frame: {up}-up file axes -> Y-up, {unit:g} cm per unit -> metres")
        if np.linalg.det(axes) < 0:
            warnings.append("left-handed FBX axis system: mirrored into right-handed")
    return m


def load(path: Path, data: bytes, asset_id: str) -> list[RiggedAsset]:
    """Load the one rigged asset of an FBX file (see the module docstring)."""
    # The node tree is acyclic and short-lived, and the binary parser reads
    # most of it lazily, during scene and rig building: with the cyclic
    # collector on, each burst of new nodes would rescan everything alive.
    gc_was_on = gc.isenabled()
    gc.disable()
    try:
        return _load(path, data, asset_id)
    finally:
        if gc_was_on:
            gc.enable()


def _load(path: Path, data: bytes, asset_id: str) -> list[RiggedAsset]:
    from .rig import build_rig
    from .scene import build_scene

    doc = parse_document(data)
    if doc.root.find("Objects") is None and doc.root.find("Model") is not None:
        from .legacy import build_legacy_scene

        scene = build_legacy_scene(doc)
    else:
        scene = build_scene(doc)
    rig = build_rig(scene)
    warnings: list[str] = []
    if doc.encoding != "utf-8":
        warnings.append(f"ASCII FBX is not UTF-8: text read as {doc.encoding}")
    to_canon = frame_matrix(scene.settings, warnings)
    warnings.extend(rig.warnings)

    joints = rig.bind[:, :3, 3] @ to_canon[:3, :3].T
    bad = ~np.isfinite(joints).all(axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise NonFiniteError(None, f"joint {rig.names[k]!r} has a non-finite bind position")
    vertices = rig.vertices @ to_canon[:3, :3].T
    faces = rig.faces if np.linalg.det(to_canon[:3, :3]) > 0 else rig.faces[:, ::-1]  # a mirror flips winding
    order = topological_order(rig.parents)
    skeleton = Skeleton.from_parents(joints, rig.parents, rig.names)
    skin = None
    if rig.skin is not None:
        inverse = np.empty_like(order)
        inverse[order] = np.arange(len(order))
        v, j, w = rig.skin
        skin = SkinWeights(v, inverse[j], w)
    return [RiggedAsset(
        asset_id=asset_id, source=str(path), format="fbx", vertices=vertices, faces=faces,
        skeleton=skeleton, skin=skin, n_trees=rig.n_trees, warnings=tuple(warnings),
    )]
