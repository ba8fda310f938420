"""IPOPT's iteration callback (:class:`Deadline`): the wall-clock deadline, the early stop at
a feasible iterate whose cost has stalled, and the stop of a solve whose infeasibility has
stalled (:class:`InfeasibleStall`).

The callback decides only when a solve ends, never what a built solver computes, so this
module is not among the sources a problem structure's digest covers
(:data:`planner.nlp.structure._SOURCES`): its rules change without a recompile."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from planner.nlp.options import EarlyStop


@dataclass(frozen=True)
class InfeasibleStall:
    """A solve's infeasibility has stalled once, past ``after`` iterations, the least row
    violation of its last ``window`` iterates is at least ``floor`` and at least ``ratio``
    times the least of every iterate before them (violations in the rows' own units, as
    :class:`~planner.nlp.options.EarlyStop`'s ``feasibility``: metres for clearance, scaled
    forces for statics).

    Such a solve seldom converges to a path that verify accepts, and it holds the time the
    other seeds need: the pipeline pauses it (:mod:`planner.pipeline`) and solves it again
    from its last path once they have had their turn."""

    after: int = 40
    window: int = 30
    ratio: float = 0.5
    floor: float = 5e-3

    def stalled(self, violations: list[float]) -> bool:
        """Whether the iterates' row violations ``violations`` (oldest first) have
        stalled."""
        n = len(violations)
        if n <= max(self.after, self.window):
            return False
        recent = min(violations[n - self.window:])
        before = min(violations[:n - self.window])
        return recent >= self.floor and recent >= self.ratio * before


def row_violation(g: np.ndarray, lbg: np.ndarray, ubg: np.ndarray) -> float:
    """The largest violation of the bounds ``lbg <= g <= ubg`` (``(ng,)`` each; 0 when every
    row holds, ``inf`` when ``g`` has a NaN)."""
    if g.size == 0:
        return 0.0
    worst = float(max(np.max(lbg - g), np.max(g - ubg), 0.0))
    return math.inf if math.isnan(worst) else worst


class Deadline(ca.Callback):
    """IPOPT iteration callback that stops the solve once ``deadline`` has passed (the
    wall-clock limit without rebuilding the solver for every budget), or, armed with
    the row bounds (:meth:`arm`) and

    * an :class:`~planner.nlp.options.EarlyStop`: at the first iterate that keeps every row
      to its ``feasibility`` and whose cost fell by at most ``stall`` of its size over the
      last ``window`` iterations (``early`` then records that the stop was this one);
    * an :class:`InfeasibleStall`: at the first iterate where the infeasibility has stalled
      (``stalled`` records it)."""

    def __init__(self, name: str, nx: int, ng: int, n_p: int) -> None:
        ca.Callback.__init__(self)
        self.sizes = {"x": nx, "lam_x": nx, "g": ng, "lam_g": ng, "lam_p": n_p, "f": 1}
        self.deadline = math.inf
        self.rule: EarlyStop | None = None
        self.stall: InfeasibleStall | None = None
        self.bounds: tuple[np.ndarray, np.ndarray] = (np.zeros(0), np.zeros(0))
        self.costs: list[float] = []
        self.violations: list[float] = []
        self.early = False
        self.stalled = False
        self._g, self._f = ca.nlpsol_out().index("g"), ca.nlpsol_out().index("f")
        self.construct(name, {})

    def arm(self, rule: EarlyStop | None, lbg: np.ndarray, ubg: np.ndarray,
            stall: InfeasibleStall | None = None) -> None:
        """Stop the next solve early by ``rule`` and ``stall`` (None: not by that rule),
        its rows' bounds ``lbg, ubg`` ``(ng,)``."""
        self.rule, self.stall, self.bounds = rule, stall, (lbg, ubg)
        self.costs, self.violations = [], []
        self.early = self.stalled = False

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "stop"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        n = self.sizes.get(ca.nlpsol_out(i), 0)
        return ca.Sparsity.dense(n) if n else ca.Sparsity(0, 0)

    def eval(self, arg: Any) -> list[Any]:
        if time.perf_counter() > self.deadline:
            return [1]
        rule, stall = self.rule, self.stall
        if rule is None and stall is None:
            return [0]
        lbg, ubg = self.bounds
        violation = row_violation(np.asarray(arg[self._g]).ravel(), lbg, ubg)
        if stall is not None:
            self.violations.append(violation)
            if stall.stalled(self.violations):
                self.stalled = True
                return [1]
        if rule is None:
            return [0]
        f = float(arg[self._f])
        feasible = violation <= rule.feasibility
        self.costs.append(f if feasible else math.nan)
        k = len(self.costs) - 1 - rule.window
        # NaN (an infeasible iterate then) compares False: no stop
        if feasible and k >= 0 and self.costs[k] - f <= rule.stall * abs(f):
            self.early = True
            return [1]
        return [0]
