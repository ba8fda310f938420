"""Pictures of a scene and a plan: the facade of ``tentacle show``.

:func:`render` writes a still picture (``.png``), an animation (``.gif``) or an
interactive 3-D page (``.html``, self-contained, works offline) of a scene, with the arm
at its start or along a plan read by :func:`planner.show.result.load_result`. The parts
can be used alone: ``planner.show.drawing`` builds what is drawn (pure data),
``planner.show.figure`` renders it with matplotlib (returns figures, never shows them)
and ``planner.show.html`` with three.js. Example::

    >>> from planner.scene.model import load_scene
    >>> from planner.show.render import render
    >>> from planner.show.result import load_result
    >>> scene = load_scene("scenes/octarm.yaml")                         # doctest: +SKIP
    >>> plan = load_result("octarm-plan.json", scene)                    # doctest: +SKIP
    >>> render(scene, plan, "octarm.png")                                # doctest: +SKIP
    PosixPath('octarm.png')
"""

from __future__ import annotations

import logging
from pathlib import Path

from planner.output.trajectory import extension_format
from planner.scene.model import Scene
from planner.show.drawing import frame_drawings, still_drawing
from planner.show.result import ShownPlan
from planner.show.view import SHOW_FORMATS, View

logger = logging.getLogger(__name__)

#: Picture formats by file extension (lower case).
#: Most frames of a GIF (a long path is subsampled evenly, the last waypoint kept).
MAX_GIF_FRAMES = 48


class ShowFormatError(ValueError):
    """An output path whose extension is not one of :data:`SHOW_FORMATS`."""


#: The camera of a picture drawn without a view of its own.
DEFAULT_VIEW = View()


def show_format(path: str | Path) -> str:
    """The format (``".png"``, ``".gif"``, ``".html"``) of ``path`` by its extension.

    Raises:
        ShowFormatError: for any other extension.
    """
    return extension_format(path, SHOW_FORMATS, "picture", ShowFormatError)


def render(scene: Scene, plan: ShownPlan | None, output: str | Path,
           view: View = DEFAULT_VIEW) -> Path:
    """Draw ``scene`` with ``plan`` (None: the start configuration) into ``output`` in the
    format of its extension; returns the path written.

    Raises:
        ShowFormatError: for an unknown extension (before anything is drawn).
        OSError: when the file cannot be written.
    """
    fmt = show_format(output)
    path = None if plan is None else plan.path
    status = None if plan is None else plan.status
    if plan is not None and len(plan.path) == 0:
        logger.warning("%s holds no path (status %s): drawing the start configuration",
                       plan.source, plan.status)
    output = Path(output)
    if fmt == ".png":
        from planner.show.figure import write_png

        drawing = still_drawing(scene, path, status=status, waypoints=view.waypoints)
        return write_png(output, drawing, elev_deg=view.elev_deg, azim_deg=view.azim_deg)
    if fmt == ".html":
        from planner.show.html import write_html

        drawing = still_drawing(scene, path, status=status, waypoints=view.waypoints)
        return write_html(output, drawing, elev_deg=view.elev_deg, azim_deg=view.azim_deg)
    from planner.show.drawing import waypoint_indices
    from planner.show.figure import gif_durations_ms, write_gif

    frames = frame_drawings(scene, path, status=status, max_frames=MAX_GIF_FRAMES)
    times = None
    if plan is not None and len(plan.path):
        times = plan.times[waypoint_indices(len(plan.path), MAX_GIF_FRAMES)]
    return write_gif(output, frames, gif_durations_ms(times, len(frames)),
                     elev_deg=view.elev_deg, azim_deg=view.azim_deg)
