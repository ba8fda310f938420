"""The trajectory NLP over ``K`` waypoints (:func:`build_trajectory`).

Cost (weights in :class:`planner.nlp.options.CostWeights`): ``w_path sum |dz_i|^2``
(configuration path length, squared normalised steps), ``w_smooth sum |z_{i+1} - 2 z_i +
z_{i-1}|^2``, ``w_tip sum |dtip_i|^2 / L^2`` (tip path, ``L`` the longest arm) and ``w_cable
sum |dl_i|^2 / L^2`` (actuator travel). Constraints (:mod:`planner.nlp.context`) hold at every
waypoint and at the midpoint of each segment; a step bound ``|dz_i|^2 <= step^2`` and a
bound on every backbone sample's displacement in space ``|p_j(z_{i+1}) - p_j(z_i)|^2 <=
travel^2`` (both parameters, from the guess: :func:`planner.nlp.refine.step_bound`) keep the
waypoints close enough for the midpoint checks to be representative;
:func:`planner.verification.judge.verify` judges the motion in between.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np

from planner.geometry.convex import PieceStore
from planner.nlp.assembly import (
    DerivativeBlocks,
    TrajectoryLayout,
    TrajectoryParts,
    block_hessian,
    block_jacobian,
    trajectory_hessian,
    trajectory_jacobian,
)
from planner.nlp.compiled import compile_functions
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
from planner.nlp.distance import N_SHAPE_PARAMS
from planner.nlp.keys import ProblemKey, piece_store
from planner.nlp.layout import N_REACH_PARAMS, N_WRAP_PARAMS, z_bounds
from planner.nlp.options import CostWeights, SolverOptions
from planner.nlp.solve import BuiltProblem, nlpsol
from planner.nlp.structure import (
    TrajectoryFunctions,
    cached_or_built,
    compile_structure,
    load_structure,
)
from planner.scene.model import Scene

logger = logging.getLogger(__name__)

#: The cost weights of a trajectory NLP built without weights of its own.
DEFAULT_WEIGHTS = CostWeights()


def config_function(ctx: Context, *, final: bool, modelled: bool = False
                    ) -> tuple[ca.Function, ca.Function]:
    """The rows of one configuration as SX Functions built once (a mesh field enters as a
    call node): ``(z, e, slots, clearance, obstacles, goal, margin_scale) -> g`` and
    ``(clearance, obstacles, goal) -> (lb, ub)``. ``modelled`` (with meshes): the mesh
    fields replaced by :class:`planner.nlp.context.MeshModel` s, whose ``p0, grad, hess``
    are three further inputs of ``g`` (for the derivative blocks).

    The trajectory NLP calls it at every waypoint and midpoint, so its expression graph is
    built once instead of ``2K - 1`` times."""
    robot = ctx.robot
    n = robot.n_sections
    sym = ca.SX  # a mesh field enters as a call node
    z = sym.sym("z", n, 3)
    e = sym.sym("e", ctx.nx)
    slot_p = sym.sym("slots", ctx.slot_size)
    clearance = sym.sym("clearance")
    obstacle_p = sym.sym("obstacles", ctx.n_prim * N_SHAPE_PARAMS)
    goal_p = sym.sym("goal", N_WRAP_PARAMS if ctx.wrap else N_REACH_PARAMS)
    rows = Rows()
    margin = sym.sym("margin_scale")
    model, further = None, []
    if modelled and ctx.mesh_fns:
        M, n_mesh = n * ctx.m, len(ctx.mesh_fns)
        further = [sym.sym("p0", 3 * M), sym.sym("grad", 3 * M * n_mesh),
                   sym.sym("hess", 9 * M * n_mesh)]
        model = MeshModel(*further)
    q, pts = config_rows(ctx, rows, z, e, slot_p, clearance, obstacle_p, final=final,
                         goal_p=goal_p, margin_scale=margin, mesh_model=model)
    if final:
        goal_rows(ctx, rows, q, pts, goal_p)
    name = ("config_final" if final else "config") + ("_modelled" if further else "")
    rows_fn = ca.Function(name, [z, e, slot_p, clearance, obstacle_p, goal_p, margin,
                                 *further],
                          [ca.vertcat(*rows.g)],
                          ["z", "e", "slots", "clearance", "obstacles", "goal", "margin_scale",
                           *(("p0", "grad", "hess") if further else ())], ["g"])
    # The bounds depend on the parameters only.
    bounds_fn = ca.Function(f"{name}_bounds", [clearance, obstacle_p, goal_p],
                            [ca.vertcat(*rows.lb), ca.vertcat(*rows.ub)],
                            ["clearance", "obstacles", "goal"], ["lb", "ub"])
    return rows_fn, bounds_fn


@dataclass(frozen=True)
class _Symbols:
    """The MX symbols of a trajectory NLP over ``K`` waypoints: ``flat`` the start's and
    ``z_1 .. z_{K-1}``'s flat row-major configurations (``Z`` their ``(n, 3)`` views), the
    efforts at the waypoints ``1 .. K-1`` (``E_way``) and midpoints (``E_mid``), and the
    parameters."""

    flat: list[Any]
    Z: list[Any]
    clearance: Any
    slot_p: Any
    slots_inner: Any
    slots_last: Any
    obstacle_p: Any
    goal_p: Any
    extra: Any  # step bound, travel bound, margin scale
    step: Any
    travel_bound: Any
    margin: Any
    E_way: list[Any]
    E_mid: list[Any]

    @classmethod
    def of(cls, ctx: Context, K: int) -> _Symbols:
        n, sym = ctx.robot.n_sections, ca.MX
        # MX inputs must be plain symbols: flat row-major vectors, reshaped to (n, 3).
        flat = [sym.sym("start_z", 3 * n)] + [sym.sym(f"z{i}", 3 * n) for i in range(1, K)]
        Z = [ca.reshape(f, 3, n).T for f in flat]
        clearance = sym.sym("clearance")
        # slots of every configuration but the start: the inner ones in the layout's order
        # (waypoints 1..K-2, midpoints 0..K-2), then the final waypoint
        # (:func:`planner.nlp.layout.slot_configs`)
        slot_p = sym.sym("slots", ctx.slot_size * (2 * K - 2))
        slot_cols = ca.reshape(slot_p, ctx.slot_size, 2 * K - 2)
        slots_inner, slots_last = slot_cols[:, :2 * K - 3], slot_cols[:, 2 * K - 3]
        obstacle_p = sym.sym("obstacles", ctx.n_prim * N_SHAPE_PARAMS)
        goal_p = sym.sym("goal", N_WRAP_PARAMS if ctx.wrap else N_REACH_PARAMS)
        extra = sym.sym("extra", 3)
        step, travel_bound, margin = extra[0], extra[1], extra[2]
        E_way = [sym.sym(f"e{i}", ctx.nx) for i in range(1, K)]
        E_mid = [sym.sym(f"em{i}", ctx.nx) for i in range(K - 1)]
        return cls(flat, Z, clearance, slot_p, slots_inner, slots_last, obstacle_p, goal_p,
                   extra, step, travel_bound, margin, E_way, E_mid)

    @property
    def x(self) -> Any:
        return ca.vertcat(*self.flat[1:], *self.E_way, *self.E_mid)

    @property
    def p(self) -> Any:
        return ca.vertcat(self.flat[0], self.clearance, self.slot_p, self.obstacle_p,
                          self.goal_p, self.extra)


def trajectory_functions(ctx: Context, weights: CostWeights, K: int) -> TrajectoryFunctions:
    """The SX Functions of the trajectory NLP of ``ctx`` over ``K`` waypoints
    (:class:`planner.nlp.structure.TrajectoryFunctions`, each named as its field). With
    meshes the derivative blocks are those of the rows with the fields replaced by local
    models (``modelled``, see :func:`config_function`), whose data
    :func:`planner.nlp.context.mesh_data` supplies."""
    (inner, inner_bounds), (last, last_bounds) = (config_function(ctx, final=final)
                                                  for final in (False, True))
    flat_inner, flat_last = _flat_rows(ctx, inner, "inner"), _flat_rows(ctx, last, "last")
    sources = (flat_inner, flat_last)
    if ctx.has_mesh:
        sources = tuple(_flat_rows(ctx, config_function(ctx, final=final, modelled=True)[0])
                        for final in (False, True))
    travel, segment = _travel(ctx), _segment_cost(ctx, weights, K)
    zab = ca.SX.sym("zab", segment.size1_in(0))
    cost = segment(zab)
    return TrajectoryFunctions(
        inner=flat_inner, inner_bounds=_renamed(inner_bounds, "inner_bounds"),
        last=flat_last, last_bounds=_renamed(last_bounds, "last_bounds"),
        jac_inner=block_jacobian(sources[0], "jac_inner"),
        jac_last=block_jacobian(sources[1], "jac_last"),
        hess_inner=block_hessian(sources[0], "hess_inner"),
        hess_last=block_hessian(sources[1], "hess_last"),
        travel=travel, jac_travel=block_jacobian(travel, "jac_travel"),
        hess_travel=block_hessian(travel, "hess_travel"), segment=segment,
        grad_segment=ca.Function("grad_segment", [zab], [cost, ca.gradient(cost, zab)]),
        hess_segment=block_hessian(segment, "hess_segment"))


def _renamed(fn: ca.Function, name: str) -> ca.Function:
    """The SX Function ``fn`` under the name ``name``."""
    ins = fn.sx_in()
    return ca.Function(name, ins, fn.call(ins), fn.name_in(), fn.name_out())


def _config_args(s: _Symbols, K: int) -> tuple[Any, Any]:
    """``(v, slots)`` of the start, waypoints ``1 .. K-2`` and every midpoint (a column
    each, ``v = (z, e)``; the start's zero efforts and its slots are placeholders: its rows
    are dropped)."""
    flat = s.flat
    configs = [*flat[:K - 1], *[0.5 * (flat[i] + flat[i + 1]) for i in range(K - 1)]]
    efforts = [ca.DM.zeros(s.E_way[0].numel()), *s.E_way[:K - 2], *s.E_mid]
    v = ca.horzcat(*[ca.vertcat(c, e) for c, e in zip(configs, efforts, strict=True)])
    return v, ca.horzcat(s.slots_inner[:, 0], s.slots_inner)


def _rows(fns: TrajectoryFunctions, s: _Symbols, K: int) -> Rows:
    """The rows of every configuration, the step rows and the travel rows."""
    rows = Rows()
    step, travel_bound, margin = s.step, s.travel_bound, s.margin
    lb_in, ub_in = fns.inner_bounds(s.clearance, s.obstacle_p, s.goal_p)
    lb_last, ub_last = fns.last_bounds(s.clearance, s.obstacle_p, s.goal_p)
    # One mapped call for the start, waypoints 1..K-2 and every midpoint; the final
    # waypoint has the goal rows as well.
    v, slots = _config_args(s, K)
    count = v.size2()
    g_all = fns.inner.map(count)(v, slots, s.clearance, s.obstacle_p, s.goal_p, margin)
    g_last = fns.last(ca.vertcat(s.flat[K - 1], s.E_way[K - 2]), s.slots_last, s.clearance,
                      s.obstacle_p, s.goal_p, margin)
    for c in range(1, count):  # column 0 is the fixed start: no rows
        rows.add(g_all[:, c], lb_in, ub_in)
    rows.add(g_last, lb_last, ub_last)
    # ---- step bounds: normalised, and every backbone sample's travel in space ----
    Z = s.Z
    for i in range(K - 1):
        rows.add(ca.sumsqr(Z[i + 1] - Z[i]) - step ** 2, -ca.inf, 0.0)
    travel = fns.travel.map(K - 1)(_segments(s, K))
    for i in range(K - 1):
        rows.add(travel[:, i] - travel_bound ** 2, -ca.inf, 0.0)
    return rows


def _segments(s: _Symbols, K: int) -> Any:
    """``(6n, K - 1)``: ``(z_i, z_{i+1})`` of every segment, a column each."""
    return ca.horzcat(*[ca.vertcat(s.flat[i], s.flat[i + 1]) for i in range(K - 1)])


def _cost(fns: TrajectoryFunctions, s: _Symbols, weights: CostWeights, K: int
          ) -> tuple[Any, Any]:
    """The cost and its gradient in the variables ``s.x``: segment terms (their own small
    Function: the cost's gradient never sweeps the constraint rows), smoothness, effort
    regularisation (the last two quadratic, differentiated in MX)."""
    Z = s.Z
    quad = 0
    for i in range(1, K - 1):
        quad += (K - 1) * weights.smooth * ca.sumsqr(Z[i + 1] - 2 * Z[i] + Z[i - 1])
    for e in s.E_way + s.E_mid:
        quad += 1e-4 * ca.sumsqr(e) / (2 * K)
    seg_cost, seg_grad = fns.grad_segment.map(K - 1)(_segments(s, K))
    m = seg_grad.size1() // 2
    grad_z = [seg_grad[m:, i - 1] + (seg_grad[:m, i] if i < K - 1 else 0)
              for i in range(1, K)]
    x = s.x
    n_effort = x.numel() - (K - 1) * m
    grad = ca.vertcat(*grad_z, ca.DM.zeros(n_effort)) + ca.gradient(quad, x)
    return ca.sum2(seg_cost) + quad, grad


def build_trajectory(scene: Scene, key: ProblemKey, options: SolverOptions,
                     weights: CostWeights = DEFAULT_WEIGHTS,
                     fields: Fields | None = None, pieces: PieceStore | None = None
                     ) -> BuiltProblem:
    """The trajectory NLP over ``key.waypoints`` waypoints (the first fixed to the start):
    variables ``z_1 .. z_{K-1}`` and efforts at every waypoint and segment midpoint.
    ``fields``: mesh distance fields already built (see
    :class:`planner.nlp.workspace.PlannerWorkspace`), filled in with those built here;
    ``pieces``: the store of meshes' convex pieces the solver takes every scene's
    obstacles from (:attr:`planner.nlp.context.Context.pieces`; None:
    :func:`planner.nlp.keys.piece_store` of ``options.cache_dir``).

    An MX graph of calls to the per-configuration Functions
    (:func:`trajectory_functions`); without meshes these come compiled from the cache where
    they are there (:mod:`planner.nlp.structure`)."""
    t0 = time.perf_counter()
    ctx = Context(scene, key, fields,
                  piece_store(options.cache_dir) if pieces is None else pieces)
    robot = ctx.robot
    K = key.waypoints
    fns = _functions(ctx, scene, key, options, weights)
    s = _Symbols.of(ctx, K)
    rows = _rows(fns, s, K)
    cost, grad = _cost(fns, s, weights, K)
    x, p = s.x, s.p
    g = ca.vertcat(*rows.g)
    p_layout = ctx.parameter_layout(2 * K - 2)
    assert p.numel() == p_layout.size
    derivatives: dict[str, ca.Function] = {}
    if options.assembled_derivatives:
        derivatives = _assembled(ctx, s, x, p, g, fns, options, weights, K)
        derivatives["grad_f"] = ca.Function("grad_f", [x, p], [cost, grad], ["x", "p"],
                                            ["f", "grad_f_x"])
    solver, stop = nlpsol(f"trajectory_{K}", x, p, cost, g, options, derivatives)
    zlo, zhi = z_bounds(robot)
    elo, ehi = effort_bounds(ctx)
    lbx = np.concatenate([np.tile(zlo.ravel(), K - 1), np.tile(elo, 2 * (K - 1))])
    ubx = np.concatenate([np.tile(zhi.ravel(), K - 1), np.tile(ehi, 2 * (K - 1))])
    built = BuiltProblem(
        key, "trajectory", solver, K - 1, ctx.nx, lbx, ubx, ctx.scaling,
        time.perf_counter() - t0, g.numel(), context=ctx,
        x_layout=ctx.variable_layout(K - 1, 2 * (K - 1)), p_layout=p_layout, stop=stop,
        lb_fn=ca.Function("traj_lbg", [p], [ca.vertcat(*rows.lb)]),
        ub_fn=ca.Function("traj_ubg", [p], [ca.vertcat(*rows.ub)]),
        inner_rows=fns.inner.size1_out(0))
    logger.info("built trajectory NLP: %d variables, %d constraints, %.2f s", x.numel(),
                g.numel(), built.build_seconds)
    return built


def _functions(ctx: Context, scene: Scene, key: ProblemKey, options: SolverOptions,
               weights: CostWeights) -> TrajectoryFunctions:
    """The NLP's Functions: compiled from the cache, compiled now
    (``compile_derivatives``: the whole structure, or with meshes the derivative blocks),
    or built for the virtual machine (starting a background compile of the structure
    when ``background_compile``)."""
    if ctx.has_mesh or not options.assembled_derivatives:
        fns = trajectory_functions(ctx, weights, key.waypoints)
        if options.compile_derivatives and options.assembled_derivatives:
            blocks = compile_functions(
                [fns.jac_inner, fns.jac_last, fns.hess_inner, fns.hess_last],
                options.cache_dir)
            fns = replace(fns, **dict(zip(("jac_inner", "jac_last", "hess_inner",
                                           "hess_last"), blocks, strict=True)))
        return fns
    if not options.uses_cache:
        return trajectory_functions(ctx, weights, key.waypoints)
    return cached_or_built(
        "trajectory", scene, key, options, weights, load=load_structure,
        build=lambda: trajectory_functions(ctx, weights, key.waypoints),
        compile_into=lambda directory, digest: compile_structure(
            trajectory_functions(ctx, weights, key.waypoints), directory, digest))


def _assembled(ctx: Context, s: _Symbols, x: Any, p: Any, g: Any, fns: TrajectoryFunctions,
               options: SolverOptions, weights: CostWeights, K: int
               ) -> dict[str, ca.Function]:
    """nlpsol's ``jac_g`` and ``hess_lag`` assembled from per-configuration blocks
    (:mod:`planner.nlp.assembly`)."""
    layout = TrajectoryLayout(K, ctx.robot.n_sections, ctx.nx, fns.inner.size1_out(0),
                              fns.last.size1_out(0), fns.travel.size1_out(0))
    modelled = ctx.has_mesh  # the rows' mesh fields replaced by local models
    blocks = DerivativeBlocks(fns.jac_inner, fns.jac_last, fns.hess_inner, fns.hess_last)
    parts = TrajectoryParts(
        layout, blocks, fns.hess_segment, fns.jac_travel, fns.hess_travel,
        _constant_hessian(layout, weights), s.flat,
        s.E_way, s.E_mid, (s.slots_inner, s.slots_last),
        [s.clearance, s.obstacle_p, s.goal_p, s.margin],
        mesh_data(ctx, False) if modelled else None,
        mesh_data(ctx, True) if modelled else None)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.numel())
    return {
        "jac_g": ca.Function("jac_g", [x, p], [g, trajectory_jacobian(parts)],
                             ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function(
            "hess_lag", [x, p, lam_f, lam_g], [trajectory_hessian(parts, lam_f, lam_g)],
            ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])}


def _flat_rows(ctx: Context, fn: ca.Function, name: str | None = None) -> ca.Function:
    """``(v, slots, clearance, obstacles, goal, margin_scale) -> rows`` of the configuration
    function ``fn`` with ``v = (z row-major (3n,), e (nx,))`` (SX), named ``name`` (default
    ``<fn>_flat``)."""
    n = ctx.robot.n_sections
    v = ca.SX.sym("v", 3 * n + ctx.nx)
    params = [ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(2, fn.n_in())]
    z = ca.reshape(v[:3 * n], 3, n).T
    rows = fn(z, v[3 * n:], *params)
    return ca.Function(name or f"{fn.name()}_flat", [v, *params], [rows],
                       ["v", *(fn.name_in(i) for i in range(2, fn.n_in()))], ["g"])


def _segment_cost(ctx: Context, weights: CostWeights, K: int) -> ca.Function:
    """``(z_i, z_{i+1}) (6n,) -> cost`` of the terms coupling two waypoints (SX): ``(K -
    1) (w_path |dz|^2 + w_tip |dtip|^2 / L^2 + w_cable |dl|^2 / L^2)``, ``L`` the longest
    arm (the factor ``K - 1`` keeps the cost O(1) whatever K: steps shrink as 1/(K-1))."""
    robot, n = ctx.robot, ctx.robot.n_sections
    zab = ca.SX.sym("zab", 6 * n)
    za, zb = ca.reshape(zab[:3 * n], 3, n).T, ca.reshape(zab[3 * n:], 3, n).T
    qa, qb = ctx.scaling.to_q(za), ctx.scaling.to_q(zb)
    L = ctx.total_length
    tip = ca.sumsqr(robot.tip_transform(qb)[:3, 3] - robot.tip_transform(qa)[:3, 3])
    travel = ca.sumsqr(robot.actuator_lengths(qb) - robot.actuator_lengths(qa))
    cost = (K - 1) * (weights.path * ca.sumsqr(zb - za) + weights.tip * tip / L ** 2
                      + weights.cable * travel / L ** 2)
    return ca.Function("segment", [zab], [cost])


def _travel(ctx: Context) -> ca.Function:
    """``(z_i, z_{i+1}) (6n,) -> (M - 1,)``: ``|p_j(z_{i+1}) - p_j(z_i)|^2`` [m^2] of every
    backbone sample but the base's (which never moves), SX: the travel rows' function (see
    :func:`build_trajectory`)."""
    n = ctx.robot.n_sections
    zab = ca.SX.sym("zab", 6 * n)
    za, zb = ca.reshape(zab[:3 * n], 3, n).T, ca.reshape(zab[3 * n:], 3, n).T
    pa, _ = ctx.robot.backbone(ctx.scaling.to_q(za), ctx.m)
    pb, _ = ctx.robot.backbone(ctx.scaling.to_q(zb), ctx.m)
    d = (pb - pa)[1:, :]
    return ca.Function("travel", [zab], [ca.sum2(d * d)])


def _constant_hessian(layout: TrajectoryLayout, weights: CostWeights) -> np.ndarray:
    """``(n_vars, n_vars)`` Hessian of the cost's quadratic terms: smoothness and the
    effort regularisation (see :func:`build_trajectory`)."""
    K, N = layout.K, layout.n_vars
    H = np.zeros((N, N))
    a = np.array([1.0, -2.0, 1.0])
    for i in range(1, K - 1):
        idx = [layout.z(j) for j in (i - 1, i, i + 1)]
        for r in range(3):
            for c in range(3):
                ok = (idx[r] >= 0) & (idx[c] >= 0)
                H[idx[r][ok], idx[c][ok]] += 2.0 * weights.smooth * (K - 1) * a[r] * a[c]
    diag = np.arange((K - 1) * 3 * layout.n, N)  # every effort variable (none without statics)
    H[diag, diag] += 2.0 * 1e-4 / (2 * K)
    return H
