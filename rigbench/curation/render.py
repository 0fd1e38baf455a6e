"""Renders of a mesh with skeletons and marked joints, as PNG bytes.

Shared by the curation report (thumbnails of rejected assets, contact
sheets; ``curation/audit.py``) and the leaderboard gallery (ground truth
and prediction; ``benchmark/render.py`` re-exports this module), so it lives
on the lower floor.

pyvista (the ``render`` extra) draws off-screen; with no X server it needs
VTK's EGL (or OSMesa) window, which the pip ``vtk`` wheel selects when
``VTK_DEFAULT_OPENGL_WINDOW`` says so. A broken GL stack can crash the
process rather than raise, so ``renderer()`` first draws a sphere in a child
process and falls back to matplotlib's 3D axes when that fails or pyvista is
not installed. The "raster" backend (``raster_asset``) draws flat, the
mesh by numpy scanlines and the skeleton with PIL, into a palette PNG in
about a millisecond (no 3D toolkit, the same bytes everywhere): the
curation report's thumbnails, drawn in the curation workers. Inputs are
normalized-frame arrays: vertices (V, 3), faces (F, 3), joints (J, 3),
parents (J,) with -1 for the root.
"""

from __future__ import annotations

import functools
import io
import os
import subprocess
import sys
from typing import Any

import numpy as np

__all__ = ["GT_COLOR", "MARK_COLOR", "PRED_COLOR", "raster_asset", "raster_image", "render_asset", "render_pair",
           "renderer"]

GT_COLOR = "#1b9e77"  # ground truth: green
PRED_COLOR = "#d95f02"  # prediction: orange
MARK_COLOR = "#e7298a"  # joints a filter blamed: magenta
_MESH_COLOR = "#b0b0b0"
_PROBE = (
    "import pyvista as pv; p = pv.Plotter(off_screen=True, window_size=(64, 64)); "
    "p.add_mesh(pv.Sphere()); img = p.screenshot(return_img=True); p.close(); "
    "assert img.std() > 0"
)


def _gl_env() -> dict[str, str]:
    env = dict(os.environ)
    if not env.get("DISPLAY") and sys.platform.startswith("linux"):
        env.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    return env


@functools.cache
def renderer() -> str:
    """"pyvista" when an off-screen pyvista render works here, else "matplotlib"."""
    try:
        import pyvista  # noqa: F401
    except ImportError:
        return "matplotlib"
    try:
        done = subprocess.run([sys.executable, "-c", _PROBE], env=_gl_env(), capture_output=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired):
        return "matplotlib"
    if done.returncode != 0:
        return "matplotlib"
    os.environ.update({k: v for k, v in _gl_env().items() if k == "VTK_DEFAULT_OPENGL_WINDOW"})
    return "pyvista"


