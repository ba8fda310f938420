"""The independent judge of a path: collisions, clearance, limits, statics and the goal.

:func:`verify` checks a path ``(K, n_sections, 3)`` against its scene with FCL and the
kinematic model, never with the optimiser's own constraint functions.

Collision-free motion, proven: between two samples ``t_1 < t_2`` of a segment every
point of the arm body moves at most ``Delta = bound (t_2 - t_1)``
(:func:`planner.motion.displacement_bound`), so if the capsule chain (which contains the
arm, :mod:`planner.arm_capsules`) keeps distance ``D_1`` and ``D_2`` at the samples, the
body keeps at least ``(D_1 + D_2 - Delta) / 2`` throughout; across waypoints the bounds
of the pieces add up. The collision samples step along the whole path (across waypoints)
by ``Delta = max(spacing, m)``, where ``m`` is the margin (distance minus what is required
of it) found at the last sample and ``spacing`` the clearance: far from every obstacle the
step is long, near one it is the clearance. Where the lower bound falls short
of the required distance the interval is bisected, up to
:attr:`VerifyOptions.max_bisections` times. So nothing can slip between samples at all -- a
fortiori nothing thicker than the clearance -- and a path is accepted only when the bound
proves ``clearance * (1 - clearance_slack)`` along the whole motion (zero penetration of a
wrapped object by its wrapping sections).

Limits (material eqs. 2-4, actuator lengths) and statics (efforts in range, cables only
pull) are checked on a uniform grid of the same resolution, vectorised: each segment
divided so that no point of the arm moves more than ``spacing`` between grid points.

Evaluation (same verdict, violations, samples and clearances as evaluating everything
exactly at every sample, only cheaper):

- One set of FCL arm objects is reused (resized and moved in place, see
  :class:`planner.collision.ArmObjects`).
- The exact re-evaluation of FCL's near box/cylinder/mesh pairs is deferred
  (:meth:`planner.collision.CollisionWorld.lazy_clearance`): each sample first carries a
  rigorous lower bound on its refined distance. Every decision (a violation at the sample,
  an interval proven or bisected) is taken on the bound when the bound already settles it
  -- then the exact value settles it the same way -- and on the exact value otherwise;
  ``min_clearance`` and ``proven_clearance`` refine only the samples whose bound does not
  rule them out of the minimum.
- Limits are screened vectorised over all samples (with a guard band); the per-sample
  check runs where the screen cannot rule a violation out.
- Statics: when the statics matrix ``A`` is square and well conditioned the efforts are
  unique, ``x = A^-1 b(q)`` (``b`` evaluated for all samples at once), and a sample is held
  iff ``x`` is in range: decided in closed form outside a guard band around the bounds
  (covering the LP's tolerances), by :meth:`kinematics.Statics.min_efforts` inside it and
  whenever ``A`` is not square. Infeasible samples report the violations of that ``x``,
  which is the LP's closest solution.
"""

from __future__ import annotations

import enum
import itertools
import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from kinematics import Statics
from planner.arm_capsules import ArmCapsules, arm_capsules
from planner.collision import ArmObjects, CollisionWorld, LazyClearance
from planner.motion import displacement_bound
from planner.scene import ReachGoal, Scene, WrapGoal
from planner.sdf import signed_distance
from planner.wrap import winding_angle

logger = logging.getLogger(__name__)


class ViolationKind(enum.Enum):
    """What a path violates, with a human message."""

    SHAPE = "the path is not an array of finite configurations of this robot"
    START = "the path does not begin at the scene's start configuration"
    COLLISION = "the arm overlaps an obstacle"
    CLEARANCE = "the arm comes closer to an obstacle than the clearance"
    LIMITS = "a material or actuator-length limit is exceeded"
    STATICS = "no efforts inside their ranges hold the shape"
    GOAL = "the goal is not reached"
    INCOMPLETE = "the check was stopped at its deadline before it covered the path"


@dataclass(frozen=True)
class Violation:
    """One problem: ``waypoint`` is the index of the waypoint, or of the segment's first
    waypoint with ``t`` in (0, 1) the fraction along the segment; None for the whole path."""

    kind: ViolationKind
    detail: str
    waypoint: int | None = None
    t: float = 0.0

    def __str__(self) -> str:
        where = ("" if self.waypoint is None else
                 f"waypoint {self.waypoint}: " if self.t == 0.0 else
                 f"between waypoints {self.waypoint} and {self.waypoint + 1} "
                 f"(t = {self.t:.3f}): ")
        return f"{where}{self.detail}"


