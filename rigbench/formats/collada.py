"""COLLADA 1.4/1.5 (``.dae``): skin controllers to a bind-pose ``RiggedAsset``.

Own reader on the standard library's XML parser (docs/record.md). For each
``<instance_controller>`` of the scene whose controller is a ``<skin>``:
joint bind position = translation of inv(INV_BIND_MATRIX) (a skin maps
bind-shape vertices through JointWorld x IBM x BSM, so at bind JointWorld =
inv(IBM)); mesh bind vertices = BIND_SHAPE_MATRIX x v; then ``<unit meter>``
and ``<up_axis>`` (Z_UP -> (x, z, -y), X_UP -> (-y, x, z)). The instance
node's own transform is not applied. Joint names are the joint node's
``name`` (else ``sid``, else ``id``); parents are the nearest joint ancestor
in the node hierarchy. Skins of one skeleton combine; unrelated skeletons
are joined under one root and flagged (``n_trees > 1``), one file one asset.
"""

from __future__ import annotations

import warnings as _warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..errors import CorruptFileError, EmptyAssetError, LoadError, UnsupportedFormatError
from ..skeleton import RiggedAsset, apply_matrix, axis_conversion
from .bones import assemble

__all__ = ["load"]


def load(path: Path, data: bytes, asset_id: str) -> list[RiggedAsset]:
    """The skinned meshes of a COLLADA file as one bind-pose ``RiggedAsset`` (Y up, metres).

    Raises ``UnsupportedFormatError`` (not COLLADA XML), ``CorruptFileError``
    (bad XML, missing or inconsistent sources) or ``EmptyAssetError`` (no
    instanced skin), naming ``path``.
    """
    try:
        # One warnings scope per file, not per number array (``_numbers``):
        # numpy's text parser only warns when it stops at a non-number.
        with _warnings.catch_warnings():
            _warnings.filterwarnings("error", message=_STOPPED, category=DeprecationWarning)
            return [_Dae(data).asset(path, asset_id)]
    except LoadError as err:
        if err.path is None:
            raise type(err)(path, err.reason) from err
        raise


def _numbers(el: ET.Element | None, what: str, dtype) -> np.ndarray:
    if el is None:
        raise CorruptFileError(None, f"missing {what}")
    text = (el.text or "").strip()
    if not text:
        return np.zeros(0, dtype)
    # numpy's text parser is the fast one; it only warns when it stops at
    # something that is not a number, and ``load`` makes that warning an error.
    try:
        return np.fromstring(text, dtype=dtype, sep=" ")
    except (ValueError, DeprecationWarning) as err:
        kind = "integers" if dtype is np.int64 else "numbers"
        raise CorruptFileError(None, f"{what} holds text that is not {kind}") from err


def _floats(el: ET.Element | None, what: str) -> np.ndarray:
    return _numbers(el, what, np.float64)


def _ints(el: ET.Element | None, what: str) -> np.ndarray:
    return _numbers(el, what, np.int64)


_STOPPED = "string or file could not be read to its end"
# Libraries the reader never looks into. Animations are most of a typical
# file's bytes (50-75% of the corpus samples), so they are cut out of the
# text before it is parsed rather than parsed and dropped.
_UNREAD = (b"library_animations", b"library_animation_clips", b"library_effects", b"library_images",
           b"library_materials", b"library_lights", b"library_cameras")


def _without_unread_libraries(data: bytes) -> bytes:
    """``data`` without the unprefixed ``_UNREAD`` library elements.

    A library is cut only when its span is plain: its start tag is not
    self-closing and no comment, CDATA section or other library starts
    before its end tag (so a commented-out tag never cuts real content).
    Anything else is left for the XML parser as it is.
    """
    cuts = []
    for tag in _UNREAD:
        start = data.find(b"<" + tag)
        after = start + 1 + len(tag)
        if start < 0 or data[after:after + 1] not in (b">", b" ", b"\t", b"\r", b"\n"):
            continue
        close = b"</" + tag + b">"
        end = data.find(close, after)
        if end < 0 or data[data.find(b">", after) - 1] == 0x2F:  # no end tag, or <library_x/>
            continue
        if any(data.find(mark, after, end) >= 0 for mark in (b"<library_", b"<!--", b"<![CDATA[")):
            continue
        cuts.append((start, end + len(close)))
    if not cuts:
        return data
    cuts.sort()
    parts, pos = [], 0
    for start, end in cuts:  # the spans never overlap: each holds no other library
        parts.append(data[pos:start])
        pos = end
    parts.append(data[pos:])
    return b"".join(parts)


