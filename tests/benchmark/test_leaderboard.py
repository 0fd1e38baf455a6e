"""Leaderboard: ranking, the Markdown table, the self-contained HTML, renders and plots."""

from __future__ import annotations

import base64
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from rigbench.benchmark import render
from rigbench.benchmark.hub.predictions import PredictionSet, validate_skeleton
from rigbench.benchmark.leaderboard import build_leaderboard, markdown_table, rank
from rigbench.benchmark.scoring import read_ground_truth, score_predictions, write_results
from rigbench.cli import main
from rigbench.errors import RigbenchError

PNG = b"\x89PNG\r\n\x1a\n"


def _summary(method, f1, cd):
    return {"method": method, "metrics": {"f1@0.01": {"mean": f1}, "cd_j2j": {"mean": cd}}}


def test_rank_by_f1_then_cd_j2j():
    s = [_summary("a", 0.5, 0.02), _summary("b", 0.7, 0.09), _summary("c", 0.5, 0.01), _summary("d", 0.1, 0.0)]
    assert [s[i]["method"] for i in rank(s, "f1@0.01")] == ["b", "c", "a", "d"]


def _tables(md: str) -> list[list[list[str]]]:
    """Split Markdown into its tables, each a list of rows of cells (separator row checked and dropped)."""
    tables, cur = [], []
    for line in [*md.splitlines(), ""]:
        if line.startswith("|"):
            cur.append(line)
        elif cur:
            tables.append(cur)
            cur = []
    out = []
    for t in tables:
        assert re.fullmatch(r"\|(:?-{3,}:?\|)+", t[1]), t[1]
        rows = [[c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]] for line in t[:1] + t[2:]]
        assert len({len(r) for r in rows}) == 1, "ragged table"
        assert len(rows[0]) == t[1].count("|") - 1
        out.append(rows)
    return out


def test_markdown_table_structure():
    md = markdown_table(["m", "x"], [["a|b", "1"], ["c", "2"]])
    (rows,) = _tables(md)
    assert rows == [["m", "x"], ["a\\|b", "1"], ["c", "2"]]


def _results(tmp_path: Path, gt_root: Path) -> list[Path]:
    gt = read_ground_truth(gt_root)
    paths = []
    for method, shift, skip in (("centroid-ish", None, set()), ("exact", 0.0, {"d" * 8}), ("near", 0.004, set())):
        preds = PredictionSet()
        for i, k in enumerate(gt.asset_ids):
            if k in skip:
                continue
            if shift is None:
                preds.by_id[k] = validate_skeleton(k, k, [[0.0, 0.0, 0.0]], [-1])
            else:
                preds.by_id[k] = validate_skeleton(k, k, gt.joints[i] + shift, gt.parents[i])
        table = score_predictions(gt, preds, taus=(0.01, 0.02), method=method)
        paths.append(write_results(table, tmp_path / f"{method}.parquet"))
    return paths


@pytest.fixture
def matplotlib_renders(monkeypatch):
    # The pyvista probe starts a child process; the page itself is what these tests check.
    monkeypatch.setattr(render, "renderer", lambda: "matplotlib")


def test_leaderboard_files(tmp_path, small_gt, matplotlib_renders):
    paths = _results(tmp_path, small_gt)
    report = build_leaderboard(paths, tmp_path / "board", n_boot=50)
    # near: every joint off by 0.004 sqrt(3) < tau, so F1 = 1 (CD > 0); exact: 3 of 4 perfect, one failure.
    assert report.methods == ["near", "exact", "centroid-ish"]
    assert report.renderer == "matplotlib"
    md = report.markdown.read_text()
    main_t, cats, bins = _tables(md)
    assert main_t[0][:3] == ["rank", "method", "F1@0.01 [95% CI]"]
    assert [r[1] for r in main_t[1:]] == ["near", "exact", "centroid-ish"]
    assert main_t[1][2].startswith("1.0000 [1.0000, 1.0000]")
    assert main_t[2][2].startswith("0.7500")
    assert main_t[2][-1] == "1/4" and main_t[1][-1] == "0/4"
    assert [r[0] for r in cats[1:]] == ["humanoid", "tetrapod"]
    assert [r[0] for r in bins[1:]] == ["5-49", "50-149"]
    for name in re.findall(r"\(img/([^)]+)\)", md):
        assert (tmp_path / "board" / "img" / name).read_bytes().startswith(PNG)
    page = report.html.read_text()
    assert page.count("<table>") == 3
    # Self-contained: every image is a data URI, nothing is fetched.
    srcs = re.findall(r'src="([^"]+)"', page)
    assert len(srcs) == 3 + 6  # 3 plots, best + worst of 3 methods
    assert all(s.startswith("data:image/png;base64,") for s in srcs)
    assert base64.b64decode(srcs[0].split(",", 1)[1]).startswith(PNG)
    assert "http://" not in page and "https://" not in page


