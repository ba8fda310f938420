"""Starts of the IK search (:func:`planner.nlp.ik.solve_ik`), in the order tried (all
deterministic given the ``numpy.random.Generator``):

* reach: the scene's start, then the exact single circular arc from the base to the goal
  (:func:`single_arc`), judged as it stands before it is solved from, then geometric seeds
  -- every section bent in the one plane through the arm's axis and the goal, near that
  arc (and, with a tip direction, arcs that also turn the tip towards it) -- then random
  starts whose bending planes scatter around that plane;
* wrap: the wrapping sections curled about the object's axis at the contact radius, the
  proximal sections bent (a small 2-D search) so that the curl is centred on the axis,
  both winding senses, the one whose curl the actuators come nearer to holding first
  (least :meth:`kinematics.Statics.shortfall`: one sense may need more cable tension than
  the actuators have while the other needs little); then jittered copies of those and
  random curls.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from kinematics import Statics
from kinematics.limits import curvature_limit
from kinematics.robot import Section
from planner.geometry.wrap import winding_angle
from planner.scene.model import ReachGoal, Scene, WrapGoal

#: Largest normalised bend ``|kappa| d / 2`` used by the seeds (inside the material limit).
SEED_BEND = 0.85


#: Label of the scene's own start among the IK's starts.
SCENE_START = "scene start"


@dataclass(frozen=True)
class Start:
    """One start of the IK search: ``q`` ``(n_sections, 3)`` [m, 1/m]; ``sign``: a wrap's
    winding sense of the goal rows; ``exact``: ``q`` meets the goal by construction, so the
    search judges it as it stands before solving from it."""

    label: str
    q: np.ndarray
    sign: float = 1.0
    exact: bool = False


def _seed_lengths(sec: Section) -> tuple[float, float]:
    """Length range [m] of a section's seeds: its material range, and for a section of
    pulling cables without a pressure chamber no longer than its rest length (statics:
    cables only compress it)."""
    lo, hi = sec.length
    if (sec.stiffness is not None and sec.chamber is None
            and sec.actuation.kind.value == "cables"):
        hi = max(lo + 0.1 * (hi - lo), min(hi, 0.97 * sec.stiffness.rest_length))
    return lo, hi


def _clip_q(scene: Scene, q: np.ndarray) -> np.ndarray:
    """``q`` with lengths inside their seed ranges (:func:`_seed_lengths`) and every bend
    below :data:`SEED_BEND` of the material limit (``|kappa| d / 2 < 1 - s_min / s``)."""
    q = np.array(q, float)
    for k, sec in enumerate(scene.robot.sections):
        lo, hi = _seed_lengths(sec)
        q[k, 0] = float(np.clip(q[k, 0], lo + 0.02 * (hi - lo), hi - 0.02 * (hi - lo)))
        limit = SEED_BEND * (1.0 - lo / q[k, 0]) * 2.0 / sec.diameter
        norm = float(np.hypot(q[k, 1], q[k, 2]))
        if norm > limit:
            q[k, 1:] *= limit / norm
    return q


def _base_frame(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    T = scene.robot.T_world_base
    return T[:3, :3], T[:3, 3]


def _planar(scene: Scene, target: np.ndarray) -> tuple[float, float, float]:
    """The target in the base frame as ``(azimuth of its bending plane, r, h)``: its
    horizontal distance from the arm's axis and its height along it."""
    R, o = _base_frame(scene)
    local = R.T @ (np.asarray(target, float) - o)
    return math.atan2(local[1], local[0]), float(np.hypot(local[0], local[1])), float(local[2])


def _in_plane(scene: Scene, lengths: np.ndarray, kappas: np.ndarray, phi: float
              ) -> np.ndarray:
    """Every section bent with signed curvature ``kappas[k]`` in the plane at azimuth
    ``phi`` of the base frame (constant-curvature sections keep that plane)."""
    q = np.column_stack([lengths, kappas * math.cos(phi), kappas * math.sin(phi)])
    return _clip_q(scene, q)


