"""Built solvers and running them: :class:`BuiltProblem` (an ``nlpsol`` with its bounds
and layouts), :func:`solve` (IPOPT under a wall-clock deadline, or the IK's Gauss-Newton
SQP) and :func:`clearance_holds`."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from planner.nlp.context import Context
from planner.nlp.keys import ProblemKey
from planner.nlp.layout import ParameterLayout, Scaling, VariableLayout
from planner.nlp.options import EarlyStop, SolverOptions
from planner.nlp.status import SolveStatus

#: Primal feasibility tolerance of the IK's Gauss-Newton SQP (``sqpmethod``'s ``tol_pr``).
SQP_TOL_PR = 1e-8


class Deadline(ca.Callback):
    """IPOPT iteration callback that stops the solve once ``deadline`` has passed (the
    wall-clock limit without rebuilding the solver for every budget), or, when armed
    with an :class:`EarlyStop` and the row bounds (:meth:`arm`), at the first iterate that
    keeps every row to its ``feasibility`` and whose cost fell by at most ``stall`` of its
    size over the last ``window`` iterations (``early`` then records that the stop was
    this one)."""

    def __init__(self, name: str, nx: int, ng: int, n_p: int) -> None:
        ca.Callback.__init__(self)
        self.sizes = {"x": nx, "lam_x": nx, "g": ng, "lam_g": ng, "lam_p": n_p, "f": 1}
        self.deadline = math.inf
        self.rule: EarlyStop | None = None
        self.bounds: tuple[np.ndarray, np.ndarray] = (np.zeros(0), np.zeros(0))
        self.costs: list[float] = []
        self.early = False
        self._g, self._f = ca.nlpsol_out().index("g"), ca.nlpsol_out().index("f")
        self.construct(name, {})

    def arm(self, rule: EarlyStop | None, lbg: np.ndarray, ubg: np.ndarray) -> None:
        """Stop the next solve early by ``rule`` (None: at the deadline only), its rows'
        bounds ``lbg, ubg`` ``(ng,)``."""
        self.rule, self.bounds = rule, (lbg, ubg)
        self.costs, self.early = [], False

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
        rule = self.rule
        if rule is None:
            return [0]
        lbg, ubg = self.bounds
        g = np.asarray(arg[self._g]).ravel()
        f = float(arg[self._f])
        feasible = bool(np.all(g >= lbg - rule.feasibility)
                        and np.all(g <= ubg + rule.feasibility))
        self.costs.append(f if feasible else math.nan)
        k = len(self.costs) - 1 - rule.window
        # NaN (an infeasible iterate then) compares False: no stop
        if feasible and k >= 0 and self.costs[k] - f <= rule.stall * abs(f):
            self.early = True
            return [1]
        return [0]


def nlpsol(name: str, x: Any, p: Any, f: Any, g: Any, options: SolverOptions,
           derivatives: dict[str, ca.Function] | None = None) -> tuple[ca.Function, Deadline]:
    """IPOPT for ``min f(x; p) s.t. g``; ``derivatives``: nlpsol's ``jac_g`` / ``hess_lag``
    Functions to use instead of CasADi's own."""
    stop = Deadline(f"{name}_deadline", x.numel(), g.numel(), p.numel())
    opts = options.ipopt()
    opts["iteration_callback"] = stop
    for option, fn in (derivatives or {}).items():
        if option != "hess_lag" or options.hessian_approximation == "exact":
            opts[option] = fn
    return ca.nlpsol(name, "ipopt", {"x": x, "p": p, "f": f, "g": g}, opts), stop


def nlpsol_library(name: str, library: str, nx: int, ng: int, n_p: int,
                   options: SolverOptions) -> tuple[ca.Function, Deadline]:
    """IPOPT for the NLP compiled into ``library`` (its oracle ``nlp`` and the derivative
    Functions IPOPT evaluates, :func:`planner.nlp.ik_problem.compile_ik`) with ``nx``
    variables, ``ng`` rows and ``n_p`` parameters, under a deadline as :func:`nlpsol`."""
    stop = Deadline(f"{name}_deadline", nx, ng, n_p)
    opts = options.ipopt()
    opts["iteration_callback"] = stop
    return ca.nlpsol(name, "ipopt", library, opts), stop