@dataclass(frozen=True)
class VerifyOptions:
    """Resolution and tolerances of :func:`verify`.

    Attributes:
        capsule_tolerance: largest radius inflation of the capsule chain [m].
        clearance_slack: fraction of the scene's clearance forgiven along the motion
            (the optimiser enforces the clearance at samples of its own).
        max_bisections: how often a segment's sub-step may be halved to prove clearance.
        limit_tolerance: tolerance on material and actuator-length limits [m].
        sample_spacing: largest displacement bound between the grid points of limits and
            statics, and the shortest step between collision samples [m]; None uses the
            clearance (or 5 mm when the clearance is 0).
        first_violation: stop at the first violation found (the verdict is the same, the
            violations and statistics cover only what was checked until then: the goal,
            then limits and statics on the grid, then the motion in path order). The
            planner judges its candidates so; a rejected path then costs a fraction.
    """

    capsule_tolerance: float = 2e-4
    clearance_slack: float = 0.1
    max_bisections: int = 10
    limit_tolerance: float = 1e-7
    sample_spacing: float | None = None
    first_violation: bool = False


@dataclass(frozen=True)
class Verification:
    """The verdict. ``accepted`` iff there are no violations.

    ``min_clearance``: smallest capsule-chain distance to any obstacle at any sample [m]
    (the wrapped object excluded for its wrapping sections); ``proven_clearance``: the
    smallest lower bound of that distance proven along the motion between samples [m];
    ``tip_error``: distance of the final tip from a reach goal [m]; ``wrap_angle``: achieved
    winding angle [rad] of a wrap goal; ``samples``: configurations checked for collision.
    """

    accepted: bool
    violations: tuple[Violation, ...]
    min_clearance: float = math.inf
    proven_clearance: float = math.inf
    tip_error: float | None = None
    direction_error: float | None = None
    wrap_angle: float | None = None
    samples: int = 0

    @property
    def message(self) -> str:
        if self.accepted:
            return "accepted"
        return "rejected: " + "; ".join(f"{v.kind.name.lower()}: {v}" for v in self.violations)


@dataclass(frozen=True, eq=False)
class Worlds:
    """The FCL worlds :func:`verify` judges a scene's paths in: the obstacles, and (wrap
    goals) the wrapped object apart. Callers that judge many paths of one scene build them
    once (:meth:`of`) and pass them in: the check of one goal configuration, interleaved in
    one run, took 3.7 vs 4.6 ms with and without on cluttered-reach and 2.4 vs 4.6 ms on
    reach-through-gap (its mesh's BVH). Holds FCL state: one per process, not pickled."""

    scene: Scene
    main: CollisionWorld
    wrapped: CollisionWorld | None

    @classmethod
    def of(cls, scene: Scene) -> Worlds:
        goal = scene.goal
        wrap_name = goal.object if isinstance(goal, WrapGoal) else None
        main = CollisionWorld.from_shapes([o for o in scene.obstacles if o.name != wrap_name])
        wrapped = (CollisionWorld.from_shapes([scene.obstacle(wrap_name)])
                   if wrap_name else None)
        return cls(scene, main, wrapped)


