"""Certificates that a goal cannot be met, from bounds alone (no solve): :func:`unreachable`.

- **Reach beyond the reach bound**: the goal point is farther from the base than the sum
  of the sections' greatest lengths plus the tolerance (no backbone is longer).
- **Wrap out of reach**: the wrapped object's surface is farther from the base than the
  longest arm.
- **Wrap longer than the arm can wind**: a curve that keeps at least ``rho`` from an axis
  turns about it by at most its length over ``rho`` (each stretch ``ds`` turns it by at
  most ``ds / rho``). Where the object is a cylinder, a capsule or a box wound about its
  own axis (a cylinder's or capsule's local z, a box's local axis through its centre),
  and every point within the arm's reach projects onto the axis alongside the object's
  sides (the base's projection plus the longest arm lies inside the object's straight
  extent), every backbone point of a wrapping section that does not penetrate the object
  keeps at least the object's inscribed radius from the axis (the cylinder's or capsule's
  radius, half the box's smaller side across the axis). So the winding is at most the
  wrapping sections' greatest total length over that radius; a goal angle beyond it has
  no configuration. The bound leaves out the sections' own radii, so it holds for
  backbones that touch the object too.

- **Reach goal buried in a primitive**: the signed distance is 1-Lipschitz, so a tip
  within the tolerance of a goal that lies deeper than the tolerance inside a primitive is
  itself inside it, and the tip is a point of the arm. (Not a mesh: inside an open mesh
  is no collision to its judge.)
- **Reach goal enclosed by obstacles**: a grid of cells around the goal (:func:`enclosed`),
  each cell blocked when it lies wholly inside a primitive (its centre deeper than half
  its diagonal). The backbone is a curve from the base to a tip within the tolerance of
  the goal; starting from the cells that ball touches, a flood fill through the unblocked
  cells, neighbours across faces, edges and corners alike, collects every cell such a
  curve can reach without entering a blocked one. When the fill stays off the grid's
  border and away from the base, every backbone to the goal enters a blocked cell: the
  arm would pass through an obstacle. Meshes block nothing (a weaker certificate, never
  a wrong one).

Each certificate is a few vector operations (the enclosure a flood fill over a few
thousand cells): the plan reports the goal unreachable before it builds or solves
anything.
"""

from __future__ import annotations

import math

import numpy as np

from planner.geometry.sdf import signed_distance
from planner.geometry.shapes import Box, Capsule, Cylinder, Mesh, Shape, pose_matrix
from planner.scene.model import ReachGoal, Scene, WrapGoal

__all__ = ["beyond_reach", "buried", "enclosed", "inscribed_radius", "unreachable"]

#: Relative slack of the winding bound's comparison (rounding in the scene's numbers).
WINDING_SLACK = 1e-9
#: Slack [m] of the buried-goal and enclosure comparisons (rounding in the distances).
DISTANCE_SLACK = 1e-9
#: The enclosure grids tried, ``(cell [m], half width [m])`` around the goal, finest last:
#: walls thicker than ``(1 + sqrt 3)`` cells always hold a layer of blocked cells.
ENCLOSURE_GRIDS: tuple[tuple[float, float], ...] = ((0.01, 0.12), (0.005, 0.1))


def inscribed_radius(shape: Shape, axis_point: np.ndarray, axis_direction: np.ndarray,
                     base: np.ndarray, reach: float) -> float | None:
    """The least distance [m] from the axis (``axis_point``, unit ``axis_direction``,
    both ``(3,)`` in the world) of any point outside ``shape`` within ``reach`` [m] of
    ``base`` ``(3,)``, when the module docstring's conditions hold; else None (no bound).
    """
    if not isinstance(shape, Cylinder | Capsule | Box):
        return None
    T = pose_matrix(shape.pose)
    R, centre = T[:3, :3], T[:3, 3]
    a = np.asarray(axis_direction, float) / np.linalg.norm(axis_direction)
    local = R.T @ a  # the axis in the shape's frame
    k = int(np.argmax(np.abs(local)))
    if abs(abs(local[k]) - 1.0) > 1e-9:
        return None  # not along a local axis
    if isinstance(shape, Cylinder | Capsule) and k != 2:
        return None
    offset = R.T @ (np.asarray(axis_point, float) - centre)
    offset[k] = 0.0
    if np.linalg.norm(offset) > 1e-9:
        return None  # not through the centre line
    if isinstance(shape, Box):
        half = np.asarray(shape.size, float) / 2.0
        straight, radius = half[k], float(min(half[j] for j in range(3) if j != k))
    else:
        straight, radius = shape.length / 2.0, float(shape.radius)
    along = float(np.dot(np.asarray(base, float) - centre, a))
    if abs(along) + reach > straight:
        return None  # the arm can reach past an end, where points near the axis lie
    return radius


def beyond_reach(scene: Scene) -> str | None:
    """Why ``scene``'s goal lies beyond the arm's reach (a reach goal's point, or a wrap
    goal's object, farther from the base than the sections' greatest lengths allow), or
    None when it does not."""
    robot, goal = scene.robot, scene.goal
    base = robot.T_world_base[:3, 3]
    longest = robot.max_length
    if isinstance(goal, ReachGoal):
        d = float(np.linalg.norm(goal.position - base))
        if d > longest + goal.tolerance:
            return (f"the goal is {d:.4g} m from the base, beyond the arm's reach "
                    f"({longest:.4g} m, the sections' greatest lengths) plus the tolerance "
                    f"{goal.tolerance:.4g} m")
        return None
    assert isinstance(goal, WrapGoal)
    d = float(signed_distance(scene.obstacle(goal.object), base[None])[0])
    if d > longest:
        return (f"{goal.object!r} is {d:.4g} m from the base, beyond the arm's reach "
                f"({longest:.4g} m)")
    return None


