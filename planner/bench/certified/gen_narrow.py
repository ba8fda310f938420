"""The ``narrow-passage`` family of :mod:`planner.bench.certified.families`: the arm threads
a square hole 5-15 mm wider than the passing section's diameter plus twice the clearance,
cut in a wall across its path.

The witness is a follow-the-leader motion. When every section has the same curvature
vector ``(kx, ky)`` the backbone is one circular arc from the base, and changing only the
section lengths slides it along that same circle: the via (all sections at ``(kx, ky)``,
short, its tip before the wall) and the goal (the same curvature, every section at least
as long, its tip through the wall) are joined by a leg whose every configuration lies on
the circle, so its arm only ever fills the circle's first ``L_goal`` metres. Without
gravity the statics ``A x = b(q)`` of the cable arm is affine in ``q`` and ``A`` is
square: the tensions of a uniform-curvature configuration are affine in its lengths, the
lengths it holds form a polytope (:func:`_length_map`), and the whole leg is held when its
ends are. The exact uniform shape is held, so no deviation from the circle enters the
opening.

The wall is a plate of four boxes about a square hole, perpendicular to the circle's
tangent at arc length ``L_w`` between the via's and the goal's total lengths. Across the
plate's thickness ``t`` the circle leaves the tangent line by at most
``R - sqrt(R^2 - t^2/4)`` (``~ t^2 / (8 R)``) towards the circle's centre; the hole is
centred half that far towards the centre, so the arc stays within half of it from the
hole's axis. Its clearance from the wall is checked on a static capsule cover of the
whole leg (:func:`_leg_cover`: the goal's arc with, on each piece, the thickest section
that ever passes it) with no sampling step, and the start -> via leg on the generation
sweep as in the detour families. The wall itself blocks the straight line to the goal
(:func:`_hits_wall`). The construction needs weightless statics with a square ``A`` (the
three-section cable arm :data:`~planner.bench.certified.gen_robots.CABLE3`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.optimize import linprog

from kinematics.arc import arc_transform_xy
from planner.bench.certified.gen_scene import (
    CLEARANCE,
    MARGIN,
    ROUNDING_SLACK,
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
from planner.bench.certified.witness import (
    TENSION_GUARD,
    Sweep,
    draw_held,
    held,
    interpolate,
    join_legs,
    shape_of,
    within_limits,
)
from planner.geometry.capsules import sagitta
from planner.geometry.sdf import signed_distance

__all__ = [
    "BEYOND",
    "CURVATURE",
    "EXTRA",
    "HALF_SIZE",
    "THICKNESS",
    "VIA_GAP",
    "narrow_draw",
]

#: Range [m] of the opening's width beyond the passing section's diameter plus twice the
#: clearance (drawn in steps of 0.1 mm).
EXTRA = (0.005, 0.015)
#: Range [m] of the wall's thickness.
THICKNESS = (0.01, 0.025)
#: Range [m] of the wall's half extent (a square plate of side twice this).
HALF_SIZE = (0.25, 0.4)
#: Range [1/m] of the witness's common curvature.
CURVATURE = (0.5, 5.0)
#: Smallest arc length [m] between the via's tip and the wall's near face.
VIA_GAP = 0.025
#: Smallest arc length [m] between the wall's far face and the goal's tip.
BEYOND = 0.04
#: Arc spacing [m] of the chords of the leg's cover.
COVER_SPACING = 0.002
#: Distance [m] a section end keeps from the threshold that decides whether its section
#: passes the wall (so that a dense sampling of the goal decides it the same way).
THRESHOLD_SLACK = 0.001
#: Attempts at via and goal lengths, and at a start, within one draw.
TRIES = 40
#: Names of the wall's boxes (x of the plate's frame: left to right; y: bottom to top).
WALL_NAMES = ("wall-left", "wall-right", "wall-bottom", "wall-top")


def _length_map(ctx: Context, kx: float, ky: float) -> tuple[np.ndarray, np.ndarray]:
    """The affine map from the section lengths ``s`` ``(n,)`` [m] of the configuration with
    every section at curvature ``(kx, ky)`` [1/m] to its unique efforts ``x = x0 + M s``:
    ``(x0 (nx,), M (nx, n))`` (weightless statics, square ``A``)."""
    statics, n = ctx.statics, ctx.robot.n_sections
    q = np.zeros((n, 3))
    q[:, 1], q[:, 2] = kx, ky
    x0 = np.linalg.solve(statics.A, np.asarray(statics.rhs(q)).ravel())
    M = np.zeros((x0.size, n))
    for k in range(n):
        qk = q.copy()
        qk[k, 0] = 1.0
        M[:, k] = np.linalg.solve(statics.A, np.asarray(statics.rhs(qk)).ravel()) - x0
    return x0, M


def _held_lengths(ctx: Context, rng: np.random.Generator, kx: float, ky: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Via and goal lengths ``(n,)`` [m] at curvature ``(kx, ky)``: both held with every
    tension inside its bounds less :data:`~planner.bench.certified.witness.TENSION_GUARD`
    of its range and inside the material limits, every goal length at least the via's.
    Drawn in the box of each length's extremes over that polytope (linear programs), the
    via in its lower 40 %, the goal in its upper 40 %, until both are held (at most
    :data:`TRIES` times). Raises :class:`Reject` when none is found."""
    robot, lay = ctx.robot, ctx.statics.layout
    x0, M = _length_map(ctx, kx, ky)
    guard = TENSION_GUARD * (lay.upper - lay.lower)
    a_ub = np.vstack([M, -M])
    b_ub = np.concatenate([lay.upper - guard - x0, x0 - lay.lower - guard])
    kappa = math.hypot(kx, ky)
    bounds = [(sec.length[0] / (1.0 - kappa * sec.diameter / 2.0) + 1e-6,
               sec.length[1] / (1.0 + kappa * sec.diameter / 2.0) - 1e-6)
              for sec in robot.sections]
    n = robot.n_sections
    box = np.zeros((2, n))
    for k in range(n):
        for row, sign in ((0, 1.0), (1, -1.0)):
            res = linprog(sign * np.eye(n)[k], A_ub=a_ub, b_ub=b_ub, bounds=bounds,
                          method="highs")
            if not res.success:
                raise Reject(f"no lengths hold every section at {kappa:.3f} /m")
            box[row, k] = res.x[k]
    for _ in range(TRIES):
        s_via = box[0] + rng.uniform(0.0, 0.4, n) * (box[1] - box[0])
        s_goal = box[0] + rng.uniform(0.6, 1.0, n) * (box[1] - box[0])
        if np.all(a_ub @ s_via <= b_ub) and np.all(a_ub @ s_goal <= b_ub):
            return s_via, s_goal
    raise Reject(f"no held via and goal lengths at {kappa:.3f} /m")


