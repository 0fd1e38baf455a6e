"""Bind-pose rig of an ``FbxScene``: joints, bind matrices, skinned meshes.

Everything here stays in the file's own frame and units; ``read.py``
converts to the canonical frame.

- Joints: Models of bone type (LimbNode / Limb / Root, on the Model or its
  NodeAttribute) plus every Model a skin cluster links to; a joint's parent
  is its nearest joint ancestor in the Model hierarchy.
- Bind matrices: a cluster's ``TransformLink`` (the first cluster wins;
  disagreeing later ones are reported); then a ``BindPose`` matrix, for
  poses that agree with the clusters; every other node keeps its own local
  transform relative to the nearest ancestor (else descendant) whose bind
  matrix is known: ``bind = bind_ref @ inv(world_ref) @ world``.
- Meshes: each skinned geometry once, placed by its bind matrix
  ``TransformLink @ Transform`` of a cluster (the mesh's world at bind) and
  its node's geometric transform.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...errors import CorruptFileError, CyclicHierarchyError, EmptyAssetError
from ...skeleton import topological_order
from .geometry import cluster_arrays, clusters_arrays, mesh_arrays, pose_nodes
from .scene import FbxObject, FbxScene, transform_table
from .transform import geometric_matrix_of, local_matrices_of, world_matrices

__all__ = ["BONE_TYPES", "Rig", "build_rig"]

BONE_TYPES = frozenset({"LimbNode", "Limb", "Root"})
# Two bind matrices of one bone agree within this, relative to the rig's
# extent: exporters write matrices as float64 products of float32 values.
_AGREE = 1e-4


@dataclass
class Rig:
    """Joints and skinned meshes in the file frame (FBX units)."""

    names: list[str]
    bind: np.ndarray  # (J, 4, 4) world bind matrices
    parents: np.ndarray  # (J,) int64 joint index or -1, any order
    n_trees: int
    vertices: np.ndarray  # (V, 3) bind-pose world positions
    faces: np.ndarray  # (F, 3) int32
    skin: tuple[np.ndarray, np.ndarray, np.ndarray] | None  # vertex, joint, weight
    warnings: list[str] = field(default_factory=list)


@dataclass
class _Skin:
    geometry: FbxObject  # the record holding Vertices (a 6.x Model, a 7.x Geometry)
    models: list[FbxObject]  # the mesh Models showing it
    label: str
    vertices: np.ndarray  # (V, 3) control points, mesh-local
    faces: np.ndarray  # (F, 3)
    clusters: list[_Cluster]


@dataclass
class _Cluster:
    obj: FbxObject
    bone: int | str
    indexes: np.ndarray
    weights: np.ndarray
    link: np.ndarray | None
    transform: np.ndarray | None


def _model_tree(scene: FbxScene) -> tuple[list[FbxObject], np.ndarray]:
    """Models in parent-first order and (N,) parent index (or -1)."""
    models = [o for o in scene.objects.values() if o.cls == "Model"]
    index = {m.key: k for k, m in enumerate(models)}
    parents = np.full(len(models), -1, np.int64)
    for k, m in enumerate(models):
        for dest, prop in scene.parents.get(m.key, ()):
            if prop is None and dest in index:
                parents[k] = index[dest]
                break
    try:
        order = topological_order(parents)
    except CyclicHierarchyError as err:
        raise CyclicHierarchyError(
            None, f"cyclic parent connections through model {models[_on_cycle(parents)].name!r}") from err
    inverse = np.empty_like(order)
    inverse[order] = np.arange(len(order))
    models = [models[k] for k in order]
    parents = np.where(parents[order] < 0, -1, inverse[np.maximum(parents[order], 0)])
    return models, parents


def _on_cycle(parents: np.ndarray) -> int:
    """A node whose ancestor chain never reaches a root (walks at most N steps)."""
    n = len(parents)
    for k in range(n):
        p, steps = k, 0
        while p >= 0 and steps <= n:
            p, steps = int(parents[p]), steps + 1
        if p >= 0:
            return k
    return 0


def _is_bone(scene: FbxScene, model: FbxObject) -> bool:
    if model.subtype in BONE_TYPES:
        return True
    return any(a.subtype in BONE_TYPES for a in scene.sources(model.key, "NodeAttribute"))


def _skins(scene: FbxScene, warnings: list[str]) -> list[_Skin]:
    """Each skinned geometry once, with its first skin's clusters."""
    out = []
    seen: set = set()
    for skin in scene.objects.values():
        if skin.cls != "Deformer" or skin.subtype != "Skin":
            continue
        geoms = [g for g in scene.destinations(skin.key) if g.cls in ("Geometry", "Model")]
        if not geoms:
            warnings.append(f"skin {skin.name!r} deforms no geometry: ignored")
            continue
        geom = geoms[0]
        if geom.key in seen:
            warnings.append(f"geometry {geom.name!r} has several skins: first kept")
            continue
        seen.add(geom.key)
        models = [geom] if geom.cls == "Model" else scene.destinations(geom.key, "Model")
        label = geom.name or (models[0].name if models else "")
        if len(models) > 1:
            warnings.append(f"skinned mesh {label!r} instanced by {len(models)} models: used once")
        vertices, faces = mesh_arrays(geom.node, f"mesh {label!r}")
        linked: list[tuple[FbxObject, int | str, str]] = []  # cluster, bone, its name in errors
        for c in scene.sources(skin.key, "Deformer"):
            if c.subtype != "Cluster":
                continue
            what = f"skin cluster {c.name!r}" if c.name else f"skin cluster {c.key!r}"
            for k in scene.children.get(c.key, ()):
                if k not in scene.objects:
                    _cluster_list(linked, len(vertices), one_by_one=True)  # an earlier cluster's error comes first
                    raise CorruptFileError(None, f"{what} links missing node {k!r}")
            bones = scene.sources(c.key, "Model")
            if not bones:
                warnings.append(f"{what} links no bone: its weights dropped")
                continue
            linked.append((c, bones[0].key, what))
        out.append(_Skin(geom, models, label, vertices, faces, _cluster_list(linked, len(vertices))))
    return out


