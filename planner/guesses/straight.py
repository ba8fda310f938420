"""The straight line in configuration space from the start to the goal configuration."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from planner.context import Candidate, PlanContext

__all__ = ["StraightLine", "straight_line"]


def straight_line(q_a: np.ndarray, q_b: np.ndarray, waypoints: int) -> np.ndarray:
    """``(waypoints, n_sections, 3)``: evenly spaced on the line in ``(s, kx, ky)`` from
    ``q_a`` to ``q_b`` ``(n_sections, 3)``, both included."""
    t = np.linspace(0.0, 1.0, waypoints)[:, None, None]
    return (1.0 - t) * np.asarray(q_a, float)[None] + t * np.asarray(q_b, float)[None]


@dataclass(frozen=True)
class StraightLine:
    """The straight line from the start to ``ctx.q_goal``: often free, and the simplest
    seed of the trajectory NLP."""

    name: str = "straight"

    def propose(self, ctx: PlanContext) -> Iterator[Candidate]:
        assert ctx.q_goal is not None
        yield Candidate(straight_line(ctx.scene.start, ctx.q_goal, ctx.waypoints), self.name)
