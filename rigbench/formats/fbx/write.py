"""FBX 7400 writer (binary or ASCII): LimbNode joints, one skinned Mesh, a Skin with a
Cluster per joint, a BindPose, GlobalSettings and Connections.

Frame and units: GlobalSettings says Y up, +Z front, +X right and
``UnitScaleFactor`` 100 (centimetres per file unit), so coordinates are
written in metres unchanged and read back bit-exact; an importer that
honours the unit scale (the FBX SDK, Blender, Unity, rigbench) sees metres.

Joints are Models of type LimbNode (with a LimbNode NodeAttribute), parented
by ``C "OO"`` connections; their ``Lcl Translation``/``Lcl Rotation``
(eEulerXYZ degrees) carry the current pose (``pose.py``). The bind pose is in
the clusters: every joint gets one (empty ``Indexes``/``Weights`` for a joint
that moves no vertex) so that each joint's ``TransformLink`` (its bind world
matrix, a pure translation) is in the file, with ``Transform`` =
``inv(TransformLink) @ mesh bind`` (mesh bind: the identity). The BindPose
lists the mesh and every joint at their bind matrices. The mesh Model sits
at the origin unposed; its Geometry's ``Vertices`` are the bind-pose mesh.
An asset without a mesh still gets an empty Geometry so that the clusters,
and with them the bind pose, have a skin to live in.
"""

from __future__ import annotations

import numpy as np

from ...skeleton import RiggedAsset
from ..pose import euler_xyz_degrees, pose_locals
from .encode import CREATION_TIME, FILE_ID, Id, Node, ObjName, encode_ascii, encode_binary

__all__ = ["encode"]

_ROOT = Id(0)


def _p(name: str, kind: str, label: str, flags: str, *values) -> Node:
    return Node("P", [name, kind, label, flags, *values])


def _props(*entries: Node) -> Node:
    return Node("Properties70", [], list(entries))


def _matrix(m: np.ndarray) -> np.ndarray:
    """(4, 4) column-vector matrix -> the 16 column-major float64 values FBX stores."""
    return np.ascontiguousarray(np.asarray(m, np.float64).T).reshape(16)


def _header(binary: bool) -> list[Node]:
    ext = Node("FBXHeaderExtension")
    ext.add("FBXHeaderVersion", 1003)
    ext.add("FBXVersion", 7400)
    if binary:
        ext.add("EncryptionType", 0)
    stamp = ext.add("CreationTimeStamp")
    for key, value in (("Version", 1000), ("Year", 1970), ("Month", 1), ("Day", 1), ("Hour", 10),
                       ("Minute", 0), ("Second", 0), ("Millisecond", 0)):
        stamp.add(key, value)
    ext.add("Creator", "rigbench")
    top = [ext]
    if binary:  # the SDK pairs these fixed values with the binary footer
        top += [Node("FileId", [FILE_ID]), Node("CreationTime", [CREATION_TIME]), Node("Creator", ["rigbench"])]
    gs = Node("GlobalSettings")
    gs.add("Version", 1000)
    gs.children.append(_props(
        _p("UpAxis", "int", "Integer", "", 1), _p("UpAxisSign", "int", "Integer", "", 1),
        _p("FrontAxis", "int", "Integer", "", 2), _p("FrontAxisSign", "int", "Integer", "", 1),
        _p("CoordAxis", "int", "Integer", "", 0), _p("CoordAxisSign", "int", "Integer", "", 1),
        _p("OriginalUpAxis", "int", "Integer", "", 1), _p("OriginalUpAxisSign", "int", "Integer", "", 1),
        _p("UnitScaleFactor", "double", "Number", "", 100.0),
        _p("OriginalUnitScaleFactor", "double", "Number", "", 100.0),
    ))
    docs = Node("Documents")
    docs.add("Count", 1)
    doc = docs.add("Document", Id(1), "", "Scene")
    doc.children.append(_props(_p("SourceObject", "object", "", "")))
    doc.add("RootNode", _ROOT)
    return [*top, gs, docs, Node("References")]


def _definitions(counts: dict[str, int]) -> Node:
    defs = Node("Definitions")
    defs.add("Version", 100)
    defs.add("Count", sum(counts.values()))
    for name, n in counts.items():
        ot = defs.add("ObjectType", name)
        ot.add("Count", n)
        if name == "Model":  # the template the SDK merges under every Model's own properties
            tpl = ot.add("PropertyTemplate", "FbxNode")
            tpl.children.append(_props(
                _p("RotationOrder", "enum", "", "", 0), _p("InheritType", "enum", "", "", 0),
                _p("Lcl Translation", "Lcl Translation", "", "A", 0.0, 0.0, 0.0),
                _p("Lcl Rotation", "Lcl Rotation", "", "A", 0.0, 0.0, 0.0),
                _p("Lcl Scaling", "Lcl Scaling", "", "A", 1.0, 1.0, 1.0),
            ))
    return defs


def _model(key: Id, name: str, kind: str, translation, rotation) -> Node:
    m = Node("Model", [key, ObjName("Model", name), kind])
    m.add("Version", 232)
    m.children.append(_props(
        _p("Lcl Translation", "Lcl Translation", "", "A", *map(float, translation)),
        _p("Lcl Rotation", "Lcl Rotation", "", "A", *map(float, rotation)),
        _p("Lcl Scaling", "Lcl Scaling", "", "A", 1.0, 1.0, 1.0),
    ))
    m.add("Shading", True)
    m.add("Culling", "CullingOff")
    return m