def _cluster_list(linked: list[tuple[FbxObject, int | str, str]], n_vertices: int,
                  one_by_one: bool = False) -> list[_Cluster]:
    """The clusters' arrays, checked together (or one by one, as ``cluster_arrays`` raises for the first bad one)."""
    arrays = None if one_by_one else clusters_arrays([c.node for c, _, _ in linked], n_vertices)
    if arrays is None:
        arrays = [cluster_arrays(c.node, n_vertices, what) for c, _, what in linked]
    return [_Cluster(c, bone, *a) for (c, bone, _), a in zip(linked, arrays, strict=True)]


def _pose_binds(scene: FbxScene, link_bind: dict, extent: float) -> dict:
    """Bind matrices from BindPose records that agree with the clusters."""
    out: dict = {}
    for pose in scene.objects.values():
        if pose.cls != "Pose" or pose.subtype != "BindPose":
            continue
        keys, values = [], []
        for key, matrix in pose_nodes(pose.node):
            if matrix is not None and matrix.size == 16:
                keys.append(key)
                values.append(matrix)
        if not keys:
            continue
        stacked = np.stack(values)  # (P, 16) column-major FBX matrices, checked and turned together
        finite = np.isfinite(stacked).all(axis=1).tolist()
        turned = stacked.reshape(-1, 4, 4).transpose(0, 2, 1)
        mats = {k: turned[i] for i, k in enumerate(keys) if finite[i]}
        linked = [k for k in mats if k in link_bind]
        agree = not linked or bool(
            np.abs(np.stack([mats[k] for k in linked]) - np.stack([link_bind[k] for k in linked])).max()
            <= _AGREE * extent)
        if agree:
            for k, m in mats.items():
                out.setdefault(k, m)
    return out


def _inverse(m: np.ndarray) -> np.ndarray:
    """(N, 4, 4) inverses; singular ones (zero-scaled nodes) by pseudo-inverse."""
    try:
        return np.linalg.inv(m)
    except np.linalg.LinAlgError:
        out = np.full_like(m, np.nan)  # stays NaN only if SVD fails (NaN input)
        for k in range(len(m)):
            try:
                out[k] = np.linalg.pinv(m[k])
            except np.linalg.LinAlgError:
                pass
        return out


