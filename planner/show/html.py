"""An interactive 3-D page of a :class:`~planner.show.drawing.Drawing`, working offline.

The page is trimesh's three.js viewer (``trimesh.viewer.notebook.scene_to_html``): one
HTML file with three.js, its glTF loader and trackball controls inlined and the geometry
embedded as a base64 GLB -- no script or file is fetched from anywhere, so it opens from a
disk without a network. (Plotly's ``to_html(include_plotlyjs=True)`` would also be
self-contained, but adds a script of several MB and a dependency; trimesh is already one.)

The viewer's own conventions shape this module: it shows the glTF camera, keeps the
camera's ``up`` as viewer +y and aims it at the centre of the geometry's bounding box. So
world coordinates (z up) are turned into viewer coordinates (y up) by
:data:`VIEWER_FROM_WORLD`, and :func:`page_camera` aims at exactly that centre; a page's
first view is then the camera it reports. Curves become thin tubes (WebGL draws lines one
pixel wide). A small title and legend are laid over the top left corner.
"""

from __future__ import annotations

import html
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planner.geometry.polyline import even_along
from planner.show.drawing import COLORS, Curve, Drawing, Role
from planner.show.geometry import fan_triangles, sphere_polygons, tube_polygons

#: Rotation taking world coordinates (z up) to the viewer's (y up): (x, y, z) -> (x, z, -y).
VIEWER_FROM_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
#: Vertical field of view of the page's camera [deg].
FOV_Y_DEG = 40.0
#: Aspect (width / height) the first view is framed for; the page keeps the vertical field
#: of view when the window has another shape.
DEFAULT_ASPECT = 4.0 / 3.0
#: Radius of curve tubes and of the goal marker, as fractions of the view's diagonal.
CURVE_RADIUS_FRACTION = 0.002
GOAL_MARKER_FRACTION = 0.008
#: Dash length of dashed curves, as a fraction of the view's diagonal.
DASH_FRACTION = 0.02
#: Where the legend sits: fixed size, top left, so it never covers the middle of the view.
LEGEND_BOX_PX = (260, 150)


@dataclass(frozen=True)
class PageCamera:
    """The first view of a page, in world coordinates.

    Attributes:
        position: ``(3,)`` camera position [m]. target: ``(3,)`` point it looks at [m]
            (the centre of the geometry's bounding box). up: ``(3,)`` unit vector that is
            up on screen (world +z). fov_y_deg: vertical field of view [deg].
    """

    position: np.ndarray
    target: np.ndarray
    up: np.ndarray
    fov_y_deg: float


def _u8(color: tuple[float, float, float], alpha: float) -> np.ndarray:
    return np.round(np.array([*color, alpha]) * 255).astype(np.uint8)


def _curve_polygons(curve: Curve, radius: float, dash: float) -> list[np.ndarray]:
    """A curve as a tube of ``radius`` [m]; dashed curves as tubes ``dash`` [m] long with
    gaps as long."""
    p = np.asarray(curve.points, dtype=float)
    if len(p) < 2:
        return []
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    if arc[-1] <= 0:
        return []
    pts = even_along(p, max(2, math.ceil(arc[-1] / (dash / 4))) + 1)
    pieces = [pts] if not curve.dashed else [
        pts[i:i + 5] for i in range(0, len(pts) - 1, 8)]
    out: list[np.ndarray] = []
    for piece in pieces:
        if len(piece) < 2:
            continue
        t = np.gradient(piece, axis=0)
        norms = np.linalg.norm(t, axis=1, keepdims=True)
        if np.any(norms <= 0):
            continue
        out += tube_polygons(piece, t / norms, radius, sides=8)
    return out


def page_scene(drawing: Drawing):  # -> trimesh.Scene (import deferred)
    """The drawing as a trimesh scene in viewer coordinates (see the module doc): one
    mesh per surface and curve, plus a goal marker; PBR materials in the role colours,
    translucent surfaces alpha-blended, lit partly by their own emission so no side is
    black."""
    import trimesh
    from trimesh.visual.material import PBRMaterial

    diagonal = float(np.linalg.norm(drawing.bounds[1] - drawing.bounds[0]))
    items: list[tuple[str, list[np.ndarray], tuple[float, float, float], float]] = [
        (s.label, list(s.polygons), s.color, s.alpha) for s in drawing.surfaces]
    items += [(c.label, _curve_polygons(c, CURVE_RADIUS_FRACTION * diagonal,
                                        DASH_FRACTION * diagonal), c.color, c.alpha)
              for c in drawing.curves]
    if drawing.goal is not None:
        marker = [p + drawing.goal for p in sphere_polygons(GOAL_MARKER_FRACTION * diagonal)]
        items.append(("goal", marker, COLORS[Role.GOAL], 1.0))
    scene = trimesh.Scene()
    for i, (label, polygons, color, alpha) in enumerate(items):
        if not polygons:
            continue
        vertices, faces = fan_triangles(polygons)
        mesh = trimesh.Trimesh(vertices @ VIEWER_FROM_WORLD.T, faces, process=False)
        c = np.asarray(color)
        mesh.visual = trimesh.visual.TextureVisuals(material=PBRMaterial(
            name=label, baseColorFactor=_u8(tuple(0.75 * c), alpha),
            emissiveFactor=0.35 * c, metallicFactor=0.0, roughnessFactor=0.9,
            doubleSided=True, alphaMode="BLEND" if alpha < 1.0 else "OPAQUE"))
        scene.add_geometry(mesh, geom_name=f"{i:03d} {label}")
    return scene


