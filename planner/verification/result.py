"""What :func:`planner.verification.judge.verify` takes and returns: its options, the
violations it finds and its verdict. All immutable.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

__all__ = ["ENGINES", "KeyedViolation", "Verification", "VerifyOptions", "Violation",
           "ViolationKind"]

#: The motion engines of :attr:`VerifyOptions.engine`.
ENGINES = ("batch", "fcl")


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
    """Resolution and tolerances of :func:`planner.verification.judge.verify`.

    Attributes:
        capsule_tolerance: largest radius inflation of the capsule chain [m].
        clearance_slack: fraction of the scene's clearance forgiven along the motion
            (the optimiser enforces the clearance at samples of its own).
        max_bisections: how often a segment's sub-step may be halved to prove clearance.
        step_factor: a collision sample's step lets each section move this many times its
            margin at the last sample (positive; at most 1 bisects a step only where the
            shortest step, ``sample_spacing``, exceeds that; larger factors take fewer
            samples where the margins change slowly).
        limit_tolerance: tolerance on material and actuator-length limits [m].
        sample_spacing: largest displacement bound between the grid points of limits and
            statics, and the shortest step between collision samples [m]; None uses the
            clearance (or 5 mm when the clearance is 0).
        first_violation: stop at the first violation found (the verdict is the same, the
            violations and statistics cover only what was checked until then: the goal,
            then limits and statics on the grid, then the motion in path order). The
            planner judges its candidates so; a rejected path then costs a fraction.
        engine: how the motion is measured: ``"batch"`` (the default) measures the
            primitive obstacles in NumPy, many samples per call
            (:mod:`planner.verification.batch_motion`), meshes with FCL; ``"fcl"``
            measures every obstacle with FCL, one sample at a time
            (:mod:`planner.verification.motion`). Both prove the same bound; their samples
            differ, their verdicts agree but where a margin is within rounding of zero or
            a proof needs more bisections than ``max_bisections`` allows in one of them.
        mesh_depth_spacing: the axis sample spacing [m] of the search for the deepest point
            of an arm section that overlaps a mesh (the depth a collision with a mesh
            reports, :func:`planner.geometry.penetration.penetration`); None uses
            ``capsule_tolerance``. The verdict never depends on it (an overlap rejects
            the path at any depth): only the reported depth, exact when the deepest
            point's basin is wider than the spacing, else a lower bound within half of it,
            and, past an overlap, where the check samples next.
    """

    capsule_tolerance: float = 2e-4
    clearance_slack: float = 0.1
    max_bisections: int = 10
    step_factor: float = 1.5
    limit_tolerance: float = 1e-7
    sample_spacing: float | None = None
    first_violation: bool = False
    engine: str = "batch"
    mesh_depth_spacing: float | None = None

    def __post_init__(self) -> None:
        if not self.step_factor > 0.0:
            raise ValueError(f"step_factor must be positive, got {self.step_factor}")
        if self.mesh_depth_spacing is not None and not self.mesh_depth_spacing > 0.0:
            raise ValueError(f"mesh_depth_spacing must be positive or None, got "
                             f"{self.mesh_depth_spacing}")
        if self.engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, got {self.engine!r}")

    def required(self, clearance: float) -> float:
        """The distance [m] the motion must keep (proven) for a scene's ``clearance`` [m]:
        ``clearance (1 - clearance_slack)``."""
        return clearance * (1.0 - self.clearance_slack)


@dataclass(frozen=True)
class Verification:
    """The verdict. ``accepted`` iff there are no violations.

    ``min_clearance``: smallest capsule-chain distance to any obstacle at any sample [m]
    (the wrapped object excluded for its wrapping sections); ``proven_clearance``: the
    smallest lower bound of that distance proven along the motion between samples [m];
    ``tip_error``: distance of the final tip from a reach goal [m]; ``wrap_angle``: achieved
    winding angle [rad] of a wrap goal; ``samples``: configurations checked for collision;
    ``complete``: whether those statistics cover the whole path (False when the check
    stopped at its first violation, :attr:`VerifyOptions.first_violation`, or at its
    deadline: then they cover only what was checked before, and say little of the path).
    """

    accepted: bool
    violations: tuple[Violation, ...]
    min_clearance: float = math.inf
    proven_clearance: float = math.inf
    tip_error: float | None = None
    direction_error: float | None = None
    wrap_angle: float | None = None
    samples: int = 0
    complete: bool = True

    @property
    def message(self) -> str:
        if self.accepted:
            return "accepted"
        return "rejected: " + "; ".join(f"{v.kind.name.lower()}: {v}" for v in self.violations)


#: A violation with its sort key ``(waypoint, t, kind order, event)``: at one point of the
#: path limits (0) come before statics (1) and collision (2), each in the order found.
KeyedViolation = tuple[tuple[int, float, int, int], Violation]
