"""FBX 5000 (3ds Max 7 era) documents as an ``FbxScene``.

Version 5 files have no Objects/Connections sections: every Model is a
top-level record named by its bare name, with its subtype in ``Type``, its
children listed by name in ``Children``, its static transform in
``Channel: "Transform"`` defaults (``T``/``R``/``S`` x ``X``/``Y``/``Z``), and
a skinned mesh's clusters as ``Link: "Bone"`` records inside the mesh Model
(``Indexes``, ``Weights``, ``Transform``, ``TransformLink``). This module
rewrites that into the objects and connections of a 6.x scene so that
``fbx_rig`` reads both alike.
"""

from __future__ import annotations

from ...errors import CorruptFileError
from .nodes import FbxDocument, FbxNode
from .scene import FbxObject, FbxScene

__all__ = ["build_legacy_scene"]

_CHANNELS = {"T": "Lcl Translation", "R": "Lcl Rotation", "S": "Lcl Scaling"}


def _channel_defaults(model: FbxNode) -> dict[str, list]:
    """Lcl Translation/Rotation/Scaling from the ``Transform`` channel defaults."""
    out: dict[str, list] = {}
    for ch in model.find_all("Channel"):
        if ch.props[:1] != ["Transform"]:
            continue
        for trs in ch.find_all("Channel"):
            name = _CHANNELS.get(trs.props[0] if trs.props else "")
            if name is None:
                continue
            values = [1.0 if name == "Lcl Scaling" else 0.0] * 3
            for k, axis in enumerate("XYZ"):
                sub = next((c for c in trs.find_all("Channel") if c.props[:1] == [axis]), None)
                default = sub.find("Default") if sub is not None else None
                if default is not None and default.props:
                    values[k] = float(default.props[0])
            out[name] = values
    return out


def build_legacy_scene(doc: FbxDocument) -> FbxScene:
    """Objects and connections of a version-5 document (see the module docstring)."""
    objects: dict[int | str, FbxObject] = {}
    parents: dict[int | str, list[tuple[int | str, str | None]]] = {}
    children: dict[int | str, list[int | str]] = {}

    def connect(child: str, parent: str) -> None:
        parents.setdefault(child, []).append((parent, None))
        children.setdefault(parent, []).append(child)

    models = [n for n in doc.root.find_all("Model") if n.props and isinstance(n.props[0], str)]
    for node in models:
        name = node.props[0].split("::", 1)[-1]
        type_rec = node.find("Type")
        subtype = type_rec.props[0] if type_rec is not None and type_rec.props else ""
        if not subtype and node.find("Vertices") is not None:
            subtype = "Mesh"
        key = f"Model::{name}"
        if key in objects:
            raise CorruptFileError(None, f"two models named {name!r}")
        objects[key] = FbxObject(key, "Model", name, str(subtype), node, _channel_defaults(node))
    for node in models:
        key = f"Model::{node.props[0].split('::', 1)[-1]}"
        kids = node.find("Children")
        for child in kids.props if kids is not None else ():
            if isinstance(child, str) and f"Model::{child}" in objects:
                connect(f"Model::{child}", key)
        links = [n for n in node.find_all("Link") if n.props and isinstance(n.props[0], str)]
        if not links:
            continue
        skin = f"Deformer::Skin {objects[key].name}"
        objects[skin] = FbxObject(skin, "Deformer", f"Skin {objects[key].name}", "Skin", FbxNode("Deformer"))
        connect(skin, key)
        for link in links:
            bone = link.props[0]
            cluster = f"SubDeformer::Cluster {objects[key].name} {bone}"
            objects[cluster] = FbxObject(cluster, "Deformer", f"Cluster {bone}", "Cluster", link)
            connect(cluster, skin)
            # A link to a bone that is not in the file stays dangling, and the
            # rig reader reports the cluster as pointing at a missing node.
            connect(f"Model::{bone}", cluster)
    return FbxScene(doc.version, objects, parents, children, {})
