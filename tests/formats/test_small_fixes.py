"""Fixes found on real files: legacy-encoded ASCII FBX, float metersPerUnit, geomBindTransform placement."""

from __future__ import annotations

import struct

import numpy as np
import pytest

import rigbench
from rigbench.formats.fbx import write as fbx_write
from rigbench.skeleton import RiggedAsset, Skeleton, SkinWeights

# ---------------------------------------------------------------- ASCII FBX, not UTF-8


def ascii_fbx(names: list[str]) -> str:
    joints = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    sk = Skeleton.from_parents(joints, np.array([-1, 0]), names)
    verts = np.array([[-0.1, 0, 0], [0.1, 0, 0], [0.1, 1, 0], [-0.1, 1, 0]])
    skin = SkinWeights(np.arange(4), np.array([0, 0, 1, 1]), np.ones(4, np.float32))
    asset = RiggedAsset("x", "x", "fbx", verts, np.array([[0, 1, 2], [0, 2, 3]]), sk, skin)
    return fbx_write.encode(asset, np.tile(np.eye(3), (2, 1, 1)), binary=False).decode("utf-8")


@pytest.mark.parametrize(("names", "encoding"), [
    (["左腕", "左ひじ"], "cp932"),  # an FBX saved on a Japanese system (Shift-JIS)
    (["Bíceps", "Antebraço"], "cp1252"),  # and on a Western one
])
def test_ascii_fbx_in_a_legacy_code_page_keeps_its_names(tmp_path, names, encoding):
    text = ascii_fbx(names)
    raw = text.encode(encoding)
    with pytest.raises(UnicodeDecodeError):
        raw.decode("utf-8")
    (tmp_path / "legacy.fbx").write_bytes(raw)
    (tmp_path / "utf8.fbx").write_bytes(text.encode("utf-8"))
    asset = rigbench.load(tmp_path / "legacy.fbx")[0]
    assert list(asset.skeleton.names) == names
    assert f"ASCII FBX is not UTF-8: text read as {encoding}" in asset.warnings
    np.testing.assert_array_equal(asset.skeleton.joints, rigbench.load(tmp_path / "utf8.fbx")[0].skeleton.joints)


# ---------------------------------------------------------------- USD

pxr = pytest.importorskip("pxr")

STAGE = """#usda 1.0
(
    metersPerUnit = 0.25
    upAxis = "Y"
)

def SkelRoot "Char"
{
    def Skeleton "Skel" (prepend apiSchemas = ["SkelBindingAPI"])
    {
        uniform token[] joints = ["Hips", "Hips/Spine"]
        uniform matrix4d[] bindTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,1,0,1)),
                                             ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,2,0,1))]
        # The skeleton is turned 90 degrees about Y and moved: it places joints and mesh alike.
        double3 xformOp:translate = (3, 0, 0)
        float3 xformOp:rotateXYZ = (0, 90, 0)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
    }

    def Mesh "Body" (prepend apiSchemas = ["SkelBindingAPI"])
    {
        point3f[] points = [(0,0,0), (1,0,0), (1,1,0), (0,1,0)]
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        rel skel:skeleton = </Char/Skel>
        int[] primvars:skel:jointIndices = [0, 0, 1, 1] (interpolation = "vertex")
        float[] primvars:skel:jointWeights = [1, 1, 1, 1] (interpolation = "vertex")
        # scaled by 2 and moved up 1 in skeleton space before the skeleton's own transform
        matrix4d primvars:skel:geomBindTransform = ((2,0,0,0),(0,2,0,0),(0,0,2,0),(0,1,0,1))
        double3 xformOp:translate = (999, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }

    def Mesh "Visor" (prepend apiSchemas = ["SkelBindingAPI"])
    {
        point3f[] points = [(0,0,0), (0.5,0,0), (0,0.5,0)]
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        rel skel:skeleton = </Char/Skel>
        uniform token[] skel:joints = ["Hips/Spine"]
        int[] primvars:skel:jointIndices = [0] (interpolation = "constant")
        float[] primvars:skel:jointWeights = [1] (interpolation = "constant")
    }
}
"""


def skel_world(p: np.ndarray) -> np.ndarray:
    """The skeleton prim's transform (rotate 90 about Y, then translate (3, 0, 0)) in metres (x 0.25)."""
    p = np.asarray(p, np.float64)
    turned = np.stack([p[:, 2], p[:, 1], -p[:, 0]], axis=1)
    return (turned + np.array([3.0, 0, 0])) * 0.25


def test_usd_mesh_placed_by_skeleton_world_times_geom_bind(tmp_path):
    (tmp_path / "c.usda").write_text(STAGE)
    asset = rigbench.load(tmp_path / "c.usda")[0]
    np.testing.assert_allclose(asset.skeleton.joints, skel_world([[0, 1, 0], [0, 2, 0]]), atol=1e-6)
    body = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]) * 2 + [0, 1, 0]
    np.testing.assert_allclose(asset.vertices[:4], skel_world(body), atol=1e-6)
    # The rigidly bound visor follows Spine with weight 1 (UsdSkel rigid deformation).
    np.testing.assert_allclose(asset.vertices[4:], skel_world([(0, 0, 0), (0.5, 0, 0), (0, 0.5, 0)]), atol=1e-6)
    spine = asset.skeleton.names.index("Spine") if "Spine" in asset.skeleton.names else 1
    visor = asset.skin.vertex >= 4
    assert asset.skin.joint[visor].tolist() == [spine] * 3 and asset.skin.weight[visor].tolist() == [1.0] * 3
    assert any(w.startswith("rigid_parts:") and "Visor" in w for w in asset.warnings)


def float_meters_per_unit(tmp_path) -> tuple:
    """A crate file whose metersPerUnit is stored as a float, as some writers do (pxr writes double)."""
    from pxr import Usd, UsdGeom

    src = tmp_path / "src.usda"
    src.write_text(STAGE)
    stage = Usd.Stage.Open(str(src))
    crate = tmp_path / "double.usdc"
    stage.GetRootLayer().Export(str(crate))
    data = crate.read_bytes()
    # An inlined double 0.25 is stored as its float bits with type Double (9); make it Float (8).
    double_rep = struct.pack("<f", 0.25) + b"\x00\x00\x09\x40"
    assert data.count(double_rep) == 1
    patched = tmp_path / "float.usdc"
    patched.write_bytes(data.replace(double_rep, struct.pack("<f", 0.25) + b"\x00\x00\x08\x40"))
    with pytest.raises(pxr.Tf.ErrorException, match="does not match retrieved type float"):
        UsdGeom.GetStageMetersPerUnit(Usd.Stage.Open(str(patched)))
    return crate, patched


def test_usd_meters_per_unit_authored_as_float(tmp_path):
    crate, patched = float_meters_per_unit(tmp_path)
    ours = rigbench.load(patched)[0]
    np.testing.assert_allclose(ours.skeleton.joints, rigbench.load(crate)[0].skeleton.joints, atol=1e-12)
    assert any("metersPerUnit authored as float (0.25)" in w for w in ours.warnings)
