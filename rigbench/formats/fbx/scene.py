"""FBX objects and connections, from an ``FbxNode`` tree (versions 6.x and 7.x).

7.x files key objects by int64 id (``Model: 123, "Model::Hips", "LimbNode"``)
and connect them with ``C: "OO", child, parent``; 6.x files key them by
name (``Model: "Model::Hips", "Limb"``, ``Connect: "OO", "Model::a",
"Model::b"``) and keep a mesh's geometry inside its Model. Both become an
``FbxScene``: objects by key and the child -> parents connection lists.
Properties (7.x ``Properties70``/``P``, 6.x ``Properties60``/``Property``)
are merged over the ``Definitions`` templates of their object type.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...errors import CorruptFileError
from .nodes import DeferredFbxNode, FbxDocument, FbxNode
from .transform import NodeTransform

__all__ = ["FbxObject", "FbxScene", "build_scene", "node_transform", "read_properties", "transform_table"]


@dataclass(eq=False)
class FbxObject:
    key: int | str  # 7.x id, or the 6.x "Class::Name"
    cls: str  # record name: Model, Geometry, Deformer, Pose, NodeAttribute...
    name: str  # the name without its "Class::" prefix
    subtype: str  # LimbNode, Mesh, Cluster, Skin, BindPose...
    node: FbxNode
    props: dict[str, list] = field(default_factory=dict)


@dataclass(eq=False)
class FbxScene:
    version: int
    objects: dict[int | str, FbxObject]
    # child key -> [(parent key, property name or None)], in file order
    parents: dict[int | str, list[tuple[int | str, str | None]]]
    # parent key -> [child key], in file order (object-object links only)
    children: dict[int | str, list[int | str]]
    settings: dict[str, list]  # GlobalSettings properties

    def sources(self, key: int | str, cls: str | None = None) -> list[FbxObject]:
        """Objects connected into ``key`` (its children in connection terms)."""
        out = []
        for k in self.children.get(key, ()):
            obj = self.objects.get(k)
            if obj is not None and (cls is None or obj.cls == cls):
                out.append(obj)
        return out

    def destinations(self, key: int | str, cls: str | None = None) -> list[FbxObject]:
        """Objects that ``key`` is connected into (object-object links only)."""
        out = []
        for k, prop in self.parents.get(key, ()):
            obj = self.objects.get(k)
            if prop is None and obj is not None and (cls is None or obj.cls == cls):
                out.append(obj)
        return out


def read_properties(node: FbxNode | None, into: dict[str, list] | None = None,
                    names: frozenset[str] | None = None) -> dict[str, list]:
    """``Properties70``/``Properties60`` children of ``node`` -> name -> values.

    ``names``: only these properties (a lazily parsed binary block then
    parses only their records).
    """
    out = {} if into is None else into
    if node is None:
        return out
    if names is not None and isinstance(node, DeferredFbxNode):
        records = node.select(names)  # its Properties70 records, its other records unread
        if records is not None:
            for p in records:
                props = p.props
                if len(props) >= 4 and isinstance(props[0], str) and props[0] in names:
                    out[props[0]] = props[4:]
            return out
    for block in node.children:
        if block.name == "Properties70":
            first = 4  # P: name, type, label, flags, values...
        elif block.name == "Properties60":
            first = 3  # Property: name, type, flags, values...
        else:
            continue
        records = block.select(names) if names is not None and isinstance(block, DeferredFbxNode) else None
        for p in block.children if records is None else records:
            props = p.props
            if len(props) >= first and isinstance(props[0], str) and (names is None or props[0] in names):
                out[props[0]] = props[first:]
    return out


def _templates(root: FbxNode, types: tuple[str, ...], names: frozenset[str]) -> dict[str, dict[str, list]]:
    """``Definitions`` property templates of the object types in ``types``, properties in ``names`` (the ones read)."""
    out: dict[str, dict[str, list]] = {}
    defs = root.find("Definitions")
    if defs is None:
        return out
    for ot in defs.find_all("ObjectType"):
        if not ot.props or not isinstance(ot.props[0], str) or ot.props[0] not in types:
            continue
        for tpl in ot.find_all("PropertyTemplate"):
            read_properties(tpl, out.setdefault(ot.props[0], {}), names)
    return out


def _split_name(full: str) -> str:
    return full.split("::", 1)[1] if "::" in full else full


def build_scene(doc: FbxDocument) -> FbxScene:
    """Objects, connections and global settings of a 6.x or 7.x document."""
    root = doc.root
    objects_node = root.find("Objects")
    if objects_node is None:
        raise CorruptFileError(None, "FBX file has no Objects section")
    templates = _templates(root, ("Model",), TRANSFORM_PROPERTIES)
    objects: dict[int | str, FbxObject] = {}
    settings: dict[str, list] = {}
    for node in objects_node.children:
        props = node.props
        if node.name == "GlobalSettings":  # 6.x keeps it among the objects
            read_properties(node, settings)
            continue
        if not props:
            continue
        if isinstance(props[0], int) and not isinstance(props[0], bool):  # 7.x: id, name, subtype
            key = props[0]
            full = props[1] if len(props) > 1 and isinstance(props[1], str) else ""
            subtype = props[2] if len(props) > 2 and isinstance(props[2], str) else ""
        elif isinstance(props[0], str):  # 6.x: name, subtype
            key = full = props[0]
            subtype = props[1] if len(props) > 1 and isinstance(props[1], str) else ""
        else:
            continue
        obj = FbxObject(key, node.name, _split_name(full), subtype, node)
        if node.name == "Model":
            obj.props = dict(templates.get("Model", {}))
            read_properties(node, obj.props, TRANSFORM_PROPERTIES)
        objects[key] = obj
    gs = root.find("GlobalSettings")
    if gs is not None:
        read_properties(gs, settings)
    parents: dict[int | str, list[tuple[int | str, str | None]]] = {}
    children: dict[int | str, list[int | str]] = {}
    conns = root.find("Connections")
    for c in conns.children if conns is not None else ():
        if c.name not in ("C", "Connect"):
            continue
        p = c.props
        if len(p) < 3 or not isinstance(p[0], str):
            raise CorruptFileError(None, f"malformed connection {p[:4]!r}")
        kind, child, parent = p[0], p[1], p[2]
        # "OO" links objects; "OP"/"PO"/"PP" link properties (animation,
        # textures), kept apart so that they never read as hierarchy.
        prop = None if kind == "OO" else (p[3] if len(p) > 3 and isinstance(p[3], str) else "")
        parents.setdefault(child, []).append((parent, prop))
        if prop is None:
            children.setdefault(parent, []).append(child)
    return FbxScene(doc.version, objects, parents, children, settings)


# The Model properties node_transform reads: the only ones build_scene keeps.
TRANSFORM_PROPERTIES = frozenset({
    "Lcl Translation", "Lcl Rotation", "Lcl Scaling", "PreRotation", "PostRotation", "RotationOffset",
    "RotationPivot", "ScalingOffset", "ScalingPivot", "RotationOrder", "RotationActive",
    "RotationSpaceForLimitOnly", "InheritType", "GeometricTranslation", "GeometricRotation", "GeometricScaling",
})


def _vec(props: dict[str, list], name: str, default: tuple) -> tuple:
    v = props.get(name)
    if not v or len(v) < 3:
        return default
    try:
        return (float(v[0]), float(v[1]), float(v[2]))
    except (TypeError, ValueError):
        return default


def _int(props: dict[str, list], name: str, default: int) -> int:
    v = props.get(name)
    try:
        return int(v[0]) if v else default
    except (TypeError, ValueError):
        return default


def node_transform(obj: FbxObject) -> NodeTransform:
    """The static transform of a Model object (its property values, not animation)."""
    p = obj.props
    zero, one = (0.0, 0.0, 0.0), (1.0, 1.0, 1.0)
    # The FBX SDK applies PreRotation, PostRotation and RotationOrder only
    # while RotationActive is set, and only to limits when
    # RotationSpaceForLimitOnly is (ufbx/ufbx#259, #260).
    active = bool(_int(p, "RotationActive", 0)) and not _int(p, "RotationSpaceForLimitOnly", 0)
    return NodeTransform(
        translation=_vec(p, "Lcl Translation", zero),
        rotation=_vec(p, "Lcl Rotation", zero),
        scaling=_vec(p, "Lcl Scaling", one),
        pre_rotation=_vec(p, "PreRotation", zero) if active else zero,
        post_rotation=_vec(p, "PostRotation", zero) if active else zero,
        rotation_offset=_vec(p, "RotationOffset", zero),
        rotation_pivot=_vec(p, "RotationPivot", zero),
        scaling_offset=_vec(p, "ScalingOffset", zero),
        scaling_pivot=_vec(p, "ScalingPivot", zero),
        rotation_order=min(max(_int(p, "RotationOrder", 0), 0), 6) if active else 0,
        inherit_type=_int(p, "InheritType", 0),
        geometric_translation=_vec(p, "GeometricTranslation", zero),
        geometric_rotation=_vec(p, "GeometricRotation", zero),
        geometric_scaling=_vec(p, "GeometricScaling", one),
    )


# node_transform's vectors in NodeTransform field order (geometric ones last), with their defaults.
_VECS = (
    ("Lcl Translation", (0.0, 0.0, 0.0)), ("Lcl Rotation", (0.0, 0.0, 0.0)), ("Lcl Scaling", (1.0, 1.0, 1.0)),
    ("PreRotation", (0.0, 0.0, 0.0)), ("PostRotation", (0.0, 0.0, 0.0)), ("RotationOffset", (0.0, 0.0, 0.0)),
    ("RotationPivot", (0.0, 0.0, 0.0)), ("ScalingOffset", (0.0, 0.0, 0.0)), ("ScalingPivot", (0.0, 0.0, 0.0)),
    ("GeometricTranslation", (0.0, 0.0, 0.0)), ("GeometricRotation", (0.0, 0.0, 0.0)),
    ("GeometricScaling", (1.0, 1.0, 1.0)),
)


def transform_table(objs: list[FbxObject]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``node_transform`` of many Models as arrays, without a ``NodeTransform`` each.

    Returns (N, 12, 3) float64 vectors (translation, rotation, scaling, pre/post rotation,
    rotation offset/pivot, scaling offset/pivot, geometric translation/rotation/scaling),
    (N,) int64 rotation orders and (N,) int64 inherit types.
    """
    zero = (0.0, 0.0, 0.0)
    rows, orders, inherit = [], [], []
    for obj in objs:
        p = obj.props
        row = [_vec(p, name, default) for name, default in _VECS]
        active = bool(_int(p, "RotationActive", 0)) and not _int(p, "RotationSpaceForLimitOnly", 0)
        if not active:  # as in node_transform
            row[3] = row[4] = zero
        rows.append(row)
        orders.append(min(max(_int(p, "RotationOrder", 0), 0), 6) if active else 0)
        inherit.append(_int(p, "InheritType", 0))
    vecs = np.array(rows, np.float64).reshape(-1, len(_VECS), 3)
    return vecs, np.array(orders, np.int64), np.array(inherit, np.int64)