@dataclass
class _Judge:
    """Per-call workspace: FCL worlds, reusable arm objects and the statics solver."""

    scene: Scene
    options: VerifyOptions
    prebuilt: Statics | None = None
    worlds: Worlds | None = None
    main: CollisionWorld = field(init=False)
    wrapped: CollisionWorld | None = field(init=False)
    wrap_sections: tuple[int, ...] = field(init=False)
    statics: Statics | None = field(init=False)

    def __post_init__(self) -> None:
        goal = self.scene.goal
        worlds = self.worlds or Worlds.of(self.scene)
        self.main, self.wrapped = worlds.main, worlds.wrapped
        self.wrap_sections = (tuple(k - 1 for k in goal.sections)
                              if isinstance(goal, WrapGoal) else ())
        self.others = tuple(k for k in range(self.scene.robot.n_sections)
                            if k not in self.wrap_sections)
        self._arms = (ArmObjects(), ArmObjects(), ArmObjects())
        robot = self.scene.robot
        self.statics = None
        if all(sec.stiffness is not None for sec in robot.sections):
            self.statics = self.prebuilt or Statics(robot, self.scene.gravity,
                                                    self.scene.payload_mass)

    @property
    def required(self) -> float:
        return self.scene.planner.clearance * (1.0 - self.options.clearance_slack)

    def parts(self, caps: ArmCapsules) -> list[_Part]:
        """The clearance queries of one sample, in the order :func:`_exact_margins` combines
        them: the main world, then (wrap goals) the wrapped object against the other
        sections and against the wrapping sections (which may touch, not penetrate)."""
        req = self.required
        out = [_Part(self.main.lazy_clearance(caps, arm=self._arms[0]), True, req)]
        if self.wrapped is not None:
            if self.others:
                out.append(_Part(self.wrapped.lazy_clearance(caps.select(self.others),
                                                             arm=self._arms[1]), True, req))
            out.append(_Part(self.wrapped.lazy_clearance(caps.select(self.wrap_sections),
                                                         arm=self._arms[2]), False, 0.0))
        return out


@dataclass(frozen=True)
class _Part:
    """One clearance query of a sample: whether it counts toward the reported distance and
    what is subtracted from it for the margin."""

    clearance: LazyClearance
    counts: bool
    offset: float


def _exact_margins(parts: list[_Part]) -> tuple[float, float, str]:
    """``(distance, margin, nearest)`` from the refined clearances (first part first, a
    later part wins only when strictly smaller)."""
    distance, margin, nearest = math.inf, math.inf, ""
    for n, part in enumerate(parts):
        c = part.clearance.exact()
        if part.counts:
            distance = min(distance, c.distance)
        m = c.distance - part.offset
        if n == 0 or m < margin:
            margin, nearest = m, c.obstacle or ""
    return distance, margin, nearest


class _Stop(Exception):
    """Raised inside :func:`verify` at the first violation when asked to stop there."""


class _Sample:
    """One checked configuration: collision margins with lazily refined distances.

    ``d_lo`` / ``m_lo`` bound the exact distance and margin from below (from each part's
    :attr:`LazyClearance.lower`); :meth:`exact` refines them and makes them exact.
    ``m_step`` keeps the margin's first lower bound: the next sample's step is taken from it
    (so the samples do not depend on which distances were refined).
    """

    __slots__ = ("_exact", "d_lo", "i", "m_lo", "m_step", "parts", "q", "seq", "t")

    def __init__(self, seq: int, i: int, t: float, q: np.ndarray, parts: list[_Part]) -> None:
        self.seq, self.i, self.t, self.q, self.parts = seq, i, t, q, parts
        self._exact: tuple[float, float, str] | None = None
        self.d_lo = min((p.clearance.lower for p in parts if p.counts), default=math.inf)
        self.m_lo = min(p.clearance.lower - p.offset for p in parts)
        self.m_step = self.m_lo
        if all(p.clearance.resolved for p in parts):
            self.exact()

    def exact(self) -> tuple[float, float, str]:
        if self._exact is None:
            self._exact = _exact_margins(self.parts)
            self.d_lo, self.m_lo = self._exact[0], self._exact[1]  # the bounds become exact
        return self._exact