def _circle(ctx: Context, kx: float, ky: float, ell: np.ndarray) -> np.ndarray:
    """World frames ``(N, 4, 4)`` at arc lengths ``ell`` ``(N,)`` [m] along the circle of
    curvature ``(kx, ky)`` [1/m] from the base."""
    arcs = np.asarray(arc_transform_xy(np.asarray(ell, float), kx, ky))
    return np.einsum("ij,njk->nik", ctx.robot.T_world_base, arcs.reshape(-1, 4, 4))


def _leg_cover(ctx: Context, kx: float, ky: float, s_via: np.ndarray, s_goal: np.ndarray
               ) -> Sweep:
    """A capsule cover of every arm of the leg from the via to the goal (lengths ``s_via``,
    ``s_goal`` ``(n,)``, curvature ``(kx, ky)``): the goal's arc cut into chords of about
    :data:`COVER_SPACING`, each with the largest radius of a section whose arc (from its
    proximal end at the via to its distal end at the goal: the ends move monotonically)
    meets it, plus the chord's sagitta. Its step is 0: it is the whole leg at once."""
    ends_via = np.concatenate([[0.0], np.cumsum(s_via)])
    ends_goal = np.concatenate([[0.0], np.cumsum(s_goal)])
    total = float(ends_goal[-1])
    m = max(2, math.ceil(total / COVER_SPACING))
    ell = np.linspace(0.0, total, m + 1)
    pts = _circle(ctx, kx, ky, ell)[:, :3, 3]
    radii = np.zeros(m)
    for k, sec in enumerate(ctx.robot.sections):
        meets = (ell[1:] >= ends_via[k]) & (ell[:-1] <= ends_goal[k + 1])
        radii = np.where(meets, np.maximum(radii, sec.diameter / 2.0), radii)
    radii = radii + float(sagitta(math.hypot(kx, ky), total / m))
    return Sweep(np.zeros((0, ctx.robot.n_sections, 3)), pts[:-1].copy(), pts[1:].copy(),
                 radii, 0.0)


