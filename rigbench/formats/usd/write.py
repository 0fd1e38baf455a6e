"""USD writer through ``pxr.UsdSkel``: a SkelRoot with one Skeleton and one skinned Mesh.

Stage metadata: ``upAxis`` Y and ``metersPerUnit`` 1 are always authored
(the canonical frame; USD's fallback would be centimetres). The Skeleton
has no animation: its ``restTransforms`` (parent-relative) are the current
pose, its ``bindTransforms`` (skeleton space) the bind pose, which is what
skinning and rigbench's loader use. The Mesh is bound with ``skel:skeleton``,
an identity ``geomBindTransform`` and ``primvars:skel:jointIndices`` /
``jointWeights`` with a constant number of influences per point (the
largest any vertex has; others padded with joint 0 at weight 0).

Joint paths: UsdSkel joints are paths (``Hips/Spine/Chest``) whose
components must be identifiers and unique among siblings, so each name is
made an identifier (other characters -> ``_``, a leading digit prefixed
by ``_``) and repeats among siblings get ``_1``, ``_2``; the original names
are kept in ``jointNames``.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ...skeleton import RiggedAsset
from ..pose import pose_locals

__all__ = ["joint_paths", "write_usd"]

_NOT_IDENT = re.compile(r"[^A-Za-z0-9_]")


def joint_paths(names: tuple[str, ...], parents: np.ndarray) -> list[str]:
    """UsdSkel joint path tokens of a parents-first skeleton (see the module docstring)."""
    paths: list[str] = []
    taken: set[str] = set()
    for name, p in zip(names, parents.tolist()):
        leaf = _NOT_IDENT.sub("_", name) or "joint"
        if leaf[0].isdigit():
            leaf = "_" + leaf
        prefix = "" if p < 0 else paths[p] + "/"
        candidate, n = prefix + leaf, 0
        while candidate in taken:
            n += 1
            candidate = f"{prefix}{leaf}_{n}"
        taken.add(candidate)
        paths.append(candidate)
    return paths


def _influences(asset: RiggedAsset) -> tuple[np.ndarray, np.ndarray, int]:
    """(V*K,) int32 joint indices, (V*K,) float32 weights and K (influences per point)."""
    n_vert = len(asset.vertices)
    skin = asset.skin
    if skin is None or not len(skin):
        return np.zeros(n_vert, np.int32), np.zeros(n_vert, np.float32), 1
    order = np.lexsort((-skin.weight, skin.vertex))
    v, j, w = skin.vertex[order], skin.joint[order], skin.weight[order]
    counts = np.bincount(v, minlength=n_vert)
    k = max(1, int(counts.max()))
    slot = np.arange(len(v)) - np.repeat(np.cumsum(counts) - counts, counts)
    idx = np.zeros((n_vert, k), np.int32)
    wt = np.zeros((n_vert, k), np.float32)
    idx[v, slot] = j
    wt[v, slot] = w
    return idx.reshape(-1), wt.reshape(-1), k


def write_usd(asset: RiggedAsset, rotations: np.ndarray, path: Path, *, ascii: bool = False) -> None:
    """Write ``asset`` as a UsdSkel stage to ``path`` (crate, or text when ``ascii`` or ``.usda``).

    rotations: (J, 3, 3) local rotations of the current pose (identity: bind pose).
    """
    from pxr import Gf, Tf, Usd, UsdGeom, UsdSkel, Vt

    sk = asset.skeleton
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdSkel.Root.Define(stage, "/Rig")
    stage.SetDefaultPrim(root.GetPrim())
    skel = UsdSkel.Skeleton.Define(stage, "/Rig/Skeleton")
    skel.CreateJointsAttr(Vt.TokenArray(joint_paths(sk.names, sk.parents)))
    skel.CreateJointNamesAttr(Vt.TokenArray(list(sk.names)))
    # USD matrices are row-vector: the transpose of ours, translation in row 3.
    bind = np.broadcast_to(np.eye(4), (sk.n_joints, 4, 4)).copy()
    bind[:, 3, :3] = sk.joints
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray.FromNumpy(bind))
    rest = np.ascontiguousarray(np.swapaxes(pose_locals(sk, rotations), 1, 2))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray.FromNumpy(rest))
    if len(asset.vertices):
        mesh = UsdGeom.Mesh.Define(stage, "/Rig/Mesh")
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(asset.vertices.astype(np.float32)))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(asset.faces), 3, np.int32)))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(asset.faces.reshape(-1).astype(np.int32)))
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        lo, hi = asset.bbox
        mesh.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*lo.tolist()), Gf.Vec3f(*hi.tolist())]))
        binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
        binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
        binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))
        idx, wt, k = _influences(asset)
        binding.CreateJointIndicesPrimvar(False, k).Set(Vt.IntArray.FromNumpy(idx))
        binding.CreateJointWeightsPrimvar(False, k).Set(Vt.FloatArray.FromNumpy(wt))
    UsdSkel.BindingAPI.Apply(root.GetPrim()).CreateSkeletonRel().SetTargets([skel.GetPath()])
    fmt = "usda" if ascii or path.suffix.lower() == ".usda" else "usdc"
    try:
        ok = stage.GetRootLayer().Export(str(path), args={"format": fmt})
    except Tf.ErrorException as err:  # pxr reports I/O failures as errors, not OSError
        raise OSError(f"pxr could not export the stage: {' '.join(str(err).split())[:200]}") from err
    if not ok:
        raise OSError("pxr could not export the stage")
