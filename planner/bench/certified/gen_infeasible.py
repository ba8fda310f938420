"""The ``infeasible`` family of :mod:`planner.bench.certified.families`: a goal beyond
reach, inside an obstacle, enclosed by a closed shell of boxes, or a wrap longer than the
arm can wind."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from kinematics.spec import rpy_matrix
from planner.bench.certified.gen_scene import (
    SWEEP_STEP,
    TABLE,
    TOLERANCE,
    Context,
    Draw,
    Reject,
    clear_of,
    place_clutter,
    round_numbers,
    scene_doc,
    start_rows,
)
from planner.bench.certified.witness import Sweep, draw_held

__all__ = ["infeasible_draw"]

_INFEASIBLE_KINDS = ("beyond-reach", "inside-obstacle", "enclosed", "wrap-too-long")
#: Sections of the ``wrap-too-long`` goal (1-based).
WRAP_SECTIONS = (2, 3)


def _reachable_point(rng: np.random.Generator) -> np.ndarray:
    """A point 0.25-0.55 m from the base, 10 cm or more above it."""
    while True:
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        p = u * float(rng.uniform(0.25, 0.55))
        if p[2] >= 0.1:
            return p


def _infeasible(ctx: Context, rng: np.random.Generator, kind: str) -> Draw:
    robot = ctx.robot
    q0 = draw_held(rng, robot, ctx.statics, ctx.spec.spread)
    if q0 is None:
        raise Reject("no start inside the limits")
    rows, q_s = start_rows(robot, q0, ctx.spec.scale)
    sweep = Sweep.of(robot, q_s[None], SWEEP_STEP)
    base = robot.T_world_base[:3, 3]
    reach = robot.max_length
    obstacles: list[dict[str, Any]] = [round_numbers(TABLE)]
    if kind == "beyond-reach":
        u = rng.normal(size=3)
        u[2] = abs(u[2])
        u /= np.linalg.norm(u)
        goal_p = base + u * (reach + TOLERANCE + float(rng.uniform(0.05, 0.3)))
        goal_p = np.asarray(round_numbers(goal_p.tolist()))
        dist = float(np.linalg.norm(goal_p - base))
        reason = (f"beyond reach: the goal is {dist:.4f} m from the base, farther than the "
                  f"sum of the sections' max lengths {reach:.4f} m plus the tolerance "
                  f"{TOLERANCE} m")
    elif kind == "inside-obstacle":
        goal_p = np.asarray(round_numbers(_reachable_point(rng).tolist()))
        r_sec = max(sec.diameter / 2 for sec in robot.sections)
        radius = TOLERANCE + r_sec + float(rng.uniform(0.01, 0.04))
        ball = round_numbers({"name": "goalball", "kind": "sphere", "radius": radius,
                       "position": goal_p.tolist()})
        obstacles.append(ball)
        reason = (f"goal inside an obstacle: sphere goalball of radius {ball['radius']} m "
                  f"around the goal is larger than the tolerance {TOLERANCE} m plus the "
                  f"largest section radius {r_sec} m")
    elif kind == "wrap-too-long":
        bar, goal, reason = _long_bar(rng, robot, base)
        obstacles.append(bar)
    else:
        goal_p = np.asarray(round_numbers(_reachable_point(rng).tolist()))
        walls, (h, w, yaw) = _shell(rng, goal_p)
        obstacles += walls
        if np.all(np.abs(_shell_local(goal_p, yaw, base)) <= h + w):
            raise Reject("the base lies inside the shell")
        reason = (f"goal enclosed: a closed shell of six boxes (cavity half extent {h} m, "
                  f"walls {w} m thick) surrounds the goal; the arm's base lies outside")
    for o in obstacles:
        if not clear_of(sweep, o, ctx.need):
            raise Reject(f"the start comes too close to {o['name']}")
    extra = place_clutter(ctx, rng, sweep, int(rng.integers(3, 9)), obstacles, near=0.3)
    if kind != "wrap-too-long":
        goal = {"kind": "reach", "position": goal_p.tolist(), "tolerance": TOLERANCE}
    doc = scene_doc(ctx, rows, obstacles + extra, goal)
    return Draw(doc, {"feasible": False, "reason": reason, "path": None})


def _long_bar(rng: np.random.Generator, robot: Any, base: np.ndarray
              ) -> tuple[dict[str, Any], dict[str, Any], str]:
    """A horizontal cylinder ``bar`` too thick for :data:`WRAP_SECTIONS` to wind the goal's
    angle about it, the wrap goal and the reason.

    A curve kept ``rho`` or more from an axis turns about it by at most its length over
    ``rho``. The bar is centred on the base's projection onto its axis and reaches farther
    than the arm on both sides, so every point the arm can reach lies beside the bar, and
    a wrapping backbone (never inside the bar) keeps the bar's radius from the axis: the
    sections (``L`` m at most in all) turn at most ``L / radius``. The radius is 1.1-1.5
    times ``L / angle``, the angle 180-330 deg."""
    wound = sum(robot.sections[k - 1].length[1] for k in WRAP_SECTIONS)
    angle = round(float(rng.uniform(180.0, 330.0)), 3)
    radius = round(float(rng.uniform(1.1, 1.5)) * wound / math.radians(angle), 6)
    length = round(2.0 * (robot.max_length + float(rng.uniform(0.2, 0.4))), 6)
    yaw = round(float(rng.uniform(-180.0, 180.0)), 6)
    axis = rpy_matrix(math.radians(90.0), 0.0, math.radians(yaw)) @ np.array([0.0, 0.0, 1.0])
    across = np.cross(axis, [0.0, 0.0, 1.0])
    across /= np.linalg.norm(across)
    away = radius + float(rng.uniform(0.05, 0.2))  # the base's distance from the axis
    tilt = float(rng.uniform(0.3, 1.2))  # [rad] above the horizontal, seen from the base
    centre = base + away * (math.cos(tilt) * across + math.sin(tilt) * np.array([0, 0, 1.0]))
    bar = round_numbers({"name": "bar", "kind": "cylinder", "radius": radius,
                         "length": length, "position": centre.tolist(),
                         "rpy": [90.0, 0.0, yaw]})
    goal = {"kind": "wrap", "object": "bar", "sections": list(WRAP_SECTIONS),
            "angle": angle, "gap": 0.005}
    most = math.degrees(wound / bar["radius"])
    reason = (f"wrap longer than the arm can wind: sections 2 and 3 are at most {wound:.4f} m "
              f"long; the bar (radius {bar['radius']} m, {length} m long, centred on the "
              f"base's projection onto its axis, longer than twice the arm's "
              f"{robot.max_length:.4f} m) keeps every reachable backbone point outside it "
              f"{bar['radius']} m or more from its axis, so they wind at most "
              f"{most:.2f} deg about it, less than the goal's {angle} deg")
    return bar, goal, reason


def _shell(rng: np.random.Generator, centre: np.ndarray
           ) -> tuple[list[dict[str, Any]], tuple[float, float, float]]:
    """Six boxes closing a cube cavity about ``centre`` ``(3,)`` [m], yawed as one, and the
    shell's ``(inner half extent [m], wall thickness [m], yaw [deg])``."""
    h = round(float(rng.uniform(0.03, 0.06)), 6)
    w = round(float(rng.uniform(0.02, 0.03)), 6)
    yaw = round(float(rng.uniform(-180.0, 180.0)), 6)
    c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    full = 2.0 * (h + w)
    walls = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            offset = np.zeros(3)
            offset[axis] = sign * (h + w / 2.0)
            size = [full, full, full]
            size[axis] = w
            walls.append(round_numbers({"name": f"shell{len(walls)}", "kind": "box", "size": size,
                                 "position": (centre + R @ offset).tolist(),
                                 "rpy": [0.0, 0.0, yaw]}))
    return walls, (h, w, yaw)


def _shell_local(centre: np.ndarray, yaw_deg: float, p: np.ndarray) -> np.ndarray:
    """``p`` ``(3,)`` in the frame of the shell about ``centre`` yawed by ``yaw_deg``."""
    yaw = math.radians(yaw_deg)
    c, s = math.cos(yaw), math.sin(yaw)
    d = p - centre
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])


def infeasible_draw(ctx: Context, rng: np.random.Generator, index: int) -> Draw:
    return _infeasible(ctx, rng, _INFEASIBLE_KINDS[index % len(_INFEASIBLE_KINDS)])

