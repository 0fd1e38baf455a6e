"""COLLADA reader on small documents written here: units, up axes, skins sharing or not sharing a skeleton."""

from __future__ import annotations

import numpy as np
import pytest

import rigbench
from rigbench.errors import CorruptFileError, EmptyAssetError

IDENT = "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1"


def ibm(x: float, y: float, z: float) -> str:
    """The inverse bind matrix of a joint at (x, y, z): a translation by its negation, row-major."""
    return f"1 0 0 {-x} 0 1 0 {-y} 0 0 1 {-z} 0 0 0 1"


def geometry(gid: str, dx: float) -> str:
    pos = " ".join(str(v) for v in [dx, 0, 0, dx + 1, 0, 0, dx + 1, 1, 0, dx, 1, 0])
    return f"""<geometry id="{gid}"><mesh>
      <source id="{gid}-p"><float_array id="{gid}-pa" count="12">{pos}</float_array>
        <technique_common><accessor source="#{gid}-pa" count="4" stride="3"/></technique_common></source>
      <vertices id="{gid}-v"><input semantic="POSITION" source="#{gid}-p"/></vertices>
      <polylist count="1"><input semantic="VERTEX" source="#{gid}-v" offset="0"/>
        <input semantic="NORMAL" source="#{gid}-v" offset="1"/><vcount>4</vcount><p>0 0 1 0 2 0 3 0</p></polylist>
    </mesh></geometry>"""


def controller(cid: str, gid: str, joints: list[str], mats: list[str], bsm: str = IDENT) -> str:
    n = len(joints)
    return f"""<controller id="{cid}"><skin source="#{gid}"><bind_shape_matrix>{bsm}</bind_shape_matrix>
      <source id="{cid}-j"><Name_array id="{cid}-ja" count="{n}">{" ".join(joints)}</Name_array>
        <technique_common><accessor source="#{cid}-ja" count="{n}" stride="1"/></technique_common></source>
      <source id="{cid}-m"><float_array id="{cid}-ma" count="{16 * n}">{" ".join(mats)}</float_array>
        <technique_common><accessor source="#{cid}-ma" count="{n}" stride="16"/></technique_common></source>
      <source id="{cid}-w"><float_array id="{cid}-wa" count="3">1 0.5 0.25</float_array>
        <technique_common><accessor source="#{cid}-wa" count="3" stride="1"/></technique_common></source>
      <joints><input semantic="JOINT" source="#{cid}-j"/><input semantic="INV_BIND_MATRIX" source="#{cid}-m"/></joints>
      <vertex_weights count="4"><input semantic="JOINT" source="#{cid}-j" offset="0"/>
        <input semantic="WEIGHT" source="#{cid}-w" offset="1"/>
        <vcount>1 2 1 2</vcount><v>0 0 0 1 {n - 1} 1 {n - 1} 0 -1 2 0 2</v></vertex_weights>
    </skin></controller>"""


def document(up: str, meter: float, geoms: str, ctrls: str, nodes: str) -> str:
    return f"""<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="u" meter="{meter}"/><up_axis>{up}</up_axis></asset>
  <library_geometries>{geoms}</library_geometries>
  <library_controllers>{ctrls}</library_controllers>
  <library_visual_scenes><visual_scene id="s">{nodes}</visual_scene></library_visual_scenes>
  <scene><instance_visual_scene url="#s"/></scene>
</COLLADA>"""


SKELETON = """<node id="Arm" name="Arm"><node id="Arm_hip" sid="hip" name="Hip" type="JOINT">
  <node id="Arm_spine" sid="spine" name="Spine" type="JOINT"><node id="Arm_head" sid="head" type="JOINT"/></node>
</node></node>"""


def test_two_meshes_one_skeleton_combine(tmp_path):
    mats = [ibm(0, 0, 1), ibm(0, 0, 2), ibm(0, 0, 3)]
    doc = document("Z_UP", 0.01, geometry("g1", 0) + geometry("g2", 5),
                   controller("c1", "g1", ["hip", "spine", "head"], mats)
                   + controller("c2", "g2", ["spine", "head"], mats[1:]),
                   SKELETON + '<node id="m1"><translate>9 9 9</translate><instance_controller url="#c1">'
                   '<skeleton>#Arm_hip</skeleton></instance_controller></node>'
                   '<node id="m2"><instance_controller url="#c2"/></node>')
    p = tmp_path / "a.dae"
    p.write_text(doc)
    a = rigbench.load(p)[0]
    sk = a.skeleton
    assert sk.names == ("Hip", "Spine", "head") and sk.parents.tolist() == [-1, 0, 1] and a.n_trees == 1
    np.testing.assert_allclose(sk.joints, [[0, 0.01, 0], [0, 0.02, 0], [0, 0.03, 0]])  # Z up, centimetres
    assert a.vertices.shape == (8, 3) and a.faces.shape == (4, 3)  # two quads, fan-triangulated
    np.testing.assert_allclose(a.vertices[6], [0.06, 0, -0.01])  # instance node's translate is not applied
    dense = a.skin.dense(8, 3)
    np.testing.assert_allclose(dense[:4], [[1, 0, 0], [0.5, 0, 0.5], [0, 0, 1], [0.25, 0, 0]])  # -1 joint dropped
    np.testing.assert_allclose(dense[4:], [[0, 1, 0], [0, 0.5, 0.5], [0, 0, 1], [0, 0.25, 0]])


