"""glTF 2.0 loader (``.gltf``, ``.glb``, ``.vrm``): skins to bind-pose ``RiggedAsset``s.

Bind pose (docs/record.md): ``inv(IBM)`` is each joint's bind matrix in the
frame of the mesh's POSITION data; that frame is placed in the scene by the
mesh node's world transform, except where the joints already match the
scene's pose without it (see ``gltf_scene.bind_frame``). glTF is Y up and in
metres, so no axis or unit conversion is needed.

Skins that share one skeleton (overlapping joints, one under the other, or
one ``skeleton`` root) form one skeleton; a file is always one asset, with
unrelated skeletons joined under one root and flagged (``n_trees > 1``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import CorruptFileError, EmptyAssetError, LoadError
from ...skeleton import Normalization, RiggedAsset, Skeleton, SkinWeights, apply_matrix, topological_order
from .container import Document, parse
from .mesh import MeshData, read_mesh
from .scene import (
    bind_frame,
    dequantization,
    group_skins,
    nearest_joint_ancestor,
    node_name,
    node_parents,
    world_transforms,
)
from .vrm import vrm_hints

__all__ = ["load"]


def load(path: Path, data: bytes, asset_id: str) -> list[RiggedAsset]:
    """Every skeleton in a glTF/GLB/VRM file as a bind-pose ``RiggedAsset`` (Y up, metres).

    Raises ``CorruptFileError`` (bad container, JSON, bounds or indices),
    ``UnsupportedFeatureError`` (Draco/meshopt required, glTF 1.0) or
    ``EmptyAssetError`` (no skin), each naming ``path``.
    """
    try:
        return _load(Path(path), data, asset_id)
    except LoadError as err:
        if err.path is None:
            raise type(err)(path, err.reason) from err
        raise


class _Skin:
    """One skin's joint nodes, bind positions, chosen frame and mesh nodes."""

    def __init__(self, doc: Document, s: int, world: np.ndarray, users: list[int]) -> None:
        skin = doc.item("skins", s)
        joints = skin.get("joints")
        n_nodes = len(world)
        if not isinstance(joints, list) or not joints:
            raise CorruptFileError(None, f"skins[{s}] has no joints")
        for j in joints:
            if not isinstance(j, int) or isinstance(j, bool) or not 0 <= j < n_nodes:
                raise CorruptFileError(None, f"skins[{s}] joint node {j!r} out of range [0, {n_nodes})")
        self.index, self.joints, self.users = s, joints, users
        self.name = skin.get("name") or f"skin {s}"
        root = skin.get("skeleton")
        self.skeleton_node = root if isinstance(root, int) and not isinstance(root, bool) else None
        current = world[joints, :3, 3]
        mesh_world = world[users[0]] if users else None
        if "inverseBindMatrices" not in skin:
            # Identity IBMs (the spec's default) mean the mesh data is skinned
            # from the joints' current pose: that pose is the only bind pose.
            self.frame, self.posed = None, world[joints]
            self.bind_mats = world[joints]
            self.bind = current
            self.why = "no inverseBindMatrices: joints and mesh from the current pose"
            return
        ibm = doc.accessor(skin["inverseBindMatrices"])
        if ibm.shape[1:] != (4, 4) or ibm.dtype.kind != "f" or len(ibm) < len(joints):
            raise CorruptFileError(
                None, f"skins[{s}].inverseBindMatrices is {len(ibm)} x {ibm.shape[1:]} {ibm.dtype}, "
                f"needs {len(joints)} float MAT4"
            )
        ibm = ibm[: len(joints)].astype(np.float64)
        det = np.linalg.det(ibm[:, :3, :3])
        if not np.isfinite(ibm).all() or (np.abs(det) < 1e-30).any():
            k = int(np.flatnonzero(~np.isfinite(det) | (np.abs(det) < 1e-30))[0])
            raise CorruptFileError(None, f"skins[{s}] inverse bind matrix of joint {k} is singular or non-finite")
        inv_ibm = np.linalg.inv(ibm)
        quantized = "KHR_mesh_quantization" in (doc.json.get("extensionsUsed") or [])
        dq, dq_why = dequantization(inv_ibm, world[joints], mesh_world, quantized)
        if dq is not None:
            inv_ibm = dq @ inv_ibm
        local = inv_ibm[:, :3, 3]
        self.frame, why = bind_frame(local, current, mesh_world)
        self.bind_mats = self.frame @ inv_ibm  # (J, 4, 4) each joint's bind matrix in the scene
        if dq is not None:
            self.frame, why = self.frame @ dq, f"{why}; {dq_why}"
        self.posed = None
        self.bind = apply_matrix(self.frame if dq is None else self.frame @ np.linalg.inv(dq), local)
        self.why = why
        if len(users) > 1 and any(np.abs(world[u] - world[users[0]]).max() > 1e-6 for u in users[1:]):
            self.why += f" (of node {users[0]}; its other mesh nodes' transforms differ and are ignored)"

    def place(self, mesh: MeshData, mesh_world: np.ndarray) -> np.ndarray:
        """(V, 3) bind-pose world positions of ``mesh`` drawn with this skin."""
        if self.frame is not None:
            return apply_matrix(self.frame, mesh.positions)
        # Linear blend skinning in the current pose with identity IBMs.
        out = apply_matrix(mesh_world, mesh.positions)
        w = mesh.weights.astype(np.float64)
        if not w.size:
            return out
        j = np.minimum(mesh.joints, len(self.posed) - 1)
        h = np.concatenate([mesh.positions, np.ones((len(out), 1))], axis=1)
        skinned = np.einsum("vk,vkij,vj->vi", w, self.posed[j], h)[:, :3]
        weighted = w.sum(1) > 0
        out[weighted] = skinned[weighted]
        return out


