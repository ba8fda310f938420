"""The initial-guess protocol: a :class:`Guess` proposes candidate paths for one plan.

A guess reads what it needs from the :class:`~planner.context.PlanContext` (the scene, the
goal configuration, the solver workspace, the clock, the random generator) and yields
:class:`~planner.context.Candidate` paths of ``ctx.waypoints`` configurations, from the
start to ``ctx.q_goal`` (or to another configuration at the goal that the guess builds,
as :mod:`planner.guesses.arc` does: the judge checks the goal, and the trajectory NLP takes
a seed's last configuration as its goal's), until it has no more or the clock runs out. A
new guess is one module with one such class, added to a list in :mod:`planner.pipeline`.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Protocol

from planner.context import Candidate, PlanContext

__all__ = ["Guess"]


class Guess(Protocol):
    """Proposes candidate paths ``(ctx.waypoints, n_sections, 3)`` for one plan."""

    #: The candidates' source label (``Candidate.source``), e.g. ``"straight"``.
    name: str

    def propose(self, ctx: PlanContext) -> Iterator[Candidate]:
        """Candidates for ``ctx`` (whose ``q_goal`` is set; the guesses of
        :data:`planner.pipeline.GOAL_FREE` are also asked before the goal search, with
        ``q_goal`` None), best first. Work that must
        happen in plan order (random draws) may happen when called, the rest lazily as the
        iterator is advanced."""
        ...