def _arc_points(lengths: np.ndarray, kappas: np.ndarray) -> tuple[np.ndarray, float]:
    """Planar chain of arcs from the origin, tangent +h: tip ``(r, h)`` and heading
    (angle of the tangent from +h towards +r)."""
    x = np.zeros(2)
    heading = 0.0
    for s, k in zip(lengths, kappas, strict=True):
        t = np.array([math.sin(heading), math.cos(heading)])
        nrm = np.array([math.cos(heading), -math.sin(heading)])
        th = k * s
        if abs(th) < 1e-9:
            x = x + s * t
        else:
            x = x + (math.sin(th) / k) * t + ((1.0 - math.cos(th)) / k) * nrm
        heading += th
    return x, heading


def single_arc(scene: Scene, position: np.ndarray | None = None) -> np.ndarray | None:
    """The configuration ``(n_sections, 3)`` [m, 1/m] whose backbone is the one circular
    arc that leaves the base along its axis and ends at ``position`` (default: the reach
    goal's) [m, world]: every section with the same curvature vector, the arc's length
    shared among the sections in proportion to their seed length ranges
    (:func:`_seed_lengths`). The circle is unique: tangent to the base's axis at the base
    and through the point, ``R = |d|^2 / (2 b)``, turning ``2 atan2(b, a)`` (``a``, ``b``:
    the point's height along the axis and distance from it). None when that length lies
    outside the sections' seed ranges or a section would bend past :data:`SEED_BEND` of its
    material limit (:func:`kinematics.limits.curvature_limit`)."""
    if position is None:
        assert isinstance(scene.goal, ReachGoal)
        position = scene.goal.position
    R, o = _base_frame(scene)
    d = R.T @ (np.asarray(position, float) - o)
    a, b = float(d[2]), float(np.hypot(d[0], d[1]))
    if b < 1e-9 * max(abs(a), 1e-9):
        kappa, length, phi = 0.0, a, 0.0
    else:
        radius = (a * a + b * b) / (2.0 * b)
        kappa, length = 1.0 / radius, radius * 2.0 * math.atan2(b, a)
        phi = math.atan2(float(d[1]), float(d[0]))
    ranges = np.array([_seed_lengths(sec) for sec in scene.robot.sections])
    lo, span = ranges[:, 0], ranges[:, 1] - ranges[:, 0]
    if not lo.sum() <= length <= lo.sum() + span.sum():
        return None
    lengths = lo + (length - lo.sum()) * span / span.sum()
    for s, sec in zip(lengths, scene.robot.sections, strict=True):
        if kappa > SEED_BEND * float(curvature_limit(s, *sec.length, sec.diameter)):
            return None
    return np.column_stack([lengths, np.full(len(lengths), kappa * math.cos(phi)),
                            np.full(len(lengths), kappa * math.sin(phi))])