class _RigidBones:
    """The bones of a file with no skin: the mesh-less nodes that meshes hang on, and their
    mesh-less ancestors, bound in the scene's current pose (there is no other)."""

    def __init__(self, nodes: list, parents: np.ndarray, world: np.ndarray, meshes: list[int]) -> None:
        joints: list[int] = []
        for u in meshes:
            k = _bone_of(u, nodes, parents)
            while k >= 0 and "mesh" not in nodes[k] and k not in joints:
                joints.append(k)
                k = int(parents[k])
        self.index, self.joints, self.users, self.skeleton_node = -1, sorted(joints), [], None
        self.name = "rigid bones"
        self.bind_mats = world[self.joints]
        self.bind = self.bind_mats[:, :3, 3]
        self.why = "no skin: bones are the nodes that meshes hang on, in the scene's pose"


def _bone_of(u: int, nodes: list, parents: np.ndarray) -> int:
    """Nearest ancestor of node ``u`` that carries no mesh (-1: none)."""
    k = int(parents[u])
    while k >= 0 and "mesh" in nodes[k]:
        k = int(parents[k])
    return k


def _load(path: Path, data: bytes, asset_id: str) -> list[RiggedAsset]:
    doc = parse(path, data)
    nodes = doc.list("nodes")
    parents = node_parents(nodes)
    world = world_transforms(nodes, parents)
    skins = doc.list("skins")
    users: list[list[int]] = [[] for _ in skins]
    unskinned: list[int] = []
    for k, node in enumerate(nodes):
        if "mesh" not in node:
            continue
        if "skin" not in node:
            unskinned.append(k)
            continue
        s = node["skin"]
        if not isinstance(s, int) or isinstance(s, bool) or not 0 <= s < len(skins):
            raise CorruptFileError(None, f"nodes[{k}].skin {s!r} out of range [0, {len(skins)})")
        users[s].append(k)
    if not skins:
        # Rigid parts only: meshes hanging on bone nodes (robots, props).
        hung = [u for u in unskinned if _bone_of(u, nodes, parents) >= 0]
        if not hung:
            raise EmptyAssetError(None, "no skin: the file has no skeleton and no mesh parented to a node")
        bones = _RigidBones(nodes, parents, world, hung)
        return [_asset(path, asset_id, doc, nodes, parents, world, [bones], [], hung)]
    loaded = [_Skin(doc, s, world, users[s]) for s in range(len(skins))]
    groups = group_skins([sk.joints for sk in loaded], [sk.skeleton_node for sk in loaded], parents)
    # One file is one asset (its id is the file's hash). Skins that skin no
    # mesh are strays when some other skin does; unrelated skeletons that do
    # skin meshes are joined and flagged (n_trees > 1), never split or merged
    # silently, so the single-tree filter rejects the file.
    used = [group for group in groups if any(loaded[s].users for s in group)]
    keep = used or groups
    warnings = []
    if len(keep) > 1:
        warnings.append(f"file has {len(keep)} separate skeletons (skins {keep}): joined under one root")
    if len(keep) < len(groups):
        warnings.append(f"{len(groups) - len(keep)} skeleton(s) that skin no mesh left out")
    # Skins drawn by a mesh first: their frame is known, so their bind
    # positions win for joints shared with an unused skin.
    members = sorted((loaded[s] for group in keep for s in group), key=lambda sk: not sk.users)
    is_joint = {j for sk in members for j in sk.joints}
    hung = [u for u in unskinned if nearest_joint_ancestor(u, parents, is_joint) >= 0]
    if len(hung) < len(unskinned):
        warnings.append(f"{len(unskinned) - len(hung)} unskinned mesh node(s) under no joint left out")
    return [_asset(path, asset_id, doc, nodes, parents, world, members, warnings, hung)]


