"""Blender ``.blend`` loader, without Blender: armatures that deform meshes to one ``RiggedAsset``.

Rule (docs/record.md, the bpy golden's): an armature deforms a mesh object
through an Armature modifier pointing at it, or as the mesh's parent with
parent type ARMATURE. Joints = bones with ``use_deform`` that carry a
vertex-group weight > 0 on a mesh deformed by that armature, plus their
``use_deform`` ancestors; position = armature world x ``head_local`` (rest
pose). Mesh vertices = the original (undeformed) vertices of the deformed
meshes through each object's world matrix. Meshes parented to a bone
(parent type BONE) are rigid parts: weight 1 on that bone (flag
``rigid_parts`` in the warnings). Blender Z up -> Y up ``(x, y, z) -> (x, z,
-y)``, times the active scene's unit scale. Several deforming armatures are
one asset with their trees joined under one root (``n_trees > 1``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import EmptyAssetError, LoadError
from ...skeleton import RiggedAsset, apply_matrix, axis_conversion
from ..bones import ancestors_closure, assemble
from .dna import BlendFile, decompress
from .mesh import read_mesh
from .scene import OB_ARMATURE, OB_MESH, PARBONE, PARSKEL, Obj, bones_of, objects, unit_scale

__all__ = ["load"]


def load(path: Path, data: bytes, asset_id: str) -> list[RiggedAsset]:
    """The deforming armatures of a .blend file as one bind-pose ``RiggedAsset`` (Y up, metres).

    Raises ``UnsupportedFormatError`` (not a .blend), ``UnsupportedFeatureError``
    (a layout this reader does not know, named), ``CorruptFileError``
    (truncated or inconsistent) or ``EmptyAssetError`` (no armature deforms a
    mesh), naming ``path``.
    """
    try:
        return [_load(Path(path), data, asset_id)]
    except LoadError as err:
        if err.path is None:
            raise type(err)(path, err.reason) from err
        raise


def _group_names(bf: BlendFile, ob: Obj) -> list[str]:
    if bf.has("Mesh", "vertex_group_names"):
        items = bf.listbase("Mesh", ob.data, "vertex_group_names")
        if items:
            return [bf.name("bDeformGroup", off) for _, off in items]
    return [bf.name("bDeformGroup", off) for _, off in bf.listbase("Object", ob.offset, "defbase")]


def _load(path: Path, data: bytes, asset_id: str) -> RiggedAsset:
    bf = BlendFile(decompress(data))
    obs = objects(bf)
    arm_obs = {a: ob for a, ob in obs.items() if ob.type == OB_ARMATURE and ob.data is not None}
    deformed: dict[int, list[Obj]] = {}
    rigid: list[tuple[Obj, Obj]] = []
    for ob in obs.values():
        if ob.type != OB_MESH or ob.data is None:
            continue
        arms = [a for a in ob.armature_mods if a in arm_obs]
        if ob.partype == PARSKEL and ob.parent in arm_obs and ob.parent not in arms:
            arms.append(ob.parent)
        for a in arms:
            deformed.setdefault(a, []).append(ob)
        if not arms and ob.partype == PARBONE and ob.parent in arm_obs:
            rigid.append((ob, arm_obs[ob.parent]))
    if not deformed and not rigid:
        raise EmptyAssetError(None, f"no armature deforms a mesh ({len(arm_obs)} armature object(s), "
                                    f"Blender {bf.version_text})")
    scale = unit_scale(bf)
    to_y = axis_conversion("Z", scale)
    warnings = [f"Blender {bf.version_text}; unit scale {scale:g}"]
    names, parents, pos, deform, seed = [], [], [], [], []
    first: dict[int, int] = {}  # armature object address -> its first bone's index in the table
    bone_index: dict[tuple[int, str], int] = {}
    for a in sorted(set(deformed) | {arm.address for _, arm in rigid}, key=lambda a: arm_obs[a].name):
        arm = arm_obs[a]
        bones = bones_of(bf, arm.data)
        first[a] = len(names)
        for bn in bones:
            bone_index.setdefault((a, bn.name), len(names))
            names.append(bn.name)
            parents.append(-1 if bn.parent < 0 else first[a] + bn.parent)
            pos.append(apply_matrix(to_y @ arm.world, bn.head[None])[0])
            deform.append(bn.deform)
            seed.append(False)
    verts, faces, wv, wb, ww = [], [], [], [], []
    n_vert = 0
    meshes = [(ob, a, False) for a, obl in deformed.items() for ob in obl] + [(ob, arm.address, True)
                                                                               for ob, arm in rigid]
    meshes.sort(key=lambda m: (m[2], m[0].name, arm_obs[m[1]].name))
    on_bones: list[str] = []  # rigid parts, "mesh->bone"
    placed: dict[int, int] = {}  # mesh object address -> its first vertex; a mesh deformed twice is drawn once
    for ob, a, is_rigid in meshes:
        m = read_mesh(bf, ob.data, ob.name)
        if ob.address not in placed:
            placed[ob.address] = n_vert
            verts.append(apply_matrix(to_y @ ob.world, m.positions))
            faces.append(m.faces + n_vert)
            n_vert += len(m.positions)
        base = placed[ob.address]
        if is_rigid:
            b = bone_index.get((a, ob.parbone))
            if b is None:
                warnings.append(f"mesh {ob.name!r} parented to missing bone {ob.parbone!r}: left out")
                continue
            n = len(m.positions)
            wv.append(np.arange(n) + base)
            wb.append(np.full(n, b))
            ww.append(np.ones(n))
            seed[b] = True
            on_bones.append(f"{ob.name}->{ob.parbone}")
            continue
        groups = _group_names(bf, ob)
        table = np.array([bone_index.get((a, g), -1) for g in groups] + [-1], np.int64)
        g = np.where((m.wg >= 0) & (m.wg < len(groups)), m.wg, len(groups))
        bone = table[g]
        live = (bone >= 0) & (m.ww > 0)
        bone, vert, w = bone[live], m.wv[live], m.ww[live]
        ok = np.asarray(deform, bool)[bone]  # non-deform bones do not deform (Blender skips them)
        wv.append(vert[ok] + base)
        wb.append(bone[ok])
        ww.append(w[ok])
        seed_arr = np.asarray(seed)
        seed_arr[np.unique(bone[ok])] = True
        seed = seed_arr.tolist()
    if on_bones:
        shown = ", ".join(on_bones[:5]) + (", ..." if len(on_bones) > 5 else "")
        warnings.append(f"rigid_parts: {len(on_bones)} mesh object(s) parented to a bone loaded with weight 1 "
                        f"on it ({shown})")
    if not names:
        raise EmptyAssetError(None, "the deforming armatures have no bones")
    deform_arr = np.asarray(deform, bool)
    seed_arr = np.asarray(seed, bool)
    # Ancestors count only when they deform (the bpy rule); rigid-part bones stay whatever their flag.
    deform_parents = [p if p < 0 or deform_arr[p] else _deform_up(parents, deform_arr, p) for p in parents]
    keep = ancestors_closure(deform_parents, seed_arr)
    if not keep.any():
        raise EmptyAssetError(None, "no deform bone carries a vertex weight > 0")
    if len(deformed) + len({arm.address for _, arm in rigid} - set(deformed)) > 1:
        warnings.append(f"{len(first)} armatures deform meshes: one asset, trees joined")
    return assemble(path, asset_id, "blend", names=names, parents=deform_parents, positions=np.array(pos),
                    keep=keep, vertices=np.concatenate(verts) if verts else np.zeros((0, 3)),
                    faces=np.concatenate(faces) if faces else np.zeros((0, 3), np.int64),
                    weight_vertex=np.concatenate(wv) if wv else np.zeros(0, np.int64),
                    weight_bone=np.concatenate(wb) if wb else np.zeros(0, np.int64),
                    weight=np.concatenate(ww) if ww else np.zeros(0), warnings=warnings)


def _deform_up(parents: list[int], deform: np.ndarray, p: int) -> int:
    """Nearest deforming ancestor-or-self of bone ``p``; -1 for none."""
    steps = 0
    while p >= 0 and not deform[p] and steps <= len(parents):
        p, steps = parents[p], steps + 1
    return p if p >= 0 and deform[p] else -1

