"""Tests of rigbench/curation/loaders/fbx_binary.py and fbx_ascii.py.

Real files come from the shared corpus; malformed inputs are built here by a
tiny binary FBX writer (``_binary``) or cut from real files.
"""

from __future__ import annotations

import random
import re
import struct
import time
import zlib

import numpy as np
import pytest

from rigbench.errors import CorruptFileError
from rigbench.formats.fbx.ascii import is_ascii_fbx, parse_ascii
from rigbench.formats.fbx.binary import MAGIC, MAX_DEPTH, is_binary_fbx, parse_binary
from rigbench.formats.fbx.nodes import FbxNode, LazyFbxNode

ANIM = frozenset({"Takes", "AnimationStack", "AnimationLayer", "AnimationCurve",
                  "AnimationCurveNode"})
PAIRS = ["maya_game_sausage_6100", "maya_game_sausage_7500", "maya_slime_7500"]
FOOTER = b"\xf8\x5a\x8c\x6a\xde\xf5\xd9\x7e\xec\xe9\x0c\xe3\x75\x8f\x29\x0b"


# -- a minimal binary FBX writer (version 7400: uint32 record headers) -------

def _prop(p) -> bytes:
    if isinstance(p, bool):
        return b"C" + bytes([p])
    if isinstance(p, int):
        return b"L" + struct.pack("<q", p)
    if isinstance(p, float):
        return b"D" + struct.pack("<d", p)
    if isinstance(p, str):
        raw = p.encode()
        return b"S" + struct.pack("<I", len(raw)) + raw
    if isinstance(p, tuple):  # ("d", values, zlib?, count override)
        code, values, packed, count = p
        raw = np.asarray(values, {"d": "<f8", "i": "<i4"}[code]).tobytes()
        body = zlib.compress(raw) if packed else raw
        n = len(values) if count is None else count
        return code.encode() + struct.pack("<III", n, int(packed), len(body)) + body
    raise TypeError(p)


def _record(at: int, name: str, props=(), children=()) -> bytes:
    """One record starting at file offset ``at``; children are (name, props, children)."""
    blob = b"".join(_prop(p) for p in props)
    head_len = 13 + len(name)
    body = b""
    if children:
        pos = at + head_len + len(blob)
        for child in children:
            rec = _record(pos, *child)
            body += rec
            pos += len(rec)
        body += b"\x00" * 13
    end = at + head_len + len(blob) + len(body)
    return struct.pack("<IIIB", end, len(props), len(blob), len(name)) + name.encode() + blob + body


def _binary(records) -> bytes:
    out = MAGIC + b"\x1a\x00" + struct.pack("<I", 7400)
    for rec in records:
        out += _record(len(out), *rec)
    return out + b"\x00" * 13 + b"\x00" * 120 + FOOTER


def _raises_fast(fn, data, **kw) -> CorruptFileError:
    start = time.perf_counter()
    with pytest.raises(CorruptFileError) as info:
        fn(data, **kw)
    assert time.perf_counter() - start < 1.0
    assert info.value.path is None and info.value.reason
    return info.value


# -- the synthetic files ------------------------------------------------------

def test_binary_writer_round_trip():
    data = _binary([
        ("Objects", (), [("Model", (7, "joint1\x00\x01Model", "LimbNode"), [
            ("Vertices", (("d", [1.0, 2.0, 3.5], True, None),), ()),
            ("Indexes", (("i", [0, -1, 2], False, None),), ()),
            ("Flag", (True, 2.5), ()),
        ])]),
        ("Connections", (), [("C", ("OO", 7, 0), ())]),
    ])
    doc = parse_binary(data)
    assert doc.binary and doc.version == 7400
    model = doc.root.find("Objects").find("Model")
    assert model.props == [7, "Model::joint1", "LimbNode"]
    vertices = model.find("Vertices")
    assert isinstance(vertices, LazyFbxNode)  # compressed: decoded on first read
    assert isinstance(vertices.props[0], np.ndarray)
    np.testing.assert_array_equal(vertices.array(), [1.0, 2.0, 3.5])
    np.testing.assert_array_equal(model.child_array("Indexes", np.int64), [0, -1, 2])
    assert model.find("Flag").props == [True, 2.5]
    assert doc.root.find("Connections").find("C").props == ["OO", 7, 0]


