"""The pictures of ``tentacle show``: PNG and GIF (planner/show/figure.py) read back as
pixels, and the HTML page (planner/show/html.py) rendered by headless Chromium.

A scene with one box at a known place and an arm in a known configuration is drawn; its
backbone and the box's corners are projected into the image -- with matplotlib's own axes
transform for the PNG, with a pinhole camera built from the page's reported camera for the
HTML -- and the pixels of each role's colour (found by hue) must lie where the projection
says, and nowhere else.
"""

from __future__ import annotations

import colorsys
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest
from matplotlib.path import Path as MplPath
from mpl_toolkits.mplot3d import proj3d
from PIL import Image

from planner.scene.model import Scene, scene_from_dict
from planner.show.drawing import COLORS, Role, frame_drawings, still_drawing
from planner.show.figure import (
    axes_of,
    drawing_figure,
    figure_rgb,
    gif_durations_ms,
    png_bytes,
    write_gif,
)
from planner.show.html import LEGEND_BOX_PX, PageCamera, drawing_html

BOX_CENTRE = np.array([-0.25, 0.0, 0.15])
BOX_SIZE = 0.12


def make_scene(obstacles: bool = True) -> Scene:
    """Two sections from the origin along +z; the second bent towards +x (3 1/m); a box
    on the other side, clear of the arm in the default view."""
    return scene_from_dict({
        "version": 1, "name": "pixels",
        "robot": {"sections": [
            {"length": {"min": 0.1, "max": 0.4}, "diameter": 0.05,
             "actuation": {"kind": "cables", "count": 3, "offset": 0.015,
                           "tension": {"min": 0, "max": 60}}},
            {"length": {"min": 0.1, "max": 0.4}, "diameter": 0.04,
             "actuation": {"kind": "cables", "count": 3, "offset": 0.01,
                           "tension": {"min": 0, "max": 60}}}]},
        "start": [{"length": 0.3}, {"length": 0.3, "curvature": 3.0, "direction": 0}],
        "obstacles": [{"name": "box", "kind": "box", "size": [BOX_SIZE] * 3,
                       "position": BOX_CENTRE.tolist()}] if obstacles else [],
        "goal": {"kind": "reach", "position": [0.3, 0.0, 0.1], "tolerance": 0.01},
    })


def backbone(scene: Scene, q: np.ndarray | None = None) -> np.ndarray:
    """``(N, 3)`` backbone points of ``q`` (default the start)."""
    q = np.asarray(scene.start if q is None else q, dtype=float)
    pts, _ = scene.robot.backbone(q, 30)
    return np.asarray(pts).reshape(-1, 3)


def box_corners() -> np.ndarray:
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    return BOX_CENTRE + signs * BOX_SIZE / 2