def test_two_skeletons_one_asset_flagged(tmp_path):
    other = SKELETON.replace('"Arm', '"Other').replace('sid="', 'sid="o_').replace('name="', 'name="O')
    doc = document("Y_UP", 1, geometry("g1", 0) + geometry("g2", 5),
                   controller("c1", "g1", ["hip", "spine"], [ibm(0, 1, 0), ibm(0, 2, 0)])
                   + controller("c2", "g2", ["o_hip", "o_spine"], [ibm(3, 1, 0), ibm(3, 2, 0)]),
                   SKELETON + other + '<node id="m1"><instance_controller url="#c1"/></node>'
                   '<node id="m2"><instance_controller url="#c2"/></node>')
    p = tmp_path / "b.dae"
    p.write_text(doc)
    a = rigbench.load(p)[0]
    assert a.n_trees == 2 and set(a.skeleton.names) == {"Hip", "Spine", "OHip", "OSpine", "__root__"}
    np.testing.assert_allclose(a.skeleton.joints[list(a.skeleton.names).index("OSpine")], [3, 2, 0])


def test_skeleton_in_library_nodes(tmp_path):
    doc = document("Y_UP", 1, geometry("g1", 0), controller("c1", "g1", ["hip", "spine"], [ibm(0, 1, 0), ibm(0, 2, 0)]),
                   '<node id="top" name="Top"><instance_node url="#Arm"/></node>'
                   '<node id="m1"><instance_controller url="#c1"/></node>')
    doc = doc.replace("<library_visual_scenes>", f"<library_nodes>{SKELETON}</library_nodes><library_visual_scenes>")
    p = tmp_path / "n.dae"
    p.write_text(doc)
    sk = rigbench.load(p)[0].skeleton
    assert sk.names == ("Hip", "Spine") and sk.parents.tolist() == [-1, 0]


def test_skinned_morph_uses_its_base_mesh(tmp_path):
    morph = '<controller id="mo"><morph source="#g1" method="NORMALIZED"/></controller>'
    doc = document("Y_UP", 1, geometry("g1", 0), morph + controller("c1", "mo", ["hip"], [ibm(0, 1, 0)]),
                   SKELETON + '<node id="m1"><instance_controller url="#c1"/></node>')
    p = tmp_path / "m.dae"
    p.write_text(doc)
    a = rigbench.load(p)[0]
    assert a.vertices.shape == (4, 3) and a.skeleton.names == ("Hip",)


@pytest.mark.parametrize(("text", "error", "match"), [
    ("<COLLADA><asset/></COLLADA>", EmptyAssetError, "no visual scene"),
    ("<COLLADA><library_visual_scenes><visual_scene/></library_visual_scenes></COLLADA>", EmptyAssetError, "no skin"),
    ("<COLLADA><asset>", CorruptFileError, "bad XML"),
])
def test_bad_documents(tmp_path, text, error, match):
    p = tmp_path / "bad.dae"
    p.write_text(text)
    with pytest.raises(error, match=match):
        rigbench.load(p)


def test_unread_libraries_cut_only_when_plain():
    from rigbench.formats.collada import _without_unread_libraries as cut

    doc = b'<COLLADA><library_animations id="a"><animation/></library_animations><library_geometries/></COLLADA>'
    assert cut(doc) == b"<COLLADA><library_geometries/></COLLADA>"
    assert cut(b"<COLLADA><library_images/><library_geometries/></COLLADA>").count(b"library_images") == 1
    # A commented-out start tag must not cut the real geometry that follows it.
    tricky = (b"<COLLADA><!-- <library_animations> --><library_geometries><g/></library_geometries>"
              b"<library_animations><a/></library_animations></COLLADA>")
    assert b"<g/>" in cut(tricky)
    # A prefix-named element is not the library.
    assert cut(b"<COLLADA><library_animations_x>1</library_animations_x></COLLADA>").count(b"_x") == 2


def test_animations_do_not_change_the_asset(tmp_path):
    geoms = geometry("g0", 0)
    ctrls = controller("c0", "g0", ["j0", "j1"], [ibm(0, 0, 0), ibm(0, 1, 0)])
    nodes = ('<node id="j0" sid="j0" name="j0" type="JOINT"><node id="j1" sid="j1" name="j1" type="JOINT"/></node>'
             '<node id="m"><instance_controller url="#c0"><skeleton>#j0</skeleton></instance_controller></node>')
    plain = document("Y_UP", 1.0, geoms, ctrls, nodes)
    anim = ('<library_animations><animation id="x"><source id="xs"><float_array id="xa" count="2">0 1'
            '</float_array></source></animation></library_animations>')
    (tmp_path / "a.dae").write_text(plain)
    (tmp_path / "b.dae").write_text(plain.replace("<library_visual_scenes>", anim + "<library_visual_scenes>"))
    a, b = rigbench.load(tmp_path / "a.dae")[0], rigbench.load(tmp_path / "b.dae")[0]
    assert b"library_animations" in (tmp_path / "b.dae").read_bytes()
    np.testing.assert_array_equal(a.skeleton.joints, b.skeleton.joints)
    np.testing.assert_array_equal(a.vertices, b.vertices)
    assert a.skeleton.names == b.skeleton.names == ("j0", "j1")
