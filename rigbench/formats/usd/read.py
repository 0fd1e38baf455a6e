"""USD loader (``.usd``, ``.usda``, ``.usdc``, ``.usdz``) through ``pxr.UsdSkel``.

Joints are the Skeleton prims' ``bindTransforms`` (``restTransforms``
composed down the joint paths when those are missing) placed in the world by
the Skeleton prim's local-to-world transform: UsdSkel calls bindTransforms
"world space", but it skins in skeleton space and then applies the
skeleton's transform, and the goldens agree. Skinned meshes are the Mesh
skinning targets of every SkelRoot (``UsdSkel.Cache`` bindings), their points
mapped by ``geomBindTransform`` and the same skeleton transform. Stage
``upAxis`` and ``metersPerUnit`` (USD fallback 0.01 when not authored) take
everything to the canonical frame: Y up, metres.

pxr's diagnostics go to a delegate while a file loads so that nothing
reaches the terminal; its warnings become one line of the asset's ``warnings`` and
its errors a ``CorruptFileError`` with pxr's first message as the reason.
"""

from __future__ import annotations

import io
import os
import zipfile
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ...errors import CorruptFileError, EmptyAssetError, NonFiniteError, UnsupportedFormatError
from ...skeleton import RiggedAsset
from .rig import (
    MeshArrays,
    SceneArrays,
    SkelArrays,
    assemble,
    common_ancestor,
    compose_rest,
    fan_triangulate,
    joint_parents,
    sparse_influences,
)
from .source import open_stage

__all__ = ["load"]

_CRATE, _TEXT, _ZIP = b"PXR-USDC", b"#usda", b"PK\x03\x04"
_LAYER_SUFFIXES = (".usd", ".usda", ".usdc")


def load(path: Path, data: bytes, asset_id: str) -> list[RiggedAsset]:
    """Load the stage at ``path`` (``data``: its bytes) as one ``RiggedAsset``."""
    _check_container(path, data)
    from pxr import Tf

    diagnostics: list[str] = []
    try:
        with _quiet_pxr(diagnostics), open_stage(path, data) as stage:
            scene = _read(stage)
    except Tf.ErrorException as err:
        raise CorruptFileError(path, _tf_reason(err, path)) from err
    except RuntimeError as err:  # a pxr binding refusing a malformed value
        raise CorruptFileError(path, f"pxr: {' '.join(str(err).split())[:300]}") from err
    if diagnostics:
        first = " ".join(diagnostics[0].split())[:200]
        scene.warnings.append(f"pxr reported {len(diagnostics)} diagnostic(s), first: {first}")
    return [assemble(path, asset_id, scene)]


def _check_container(path: Path, data: bytes) -> None:
    """Reject content that is not what the suffix says before pxr sees it."""
    suffix = path.suffix.lower()
    head = data[:8]
    if suffix == ".usdz":
        if not data.startswith(_ZIP):
            raise UnsupportedFormatError(path, f"not a usdz (zip) archive: starts with {head!r}")
        try:
            entries = zipfile.ZipFile(io.BytesIO(data)).infolist()
        except (zipfile.BadZipFile, ValueError, OSError) as err:
            raise CorruptFileError(path, f"unreadable usdz archive (truncated?): {err}") from err
        if not entries:
            raise CorruptFileError(path, "usdz archive is empty")
        first = entries[0]
        if not first.filename.lower().endswith(_LAYER_SUFFIXES):
            raise CorruptFileError(path, f"usdz's first entry {first.filename!r} is not a USD layer")
        if first.compress_type != zipfile.ZIP_STORED:
            raise CorruptFileError(path, f"usdz entry {first.filename!r} is compressed (usdz requires stored entries)")
    elif suffix == ".usdc" and not data.startswith(_CRATE):
        raise UnsupportedFormatError(path, f"not a USD crate file: starts with {head!r}, expected {_CRATE!r}")
    elif suffix == ".usda" and not data.startswith(_TEXT):
        raise UnsupportedFormatError(path, f"not a USD text file: starts with {head!r}, expected {_TEXT!r}")
    elif suffix == ".usd" and not data.startswith((_CRATE, _TEXT)):
        raise UnsupportedFormatError(path, f"not a USD layer: starts with {head!r}, expected {_CRATE!r} or {_TEXT!r}")
    if data.startswith(_TEXT):
        try:
            data.decode("utf-8")
        except UnicodeDecodeError as err:
            raise CorruptFileError(path, f"USD text is not valid UTF-8 (byte {err.start})") from None


