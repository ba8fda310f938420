"""The ``wrap`` family of :mod:`planner.bench.certified.families`: sections 2 and 3 wind
around a cylinder, capsule or box; the witness goes start -> via -> pre-wrap -> wrap."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from planner.bench.certified.gen_scene import (
    MARGIN,
    ROUNDING_SLACK,
    SWEEP_STEP,
    TABLE,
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
    TENSION_GUARD,
    Sweep,
    draw_held,
    held,
    interpolate,
    join_legs,
    shape_of,
    within_limits,
)

__all__ = ["WRAP_EXTRA", "WRAP_KINDS", "WRAP_STANDOFF", "wrap_draw"]

#: Wrapped objects of ``wrap`` (problem ``i`` wraps kind ``i mod 3``).
WRAP_KINDS = ("cylinder", "capsule", "box")
#: Surface distance [m] from the wrapped object of the thickest wrapping section and of
#: section 1's tip (where the wrap starts): the scene's clearance (2 mm) plus the margin
#: plus the generation sweep's step plus 0.5 mm.
WRAP_STANDOFF = 0.0065
#: Winding [deg] of the witness beyond the goal's ``angle``.
WRAP_EXTRA = 15.0


def _rpy_z(axis: np.ndarray) -> list[float]:
    """``[roll, pitch, yaw]`` [deg] of a rotation whose local z axis is the unit ``axis``
    ``(3,)`` (``R = Rz(yaw) Ry(pitch) Rx(roll)``)."""
    z = axis / np.linalg.norm(axis)
    x = np.cross(np.eye(3)[int(np.argmin(np.abs(z)))], z)
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z], axis=1)
    pitch = -math.asin(float(np.clip(R[2, 0], -1.0, 1.0)))
    return [math.degrees(math.atan2(R[2, 1], R[2, 2])), math.degrees(pitch),
            math.degrees(math.atan2(R[1, 0], R[0, 0]))]


def _own_length(ctx: Context, rng: np.random.Generator, q: np.ndarray, x: np.ndarray,
                k: int) -> float:
    """A length [m] of section ``k`` (its curvature ``q[k, 1:]`` fixed) at which its own
    cables' tensions, given the distal ones in ``x`` ``(nx,)``, lie inside their bounds
    less the guard, and the material limits hold: drawn uniformly in the interval where
    both do (weightless statics; the tensions are affine in the length). Sets those
    tensions in ``x``. Raises :class:`Reject` when the interval is empty."""
    statics, sec = ctx.statics, ctx.robot.sections[k]
    lay = statics.layout
    rows = slice(3 * k, 3 * k + 3)
    own = slice(3 * k, 3 * k + 3)
    st = sec.stiffness
    kappa = float(np.hypot(q[k, 1], q[k, 2]))
    rest = statics.A[rows, 3 * (k + 1):] @ x[3 * (k + 1):]
    b0 = np.array([st.bending * q[k, 1], st.bending * q[k, 2], 0.0])
    inv = np.linalg.inv(statics.A[rows, own])
    tau0 = inv @ (b0 - rest)  # at s = s0
    slope = inv @ np.array([0.0, 0.0, -st.axial])  # per metre of s - s0
    guard = TENSION_GUARD * (lay.upper[own] - lay.lower[own])
    lo_s = max(sec.length[0] / (1.0 - kappa * sec.diameter / 2.0),
               0.0) + 1e-5  # inner fibre >= s_min
    hi_s = sec.length[1] / (1.0 + kappa * sec.diameter / 2.0) - 1e-5  # outer fibre <= s_max
    for t0, d, a, b in zip(tau0, slope, lay.lower[own] + guard, lay.upper[own] - guard,
                           strict=True):
        # a <= t0 + (s - s0) d <= b
        e1, e2 = (a - t0) / d + st.rest_length, (b - t0) / d + st.rest_length
        lo_s, hi_s = max(lo_s, min(e1, e2)), min(hi_s, max(e1, e2))
    if not lo_s < hi_s:
        raise Reject(f"no length of section {k + 1} holds the wrap's curvature")
    length = float(rng.uniform(lo_s, hi_s))
    x[own] = tau0 + (length - st.rest_length) * slope
    return length


def _wrap_goal(ctx: Context, rng: np.random.Generator
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    """A held goal configuration ``(3, 3)`` whose sections 2 and 3 lie on one circle
    (same bending plane and curvature 10-22 /m, drawn) and section 1 bends gently (up to
    3 /m, drawn), each section's length chosen where its own cables hold it
    (:func:`_own_length`, distal first; the statics is block triangular: a section's rows
    hold only the cables ending in it or beyond); the configuration is the forward statics
    of those tensions. Returns it, the circle's centre ``(3,)`` [m], axis ``(3,)`` (unit),
    radius [m] and the winding [deg] of sections 2-3 about it. Raises :class:`Reject`
    when no lengths hold the curvatures or the result leaves the limits."""
    robot, statics = ctx.robot, ctx.statics
    kappa = float(rng.uniform(10.0, 22.0))
    phi = float(rng.uniform(-math.pi, math.pi))
    kx, ky = kappa * math.cos(phi), kappa * math.sin(phi)
    k1, phi1 = float(rng.uniform(0.0, 3.0)), float(rng.uniform(-math.pi, math.pi))
    q = np.array([[0.0, k1 * math.cos(phi1), k1 * math.sin(phi1)], [0.0, kx, ky],
                  [0.0, kx, ky]])
    x = np.zeros(statics.layout.lower.shape)
    for k in (2, 1, 0):
        q[k, 0] = _own_length(ctx, rng, q, x, k)
    q_g = statics.shape_from_efforts(x)
    if not np.allclose(q_g[1:], q[1:], rtol=0.0, atol=1e-9):
        raise Reject("forward statics does not reproduce the wrapping sections")
    if not within_limits(robot, q_g[None]):
        raise Reject("the wrap leaves the material limits")
    T1 = np.asarray(robot.section_frames(q_g)[1])
    centre = T1[:3, 3] + T1[:3, :3] @ np.array([math.cos(phi), math.sin(phi), 0.0]) / kappa
    axis = T1[:3, :3] @ np.array([-math.sin(phi), math.cos(phi), 0.0])
    winding = math.degrees(kappa * (q_g[1, 0] + q_g[2, 0]))
    return q_g, centre, axis, 1.0 / kappa, winding


def _sections_of(sweep: Sweep, n: int, sections: tuple[int, ...]) -> Sweep:
    """The capsules of ``sweep`` (of an ``n``-section arm) that belong to ``sections``
    (0-based)."""
    per = sweep.starts.shape[0] // (sweep.samples.shape[0] * n)  # capsules per section
    which = (np.arange(sweep.starts.shape[0]) // per) % n
    keep = np.isin(which, sections)
    return Sweep(sweep.samples, sweep.starts[keep], sweep.ends[keep], sweep.radii[keep],
                 sweep.step)


def _pre_wrap(ctx: Context, rng: np.random.Generator, q_g: np.ndarray) -> np.ndarray:
    """The goal ``q_g`` ``(3, 3)`` with the curvature of sections 2 and 3 scaled by a factor
    ``c`` in [0.3, 0.9] at which statics holds it (section 1 unchanged: its tensions take
    up the distal cables' smaller moments). The unique efforts are affine in ``c``, so the
    factors that hold form an interval ending at 1 (the goal); ``c`` is drawn in its lower
    part. Raises :class:`Reject` when it starts above 0.9."""
    statics, lay = ctx.statics, ctx.statics.layout
    inv = np.linalg.inv(statics.A)

    def efforts(c: float) -> np.ndarray:
        q = q_g.copy()
        q[1:, 1:] *= c
        return inv @ np.asarray(statics.rhs(q)).ravel()

    x0, x1 = efforts(0.0), efforts(1.0)
    guard = TENSION_GUARD * (lay.upper - lay.lower)
    c_lo = 0.3
    for a, b, lo, hi in zip(x0, x1, lay.lower + guard, lay.upper - guard, strict=True):
        # lo <= a + c (b - a) <= hi with c <= 1 (held at c = 1)
        d = b - a
        if d > 0:
            c_lo = max(c_lo, (lo - a) / d)
        elif d < 0:
            c_lo = max(c_lo, (hi - a) / d)
    if c_lo > 0.9:
        raise Reject(f"the pre-wrap holds only above {c_lo:.2f} of the wrap's curvature")
    q_p = q_g.copy()
    q_p[1:, 1:] *= float(rng.uniform(c_lo, min(0.9, c_lo + 0.2)))
    if not within_limits(ctx.robot, q_p[None]) or not held(statics, q_p[None]):
        raise Reject("the pre-wrap leaves the limits or statics")
    return q_p


def wrap_draw(ctx: Context, rng: np.random.Generator, index: int) -> Draw:
    """A wrap of 180-330 deg by sections 2 and 3 around a cylinder or capsule (see
    :data:`~planner.bench.certified.families.FAMILIES`); the witness goes start -> via ->
    pre-wrap -> wrap."""
    robot, statics = ctx.robot, ctx.statics
    kind = WRAP_KINDS[index % len(WRAP_KINDS)]
    q_g, centre, axis, rho, winding = _wrap_goal(ctx, rng)
    angle = math.floor(10.0 * (winding - WRAP_EXTRA)) / 10.0
    if not 180.0 <= angle <= 330.0:
        raise Reject(f"the wrap winds {winding:.1f} deg, outside 195-345 deg")
    r_wrap = [robot.sections[k].diameter / 2.0 for k in (1, 2)]
    # nearest point of the object to the axis-centred circle: its radius (a box: its
    # edges, at half a side times sqrt 2); farthest: a box's face
    radius = rho - max(r_wrap) - WRAP_STANDOFF
    inner = radius if kind != "box" else radius / math.sqrt(2.0)
    gap = math.ceil((rho - min(r_wrap) - inner + MARGIN / 2 + 5e-4) * 1e4) / 1e4
    length = float(rng.uniform(0.12, 0.3))
    body: dict[str, Any] = ({"size": [2 * inner, 2 * inner, length]} if kind == "box" else
                            {"radius": radius, "length": length if kind == "cylinder"
                             else length - 2 * radius})
    pole = round_numbers({"name": "pole", "kind": kind, **body, "position": centre.tolist(),
                   "rpy": _rpy_z(axis)})
    if pole.get("length", 1.0) <= 0.02:
        raise Reject("the capsule's straight part is too short")
    # the pre-wrap: the goal with sections 2 and 3 on a wider circle (same plane, start
    # and tangent) -- every circle between contains the wrap's, so the last leg keeps off
    # the object
    q_p = _pre_wrap(ctx, rng, q_g)
    drawn = [draw_held(rng, robot, statics, ctx.spec.spread) for _ in range(2)]
    if any(q is None for q in drawn):
        raise Reject("no configuration inside the limits")
    rows, q_s = start_rows(robot, drawn[0])  # type: ignore[arg-type]
    q_v = drawn[1]
    assert q_v is not None
    path = join_legs(robot, [q_s, q_v, q_p, q_g])
    sweep = Sweep.of(robot, path, SWEEP_STEP)
    if not within_limits(robot, sweep.samples, 1e-6) or not held(statics, sweep.samples):
        raise Reject("the witness leaves the limits or statics between waypoints")
    table = round_numbers(TABLE)
    if not clear_of(sweep, table, ctx.need):
        raise Reject("the witness comes too close to the table")
    slack = MARGIN + SWEEP_STEP + ROUNDING_SLACK
    if not clear_of(_sections_of(sweep, robot.n_sections, (0,)), pole,
                     ctx.spec.clearance + slack):
        raise Reject("section 1 comes within the clearance of the object")
    if not clear_of(_sections_of(sweep, robot.n_sections, (1, 2)), pole, slack):
        raise Reject("a wrapping section comes within the margin of the object")
    straight = interpolate(q_s, q_g, path.shape[0] - 1)
    blocks = place_blockers(ctx, rng, sweep, straight, int(rng.integers(1, 4)))
    total = int(rng.integers(10, 21))
    clutter = place_clutter(ctx, rng, sweep, total - 2 - len(blocks), [pole, *blocks])
    goal: dict[str, Any] = {"kind": "wrap", "object": "pole", "sections": [2, 3],
                            "angle": angle, "gap": gap}
    if kind == "box":  # the axis of the box's local z through its centre
        z = np.asarray(shape_of(pole).pose, float).reshape(4, 4)[:3, 2]
        goal["axis"] = round_numbers({"point": pole["position"], "direction": z.tolist()})
    doc = scene_doc(ctx, rows, [table, pole, *blocks, *clutter], goal)
    names = ", ".join(b["name"] for b in blocks)
    return Draw(doc, {"feasible": True,
                       "reason": f"witness start -> via -> pre-wrap -> wrap ({path.shape[0]} "
                                 f"waypoints), sections 2-3 on a circle of radius "
                                 f"{rho:.4f} m winding {winding:.1f} deg about the "
                                 f"{kind}'s axis; the straight line to its goal is blocked "
                                 f"by {names}",
                       "path": path}, straight)