def _passing(ctx: Context, kappa: float, s_goal: np.ndarray, ell_w: float,
             half_t: float) -> int:
    """The thickest section (0-based) that passes the wall at arc length ``ell_w`` [m]
    (half thickness ``half_t`` [m]): of the goal's sections, those whose arc comes within
    ``half_t`` plus their radius plus the clearance of the wall's mid-plane, measured
    along the hole's axis. Raises :class:`Reject` when a section's end lies within
    :data:`THRESHOLD_SLACK` of that threshold."""
    ends = np.concatenate([[0.0], np.cumsum(s_goal)])
    radius = 1.0 / kappa
    passing = []
    for k, sec in enumerate(ctx.robot.sections):
        reach = half_t + sec.diameter / 2.0 + CLEARANCE
        if ends[k] <= ell_w <= ends[k + 1]:
            passing.append(k)
            continue
        du = min(abs(ends[k] - ell_w), abs(ends[k + 1] - ell_w))
        axial = radius * math.sin(min(kappa * du, math.pi / 2.0))
        if abs(axial - reach) < THRESHOLD_SLACK:
            raise Reject(f"section {k + 1} ends at the edge of the passing threshold")
        if axial < reach:
            passing.append(k)
    return min(passing)


def _rpy(R: np.ndarray) -> list[float]:
    """``[roll, pitch, yaw]`` [deg] of ``R`` ``(3, 3)`` (``R = Rz(yaw) Ry(pitch) Rx(roll)``;
    ``R[2, 0]`` near 0 keeps it away from gimbal lock)."""
    pitch = -math.asin(float(np.clip(R[2, 0], -1.0, 1.0)))
    return [math.degrees(math.atan2(R[2, 1], R[2, 2])), math.degrees(pitch),
            math.degrees(math.atan2(R[1, 0], R[0, 0]))]


def _wall(frame: np.ndarray, width: float, half: float, thickness: float, shift: float
          ) -> list[dict[str, Any]]:
    """Four boxes (rounded) forming a square plate of side ``2 half`` [m] and ``thickness``
    [m] with a square hole of side ``width`` [m], in the plane through ``frame``'s origin
    normal to its z axis (``frame`` ``(4, 4)``: x the binormal, y towards the circle's
    centre, z the tangent); the hole is centred ``shift`` [m] along y."""
    R, origin = frame[:3, :3], frame[:3, 3]
    rpy = [v + 0.0 for v in round_numbers(_rpy(R))]  # + 0.0: no -0.0 in the file
    side = half - width / 2.0
    mid = width / 2.0 + side / 2.0
    local = {"wall-left": ([-mid, 0.0], [side, 2.0 * half]),
             "wall-right": ([mid, 0.0], [side, 2.0 * half]),
             "wall-bottom": ([0.0, -mid], [width, side]),
             "wall-top": ([0.0, mid], [width, side])}
    boxes = []
    for name in WALL_NAMES:
        (u, v), (a, b) = local[name]
        centre = origin + R @ np.array([u, v + shift, 0.0])
        boxes.append(round_numbers({"name": name, "kind": "box", "size": [a, b, thickness],
                                    "position": centre.tolist(), "rpy": rpy}))
    return boxes


