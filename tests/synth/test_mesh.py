"""Tube meshes around a hand-built joint tree, and joint naming conventions."""

from __future__ import annotations

import numpy as np

from rigbench.curation.mesh import mesh_components
from rigbench.synth.mesh import tube_mesh
from rigbench.synth.rig import Part, name_joints

# A Y: root -> a -> (b, c) in component 0, plus two strands d, e hanging off a in component 1.
JOINTS = np.array([[0, 0, 0], [0, 1, 0], [-0.5, 1.5, 0], [0.5, 1.5, 0], [0.2, 1, 0.2], [-0.2, 1, 0.2]], float)
PARENTS = np.array([-1, 0, 1, 1, 1, 1])
COMPS = np.array([0, 0, 0, 0, 1, 1])
RADII = np.full(6, 0.1)


def test_components_weights_and_leaves():
    v, f, (sv, sj, sw) = tube_mesh(JOINTS, PARENTS, COMPS, RADII, sides=6)
    assert f.min() >= 0 and f.max() < len(v)
    comp, n = mesh_components(v, f, 1e-9)
    assert n == 2  # the body and the strands (joined at their hub) are two separate pieces
    sums = np.bincount(sv, weights=sw, minlength=len(v))
    np.testing.assert_allclose(sums, 1.0, atol=1e-7)
    # Strand vertices skin only joints of the strands or the joint they hang from.
    strand = np.isin(sv, np.flatnonzero(comp == comp[sv[sj == 4][0]]))
    assert set(sj[strand].tolist()) <= {1, 4, 5}
    # Each leaf lies inside the box of its own tube, and its cap reaches past it.
    for leaf in (2, 3, 4, 5):
        own = np.unique(sv[sj == leaf])
        lo, hi = v[own].min(0), v[own].max(0)
        assert (JOINTS[leaf] > lo - 1e-12).all() and (JOINTS[leaf] < hi + 1e-12).all()
        direction = JOINTS[leaf] - JOINTS[PARENTS[leaf]]
        assert ((v[own] - JOINTS[leaf]) @ direction).max() > 0
    # Every ring vertex sits at the tube radius from its bone's axis (mid ring of bone 0 -> 1).
    mid = v[np.abs(v[:, 1] - 0.5) < 1e-9]
    np.testing.assert_allclose(np.linalg.norm(mid[:, [0, 2]], axis=1), 0.1)


def test_name_styles():
    parts = [Part("Hips"), Part("Arm", "L"), Part("HandIndex", "L", 1), Part("Hair", None, 3, 2, aux=True)]
    rng = np.random.default_rng(0)
    assert name_joints(parts, "mixamo", rng) == [
        "mixamorig:Hips", "mixamorig:LeftArm", "mixamorig:LeftHandIndex1", "mixamorig:Hair2_3"]
    assert name_joints(parts, "vrm", rng) == ["J_Bip_C_Hips", "J_Bip_L_UpperArm", "J_Bip_L_Index1", "J_Sec_Hair2_03"]
    assert name_joints(parts, "blender", rng) == ["hips", "upper_arm.L", "f_index.001.L", "hair_02.003"]
    assert name_joints(parts, "unreal", rng) == ["pelvis", "upperarm_l", "index_01_l", "hair_02_03"]
    assert name_joints(parts, "generic", rng) == ["Bone", "Bone.001", "Bone.002", "Bone.003"]
    # Repeats are made unique.
    assert name_joints([Part("Hips"), Part("Hips")], "blender", rng) == ["hips", "hips_1"]
