"""RigNet exchange format: ``<name>.obj`` + ``<name>_rig.txt``, read and written.

The rig file is whitespace-separated lines (the format of the RigNet,
MagicArticulate and Puppeteer tools)::

    joints <name> <x> <y> <z>
    root <name>
    skin <vertex index> <joint name> <weight> [<joint name> <weight> ...]
    hier <parent name> <child name>

Vertex indices are 0-based and follow the OBJ's vertex order. Positions are
in the OBJ's frame, which these tools treat as Y up; rigbench takes it as
metres. A rigged asset's id is the sha256 of the rig file's bytes followed
by the OBJ's bytes, whichever of the two files was named, so that both name
the same asset.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

import numpy as np

from ..errors import CorruptFileError, EmptyAssetError, InvalidSkeletonError, LoadError
from ..skeleton import RiggedAsset, Skeleton, SkinWeights
from .archive import sibling_bytes

__all__ = ["load", "pair_paths", "parse_obj", "parse_rig", "save_rignet"]

RIG_SUFFIX = "_rig.txt"


def pair_paths(path: Path) -> tuple[Path, Path]:
    """(obj path, rig path) for either member of a RigNet pair."""
    name = path.name
    if name.lower().endswith(RIG_SUFFIX):
        stem = name[: -len(RIG_SUFFIX)]
        return path.with_name(stem + ".obj"), path
    return path, path.with_name(path.stem + RIG_SUFFIX)


def _read(path: Path, what: str) -> bytes:
    try:
        return sibling_bytes(path, path.name)  # a file, or a member of the same archive
    except FileNotFoundError as err:
        raise EmptyAssetError(path, f"no {what} {path.name} next to it") from err
    except OSError as err:
        raise LoadError(path, f"cannot read {what}: {err.strerror or err}") from err


def _text(data: bytes, path: Path) -> str:
    if b"\x00" in data:
        raise CorruptFileError(path, "binary data in a text file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise CorruptFileError(path, f"not UTF-8 text (byte {err.start})") from err


def parse_obj(text: str) -> tuple[np.ndarray, np.ndarray]:
    """Wavefront OBJ text -> (vertices (V, 3) float64, faces (F, 3) int32).

    Polygons are fan-triangulated; ``f`` entries may be ``v``, ``v/t``,
    ``v//n`` or ``v/t/n`` and negative (relative) indices.
    """
    verts: list[list[float]] = []
    tris: list[tuple[int, int, int]] = []
    for lineno, line in enumerate(text.splitlines(), 1):
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            if len(parts) < 4:
                raise ValueError(f"line {lineno}: vertex needs 3 coordinates")
            verts.append([float(x) for x in parts[1:4]])
        elif parts[0] == "f":
            idx = []
            for token in parts[1:]:
                k = int(token.split("/", 1)[0])
                idx.append(k - 1 if k > 0 else len(verts) + k)
            if len(idx) < 3:
                raise ValueError(f"line {lineno}: face needs 3 vertices")
            tris.extend((idx[0], idx[i], idx[i + 1]) for i in range(1, len(idx) - 1))
    vertices = np.asarray(verts, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(tris, dtype=np.int64).reshape(-1, 3)
    if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise ValueError(f"face index out of range: {len(vertices)} vertices")
    return vertices, faces.astype(np.int32)


def parse_rig(text: str, n_vertices: int | None = None) -> tuple[Skeleton, SkinWeights | None, int]:
    """RigNet rig text -> (skeleton, skin or None, number of trees).

    Joints not reached from ``root`` through ``hier`` lines are further
    trees; when there are several they are joined under a synthetic
    ``__root__`` joint at their centroid.
    """
    names: list[str] = []
    pos: list[list[float]] = []
    index: dict[str, int] = {}
    root = None
    hier: list[tuple[str, str, int]] = []
    skin_lines: list[tuple[list[str], int]] = []
    for lineno, line in enumerate(text.splitlines(), 1):
        parts = line.split()
        if not parts:
            continue
        kind = parts[0]
        if kind == "joints":
            if len(parts) != 5:
                raise ValueError(f"line {lineno}: 'joints' needs a name and 3 coordinates")
            if parts[1] in index:
                raise InvalidSkeletonError(None, f"line {lineno}: duplicate joint name {parts[1]!r}")
            index[parts[1]] = len(names)
            names.append(parts[1])
            pos.append([float(x) for x in parts[2:5]])
        elif kind == "root":
            if len(parts) != 2:
                raise ValueError(f"line {lineno}: 'root' needs one name")
            root = parts[1]
        elif kind == "hier":
            if len(parts) != 3:
                raise ValueError(f"line {lineno}: 'hier' needs a parent and a child")
            hier.append((parts[1], parts[2], lineno))
        elif kind == "skin":
            if len(parts) < 2 or len(parts) % 2:
                raise ValueError(f"line {lineno}: 'skin' needs a vertex and (joint, weight) pairs")
            skin_lines.append((parts[1:], lineno))
        else:
            raise ValueError(f"line {lineno}: unknown record {kind!r}")
    if not names:
        raise EmptyAssetError(None, "rig file has no joints")

    def joint(name: str, lineno: int) -> int:
        if name not in index:
            raise ValueError(f"line {lineno}: unknown joint {name!r}")
        return index[name]

    parents = np.full(len(names), -1, dtype=np.int64)
    for parent, child, lineno in hier:
        c = joint(child, lineno)
        if parents[c] >= 0:
            raise InvalidSkeletonError(None, f"line {lineno}: joint {child!r} has two parents")
        parents[c] = joint(parent, lineno)
    if root is not None and parents[joint(root, 0)] >= 0:
        raise InvalidSkeletonError(None, f"root {root!r} has a parent")
    joints = np.asarray(pos, dtype=np.float64)
    n_trees = int((parents < 0).sum())
    if n_trees > 1:
        # The tree under `root` comes first; the others hang off a synthetic
        # root so that the record stays one tree and the asset is flagged.
        parents = np.append(np.where(parents < 0, len(names), parents), -1)
        joints = np.vstack([joints, joints.mean(0)])
        names = [*names, "__root__"]
    skeleton = Skeleton.from_parents(joints, parents, names)
    # from_parents reorders; map source joint indices to final ones.
    final = {n: k for k, n in enumerate(skeleton.names)}
    if not skin_lines:
        return skeleton, None, n_trees
    v, j, w = [], [], []
    for parts, lineno in skin_lines:
        vertex = int(parts[0])
        if vertex < 0 or (n_vertices is not None and vertex >= n_vertices):
            raise ValueError(f"line {lineno}: skin vertex {vertex} out of range")
        for name, weight in zip(parts[1::2], parts[2::2], strict=True):
            joint(name, lineno)
            v.append(vertex)
            j.append(final[name])
            w.append(float(weight))
    return skeleton, SkinWeights(np.asarray(v), np.asarray(j), np.asarray(w)), n_trees


def load(path: Path, data: bytes, asset_id: str) -> list[RiggedAsset]:
    """Load a RigNet pair given either its ``.obj`` or its ``_rig.txt``."""
    obj_path, rig_path = pair_paths(path)
    rig_data = data if path == rig_path else _read(rig_path, "rig file")
    obj_data = data if path == obj_path else None
    warnings = []
    if obj_data is None:
        if obj_path.is_file():
            obj_data = _read(obj_path, "mesh")
        else:
            warnings.append(f"no mesh {obj_path.name} next to the rig: skeleton only")
    vertices = np.zeros((0, 3))
    faces = np.zeros((0, 3), np.int32)
    if obj_data is not None:
        try:
            vertices, faces = parse_obj(_text(obj_data, obj_path))
        except ValueError as err:
            raise CorruptFileError(obj_path, f"bad OBJ: {err}") from err
    try:
        skeleton, skin, n_trees = parse_rig(
            _text(rig_data, rig_path), len(vertices) if obj_data is not None else None
        )
    except ValueError as err:
        raise CorruptFileError(rig_path, f"bad rig file: {err}") from err
    except LoadError as err:
        raise type(err)(rig_path, err.reason) from err
    if obj_data is None:
        skin = None
    if n_trees > 1:
        warnings.append(f"{n_trees} joint trees joined under a synthetic root '__root__'")
    digest = hashlib.sha256(rig_data + (obj_data or b"")).hexdigest()
    return [
        RiggedAsset(
            asset_id=digest,
            source=str(obj_path if obj_data is not None else rig_path),
            format="rignet",
            vertices=vertices,
            faces=faces,
            skeleton=skeleton,
            skin=skin,
            n_trees=n_trees,
            warnings=tuple(warnings),
        )
    ]


_UNSAFE = re.compile(r"\s+")


def _safe_names(names: tuple[str, ...]) -> list[str]:
    """Whitespace-free, unique names: the rig format splits on whitespace and
    refers to joints by name."""
    out: list[str] = []
    seen: set[str] = set()
    for name in names:
        base = _UNSAFE.sub("_", name.strip()) or "joint"
        candidate, k = base, 1
        while candidate in seen:
            candidate, k = f"{base}_{k}", k + 1
        seen.add(candidate)
        out.append(candidate)
    return out


def rig_lines(names: list[str], coords: list[list[str]], root: str, skin: SkinWeights | None,
              bones: np.ndarray, keep: np.ndarray | None = None) -> list[str]:
    """The lines of a rig file, coordinates given as text (so that callers may write ``nan``).

    ``keep`` (J,) bool leaves joints out, with their skin entries and bones.
    """
    keep = np.ones(len(names), bool) if keep is None else keep
    lines = [f"joints {n} {' '.join(xyz)}" for n, xyz, k in zip(names, coords, keep) if k]
    lines.append(f"root {root}")
    if skin is not None and len(skin):
        order = np.lexsort((skin.joint, skin.vertex))
        v, j, w = (a[order] for a in (skin.vertex, skin.joint, skin.weight))
        starts = np.flatnonzero(np.r_[True, v[1:] != v[:-1]])
        for s, e in zip(starts, np.r_[starts[1:], len(v)]):
            pairs = " ".join(f"{names[jj]} {float(ww)!r}" for jj, ww in zip(j[s:e], w[s:e]) if keep[jj])
            if pairs:
                lines.append(f"skin {int(v[s])} {pairs}")
    lines.extend(f"hier {names[p]} {names[c]}" for p, c in bones.tolist() if keep[p] and keep[c])
    return lines


def write_pair(obj_path: Path, rig_path: Path, vertices: np.ndarray, faces: np.ndarray,
               rig: list[str]) -> tuple[Path, Path]:
    """Write the OBJ and the rig file, each under a temporary name then renamed."""
    obj = [f"v {x!r} {y!r} {z!r}" for x, y, z in vertices.tolist()]
    obj.extend(f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces.tolist())
    obj_path.parent.mkdir(parents=True, exist_ok=True)
    for target, body in ((obj_path, obj), (rig_path, rig)):
        tmp = target.with_name(target.name + ".tmp")
        tmp.write_text("\n".join(body) + "\n", encoding="utf-8")
        tmp.replace(target)
    return obj_path, rig_path


def save_rignet(asset: RiggedAsset, path: str | Path) -> tuple[Path, Path]:
    """Write ``asset`` as ``<stem>.obj`` + ``<stem>_rig.txt``; returns both paths.

    ``path`` may name either file. Coordinates are written with 17
    significant digits, so reading back reproduces them exactly; joint names
    with whitespace or repeats are made safe (``a b`` -> ``a_b``, ``a_1``).
    """
    obj_path, rig_path = pair_paths(Path(path))
    sk = asset.skeleton
    names = _safe_names(sk.names)
    coords = [[repr(c) for c in row] for row in sk.joints.tolist()]
    rig = rig_lines(names, coords, names[0], asset.skin, sk.bones)
    return write_pair(obj_path, rig_path, asset.vertices, asset.faces, rig)