def _joint_tree(nodes: list, parents: np.ndarray, joint_nodes: list[int],
                warnings: list[str]) -> tuple[np.ndarray, int, int]:
    """(parents (J,) int64 indexing ``joint_nodes``, -1 for roots; join node; n_trees).

    The join node is the roots' lowest common ancestor node when there are
    several trees (-2: none below the scene, use a synthetic ``__root__``;
    -1: one tree, no join).
    """
    is_joint = set(joint_nodes)
    where = {j: i for i, j in enumerate(joint_nodes)}
    jp = np.array([where.get(nearest_joint_ancestor(j, parents, is_joint), -1) for j in joint_nodes], np.int64)
    roots = [joint_nodes[i] for i in np.flatnonzero(jp < 0)]
    if len(roots) == 1:
        return jp, -1, 1

    def chain(k: int) -> list[int]:
        out = []
        while parents[k] >= 0:
            k = int(parents[k])
            out.append(k)
        return out[::-1]  # top-level node first

    chains = [chain(r) for r in roots]
    common = -2
    for level in zip(*chains):
        if len(set(level)) != 1:
            break
        common = level[0]
    name = "__root__" if common == -2 else node_name(nodes, common)
    warnings.append(f"{len(roots)} bone trees joined under {name!r}")
    return jp, common, len(roots)