@dataclass(frozen=True)
class GaussNewton:
    """The IK's Gauss-Newton SQPs (:func:`planner.nlp.ik_problem.build_ik`): ``full`` over
    every row, ``free`` over the first ``n_free_rows`` rows only (the clearance rows come
    last); ``clearance_slack`` ``(x, p) -> (g_c - lb_c, ub_c - g_c)`` of the clearance
    rows."""

    full: ca.Function
    free: ca.Function
    n_free_rows: int
    clearance_slack: ca.Function


@dataclass
class BuiltProblem:
    """A built ``nlpsol`` and how to pack its variables (``x_layout``) and parameters
    (``p_layout``). ``lb_fn``, ``ub_fn``: ``p -> lbg``, ``p -> ubg``; ``stop``: the IPOPT
    solver's deadline callback; ``inner_rows``: rows of each inner configuration (a
    trajectory's); ``gauss_newton``: the IK's SQPs, when it has them."""

    key: ProblemKey
    kind: str  # "ik" | "trajectory"
    solver: ca.Function
    n_configs: int
    nx: int
    lbx: np.ndarray
    ubx: np.ndarray
    scaling: Scaling
    build_seconds: float
    n_constraints: int
    context: Context
    x_layout: VariableLayout
    p_layout: ParameterLayout
    stop: Deadline
    lb_fn: ca.Function
    ub_fn: ca.Function
    inner_rows: int | None = None
    gauss_newton: GaussNewton | None = None


def row_bounds(built: BuiltProblem, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(lbg, ubg)`` of ``built`` under the parameters ``p``."""
    lbg = np.asarray(built.lb_fn(p)).ravel()
    ubg = np.asarray(built.ub_fn(p)).ravel()
    return lbg, ubg


def solve(built: BuiltProblem, p: np.ndarray, x0: np.ndarray, deadline: float,
          gauss_newton: bool = False, clearance: bool = True,
          early: EarlyStop | None = None) -> tuple[np.ndarray, dict[str, Any], float]:
    """Run IPOPT silently until it converges or ``time.perf_counter()`` passes
    ``deadline`` [s] (checked every iteration): ``(x, stats, cost)``. ``early``: stop at
    a feasible iterate whose cost has stalled (:class:`EarlyStop`; ``stats["return_status"]``
    is then :attr:`SolveStatus.FEASIBLE`'s). ``gauss_newton``
    (an IK with a least-squares goal, ``built.gauss_newton`` set): the Gauss-Newton SQP
    instead, bounded by its iteration count, not the deadline; with ``clearance=False`` the
    SQP of the same problem without its clearance rows (see :func:`clearance_holds`).
    :meth:`planner.nlp.status.SolveStatus.from_ipopt` reads ``stats``."""
    lbg, ubg = row_bounds(built, p)
    if gauss_newton:
        assert built.gauss_newton is not None
        gn = built.gauss_newton.full if clearance else built.gauss_newton.free
        if not clearance:
            n_free = built.gauss_newton.n_free_rows
            lbg, ubg = lbg[:n_free], ubg[:n_free]
        sol = gn(x0=x0, p=p, lbx=built.lbx, ubx=built.ubx, lbg=lbg, ubg=ubg)
        try:
            stats = gn.stats()
        except RuntimeError:  # CasADi 3.8.2: no return status after a failed QP
            stats = {"return_status": "QP_failure", "success": False, "iter_count": 0}
        return np.asarray(sol["x"]).ravel(), stats, float(sol["f"])
    stop = built.stop
    stop.arm(early, lbg, ubg)
    stop.deadline = deadline
    sol = built.solver(x0=x0, p=p, lbx=built.lbx, ubx=built.ubx, lbg=lbg, ubg=ubg)
    stop.deadline = math.inf
    stats = dict(built.solver.stats())
    if stop.early:
        stats["return_status"] = SolveStatus.FEASIBLE.value
    stop.arm(None, lbg, ubg)
    return np.asarray(sol["x"]).ravel(), stats, float(sol["f"])


def clearance_holds(built: BuiltProblem, p: np.ndarray, x: np.ndarray) -> bool:
    """Whether the IK variables ``x`` keep every clearance row of ``built`` under the
    parameters ``p`` (to :data:`SQP_TOL_PR`, the tolerance the full SQP holds its rows
    to). A solution of the SQP without those rows (``solve(..., clearance=False)``) that
    keeps them is a solution of the whole problem: the rows it leaves out are inactive
    there."""
    assert built.gauss_newton is not None
    slack = np.asarray(built.gauss_newton.clearance_slack(x, p)).ravel()
    return bool(np.all(slack >= -SQP_TOL_PR))
