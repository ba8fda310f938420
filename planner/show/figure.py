"""Matplotlib rendering of a :class:`~planner.show.drawing.Drawing`: figures, PNG, GIF.

Figures are made with :class:`matplotlib.figure.Figure` and the Agg canvas directly -- no
``pyplot``, no global state, nothing is ever shown -- so this works headless and in
threads. The 3-D axes use an orthographic projection with equal scale on x, y and z
(lengths in the picture are true to scale), axes labelled in metres. All surfaces go into
one shaded polygon collection so that matplotlib's painter's algorithm sorts obstacle and
arm faces against each other; curves and the goal marker are drawn on top.
"""

from __future__ import annotations

import io
import logging
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LightSource
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.mplot3d import Axes3D
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from planner.show.drawing import COLORS, OBSTACLE_ALPHA, Drawing, Role
from planner.show.view import DEFAULT_AZIM_DEG, DEFAULT_ELEV_DEG

logger = logging.getLogger(__name__)

#: Default picture sizes [px].
PNG_SIZE_PX = (1000, 750)
GIF_SIZE_PX = (640, 480)
DPI = 100
#: Light from the upper left of the default view, for the shading of faces.
LIGHT = LightSource(azdeg=225.0, altdeg=45.0)
#: Shortest and last-frame durations of a GIF [ms] (browsers slow frames under 20 ms).
GIF_MIN_FRAME_MS = 40
GIF_HOLD_LAST_MS = 1500