class _Dae:
    def __init__(self, data: bytes) -> None:
        head = data[:4096].lstrip(b"\xef\xbb\xbf \t\r\n")
        if not head.startswith(b"<") or b"COLLADA" not in data[:4096]:
            raise UnsupportedFormatError(None, "not a COLLADA file (no <COLLADA> element)")
        try:
            root = ET.fromstring(_without_unread_libraries(data))
        except ET.ParseError as err:
            raise CorruptFileError(None, f"bad XML: {err}") from err
        ids = {}
        for el in root.iter():  # one pass: namespaces off the tags, and the id table
            tag = el.tag
            if isinstance(tag, str) and "}" in tag:
                el.tag = tag.rsplit("}", 1)[1]
            key = el.get("id")
            if key:
                ids[key] = el
        if root.tag != "COLLADA":
            raise UnsupportedFormatError(None, f"root element is <{root.tag}>, not <COLLADA>")
        self.root = root
        self.ids = ids
        unit = root.find("asset/unit")
        self.meter = float(unit.get("meter", "1")) if unit is not None else 1.0
        up = (root.findtext("asset/up_axis") or "Y_UP").strip().upper()
        if up not in ("X_UP", "Y_UP", "Z_UP") or not np.isfinite(self.meter) or self.meter <= 0:
            raise CorruptFileError(None, f"bad <asset>: up_axis {up!r}, unit meter {self.meter}")
        self.up, self.convert = up, axis_conversion(up[0], self.meter)

    def ref(self, url: str | None, what: str) -> ET.Element:
        el = self.ids.get((url or "").lstrip("#"))
        if el is None:
            raise CorruptFileError(None, f"{what} {url!r} not found")
        return el

    def source(self, url: str | None, what: str) -> tuple[np.ndarray | list[str], int]:
        """(values, stride) of a ``<source>``: floats, or names for Name/IDREF arrays."""
        src = self.ref(url, what)
        acc = src.find("technique_common/accessor")
        stride = int(acc.get("stride", "1")) if acc is not None else 1
        for tag in ("Name_array", "IDREF_array"):
            arr = src.find(tag)
            if arr is not None:
                return (arr.text or "").split(), stride
        return _floats(src.find("float_array"), f"{what} float_array"), stride

    def scene_nodes(self) -> ET.Element:
        url = self.root.find("scene/instance_visual_scene")
        scenes = self.root.findall("library_visual_scenes/visual_scene")
        if url is not None and url.get("url", "").lstrip("#") in self.ids:
            return self.ids[url.get("url").lstrip("#")]
        if not scenes:
            raise EmptyAssetError(None, "no visual scene")
        return scenes[0]

    def asset(self, path: Path, asset_id: str) -> RiggedAsset:
        scene = self.scene_nodes()
        parent_of: dict[ET.Element, ET.Element | None] = {}
        stack = [(n, None) for n in reversed(scene.findall("node"))]
        while stack:  # document order, so that meshes combine in the file's order
            node, parent = stack.pop()
            parent_of[node] = parent
            kids = node.findall("node") + [k for k in (self.ids.get((i.get("url") or "").lstrip("#"))
                                                       for i in node.findall("instance_node")) if k is not None]
            stack.extend((c, node) for c in reversed(kids) if c not in parent_of)  # a library node is placed once
        instances = [(n, ic) for n in parent_of for ic in n.findall("instance_controller")]
        skins = [(n, ic, self.ref(ic.get("url"), "controller").find("skin")) for n, ic in instances]
        skins = [s for s in skins if s[2] is not None]
        if not skins:
            raise EmptyAssetError(None, "no skin: no instanced <controller><skin> in the scene")
        warnings = [f"up_axis {self.up}, unit {self.meter:g} m"]
        joint_nodes: list = []  # node element, or the joint's name when no node has it
        bind: list[np.ndarray] = []
        where: dict = {}
        verts, faces, wv, wb, ww = [], [], [], [], []
        n_vert = 0
        for _node, ic, skin in skins:
            roots = [self.ids.get((s.text or "").strip().lstrip("#")) for s in ic.findall("skeleton")]
            names, nodes, ibm = self.skin_joints(skin, [r for r in roots if r is not None], parent_of)
            local = np.linalg.inv(ibm)[:, :3, 3]
            slot = []
            for name, jn, pos in zip(names, nodes, local):
                key = jn if jn is not None else name
                if key not in where:
                    where[key] = len(joint_nodes)
                    joint_nodes.append(key)
                    bind.append(apply_matrix(self.convert, pos[None])[0])
                slot.append(where[key])
            bsm = _matrix(skin.find("bind_shape_matrix"))
            v, f = self.mesh(skin.get("source"))
            vi, ji, w = self.weights(skin, len(v), len(names))
            verts.append(apply_matrix(self.convert @ bsm, v))
            faces.append(f + n_vert)
            wv.append(vi + n_vert)
            wb.append(np.asarray(slot, np.int64)[ji] if len(ji) else ji)
            ww.append(w)
            n_vert += len(v)
        node_index = {k: i for i, k in enumerate(joint_nodes)}
        parents = []
        for key in joint_nodes:
            p = parent_of.get(key) if not isinstance(key, str) else None
            while p is not None and p not in node_index:
                p = parent_of.get(p)
            parents.append(node_index[p] if p is not None else -1)
        names = [k if isinstance(k, str) else (k.get("name") or k.get("sid") or k.get("id") or "") for k in joint_nodes]
        warnings.append(f"{len(skins)} skin(s), {len(names)} joints")
        return assemble(path, asset_id, "collada", names=names, parents=parents, positions=np.array(bind),
                        keep=np.ones(len(names), bool), vertices=np.concatenate(verts), faces=np.concatenate(faces),
                        weight_vertex=np.concatenate(wv), weight_bone=np.concatenate(wb), weight=np.concatenate(ww),
                        warnings=warnings)

    def skin_joints(self, skin: ET.Element, roots: list, parent_of: dict):
        """(joint names, joint node elements or None, (J, 4, 4) IBMs) of a ``<skin>``."""
        inputs = {i.get("semantic"): i.get("source") for i in skin.findall("joints/input")}
        names, _ = self.source(inputs.get("JOINT"), "skin JOINT source")
        mats, stride = self.source(inputs.get("INV_BIND_MATRIX"), "skin INV_BIND_MATRIX source")
        if isinstance(names, np.ndarray) or isinstance(mats, list) or stride != 16 or len(mats) % 16:
            raise CorruptFileError(None, "skin joints are not a name array with 4x4 matrices")
        if len(mats) // 16 != len(names):
            raise CorruptFileError(None, f"skin has {len(names)} joints but {len(mats) // 16} inverse bind matrices")
        ibm = mats.reshape(-1, 4, 4)
        det = np.linalg.det(ibm[:, :3, :3])
        if not np.isfinite(ibm).all() or (np.abs(det) < 1e-30).any():
            raise CorruptFileError(None, "skin has a singular or non-finite inverse bind matrix")
        by_sid: dict[str, ET.Element] = {}
        for r in roots:
            for n in r.iter("node"):
                by_sid.setdefault(n.get("sid"), n)
        for n in parent_of:
            by_sid.setdefault(n.get("sid"), n)
        by_id = {n.get("id"): n for n in parent_of}
        by_name = {n.get("name"): n for n in parent_of}
        # Not ``or``: an Element without children is falsy.
        nodes = [next((t[j] for t in (by_sid, by_id, by_name) if t.get(j) is not None), None) for j in names]
        return names, nodes, ibm

    def mesh(self, url: str | None) -> tuple[np.ndarray, np.ndarray]:
        """((V, 3) positions, (F, 3) triangles) of a ``<geometry><mesh>``."""
        src = self.ref(url, "skin source geometry")
        morph = src.find("morph") if src.tag == "controller" else None
        if morph is not None:  # a skinned morph: its base mesh is the bind shape
            src = self.ref(morph.get("source"), "morph source geometry")
        mesh = src.find("mesh")
        if mesh is None:
            raise CorruptFileError(None, f"skin source {url!r} is not a <geometry><mesh> or a morph of one")
        pos_url = next((i.get("source") for i in mesh.findall("vertices/input") if i.get("semantic") == "POSITION"),
                       None)
        pos, stride = self.source(pos_url, "mesh POSITION source")
        if isinstance(pos, list) or stride < 3 or len(pos) % stride:
            raise CorruptFileError(None, "mesh positions are not 3D floats")
        v = pos.reshape(-1, stride)[:, :3]
        corners, counts_all = [], []
        for prim in mesh:
            if prim.tag not in ("triangles", "polylist", "polygons"):
                continue
            inputs = prim.findall("input")
            if not inputs:
                continue
            width = max(int(i.get("offset", "0")) for i in inputs) + 1
            off = next((int(i.get("offset", "0")) for i in inputs if i.get("semantic") == "VERTEX"), None)
            if off is None:
                continue
            chunks = prim.findall("p") if prim.tag == "polygons" else [prim.find("p")]
            for p in chunks:
                if p is None:
                    continue
                idx = _ints(p, f"<{prim.tag}><p>")
                if len(idx) % width:
                    raise CorruptFileError(None, f"<{prim.tag}><p> length {len(idx)} is not a multiple of {width}")
                corner = idx[off::width]
                if prim.tag == "triangles":
                    counts = np.full(len(corner) // 3, 3)
                elif prim.tag == "polylist":
                    counts = _ints(prim.find("vcount"), "<polylist><vcount>")
                else:
                    counts = np.array([len(corner)])
                if int(counts.sum()) != len(corner) or (counts < 0).any():
                    raise CorruptFileError(None, f"<{prim.tag}> polygon counts sum to {int(counts.sum())}, "
                                                 f"not its {len(corner)} corners")
                corners.append(corner)
                counts_all.append(counts)
        # All primitives (one per material, often dozens) triangulated at once.
        f = _fan(np.concatenate(corners), np.concatenate(counts_all)) if corners else np.zeros((0, 3), np.int64)
        if len(f) and (f.min() < 0 or f.max() >= len(v)):
            raise CorruptFileError(None, f"face index out of range [0, {len(v)})")
        return v, f

    def weights(self, skin: ET.Element, n_vert: int, n_joints: int):
        """(vertex, joint slot, weight) triplets of a skin's ``<vertex_weights>``."""
        vw = skin.find("vertex_weights")
        if vw is None:
            raise CorruptFileError(None, "skin has no <vertex_weights>")
        inputs = {i.get("semantic"): i for i in vw.findall("input")}
        if "JOINT" not in inputs or "WEIGHT" not in inputs:
            raise CorruptFileError(None, "<vertex_weights> lacks a JOINT or WEIGHT input")
        width = max(int(i.get("offset", "0")) for i in inputs.values()) + 1
        wvals, _ = self.source(inputs["WEIGHT"].get("source"), "skin WEIGHT source")
        if isinstance(wvals, list):
            raise CorruptFileError(None, "skin WEIGHT source is not floats")
        counts = _ints(vw.find("vcount"), "<vertex_weights><vcount>")
        pairs = _ints(vw.find("v"), "<vertex_weights><v>")
        if len(counts) != n_vert or (counts < 0).any() or len(pairs) != width * int(counts.sum()):
            raise CorruptFileError(None, f"<vertex_weights> has {len(counts)} counts and {len(pairs)} values "
                                         f"for {n_vert} vertices")
        pairs = pairs.reshape(-1, width)
        joint = pairs[:, int(inputs["JOINT"].get("offset", "0"))]
        widx = pairs[:, int(inputs["WEIGHT"].get("offset", "0"))]
        vertex = np.repeat(np.arange(n_vert), counts)
        if len(widx) and (widx.min() < 0 or widx.max() >= len(wvals)):
            raise CorruptFileError(None, "skin weight index out of range")
        if len(joint) and joint.max() >= n_joints:
            raise CorruptFileError(None, f"skin joint index {int(joint.max())} out of range [0, {n_joints})")
        keep = joint >= 0  # -1 is the bind shape itself, not a joint
        return vertex[keep], joint[keep], wvals[widx[keep]]


def _matrix(el: ET.Element | None) -> np.ndarray:
    if el is None:
        return np.eye(4)
    m = _floats(el, "bind_shape_matrix")
    if len(m) != 16 or not np.isfinite(m).all():
        raise CorruptFileError(None, "bind_shape_matrix is not 16 finite numbers")
    return m.reshape(4, 4)


def _fan(corner: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """(F, 3) fan triangulation of polygons given their corner lists."""
    if int(counts.sum()) != len(corner) or (counts < 0).any():
        raise CorruptFileError(None, f"polygon counts sum to {int(counts.sum())}, not {len(corner)} corners")
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    n_tri = np.maximum(counts - 2, 0)
    first = np.repeat(start, n_tri)
    k = np.arange(int(n_tri.sum())) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri)
    return np.stack([corner[first], corner[first + k + 1], corner[first + k + 2]], axis=1)
