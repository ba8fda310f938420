"""How a solve ended: IPOPT's ``return_status`` string mapped to :class:`SolveStatus` in one
place, so callers compare enum members instead of solver strings."""

from __future__ import annotations

import enum
from collections.abc import Mapping
from typing import Any


class SolveStatus(enum.Enum):
    """The outcome of an IPOPT solve. The values are IPOPT's ``return_status`` strings;
    :attr:`FAILED` stands for every other string (keep the raw string for reporting, see
    :func:`return_status`)."""

    SUCCEEDED = "Solve_Succeeded"
    ACCEPTABLE = "Solved_To_Acceptable_Level"
    INFEASIBLE = "Infeasible_Problem_Detected"
    #: the iteration callback stopped the solve: its deadline passed
    #: (:class:`planner.nlp.deadline.Deadline`)
    STOPPED = "User_Requested_Stop"
    #: the iteration callback stopped the solve at a feasible iterate whose cost had
    #: stalled (:attr:`planner.nlp.options.SolverOptions.early_stop`)
    FEASIBLE = "Feasible_Cost_Stalled"
    #: the iteration callback stopped the solve where its infeasibility had stalled
    #: (:class:`planner.nlp.deadline.InfeasibleStall`)
    STALLED = "Infeasibility_Stalled"
    MAX_ITERATIONS = "Maximum_Iterations_Exceeded"
    #: any other return status (restoration failure, evaluation errors, time limits of
    #: IPOPT's own, an empty status ...)
    FAILED = "failed"

    @classmethod
    def from_return_status(cls, status: str) -> SolveStatus:
        """The member of IPOPT's ``return_status`` string ``status`` (:attr:`FAILED` for a
        string without a member of its own)."""
        try:
            member = cls(status)
        except ValueError:
            return cls.FAILED
        return cls.FAILED if member is cls.FAILED else member

    @classmethod
    def from_ipopt(cls, stats: Mapping[str, Any]) -> SolveStatus:
        """The member of a solver's ``stats()`` dictionary (its ``return_status``)."""
        return cls.from_return_status(return_status(stats))

    @property
    def converged(self) -> bool:
        """True when the solve claims a solution: IPOPT's, to the tolerances or to the
        acceptable ones, or a feasible iterate whose cost stalled (:attr:`FEASIBLE`)."""
        return self in (SolveStatus.SUCCEEDED, SolveStatus.ACCEPTABLE, SolveStatus.FEASIBLE)


def return_status(stats: Mapping[str, Any]) -> str:
    """The raw ``return_status`` string of a solver's ``stats()`` ("" when it has none)."""
    return str(stats.get("return_status", ""))
