"""The independent judge: a path is accepted only when its motion is proven collision free
between waypoints and every waypoint keeps the limits, statics and the goal.

:func:`verify` (:mod:`~planner.verification.judge`) runs the checks in order; its options
and verdict live in :mod:`~planner.verification.result`, the worlds it measures in
:mod:`~planner.verification.worlds`, the checks in :mod:`~planner.verification.goal`,
:mod:`~planner.verification.limits` and the motion proof in
:mod:`~planner.verification.batch_motion` (primitives in NumPy, many samples at once; the
default) or :mod:`~planner.verification.motion` (FCL, one sample at a time;
``VerifyOptions(engine="fcl")``).
"""

from planner.verification.goal import goal_violations, wrap_measures
from planner.verification.judge import verify
from planner.verification.result import Verification, VerifyOptions, Violation, ViolationKind
from planner.verification.worlds import POOL_WORLDS, JudgePool, Worlds

__all__ = [
    "POOL_WORLDS",
    "JudgePool",
    "Verification",
    "VerifyOptions",
    "Violation",
    "ViolationKind",
    "Worlds",
    "goal_violations",
    "verify",
    "wrap_measures",
]