def reach_seeds(scene: Scene) -> list[Start]:
    """Geometric reach starts: every section in the plane of the goal, one arc to it (a
    small search over the split between a shared curvature and the section lengths;
    with a tip direction, also matching the heading in that plane)."""
    goal = scene.goal
    assert isinstance(goal, ReachGoal)
    robot = scene.robot
    phi, r, h = _planar(scene, goal.position)
    lo = np.array([_seed_lengths(sec)[0] for sec in robot.sections])
    hi = np.array([_seed_lengths(sec)[1] for sec in robot.sections])
    kmax = np.array([SEED_BEND * 2.0 / sec.diameter for sec in robot.sections])
    want_heading = None
    if goal.direction is not None:
        R, _ = _base_frame(scene)
        d = R.T @ goal.direction
        u = np.array([math.cos(phi), math.sin(phi), 0.0])
        want_heading = math.atan2(float(d @ u), float(d[2]))
    n = robot.n_sections
    best: list[tuple[float, np.ndarray, np.ndarray]] = []
    grid = np.linspace(0.05, 0.95, 7)
    # candidate curvature profiles: uniform, and proximal / distal heavier
    profiles = [np.ones(n), np.linspace(1.5, 0.5, n), np.linspace(0.5, 1.5, n)]
    if n > 1:
        profiles.append(np.r_[np.full(n - 1, -0.4), 2.0])
    for prof in profiles:
        for frac in grid:
            lengths = lo + frac * (hi - lo)
            # shared curvature scale: bisection-free scan, keep the closest tips
            for scale in np.linspace(-1.0, 1.0, 41):
                kap = np.clip(scale * prof * kmax.min() * 0.6, -kmax, kmax)
                kap = np.array([kk * min(1.0, (1 - lo[i] / lengths[i]) / SEED_BEND)
                                for i, kk in enumerate(kap)])
                tip, heading = _arc_points(lengths, kap)
                err = float(np.hypot(tip[0] - r, tip[1] - h))
                if want_heading is not None:
                    err += 0.05 * abs(math.remainder(heading - want_heading, 2 * math.pi))
                best.append((err, lengths, kap))
    best.sort(key=lambda c: c[0])
    seeds, kept = [], []
    for _, lengths, kap in best:
        v = np.r_[lengths, kap]
        if any(np.linalg.norm(v - w) < 0.5 for w in kept):
            continue
        kept.append(v)
        seeds.append(Start("arc", _in_plane(scene, lengths, kap, phi)))
        if len(seeds) == 3:
            break
    return seeds


def random_reach(scene: Scene, rng: np.random.Generator) -> Start:
    """Random lengths and curvatures whose bending planes scatter about the goal's plane."""
    goal = scene.goal
    assert isinstance(goal, ReachGoal)
    phi0, _, _ = _planar(scene, goal.position)
    q = np.zeros((scene.robot.n_sections, 3))
    for k, sec in enumerate(scene.robot.sections):
        lo, hi = _seed_lengths(sec)
        s = rng.uniform(lo + 0.2 * (hi - lo), hi - 0.1 * (hi - lo))
        kap = rng.uniform(-0.6, 0.9) * (1.0 - lo / s) * 2.0 / sec.diameter
        phi = phi0 + rng.normal(0.0, 0.6)
        q[k] = [s, kap * math.cos(phi), kap * math.sin(phi)]
    return Start("random", _clip_q(scene, q))


def _wrap_plane(scene: Scene) -> tuple[float, np.ndarray, np.ndarray] | None:
    """For a wrap goal: the azimuth ``phi`` of the base-frame plane normal to the object's
    axis (None when the axis is nearly along the arm), the axis point in that plane's
    ``(r, h)`` coordinates and the axis direction in the base frame."""
    goal = scene.goal
    assert isinstance(goal, WrapGoal)
    R, o = _base_frame(scene)
    a = R.T @ goal.axis_direction
    a = a / np.linalg.norm(a)
    u = np.cross(a, [0.0, 0.0, 1.0])
    if np.linalg.norm(u) < 0.3:
        return None
    u /= np.linalg.norm(u)
    c = R.T @ (goal.axis_point - o)
    c = c - (c @ a) * a
    phi = math.atan2(u[1], u[0])
    return phi, np.array([float(c @ u), float(c[2])]), a


