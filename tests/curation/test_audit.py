"""Visual audit in the curation report: thumbnails of rejected assets with blamed joints, contact sheets."""

from __future__ import annotations

import dataclasses
import io
import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image

from rigbench.curation.audit import blamed_joints, contact_sheet
from rigbench.curation.filters import FilterConfig, filter_asset
from rigbench.curation.pipeline import CurateConfig, curate
from rigbench.curation.render import MARK_COLOR, render_asset
from rigbench.curation.work import WorkConfig
from rigbench.formats.writing import save
from rigbench.skeleton import Skeleton
from tests.curation.test_filters import figure


def _magenta(img: np.ndarray) -> np.ndarray:
    """Pixels of the mark colour, also seen through the translucent mesh (red and blue well above green)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r - g > 50) & (b - g > 20)


def _magenta_pixels(png: bytes) -> int:
    return int(_magenta(np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)).sum())


def test_blamed_joints_are_the_outside_leaf_and_the_extra_roots():
    out = filter_asset(figure(leaf=(0.0, 1.3, 0.0)))
    assert [f.code for f in out.findings if f.reject] == ["terminal_outside_mesh"]
    assert blamed_joints(out.asset, "terminal_outside_mesh", FilterConfig()).tolist() == [2]  # the head leaf
    a = figure()
    # Two bone trees the loader joined under one root (n_trees 2): the tops of the trees are marked.
    joined = Skeleton(a.skeleton.joints, np.array([-1, 0, 1, 0, 3, 4]), a.skeleton.names)
    two = dataclasses.replace(a, skeleton=joined, n_trees=2)
    assert [f.code for f in filter_asset(two).findings if f.reject] == ["multiple_roots"]
    assert blamed_joints(two, "multiple_roots", FilterConfig()).tolist() == [1, 3]
    assert blamed_joints(a, "too_few_joints", FilterConfig()).tolist() == []


def test_marks_show_in_the_thumbnail():
    assert _magenta(np.array([[int(MARK_COLOR[i:i + 2], 16) for i in (1, 3, 5)]])).all()
    a = filter_asset(figure(leaf=(0.0, 1.3, 0.0))).asset
    j = a.normalization.apply(a.skeleton.joints)
    v = a.normalization.apply(a.vertices)
    plain = render_asset(v, a.faces, (j, a.skeleton.parents), backend="matplotlib")
    marked = render_asset(v, a.faces, (j, a.skeleton.parents), marks=j[[2]], backend="matplotlib")
    assert _magenta_pixels(plain) == 0 and _magenta_pixels(marked) > 20
    sheet = Image.open(io.BytesIO(contact_sheet([("a", plain), ("b", marked), ("c", plain)], columns=2)))
    w, h = Image.open(io.BytesIO(plain)).size
    assert sheet.size == (2 * w, 2 * (h + 16))


@pytest.fixture(scope="module")
def audited(tmp_path_factory, corpus):
    """A curated folder with a terminal_outside_mesh reject (synthetic), a multiple_roots and a
    too_few_joints reject and two accepted assets (corpus files, linked, not copied)."""
    raw = tmp_path_factory.mktemp("raw")
    save(figure(leaf=(0.0, 1.3, 0.0)), raw / "outside.glb")
    for rel in ("quaternius-fbx/Animals_Pack_-_Oct_2016/Red_Fox.fbx", "khronos/RiggedSimple.glb",
                "quaternius-glb/fish_pack/Whale.glb", "khronos/CesiumMan.glb"):
        (raw / rel.split("/")[-1]).symlink_to(corpus / rel)
    out = tmp_path_factory.mktemp("out")
    curate(raw, out, CurateConfig(work=WorkConfig(points=256), workers=1))
    return raw, out


def test_report_has_a_thumbnail_for_each_rejected_asset_and_a_sheet_per_category(audited):
    audited = audited[1]
    md = (audited / "report.md").read_text()
    assert "### outside.glb (terminal_outside_mesh, 1 joints marked)" in md
    assert "### Red_Fox.fbx (multiple_roots, 6 joints marked)" in md
    assert "### RiggedSimple.glb (too_few_joints, 0 joints marked)" in md
    thumbs = {line.split("](")[0][2:]: line.split("](")[1][:-1] for line in md.splitlines()
              if line.startswith("![") and "rejected-" in line}
    assert sorted(thumbs) == ["Red_Fox.fbx", "RiggedSimple.glb", "outside.glb"]
    for name in ("outside.glb", "Red_Fox.fbx"):
        assert _magenta_pixels((audited / thumbs[name]).read_bytes()) > 20, name
    assert {p.name for p in (audited / "audit").glob("accepted-*.png")} == {"accepted-aquatic.png",
                                                                            "accepted-humanoid.png"}
    page = (audited / "report.html").read_text()
    assert page.count("<figure>") == 3 and "visual audit: accepted assets by category" in page


def test_report_is_deterministic(audited, tmp_path):
    raw, audited = audited
    again = tmp_path / "again"
    curate(raw, again, CurateConfig(work=WorkConfig(points=256), workers=1))
    for name in ("report.md", "report.html"):
        assert (again / name).read_bytes() == (audited / name).read_bytes()


def test_report_thumbnails_render_in_headless_chromium(audited, tmp_path):
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("chromium not installed")
    shot = tmp_path / "shot.png"
    cmd = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={tmp_path / 'prof'}",
           "--window-size=1200,4000", f"--screenshot={shot}", (audited[1] / "report.html").resolve().as_uri()]
    subprocess.run(cmd, capture_output=True, timeout=120, check=False)
    img = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    assert img.shape[:2] == (4000, 1200)
    assert _magenta(img).sum() > 40  # the marked joints are on the page


def test_scanline_coverage_counts_the_triangles_over_each_pixel():
    from rigbench.curation.render import _coverage

    # The right triangle (0, 0), (10, 0), (0, 10) holds the 66 pixels with x + y <= 10; twice when drawn twice;
    # a zero-area one holds nothing.
    tri = np.array([[[0, 0], [10, 0], [0, 10]], [[0, 10], [10, 0], [0, 0]], [[3, 3], [5, 5], [7, 7]]], float)
    cov = _coverage(tri, 20, 15)
    ys, xs = np.mgrid[:15, :20]
    assert cov.shape == (15, 20) and np.array_equal(cov, 2 * (xs + ys <= 10))
    # Random triangles against a point-in-triangle count (pixels on an edge may go either way).
    rng = np.random.default_rng(2)
    tri = rng.random((300, 3, 2)) * [60, 50] - 5
    cov = _coverage(tri, 50, 40)
    ys, xs = np.mgrid[:40, :50]
    ref = np.zeros((40, 50), int)
    for (ax, ay), (bx, by), (cx, cy) in tri:
        e = [(bx - ax) * (ys - ay) - (by - ay) * (xs - ax), (cx - bx) * (ys - by) - (cy - by) * (xs - bx),
             (ax - cx) * (ys - cy) - (ay - cy) * (xs - cx)]
        ref += ((e[0] >= 0) & (e[1] >= 0) & (e[2] >= 0)) | ((e[0] <= 0) & (e[1] <= 0) & (e[2] <= 0))
    assert np.abs(cov - ref).max() <= 1 and (cov == ref).mean() > 0.99


def test_workers_draw_no_thumbnail_for_a_report_without_one(tmp_path):
    import hashlib

    from rigbench.curation.work import FileTask, process_file

    raw = tmp_path / "raw"
    raw.mkdir()
    save(figure(leaf=(0.0, 1.3, 0.0)), raw / "outside.glb")
    cid = hashlib.sha256((raw / "outside.glb").read_bytes()).hexdigest()
    task = FileTask("outside.glb", str(raw / "outside.glb"), "glb", cid)
    drawn = process_file(task, WorkConfig(points=256))
    plain = process_file(task, WorkConfig(points=256, thumbnails=False))
    assert drawn.reason == plain.reason == "terminal_outside_mesh"
    assert drawn.thumbnail and drawn.marked == 1 and plain.thumbnail is None
    assert WorkConfig(thumbnails=False).key() == WorkConfig().key()  # the same cached verdicts
    # A run without the audit caches verdicts without pictures; a later audited run draws the missing one.
    out = tmp_path / "out"
    curate(raw, out, CurateConfig(work=WorkConfig(points=256), workers=1, audit=False))
    assert not (out / "audit").exists()
    curate(raw, out, CurateConfig(work=WorkConfig(points=256), workers=1))
    assert "### outside.glb (terminal_outside_mesh, 1 joints marked)" in (out / "report.md").read_text()
