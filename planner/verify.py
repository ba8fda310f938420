"""The independent judge of a path: collisions, clearance, limits, statics and the goal.

:func:`verify` checks a path ``(K, n_sections, 3)`` against its scene with FCL and the
kinematic model, never with the optimiser's own constraint functions.

Collision-free motion, proven: between two samples ``t_1 < t_2`` of a segment every
point of the arm body moves at most ``Delta = bound (t_2 - t_1)``
(:func:`planner.motion.displacement_bound`), so if the capsule chain (which contains the
arm, :mod:`planner.arm_capsules`) keeps distance ``D_1`` and ``D_2`` at the samples, the
body keeps at least ``(D_1 + D_2 - Delta) / 2`` throughout. Each segment starts with
samples spaced ``Delta <= clearance`` and is bisected where that lower bound falls short of
the required distance, up to :attr:`VerifyOptions.max_bisections` times. So nothing can slip
between samples at all -- a fortiori nothing thicker than the clearance -- and a path is
accepted only when the bound proves ``clearance * (1 - clearance_slack)`` along the whole
motion (zero penetration of a wrapped object by its wrapping sections).

Limits (material eqs. 2-4, actuator lengths) and statics (efforts in range, cables only
pull) are checked at every sample of that same resolution: waypoints and sub-samples.
"""

from __future__ import annotations

import enum
import itertools
import logging
import math
from dataclasses import dataclass, field

import numpy as np

from kinematics import Statics
from planner.arm_capsules import ArmCapsules, arm_capsules
from planner.collision import CollisionWorld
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
        sample_spacing: largest displacement bound between initial samples [m]; None uses
            the clearance (or 5 mm when the clearance is 0).
    """

    capsule_tolerance: float = 2e-4
    clearance_slack: float = 0.1
    max_bisections: int = 10
    limit_tolerance: float = 1e-7
    sample_spacing: float | None = None


@dataclass(frozen=True)
class Verification:
    """The verdict. ``accepted`` iff there are no violations.

    ``min_clearance``: smallest capsule-chain distance to any obstacle at any sample [m]
    (the wrapped object excluded for its wrapping sections); ``proven_clearance``: the
    smallest lower bound proven along the motion [m]; ``tip_error``: distance of the final
    tip from a reach goal [m]; ``wrap_angle``: achieved winding angle [rad] of a wrap goal;
    ``samples``: configurations checked.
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


@dataclass
class _Judge:
    """Per-call workspace: FCL worlds and the statics solver built from the scene."""

    scene: Scene
    options: VerifyOptions
    main: CollisionWorld = field(init=False)
    wrapped: CollisionWorld | None = field(init=False)
    wrap_sections: tuple[int, ...] = field(init=False)
    statics: Statics | None = field(init=False)

    def __post_init__(self) -> None:
        goal = self.scene.goal
        wrap_name = goal.object if isinstance(goal, WrapGoal) else None
        self.main = CollisionWorld.from_shapes(
            [o for o in self.scene.obstacles if o.name != wrap_name])
        self.wrapped = (CollisionWorld.from_shapes([self.scene.obstacle(wrap_name)])
                        if wrap_name else None)
        self.wrap_sections = (tuple(k - 1 for k in goal.sections)
                              if isinstance(goal, WrapGoal) else ())
        robot = self.scene.robot
        self.statics = (Statics(robot, self.scene.gravity, self.scene.payload_mass)
                        if all(sec.stiffness is not None for sec in robot.sections) else None)

    @property
    def required(self) -> float:
        return self.scene.planner.clearance * (1.0 - self.options.clearance_slack)

    def margins(self, caps: ArmCapsules) -> tuple[float, float, str]:
        """``(distance, margin, nearest)``: smallest obstacle distance [m] and the smallest
        distance minus what is required of it (>= 0 is fine), for one sample."""
        worst = self.main.capsule_clearance(caps)
        distance, margin, nearest = worst.distance, worst.distance - self.required, \
            worst.obstacle or ""
        if self.wrapped is not None:
            others = [k for k in range(self.scene.robot.n_sections)
                      if k not in self.wrap_sections]
            if others:
                c = self.wrapped.capsule_clearance(caps.select(others))
                distance = min(distance, c.distance)
                if c.distance - self.required < margin:
                    margin, nearest = c.distance - self.required, c.obstacle or ""
            c = self.wrapped.capsule_clearance(caps.select(self.wrap_sections))
            if c.distance < margin:  # wrapping sections may touch, not penetrate
                margin, nearest = c.distance, c.obstacle or ""
        return distance, margin, nearest