def verify(scene: Scene, path: np.ndarray, options: VerifyOptions | None = None, *,
           statics: Statics | None = None, deadline: float | None = None,
           worlds: Worlds | None = None) -> Verification:
    """Judge ``path`` ``(K, n_sections, 3)`` for ``scene`` (see the module docstring).

    Every violation is reported with its waypoint (or segment and fraction) and reason.
    ``statics``: a :class:`kinematics.Statics` of the scene's robot, gravity and payload to
    reuse (building one costs ~75 ms; built here when None). ``deadline``: a
    ``time.perf_counter()`` value [s]; a check still running then stops and rejects the
    path with an ``INCOMPLETE`` violation (a path is accepted only when checked in full).
    ``worlds``: :meth:`Worlds.of` this very scene, to reuse (built here when None).

    Raises:
        ValueError: ``statics`` was built for another robot, gravity or payload, or
            ``worlds`` for another scene.
    """
    options = options or VerifyOptions()
    if worlds is not None and worlds.scene is not scene:
        raise ValueError("worlds were built for another scene")
    if statics is not None:
        gravity = None if scene.gravity is None else np.asarray(scene.gravity, float)
        same_gravity = (statics.gravity is None) == (gravity is None) and (
            gravity is None or np.array_equal(statics.gravity, gravity))
        if statics.robot != scene.robot or not same_gravity or \
                statics.payload_mass != float(scene.payload_mass):
            raise ValueError("statics was built for another robot, gravity or payload")
    robot = scene.robot
    path = np.asarray(path, dtype=float)
    n = robot.n_sections
    if path.ndim != 3 or path.shape[1:] != (n, 3) or path.shape[0] < 1 or \
            not np.all(np.isfinite(path)):
        v = Violation(ViolationKind.SHAPE, f"expected a finite array (K, {n}, 3), got shape "
                      f"{path.shape}")
        return Verification(False, (v,))
    # Violations keyed by (waypoint, t, kind order, event): limits, statics, then collision
    # at the same point, each in the order found.
    keyed: list[tuple[tuple[int, float, int, int], Violation]] = []
    if not np.allclose(path[0], scene.start, rtol=0.0, atol=1e-9):
        keyed.append(((-1, 0.0, 0, 0), Violation(ViolationKind.START, "the first waypoint "
                                                 "differs from the scene's start", 0)))
    goal = _goal_violations(scene, path[-1], path.shape[0])
    empty = {"samples": 0, "min_distance": math.inf, "proven": math.inf}
    if options.first_violation and (keyed or goal[0]):
        return _finish([v for _, v in keyed], goal, empty)
    judge = _Judge(scene, options, statics, worlds)
    spacing = options.sample_spacing or (scene.planner.clearance or 5e-3)
    K = path.shape[0]
    bounds = displacement_bound(robot, path[:-1], path[1:])  # (K - 1,), batched
    grid = _grid(path, bounds, spacing)
    keyed += _limits_and_statics(judge, path, grid, options.limit_tolerance)
    if options.first_violation and keyed:
        keyed.sort(key=lambda kv: kv[0])
        return _finish([v for _, v in keyed], goal, empty)
    events = itertools.count()
    samples: list[_Sample] = []
    leaves: list[tuple[_Sample, _Sample, float]] = []
    failed: list[float] = []

    def found(key: tuple[int, float, int, int], violation: Violation) -> None:
        keyed.append((key, violation))
        if options.first_violation:
            raise _Stop

    def sample(i: int, t: float) -> _Sample:
        if deadline is not None and time.perf_counter() > deadline:
            keyed.append(((i, t, 3, 0), Violation(
                ViolationKind.INCOMPLETE, f"stopped at the deadline after {len(samples)} "
                "collision samples", i, t)))
            raise _Stop
        q = path[i] if t == 0.0 else path[i] + t * (path[i + 1] - path[i])
        s = _Sample(next(events), i, t, q,
                    judge.parts(arm_capsules(robot, q, options.capsule_tolerance)))
        samples.append(s)
        if s.d_lo < 0.0 or s.m_lo < 0.0:  # a violation is possible: decide exactly
            distance, margin, nearest = s.exact()
            if distance < 0.0:
                found((i, t, 2, s.seq), Violation(
                    ViolationKind.COLLISION, f"overlaps {nearest} by {-distance:.4g} m", i, t))
            elif margin < 0.0:
                found((i, t, 2, s.seq), Violation(
                    ViolationKind.CLEARANCE, f"{distance:.4g} m from {nearest}, below the "
                    f"required {judge.required:.4g} m", i, t))
        return s

    # Collision samples are placed by u [m]: how far the arm may have moved along the path
    # so far (the segments' bounds added up), so a step may cross waypoints.
    ends = np.cumsum(bounds)
    total = float(ends[-1]) if len(bounds) else 0.0

    def at(u: float) -> tuple[int, float]:
        """``(segment, t)`` of path position ``u`` (``(K - 1, 0)`` at the end)."""
        if u >= total:
            return K - 1, 0.0
        i = int(np.searchsorted(ends, u, side="right"))  # first segment ending beyond u
        return i, float((u - (ends[i] - bounds[i])) / bounds[i])

    def prove(ua: float, ub: float, at_a: _Sample, at_b: _Sample, depth: int) -> None:
        """Prove the margin along ``[ua, ub]``, bisecting as needed.

        Decided first on the lower bounds of the margins (proven then for the exact ones
        too), else on the exact margins: the same decisions as with exact values only."""
        delta = ub - ua
        if (at_a.m_lo + at_b.m_lo - delta) / 2.0 >= 0.0:
            leaves.append((at_a, at_b, delta))
            return
        m_a, m_b = at_a.exact()[1], at_b.exact()[1]
        lower = (m_a + m_b - delta) / 2.0
        if lower >= 0.0:
            leaves.append((at_a, at_b, delta))
            return
        if m_a < 0.0 or m_b < 0.0:
            return  # already reported at the sample
        if depth == 0:
            failed.append((at_a.exact()[0] + at_b.exact()[0] - delta) / 2.0)
            i, t = at((ua + ub) / 2.0)
            found((i, t, 2, next(events)), Violation(
                ViolationKind.CLEARANCE, f"cannot prove the clearance near "
                f"{at_a.exact()[2] or at_b.exact()[2]}: lower bound {lower:.4g} m short",
                i, t))
            return
        mid = (ua + ub) / 2.0
        at_mid = sample(*at(mid))
        prove(ua, mid, at_a, at_mid, depth - 1)
        prove(mid, ub, at_mid, at_b, depth - 1)

    try:
        u, prev = 0.0, sample(0, 0.0)
        while u < total:
            # step by the margin at the last sample, at least the spacing
            v = min(total, u + max(spacing, prev.m_step))
            end = sample(*at(v))
            prove(u, v, prev, end, options.max_bisections)
            u, prev = v, end
    except _Stop:
        pass
    keyed.sort(key=lambda kv: kv[0])
    stats = {"samples": len(samples), "min_distance": _min_distance(samples),
             "proven": min([_min_proven(leaves), *failed])}
    return _finish([v for _, v in keyed], goal, stats)