def test_binary_skip_drops_subtrees_and_their_connections():
    data = _binary([
        ("Objects", (), [("Model", (1, "a\x00\x01Model", "Null"), [("P", ("x",), ())]),
                         ("AnimationCurve", (2, "\x00\x01AnimCurve", ""), [("P", ("y",), ())])]),
        ("Connections", (), [("C", ("OO", 1, 0), ()), ("C", ("OP", 2, 1, "d|X"), ())]),
    ])
    doc = parse_binary(data, skip=ANIM)
    assert [c.name for c in doc.root.find("Objects").children] == ["Model"]
    assert [c.props for c in doc.root.find("Connections").children] == [["OO", 1, 0]]
    full = parse_binary(data)
    assert len(full.root.find("Connections").children) == 2


@pytest.mark.parametrize("case", ["bad_zlib", "count_too_big", "count_too_small", "count_zero",
                                  "huge_count"])
def test_binary_bad_arrays_raise(case):
    values = list(np.arange(50.0))
    count = {"count_too_big": 51, "count_too_small": 49, "count_zero": 0,
             "huge_count": 2**31}.get(case)
    data = _binary([("Objects", (), [("Vertices", (("d", values, True, count),), ())])])
    if case == "bad_zlib":
        at = data.index(zlib.compress(np.asarray(values, "<f8").tobytes()))
        data = data[:at + 4] + bytes(20) + data[at + 24:]
    _raises_fast(parse_binary, data, lazy=False)
    node = parse_binary(data).root.find("Objects").find("Vertices")  # lazy: fails on read
    with pytest.raises(CorruptFileError):
        node.array()


def test_binary_raw_array_length_must_match():
    data = _binary([("Objects", (), [("Indexes", (("i", [1, 2, 3], False, 4),), ())])])
    _raises_fast(parse_binary, data)


def test_binary_offset_outside_file_raises():
    data = bytearray(_binary([("Objects", (), [("Model", (1,), [("P", ("x",), ())])])]))
    struct.pack_into("<I", data, 27, len(data) + 1000)  # Objects' endOffset
    assert "outside" in _raises_fast(parse_binary, bytes(data)).reason


def test_binary_nesting_depth_is_capped():
    node = ("Leaf", (1,), ())
    for _ in range(MAX_DEPTH + 5):
        node = ("N", (), [node])
    assert "deeper" in _raises_fast(parse_binary, _binary([node])).reason


def test_binary_bad_magic_and_random_bytes():
    rng = random.Random(1)
    _raises_fast(parse_binary, b"Kaydara FBX Binary")  # a cut header
    _raises_fast(parse_binary, b"PK\x03\x04" + rng.randbytes(200))
    for _ in range(50):
        _raises_fast(parse_binary, MAGIC + b"\x1a\x00" + rng.randbytes(rng.randrange(4, 4000)))
    assert is_binary_fbx(MAGIC[:10]) and not is_binary_fbx(b"; FBX 7.5.0 project file")


# -- ASCII syntax ---------------------------------------------------------------

_ASCII = b"""; FBX 7.5.0 project file
FBXHeaderExtension:  {
\tFBXVersion: 7500
}
Objects:  {
\tModel: 11, "Model::joint1", "LimbNode" {
\t\tShading: Y
\t\tP: "Lcl Translation", "Lcl Translation", "", "A",1,-2.5e-1,3
\t\tName: "say &quot;hi&quot;"
\t}
\tGeometry: 12, "Geometry::", "Mesh" {
\t\tVertices: *6 {
\t\t\ta: 0,1.5,-2,
3e2,4,5
\t\t}
\t\tPolygonVertexIndex: *3 {
\t\t\ta: 0,1,-3
\t\t}
\t\tOld: 1,2,
\t\t  3,4
\t}
}
Connections:  {
\tC: "OO",11,0
}
"""


