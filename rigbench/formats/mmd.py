"""MikuMikuDance models (``.pmx`` 2.0/2.1, ``.pmd``): vertices, faces, weights and bones.

Read from the public PMX 2.0/2.1 and PMD layouts (docs/record.md). MMD is
left-handed, Y up, 1 unit = 0.08 m: ``(x, y, z) -> (0.08x, 0.08y, -0.08z)``,
and triangle winding is reversed with the handedness. Weights: BDEF1/2/4 as
stored, SDEF as its BDEF2 part, QDEF as its BDEF4 part (their linear
weights). Every bone becomes a joint (names as stored: Japanese, decoded
by the header's encoding); IK targets and control bones that skin nothing
are left to curation's control-bone pruning, as for other formats.
Bones named after MMD's standard skeleton (センター, 上半身, 左腕, 左ひじ, 左親指０,
左足ＩＫ, ...) are the model's own humanoid map: ``mmd_hints`` puts them in
``RiggedAsset.label_hints`` (source "mmd standard"), as the glTF reader does
with a VRM humanoid map.
"""

from __future__ import annotations

import csv
import dataclasses
import struct
import unicodedata
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import CorruptFileError, EmptyAssetError, LoadError, UnsupportedFeatureError, UnsupportedFormatError
from ..resources import manifest_path, taxonomy
from ..skeleton import RiggedAsset
from .bones import assemble

__all__ = ["load"]

UNIT = 0.08  # metres per MMD unit
_FLIP = np.array([UNIT, UNIT, -UNIT])
_SINT = {1: "i1", 2: "<i2", 4: "<i4"}  # bone/texture/material indices (-1: none)
_UINT = {1: "u1", 2: "<u2", 4: "<i4"}  # vertex indices
# PMX weight deform type -> (bone indices, stored weights, extra floats after them).
_DEFORM = {0: (1, 0, 0), 1: (2, 1, 0), 2: (4, 4, 0), 3: (2, 1, 9), 4: (4, 4, 0)}
_KIND_NAMES = {0: "BDEF1", 1: "BDEF2", 2: "BDEF4", 3: "SDEF", 4: "QDEF"}


def load(path: Path, data: bytes, asset_id: str) -> list[RiggedAsset]:
    """The one model in a PMX/PMD file as a bind-pose ``RiggedAsset`` (Y up, metres).

    Raises ``UnsupportedFormatError`` (not PMX/PMD), ``UnsupportedFeatureError``
    (a PMX version other than 2.0/2.1), ``CorruptFileError`` (truncated or
    inconsistent) or ``EmptyAssetError`` (no vertices or no bones), naming ``path``.
    """
    try:
        if data.startswith(b"PMX "):
            parsed = _Pmx(data).read()
        elif data.startswith(b"Pmd"):
            parsed = _read_pmd(data)
        else:
            raise UnsupportedFormatError(None, "not an MMD model (no 'PMX ' or 'Pmd' signature)")
        return [_asset(path, asset_id, *parsed)]
    except LoadError as err:
        if err.path is None:
            raise type(err)(path, err.reason) from err
        raise
    except struct.error as err:
        raise CorruptFileError(path, f"truncated MMD file ({err})") from err


def _asset(path: Path, asset_id: str, names: list[str], parents: np.ndarray, bone_pos: np.ndarray,
           verts: np.ndarray, faces: np.ndarray, wv: np.ndarray, wb: np.ndarray, ww: np.ndarray,
           warnings: list[str]) -> RiggedAsset:
    if not names:
        raise EmptyAssetError(None, "no bones")
    if not len(verts):
        raise EmptyAssetError(None, f"no vertices: a bone-only model ({len(names)} bones)")
    if len(faces) and (faces.min() < 0 or faces.max() >= len(verts)):
        raise CorruptFileError(None, f"face index out of range [0, {len(verts)})")
    bad = (ww > 0) & ((wb < 0) | (wb >= len(names)))
    if bad.any():
        raise CorruptFileError(None, f"vertex weight on bone {int(wb[bad][0])}, out of range [0, {len(names)})")
    parents = np.where((parents >= 0) & (parents < len(names)), parents, -1)
    asset = assemble(
        path, asset_id, "mmd", names=names, parents=parents.tolist(), positions=bone_pos * _FLIP,
        keep=np.ones(len(names), bool), vertices=verts * _FLIP, faces=faces[:, ::-1],
        weight_vertex=wv, weight_bone=wb, weight=ww, warnings=warnings,
    )
    hints = mmd_hints(asset.skeleton.names)
    return dataclasses.replace(asset, label_hints=hints) if hints else asset


_STANDARD_SOURCE = "mmd standard"