@contextmanager
def _quiet_pxr(sink: list[str]) -> Iterator[None]:
    """Keep pxr's warnings and status messages off stderr; collect their text in ``sink``.

    While any diagnostic delegate is registered pxr prints nothing itself,
    from any thread (the crate reader warns from worker threads, which a
    per-thread ``Tf.DiagnosticTrap`` would miss). Errors still surface as
    ``Tf.ErrorException`` from the call that posted them.
    """
    from pxr import UsdUtils

    delegate = UsdUtils.CoalescingDiagnosticDelegate()
    try:
        yield
    finally:
        sink.extend(_text(d) for d in delegate.TakeUncoalescedDiagnostics())
        del delegate  # unregisters it


def _text(diagnostic) -> str:
    """A pxr diagnostic's message; some quote a damaged file's bytes, which are not UTF-8."""
    try:
        return str(getattr(diagnostic, "commentary", diagnostic))
    except UnicodeDecodeError:
        function = str(getattr(diagnostic, "sourceFunction", "")).rpartition("::")[2]
        return f"{function or 'pxr'}: message on bytes that are not UTF-8"


def _tf_reason(err: Exception, path: Path) -> str:
    """pxr's first error message, on one line, with the file's path shortened to its name."""
    # err.args are Tf.Error objects: first the cause, then "Failed to open layer".
    text = _text(err.args[0]) if err.args else type(err).__name__
    text = " ".join(text.replace(os.path.abspath(path), path.name).split())
    return f"pxr: {text[:300]}"


def _time(attr):  # -> Usd.TimeCode
    """Default time, or the earliest sample for an attribute that only has samples."""
    from pxr import Usd

    if attr and attr.GetNumTimeSamples() and attr.Get(Usd.TimeCode.Default()) is None:
        return Usd.TimeCode.EarliestTime()
    return Usd.TimeCode.Default()


def _value(attr):
    return attr.Get(_time(attr)) if attr else None


def _local_to_world(prim) -> np.ndarray:
    """(4, 4) row-vector local-to-world matrix of ``prim`` at bind time.

    Default time, unless a transform op above it is only time-sampled (then
    the default would silently drop it): the earliest sample then.
    """
    from pxr import Usd, UsdGeom

    time = Usd.TimeCode.Default()
    p = prim
    while p and not p.IsPseudoRoot():
        ops = UsdGeom.Xformable(p).GetOrderedXformOps() if p.IsA(UsdGeom.Xformable) else []
        if any(_time(op.GetAttr()) != time for op in ops):
            time = Usd.TimeCode.EarliestTime()
            break
        p = p.GetParent()
    return np.asarray(UsdGeom.XformCache(time).GetLocalToWorldTransform(prim), dtype=np.float64)


def _matrices(attr) -> np.ndarray | None:
    value = _value(attr)
    return None if value is None else np.asarray(value, dtype=np.float64).reshape(-1, 4, 4)


def _meters_per_unit(stage, warnings: list[str]) -> float:
    """The stage's metersPerUnit; also when a writer authored it as float, not double
    (``UsdGeom.GetStageMetersPerUnit`` raises a type mismatch then): read from the layer."""
    from pxr import Tf, UsdGeom

    try:
        return float(UsdGeom.GetStageMetersPerUnit(stage))
    except Tf.ErrorException:
        value = stage.GetRootLayer().pseudoRoot.GetInfo("metersPerUnit")
        try:
            mpu = float(value)
        except (TypeError, ValueError) as err:
            raise CorruptFileError(None, f"metersPerUnit is {value!r}, not a number") from err
        warnings.append(f"metersPerUnit authored as {type(value).__name__} ({mpu:g}), not double: read from the layer")
        return mpu