def drawing_figure(drawing: Drawing, *, size_px: tuple[int, int] = PNG_SIZE_PX,
                   dpi: int = DPI, elev_deg: float = DEFAULT_ELEV_DEG,
                   azim_deg: float = DEFAULT_AZIM_DEG) -> Figure:
    """A figure of ``drawing`` of ``size_px`` (width, height) pixels at ``dpi``, already
    drawn once (so its axes' projection is set: see :func:`axes_of`)."""
    fig = Figure(figsize=(size_px[0] / dpi, size_px[1] / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    # the legend gets a strip of its own below the axes, the title one above: neither may
    # cover the arm at small sizes
    ncol = max(1, min(len(drawing.legend), size_px[0] // 230))
    rows = -(-len(drawing.legend) // ncol)
    legend_px = 14 + 17 * rows
    fig.subplots_adjust(left=0.0, right=1.0, bottom=legend_px / size_px[1],
                        top=1.0 - 26.0 / size_px[1])
    ax: Axes3D = fig.add_subplot(projection="3d", computed_zorder=False)
    ax.set_proj_type("ortho")
    ax.view_init(elev=elev_deg, azim=azim_deg)
    lo, hi = drawing.bounds
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    # equal scale (metres are metres on every axis); a tall box is not zoomed, or it
    # would spill over the title and legend
    size = hi - lo
    ax.set_box_aspect(tuple(size), zoom=1.15 if size[2] < 0.8 * max(size[:2]) else 0.95)
    for label, axis in (("x [m]", ax.xaxis), ("y [m]", ax.yaxis), ("z [m]", ax.zaxis)):
        axis.set_label_text(label)
        axis.set_major_locator(MaxNLocator(6))
    ax.tick_params(labelsize=8)

    verts, faces, edges = [], [], []
    for surface in drawing.surfaces:
        quads = as_quads(surface.polygons)
        verts.append(quads)
        faces += [(*surface.color, surface.alpha)] * len(quads)
        # thin edges in the face colour hide the seams between opaque faces; on
        # translucent ones they would show as a grid
        edges += [(*surface.color, surface.alpha if surface.alpha >= 1.0 else 0.0)
                  ] * len(quads)
    if verts:
        ax.add_collection3d(Poly3DCollection(np.concatenate(verts), facecolors=faces,
                                             edgecolors=edges, linewidths=0.3, shade=True,
                                             lightsource=LIGHT, zorder=1))
    for curve in drawing.curves:
        p = curve.points
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color=curve.color, alpha=curve.alpha,
                linewidth=2.0, linestyle="--" if curve.dashed else "-", zorder=3)
    if drawing.goal is not None:
        g = drawing.goal
        ax.scatter([g[0]], [g[1]], [g[2]], marker="*", s=220, color=COLORS[Role.GOAL],
                   edgecolors="black", linewidths=0.6, depthshade=False, zorder=4)
    fig.suptitle(drawing.title, x=0.01, y=0.99, ha="left", va="top", fontsize=11)
    fig.legend(handles=[_legend_handle(label, role, drawing.goal is not None)
                        for label, role in drawing.legend],
               loc="lower center", ncol=ncol, fontsize=9, frameon=False,
               borderaxespad=0.3, columnspacing=1.5)
    fig.canvas.draw()
    return fig


def as_quads(polygons: Sequence[np.ndarray]) -> np.ndarray:
    """Polygons ``(p, 3)`` as one ``(N, 4, 3)`` array: quads as they are, triangles with
    their last vertex repeated, larger polygons as fans of triangles. (Matplotlib pads
    polygons of unequal length with uninitialised memory, and finds a face's normal from
    vertices 0, n/3 and 2n/3, which must differ.)"""
    out = []
    for p in polygons:
        k = len(p)
        if k == 4:
            out.append(p[None])
        elif k == 3:
            out.append(p[[0, 1, 2, 2]][None])
        else:
            fan = np.stack([np.zeros(k - 2, int), np.arange(1, k - 1), np.arange(2, k),
                            np.arange(2, k)], axis=1)
            out.append(p[fan])
    return np.concatenate(out) if out else np.zeros((0, 4, 3))


def _legend_handle(label: str, role: Role, goal_point: bool) -> Patch | Line2D:
    color = COLORS[role]
    if role is Role.GOAL and not goal_point:  # a wrap goal: its axis, dashed
        return Line2D([], [], color=color, linewidth=2.0, linestyle="--", label=label)
    if role is Role.OBSTACLE:
        return Patch(facecolor=(*color, OBSTACLE_ALPHA), edgecolor=color, label=label)
    if role is Role.GOAL:
        return Line2D([], [], color=color, marker="*", markersize=12, linestyle="none",
                      markeredgecolor="black", label=label)
    if role is Role.ARM:
        return Line2D([], [], color=color, linewidth=6.0, label=label)
    return Line2D([], [], color=color, linewidth=2.0, label=label)


def axes_of(fig: Figure) -> Axes3D:
    """The 3-D axes of a figure made by :func:`drawing_figure`."""
    (ax,) = fig.axes
    return ax  # type: ignore[return-value]


def figure_rgb(fig: Figure) -> np.ndarray:
    """The figure's pixels: ``(height, width, 3)`` uint8, row 0 at the top."""
    canvas = fig.canvas
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()  # type: ignore[attr-defined]


def png_bytes(fig: Figure) -> bytes:
    """The figure as PNG, at its own size and dpi (pixels as in :func:`figure_rgb`)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=fig.dpi)
    return buf.getvalue()


def write_png(path: str | Path, drawing: Drawing, **figure_options: object) -> Path:
    """Draw ``drawing`` (options of :func:`drawing_figure`) and write it as PNG."""
    path = Path(path)
    path.write_bytes(png_bytes(drawing_figure(drawing, **figure_options)))  # type: ignore[arg-type]
    return path


def gif_durations_ms(times: Sequence[float] | np.ndarray | None, count: int) -> list[int]:
    """Per-frame durations [ms] for ``count`` frames shown at ``times`` [s] (real time:
    each frame lasts until the next one's time, at least :data:`GIF_MIN_FRAME_MS`; the
    last lasts :data:`GIF_HOLD_LAST_MS`). Without times, 100 ms each."""
    if count == 0:
        return []
    if times is None or len(times) != count:
        steps = np.full(count - 1, 100.0)
    else:
        steps = np.diff(np.asarray(times, dtype=float)) * 1000.0
    ms = [max(GIF_MIN_FRAME_MS, round(float(s))) for s in steps]
    return [*ms, GIF_HOLD_LAST_MS]


def write_gif(path: str | Path, drawings: Sequence[Drawing],
              durations_ms: Sequence[int] | None = None, *,
              size_px: tuple[int, int] = GIF_SIZE_PX, elev_deg: float = DEFAULT_ELEV_DEG,
              azim_deg: float = DEFAULT_AZIM_DEG) -> Path:
    """An animated GIF, one frame per drawing, looping; frame ``i`` lasts
    ``durations_ms[i]`` (default 100 ms each)."""
    from PIL import Image

    if not drawings:
        raise ValueError("a GIF needs at least one frame")
    durations = list(durations_ms) if durations_ms is not None else [100] * len(drawings)
    if len(durations) != len(drawings):
        raise ValueError(f"{len(durations)} durations for {len(drawings)} frames")
    rgbs = [figure_rgb(drawing_figure(d, size_px=size_px, elev_deg=elev_deg,
                                      azim_deg=azim_deg)) for d in drawings]
    palette = _palette(rgbs[0])
    frames = [Image.fromarray(rgb).quantize(palette=palette, dither=Image.Dither.NONE)
              for rgb in rgbs]
    path = Path(path)
    frames[0].save(path, format="GIF", save_all=True, append_images=frames[1:],
                   duration=durations, loop=0, optimize=True, disposal=1)
    logger.info("wrote %s: %d frames", path, len(frames))
    return path


def _palette(rgb: np.ndarray):  # -> PIL.Image.Image in mode "P"
    """One 256-colour palette for every frame (no flicker between frames), from the first
    frame and every role colour in 16 shades: colours that cover few pixels, such as the
    tip path's, must not be merged into their neighbours."""
    from PIL import Image

    shades = np.linspace(0.35, 1.0, 16)
    strip = np.array([[np.array(c) * f for f in shades] for c in COLORS.values()])
    strip = np.round(np.clip(strip, 0, 1) * 255).astype(np.uint8)
    side = np.repeat(np.repeat(strip, 8, axis=0), 8, axis=1)  # enough pixels to count
    height = max(rgb.shape[0], side.shape[0])
    canvas = np.full((height, rgb.shape[1] + side.shape[1], 3), 255, dtype=np.uint8)
    canvas[:rgb.shape[0], :rgb.shape[1]] = rgb
    canvas[:side.shape[0], rgb.shape[1]:] = side
    return Image.fromarray(canvas).quantize(colors=256, method=Image.Quantize.MEDIANCUT,
                                            dither=Image.Dither.NONE)
