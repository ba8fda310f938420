"""The planner's knobs: :class:`PlanOptions`, one frozen, validated dataclass that the
library (:func:`planner.plan`), the command line (``tentacle plan``) and the benchmark
(``tentacle bench``) share.

A field left at None takes the scene's own value (``planner:`` block of the scene file):
``seed``, ``time_limit`` [s] and ``waypoints``. :meth:`PlanOptions.resolved` fills them in
for one scene.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["OMPL_ANYTIME_PLANNERS", "OMPL_PLANNERS", "OMPL_REFUSED_PLANNERS", "PlanOptions",
           "ompl_planner_problem"]

#: OMPL geometric planners accepted by name (``ompl.geometric`` 2.0.1).
OMPL_PLANNERS: tuple[str, ...] = ("AORRTC", "BFMT", "BITstar", "BKPIECE1", "FMT",
                                  "InformedRRTstar", "KPIECE1", "LBKPIECE1", "RRT",
                                  "RRTConnect", "RRTstar", "SORRTstar")
#: Planners refused, with the reason.
OMPL_REFUSED_PLANNERS: dict[str, str] = {
    "PRM": "deadlocks with a Python validity checker (its roadmap thread needs the GIL)",
    "PRMstar": "deadlocks with a Python validity checker (its roadmap thread needs the GIL)",
}
#: Asymptotically optimal planners: they keep improving until stopped.
OMPL_ANYTIME_PLANNERS: frozenset[str] = frozenset(
    {"AORRTC", "BITstar", "FMT", "BFMT", "InformedRRTstar", "RRTstar", "SORRTstar"})


def ompl_planner_problem(name: str) -> str | None:
    """Why ``name`` is not an OMPL planner the guesses accept, or None when it is."""
    if name in OMPL_REFUSED_PLANNERS:
        return f"{name} is not supported: {OMPL_REFUSED_PLANNERS[name]}"
    if name not in OMPL_PLANNERS:
        return f"unknown OMPL planner {name!r}; choose one of {', '.join(OMPL_PLANNERS)}"
    return None


@dataclass(frozen=True)
class PlanOptions:
    """Every knob of a plan, checked when made (``ValueError`` names the field).

    Attributes:
        seed: seed of every random draw of the plan (IK starts, guesses); None takes the
            scene's ``planner.seed``. The same scene, options and seed give the same path.
        time_limit: wall clock [s] of the whole plan, verification included; None takes
            the scene's ``planner.time_limit``.
        waypoints: configurations of the path (>= 2); None takes the scene's
            ``planner.waypoints``.
        keep_best: try every guess within the time limit and return the verified path whose
            tip travels least (default: the first verified path).
        use_pushed: for a reach goal, try the straight line pushed clear of the obstacles
            as a path of its own (:mod:`planner.guesses.pushed`).
        use_leader: for a reach goal, refine the follow-the-leader guess
            (:mod:`planner.guesses.leader`).
        use_arc: try the growth along the one circular arc to the goal
            (:mod:`planner.guesses.arc`), as a path of its own and refined.
        use_curl: for a wrap goal, try curling onto the object through the goal's
            uncurled shape (:mod:`planner.guesses.curl`), as a path of its own and
            refined.
        use_ompl: refine OMPL guesses (:mod:`planner.guesses.ompl_guess`).
        ompl_planner: the OMPL geometric planner of those guesses, one of
            :data:`OMPL_PLANNERS`.
        compile: compile the NLPs' derivatives with the C compiler (cached on disk), before
            the time limit starts (a minute or two once per structure, then loaded;
            ``PlanResult.timings["compile"]``); used when :func:`planner.plan` makes its
            own solver workspace.
        obstacle_slots: obstacle slots per backbone sample of the trajectory NLP (the
            primitives nearest each sample, :mod:`planner.nlp.slots`; >= 0, 0: every
            obstacle its own rows); None: the workspace's (a workspace ``plan`` makes has
            the default of :attr:`planner.nlp.options.SolverOptions.obstacle_slots`, 3).
            More slots keep a sample clear of more pieces at once, as inside a mesh ring
            that is many convex pieces round the hole, at a dearer iteration and a
            trajectory structure of its own.
            Used when :func:`planner.plan` makes its own solver workspace; a workspace
            given must have been built with the same count.
    """

    seed: int | None = None
    time_limit: float | None = None
    waypoints: int | None = None
    keep_best: bool = False
    use_pushed: bool = True
    use_leader: bool = True
    use_arc: bool = True
    use_curl: bool = True
    use_ompl: bool = True
    ompl_planner: str = "RRTConnect"
    compile: bool = False
    obstacle_slots: int | None = None

    def __post_init__(self) -> None:
        for name in ("keep_best", "use_pushed", "use_leader", "use_arc", "use_curl",
                     "use_ompl", "compile"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"PlanOptions.{name}: expected true or false, got "
                                 f"{getattr(self, name)!r}")
        if self.seed is not None:
            if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer):
                raise ValueError(f"PlanOptions.seed: expected an integer, got {self.seed!r}")
            if self.seed < 0:
                raise ValueError(f"PlanOptions.seed: expected >= 0, got {self.seed}")
            object.__setattr__(self, "seed", int(self.seed))
        if self.time_limit is not None:
            t = _number("time_limit", self.time_limit)
            if not (math.isfinite(t) and t > 0.0):
                raise ValueError(f"PlanOptions.time_limit: expected a finite number of "
                                 f"seconds > 0, got {self.time_limit!r}")
            object.__setattr__(self, "time_limit", t)
        for name, minimum in (("waypoints", 2), ("obstacle_slots", 0)):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _integer(name, getattr(self, name), minimum))
        if not isinstance(self.ompl_planner, str):
            raise ValueError(f"PlanOptions.ompl_planner: expected a name, got "
                             f"{self.ompl_planner!r}")
        if self.use_ompl and (why := ompl_planner_problem(self.ompl_planner)) is not None:
            raise ValueError(f"PlanOptions.ompl_planner: {why}")

    def replace(self, **changes: Any) -> PlanOptions:
        """A copy with ``changes`` (validated; an unknown name is a ``TypeError``)."""
        return dataclasses.replace(self, **changes)

    def resolved(self, seed: int, time_limit: float, waypoints: int) -> PlanOptions:
        """A copy whose None fields take the given (the scene's) values."""
        return dataclasses.replace(
            self, seed=seed if self.seed is None else self.seed,
            time_limit=time_limit if self.time_limit is None else self.time_limit,
            waypoints=waypoints if self.waypoints is None else self.waypoints)


def _integer(name: str, value: Any, minimum: int) -> int:
    """``value`` as an int, or a ``ValueError`` naming ``PlanOptions.<name>`` when it is
    not an integer >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"PlanOptions.{name}: expected an integer >= {minimum}, got "
                         f"{value!r}")
    return int(value)


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"PlanOptions.{name}: expected a number, got {value!r}")
    return float(value)
