"""What ``tentacle show`` draws, independent of how: a :class:`Drawing` of a scene and a plan.

A drawing is plain data -- coloured surfaces (polygons in world coordinates [m]), curves,
a goal marker, the box in view and a title -- built by pure functions from a
:class:`~planner.scene.model.Scene` and a path. The renderers (``planner.show.figure`` for PNG and
GIF, ``planner.show.html`` for the interactive page) only turn it into pixels.

Colours are fixed per role (:data:`COLORS`) so that pictures read the same everywhere and
tests can find each role by its hue.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from kinematics.robot import Robot
from planner.scene.model import ReachGoal, Scene, WrapGoal
from planner.show.geometry import (
    Polygon,
    clip_polygons,
    grow_bounds,
    intersect_bounds,
    polygons_bounds,
    shape_polygons,
    sphere_polygons,
    split_polygons,
    tube_polygons,
)
from planner.show.view import DEFAULT_WAYPOINTS

#: Backbone samples per section of a drawn arm.
POINTS_PER_SECTION = 16
#: Obstacle faces are split into cells of at most this fraction of the view's size.
CELL_FRACTION = 1.0 / 16.0
#: Margin around the arm and the goal, as a fraction of the arm's longest reach: obstacles
#: are cut to this box (a 3 m floor must not shrink a 1 m arm to a few pixels).
VIEW_MARGIN = 0.3


class Role(enum.StrEnum):
    """What a drawn thing is; it sets the colour."""

    OBSTACLE = "obstacle"
    ARM = "arm"
    GOAL = "goal"
    TIP_PATH = "tip path"


#: RGB colour per role, components in [0, 1]: hues far apart (orange arm, blue obstacles,
#: green goal, purple tip path) so each stays recognisable when shaded or translucent.
COLORS: dict[Role, tuple[float, float, float]] = {
    Role.ARM: (0.910, 0.349, 0.047),       # #e8590c
    Role.OBSTACLE: (0.231, 0.424, 0.839),  # #3b6cd6
    Role.GOAL: (0.184, 0.620, 0.267),      # #2f9e44
    Role.TIP_PATH: (0.545, 0.180, 0.737),  # #8b2ebc
}
#: Opacity of obstacles: the arm stays visible behind them.
OBSTACLE_ALPHA = 0.35


@dataclass(frozen=True)
class Surface:
    """Polygons ``(p, 3)`` [m, world] of one drawn solid, in one colour and opacity."""

    label: str
    role: Role
    polygons: tuple[Polygon, ...]
    color: tuple[float, float, float]
    alpha: float = 1.0


@dataclass(frozen=True)
class Curve:
    """A polyline ``points`` ``(N, 3)`` [m, world]; ``dashed`` for what is still ahead."""

    label: str
    role: Role
    points: np.ndarray
    color: tuple[float, float, float]
    alpha: float = 1.0
    dashed: bool = False


@dataclass(frozen=True)
class Drawing:
    """Everything one picture shows.

    Attributes:
        title: one line naming the scene and what is shown.
        surfaces: obstacles, arms and the goal's tolerance ball, in drawing order.
        curves: the tip path (and a wrap goal's axis).
        goal: ``(3,)`` goal point [m] to mark, or None (a wrap goal has no point).
        bounds: ``(2, 3)`` rows min, max [m]: the box in view; every surface lies in it.
        legend: ``(label, role)`` entries, one per kind of thing shown.
    """

    title: str
    surfaces: tuple[Surface, ...]
    curves: tuple[Curve, ...]
    goal: np.ndarray | None
    bounds: np.ndarray
    legend: tuple[tuple[str, Role], ...]


# ---- pieces ----
def arm_points(robot: Robot, path: np.ndarray,
               points_per_section: int = POINTS_PER_SECTION) -> tuple[np.ndarray, np.ndarray]:
    """Backbone points and unit tangents of every configuration of ``path``
    ``(K, n_sections, 3)``: two ``(K, n_sections, m, 3)`` arrays [m, world]."""
    pts, tans = robot.backbone(np.asarray(path, dtype=float), points_per_section)
    return np.ascontiguousarray(pts), np.ascontiguousarray(tans)


def arm_surface(robot: Robot, points: np.ndarray, tangents: np.ndarray, label: str,
                alpha: float = 1.0) -> Surface:
    """The arm of one configuration as tubes of each section's diameter, around backbone
    ``points`` and ``tangents`` ``(n_sections, m, 3)`` [m, world], all in the arm's
    colour."""
    polygons: list[Polygon] = []
    for k, sec in enumerate(robot.sections):
        polygons += tube_polygons(points[k], tangents[k], sec.diameter / 2.0)
    return Surface(label, Role.ARM, tuple(polygons), COLORS[Role.ARM], alpha)


def tip_positions(points: np.ndarray) -> np.ndarray:
    """``(K, 3)`` tip positions from backbone points ``(K, n_sections, m, 3)``."""
    return points[:, -1, -1, :]


def view_bounds(scene: Scene, points: np.ndarray) -> np.ndarray:
    """``(2, 3)`` box in view [m]: around the drawn arms ``points`` ``(..., 3)``, the base
    and a reach goal (grown by the arm's thickness), plus every obstacle's part within
    :data:`VIEW_MARGIN` of the arm's longest reach of that -- so a 3 m floor does not
    shrink a 1 m arm to a few pixels, and the view is never mostly empty."""
    robot = scene.robot
    reach = robot.max_length
    keep = [np.asarray(points, dtype=float).reshape(-1, 3), robot.T_world_base[None, :3, 3]]
    if isinstance(scene.goal, ReachGoal):
        keep.append(np.asarray(scene.goal.position, dtype=float)[None])
    core = np.concatenate(keep)
    # room around the backbone for the arm's radius and some air
    pad = max(sec.diameter for sec in robot.sections) + 0.02 * reach
    core_box = grow_bounds(np.stack([core.min(axis=0), core.max(axis=0)]), pad)
    outer = grow_bounds(core_box, VIEW_MARGIN * reach)
    boxes = [core_box]
    for shape in scene.obstacles:
        inside = intersect_bounds(polygons_bounds(shape_polygons(shape)), outer)
        if inside is not None:
            boxes.append(inside)
    return np.stack([np.min([b[0] for b in boxes], axis=0),
                     np.max([b[1] for b in boxes], axis=0)])


def obstacle_surfaces(scene: Scene, bounds: np.ndarray) -> tuple[Surface, ...]:
    """Every obstacle, cut to ``bounds`` ``(2, 3)``; obstacles wholly outside are left
    out."""
    cell = float(np.max(bounds[1] - bounds[0])) * CELL_FRACTION
    out = []
    for shape in scene.obstacles:
        polygons = split_polygons(clip_polygons(shape_polygons(shape), bounds), cell)
        if polygons:
            out.append(Surface(shape.name, Role.OBSTACLE, tuple(polygons),
                               COLORS[Role.OBSTACLE], OBSTACLE_ALPHA))
    return tuple(out)


def goal_items(scene: Scene, bounds: np.ndarray
               ) -> tuple[tuple[Surface, ...], tuple[Curve, ...], np.ndarray | None, str]:
    """The goal's surfaces (a reach goal's tolerance ball), curves (a wrap goal's axis
    across the view), point to mark and legend label."""
    goal = scene.goal
    if isinstance(goal, ReachGoal):
        centre = np.asarray(goal.position, dtype=float)
        ball = [p + centre for p in sphere_polygons(goal.tolerance)]
        surface = Surface("goal tolerance", Role.GOAL, tuple(ball), COLORS[Role.GOAL], 0.35)
        label = f"goal (within {goal.tolerance * 1000:.3g} mm)"
        return (surface,), (), centre, label
    if isinstance(goal, WrapGoal):
        half = float(np.linalg.norm(bounds[1] - bounds[0]))
        axis = np.stack([goal.axis_point - half * goal.axis_direction,
                         goal.axis_point + half * goal.axis_direction])
        axis = _clip_segment(axis, bounds)
        curves = () if axis is None else (
            Curve("wrap axis", Role.GOAL, axis, COLORS[Role.GOAL], 1.0, dashed=True),)
        label = f"goal: wrap {math.degrees(goal.angle):.0f} deg about {goal.object}"
        return (), curves, None, label
    raise TypeError(f"cannot draw a goal of type {type(goal).__name__}")


def _clip_segment(ends: np.ndarray, bounds: np.ndarray) -> np.ndarray | None:
    """The part of the segment ``ends`` ``(2, 3)`` inside ``bounds`` (Liang-Barsky)."""
    p, d = ends[0], ends[1] - ends[0]
    t0, t1 = 0.0, 1.0
    for axis in range(3):
        for bound, sign in ((bounds[0][axis], -1.0), (bounds[1][axis], 1.0)):
            denom = sign * d[axis]
            dist = sign * (bound - p[axis])
            if abs(denom) < 1e-15:
                if dist < 0:
                    return None
                continue
            t = dist / denom
            if denom > 0:
                t1 = min(t1, t)
            else:
                t0 = max(t0, t)
    return None if t0 >= t1 else np.stack([p + t0 * d, p + t1 * d])


def waypoint_indices(k: int, count: int) -> np.ndarray:
    """``min(count, k)`` indices into ``k`` waypoints, evenly spread, first and last
    included (``count >= 1``; one index is the last waypoint)."""
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    if k == 0:
        return np.zeros(0, dtype=int)
    if count == 1:
        return np.array([k - 1])
    return np.unique(np.round(np.linspace(0, k - 1, min(count, k))).astype(int))


# ---- whole pictures ----
def _title(scene: Scene, status: str | None, what: str) -> str:
    head = scene.name if status is None else f"{scene.name}: {status}"
    return f"{head} -- {what}"


def still_drawing(scene: Scene, path: np.ndarray | None = None, *, status: str | None = None,
                  waypoints: int = DEFAULT_WAYPOINTS) -> Drawing:
    """One picture: obstacles, the goal, the arm at ``waypoints`` configurations of
    ``path`` ``(K, n_sections, 3)`` (more opaque towards the end; the last solid) and the
    tip path. Without a path (None or ``K == 0``) the arm is drawn at the scene's start.

    ``status`` (e.g. ``"solved"``) goes into the title.
    """
    robot = scene.robot
    q = _path_or_start(scene, path)
    planned = path is not None and len(path) > 0
    points, tangents = arm_points(robot, q)
    bounds = view_bounds(scene, points)
    picks = waypoint_indices(len(q), waypoints) if planned else np.array([0])
    arms = []
    for i, k in enumerate(picks):
        last = i == len(picks) - 1
        alpha = 1.0 if last else 0.2 + 0.3 * i / max(1, len(picks) - 1)
        label = (f"arm at waypoint {k + 1} of {len(q)}" if planned else "arm at the start")
        arms.append(arm_surface(robot, points[k], tangents[k], label, alpha))
    goal_surfaces, goal_curves, goal_point, goal_label = goal_items(scene, bounds)
    curves = list(goal_curves)
    legend: list[tuple[str, Role]] = []
    if planned:
        curves.append(Curve("tip path", Role.TIP_PATH, tip_positions(points),
                            COLORS[Role.TIP_PATH]))
        legend.append((f"arm at {len(picks)} of {len(q)} waypoints", Role.ARM))
        legend.append(("tip path", Role.TIP_PATH))
        what = f"{len(q)} waypoints, {len(picks)} drawn"
    else:
        legend.append(("arm at the start", Role.ARM))
        what = "start configuration" if path is None else "no path: start configuration"
    obstacles = obstacle_surfaces(scene, bounds)
    if obstacles:
        legend.append((f"obstacle{'s' * (len(obstacles) != 1)}", Role.OBSTACLE))
    legend.append((goal_label, Role.GOAL))
    return Drawing(_title(scene, status, what), (*obstacles, *goal_surfaces, *arms),
                   tuple(curves), goal_point, bounds, tuple(legend))


def frame_drawings(scene: Scene, path: np.ndarray | None = None, *,
                   status: str | None = None, max_frames: int = 60) -> list[Drawing]:
    """One picture per shown waypoint of ``path`` (at most ``max_frames``, evenly spread,
    last included), all with the same view: the arm at that waypoint, the tip path so far
    (solid) and ahead (dashed). Without a path: one picture of the start."""
    robot = scene.robot
    q = _path_or_start(scene, path)
    points, tangents = arm_points(robot, q)
    bounds = view_bounds(scene, points)
    obstacles = obstacle_surfaces(scene, bounds)
    goal_surfaces, goal_curves, goal_point, goal_label = goal_items(scene, bounds)
    tips = tip_positions(points)
    planned = path is not None and len(path) > 0
    legend = [("arm", Role.ARM)] + ([("tip path", Role.TIP_PATH)] if planned else [])
    if obstacles:
        legend.append((f"obstacle{'s' * (len(obstacles) != 1)}", Role.OBSTACLE))
    legend.append((goal_label, Role.GOAL))
    frames = []
    for k in waypoint_indices(len(q), max_frames) if planned else [0]:
        curves = list(goal_curves)
        if planned:
            curves.append(Curve("tip path", Role.TIP_PATH, tips[:k + 1],
                                COLORS[Role.TIP_PATH]))
            if k + 1 < len(q):
                curves.append(Curve("tip path ahead", Role.TIP_PATH, tips[k:],
                                    COLORS[Role.TIP_PATH], 0.6, dashed=True))
        what = (f"waypoint {k + 1} of {len(q)}" if planned else
                "start configuration" if path is None else "no path: start configuration")
        arm = arm_surface(robot, points[k], tangents[k], what)
        frames.append(Drawing(_title(scene, status, what), (*obstacles, *goal_surfaces, arm),
                              tuple(curves), goal_point, bounds, tuple(legend)))
    return frames


def _path_or_start(scene: Scene, path: np.ndarray | None) -> np.ndarray:
    """``path`` as ``(K, n, 3)`` floats, or the start as a one-waypoint path when there is
    no path or it is empty."""
    n = scene.robot.n_sections
    if path is None:
        return np.asarray(scene.start, dtype=float)[None]
    q = np.asarray(path, dtype=float)
    if q.ndim != 3 or q.shape[1:] != (n, 3):
        raise ValueError(f"path must have shape (K, {n}, 3), got {q.shape}")
    return q if len(q) else np.asarray(scene.start, dtype=float)[None]