def _asset(path: Path, asset_id: str, doc: Document, nodes: list, parents: np.ndarray,
           world: np.ndarray, skins: list, warnings: list[str], rigid: list[int]) -> RiggedAsset:
    """The asset of ``skins`` (``_Skin`` or ``_RigidBones``) plus the unskinned mesh nodes ``rigid``
    that hang on their joints (weight 1 on the nearest joint ancestor, flag ``rigid_parts``)."""
    joint_nodes: list[int] = []
    bind: dict[int, np.ndarray] = {}
    bind_mat: dict[int, np.ndarray] = {}
    extent = max(float(np.ptp(sk.bind, axis=0).max()) for sk in skins) or 1.0
    disagree = 0
    for sk in skins:
        warnings.append(f"{sk.name}: {sk.why}")
        shared = []
        for k, (j, pos, mat) in enumerate(zip(sk.joints, sk.bind, sk.bind_mats)):
            if j not in bind:
                joint_nodes.append(j)
                bind[j] = pos
                bind_mat[j] = mat
            else:
                shared.append(k)
        if shared:  # joints an earlier skin placed: one comparison for all of them
            first = np.array([bind[sk.joints[k]] for k in shared])
            disagree += int((np.abs(first - sk.bind[shared]).max(axis=1) > 1e-4 * extent).sum())
    if disagree:
        warnings.append(f"{disagree} shared joint(s) bind differently in later skins; first skin's kept")
    jp, extra, n_trees = _joint_tree(nodes, parents, joint_nodes, warnings)
    positions = np.array([bind[j] for j in joint_nodes])
    names = [node_name(nodes, j) for j in joint_nodes]
    if n_trees > 1:
        jp = np.where(jp < 0, len(joint_nodes), jp)
        jp = np.append(jp, -1)
        root_pos = np.zeros(3) if extra == -2 else world[extra, :3, 3]
        positions = np.vstack([positions, root_pos])
        names.append("__root__" if extra == -2 else node_name(nodes, extra))
    order = topological_order(jp)
    final = np.empty_like(order)
    final[order] = np.arange(len(order))
    skeleton = Skeleton.from_parents(positions, jp, names)
    joint_index = {j: i for i, j in enumerate(joint_nodes)}  # node -> index into ``names`` (VRM hints)
    node_to_final = {j: int(final[i]) for i, j in enumerate(joint_nodes)}

    verts, faces, sv, sj, sw = [], [], [], [], []
    n_vert = 0
    for sk in skins:
        skin_to_final = np.array([node_to_final[j] for j in sk.joints], np.int64)
        for u in sk.users:
            mesh = read_mesh(doc, nodes[u].get("mesh"), warnings)
            n = len(mesh.positions)
            if mesh.weights.size:
                # (the full check only when some joint index is out of range at all)
                bad = (mesh.weights != 0) & (mesh.joints >= len(sk.joints)) \
                    if mesh.joints.max() >= len(sk.joints) else None
                if bad is not None and bad.any():
                    raise CorruptFileError(
                        None, f"mesh node {u} joint index {int(mesh.joints[bad].max())} out of range "
                        f"for {sk.name} with {len(sk.joints)} joints"
                    )
                # Nonzero influences in (vertex, slot) order, found in the flat arrays
                # (a 2-D nonzero and gather cost twice as much).
                flat = np.flatnonzero(mesh.weights > 0)
                sv.append(flat // mesh.weights.shape[1] + n_vert)
                sj.append(skin_to_final[mesh.joints.ravel()[flat]])
                sw.append(mesh.weights.ravel()[flat])
            verts.append(sk.place(mesh, world[u]))
            faces.append(mesh.faces + n_vert)
            n_vert += n
    is_joint = set(joint_nodes)
    n_rigid = 0
    for u in rigid:
        j = nearest_joint_ancestor(u, parents, is_joint)
        mesh = read_mesh(doc, nodes[u].get("mesh"), warnings)
        if not len(mesh.positions):
            continue
        # The part moves with bone j: carried from the scene's pose to j's bind pose.
        place = bind_mat[j] @ np.linalg.inv(world[j]) @ world[u]
        if np.linalg.det(place[:3, :3]) < 0:
            mesh.faces = mesh.faces[:, ::-1]  # a mirrored part keeps its outward winding
        n = len(mesh.positions)
        sv.append(np.arange(n) + n_vert)
        sj.append(np.full(n, node_to_final[j], np.int64))
        sw.append(np.ones(n, np.float32))
        verts.append(apply_matrix(place, mesh.positions))
        faces.append(mesh.faces + n_vert)
        n_vert += n
        n_rigid += 1
    if n_rigid:
        warnings.append(f"rigid_parts: {n_rigid} mesh node(s) parented to a joint loaded with weight 1 on it")
    if not verts:
        warnings.append("skeleton only: no mesh node uses this skeleton's skins")
    skin = SkinWeights(np.concatenate(sv), np.concatenate(sj), np.concatenate(sw)) if sv else None
    if verts and skin is None:
        warnings.append("skinned meshes carry no JOINTS_0/WEIGHTS_0: no skin weights")
    vertices = np.concatenate(verts) if verts else np.zeros((0, 3))
    vertices.flags.writeable = False  # ours alone: RiggedAsset keeps it without a copy
    return RiggedAsset(
        asset_id=asset_id,
        source=str(path),
        format="gltf",
        vertices=vertices,
        faces=np.concatenate(faces) if faces else np.zeros((0, 3), np.int32),
        skeleton=skeleton,
        skin=skin,
        normalization=_normalization(vertices),
        n_trees=n_trees,
        warnings=tuple(warnings),
        label_hints=tuple((names[where], cls, src) for node, cls, src in vrm_hints(doc.json, len(nodes))
                          if (where := joint_index.get(node)) is not None),
    )


def _normalization(vertices: np.ndarray) -> Normalization | None:
    """``Normalization.of_points(vertices)`` (None without vertices: the asset then uses its joints)."""
    if not len(vertices) or not np.isfinite(vertices).all():
        return None  # (non-finite: RiggedAsset refuses the mesh before it needs one)
    return Normalization.of_points(vertices)
