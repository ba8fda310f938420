"""Built solvers and running them: :class:`BuiltProblem` (an ``nlpsol`` with its bounds
and layouts), :func:`solve` (IPOPT under a wall-clock deadline and the stopping rules of
:mod:`planner.nlp.deadline`, or the IK's Gauss-Newton SQP) and :func:`clearance_holds`."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from planner.nlp.context import Context
from planner.nlp.deadline import Deadline, InfeasibleStall
from planner.nlp.keys import ProblemKey
from planner.nlp.layout import ParameterLayout, Scaling, VariableLayout
from planner.nlp.options import EarlyStop, SolverOptions
from planner.nlp.status import SolveStatus

#: Primal feasibility tolerance of the IK's Gauss-Newton SQP (``sqpmethod``'s ``tol_pr``).
SQP_TOL_PR = 1e-8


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
          early: EarlyStop | None = None, stall: InfeasibleStall | None = None
          ) -> tuple[np.ndarray, dict[str, Any], float]:
    """Run IPOPT silently until it converges or ``time.perf_counter()`` passes
    ``deadline`` [s] (checked every iteration): ``(x, stats, cost)``. ``early``: stop at
    a feasible iterate whose cost has stalled (:class:`EarlyStop`; ``stats["return_status"]``
    is then :attr:`SolveStatus.FEASIBLE`'s); ``stall``: stop where the infeasibility has
    stalled (:class:`~planner.nlp.deadline.InfeasibleStall`; then
    :attr:`SolveStatus.STALLED`'s). ``gauss_newton``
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
    stop.arm(early, lbg, ubg, stall)
    stop.deadline = deadline
    sol = built.solver(x0=x0, p=p, lbx=built.lbx, ubx=built.ubx, lbg=lbg, ubg=ubg)
    stop.deadline = math.inf
    stats = dict(built.solver.stats())
    if stop.early:
        stats["return_status"] = SolveStatus.FEASIBLE.value
    elif stop.stalled:
        stats["return_status"] = SolveStatus.STALLED.value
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