def test_ascii_syntax():
    doc = parse_ascii(_ASCII)
    assert not doc.binary and doc.version == 7500
    model = doc.root.find("Objects").find("Model")
    assert model.props == [11, "Model::joint1", "LimbNode"]
    assert model.find("Shading").props == ["Y"]
    assert model.find("P").props == ["Lcl Translation", "Lcl Translation", "", "A", 1.0, -0.25, 3.0]
    assert model.find("Name").props == ['say "hi"']
    geometry = doc.root.find("Objects").find("Geometry")
    vertices = geometry.find("Vertices").props[0]
    assert vertices.dtype == np.float64
    np.testing.assert_array_equal(vertices, [0, 1.5, -2, 300, 4, 5])
    indices = geometry.find("PolygonVertexIndex").props[0]
    assert indices.dtype == np.int64
    np.testing.assert_array_equal(indices, [0, 1, -3])
    assert geometry.find("Old").props == [1, 2, 3, 4]  # 6.x style: scalars over lines
    np.testing.assert_array_equal(geometry.child_array("Old"), [1, 2, 3, 4])
    assert doc.root.find("Connections").find("C").props == ["OO", 11, 0]
    assert is_ascii_fbx(_ASCII) and not is_ascii_fbx(MAGIC)


def test_ascii_skip_drops_subtrees_and_their_connections():
    doc = parse_ascii(_ASCII, skip={"Model"})
    assert [c.name for c in doc.root.find("Objects").children] == ["Geometry"]
    assert doc.root.find("Connections").children == []


@pytest.mark.parametrize("text,why", [
    (b"Objects: {\n Model: 1 {\n}\nConnections: {\n}\n", "never closed"),
    (b"Objects: {\n}\n}\nConnections: {\n}\n", "unbalanced"),
    (b"Objects: {\n V: *4 {\n a: 1,2,3\n }\n}\nConnections: {\n}\n", "declares 4"),
    (b"Objects: {\n V: 1 2\n}\nConnections: {\n}\n", "missing comma"),
    (b"Objects: {\n V: 1,,2\n}\nConnections: {\n}\n", "stray comma"),
    (b"Objects: {\n V: 1\x01\n}\nConnections: {\n}\n", "unexpected character"),
    (b"Objects: {\n V: 1.2.3e\n}\nConnections: {\n}\n", "bad number"),
    (b"Objects: {\n}\n", "no Connections"),
    (b"Objects: {\n V: \"unterminated\n}\nConnections: {\n}\n", ""),
])
def test_ascii_malformed_raises(text, why):
    err = _raises_fast(parse_ascii, b"; FBX 7.4.0 project file\n" + text, lazy=False)
    assert why in err.reason


def test_ascii_nesting_depth_is_capped():
    deep = b"N: {\n" * (MAX_DEPTH + 5) + b"}\n" * (MAX_DEPTH + 5)
    assert "deeper" in _raises_fast(parse_ascii, b"; FBX 7.4.0 project file\n" + deep).reason


def test_ascii_random_bytes_raise():
    rng = random.Random(2)
    for _ in range(50):
        _raises_fast(parse_ascii, rng.randbytes(rng.randrange(1, 4000)))
    alphabet = b' \n\t{},:;"*abXY019.-e'
    for _ in range(100):
        junk = bytes(rng.choice(alphabet) for _ in range(rng.randrange(1, 300)))
        _raises_fast(parse_ascii, b"; FBX 7.5.0 project file\n" + junk, lazy=False)


# -- the real corpus ------------------------------------------------------------

def _corpus_files(corpus, encoding: str):
    files = sorted((corpus / "ufbx").glob(f"*_{encoding}.fbx"))
    if encoding == "binary":
        files += sorted((corpus / "quaternius-fbx").glob("*/*.fbx"))
    return files


@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_corpus_parses_with_right_versions(corpus, encoding):
    parse = parse_binary if encoding == "binary" else parse_ascii
    files = _corpus_files(corpus, encoding)
    assert files
    for path in files:
        doc = parse(path.read_bytes(), lazy=False)
        m = re.search(r"_(\d{4})_", path.name)
        assert doc.version == (int(m.group(1)) if m else 7400), path.name
        assert doc.binary == (encoding == "binary")
        top = {c.name for c in doc.root.children}
        assert "FBXHeaderExtension" in top and ("Objects" in top or "Model" in top), path.name