def _grid(path: np.ndarray, bounds: np.ndarray, spacing: float) -> list[tuple[int, float]]:
    """``[(segment, t)]``: the points of limits and statics, every waypoint and each segment
    divided so that the arm moves at most ``spacing`` [m] between neighbours."""
    out: list[tuple[int, float]] = []
    for i, bound in enumerate(bounds):
        steps = max(1, math.ceil(bound / spacing))
        out += [(i, float(t)) for t in np.linspace(0.0, 1.0, steps + 1)[:-1]]
    out.append((path.shape[0] - 1, 0.0))
    return out


def _min_distance(samples: list[_Sample]) -> float:
    """Smallest exact distance over the samples, refining only those that can hold it."""
    best = math.inf
    for lo, _, s in sorted((s.d_lo, n, s) for n, s in enumerate(samples)):
        if lo > best:
            break
        best = min(best, s.exact()[0])
    return best


def _min_proven(leaves: list[tuple[_Sample, _Sample, float]]) -> float:
    """Smallest exact lower bound of the distance over the proven intervals (refining only
    those that can hold it): ``(D_a + D_b - Delta) / 2``."""
    best = math.inf
    keyed = sorted(((a.d_lo + b.d_lo - delta) / 2.0, n) for n, (a, b, delta) in enumerate(leaves))
    for lo, n in keyed:
        if lo > best:
            break
        a, b, delta = leaves[n]
        best = min(best, (a.exact()[0] + b.exact()[0] - delta) / 2.0)
    return best


def _limits_and_statics(judge: _Judge, path: np.ndarray, grid: list[tuple[int, float]],
                        tol: float) -> list[tuple[tuple[int, float, int, int], Violation]]:
    """Limit and statics violations at the ``grid`` points of ``path``, vectorised; a point
    gets the straightforward per-point check wherever the vectorised one cannot decide."""
    robot = judge.scene.robot
    qs = np.stack([path[i] if t == 0.0 else path[i] + t * (path[i + 1] - path[i])
                   for i, t in grid])
    out: list[tuple[tuple[int, float, int, int], Violation]] = []
    for n in np.flatnonzero(_maybe_outside_limits(robot, qs, tol)):
        i, t = grid[n]
        out += [((i, t, 0, 0), Violation(ViolationKind.LIMITS, problem, i, t))
                for problem in robot.limit_violations(qs[n], tol=tol)]
    if judge.statics is not None:
        for n, detail in _statics_failures(judge.statics, qs):
            i, t = grid[n]
            out.append(((i, t, 1, 0), Violation(ViolationKind.STATICS, detail, i, t)))
    return out