def role_mask(rgb: np.ndarray, role: Role) -> np.ndarray:
    """Pixels whose hue is the role colour's (within 15 deg) and that are clearly coloured:
    shading keeps the hue, translucency over white keeps it too."""
    h0 = colorsys.rgb_to_hsv(*COLORS[role])[0]
    x = rgb.astype(float) / 255.0
    mx, mn = x.max(axis=-1), x.min(axis=-1)
    chroma = mx - mn
    r, g, b = x[..., 0], x[..., 1], x[..., 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        h = np.where(mx == r, ((g - b) / chroma) % 6,
                     np.where(mx == g, (b - r) / chroma + 2, (r - g) / chroma + 4)) / 6.0
    dh = np.abs((h - h0 + 0.5) % 1.0 - 0.5)
    min_chroma = 0.25 if role is Role.ARM else 0.12
    return (chroma >= min_chroma) & (dh < 15 / 360) & (mx > 0.2)


def near(mask: np.ndarray, pixels: np.ndarray, radius: float) -> np.ndarray:
    """For each ``(col, row)`` pixel, whether ``mask`` holds within ``radius`` px of it."""
    rows, cols = np.nonzero(mask)
    found = np.zeros(len(pixels), dtype=bool)
    for i, (c, r) in enumerate(pixels):
        found[i] = np.any((cols - c) ** 2 + (rows - r) ** 2 <= radius ** 2)
    return found


def distance_to_polyline(pixels: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Distance [px] of each ``(col, row)`` pixel to the polyline ``line`` ``(M, 2)``."""
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.clip(np.einsum("pmk,mk->pm", pixels[:, None] - a, ab) /
                np.maximum(np.einsum("mk,mk->m", ab, ab), 1e-12), 0, 1)
    closest = a + t[..., None] * ab
    return np.min(np.linalg.norm(pixels[:, None] - closest, axis=-1), axis=1)


def inside_hull(pixels: np.ndarray, corners: np.ndarray, grow: float) -> np.ndarray:
    """Whether each pixel is within ``grow`` px of the convex hull of ``corners``."""
    from scipy.spatial import ConvexHull

    hull = corners[ConvexHull(corners).vertices]
    return MplPath(hull).contains_points(pixels, radius=grow) | \
        MplPath(hull[::-1]).contains_points(pixels, radius=grow)


def mask_pixels(mask: np.ndarray) -> np.ndarray:
    rows, cols = np.nonzero(mask)
    return np.stack([cols, rows], axis=1).astype(float)


# ---- PNG ----
def png_projection(fig, points: np.ndarray) -> np.ndarray:
    """``(N, 2)`` pixel ``(col, row)`` of world points, by the figure's own 3-D transform."""
    ax = axes_of(fig)
    x, y, _ = proj3d.proj_transform(points[:, 0], points[:, 1], points[:, 2], ax.get_proj())
    xy = ax.transData.transform(np.stack([x, y], axis=1))
    height = fig.canvas.get_width_height()[1]
    return np.stack([xy[:, 0], height - xy[:, 1]], axis=1)


def png_pixels(fig) -> np.ndarray:
    rgb = np.asarray(Image.open(__import__("io").BytesIO(png_bytes(fig))).convert("RGB"))
    assert rgb.shape[:2] == fig.canvas.get_width_height()[::-1]
    return rgb


def legend_box(fig) -> tuple[float, float, float, float]:
    """The legend's area as (col0, row0, col1, row1) pixels."""
    (legend,) = fig.legends
    bb = legend.get_window_extent()
    height = fig.canvas.get_width_height()[1]
    return bb.x0 - 2, height - bb.y1 - 2, bb.x1 + 2, height - bb.y0 + 2


def outside(pixels: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray:
    c0, r0, c1, r1 = box
    return ~((pixels[:, 0] >= c0) & (pixels[:, 0] <= c1) & (pixels[:, 1] >= r0) &
             (pixels[:, 1] <= r1))


def tube_radius_px(project, points: np.ndarray, radius: float) -> float:
    """Largest on-screen length of ``radius`` metres near ``points`` (any direction)."""
    out = 0.0
    for e in np.eye(3):
        d = np.linalg.norm(project(points + radius * e) - project(points), axis=1)
        out = max(out, float(d.max()))
    return out


def test_png_shows_the_arm_and_the_box_where_they_project():
    scene = make_scene()
    fig = drawing_figure(still_drawing(scene), size_px=(800, 600))
    rgb = png_pixels(fig)
    np.testing.assert_array_equal(rgb, figure_rgb(fig))  # the PNG is the figure
    legend = legend_box(fig)
    arm = role_mask(rgb, Role.ARM)
    box = role_mask(rgb, Role.OBSTACLE)

    spine = png_projection(fig, backbone(scene))
    r_px = tube_radius_px(lambda p: png_projection(fig, p), backbone(scene), 0.025)
    assert r_px > 3  # the tube is a few pixels wide at this size
    # arm-coloured pixels at every backbone point, and only around the backbone
    assert near(arm, spine, 2.0).all()
    arm_px = mask_pixels(arm)
    arm_px = arm_px[outside(arm_px, legend)]
    assert len(arm_px) > 500
    assert distance_to_polyline(arm_px, spine).max() <= r_px + 2.0

    corners = png_projection(fig, box_corners())
    centre = png_projection(fig, BOX_CENTRE[None])
    assert near(box, centre, 2.0).all()
    box_px = mask_pixels(box)
    box_px = box_px[outside(box_px, legend)]
    assert len(box_px) > 500
    assert inside_hull(box_px, corners, grow=2.0).all()
    # and the arm is not inside the box's picture: no arm colour there
    assert not inside_hull(arm_px, corners, grow=-2.0).any()


def test_png_without_obstacles_has_no_obstacle_colour():
    scene = make_scene(obstacles=False)
    fig = drawing_figure(still_drawing(scene), size_px=(640, 480))
    rgb = png_pixels(fig)
    assert not role_mask(rgb, Role.OBSTACLE).any()
    spine = png_projection(fig, backbone(scene))
    assert near(role_mask(rgb, Role.ARM), spine, 2.0).all()
    # the goal's star is drawn at the goal
    goal = png_projection(fig, np.array([[0.3, 0.0, 0.1]]))
    assert near(role_mask(rgb, Role.GOAL), goal, 3.0).all()


def test_gif_frames_follow_the_path(tmp_path):
    scene = make_scene()
    start = np.array(scene.start)
    path = np.stack([start * [1, 0, 0] + [[0, 0, 0], [0, -3 + 6 * f, 0]]
                     for f in (0.0, 0.5, 1.0)])
    path[:, :, 0] = start[:, 0]
    frames = frame_drawings(scene, path, status="solved")
    out = write_gif(tmp_path / "a.gif", frames, gif_durations_ms([0.0, 0.2, 0.5], 3),
                    size_px=(400, 300))
    im = Image.open(out)
    assert im.n_frames == 3
    durations = []
    for k in range(3):
        im.seek(k)
        durations.append(im.info["duration"])
        rgb = np.asarray(im.convert("RGB"))
        fig = drawing_figure(frames[k], size_px=(400, 300))
        spine = png_projection(fig, backbone(scene, path[k]))
        assert near(role_mask(rgb, Role.ARM), spine[::3], 2.0).all(), f"frame {k}"
    assert durations == [200, 300, 1500]


# ---- HTML in headless Chromium ----
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync",
                  "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                  "--hide-scrollbars", "--force-device-scale-factor=1")
WINDOW = (800, 600)


def chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.fail("chromium is not installed: these tests need Debian's chromium "
                    "(apt-get install chromium; .ci/run installs it)")
    return exe


def screenshot(html_path: Path, size: tuple[int, int] = WINDOW) -> np.ndarray:
    """Render a page in headless Chromium (software WebGL) and return its pixels."""
    exe = chromium()
    with tempfile.TemporaryDirectory() as profile:
        shot = Path(profile) / "shot.png"
        cmd = [exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}/ud",
               f"--window-size={size[0]},{size[1]}", "--virtual-time-budget=8000",
               f"--screenshot={shot}", html_path.resolve().as_uri()]
        try:
            run = subprocess.run(cmd, capture_output=True, text=True, timeout=120,
                                 stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired:
            pytest.fail("chromium did not finish the screenshot within 120 s")
        assert shot.exists(), f"chromium wrote no screenshot: {run.stderr[-2000:]}"
        rgb = np.asarray(Image.open(shot).convert("RGB"))
    assert rgb.shape[:2] == (size[1], size[0])
    return rgb


def page_projection(camera: PageCamera, points: np.ndarray,
                    size: tuple[int, int] = WINDOW) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole projection of world points: ``(N, 2)`` pixels and ``(N,)`` depths [m]."""
    z = camera.position - camera.target
    z /= np.linalg.norm(z)
    x = np.cross(camera.up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    rel = points - camera.position
    cam = np.stack([rel @ x, rel @ y, rel @ z], axis=1)
    depth = -cam[:, 2]
    f = size[1] / 2 / np.tan(np.radians(camera.fov_y_deg) / 2)  # px, vertical fov
    col = size[0] / 2 + f * cam[:, 0] / depth
    row = size[1] / 2 - f * cam[:, 1] / depth
    return np.stack([col, row], axis=1), depth


def page(tmp_path: Path, scene: Scene) -> tuple[np.ndarray, PageCamera]:
    text, camera = drawing_html(still_drawing(scene), elev_deg=22.0, azim_deg=-60.0,
                                aspect=WINDOW[0] / WINDOW[1])
    assert "<script src" not in text and "<link" not in text  # nothing fetched
    path = tmp_path / "page.html"
    path.write_text(text, encoding="utf-8")
    return screenshot(path), camera


def test_html_page_draws_the_arm_and_the_box_where_they_project(tmp_path):
    scene = make_scene()
    rgb, camera = page(tmp_path, scene)
    legend = (0, 0, LEGEND_BOX_PX[0], LEGEND_BOX_PX[1])
    arm = role_mask(rgb, Role.ARM)
    box = role_mask(rgb, Role.OBSTACLE)

    spine, depth = page_projection(camera, backbone(scene))
    f = WINDOW[1] / 2 / np.tan(np.radians(camera.fov_y_deg) / 2)
    r_px = 0.025 * f / depth.min()
    assert near(arm, spine, 2.0).mean() > 0.95
    arm_px = mask_pixels(arm)
    arm_px = arm_px[outside(arm_px, legend)]
    assert len(arm_px) > 300
    assert distance_to_polyline(arm_px, spine).max() <= r_px + 3.0

    corners, _ = page_projection(camera, box_corners())
    centre, _ = page_projection(camera, BOX_CENTRE[None])
    assert near(box, centre, 2.0).all()
    box_px = mask_pixels(box)
    box_px = box_px[outside(box_px, legend)]
    assert len(box_px) > 300
    assert inside_hull(box_px, corners, grow=3.0).all()


def test_html_page_without_obstacles_has_no_obstacle_colour(tmp_path):
    scene = make_scene(obstacles=False)
    rgb, camera = page(tmp_path, scene)
    assert not role_mask(rgb, Role.OBSTACLE).any()
    spine, _ = page_projection(camera, backbone(scene))
    assert near(role_mask(rgb, Role.ARM), spine, 2.0).mean() > 0.95
