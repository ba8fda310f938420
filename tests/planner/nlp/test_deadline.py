"""IPOPT's iteration callback: the deadline, the early stop at a feasible iterate whose cost
has stalled, and the stop where the infeasibility has stalled."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from planner.nlp.deadline import Deadline, InfeasibleStall, row_violation
from planner.nlp.options import EarlyStop


def _arg(g: float, f: float) -> list:
    """The callback's inputs for one iterate of a single row ``g`` and cost ``f``."""
    values = {"g": g, "f": f}
    return [ca.DM(values[n]) if n in values else ca.DM() for n in ca.nlpsol_out()]


def test_the_iteration_callback_stops_where_the_rule_says() -> None:
    """The callback's rule on a hand-made sequence of iterates of one row ``g >= 0`` (stall
    0.1, window 2): an infeasible iterate, then feasible ones of cost 5, 4.8, 4.7. At
    4.8 the iterate two before is infeasible: no stop; at 4.7 the cost fell 0.3 over two
    iterations, below a tenth of 4.7: stop. Unarmed, only the deadline stops."""
    bounds = (np.zeros(1), np.full(1, np.inf))
    stop = Deadline("test_gate", 1, 1, 0)
    stop.arm(EarlyStop(0.1, 2, 1e-6), *bounds)
    said = [int(stop.eval(_arg(g, f))[0]) for g, f in ((-1.0, 10.0), (0.5, 5.0), (0.5, 4.8),
                                                         (0.5, 4.7))]
    assert said == [0, 0, 0, 1] and stop.early and not stop.stalled
    stop.arm(EarlyStop(0.01, 2, 1e-6), *bounds)  # 0.3 > 0.047: goes on
    assert [int(stop.eval(_arg(0.5, f))[0]) for f in (5.0, 4.8, 4.7)] == [0, 0, 0]
    stop.arm(None, *bounds)
    assert [int(stop.eval(_arg(0.5, 1.0))[0]) for _ in range(5)] == [0] * 5
    stop.deadline = 0.0  # passed
    assert int(stop.eval(_arg(-1.0, 1.0))[0]) == 1 and not stop.early


def test_the_row_violation_is_the_largest_excess_over_either_bound() -> None:
    """Rows ``0 <= g <= 1``: within them 0; 0.3 below the lower and 0.5 above the upper
    bound give 0.5; a NaN row is an unbounded violation; no rows, none."""
    lo, hi = np.zeros(3), np.ones(3)
    assert row_violation(np.array([0.0, 0.5, 1.0]), lo, hi) == 0.0
    assert row_violation(np.array([-0.3, 1.5, 0.5]), lo, hi) == pytest.approx(0.5)
    assert row_violation(np.array([0.5, math.nan, 0.5]), lo, hi) == math.inf
    assert row_violation(np.zeros(0), np.zeros(0), np.zeros(0)) == 0.0


def test_the_infeasibility_has_stalled_where_its_recent_least_is_not_below_half_the_old(
        ) -> None:
    """``InfeasibleStall(after=4, window=3, ratio=0.5, floor=0.01)`` on hand-made row
    violations. Past the fourth iterate the least of the last three is compared with the
    least before them:

    * 0.1, 0.08, 0.07, 0.06, 0.05: the last three's least (0.05) is more than half the
      earlier least (0.08): stalled at the fifth;
    * 0.1, 0.08, 0.03, 0.02, 0.01: 0.01 is below half of 0.08: not stalled;
    * the same stalling sequence a hundred times smaller: its recent least is below the
      floor (nearly feasible): not stalled;
    * four stalling iterates: not yet past ``after``."""
    rule = InfeasibleStall(after=4, window=3, ratio=0.5, floor=0.01)
    assert rule.stalled([0.1, 0.08, 0.07, 0.06, 0.05])
    assert not rule.stalled([0.1, 0.08, 0.07, 0.06])
    assert not rule.stalled([0.1, 0.08, 0.03, 0.02, 0.01])
    assert not rule.stalled([v / 100 for v in (0.1, 0.08, 0.07, 0.06, 0.05)])
    # a violation that rises again after a good iterate stalls too
    assert rule.stalled([0.1, 0.02, 0.05, 0.05, 0.05, 0.05])


def test_the_callback_stops_a_stalled_solve_and_says_so() -> None:
    """Armed with a stall rule (and no early stop), the callback follows one row ``g >= 0``
    through iterates at ``g = -0.1, -0.09, ...``: it stops at the first iterate the rule
    calls stalled, records it, and the early stop's flag stays down; armed again, the
    record is cleared."""
    rule = InfeasibleStall(after=3, window=2, ratio=0.5, floor=0.01)
    stop = Deadline("test_stall", 1, 1, 0)
    stop.arm(None, np.zeros(1), np.full(1, np.inf), rule)
    said = [int(stop.eval(_arg(g, 1.0))[0]) for g in (-0.1, -0.09, -0.085, -0.08)]
    assert said == [0, 0, 0, 1]
    assert stop.stalled and not stop.early
    assert stop.violations == pytest.approx([0.1, 0.09, 0.085, 0.08])
    stop.arm(None, np.zeros(1), np.full(1, np.inf), rule)
    assert not stop.stalled and stop.violations == []
    # the same iterates, each feasible: never stalled
    assert [int(stop.eval(_arg(0.1, 1.0))[0]) for _ in range(6)] == [0] * 6