def test_leaderboard_refuses_mixed_protocols(tmp_path, small_gt, matplotlib_renders):
    gt = read_ground_truth(small_gt)
    a = write_results(score_predictions(gt, PredictionSet(), protocol="rignet"), tmp_path / "a.parquet")
    b = write_results(score_predictions(gt, PredictionSet(), protocol="exact"), tmp_path / "b.parquet")
    with pytest.raises(RigbenchError, match="cannot rank these results together"):
        build_leaderboard([a, b], tmp_path / "x")


def test_leaderboard_command_without_gallery(tmp_path, small_gt, capsys):
    paths = _results(tmp_path, small_gt)
    out = tmp_path / "b2"
    assert main(["leaderboard", *map(str, paths), "--out", str(out), "--no-gallery", "--bootstrap", "20"]) == 0
    assert "ranked 3 methods" in capsys.readouterr().out
    assert (out / "index.html").is_file() and (out / "leaderboard.md").is_file()
    assert main(["leaderboard", str(tmp_path / "nope.parquet"), "--out", str(out)]) == 1


def test_matplotlib_render_is_a_png():
    v = np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0, 0.5, 0]])
    png = render.render_pair(v, np.array([[0, 1, 2]]), (v, np.array([-1, 0, 1])), None, backend="matplotlib")
    assert png.startswith(PNG)


def test_pyvista_render_draws_both_skeletons():
    pytest.importorskip("pyvista")
    if render.renderer() != "pyvista":
        pytest.skip("pyvista cannot render off-screen on this machine")
    from io import BytesIO

    from PIL import Image

    gt = (np.array([[0, -0.4, 0], [0, 0.4, 0]]), np.array([-1, 0]))
    pred = (np.array([[0.2, -0.4, 0], [0.2, 0.4, 0]]), np.array([-1, 0]))
    img = np.asarray(Image.open(BytesIO(render.render_pair(np.zeros((0, 3)), np.zeros((0, 3), int), gt, pred,
                                                            backend="pyvista", size=200))).convert("RGB"))
    def near(hex_color):
        rgb = np.array([int(hex_color[i : i + 2], 16) for i in (1, 3, 5)])
        return int((np.abs(img.astype(int) - rgb).sum(axis=2) < 60).sum())

    assert near(render.GT_COLOR) > 50 and near(render.PRED_COLOR) > 50


def test_html_opens_in_headless_chromium(tmp_path, small_gt, matplotlib_renders):
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("chromium not installed")
    from PIL import Image

    report = build_leaderboard(_results(tmp_path, small_gt), tmp_path / "board", n_boot=20)
    shot = tmp_path / "shot.png"
    cmd = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={tmp_path / 'prof'}",
           "--window-size=1200,1600", f"--screenshot={shot}", report.html.resolve().as_uri()]
    subprocess.run(cmd, capture_output=True, timeout=120, check=False)
    img = np.asarray(Image.open(shot).convert("L"))
    assert img.shape == (1600, 1200)
    # Not a blank page: table rules, text and plots darken a good share of the pixels.
    assert (img < 200).mean() > 0.01


def test_joint_count_plot_ticks_are_readable_integers():
    from rigbench.benchmark.plots import joint_ticks

    assert joint_ticks(50, 150) == [50, 100, 150]  # not one "10^2" decade label
    assert joint_ticks(5, 300) == [5, 10, 20, 50, 100, 200]
    assert joint_ticks(6, 12) == [6, 10, 12]
