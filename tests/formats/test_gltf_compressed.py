"""Compressed glTF (Draco, meshopt, KHR_mesh_quantization) loads as its uncompressed original.

The compressed files are written here from a corpus GLB with the decoders'
own Python encoders (DracoPy, meshopt), so the test needs no outside tool;
gltf-transform's output is checked too where it is installed.
"""

from __future__ import annotations

import json
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

import rigbench
from rigbench.errors import CorruptFileError
from rigbench.formats.gltf.container import parse

DracoPy = pytest.importorskip("DracoPy")
meshopt = pytest.importorskip("meshopt")

ORIGINAL = "khronos/CesiumMan.glb"
_CTYPE = {"i1": 5120, "u1": 5121, "i2": 5122, "u2": 5123, "u4": 5125, "f4": 5126}
_TYPE = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}


class Rebuilt:
    """A glTF JSON with every accessor in a bufferView of its own (so each can be compressed alone)."""

    def __init__(self, path: Path) -> None:
        doc = parse(path, path.read_bytes())
        self.json = json.loads(json.dumps(doc.json))
        self.bin = bytearray()
        self.json["bufferViews"] = []
        for k, acc in enumerate(self.json["accessors"]):
            a = doc.accessor(k)
            a = a.transpose(0, 2, 1).reshape(len(a), -1) if a.ndim == 3 else a
            acc.pop("sparse", None)
            acc.pop("byteOffset", None)
            if acc.get("normalized"):  # store what the reader returned, as floats
                acc.pop("normalized")
                acc["componentType"] = 5126
            acc["bufferView"] = self.view(np.ascontiguousarray(a).astype(self.dtype(acc)).tobytes())
        for img in self.json.get("images", []):
            img.pop("bufferView", None)
            img["uri"] = "missing.png"  # textures are not read

    @staticmethod
    def dtype(acc: dict) -> np.dtype:
        return np.dtype({v: k for k, v in _CTYPE.items()}[acc["componentType"]]).newbyteorder("<")

    def view(self, raw: bytes, **extra) -> int:
        self.bin.extend(b"\0" * (-len(self.bin) % 4))
        self.json["bufferViews"].append({"buffer": 0, "byteOffset": len(self.bin), "byteLength": len(raw), **extra})
        self.bin.extend(raw)
        return len(self.json["bufferViews"]) - 1

    def add_accessor(self, array: np.ndarray, **extra) -> int:
        array = np.asarray(array)
        acc = {"bufferView": self.view(array.tobytes()), "componentType": _CTYPE[array.dtype.str[1:]],
               "count": len(array), "type": _TYPE[array.reshape(len(array), -1).shape[1]], **extra}
        self.json["accessors"].append(acc)
        return len(self.json["accessors"]) - 1

    def write(self, path: Path, uses: list[str]) -> Path:
        self.json["buffers"] = [{"byteLength": len(self.bin)}]
        self.json["extensionsUsed"] = self.json["extensionsRequired"] = uses
        raw = json.dumps(self.json).encode()
        raw += b" " * (-len(raw) % 4)
        data = bytes(self.bin) + b"\0" * (-len(self.bin) % 4)
        out = struct.pack("<4sII", b"glTF", 2, 28 + len(raw) + len(data))
        out += struct.pack("<II", len(raw), 0x4E4F534A) + raw + struct.pack("<II", len(data), 0x004E4942) + data
        path.write_bytes(out)
        return path


def dense_weights(asset: rigbench.RiggedAsset) -> np.ndarray:
    w = np.zeros((len(asset.vertices), len(asset.skeleton.names)))
    np.add.at(w, (asset.skin.vertex, asset.skin.joint), asset.skin.weight)
    return w


def assert_same(original: rigbench.RiggedAsset, other: rigbench.RiggedAsset, pos_tol: float, w_tol: float,
                same_order: bool = True) -> None:
    assert other.skeleton.names == original.skeleton.names
    np.testing.assert_array_equal(other.skeleton.parents, original.skeleton.parents)
    np.testing.assert_allclose(other.skeleton.joints, original.skeleton.joints, atol=1e-6)
    assert len(other.faces) == len(original.faces)
    if same_order:
        assert len(other.vertices) == len(original.vertices)
        assert np.abs(other.vertices - original.vertices).max() <= pos_tol
        np.testing.assert_array_equal(_canonical(other.faces), _canonical(original.faces))
        assert np.abs(dense_weights(other) - dense_weights(original)).max() <= w_tol
        return
    from scipy.spatial import cKDTree

    d, nearest = cKDTree(original.vertices).query(other.vertices)
    assert d.max() <= pos_tol and cKDTree(other.vertices).query(original.vertices)[0].max() <= pos_tol
    wo, wa = dense_weights(original), dense_weights(other)
    wo, wa = wo / wo.sum(1, keepdims=True), wa / wa.sum(1, keepdims=True)  # compressors renormalise
    assert np.abs(wa - wo[nearest]).max() <= w_tol


