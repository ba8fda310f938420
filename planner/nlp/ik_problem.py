"""The goal-only IK problem: one configuration and its efforts under every constraint of
:mod:`planner.nlp.context`, at the goal (:func:`build_ik`), with its IPOPT solver and, for
a reach goal without a tip direction, Gauss-Newton SQPs."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from planner.geometry.convex import PieceStore
from planner.nlp.compiled import compile_library, compile_sources
from planner.nlp.context import (
    Context,
    Fields,
    MeshModel,
    Rows,
    config_rows,
    effort_bounds,
    goal_rows,
    mesh_data,
)
from planner.nlp.deadline import Deadline
from planner.nlp.distance import N_SHAPE_PARAMS
from planner.nlp.keys import ProblemKey, piece_store
from planner.nlp.layout import N_REACH_PARAMS, N_WRAP_PARAMS, z_bounds
from planner.nlp.options import CostWeights, SolverOptions
from planner.nlp.solve import (
    SQP_TOL_PR,
    BuiltProblem,
    GaussNewton,
    nlpsol,
    nlpsol_library,
)
from planner.nlp.structure import (
    cached_or_built,
    library_job,
    read_manifest,
    write_manifest,
)
from planner.scene.model import Scene

logger = logging.getLogger(__name__)

#: The oracle functions ``sqpmethod`` builds and evaluates (CasADi 3.8).
_SQP_FUNCTIONS = ("nlp_fg", "nlp_grad", "nlp_jac_fg")
#: ... and IPOPT's (``no_nlp_grad``).
_IPOPT_FUNCTIONS = ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l")


def _param_symbols(ctx: Context, n: int) -> tuple[Any, Any, Any, Any, Any, Any, Any]:
    """``(start_z_flat, start_z, slots, clearance, obstacles, goal, extra)``; the
    configuration is a plain flat symbol (row-major) and its (n, 3) view; ``extra``: the
    step bound, the travel bound and the margin scale (the parameter layout's last three
    parts, :class:`planner.nlp.layout.ParameterLayout`)."""
    sym = ca.SX  # a mesh field enters as a call node
    start_flat = sym.sym("start_z", 3 * n)
    start_z = ca.reshape(start_flat, 3, n).T
    slot_p = sym.sym("slots", ctx.slot_size)
    clearance = sym.sym("clearance")
    obstacle_p = sym.sym("obstacles", ctx.n_prim * N_SHAPE_PARAMS)
    goal_p = sym.sym("goal", N_WRAP_PARAMS if ctx.wrap else N_REACH_PARAMS)
    extra = sym.sym("extra", 3)
    return start_flat, start_z, slot_p, clearance, obstacle_p, goal_p, extra


def _ik_cost(ctx: Context, q: Any, z: Any, z_flat: Any, start_z: Any, start_flat: Any,
             e: Any, goal_p: Any) -> tuple[Any, Any]:
    """``(cost, residuals)`` of the IK (see :func:`build_ik`; residuals None for a wrap
    goal)."""
    if ctx.wrap:
        return ca.sumsqr(z - start_z) + 1e-3 * ca.sumsqr(e), None
    # Least squares on the goal (a local minimum instead of a local infeasibility
    # when a start is poor); the solution is accepted only within tolerance.
    T = ctx.robot.tip_transform(q)
    res = [(T[:3, 3] - goal_p[:3]) / goal_p[3]]
    if ctx.reach_direction:
        res.append(ca.fmax(0.0, goal_p[7] - ca.dot(T[:3, 2], goal_p[4:7]))
                   / (1.0 - goal_p[7]))
    residuals = ca.vertcat(*res, 1e-2 * (z_flat - start_flat), math.sqrt(1e-5) * e)
    return ca.sumsqr(residuals), residuals


def build_ik(scene: Scene, key: ProblemKey, options: SolverOptions,
             fields: Fields | None = None, pieces: PieceStore | None = None
             ) -> BuiltProblem:
    """Goal-only IK: one configuration and its efforts under every constraint (``fields``,
    ``pieces``: see :func:`planner.nlp.trajectory.build_trajectory`).

    Reach: least squares ``|tip - goal|^2 / tol^2 + (max(0, cos_tol - t.d) / (1 - cos_tol))^2``
    (tolerances shrunk by ``GOAL_SAFETY``) plus a small pull ``1e-4 |z - z_start|^2`` (prefer
    goals near the start: the straight line then often suffices), kept as residuals for
    the Gauss-Newton SQP that ``built.gauss_newton.full`` holds (:func:`_gauss_newton_sqp`,
    when ``options.gauss_newton_ik`` and the goal has no tip direction), and for a second
    SQP without the clearance rows, ``built.gauss_newton.free`` (a reach goal's clearance
    rows come last, after ``n_free_rows`` others; see
    :func:`planner.nlp.solve.clearance_holds`). Wrap: the goal rows as constraints, cost
    ``|z - z_start|^2`` (IPOPT only).

    Without meshes, the solvers come compiled from the cache where they are there
    (:mod:`planner.nlp.structure`, as the trajectory NLP's)."""
    t0 = time.perf_counter()
    ctx = Context(scene, key, fields,
                  piece_store(options.cache_dir) if pieces is None else pieces)
    solvers = _solvers(ctx, scene, key, options)
    zlo, zhi = z_bounds(ctx.robot)
    elo, ehi = effort_bounds(ctx)
    return BuiltProblem(
        key, "ik", solvers.solver, 1, ctx.nx, np.concatenate([zlo.ravel(), elo]),
        np.concatenate([zhi.ravel(), ehi]), ctx.scaling, time.perf_counter() - t0,
        solvers.lb_fn.size1_out(0), context=ctx, x_layout=ctx.variable_layout(1, 1),
        p_layout=ctx.parameter_layout(1), stop=solvers.stop, lb_fn=solvers.lb_fn,
        ub_fn=solvers.ub_fn, gauss_newton=solvers.gauss_newton)


@dataclass(frozen=True)
class IkSolvers:
    """The IK's IPOPT solver and its deadline, its rows' bounds ``p -> lbg`` and ``p ->
    ubg``, and its Gauss-Newton SQPs (None where it has none)."""

    solver: ca.Function
    stop: Deadline
    lb_fn: ca.Function
    ub_fn: ca.Function
    gauss_newton: GaussNewton | None


def _solvers(ctx: Context, scene: Scene, key: ProblemKey, options: SolverOptions
             ) -> IkSolvers:
    """The IK's solvers: compiled from the cache, compiled now (``compile_derivatives``),
    or built for the virtual machine (starting a background compile where
    ``background_compile``); with meshes always built (the SQPs compiled on their own
    where ``compile_derivatives``)."""
    if ctx.has_mesh or not options.uses_cache:
        return _built_ik(ctx, options)
    return cached_or_built(
        "ik", scene, key, options, CostWeights(),
        load=lambda directory, digest: _load_ik(ctx, options, directory, digest),
        build=lambda: _built_ik(ctx, options),
        compile_into=lambda directory, digest: compile_ik(ctx, options, directory, digest))


def _built_ik(ctx: Context, options: SolverOptions) -> IkSolvers:
    """The IK's solvers built in CasADi (see :func:`build_ik`)."""
    n = ctx.robot.n_sections
    start_flat, start_z, slot_p, clearance, obstacle_p, goal_p, extra = _param_symbols(
        ctx, n)
    z_flat = ca.SX.sym("z", 3 * n)
    z = ca.reshape(z_flat, 3, n).T
    e = ca.SX.sym("e", ctx.nx)

    def ik_rows(mesh_model: MeshModel | None = None) -> tuple[Rows, Rows, int, Any]:
        rows, clear = Rows(), Rows()
        q, pts = config_rows(ctx, rows, z, e, slot_p, clearance, obstacle_p, final=True,
                             goal_p=goal_p, margin_scale=extra[2], clearance_rows=clear,
                             mesh_model=mesh_model)
        n_free = len(rows.g)  # the rows before the clearance rows
        rows.extend(clear)
        if ctx.wrap:
            goal_rows(ctx, rows, q, pts, goal_p)
        return rows, clear, n_free, q

    rows, clear, n_free, q = ik_rows()
    cost, residuals = _ik_cost(ctx, q, z, z_flat, start_z, start_flat, e, goal_p)
    x = ca.vertcat(z_flat, e)
    p = ca.vertcat(start_flat, clearance, slot_p, obstacle_p, goal_p, extra)
    g = ca.vertcat(*rows.g)
    assert p.numel() == ctx.parameter_layout(1).size
    derivatives = None
    if ctx.has_mesh and options.assembled_derivatives:
        derivatives = {"hess_lag": _modelled_hessian(ctx, x, p, cost, g.numel(), ik_rows)}
    solver, stop = nlpsol("ik", x, p, cost, g, options, derivatives)
    # Not with a tip direction: the optimum then often sits on the direction cone, where
    # the hinge's Gauss-Newton model jumps and the SQP cycles until it runs out of
    # iterations.
    gauss_newton = None
    if residuals is not None and options.gauss_newton_ik and not ctx.reach_direction:
        gauss_newton = _gauss_newtons(x, p, residuals, g, rows, clear, n_free, options)
    return IkSolvers(solver, stop, ca.Function("lbg", [p], [ca.vertcat(*rows.lb)]),
                     ca.Function("ubg", [p], [ca.vertcat(*rows.ub)]), gauss_newton)


def compile_ik(ctx: Context, options: SolverOptions, directory: Path, digest: str, *,
               concurrent: bool = True) -> None:
    """Compile the IK of ``ctx`` (no meshes) as structure ``digest``
    (:mod:`planner.nlp.structure`): IPOPT's oracle and derivative Functions, each
    Gauss-Newton SQP's, and the bounds and clearance slack, one library each.

    Raises:
        planner.nlp.compiled.CompileError: the compiler is missing or failed.
    """
    built = _built_ik(ctx, replace(options, compile_derivatives=False))
    solver, gn = built.solver, built.gauss_newton
    jobs = [library_job(directory, digest, "ipopt", [solver.oracle()] + [
        solver.get_function(n) for n in _IPOPT_FUNCTIONS], cse=True)]
    aux = [built.lb_fn, built.ub_fn]
    meta: dict[str, Any] = {"n_free_rows": None}
    if gn is not None:
        for role, sqp in (("gn", gn.full), ("gn_free", gn.free)):
            jobs.append(library_job(directory, digest, role, [sqp.oracle()] + [
                sqp.get_function(n) for n in (*_SQP_FUNCTIONS, "nlp_hess_l")], cse=True))
        aux.append(gn.clearance_slack)
        meta["n_free_rows"] = gn.n_free_rows
    jobs.append(library_job(directory, digest, "aux", aux))
    compile_sources(jobs, directory, concurrent=concurrent)
    write_manifest(directory, digest, {role: path.name for (_, path, _), role in zip(
        jobs, ["ipopt", *(["gn", "gn_free"] if gn else []), "aux"], strict=True)}, meta)


def _load_ik(ctx: Context, options: SolverOptions, directory: Path, digest: str
             ) -> IkSolvers | None:
    """The IK's solvers loaded from compiled structure ``digest``, or None where there is
    none (:func:`planner.nlp.structure.read_manifest`)."""
    manifest = read_manifest(directory, digest)
    if manifest is None:
        return None
    try:
        libs = {role: str(directory / name) for role, name in manifest["libraries"].items()}
        lb_fn, ub_fn = ca.external("lbg", libs["aux"]), ca.external("ubg", libs["aux"])
        solver, stop = nlpsol_library("ik", libs["ipopt"], 3 * ctx.robot.n_sections + ctx.nx,
                                      lb_fn.size1_out(0), lb_fn.size1_in(0), options)
        gauss_newton = None
        if manifest["meta"]["n_free_rows"] is not None:
            opts = _sqp_options(options)
            gauss_newton = GaussNewton(
                ca.nlpsol("ik_gn", "sqpmethod", libs["gn"], opts),
                ca.nlpsol("ik_gn_free", "sqpmethod", libs["gn_free"], opts),
                int(manifest["meta"]["n_free_rows"]),
                ca.external("ik_clearance_slack", libs["aux"]))
    except (RuntimeError, KeyError, TypeError) as exc:
        logger.warning("compiled IK %s could not be loaded: %s", digest, exc)
        return None
    return IkSolvers(solver, stop, lb_fn, ub_fn, gauss_newton)


def _gauss_newtons(x: Any, p: Any, residuals: Any, g: Any, rows: Rows, clear: Rows,
                   n_free: int, options: SolverOptions) -> GaussNewton:
    """The IK's SQPs over every row ``g`` and over the ``n_free`` row groups of ``rows``
    before the clearance rows ``clear``, and the clearance rows' slack function."""
    full = _gauss_newton_sqp("ik_gn", x, p, residuals, g, options)
    free = _gauss_newton_sqp("ik_gn_free", x, p, residuals, ca.vertcat(*rows.g[:n_free]),
                             options)
    g_c, lb_c, ub_c = (ca.vertcat(*part) for part in (clear.g, clear.lb, clear.ub))
    slack = ca.Function("ik_clearance_slack", [x, p], [ca.vertcat(g_c - lb_c, ub_c - g_c)])
    return GaussNewton(full, free, int(sum(r.numel() for r in rows.g[:n_free])), slack)


def _modelled_hessian(ctx: Context, x: Any, p: Any, cost: Any, n_rows: int,
                      rows_of: Callable[[MeshModel], tuple[Rows, ...]]) -> ca.Function:
    """IPOPT's ``hess_lag`` of a one-configuration NLP with meshes (the IK): the exact
    Lagrangian Hessian, with the rows' mesh fields replaced by their :class:`MeshModel` s
    about the configuration's own backbone points (same derivatives), whose field
    gradients and Hessians come from :class:`planner.nlp.mesh_field.FieldDerivatives` in one
    NumPy call per mesh (:func:`planner.nlp.context.mesh_data`) instead of CasADi's
    B-spline Hessians. ``rows_of(model)``: the rows, in the order of ``g``, built on
    ``model``; ``x = (z row-major, e)``, the layout :func:`planner.nlp.context.mesh_data`
    reads."""
    M, n_mesh = ctx.robot.n_sections * ctx.m, len(ctx.mesh_fns)
    model = MeshModel(ca.SX.sym("p0", 3 * M), ca.SX.sym("grad", 3 * M * n_mesh),
                      ca.SX.sym("hess", 9 * M * n_mesh))
    g_model = ca.vertcat(*rows_of(model)[0].g)
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", n_rows)
    lagrangian = lam_f * cost + ca.dot(lam_g, g_model)
    hess = ca.Function("ik_hess_model", [x, p, lam_f, lam_g, model.p0, model.grad, model.hess],
                       [ca.triu(ca.hessian(lagrangian, x)[0])])
    data = mesh_data(ctx, True)
    xs, ps = ca.MX.sym("x", x.numel()), ca.MX.sym("p", p.numel())
    lf, lg = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_rows)
    return ca.Function("hess_lag", [xs, ps, lf, lg], [hess(xs, ps, lf, lg, *data(xs))],
                       ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])