@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_corpus_lazy_and_skip_agree_with_eager(corpus, encoding):
    parse = parse_binary if encoding == "binary" else parse_ascii
    for path in _corpus_files(corpus, encoding)[:12]:
        data = path.read_bytes()
        eager = parse(data, lazy=False)
        _assert_same(_flatten(parse(data).root), _flatten(eager.root))
        if eager.root.find("Objects") is not None:
            _assert_same(_objects(parse(data, skip=ANIM), anim=False), _objects(eager, anim=False))


def _flatten(node: FbxNode, path: str = "") -> dict:
    out = {}
    for k, child in enumerate(node.children):
        key = f"{path}/{child.name}#{k}"
        out[key] = child.props
        out.update(_flatten(child, key))
    return out


def _assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        x, y = a[key], b[key]
        if isinstance(x, list) and any(isinstance(v, np.ndarray) for v in x):
            assert len(x) == len(y), key
            for u, v in zip(x, y, strict=True):
                np.testing.assert_allclose(np.asarray(u, float), np.asarray(v, float),
                                           rtol=1e-6, atol=1e-6, err_msg=key)
        elif isinstance(x, np.ndarray):
            np.testing.assert_allclose(x, y, rtol=1e-6, atol=1e-6, err_msg=key)
        else:
            assert x == y, key


@pytest.mark.parametrize("stem", PAIRS)
def test_ascii_and_binary_trees_agree(corpus, stem):
    ascii_doc = parse_ascii((corpus / "ufbx" / f"{stem}_ascii.fbx").read_bytes())
    binary_doc = parse_binary((corpus / "ufbx" / f"{stem}_binary.fbx").read_bytes())
    assert ascii_doc.version == binary_doc.version == int(stem[-4:])
    a, b = _objects(ascii_doc), _objects(binary_doc)
    _assert_same(a, b)
    assert any("Vertices" in k for k in a) and any("PolygonVertexIndex" in k for k in a)
    assert any(k.startswith("Deformer") for k in a) and a["connections"]


def _objects(doc, anim: bool = True) -> dict:
    """What must agree between encodings: Model/Geometry/Deformer names and
    class, Vertices/PolygonVertexIndex/Indexes/Weights arrays, Connections
    (7.x ids replaced by the position of their object in Objects)."""
    objects = doc.root.find("Objects")
    out: dict = {}
    ids = {0: "root"}
    kept = [obj for obj in objects.children if anim or obj.name not in ANIM]
    for k, obj in enumerate(kept):
        named = obj.props[1:] if obj.props and isinstance(obj.props[0], int) else obj.props
        if obj.props and isinstance(obj.props[0], int):
            ids[obj.props[0]] = k
        if obj.name not in ("Model", "Geometry", "Deformer"):
            continue
        out[f"{obj.name}#{k}"] = list(named)
        for child in obj.children:
            if child.name in ("Vertices", "PolygonVertexIndex", "Indexes", "Weights"):
                out[f"{obj.name}#{k}/{child.name}"] = child.array()
    conns = []
    for c in doc.root.find("Connections").children:
        props = [ids.get(p, p) if isinstance(p, int) else p for p in c.props]
        if anim or not any(isinstance(p, int) and p not in ids for p in c.props):
            conns.append(props)
    out["connections"] = conns
    return out


@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_corpus_truncations_raise_quickly(corpus, encoding):
    parse = parse_binary if encoding == "binary" else parse_ascii
    for path in _corpus_files(corpus, encoding)[:6]:
        data = path.read_bytes()
        # The last cut drops the final "}" (ASCII) / the footer's last byte.
        cuts = [*range(len(data) // 11, len(data) - 8, len(data) // 11), len(data) - 3]
        assert len(cuts) >= 10
        for cut in cuts[:10]:
            _raises_fast(parse, data[:cut], lazy=False)


def test_corpus_node_tree_types(corpus):
    """Every property is one of the documented types."""
    doc = parse_binary((corpus / "ufbx" / "maya_slime_7500_binary.fbx").read_bytes())
    stack: list[FbxNode] = [doc.root]
    while stack:
        node = stack.pop()
        for p in node.props:
            assert isinstance(p, int | float | bool | str | bytes | np.ndarray), type(p)
            if isinstance(p, np.ndarray):
                assert p.ndim == 1 and p.flags.writeable
        stack.extend(node.children)
