"""rigbench/curation/writers/gltf.py: GLB/glTF round trips, pygltflib, glTF 2.0 skin validity, the saved pose."""

from __future__ import annotations

import json

import numpy as np
import pytest

import rigbench
from rigbench.formats.gltf.container import parse
from rigbench.formats.gltf.scene import node_parents, world_transforms
from rigbench.formats.pose import pose_world

from . import assert_same_asset, random_asset, random_pose

SEEDS = range(50)


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_round_trip_over_random_assets(tmp_path, suffix):
    for seed in SEEDS:
        asset = random_asset(seed)
        pose = random_pose(seed, asset.skeleton.n_joints) if seed % 2 else None
        path = tmp_path / f"a{seed}{suffix}"
        assert rigbench.save(asset, path, pose=pose) == [path]
        (loaded,) = rigbench.load(path)
        assert_same_asset(loaded, asset)
        assert loaded.format == "gltf"


def test_gltf_is_one_self_contained_file(tmp_path):
    path = tmp_path / "a.gltf"
    rigbench.save(random_asset(1), path)
    doc = json.loads(path.read_text())
    assert doc["buffers"][0]["uri"].startswith("data:application/octet-stream;base64,")
    assert [p.name for p in tmp_path.iterdir()] == ["a.gltf"]


def test_saved_nodes_carry_the_pose_and_bind_data_the_bind_pose(tmp_path):
    asset = random_asset(7, n_joints=40)
    pose = random_pose(7, 40)
    path = tmp_path / "posed.glb"
    rigbench.save(asset, path, pose=pose)
    doc = parse(path, path.read_bytes())
    nodes = doc.list("nodes")
    world = world_transforms(nodes, node_parents(nodes))
    expected = pose_world(asset.skeleton, pose)
    np.testing.assert_allclose(world[:40], expected, atol=1e-9 * np.abs(expected).max())
    ibm = doc.accessor(doc.list("skins")[0]["inverseBindMatrices"]).astype(np.float64)
    np.testing.assert_allclose(np.linalg.inv(ibm)[:, :3, 3], asset.skeleton.joints, rtol=1e-6, atol=1e-6)
    # Posed: the current joints are not the bind joints, so the loader had to use the IBMs.
    assert np.abs(world[:40, :3, 3] - asset.skeleton.joints).max() > 1e-3


def test_glb_loads_in_pygltflib_with_a_valid_skin(tmp_path):
    pygltflib = pytest.importorskip("pygltflib")
    asset = random_asset(11, n_joints=60, n_vertices=300, max_influences=9)
    path = tmp_path / "a.glb"
    rigbench.save(asset, path, pose=random_pose(11, 60))
    gltf = pygltflib.GLTF2().load(str(path))
    blob = gltf.binary_blob()
    assert gltf.asset.version == "2.0" and len(gltf.buffers) == 1 and gltf.buffers[0].byteLength == len(blob)

    def read(index: int) -> np.ndarray:
        acc = gltf.accessors[index]
        view = gltf.bufferViews[acc.bufferView]
        dtype = {5126: np.float32, 5123: np.uint16, 5125: np.uint32}[acc.componentType]
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc.type]
        assert view.byteOffset % 4 == 0
        raw = blob[view.byteOffset:view.byteOffset + view.byteLength]
        return np.frombuffer(raw, dtype).reshape(acc.count, width)

    (skin,) = gltf.skins
    assert skin.joints == list(range(60)) and skin.skeleton == 0
    ibm = read(skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1).astype(np.float64)
    assert len(ibm) == 60
    np.testing.assert_allclose(ibm[:, 3], np.tile([0, 0, 0, 1], (60, 1)))  # affine, as the spec requires
    np.testing.assert_allclose(-ibm[:, :3, 3], asset.skeleton.joints, rtol=1e-6, atol=1e-7)
    (prim,) = gltf.meshes[0].primitives
    attrs = {k: v for k, v in vars(prim.attributes).items() if v is not None}
    sets = sorted(k for k in attrs if k.startswith("JOINTS_"))
    assert sets == [f"JOINTS_{i}" for i in range(len(sets))] and len(sets) == 3  # 9 influences -> 3 sets
    joints = np.concatenate([read(attrs[f"JOINTS_{i}"]) for i in range(len(sets))], axis=1)
    weights = np.concatenate([read(attrs[f"WEIGHTS_{i}"]) for i in range(len(sets))], axis=1)
    assert joints.max() < 60 and weights.min() >= 0
    np.testing.assert_allclose(weights.sum(1), 1.0, atol=2e-6)  # spec: influences sum to 1
    pos_acc = gltf.accessors[attrs["POSITION"]]
    np.testing.assert_allclose(pos_acc.min, asset.vertices.min(0), rtol=1e-6)
    np.testing.assert_allclose(read(prim.indices).reshape(-1, 3), asset.faces)
    mesh_node = next(n for n in gltf.nodes if n.mesh is not None)
    assert mesh_node.skin == 0 and mesh_node.matrix is None and mesh_node.translation is None
