"""``rigbench label FILE --json``: per joint the class, the group and the signal that decided it."""

from __future__ import annotations

import json

from rigbench.cli import main


def test_label_file_json_names_the_deciding_signal(corpus, capsys):
    assert main(["label", str(corpus / "longtail/gltf-compressed/vrm-addon__extensions_required.vrm"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    by_name = {j["name"]: j for j in out["joints"]}
    assert by_name["hips"] == {"index": 1, "name": "hips", "parent": 0, "class": "pelvis", "group": "main",
                               "signal": "file map", "detail": "vrm0 humanoid"}
    assert by_name["root"]["signal"] == "name" and by_name["root"]["class"] == "root"
    assert out["signals"] == {"name": 1, "file map": 17} and out["labeler"] == "rule"


def test_label_file_json_says_where_structure_overrode_a_name(corpus, capsys):
    assert main(["label", str(corpus / "quaternius-glb/platformer_game_pack/Character_Gun.glb"), "--json"]) == 0
    joints = {j["name"]: j for j in json.loads(capsys.readouterr().out)["joints"]}
    assert (joints["Body"]["class"], joints["Body"]["signal"]) == ("pelvis", "structure")
    assert (joints["Hips"]["class"], joints["Hips"]["signal"]) == ("spine", "structure")
    assert "one pelvis" in joints["Hips"]["detail"]
    assert (joints["UpperArm.L"]["class"], joints["UpperArm.L"]["signal"]) == ("upper_arm", "name")