def _threading(ctx: Context, rng: np.random.Generator
               ) -> tuple[float, float, np.ndarray, np.ndarray]:
    """The common curvature ``(kx, ky)`` [1/m] (magnitude in :data:`CURVATURE`, plane
    uniform) and the via's and goal's configurations ``(n, 3)`` on its circle (lengths of
    :func:`_held_lengths`). Raises :class:`Reject` when they are not held."""
    kappa = float(rng.uniform(*CURVATURE))
    phi = float(rng.uniform(-math.pi, math.pi))
    kx, ky = kappa * math.cos(phi), kappa * math.sin(phi)
    s_via, s_goal = _held_lengths(ctx, rng, kx, ky)
    q_via, q_goal = (np.column_stack([s, np.full(s.size, kx), np.full(s.size, ky)])
                     for s in (s_via, s_goal))
    both = np.stack([q_via, q_goal])
    if not within_limits(ctx.robot, both, 1e-6) or not held(ctx.statics, both):
        raise Reject("the via or the goal leaves the limits or statics")
    return kx, ky, q_via, q_goal


def _place_wall(ctx: Context, rng: np.random.Generator, kx: float, ky: float,
                q_via: np.ndarray, q_goal: np.ndarray
                ) -> tuple[list[dict[str, Any]], float, float, int]:
    """The wall across the leg from ``q_via`` to ``q_goal`` (on the circle of ``(kx, ky)``):
    thickness in :data:`THICKNESS`, mid-plane at an arc length drawn between the via's tip
    plus :data:`VIA_GAP` and the goal's tip less :data:`BEYOND` (less half the thickness
    each), a hole of the passing section's diameter plus twice the clearance plus a width
    drawn in :data:`EXTRA`, half extent in :data:`HALF_SIZE`. Returns the boxes, the
    hole's width and extra width [m] and the passing section (0-based). Raises
    :class:`Reject` when the leg's cover comes within clearance plus margin of it."""
    kappa = math.hypot(kx, ky)
    thickness = round(float(rng.uniform(*THICKNESS)), 4)
    lo = float(q_via[:, 0].sum()) + VIA_GAP + thickness / 2.0
    hi = float(q_goal[:, 0].sum()) - BEYOND - thickness / 2.0
    if lo >= hi:
        raise Reject(f"the via and goal tips are {hi - lo + VIA_GAP + BEYOND:.3f} m apart "
                     "along the arc, too close for a wall between")
    ell_w = float(rng.uniform(lo, hi))
    k = _passing(ctx, kappa, q_goal[:, 0], ell_w, thickness / 2.0)
    extra = round(float(rng.uniform(*EXTRA)), 4)
    width = ctx.robot.sections[k].diameter + 2.0 * CLEARANCE + extra
    rho = 1.0 / kappa
    deviation = rho - math.sqrt(rho**2 - thickness**2 / 4.0)
    if deviation / 2.0 + MARGIN + ROUNDING_SLACK >= extra / 2.0:
        raise Reject(f"the arc leaves the hole's axis by {deviation:.5f} m in the wall")
    frame = _circle(ctx, kx, ky, np.array([ell_w]))[0]
    tangent = frame[:3, 2]
    centre = frame[:3, :3] @ np.array([kx, ky, 0.0]) / kappa
    frame[:3, :3] = np.column_stack([np.cross(centre, tangent), centre, tangent])
    half = round(float(rng.uniform(*HALF_SIZE)), 3)
    wall = _wall(frame, width, half, thickness, deviation / 2.0)
    cover = _leg_cover(ctx, kx, ky, q_via[:, 0], q_goal[:, 0])
    need = CLEARANCE + MARGIN + ROUNDING_SLACK
    if not all(clear_of(cover, box, need) for box in wall):
        raise Reject("the via -> goal leg comes within clearance plus margin of the wall")
    return wall, width, extra, k