def page_camera(scene, *, elev_deg: float, azim_deg: float,  # scene: trimesh.Scene
                aspect: float = DEFAULT_ASPECT, fov_y_deg: float = FOV_Y_DEG) -> PageCamera:
    """The camera that frames ``scene`` (from :func:`page_scene`) seen from elevation and
    azimuth [deg] (matplotlib's convention, as in the PNG), aimed at the centre of its
    bounding box, far enough that the bounding sphere fits a window of ``aspect``."""
    lo, hi = np.asarray(scene.bounds, dtype=float)
    target_viewer = (lo + hi) / 2.0
    radius = float(np.linalg.norm(hi - lo)) / 2.0
    half_y = math.radians(fov_y_deg) / 2.0
    half = min(half_y, math.atan(math.tan(half_y) * aspect))
    distance = radius / math.sin(half)
    e, a = math.radians(elev_deg), math.radians(azim_deg)
    direction = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
    target = VIEWER_FROM_WORLD.T @ target_viewer
    return PageCamera(position=target + distance * direction, target=target,
                      up=np.array([0.0, 0.0, 1.0]), fov_y_deg=fov_y_deg)


def _camera_transform_viewer(camera: PageCamera) -> np.ndarray:
    """``(4, 4)`` pose of the camera in viewer coordinates (glTF: it looks along its -z,
    +y up), built like three.js's ``lookAt`` so the viewer does not turn it."""
    eye = VIEWER_FROM_WORLD @ camera.position
    target = VIEWER_FROM_WORLD @ camera.target
    up = VIEWER_FROM_WORLD @ camera.up
    z = eye - target
    z /= np.linalg.norm(z)
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def _overlay(drawing: Drawing) -> str:
    """The title and legend as an HTML block (top left, fixed size)."""
    rows = []
    for label, role in drawing.legend:
        r, g, b = (round(255 * v) for v in COLORS[role])
        rows.append(f'<div><span style="display:inline-block;width:14px;height:10px;'
                    f'margin-right:6px;background:rgb({r},{g},{b})"></span>'
                    f'{html.escape(label)}</div>')
    w, h = LEGEND_BOX_PX
    return (f'<div id="tentacle-legend" style="position:absolute;top:8px;left:8px;'
            f'width:{w - 16}px;max-height:{h - 16}px;overflow:hidden;padding:4px 6px;'
            f'font:12px sans-serif;color:#222;background:rgba(255,255,255,0.85);'
            f'pointer-events:none"><div style="font-weight:bold;margin-bottom:3px">'
            f'{html.escape(drawing.title)}</div>{"".join(rows)}<div style="color:#666;'
            f'margin-top:3px">drag: turn, scroll: zoom, right-drag: pan</div></div>')


def drawing_html(drawing: Drawing, *, elev_deg: float, azim_deg: float,
                 aspect: float = DEFAULT_ASPECT) -> tuple[str, PageCamera]:
    """The page of ``drawing`` and the camera of its first view.

    Raises:
        RuntimeError: trimesh's viewer template has changed so that the legend cannot be
            placed (a new trimesh: this module needs updating).
    """
    from trimesh.scene.cameras import Camera
    from trimesh.viewer.notebook import scene_to_html

    scene = page_scene(drawing)
    camera = page_camera(scene, elev_deg=elev_deg, azim_deg=azim_deg, aspect=aspect)
    fov_x = math.degrees(2 * math.atan(math.tan(math.radians(camera.fov_y_deg) / 2) * aspect))
    scene.camera = Camera(fov=(fov_x, camera.fov_y_deg), z_near=0.001, z_far=1000.0)
    scene.camera_transform = _camera_transform_viewer(camera)
    page = scene_to_html(scene)
    for old, new in (("<title>trimesh: threejs viewer</title>",
                      f"<title>{html.escape(drawing.title)}</title>"),
                     ("<body>", "<body>" + _overlay(drawing))):
        if page.count(old) != 1:
            raise RuntimeError(f"trimesh's viewer template has no single {old!r}: cannot "
                               "label the page (trimesh changed; update planner.show.html)")
        page = page.replace(old, new)
    return page, camera


def write_html(path: str | Path, drawing: Drawing, *, elev_deg: float, azim_deg: float
               ) -> Path:
    """Write the page of ``drawing`` (UTF-8)."""
    path = Path(path)
    page, _ = drawing_html(drawing, elev_deg=elev_deg, azim_deg=azim_deg)
    path.write_text(page, encoding="utf-8")
    return path