def buried(scene: Scene) -> str | None:
    """Why every tip that meets ``scene``'s reach goal lies inside a primitive obstacle
    (the goal deeper inside one than the tolerance), or None (also for a wrap goal)."""
    goal = scene.goal
    if not isinstance(goal, ReachGoal):
        return None
    for o in scene.obstacles:
        if isinstance(o, Mesh):
            continue
        depth = -float(signed_distance(o, goal.position[None])[0])
        if depth > goal.tolerance + DISTANCE_SLACK:
            return (f"the goal lies {depth:.4g} m inside {o.name!r}, deeper than the "
                    f"tolerance {goal.tolerance:.4g} m: every tip that meets it is inside")
    return None


def enclosed(scene: Scene, grids: tuple[tuple[float, float], ...] = ENCLOSURE_GRIDS
             ) -> str | None:
    """Why every backbone from the base to ``scene``'s reach goal passes through an
    obstacle (the goal enclosed by cells wholly inside primitives, module docstring), or
    None when no grid of ``grids`` (``(cell [m], half width [m])``, each centred on the
    goal) shows it (also for a wrap goal)."""
    goal = scene.goal
    if not isinstance(goal, ReachGoal):
        return None
    prims = [o for o in scene.obstacles if not isinstance(o, Mesh)]
    base = scene.robot.T_world_base[:3, 3]
    for cell, half in grids:
        n = 2 * math.ceil(half / cell) + 1
        if not prims or np.max(np.abs(base - goal.position)) <= (n // 2 + 0.5) * cell:
            continue  # the base on the grid: it cannot show the enclosure
        # a primitive farther from the goal than the cube's corners blocks no cell of it
        near = [o for o in prims if signed_distance(o, goal.position[None])[0]
                <= math.sqrt(3.0) * (n // 2 + 1) * cell]
        if not near or _ray_escapes(near, goal.position, cell, n // 2):
            continue  # the fill reaches the border along a ray: no enclosure
        ticks = (np.arange(n) - n // 2) * cell
        centres = goal.position + np.stack(np.meshgrid(ticks, ticks, ticks, indexing="ij"),
                                           axis=-1).reshape(-1, 3)
        blocked = _blocked(near, centres, cell).reshape(n, n, n)
        # the cells the tolerance ball around the goal touches
        reach = goal.tolerance + 0.5 * math.sqrt(3.0) * cell
        seeds = (np.linalg.norm(centres - goal.position, axis=1) <= reach).reshape(n, n, n)
        from scipy import ndimage  # lazy: a third of a second to import, rarely needed

        labels, _ = ndimage.label(~blocked, structure=np.ones((3, 3, 3), bool))
        filled = np.isin(labels, labels[seeds & ~blocked])  # unblocked cells: labels > 0
        border = filled[[0, -1]].any() or filled[:, [0, -1]].any() or \
            filled[:, :, [0, -1]].any()
        if not border:
            return (f"the goal is enclosed: every path from it leaves a "
                    f"{2 * half:.3g} m cube around it only through obstacles "
                    f"(a grid of {cell:.3g} m cells), and the base lies outside the cube")
    return None


def _blocked(prims: list[Shape], centres: np.ndarray, cell: float) -> np.ndarray:
    """``(N,)`` bool: whether each cell (centres ``(N, 3)`` [m], side ``cell`` [m]) lies
    wholly inside one of the primitives ``prims``."""
    deepest = np.max([-signed_distance(o, centres) for o in prims], axis=0)
    return deepest > 0.5 * math.sqrt(3.0) * cell + DISTANCE_SLACK


def _ray_escapes(prims: list[Shape], centre: np.ndarray, cell: float, k: int) -> bool:
    """Whether a straight run of unblocked cells (:func:`_blocked`) leads from the cell at
    ``centre`` to the border of the grid ``k`` cells away, along one of the 26 directions
    between neighbours (each step to a neighbour: the flood fill would follow it)."""
    steps = np.array([d for d in np.ndindex(3, 3, 3) if d != (1, 1, 1)], float) - 1.0
    runs = centre + cell * steps[:, None, :] * np.arange(k + 1)[None, :, None]  # (26, k+1, 3)
    clear = ~_blocked(prims, runs.reshape(-1, 3), cell).reshape(len(steps), k + 1)
    return bool(clear.all(axis=1).any())


def unreachable(scene: Scene) -> str | None:
    """Why no configuration can meet ``scene``'s goal (see the module docstring), or None
    when no certificate applies (the goal may still be unreachable)."""
    why = beyond_reach(scene)
    goal = scene.goal
    if why is not None:
        return why
    if not isinstance(goal, WrapGoal):
        return buried(scene) or enclosed(scene)
    robot = scene.robot
    rho = inscribed_radius(scene.obstacle(goal.object), goal.axis_point, goal.axis_direction,
                           robot.T_world_base[:3, 3], robot.max_length)
    if rho is None or rho <= 0.0:
        return None
    wound = sum(robot.sections[k - 1].length[1] for k in goal.sections)
    most = wound / rho
    if goal.angle > most * (1.0 + WINDING_SLACK):
        return (f"sections {', '.join(map(str, goal.sections))} are at most {wound:.4g} m "
                f"long; kept {rho:.4g} m or more from the axis of {goal.object!r} (its "
                f"inscribed radius), they wind at most {math.degrees(most):.4g} deg about "
                f"it, less than the goal's {math.degrees(goal.angle):.4g} deg")
    return None