def _read(stage) -> SceneArrays:
    """Pull the skeletons and skinned meshes of an open ``Usd.Stage`` out as arrays."""
    from pxr import Usd, UsdGeom, UsdSkel

    warnings: list[str] = []
    up = str(UsdGeom.GetStageUpAxis(stage))
    if not stage.HasAuthoredMetadata(UsdGeom.Tokens.upAxis):
        warnings.append(f"upAxis not authored: USD fallback {up} used")
    elif up == "Z":
        warnings.append("stage is Z-up: turned to Y-up")
    mpu = _meters_per_unit(stage, warnings)
    if not UsdGeom.StageHasAuthoredMetersPerUnit(stage):
        warnings.append(f"metersPerUnit not authored: USD fallback {mpu:g} (centimetres) used")
    if not np.isfinite(mpu) or mpu <= 0:
        raise CorruptFileError(None, f"metersPerUnit is {mpu}, must be a positive number")

    predicate = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
    skel_prims, root_prims, n_meshes = [], [], 0
    for prim in stage.Traverse(predicate):
        if prim.IsA(UsdSkel.Skeleton):
            skel_prims.append(prim)
        elif prim.IsA(UsdSkel.Root):
            root_prims.append(prim)
        n_meshes += prim.IsA(UsdGeom.Mesh)
    if not skel_prims:
        raise EmptyAssetError(None, f"no UsdSkel Skeleton prim in the stage ({n_meshes} meshes)")
    skels = {}
    for prim in skel_prims:
        skel = _read_skeleton(prim, warnings)
        if skel is not None:
            skels[skel.path] = skel
    if not skels:
        raise EmptyAssetError(None, f"{len(skel_prims)} Skeleton prim(s), none with joints")

    meshes: dict[str, MeshArrays] = {}
    other: Counter[str] = Counter()
    cache = UsdSkel.Cache()
    for prim in root_prims:
        root = UsdSkel.Root(prim)
        cache.Populate(root, predicate)
        for binding in cache.ComputeSkelBindings(root, predicate):
            skel = skels.get(str(binding.GetSkeleton().GetPrim().GetPath()))
            for query in binding.GetSkinningTargets():
                target = query.GetPrim()
                key = str(target.GetPath())
                if key in meshes:
                    continue  # nested SkelRoots report a target twice
                if not target.IsA(UsdGeom.Mesh):
                    other[str(target.GetTypeName())] += 1
                elif skel is None:
                    warnings.append(f"mesh <{key}> is bound to a skeleton that was not loaded: left out")
                else:
                    mesh = _read_mesh(query, skel, _local_to_world(stage.GetPrimAtPath(skel.path)), warnings)
                    if mesh is not None:
                        meshes[key] = mesh
    if other:
        kinds = ", ".join(f"{n} {t}" for t, n in sorted(other.items()))
        warnings.append(f"left out skinned non-mesh prims ({kinds})")
    if n_meshes > len(meshes):
        warnings.append(f"left out {n_meshes - len(meshes)} unskinned mesh(es)")

    # Several bone trees are joined under the prims' common ancestor: the
    # Skeleton prim itself when its own joints form several trees.
    anchor_path = common_ancestor(list(skels))
    if anchor_path == "/":
        anchor_name, anchor = "__root__", np.zeros(3)
    else:
        anchor_name = anchor_path.rpartition("/")[2]
        anchor = _local_to_world(stage.GetPrimAtPath(anchor_path))[3, :3]
    return SceneArrays(up, mpu, list(skels.values()), list(meshes.values()), anchor_name, anchor, warnings)


def _read_skeleton(prim, warnings: list[str]) -> SkelArrays | None:
    from pxr import UsdSkel

    skel = UsdSkel.Skeleton(prim)
    where = f"skeleton <{prim.GetPath()}>"
    tokens = _value(skel.GetJointsAttr())
    names = [str(t) for t in tokens] if tokens is not None else []
    if not names:
        warnings.append(f"{where} has no joints: skipped")
        return None
    parents, ordered = joint_parents(names, where)
    if not ordered:
        warnings.append(f"{where}: joints not ordered parents-first (UsdSkel rejects that): reordered")
    bind = _matrices(skel.GetBindTransformsAttr())
    if bind is not None and len(bind) == len(names):
        skel_space = bind
    else:
        rest = _matrices(skel.GetRestTransformsAttr())
        have = "no" if bind is None else f"{len(bind)}"
        if rest is None or len(rest) != len(names):
            raise CorruptFileError(
                None,
                f"{where}: {len(names)} joints but {have} bindTransforms and "
                f"{'no' if rest is None else len(rest)} restTransforms",
            )
        warnings.append(
            f"{where}: {have} bindTransforms for {len(names)} joints: bind pose from restTransforms "
            "(may be the current pose, as Blender writes it)"
        )
        skel_space = compose_rest(rest, parents)
    world = skel_space @ _local_to_world(prim)
    if not np.isfinite(world).all():
        raise NonFiniteError(None, f"{where}: bind transforms have non-finite values")
    return SkelArrays(str(prim.GetPath()), names, parents, world)


