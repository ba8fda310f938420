"""The detour families of :mod:`planner.bench.certified.families` (``detour-reach``,
``detour-direction``, ``trunk-detour``, ``air-octor-detour``): a witness start -> via ->
goal among obstacles, the straight line to its goal blocked."""

from __future__ import annotations

from typing import Any

import numpy as np

from kinematics import Robot
from planner.bench.certified.gen_scene import (
    SWEEP_STEP,
    TABLE,
    TOLERANCE,
    Context,
    Draw,
    Reject,
    clear_of,
    place_blockers,
    place_clutter,
    round_numbers,
    scene_doc,
    start_rows,
)
from planner.bench.certified.witness import (
    Sweep,
    draw_held,
    held,
    interpolate,
    join_legs,
    within_limits,
)

__all__ = ["DIRECTION_TOLERANCE", "detour_direction", "detour_reach", "detour_witness"]

#: Tip-direction tolerance [deg] of ``detour-direction``.
DIRECTION_TOLERANCE = 10.0


def _tip(robot: Robot, q: np.ndarray) -> np.ndarray:
    return np.asarray(robot.tip_transform(q))[:3, 3]


def detour_witness(ctx: Context, rng: np.random.Generator
                   ) -> tuple[list[dict[str, float]], np.ndarray, np.ndarray, Sweep, np.ndarray]:
    """A witness start -> via -> goal of three held configurations drawn from ``rng``:
    ``(start rows, goal configuration (n, 3), witness path (K, n, 3), its sweep, the
    straight line start -> goal (K, n, 3))``. Raises :class:`Reject` when a draw is not
    held, the start and goal tips lie closer than 12 cm, the witness leaves the limits or
    statics between waypoints, or it comes near the table."""
    robot, statics = ctx.robot, ctx.statics
    drawn = [draw_held(rng, robot, statics, ctx.spec.spread) for _ in range(3)]
    if any(q is None for q in drawn):
        raise Reject("no configuration inside the limits")
    rows, q_s = start_rows(robot, drawn[0], ctx.spec.scale)  # type: ignore[arg-type]
    q_v, q_g = drawn[1], drawn[2]
    assert q_v is not None and q_g is not None
    if np.linalg.norm(_tip(robot, q_s) - _tip(robot, q_g)) < 0.12:
        raise Reject("start and goal tips closer than 12 cm")
    path = join_legs(robot, [q_s, q_v, q_g])
    sweep = Sweep.of(robot, path, SWEEP_STEP)
    if not within_limits(robot, sweep.samples, 1e-6) or not held(statics, sweep.samples):
        raise Reject("the witness leaves the limits or statics between waypoints")
    if not clear_of(sweep, round_numbers(TABLE), ctx.need):
        raise Reject("the witness comes too close to the table")
    return rows, q_g, path, sweep, interpolate(q_s, q_g, path.shape[0] - 1)


def _detour(ctx: Context, rng: np.random.Generator, direction: bool) -> Draw:
    robot = ctx.robot
    rows, q_g, path, sweep, straight = detour_witness(ctx, rng)
    table = round_numbers(TABLE)
    blocks = place_blockers(ctx, rng, sweep, straight, int(rng.integers(1, 4)))
    total = int(rng.integers(10, 21))
    clutter = place_clutter(ctx, rng, sweep, total - 1 - len(blocks), blocks)
    tip_T = np.asarray(robot.tip_transform(q_g))
    goal: dict[str, Any] = {"kind": "reach", "position": tip_T[:3, 3].tolist(),
                            "tolerance": TOLERANCE}
    if direction:
        goal["direction"] = tip_T[:3, 2].tolist()
        goal["direction_tolerance"] = DIRECTION_TOLERANCE
    doc = scene_doc(ctx, rows, [table, *blocks, *clutter], goal)
    names = ", ".join(b["name"] for b in blocks)
    return Draw(doc, {"feasible": True,
                       "reason": f"witness start -> via -> goal ({path.shape[0]} waypoints); "
                                 f"the straight line to its goal is blocked by {names}",
                       "path": path}, straight)


def detour_reach(ctx: Context, rng: np.random.Generator, index: int) -> Draw:
    return _detour(ctx, rng, direction=False)


def detour_direction(ctx: Context, rng: np.random.Generator, index: int) -> Draw:
    return _detour(ctx, rng, direction=True)