@lru_cache(maxsize=1)
def _standard_bones() -> dict[str, str]:
    """NFKC bone name -> humanoid class for MMD's standard skeleton: the rows of
    ``manifests/aliases/mmd.csv`` whose class is a main-body class (センター, 上半身, 左腕,
    左ひじ, 左親指１, ...) plus the standard IK bones (左足ＩＫ). Hair, skirt, sleeve and
    ribbon rows are naming habits, not the standard skeleton: names decide those."""
    main = {c for c, g in taxonomy()["humanoid"]["classes"].items() if g == "main"}
    out: dict[str, str] = {}
    with (manifest_path("aliases") / "mmd.csv").open(encoding="utf-8", newline="") as f:
        for row in csv.DictReader(f):
            name = unicodedata.normalize("NFKC", row["name"])
            if row["class"] in main or name.endswith("IK"):
                out[name] = row["class"]
    return out


def mmd_hints(names) -> tuple[tuple[str, str, str], ...]:
    """(joint name, class, "mmd standard") for each joint named with an MMD standard bone
    name (full- and half-width forms alike): the model's own humanoid map, as
    ``RiggedAsset.label_hints`` carries it."""
    table = _standard_bones()
    out = []
    for name in names:
        cls = table.get(unicodedata.normalize("NFKC", name).strip())
        if cls is not None:
            out.append((name, cls, _STANDARD_SOURCE))
    return tuple(out)


class _Pmx:
    """Sequential PMX reader over the file bytes."""

    def __init__(self, data: bytes) -> None:
        self.data, self.at = data, 0

    def take(self, n: int) -> bytes:
        if n < 0 or self.at + n > len(self.data):
            raise CorruptFileError(None, f"truncated PMX file: {n} bytes wanted at offset {self.at}")
        out = self.data[self.at:self.at + n]
        self.at += n
        return out

    def unpack(self, fmt: str):
        out = struct.unpack_from(fmt, self.data, self.at)
        self.at += struct.calcsize(fmt)
        return out

    def count(self, what: str) -> int:
        (n,) = self.unpack("<i")
        if n < 0 or n > len(self.data):
            raise CorruptFileError(None, f"bad {what} count {n}")
        return n

    def text(self) -> str:
        (n,) = self.unpack("<i")
        return self.take(n).decode(self.encoding, errors="replace")

    def array(self, dtype, n: int) -> np.ndarray:
        dt = np.dtype(dtype)
        return np.frombuffer(self.take(dt.itemsize * n), dt)

    def read(self):
        self.take(4)
        (version,) = self.unpack("<f")
        if round(version, 1) not in (2.0, 2.1):
            raise UnsupportedFeatureError(None, f"PMX version {version:g} (2.0 and 2.1 are read)")
        (n_globals,) = self.unpack("<B")
        g = self.take(n_globals)
        if n_globals < 8 or g[0] > 1 or g[1] > 4 or any(s not in (1, 2, 4) for s in g[2:8]):
            raise CorruptFileError(None, f"bad PMX globals {list(g)}")
        self.encoding = "utf-16-le" if g[0] == 0 else "utf-8"
        n_uv4, self.vsize, self.tsize, self.msize, self.bsize = g[1], g[2], g[3], g[4], g[5]
        for _ in range(4):
            self.text()  # model name and comment, local and universal
        verts, wv, wb, ww, types = self._vertices(n_uv4)
        n_idx = self.count("face index")
        if n_idx % 3:
            raise CorruptFileError(None, f"{n_idx} face indices is not a multiple of 3")
        faces = self.array(_UINT[self.vsize], n_idx).astype(np.int64).reshape(-1, 3)
        for _ in range(self.count("texture")):
            self.text()
        for _ in range(self.count("material")):
            self._skip_material()
        names, parents, pos = self._bones()
        kinds = ", ".join(f"{_KIND_NAMES[t]} {n}" for t, n in sorted(types.items()))
        warnings = [f"PMX {version:.1f} ({self.encoding}); vertex weights: {kinds or 'none'}"]
        return names, parents, pos, verts, faces, wv, wb, ww, warnings

    def _vertices(self, n_uv4: int):
        n = self.count("vertex")
        fixed = 32 + 16 * n_uv4  # position, normal, uv, additional vec4s
        bs = self.bsize
        step = [-1] * 256  # weight type byte -> the vertex record's whole size
        for t, (bi, nw, extra) in _DEFORM.items():
            step[t] = fixed + 1 + bi * bs + 4 * (nw + extra) + 4
        data, at, end = self.data, self.at, len(self.data)
        # The weight block's size depends on its type byte: one pass finds
        # every vertex's offset, then numpy gathers each type at once.
        starts, kinds = [], []
        add_start, add_kind = starts.append, kinds.append
        for k in range(n):
            t = data[at + fixed] if at + fixed < end else 255
            size = step[t]
            if size < 0:
                raise CorruptFileError(None, f"vertex {k}: weight type {t} (0-4 are defined) or truncated")
            add_start(at)
            add_kind(t)
            at += size
        if at > end:
            raise CorruptFileError(None, "truncated PMX file inside the vertex list")
        self.at = at
        starts, kinds = np.array(starts, np.int64), np.array(kinds, np.int64)
        pos = _gather(data, starts, "<f4", 3).astype(np.float64)
        wv, wb, ww = [], [], []
        types = {}
        for t, (bi, nw, _) in _DEFORM.items():
            sel = np.flatnonzero(kinds == t)
            if not len(sel):
                continue
            types[t] = len(sel)
            base = starts[sel] + fixed + 1
            idx = _gather(data, base, _SINT[bs], bi).astype(np.int64)
            if t == 0:
                w = np.ones((len(sel), 1))
            else:
                w = _gather(data, base + bi * bs, "<f4", nw).astype(np.float64)
            if t in (1, 3):  # BDEF2 and SDEF store the first bone's weight only
                w = np.concatenate([w, 1.0 - w], axis=1)
            wv.append(np.repeat(sel, bi))
            wb.append(idx.ravel())
            ww.append(w.ravel())
        if not wv:
            return pos, np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0), types
        return pos, np.concatenate(wv), np.concatenate(wb), np.concatenate(ww), types

    def _skip_material(self) -> None:
        self.text()
        self.text()
        self.take(16 + 12 + 4 + 12 + 1 + 16 + 4 + 2 * self.tsize + 1)
        (toon_ref,) = self.unpack("<B")
        self.take(self.tsize if toon_ref == 0 else 1)
        self.text()
        self.take(4)

    def _bones(self):
        n = self.count("bone")
        names, parents, pos = [], np.empty(n, np.int64), np.empty((n, 3))
        b, sint = self.bsize, _SINT[self.bsize]
        for k in range(n):
            names.append(self.text())
            self.text()
            pos[k] = self.unpack("<3f")
            parents[k] = int(np.frombuffer(self.take(b), sint)[0])
            (_layer, flags) = self.unpack("<iH")
            self.take(b if flags & 0x0001 else 12)  # tail: a bone index or an offset
            if flags & 0x0300:
                self.take(b + 4)  # inherited rotation/translation: parent and influence
            if flags & 0x0400:
                self.take(12)  # fixed axis
            if flags & 0x0800:
                self.take(24)  # local X and Z axes
            if flags & 0x2000:
                self.take(4)  # external parent key
            if flags & 0x0020:  # IK: target, loops, limit angle, links
                self.take(b + 8)
                for _ in range(self.count("IK link")):
                    self.take(b)
                    (limited,) = self.unpack("<B")
                    if limited:
                        self.take(24)
        return names, parents, pos