def _clean(name: str) -> str:
    # "\0\1" separates name and class in binary object names.
    return name.replace("\x00", "_")


def _scene(asset: RiggedAsset, rotations: np.ndarray) -> tuple[list[Node], list[Node], dict[str, int]]:
    """(objects, connections, definition counts) of the asset."""
    sk = asset.skeleton
    n = sk.n_joints
    local = pose_locals(sk, rotations)
    angles = euler_xyz_degrees(rotations)
    ids = iter(range(1_000_000, 10**12))
    objects: list[Node] = []
    conns: list[Node] = []

    def connect(child: Id, parent: Id) -> None:
        conns.append(Node("C", ["OO", child, parent]))

    mesh_model = Id(next(ids))
    objects.append(_model(mesh_model, "mesh", "Mesh", (0, 0, 0), (0, 0, 0)))
    connect(mesh_model, _ROOT)
    joint_ids = [Id(next(ids)) for _ in range(n)]
    for k in range(n):
        objects.append(_model(joint_ids[k], _clean(sk.names[k]), "LimbNode", local[k, :3, 3], angles[k]))
        attr = Id(next(ids))
        na = Node("NodeAttribute", [attr, ObjName("NodeAttribute", _clean(sk.names[k])), "LimbNode"])
        na.children.append(_props(_p("Size", "double", "Number", "", 100.0)))
        na.add("TypeFlags", "Skeleton")
        objects.append(na)
        connect(attr, joint_ids[k])
        p = int(sk.parents[k])
        connect(joint_ids[k], _ROOT if p < 0 else joint_ids[p])

    geom_id = Id(next(ids))
    geom = Node("Geometry", [geom_id, ObjName("Geometry", "mesh"), "Mesh"])
    geom.add("Vertices", np.ascontiguousarray(asset.vertices, np.float64).reshape(-1))
    pvi = asset.faces.astype(np.int32).copy()
    pvi[:, 2] = ~pvi[:, 2]  # a negative index ~i closes its polygon
    geom.add("PolygonVertexIndex", pvi.reshape(-1))
    geom.add("GeometryVersion", 124)
    objects.append(geom)
    connect(geom_id, mesh_model)

    skin_id = Id(next(ids))
    skin = Node("Deformer", [skin_id, ObjName("Deformer", "skin"), "Skin"])
    skin.add("Version", 101)
    skin.add("Link_DeformAcuracy", 50.0)
    objects.append(skin)
    connect(skin_id, geom_id)
    by_joint: list[tuple[np.ndarray, np.ndarray]] = [(np.zeros(0, np.int32), np.zeros(0))] * n
    if asset.skin is not None and len(asset.skin):
        order = np.lexsort((asset.skin.vertex, asset.skin.joint))
        v, j, w = (a[order] for a in (asset.skin.vertex, asset.skin.joint, asset.skin.weight))
        bounds = np.searchsorted(j, np.arange(n + 1))
        by_joint = [(v[bounds[k]:bounds[k + 1]].astype(np.int32), w[bounds[k]:bounds[k + 1]].astype(np.float64))
                    for k in range(n)]
    for k in range(n):
        link = np.eye(4)
        link[:3, 3] = sk.joints[k]
        inverse = np.eye(4)
        inverse[:3, 3] = -sk.joints[k]
        cid = Id(next(ids))
        cluster = Node("Deformer", [cid, ObjName("SubDeformer", _clean(sk.names[k])), "Cluster"])
        cluster.add("Version", 100)
        cluster.add("UserData", "", "")
        cluster.add("Indexes", by_joint[k][0])
        cluster.add("Weights", by_joint[k][1])
        cluster.add("Transform", _matrix(inverse))  # inv(TransformLink) @ mesh bind (identity)
        cluster.add("TransformLink", _matrix(link))
        objects.append(cluster)
        connect(cid, skin_id)
        connect(joint_ids[k], cid)

    pose = Node("Pose", [Id(next(ids)), ObjName("Pose", "BindPose"), "BindPose"])
    pose.add("Type", "BindPose")
    pose.add("Version", 100)
    pose.add("NbPoseNodes", n + 1)
    for key, matrix in [(mesh_model, np.eye(4))] + [(joint_ids[k], _bind(sk.joints[k])) for k in range(n)]:
        pn = pose.add("PoseNode")
        pn.add("Node", key)
        pn.add("Matrix", _matrix(matrix))
    objects.append(pose)
    counts = {"GlobalSettings": 1, "Model": n + 1, "NodeAttribute": n, "Geometry": 1, "Deformer": n + 1, "Pose": 1}
    return objects, conns, counts


def _bind(position: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = position
    return m


def encode(asset: RiggedAsset, rotations: np.ndarray, *, binary: bool = True) -> bytes:
    """The bytes of an FBX 7400 file of ``asset`` (binary, or ASCII when ``binary`` is False).

    rotations: (J, 3, 3) local rotations of the current pose (identity: bind pose).
    """
    objects, conns, counts = _scene(asset, rotations)
    top = [*_header(binary), _definitions(counts), Node("Objects", [], objects),
           Node("Connections", [], conns), Node("Takes", [], [Node("Current", [""])])]
    return encode_binary(top) if binary else encode_ascii(top)