def _bones(joints: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """(B, 2) joint index pairs (parent, child)."""
    child = np.flatnonzero(np.asarray(parents) >= 0)
    return np.stack([np.asarray(parents)[child], child], axis=1)


def _pyvista(vertices, faces, skeletons, title: str, size: int, marks=None) -> bytes:
    import pyvista as pv
    from PIL import Image

    plotter = pv.Plotter(off_screen=True, window_size=(size, size))
    plotter.set_background("white")
    if len(vertices) and len(faces):
        cells = np.hstack([np.full((len(faces), 1), 3), faces]).ravel()
        plotter.add_mesh(pv.PolyData(np.asarray(vertices, float), cells), color=_MESH_COLOR, opacity=0.25)
    for joints, parents, color in skeletons:
        j = np.asarray(joints, float)
        bones = _bones(j, parents)
        if len(bones):
            lines = np.hstack([np.full((len(bones), 1), 2), bones]).ravel()
            plotter.add_mesh(pv.PolyData(j, lines=lines), color=color, line_width=4)
        plotter.add_points(j, color=color, point_size=9, render_points_as_spheres=True)
    if marks is not None and len(marks):
        plotter.add_points(np.asarray(marks, float), color=MARK_COLOR, point_size=22, render_points_as_spheres=True)
    plotter.add_text(title, font_size=9, color="black")
    plotter.view_xy()  # Y up, looking down -Z: the front of a canonical-frame asset
    plotter.camera.azimuth = 25
    plotter.camera.elevation = 10
    plotter.reset_camera()  # refit after turning, so nothing is cut off
    img = plotter.screenshot(return_img=True)
    plotter.close()
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG")
    return buf.getvalue()


def _matplotlib(vertices, faces, skeletons, title: str, size: int, marks=None, *, mesh_alpha: float = 0.08,
                zoom: float = 1.0) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = plt.figure(figsize=(size / 100, size / 100), dpi=100)
    ax = fig.add_subplot(projection="3d")
    # Canonical Y up drawn as matplotlib's vertical z: plot (x, z, y).
    swap = [0, 2, 1]
    v = np.asarray(vertices, float)
    if len(v) and len(faces):
        tris = v[np.asarray(faces)][:, :, swap]
        ax.add_collection3d(Poly3DCollection(tris, facecolor=_MESH_COLOR, alpha=mesh_alpha, linewidth=0))
    for joints, parents, color in skeletons:
        j = np.asarray(joints, float)[:, swap]
        for p, c in _bones(j, parents):
            ax.plot(*j[[p, c]].T, color=color, linewidth=2)
        ax.scatter(*j.T, color=color, s=8, depthshade=False)
    if marks is not None and len(marks):
        ax.scatter(*np.asarray(marks, float)[:, swap].T, color=MARK_COLOR, s=60, depthshade=False)
    ax.set_xlim(-0.5, 0.5)
    ax.set_ylim(-0.5, 0.5)
    ax.set_zlim(-0.5, 0.5)
    ax.set_axis_off()
    if zoom != 1.0:
        fig.subplots_adjust(0, 0, 1, 0.92)
        ax.set_box_aspect((1, 1, 1), zoom=zoom)
    ax.set_title(title, fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def _rgb(color: str) -> tuple[int, int, int]:
    return int(color[1:3], 16), int(color[3:5], 16), int(color[5:7], 16)


# The raster view: turned 25 degrees about the vertical, tilted 12 down (the pyvista view's angles).
_AZ, _EL = np.radians(25.0), np.radians(12.0)
_VIEW = (np.array([[1, 0, 0], [0, np.cos(_EL), -np.sin(_EL)], [0, np.sin(_EL), np.cos(_EL)]])
         @ np.array([[np.cos(_AZ), 0, np.sin(_AZ)], [0, 1, 0], [-np.sin(_AZ), 0, np.cos(_AZ)]]))


def raster_asset(vertices, faces, skeletons, *, marks=None, title: str = "", size: int = 240,
                 mesh_alpha: float = 0.2) -> bytes:
    """PNG bytes of ``raster_image`` (a palette PNG: a third of the bytes to compress of an RGB one)."""
    buf = io.BytesIO()
    img = raster_image(vertices, faces, skeletons, marks=marks, title=title, size=size, mesh_alpha=mesh_alpha)
    img.save(buf, format="PNG", compress_level=1)  # level 1: a fifth larger than the default, faster
    return buf.getvalue()


_LAYERS = 16  # mesh shades: how many overlapping translucent layers are told apart


def _coverage(tri: np.ndarray, width: int, height: int) -> np.ndarray:
    """(height, width) int64: how many of the triangles ``tri`` (F, 3, 2) (pixel x, y) hold each pixel centre.

    Pixel (x, y) is the point (x, y). By scanlines: each triangle covers
    one span [left, right] of each pixel row it crosses (the extremes of
    its edges' crossings of that row), added to a per-row difference array
    whose running sums are the counts: the cost grows with the rows the
    triangles span, not with their pixels. Zero-area triangles hold nothing.
    """
    xs = [tri[:, k, 0] for k in range(3)]
    ys = [tri[:, k, 1] for k in range(3)]
    area = (xs[1] - xs[0]) * (ys[2] - ys[0]) - (ys[1] - ys[0]) * (xs[2] - xs[0])
    y0 = np.maximum(np.ceil(np.minimum(np.minimum(ys[0], ys[1]), ys[2])), 0).astype(np.int64)
    y1 = np.minimum(np.floor(np.maximum(np.maximum(ys[0], ys[1]), ys[2])), height - 1).astype(np.int64)
    rows = np.where(area != 0, np.maximum(y1 - y0 + 1, 0), 0)
    t = np.repeat(np.arange(len(tri)), rows)
    row = y0[t] + np.arange(len(t)) - np.repeat(np.cumsum(rows) - rows, rows)
    yy = row.astype(np.float64)
    left = np.full(len(t), np.inf)
    right = np.full(len(t), -np.inf)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        px, py, qx, qy = xs[i][t], ys[i][t], xs[j][t], ys[j][t]
        dy = qy - py
        cross = (np.minimum(py, qy) <= yy) & (yy <= np.maximum(py, qy)) & (dy != 0)
        x = px + (yy - py) * (qx - px) / np.where(dy != 0, dy, 1.0)
        left = np.where(cross, np.minimum(left, x), left)
        right = np.where(cross, np.maximum(right, x), right)
    lo = np.maximum(np.ceil(left), 0)
    hi = np.minimum(np.floor(right), width - 1)
    ok = lo <= hi
    stride = width + 1
    at = row[ok] * stride
    n = height * stride
    diff = np.bincount(at + lo[ok].astype(np.int64), minlength=n) - np.bincount(at + hi[ok].astype(np.int64) + 1,
                                                                                minlength=n)
    return np.cumsum(diff.reshape(height, stride), axis=1)[:, :width]


@functools.lru_cache(maxsize=64)
def _text_mask(text: str) -> Any:
    """An "L" mask (0 or 255) of ``text`` in PIL's default font, drawn once per distinct text."""
    from PIL import Image, ImageDraw, ImageFont

    font = ImageFont.load_default()
    _, _, right, bottom = ImageDraw.Draw(Image.new("L", (1, 1))).textbbox((0, 0), text, font=font)
    mask = Image.new("L", (max(right, 1), max(bottom, 1)), 0)
    ImageDraw.Draw(mask).text((0, 0), text, fill=255, font=font)
    return mask.point(lambda v: 255 if v >= 128 else 0)  # a palette picture has no half-inked pixels


def raster_image(vertices, faces, skeletons, *, marks=None, title: str = "", size: int = 240,
                 mesh_alpha: float = 0.2) -> Any:
    """A PIL palette ("P") image drawn flat: translucent mesh, ``skeletons`` [(joints, parents, colour)], ``marks``.

    Orthographic, Y up; the normalized frame's unit cube fills about 80% of
    the picture. The mesh is shaded by how many of its faces cover a pixel
    (each a ``mesh_alpha`` layer of grey over white, as translucent faces
    composite in any order; 15 layers and more look alike), rasterised in
    numpy rather than one PIL polygon call per face; bones and joints are
    drawn over it, marks last so they show.
    """
    from PIL import Image, ImageDraw

    cap = 14 if title else 0  # a line of text above the drawing
    width, height = size, size + cap
    k = size * 0.8

    def px(points) -> np.ndarray:
        p = np.asarray(points, float).reshape(-1, 3) @ _VIEW.T
        return np.stack([size / 2 + k * p[:, 0], cap + size / 2 - k * p[:, 1]], axis=1)

    # Palette: the mesh shades 0.._LAYERS-1 (0 is white), then black and each line colour.
    grey = np.array(_rgb(_MESH_COLOR), float)
    keep = (1.0 - mesh_alpha) ** np.arange(_LAYERS)
    shades = np.rint(255.0 * keep[:, None] + grey * (1.0 - keep[:, None])).astype(np.uint8)
    colors = [c for _, _, c in skeletons] + [MARK_COLOR]
    extra = ["#000000", *dict.fromkeys(colors)]
    index = {c: _LAYERS + i for i, c in enumerate(extra)}
    palette = shades.reshape(-1).tolist() + [v for c in extra for v in _rgb(c)]

    v = np.asarray(vertices, float)
    if len(v) and len(faces):
        tri = px(v)[np.asarray(faces, np.int64)].round(1)
        layers = np.minimum(_coverage(tri.reshape(-1, 3, 2), width, height), _LAYERS - 1).astype(np.uint8)
    else:
        layers = np.zeros((height, width), np.uint8)
    img = Image.frombytes("P", (width, height), layers.tobytes())
    img.putpalette(palette)
    draw = ImageDraw.Draw(img)
    for joints, parents, color in skeletons:
        j = px(joints).round(1)
        ink = index[color]
        for p, c in _bones(j, parents).tolist():
            draw.line([tuple(j[p]), tuple(j[c])], fill=ink, width=2)
        for x, y in j.tolist():
            draw.ellipse([x - 2, y - 2, x + 2, y + 2], fill=ink)
    if marks is not None and len(marks):
        ink = index[MARK_COLOR]
        for x, y in px(marks).round(1).tolist():
            draw.ellipse([x - 5, y - 5, x + 5, y + 5], fill=ink)
    if title:
        mask = _text_mask(title[: size // 6])
        img.paste(index["#000000"], (4, 1, 4 + mask.width, 1 + mask.height), mask)
    return img


def render_asset(
    vertices: np.ndarray,
    faces: np.ndarray,
    skeleton: tuple[np.ndarray, np.ndarray],
    *,
    marks: np.ndarray | None = None,
    title: str = "",
    size: int = 240,
    backend: str | None = None,
) -> bytes:
    """PNG bytes: the mesh, one skeleton ``(joints, parents)`` in green and ``marks`` (K, 3) in magenta.

    Inputs in the normalized frame. ``backend`` as for ``render_pair``, or "raster" (``raster_asset``).
    """
    if backend == "raster":
        return raster_asset(vertices, faces, [(skeleton[0], skeleton[1], GT_COLOR)], marks=marks, title=title,
                            size=size)
    # Thumbnails: a denser mesh and a closer camera than the gallery's, to read them small.
    return _render(vertices, faces, [(skeleton[0], skeleton[1], GT_COLOR)], title, size, backend, marks,
                   mesh_alpha=0.2, zoom=1.6)


def _render(vertices, faces, skeletons, title, size, backend, marks=None, **style) -> bytes:
    if (backend or renderer()) == "pyvista":
        try:
            return _pyvista(vertices, faces, skeletons, title, size, marks)
        except Exception:  # VTK raises many types; one bad render must not lose the page
            pass
    return _matplotlib(vertices, faces, skeletons, title, size, marks, **style)


def render_pair(
    vertices: np.ndarray,
    faces: np.ndarray,
    gt: tuple[np.ndarray, np.ndarray],
    pred: tuple[np.ndarray, np.ndarray] | None,
    *,
    title: str = "",
    size: int = 360,
    backend: str | None = None,
) -> bytes:
    """PNG bytes: the mesh, the ground truth ``(joints, parents)`` in green and the prediction in orange.

    ``pred`` None draws the ground truth only (a failed prediction).
    ``backend`` "pyvista" or "matplotlib"; default ``renderer()``.
    """
    skeletons = [(gt[0], gt[1], GT_COLOR)]
    if pred is not None:
        skeletons.append((pred[0], pred[1], PRED_COLOR))
    return _render(vertices, faces, skeletons, title, size, backend)