def _read_mesh(query, skel: SkelArrays, skel_to_world: np.ndarray, warnings: list[str]) -> MeshArrays | None:
    """The bind-pose mesh of one skinning target (a UsdGeom.Mesh) of ``skel``."""
    from pxr import UsdGeom

    prim = query.GetPrim()
    where = f"mesh <{prim.GetPath()}>"
    mesh = UsdGeom.Mesh(prim)
    points = _value(mesh.GetPointsAttr())
    if points is None or len(points) == 0:
        warnings.append(f"{where} has no points: left out")
        return None
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not np.isfinite(points).all():
        raise NonFiniteError(None, f"{where} has non-finite points")
    counts = _value(mesh.GetFaceVertexCountsAttr())
    indices = _value(mesh.GetFaceVertexIndicesAttr())
    faces, n_small = fan_triangulate(
        np.asarray(counts if counts is not None else [], dtype=np.int64),
        np.asarray(indices if indices is not None else [], dtype=np.int64),
        len(points),
        where,
    )
    if n_small:
        warnings.append(f"{where}: dropped {n_small} face(s) with fewer than 3 vertices")

    bind_attr = query.GetGeomBindTransformAttr()
    geom_bind = _value(bind_attr)
    geom_bind = np.eye(4) if geom_bind is None else np.asarray(geom_bind, dtype=np.float64)
    to_world = geom_bind @ skel_to_world
    if not np.isfinite(to_world).all():
        raise NonFiniteError(None, f"{where}: geomBindTransform has non-finite values")
    world = points @ to_world[:3, :3] + to_world[3, :3]  # row vectors: only affine matrices bind

    # Influence indices point into the prim's own joint order (skel:joints)
    # when it has one, else into the skeleton's.
    order = query.GetJointOrder()
    if order is None:
        joint_map = np.arange(len(skel.names))
    else:
        lookup = {n: k for k, n in enumerate(skel.names)}
        joint_map = np.array([lookup.get(str(n), -1) for n in order], dtype=np.int64)
    interpolation = str(query.GetInterpolation())
    if interpolation not in ("vertex", "constant"):
        raise CorruptFileError(None, f"{where}: skin primvars have interpolation {interpolation!r}")
    joint_indices = _primvar(query.GetJointIndicesPrimvar(), np.integer, where)
    joint_weights = _primvar(query.GetJointWeightsPrimvar(), np.floating, where)
    vertex, joint, weight, n_unknown = sparse_influences(
        joint_indices, joint_weights, int(query.GetNumInfluencesPerComponent()),
        interpolation == "constant", len(points), joint_map, where,
    )
    if n_unknown:
        warnings.append(f"{where}: dropped {n_unknown} influence(s) of joints not in <{skel.path}>")
    if interpolation == "constant":
        # UsdSkel's rigid deformation: the whole prim follows its joint(s).
        warnings.append(f"rigid_parts: {where} is bound rigidly (constant skel:jointIndices)")
    return MeshArrays(str(prim.GetPath()), skel.path, world, faces, vertex, joint, weight)


def _primvar(primvar, kind: type, where: str) -> np.ndarray:
    """Flat values of a skin primvar (indexed primvars expanded) as a 1-D array of ``kind``.

    Read through the attribute rather than ``ComputeFlattened``, which
    crashes the interpreter on some damaged crate values.
    """
    if not primvar:
        return np.zeros(0)
    attr = primvar.GetAttr()
    value = attr.Get(_time(attr))
    if value is None:
        return np.zeros(0)
    array = np.asarray(value)
    if array.ndim != 1 or not np.issubdtype(array.dtype, kind):
        raise CorruptFileError(None, f"{where}: {attr.GetName()} holds {attr.GetTypeName()}, not a number array")
    if primvar.IsIndexed():
        indices = np.asarray(primvar.GetIndices(_time(attr)), dtype=np.int64)
        if len(indices) and (indices.min() < 0 or indices.max() >= len(array)):
            raise CorruptFileError(None, f"{where}: {attr.GetName()} indices out of range [0, {len(array)})")
        array = array[indices]
    return array