def _propagate(known: dict[int, np.ndarray], world: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """Bind matrices of every model from the known ones, keeping local transforms."""
    n = len(world)
    bind = np.full((n, 4, 4), np.nan)
    have = np.zeros(n, bool)
    for k, m in known.items():
        bind[k], have[k] = m, True
    inv_world = _inverse(world)
    children: list[list[int]] = [[] for _ in range(n)]
    for k in range(n):
        if parents[k] >= 0:
            children[parents[k]].append(k)

    def down() -> None:
        for k in range(n):
            p = parents[k]
            if not have[k] and p >= 0 and have[p]:
                bind[k] = bind[p] @ inv_world[p] @ world[k]
                have[k] = True

    down()
    for k in range(n - 1, -1, -1):  # ancestors of known nodes, from their first known child
        if not have[k]:
            for c in children[k]:
                if have[c]:
                    bind[k] = bind[c] @ inv_world[c] @ world[k]
                    have[k] = True
                    break
    down()
    bind[~have] = world[~have]
    return bind


def build_rig(scene: FbxScene) -> Rig:
    """Joints, bind matrices and skinned meshes of ``scene`` (file frame)."""
    warnings: list[str] = []
    models, mparents = _model_tree(scene)
    index = {m.key: k for k, m in enumerate(models)}
    vecs, orders, inherit = transform_table(models)  # (N, 12, 3): vecs[:, 2] scaling, 9: geometric
    locals_, rotations = local_matrices_of(vecs, orders)
    world = world_matrices(locals_, mparents, inherit, vecs[:, 2], rotations)
    skins = _skins(scene, warnings)
    clusters = [c for skin in skins for c in skin.clusters]

    is_joint = np.array([_is_bone(scene, m) for m in models], bool)
    for c in clusters:
        if c.bone in index:
            is_joint[index[c.bone]] = True
    if not is_joint.any():
        raise EmptyAssetError(None, "no bones (LimbNode/Limb/Root models or skin-cluster links)")

    link_bind: dict = {}
    disagree = set()
    for c in clusters:
        if c.link is None:
            continue
        prev = link_bind.setdefault(c.bone, c.link)
        if prev is not c.link and np.abs(prev - c.link).max() > _AGREE * _extent(prev, c.link):
            disagree.add(models[index[c.bone]].name)
    if disagree:
        warnings.append(f"skin clusters disagree on the bind of {len(disagree)} bones "
                        f"(e.g. {sorted(disagree)[0]!r}): first kept")
    known = {index[k]: m for k, m in link_bind.items() if k in index}
    if clusters:
        extent = _extent(*link_bind.values()) if link_bind else 1.0
        for k, m in _pose_binds(scene, link_bind, extent).items():
            if k in index and index[k] not in known:
                known[index[k]] = m
    else:
        warnings.append("no skin clusters: joints placed in the rest pose (node transforms)")
    bind = _propagate(known, world, mparents)

    # Joints and their nearest joint ancestors.
    joint_models = np.flatnonzero(is_joint)
    jindex = {int(m): j for j, m in enumerate(joint_models)}
    jparents = np.full(len(joint_models), -1, np.int64)
    for j, m in enumerate(joint_models):
        p = mparents[m]
        while p >= 0 and not is_joint[p]:
            p = mparents[p]
        jparents[j] = jindex[int(p)] if p >= 0 else -1
    names = [models[m].name for m in joint_models]
    jbind = bind[joint_models]
    roots = np.flatnonzero(jparents < 0)
    n_trees = len(roots)
    if n_trees > 1:
        lca = _common_ancestor([int(joint_models[r]) for r in roots], mparents)
        if lca >= 0:
            names.append(models[lca].name)
            extra = bind[lca]
        else:
            names.append("__root__")
            extra = np.eye(4)
        jbind = np.concatenate([jbind, extra[None]])
        jparents[roots] = len(jparents)
        jparents = np.append(jparents, -1)
        warnings.append(f"{n_trees} bone trees joined under {names[-1]!r}")

    hang = (mparents, is_joint, bind)
    vertices, faces, skin = _meshes(scene, skins, models, index, world, vecs, jindex, warnings, hang)
    return Rig(names, jbind, jparents, n_trees, vertices, faces, skin, warnings)


def _extent(*mats: np.ndarray) -> float:
    t = np.array([m[:3, 3] for m in mats])
    return float(max(1.0, np.abs(t).max()))


def _common_ancestor(nodes: list[int], parents: np.ndarray) -> int:
    """Deepest model that is an ancestor of every node in ``nodes``, or -1."""
    def chain(k: int) -> list[int]:
        out = []
        k = int(parents[k])
        while k >= 0:
            out.append(k)
            k = int(parents[k])
        return out[::-1]

    common = chain(nodes[0])
    for k in nodes[1:]:
        other = chain(k)
        n = 0
        while n < min(len(common), len(other)) and common[n] == other[n]:
            n += 1
        common = common[:n]
    return common[-1] if common else -1


def _meshes(scene: FbxScene, skins: list[_Skin], models: list[FbxObject], index: dict, world: np.ndarray,
            vecs: np.ndarray, jindex: dict[int, int], warnings: list[str], hang: tuple):
    """Merged bind-pose vertices, faces and sparse weights of the skinned meshes, then of the
    rigid parts: unskinned mesh Models under a joint, weight 1 on their nearest joint ancestor.

    hang: (model parents (N,), is_joint (N,) bool, bind (N, 4, 4) of every model).
    """
    verts, faces, sv, sj, sw = [], [], [], [], []
    offset = 0
    for skin in skins:
        clusters, mesh_models, label, v, f = skin.clusters, skin.models, skin.label, skin.vertices, skin.faces
        if not clusters:
            continue
        mesh_bind = next((c.link @ c.transform for c in clusters
                          if c.link is not None and c.transform is not None), None)
        mk = index.get(mesh_models[0].key) if mesh_models else None
        if mesh_bind is None:
            mesh_bind = world[mk] if mk is not None else np.eye(4)
        elif mk is not None and np.abs(mesh_bind - world[mk]).max() > _AGREE * _extent(mesh_bind, world[mk]):
            # Saved with the mesh moved after binding: the clusters' frame is
            # the one the bind matrices of the bones agree with.
            warnings.append(f"mesh {label!r}: cluster bind frame differs from its node transform; "
                            "placed by the cluster bind")
        if mk is not None:
            mesh_bind = mesh_bind @ geometric_matrix_of(*vecs[mk, 9:])
        verts.append(v @ mesh_bind[:3, :3].T + mesh_bind[:3, 3])
        faces.append(f + offset)
        for c in clusters:
            j = jindex[index[c.bone]]
            sv.append(c.indexes + offset)
            sj.append(np.full(len(c.indexes), j, np.int64))
            sw.append(c.weights)
        offset += len(v)
    skinned = {s.geometry.key for s in skins if s.clusters}
    skinned |= {m.key for s in skins if s.clusters for m in s.models}
    mparents, is_joint, bind = hang
    n_rigid = 0
    for k, model in enumerate(models):
        if model.key in skinned or model.subtype != "Mesh":
            continue
        p = int(mparents[k])
        while p >= 0 and not is_joint[p]:
            p = int(mparents[p])
        geoms = [g for g in scene.sources(model.key, "Geometry") if g.subtype == "Mesh" and g.key not in skinned]
        geom = geoms[0] if geoms else (model if _is_mesh(model) else None)
        if p < 0 or geom is None or is_joint[k]:
            continue
        v, f = mesh_arrays(geom.node, f"mesh {model.name!r}")
        if not len(v):
            continue
        # The part moves with joint p: from the scene's pose to p's bind pose.
        place = bind[p] @ _inverse(world[p][None])[0] @ world[k] @ geometric_matrix_of(*vecs[k, 9:])
        verts.append(v @ place[:3, :3].T + place[:3, 3])
        faces.append((f[:, ::-1] if np.linalg.det(place[:3, :3]) < 0 else f) + offset)
        sv.append(np.arange(len(v)) + offset)
        sj.append(np.full(len(v), jindex[p], np.int64))
        sw.append(np.ones(len(v)))
        skinned |= {model.key, geom.key}
        offset += len(v)
        n_rigid += 1
    if n_rigid:
        warnings.append(f"rigid_parts: {n_rigid} mesh model(s) parented to a bone loaded with weight 1 on it")
    n_unskinned = sum(1 for o in scene.objects.values()
                      if o.key not in skinned and _is_mesh(o))
    if n_unskinned:
        warnings.append(f"{n_unskinned} unskinned meshes left out")
    if not verts:
        warnings.append("no skinned mesh: skeleton only, vertices empty")
        return np.zeros((0, 3)), np.zeros((0, 3), np.int32), None
    skin = (np.concatenate(sv), np.concatenate(sj), np.concatenate(sw)) if sv else None
    return np.concatenate(verts), np.concatenate(faces), skin


def _is_mesh(o: FbxObject) -> bool:
    if o.cls == "Geometry":
        return o.subtype == "Mesh"
    return o.cls == "Model" and o.subtype == "Mesh" and o.node.find("Vertices") is not None