def verify(scene: Scene, path: np.ndarray, options: VerifyOptions | None = None
           ) -> Verification:
    """Judge ``path`` ``(K, n_sections, 3)`` for ``scene`` (see the module docstring).

    Every violation is reported with its waypoint (or segment and fraction) and reason.
    """
    options = options or VerifyOptions()
    robot = scene.robot
    path = np.asarray(path, dtype=float)
    n = robot.n_sections
    if path.ndim != 3 or path.shape[1:] != (n, 3) or path.shape[0] < 1 or \
            not np.all(np.isfinite(path)):
        v = Violation(ViolationKind.SHAPE, f"expected a finite array (K, {n}, 3), got shape "
                      f"{path.shape}")
        return Verification(False, (v,))
    violations: list[Violation] = []
    if not np.allclose(path[0], scene.start, rtol=0.0, atol=1e-9):
        violations.append(Violation(ViolationKind.START, "the first waypoint differs from "
                                    "the scene's start", 0))
    judge = _Judge(scene, options)
    spacing = options.sample_spacing or (scene.planner.clearance or 5e-3)
    stats = {"samples": 0, "min_distance": math.inf, "proven": math.inf}

    def sample(i: int, t: float) -> tuple[float, float, str]:
        q = path[i] if t == 0.0 else path[i] + t * (path[i + 1] - path[i])
        stats["samples"] += 1
        for problem in robot.limit_violations(q, tol=options.limit_tolerance):
            violations.append(Violation(ViolationKind.LIMITS, problem, i, t))
        if judge.statics is not None:
            res = judge.statics.min_efforts(q)
            if not res.feasible:
                violations.append(Violation(ViolationKind.STATICS, "; ".join(res.violations),
                                            i, t))
        distance, margin, nearest = judge.margins(arm_capsules(robot, q,
                                                               options.capsule_tolerance))
        stats["min_distance"] = min(stats["min_distance"], distance)
        if distance < 0.0:
            violations.append(Violation(ViolationKind.COLLISION,
                                        f"overlaps {nearest} by {-distance:.4g} m", i, t))
        elif margin < 0.0:
            violations.append(Violation(ViolationKind.CLEARANCE,
                                        f"{distance:.4g} m from {nearest}, below the required "
                                        f"{judge.required:.4g} m", i, t))
        return distance, margin, nearest

    K = path.shape[0]
    first = sample(0, 0.0)
    for i in range(K - 1):
        bound = displacement_bound(robot, path[i], path[i + 1])
        steps = max(1, math.ceil(bound / spacing))
        ts = np.linspace(0.0, 1.0, steps + 1)
        prev = first
        for a, b in itertools.pairwise(ts):
            end = sample(i + 1, 0.0) if b == 1.0 else sample(i, float(b))
            _prove(sample, i, float(a), float(b), prev, end, bound, options.max_bisections,
                   violations, stats)
            prev = end
        first = prev
    return _finish(scene, path, violations, stats)


def _prove(sample, i: int, a: float, b: float, at_a: tuple, at_b: tuple, bound: float,
           depth: int, violations: list[Violation], stats: dict) -> None:
    """Prove the margin along ``[a, b]`` of segment ``i``, bisecting as needed."""
    lower = (at_a[1] + at_b[1] - bound * (b - a)) / 2.0
    if lower >= 0.0:
        stats["proven"] = min(stats["proven"], lower)
        return
    if at_a[1] < 0.0 or at_b[1] < 0.0:
        return  # already reported at the sample
    if depth == 0:
        stats["proven"] = min(stats["proven"], lower)
        violations.append(Violation(ViolationKind.CLEARANCE,
                                    f"cannot prove the clearance near {at_a[2] or at_b[2]}: "
                                    f"lower bound {lower:.4g} m short", i, (a + b) / 2))
        return
    mid = (a + b) / 2.0
    at_mid = sample(i, mid)
    _prove(sample, i, a, mid, at_a, at_mid, bound, depth - 1, violations, stats)
    _prove(sample, i, mid, b, at_mid, at_b, bound, depth - 1, violations, stats)


def _finish(scene: Scene, path: np.ndarray, violations: list[Violation],
            stats: dict) -> Verification:
    robot, goal, last = scene.robot, scene.goal, path[-1]
    K = path.shape[0]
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
    violations.sort(key=lambda v: (v.waypoint is not None, v.waypoint or 0, v.t))
    return Verification(not violations, tuple(violations), stats["min_distance"],
                        stats["proven"], tip_error, direction_error, wrap, stats["samples"])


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