def _maybe_outside_limits(robot, qs: np.ndarray, tol: float) -> np.ndarray:
    """``(N,)`` bool: where :meth:`Robot.limit_violations` reports something, from the same
    :meth:`Robot.limit_excess` evaluated for all samples at once."""
    outer, inner, lengths = robot.limit_excess(qs)
    return (np.any(outer > tol, axis=1) | np.any(inner > tol, axis=1)
            | np.any(lengths > tol, axis=1))


def _statics_failures(statics: Statics, qs: np.ndarray) -> list[tuple[int, str]]:
    """``[(sample index, detail)]`` of every configuration no efforts in range hold
    (:meth:`Statics.unheld`, batched)."""
    return [(n, "; ".join(res.violations)) for n, res in statics.unheld(qs)]


def _finish(violations: list[Violation], goal: tuple[list[Violation], tuple], stats: dict
            ) -> Verification:
    """The verdict from the motion's violations, the goal's (:func:`_goal_violations`) and
    the sampling statistics."""
    goal_violations, (tip_error, direction_error, wrap) = goal
    violations = violations + goal_violations
    violations.sort(key=lambda v: (v.waypoint is not None, v.waypoint or 0, v.t))
    return Verification(not violations, tuple(violations), stats["min_distance"],
                        stats["proven"], tip_error, direction_error, wrap, stats["samples"])


def _goal_violations(scene: Scene, last: np.ndarray, K: int
                     ) -> tuple[list[Violation], tuple[float | None, float | None, float | None]]:
    """The goal's violations at the final configuration ``last`` ``(n_sections, 3)`` and
    ``(tip error [m], direction error [rad], wrap angle [rad])`` (None where n/a)."""
    robot, goal = scene.robot, scene.goal
    violations: list[Violation] = []
    tip_error = direction_error = wrap = None
    if isinstance(goal, ReachGoal):
        T = robot.tip_transform(last)
        tip_error = float(np.linalg.norm(T[:3, 3] - goal.position))
        if tip_error > goal.tolerance:
            violations.append(Violation(ViolationKind.GOAL, f"tip {tip_error:.4g} m from the "
                                        f"goal, tolerance {goal.tolerance:.4g} m", K - 1))
        if goal.direction is not None:
            cos = float(np.clip(T[:3, 2] @ goal.direction, -1.0, 1.0))
            direction_error = math.acos(cos)
            if direction_error > goal.direction_tolerance:
                violations.append(Violation(
                    ViolationKind.GOAL, f"tip direction {math.degrees(direction_error):.3g} "
                    f"deg off, tolerance {math.degrees(goal.direction_tolerance):.3g} deg",
                    K - 1))
    else:
        wrap, band = wrap_measures(scene, last)
        if abs(wrap) < goal.angle:
            violations.append(Violation(ViolationKind.GOAL, f"winds {math.degrees(abs(wrap)):.4g}"
                                        f" deg, at least {math.degrees(goal.angle):.4g} deg "
                                        "required", K - 1))
        if band > goal.gap + 1e-9:
            violations.append(Violation(ViolationKind.GOAL, f"a wrapping section is "
                                        f"{band:.4g} m from {goal.object}, gap {goal.gap:.4g} m",
                                        K - 1))
    return violations, (tip_error, direction_error, wrap)


def wrap_measures(scene: Scene, q: np.ndarray, points_per_section: int = 64
                  ) -> tuple[float, float]:
    """``(winding angle [rad], largest surface gap [m])`` of the wrapping sections at
    ``q``: the gap is the largest distance from the arm's surface (backbone distance minus
    the radius) to the wrapped object's surface over the backbone samples."""
    goal = scene.goal
    assert isinstance(goal, WrapGoal)
    pts, _ = scene.robot.backbone(q, points_per_section)
    chosen = [k - 1 for k in goal.sections]
    ordered = np.concatenate([pts[k] for k in chosen])
    angle = winding_angle(ordered, goal.axis_point, goal.axis_direction)
    radii = np.concatenate([np.full(points_per_section, scene.robot.sections[k].diameter / 2)
                            for k in chosen])
    gap = signed_distance(scene.obstacle(goal.object), ordered) - radii
    return angle, float(gap.max())