def _start(ctx: Context, rng: np.random.Generator, q_via: np.ndarray,
           wall: list[dict[str, Any]]) -> tuple[list[dict[str, float]], np.ndarray]:
    """A start (its scene rows and the configuration they load as) drawn as in the detour
    families, whose straight leg to ``q_via`` keeps the limits, statics and the generation
    sweep's distance from the table and the wall; at most :data:`TRIES` draws. Raises
    :class:`Reject` when none does."""
    robot, statics = ctx.robot, ctx.statics
    table = round_numbers(TABLE)
    for _ in range(TRIES):
        drawn = draw_held(rng, robot, statics, ctx.spec.spread)
        if drawn is None:
            continue
        rows, q_s = start_rows(robot, drawn, ctx.spec.scale)
        sweep = Sweep.of(robot, join_legs(robot, [q_s, q_via]), SWEEP_STEP)
        if not within_limits(robot, sweep.samples, 1e-6) or not held(statics, sweep.samples):
            continue
        if all(clear_of(sweep, entry, ctx.need) for entry in [table, *wall]):
            return rows, q_s
    raise Reject(f"no start in {TRIES} draws reaches the via clear of the wall")


def _hits_wall(ctx: Context, straight: np.ndarray, wall: list[dict[str, Any]]) -> bool:
    """Whether some configuration of ``straight`` ``(K, n, 3)`` puts a backbone point of a
    section nearer a wall box than that section's radius [m] (by 0.1 mm): the arm, which
    holds the ball of its radius about every backbone point, then overlaps the wall."""
    pts = np.asarray(ctx.robot.backbone(straight, 20)[0])  # (K, n, m, 3)
    radii = np.array([sec.diameter / 2.0 for sec in ctx.robot.sections])
    for box in wall:
        d = signed_distance(shape_of(box), pts.reshape(-1, 3)).reshape(pts.shape[:-1])
        if np.any(d < radii[None, :, None] - 1e-4):
            return True
    return False


def narrow_draw(ctx: Context, rng: np.random.Generator, index: int) -> Draw:
    """A reach goal through a narrow passage (see the module docstring): the witness goes
    start -> via -> goal, its last leg threading a square hole in a wall; the straight
    line to the goal is blocked by the wall. ``index`` is unused (every problem is of one
    kind).

    Raises:
        Reject: the draw does not make a certified problem.
        ValueError: the context's statics has gravity or efforts that are not unique.
    """
    robot, A = ctx.robot, ctx.statics.A
    if ctx.statics.gravity is not None or A.shape[0] != A.shape[1]:
        raise ValueError("narrow-passage needs weightless statics with unique efforts")
    kx, ky, q_via, q_goal = _threading(ctx, rng)
    wall, width, extra, k = _place_wall(ctx, rng, kx, ky, q_via, q_goal)
    rows, q_s = _start(ctx, rng, q_via, wall)
    path = join_legs(robot, [q_s, q_via, q_goal])
    sweep = Sweep.of(robot, path, SWEEP_STEP)
    table = round_numbers(TABLE)
    if not clear_of(sweep, table, ctx.need):
        raise Reject("the witness comes too close to the table")
    straight = interpolate(q_s, q_goal, path.shape[0] - 1)
    if not _hits_wall(ctx, straight, wall):
        raise Reject("the straight line to the goal misses the wall")
    total = int(rng.integers(10, 21))
    clutter = place_clutter(ctx, rng, sweep, total - 1 - len(wall), wall)
    tip = np.asarray(robot.tip_transform(q_goal))[:3, 3]
    goal = {"kind": "reach", "position": tip.tolist(), "tolerance": TOLERANCE}
    doc = scene_doc(ctx, rows, [table, *wall, *clutter], goal)
    diameter = robot.sections[k].diameter
    reason = (f"witness start -> via -> goal ({path.shape[0]} waypoints); the via and goal "
              f"bend every section at {math.hypot(kx, ky):.3f} /m in one plane, so the last "
              f"leg slides the arm along one circle through a narrow passage of width "
              f"{width * 1e3:.1f} mm ({extra * 1e3:.1f} mm wider than section {k + 1}'s "
              f"diameter {diameter * 1e3:.1f} mm plus twice the clearance) through a wall "
              f"{float(wall[0]['size'][2]) * 1e3:.1f} mm thick and "
              f"{float(wall[0]['size'][1]):.3f} m across; the straight line to its goal "
              f"is blocked by the wall")
    return Draw(doc, {"feasible": True, "reason": reason, "path": path}, straight)