def wrap_seeds(scene: Scene, rng: np.random.Generator, jitter: float = 0.0
                ) -> list[Start]:
    """Wrap starts, one per winding sense: the wrapping sections on the circle of contact
    radius about the axis, the sections before them bent (a grid search over a shared
    curvature and length fraction) so that the circle's centre falls on the axis."""
    goal = scene.goal
    assert isinstance(goal, WrapGoal)
    robot = scene.robot
    plane = _wrap_plane(scene)
    obj = scene.obstacle(goal.object)
    radius = float(getattr(obj, "radius", 0.05))
    wrap_idx = [k - 1 for k in goal.sections]
    first = min(wrap_idx)
    prox = list(range(first))
    seeds = []
    if plane is None:
        return seeds
    phi, c, _ = plane
    lo = np.array([_seed_lengths(sec)[0] for sec in robot.sections])
    hi = np.array([_seed_lengths(sec)[1] for sec in robot.sections])
    R_c = np.array([radius + sec.diameter / 2.0 + goal.gap / 2.0 for sec in robot.sections])
    turn = goal.angle + math.radians(8.0)
    for side in (1.0, -1.0):
        best = None
        kmax = min([SEED_BEND * (1 - lo[k] / hi[k]) * 2.0 / robot.sections[k].diameter
                    for k in prox] or [0.0])
        for frac in np.linspace(0.0, 1.0, 21):
            for kap in np.linspace(-kmax, kmax, 41):
                lengths = lo[prox] + frac * (hi[prox] - lo[prox])
                tip, heading = _arc_points(lengths, np.full(len(prox), kap))
                nrm = side * np.array([math.cos(heading), -math.sin(heading)])
                centre = tip + R_c[first] * nrm
                err = float(np.linalg.norm(centre - c))
                if best is None or err < best[0]:
                    best = (err, lengths, kap)
        assert best is not None
        _, lengths, kap = best
        q_len = 0.5 * (lo + hi)
        kappas = np.zeros(robot.n_sections)
        q_len[prox] = lengths
        kappas[prox] = kap
        # wrapping sections share the turn in proportion to their reach
        arc = np.array([R_c[k] for k in wrap_idx])
        share = (hi[wrap_idx] - lo[wrap_idx])
        s_w = np.clip(turn * arc * share / share.sum(), lo[wrap_idx], hi[wrap_idx])
        q_len[wrap_idx] = s_w
        kappas[wrap_idx] = side / arc
        if jitter:
            q_len = q_len * (1.0 + jitter * rng.normal(0.0, 1.0, robot.n_sections))
            kappas = kappas * (1.0 + jitter * rng.normal(0.0, 1.0, robot.n_sections))
        q = _in_plane(scene, q_len, kappas, phi)
        if jitter:
            q[:, 1:] += jitter * rng.normal(0.0, 1.0, (robot.n_sections, 2)) * np.abs(
                q[:, 1:]).max()
            q = _clip_q(scene, q)
        seeds.append(Start("curl" if not jitter else "curl-jitter", q,
                            winding_sign(scene, q, side)))
    return seeds


def winding_sign(scene: Scene, q: np.ndarray, fallback: float) -> float:
    """The sense (+1 / -1) in which ``q``'s wrapping sections wind about the axis."""
    goal = scene.goal
    assert isinstance(goal, WrapGoal)
    pts = np.asarray(scene.robot.backbone(q, 16)[0])
    ordered = np.concatenate([pts[k - 1] for k in goal.sections])
    w = float(winding_angle(ordered, goal.axis_point, goal.axis_direction))
    return math.copysign(1.0, w) if abs(w) > 1e-6 else fallback


def starts(scene: Scene, rng: np.random.Generator, statics: Statics | None
           ) -> Iterator[Start]:
    """Every start, in the order tried (an endless stream; the caller stops)."""
    if isinstance(scene.goal, WrapGoal):
        def nearest_held(seeds: list[Start]) -> list[Start]:
            if statics is None:
                return seeds
            return sorted(seeds, key=lambda start: statics.shortfall(start.q))

        yield from nearest_held(wrap_seeds(scene, rng))
        while True:
            yield from nearest_held(wrap_seeds(scene, rng, jitter=0.15))
    yield Start(SCENE_START, np.array(scene.start, float))
    arc = single_arc(scene)
    if arc is not None:
        yield Start("single arc", arc, exact=True)
    yield from reach_seeds(scene)
    while True:
        yield random_reach(scene, rng)