def _gather(data: bytes, starts: np.ndarray, dtype: str, count: int) -> np.ndarray:
    """(N, count) values of ``dtype`` read at byte offsets ``starts`` (any alignment)."""
    dt = np.dtype(dtype)
    w = dt.itemsize
    out = np.empty((len(starts), count), dt)
    # One view of the bytes per alignment, so that each read is a plain index.
    for a in range(w):
        sel = np.flatnonzero(starts % w == a)
        if len(sel):
            view = np.frombuffer(data, dt, (len(data) - a) // w, a)
            out[sel] = view[((starts[sel] - a) // w)[:, None] + np.arange(count)]
    return out


def _read_pmd(data: bytes):
    at = 3 + 4 + 20 + 256  # signature, version, model name, comment
    (n,) = struct.unpack_from("<I", data, at)
    at += 4
    vdt = np.dtype([("pos", "<f4", 3), ("normal", "<f4", 3), ("uv", "<f4", 2), ("bone", "<u2", 2),
                    ("weight", "u1"), ("edge", "u1")])
    if at + n * vdt.itemsize > len(data):
        raise CorruptFileError(None, f"truncated PMD file: {n} vertices do not fit")
    v = np.frombuffer(data, vdt, n, at)
    at += n * vdt.itemsize
    (n_idx,) = struct.unpack_from("<I", data, at)
    at += 4
    if n_idx % 3 or at + 2 * n_idx > len(data):
        raise CorruptFileError(None, f"bad PMD face index count {n_idx}")
    faces = np.frombuffer(data, "<u2", n_idx, at).astype(np.int64).reshape(-1, 3)
    at += 2 * n_idx
    (n_mat,) = struct.unpack_from("<I", data, at)
    at += 4 + 70 * n_mat
    (n_bones,) = struct.unpack_from("<H", data, at)
    at += 2
    bdt = np.dtype([("name", "S20"), ("parent", "<u2"), ("tail", "<u2"), ("type", "u1"), ("ik", "<u2"),
                    ("pos", "<f4", 3)])
    if at + n_bones * bdt.itemsize > len(data):
        raise CorruptFileError(None, f"truncated PMD file: {n_bones} bones do not fit")
    bones = np.frombuffer(data, bdt, n_bones, at)
    names = [raw.split(b"\0", 1)[0].decode("shift_jis", errors="replace") for raw in bones["name"].tolist()]
    parents = np.where(bones["parent"] == 0xFFFF, -1, bones["parent"]).astype(np.int64)
    w0 = np.minimum(v["weight"], 100).astype(np.float64) / 100.0
    wv = np.repeat(np.arange(n), 2)
    wb = v["bone"].astype(np.int64).ravel()
    ww = np.stack([w0, 1.0 - w0], axis=1).ravel()
    return (names, parents, bones["pos"].astype(np.float64), v["pos"].astype(np.float64), faces, wv, wb, ww,
            ["PMD 1.0 (shift_jis)"])