def _canonical(faces: np.ndarray) -> np.ndarray:
    """Each triangle rotated to start at its smallest index (the meshopt index codec may rotate them)."""
    faces = np.asarray(faces)
    shift = faces.argmin(1)
    return np.stack([faces[np.arange(len(faces)), (shift + k) % 3] for k in range(3)], axis=1)


def draco_encode(g: Rebuilt, bits: int) -> None:
    for mesh in g.json["meshes"]:
        for prim in mesh["primitives"]:
            attrs = prim["attributes"]
            read = {name: _values(g, attrs[name]) for name in ("POSITION", "JOINTS_0", "WEIGHTS_0")}
            faces = _values(g, prim["indices"]).reshape(-1, 3)
            raw = DracoPy.encode(read["POSITION"], faces, quantization_bits=bits, preserve_order=True,
                                 generic_attributes={1: read["JOINTS_0"].astype("u2"), 2: read["WEIGHTS_0"]})
            ids = {a["attribute_type"]: a["unique_id"] for a in DracoPy.decode(raw).attributes if a["unique_id"] > 2}
            for name in attrs:  # keep only what the Draco stream has; their accessors lose their data
                if name not in read:
                    continue
                g.json["accessors"][attrs[name]].pop("bufferView")
            g.json["accessors"][prim["indices"]].pop("bufferView")
            prim["attributes"] = {name: attrs[name] for name in read}
            prim["extensions"] = {"KHR_draco_mesh_compression": {
                "bufferView": g.view(raw), "attributes": {"POSITION": ids[0], "JOINTS_0": 1, "WEIGHTS_0": 2}}}


def _values(g: Rebuilt, k: int) -> np.ndarray:
    acc = g.json["accessors"][k]
    view = g.json["bufferViews"][acc["bufferView"]]
    raw = bytes(g.bin[view["byteOffset"]: view["byteOffset"] + view["byteLength"]])
    return np.frombuffer(raw, Rebuilt.dtype(acc)).reshape(acc["count"], -1)


def meshopt_encode(g: Rebuilt) -> None:
    """Every bufferView compressed with EXT_meshopt_compression; the plain buffer becomes a fallback."""
    index_views = {g.json["accessors"][p["indices"]]["bufferView"] for m in g.json["meshes"] for p in m["primitives"]}
    packed = bytearray()
    for k, view in enumerate(g.json["bufferViews"]):
        raw = bytes(g.bin[view["byteOffset"]: view["byteOffset"] + view["byteLength"]])
        acc = next(a for a in g.json["accessors"] if a.get("bufferView") == k)
        if k in index_views:
            data, mode, stride = np.frombuffer(raw, Rebuilt.dtype(acc)), "TRIANGLES", Rebuilt.dtype(acc).itemsize
        else:
            stride = len(raw) // acc["count"]
            data, mode = np.frombuffer(raw, "u1").reshape(acc["count"], stride), "ATTRIBUTES"
        enc = meshopt.encode_gltf_buffer(data, mode)
        packed.extend(b"\0" * (-len(packed) % 4))
        view["buffer"] = 1
        view["extensions"] = {"EXT_meshopt_compression": {
            "buffer": 0, "byteOffset": len(packed), "byteLength": len(enc), "byteStride": stride,
            "count": len(data), "mode": mode}}
        packed.extend(enc)
    size = len(g.bin)
    g.bin = bytearray(packed)
    g.fallback = size


def write_meshopt(g: Rebuilt, path: Path) -> Path:
    g.write(path, ["EXT_meshopt_compression"])
    doc, data = _split(path.read_bytes())
    doc["buffers"] = [{"byteLength": len(g.bin)},
                      {"byteLength": g.fallback, "extensions": {"EXT_meshopt_compression": {"fallback": True}}}]
    raw = json.dumps(doc).encode()
    raw += b" " * (-len(raw) % 4)
    out = struct.pack("<4sII", b"glTF", 2, 28 + len(raw) + len(data))
    path.write_bytes(out + struct.pack("<II", len(raw), 0x4E4F534A) + raw
                     + struct.pack("<II", len(data), 0x004E4942) + data)
    return path


def _split(data: bytes) -> tuple[dict, bytes]:
    n = struct.unpack_from("<I", data, 12)[0]
    return json.loads(data[20: 20 + n]), data[28 + n:]


