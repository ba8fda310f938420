"""What a plan returns: :class:`PlanResult` and its :class:`PlanStatus`.

``success`` is True only when :func:`planner.verification.judge.verify` accepted the returned path.
"""

from __future__ import annotations

import enum
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.verification import Verification


def json_ready(x: Any) -> Any:
    """Plain JSON data: arrays to lists, NumPy scalars to Python ones, NaN and inf to None."""
    if isinstance(x, np.ndarray):
        return json_ready(x.tolist())
    if isinstance(x, list | tuple):
        return [json_ready(v) for v in x]
    if isinstance(x, dict):
        return {k: json_ready(v) for k, v in x.items()}
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, float | np.floating):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


class PlanStatus(enum.Enum):
    """Outcome of :func:`planner.plan`, with a human message."""

    SOLVED = "solved: a path that verification accepts"
    INVALID_START = "the start configuration is in collision, outside a limit or not held"
    UNREACHABLE_GOAL = "the goal cannot be reached by this robot"
    NO_INITIAL_GUESS = "no initial guess could be found"
    SOLVER_FAILED = "the optimiser found no feasible path"
    TIME_LIMIT = "the time limit ran out before a verified path was found"
    VERIFICATION_FAILED = "the optimiser's path was rejected by verification"

    @property
    def message(self) -> str:
        return self.value


@dataclass(frozen=True)
class PlanResult:
    """A plan and everything measured about it.

    Attributes:
        status: the outcome; ``success`` iff ``status is PlanStatus.SOLVED``.
        path: ``(K, n_sections, 3)`` configurations ``(s, kx, ky)`` [m, 1/m], or empty
            ``(0, n, 3)`` when there is none.
        tip_positions: ``(K, 3)`` [m, world].
        actuator_lengths: ``(K, n_actuators)`` [m], section by section, pattern order.
        efforts: ``(K, n_efforts)`` holding efforts per waypoint (tensions [N], chamber
            pressures [Pa]; NaN where statics were not modelled or infeasible).
        effort_names: names of the effort columns.
        min_clearance: smallest obstacle distance found by verification [m]; NaN when
            there is no path or its check stopped at the first violation (the planner
            judges so: the distance would be that of the part checked before).
        min_tension: smallest cable tension over the path [N] (NaN without cables).
        wrap_angle: achieved winding angle [rad] for a wrap goal, else None.
        tip_error: final tip distance from a reach goal [m], else None.
        seed: the winning initial guess, e.g. ``"straight"`` or ``"ompl:RRTConnect:3"``.
        timings: seconds per stage (``build``, ``ik``, ``guess``, ``solve``, ``verify``,
            ``total``; with :attr:`planner.options.PlanOptions.compile` also ``compile``,
            the compile before the time limit began, not in ``total``), and counts:
            ``trajectory_solves``, ``ik_iterations``, ``nlp_converged`` (trajectory solves
            IPOPT called converged, or that stopped early at a feasible iterate whose cost
            had stalled), ``nlp_rejected`` (of those, the ones verify rejected),
            ``nlp_early`` and ``nlp_early_rejected`` (the same of the early stops alone).
        iterations: IPOPT iterations of the winning solve; solver_status: IPOPT's return
            status string.
        verification: the verdict on ``path`` (None when there is no path).
        message: a human summary.
    """

    status: PlanStatus
    path: np.ndarray = field(repr=False)
    tip_positions: np.ndarray = field(repr=False)
    actuator_lengths: np.ndarray = field(repr=False)
    efforts: np.ndarray = field(repr=False)
    effort_names: tuple[str, ...] = ()
    min_clearance: float = math.nan
    min_tension: float = math.nan
    wrap_angle: float | None = None
    tip_error: float | None = None
    seed: str | None = None
    timings: dict[str, float] = field(default_factory=dict)
    iterations: int | None = None
    solver_status: str | None = None
    verification: Verification | None = field(default=None, repr=False)
    message: str = ""

    @property
    def success(self) -> bool:
        return self.status is PlanStatus.SOLVED

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready plain data (lists, floats, strings; NaN and inf as None)."""

        out = {
            "success": self.success,
            "status": self.status.name.lower(),
            "message": self.message or self.status.message,
            "seed": self.seed,
            "path": self.path,
            "tip_positions": self.tip_positions,
            "actuator_lengths": self.actuator_lengths,
            "efforts": self.efforts,
            "effort_names": list(self.effort_names),
            "min_clearance": self.min_clearance,
            "min_tension": self.min_tension,
            "wrap_angle": self.wrap_angle,
            "tip_error": self.tip_error,
            "timings": self.timings,
            "iterations": self.iterations,
            "solver_status": self.solver_status,
            "verification": None if self.verification is None else {
                "accepted": self.verification.accepted,
                "violations": [{"kind": v.kind.name.lower(), "waypoint": v.waypoint,
                                "t": v.t, "detail": v.detail}
                               for v in self.verification.violations],
                "complete": self.verification.complete,
                "proven_clearance": (self.verification.proven_clearance
                                     if self.verification.complete else None),
                "samples": self.verification.samples,
            },
        }
        return json_ready(out)

    def to_json(self, **kwargs: Any) -> str:
        """``json.dumps(self.to_dict(), **kwargs)``."""
        return json.dumps(self.to_dict(), **kwargs)