def _sqp_options(options: SolverOptions) -> dict[str, Any]:
    """The options of the IK's Gauss-Newton ``sqpmethod`` (silent, ``daqp``) but its
    Hessian."""
    return {"qpsol": "daqp", "qpsol_options": {"error_on_fail": False},
            "max_iter": options.gauss_newton_iter, "tol_pr": SQP_TOL_PR,
            "tol_du": options.gauss_newton_tol,
            "max_iter_ls": options.gauss_newton_line_search,
            "beta": options.gauss_newton_beta, "hessian_approximation": "exact",
            "print_header": False, "print_iteration": False, "print_time": False,
            "print_status": False, "error_on_fail": False, "calc_lam_p": False}


def _gauss_newton_sqp(name: str, x: Any, p: Any, residuals: Any, g: Any,
                      options: SolverOptions) -> ca.Function:
    """CasADi ``sqpmethod`` with the ``daqp`` QP solver for ``min |residuals(x; p)|^2 s.t.
    g``, with the Gauss-Newton Hessian ``2 lam_f J_r^T J_r`` (the constraints' curvature
    left out: every QP is convex). Silent; at most ``options.gauss_newton_iter``
    iterations (it has no deadline of its own)."""
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", g.numel())
    J = ca.jacobian(residuals, x)
    hess = ca.Function("nlp_hess_l", [x, p, lam_f, lam_g],
                       [2.0 * lam_f * ca.mtimes(J.T, J)],
                       ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
    opts = {**_sqp_options(options), "hess_lag": hess}
    solver = ca.nlpsol(name, "sqpmethod",
                       {"x": x, "p": p, "f": ca.sumsqr(residuals), "g": g}, opts)
    if not options.compile_derivatives:
        return solver
    # The oracle and the functions sqpmethod evaluates it through, as one library (the
    # Gauss-Newton Hessian, a small share of the instructions, stays an option in the VM).
    fns = [solver.oracle()] + [solver.get_function(n) for n in _SQP_FUNCTIONS]
    library = compile_library(name, fns, options.cache_dir, cse=True)
    return ca.nlpsol(name, "sqpmethod", str(library), opts)