def quantize_positions(g: Rebuilt) -> float:
    """KHR_mesh_quantization as quantizers write it for skinned meshes: int16 normalized
    positions, the dequantization folded into the inverse bind matrices. Returns the step."""
    mesh_accs = {p["attributes"]["POSITION"] for m in g.json["meshes"] for p in m["primitives"]}
    pos = np.concatenate([_values(g, k) for k in mesh_accs]).astype(np.float64)
    lo, hi = pos.min(0), pos.max(0)
    origin, scale = (lo + hi) / 2, float((hi - lo).max()) / 2
    q = np.eye(4)
    q[:3, :3] *= scale
    q[:3, 3] = origin
    for k in mesh_accs:
        v = np.round((_values(g, k) - origin) / scale * 32767).astype("<i2")
        acc = g.json["accessors"][k]
        acc.update(componentType=5122, normalized=True, bufferView=g.view(v.tobytes()))
        acc.pop("min", None)
        acc.pop("max", None)
    for skin in g.json["skins"]:
        k = skin["inverseBindMatrices"]
        ibm = _values(g, k).reshape(-1, 4, 4).transpose(0, 2, 1).astype(np.float64) @ q
        g.json["accessors"][k]["bufferView"] = g.view(ibm.transpose(0, 2, 1).astype("<f4").tobytes())
    return scale / 32767


@pytest.fixture(scope="module")
def original(corpus):
    return rigbench.load(corpus / ORIGINAL)[0]


def test_rebuilt_file_is_the_original(corpus, original, tmp_path):
    assert_same(original, rigbench.load(Rebuilt(corpus / ORIGINAL).write(tmp_path / "plain.glb", []))[0], 0, 0)


def test_draco_round_trip(corpus, original, tmp_path):
    g = Rebuilt(corpus / ORIGINAL)
    draco_encode(g, bits=16)
    path = g.write(tmp_path / "draco.glb", ["KHR_draco_mesh_compression"])
    attrs = g.json["meshes"][0]["primitives"][0]["attributes"]
    assert all("bufferView" not in g.json["accessors"][k] for k in attrs.values())
    extent = float(np.ptp(original.vertices, axis=0).max())
    # 16-bit quantization over the bbox: half a step is extent / 2**17.
    assert_same(original, rigbench.load(path)[0], extent / 2**16, 1e-6)


def test_meshopt_round_trip_is_lossless(corpus, original, tmp_path):
    g = Rebuilt(corpus / ORIGINAL)
    meshopt_encode(g)
    path = write_meshopt(g, tmp_path / "meshopt.glb")
    assert len(_split(path.read_bytes())[1]) < g.fallback
    assert_same(original, rigbench.load(path)[0], 0, 0)


def test_quantized_skin_round_trip(corpus, original, tmp_path):
    g = Rebuilt(corpus / ORIGINAL)
    step = quantize_positions(g)
    asset = rigbench.load(g.write(tmp_path / "q.glb", ["KHR_mesh_quantization"]))[0]
    assert any("dequantization" in w for w in asset.warnings)
    assert_same(original, asset, 2 * step, 0)


def test_garbage_draco_stream_is_one_corrupt_error(corpus, tmp_path):
    g = Rebuilt(corpus / ORIGINAL)
    draco_encode(g, bits=14)
    ext = g.json["meshes"][0]["primitives"][0]["extensions"]["KHR_draco_mesh_compression"]
    view = g.json["bufferViews"][ext["bufferView"]]
    g.bin[view["byteOffset"] + 20: view["byteOffset"] + view["byteLength"]] = b"\x5a" * (view["byteLength"] - 20)
    with pytest.raises(CorruptFileError, match="Draco"):
        rigbench.load(g.write(tmp_path / "bad.glb", ["KHR_draco_mesh_compression"]))


@pytest.mark.skipif(shutil.which("gltf-transform") is None, reason="gltf-transform not installed")
@pytest.mark.parametrize("command", ["draco", "meshopt", "quantize"])
def test_gltf_transform_output(corpus, original, tmp_path, command):
    out = tmp_path / f"{command}.glb"
    subprocess.run(["gltf-transform", command, str(corpus / ORIGINAL), str(out)], check=True, capture_output=True,
                   timeout=120)
    extent = float(np.ptp(original.vertices, axis=0).max())
    # gltf-transform's defaults: 14-bit Draco positions, 16-bit (meshopt/quantize) positions,
    # 8-bit weights (renormalised: a few steps off).
    assert_same(original, rigbench.load(out)[0], extent / 2**13, 3 / 255, same_order=False)
