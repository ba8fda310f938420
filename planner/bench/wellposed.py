"""Well-posedness of a benchmark problem: necessary conditions for a solution to exist.

:func:`check_problem` lists why a generated scene is not a fair benchmark problem (an empty
list when it is); :mod:`planner.bench.suite` redraws a problem until the list is empty.
Each reason starts with ``start:`` or ``goal:``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from planner.scene.model import ReachGoal, Scene, WrapGoal


def check_problem(scene: Scene, workspace: Any = None) -> list[str]:
    """Why ``scene`` is not a well-posed benchmark problem (empty when it is).

    Start: inside the limits, collision free, statically held
    (:func:`planner.pipeline.check_start`) and at least ``planner.clearance`` from every
    obstacle (the OMPL baselines require that margin too). Goal plausibly reachable: not
    beyond the fully extended arm (:func:`planner.nlp.ik.out_of_reach`); a reach point at least
    the tip radius plus the clearance outside every obstacle; a wrap object around which
    the wrapping sections can bend (curvature limit) and which they are long enough to
    wind ``angle`` around. These are necessary conditions, not a proof of a solution.
    """
    import fcl

    from planner.geometry.world import CollisionWorld, fcl_geometry, fcl_transform
    from planner.nlp import PlannerWorkspace
    from planner.nlp.ik import out_of_reach
    from planner.pipeline import check_start

    workspace = PlannerWorkspace() if workspace is None else workspace
    why = check_start(scene, workspace)
    if why is not None:
        return [f"start: {why}"]
    problems: list[str] = []
    robot, clearance = scene.robot, scene.planner.clearance
    world = CollisionWorld.from_shapes(scene.obstacles)
    if len(world):
        d = float(world.min_distance(robot, scene.start).distance)
        if d < clearance:
            problems.append(f"start: {d * 1e3:.1f} mm from an obstacle, below the clearance "
                            f"{clearance * 1e3:.1f} mm")
    if out_of_reach(scene):
        problems.append("goal: beyond the fully extended arm")
    goal = scene.goal
    if isinstance(goal, ReachGoal):
        r_tip = robot.sections[-1].diameter / 2
        probe = fcl.CollisionObject(fcl.Sphere(r_tip), fcl.Transform(np.asarray(
            goal.position, float)))
        for shape in scene.obstacles:
            obj = fcl.CollisionObject(fcl_geometry(shape), fcl_transform(shape.pose))
            d = fcl.distance(probe, obj, fcl.DistanceRequest(), fcl.DistanceResult())
            if d < clearance:
                problems.append(f"goal: the tip would be {max(d, 0.0) * 1e3:.1f} mm from "
                                f"{shape.name}, below the clearance")
    elif isinstance(goal, WrapGoal):
        problems += _wrap_problems(scene, goal)
    return problems


def _wrap_problems(scene: Scene, goal: WrapGoal) -> list[str]:
    from kinematics.limits import curvature_limit

    obj = scene.obstacle(goal.object)
    radius = getattr(obj, "radius", None)
    if radius is None:
        return []
    out = []
    secs = [scene.robot.sections[k - 1] for k in goal.sections]
    r_min = max(radius + sec.diameter / 2 for sec in secs)
    for k, sec in zip(goal.sections, secs, strict=True):
        lo, hi = sec.length
        kmax = float(curvature_limit(0.5 * (lo + hi), lo, hi, sec.diameter))
        if kmax * (radius + sec.diameter / 2) < 1.0:
            out.append(f"goal: section {k} cannot bend to the wrap radius "
                       f"{(radius + sec.diameter / 2) * 1e3:.1f} mm (curvature limit "
                       f"{kmax:.1f} 1/m)")
    total = sum(sec.length[1] for sec in secs)
    if total < goal.angle * r_min:
        out.append(f"goal: the wrapping sections ({total:.3f} m) are too short to wind "
                   f"{math.degrees(goal.angle):.0f} deg around radius {r_min:.3f} m")
    return out
