"""The symbolic rows of one configuration, shared by the IK and the trajectory NLP.

One block per configuration (:func:`config_rows`): material limits
(``robot.material_constraints``), per-actuator length limits, statics ``A x = b(q)`` with the
efforts ``x`` as bounded variables, and clearance ``d_o(p_j) - r_k >= clearance +
mu h_k / 4`` for every backbone sample ``p_j`` of section ``k`` (spacing at most ``h_k``) and
obstacle ``o`` -- a point of the backbone lies within ``h_k / 2`` of a sample, so the tube
keeps nearly the clearance between samples too (see :func:`planner.nlp.keys.sample_margins`).
The margin scale ``mu`` is a parameter (1 by default): the planner lowers it where the full
margin leaves no room (:data:`planner.nlp.params.MARGIN_LADDER`), since verify judges the
motion anyway. Distances are the smooth lower bounds of :mod:`planner.nlp.distance`
(primitives) or the mesh fields of :mod:`planner.nlp.mesh_field`; which obstacles have rows
of their own and which enter through slots: :mod:`planner.nlp.keys`. Statics rows are
divided by the norm of their (scaled) row of ``A``.

Obstacle and goal data are parameters where the formulas allow, so one built solver serves
every scene with the same :class:`planner.nlp.keys.ProblemKey`. Mesh fields and a wrap
goal's object and axis are baked in (they are part of the key).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from kinematics import Statics
from planner.geometry.convex import PieceStore
from planner.geometry.shapes import Mesh, Shape
from planner.geometry.wrap import winding_in_plane
from planner.nlp.distance import (
    DEFAULT_EPS,
    N_GENERIC_PARAMS,
    N_SHAPE_PARAMS,
    SMOOTH_SPREAD,
    generic_distance,
    kind_of,
    primitive_distance,
)
from planner.nlp.keys import (
    ProblemKey,
    field_key,
    piece_store,
    sample_margins,
    split_obstacles,
)
from planner.nlp.layout import (
    N_REACH_PARAMS,
    N_WRAP_PARAMS,
    ParameterLayout,
    Scaling,
    VariableLayout,
)
from planner.nlp.slots import Slots, assign
from planner.scene.model import ReachGoal, Scene, WrapGoal

if TYPE_CHECKING:
    from planner.nlp.field_derivatives import FieldDerivatives

#: Mesh distance fields by :func:`planner.nlp.keys.field_key`: the field's Function and its
#: NumPy derivatives.
Fields = dict[str, tuple[ca.Function, "FieldDerivatives"]]

#: Wrapping sections keep at least this much [m] off the wrapped object's surface.
WRAP_TOUCH = 5.0e-4
#: Fraction of every effort range kept free at the constrained samples.
EFFORT_MARGIN = 0.02


@dataclass
class Rows:
    """Constraint rows ``lb <= g <= ub`` collected while building."""

    g: list[Any] = field(default_factory=list)
    lb: list[Any] = field(default_factory=list)
    ub: list[Any] = field(default_factory=list)

    def extend(self, other: Rows) -> None:
        """Append ``other``'s rows after these."""
        self.g += other.g
        self.lb += other.lb
        self.ub += other.ub

    def add(self, expr: Any, lb: Any, ub: Any) -> None:
        n = expr.numel()
        self.g.append(ca.vec(expr))
        self.lb.append(self._column(lb, n))
        self.ub.append(self._column(ub, n))

    @staticmethod
    def _column(v: Any, n: int) -> Any:
        if isinstance(v, ca.SX | ca.MX):
            return ca.repmat(v, n, 1) if v.numel() == 1 else ca.vec(v)
        return ca.DM(np.broadcast_to(np.asarray(v, float).ravel(), (n,)))


class Context:
    """Everything the per-configuration rows need, built once per key. ``fields``: mesh
    distance fields already built (filled in with those built here); ``pieces``: the store
    of meshes' convex pieces that every scene's obstacles are taken from (None: a store of
    the default cache directory, :func:`planner.nlp.keys.piece_store`)."""

    def __init__(self, scene: Scene, key: ProblemKey, fields: Fields | None = None,
                 pieces: PieceStore | None = None) -> None:
        robot = scene.robot
        self.robot = robot
        self.key = key
        self.slots = key.slots
        self.pieces = piece_store() if pieces is None else pieces
        # the building scene's: only their kinds, meshes and the wrapped object's place
        # (all in the key) are used
        self.obstacles = split_obstacles(scene, key.slots, self.pieces)[0]
        self.n_prim = sum(1 for o in self.obstacles if not isinstance(o, Mesh))
        self.has_mesh = self.n_prim < len(self.obstacles)
        self.scaling = Scaling.of(robot)
        self.m = key.points
        self.margins = sample_margins(robot, self.m)
        self.radii = np.array([sec.diameter / 2.0 for sec in robot.sections])
        self.sec_of = np.repeat(np.arange(robot.n_sections), self.m)  # section of each sample
        self._statics(scene)
        lo, hi = robot.actuator_length_bounds()
        self.len_rows = np.flatnonzero(np.isfinite(lo) | np.isfinite(hi))
        self.len_lo, self.len_hi = lo[self.len_rows], hi[self.len_rows]
        self.mesh_fns: list[ca.Function] = []
        self.field_derivatives: list[FieldDerivatives] = []
        if self.has_mesh:
            self._mesh_fields(fields)
        goal = scene.goal
        self.wrap = isinstance(goal, WrapGoal)
        if self.wrap:
            self.wrap_sections = tuple(k - 1 for k in goal.sections)
            self.wrap_index = key.goal[2]
        self.reach_direction = isinstance(goal, ReachGoal) and goal.direction is not None
        self.total_length = robot.max_length

    def _statics(self, scene: Scene) -> None:
        """The statics model and the effort scaling (``nx`` 0 without statics)."""
        robot = self.robot
        self.statics = (Statics(robot, scene.gravity, scene.payload_mass)
                        if all(sec.stiffness is not None for sec in robot.sections) else None)
        if self.statics is not None:
            lay = self.statics.layout
            self.e_lo, self.e_hi = lay.lower, lay.upper
            self.e_w = np.where(np.isfinite(self.e_hi - self.e_lo), self.e_hi - self.e_lo, 1.0)
            As = self.statics.A * self.e_w
            self.row_scale = 1.0 / np.maximum(np.linalg.norm(As, axis=1), 1e-12)
            self.nx = self.statics.A.shape[1]
        else:
            self.nx = 0

    def _mesh_fields(self, fields: Fields | None) -> None:
        """The distance field of every dedicated mesh, from ``fields`` or built (and added
        to ``fields``)."""
        from planner.nlp.field_derivatives import FieldDerivatives  # lazy
        from planner.nlp.mesh_field import build_mesh_field

        fields = {} if fields is None else fields
        for o in self.obstacles:
            if isinstance(o, Mesh):
                name = field_key(o)
                if name not in fields:
                    fld = build_mesh_field(o)
                    fields[name] = (fld.function(), FieldDerivatives(fld))
                fn, derivatives = fields[name]
                self.mesh_fns.append(fn)
                self.field_derivatives.append(derivatives)

    def parameter_layout(self, slot_configs: int) -> ParameterLayout:
        """The parameter vector of an NLP of this context with ``slot_configs``
        configurations that have slots (the IK 1, a trajectory's ``2K - 2``)."""
        return ParameterLayout(self.robot.n_sections, self.slot_size * slot_configs,
                               self.n_prim * N_SHAPE_PARAMS,
                               N_WRAP_PARAMS if self.wrap else N_REACH_PARAMS)

    def variable_layout(self, configs: int, effort_sets: int) -> VariableLayout:
        """The variable vector of an NLP of this context with ``configs`` free
        configurations and ``effort_sets`` sets of efforts."""
        return VariableLayout(self.robot.n_sections, configs, self.nx, effort_sets)

    @property
    def slot_size(self) -> int:
        """Slot parameters of one configuration: ``M S 17``."""
        return self.robot.n_sections * self.m * self.slots * N_GENERIC_PARAMS

    def points(self, qs: np.ndarray) -> np.ndarray:
        """``(C, M, 3)`` [m]: the backbone samples of the rows of configurations ``qs``
        ``(C, n_sections, 3)`` (NumPy)."""
        pts, _ = self.robot.backbone(np.asarray(qs, float), self.m)
        return pts.reshape(len(qs), -1, 3)

    def sample_need(self, margin_scale: Any) -> Any:
        """``(M,)`` CasADi column [m]: each backbone sample's section radius plus its sample
        margin times ``margin_scale`` (a number or a symbol), what its clearance rows add
        the clearance to; the base sample, which never moves, -1 m (its rows always
        hold)."""
        sec_of = self.sec_of
        return ca.vertcat(-1.0, ca.DM(self.radii[sec_of][1:])
                          + ca.DM(self.margins[sec_of][1:]) * margin_scale)

    def slot_need(self, clearance: float, margin_scale: float) -> np.ndarray:
        """``(M,)`` [m]: the distance every sample's rows need from an obstacle,
        :meth:`sample_need` plus ``clearance``."""
        return np.asarray(self.sample_need(float(margin_scale))).ravel() + clearance

    def slotted(self, scene: Scene) -> list[Shape]:
        """``scene``'s slotted obstacles (:func:`planner.nlp.keys.split_obstacles`; the solver
        serves many scenes, so never those of the scene it was built for), meshes' pieces
        from :attr:`pieces`."""
        return split_obstacles(scene, self.slots, self.pieces)[1]

    def assign_slots(self, scene: Scene, qs: np.ndarray) -> Slots:
        """The slots of configurations ``qs`` ``(C, n_sections, 3)`` in ``scene``: its
        obstacles nearest each of their samples (:func:`planner.nlp.slots.assign`)."""
        return assign(self.slotted(scene), self.points(qs), self.slots)

    def slot_distances(self, pts: Any, slot_p: Any) -> list[Any]:
        """Per slot, a column of smooth distances [m] of the rows of ``pts`` (M x 3) to the
        obstacle in that slot (``slot_p``: ``M S 17``, sample-major)."""
        M, S, w = pts.size1(), self.slots, N_GENERIC_PARAMS
        return [ca.vertcat(*[generic_distance(pts[r, :].T,
                                              slot_p[(r * S + k) * w:(r * S + k + 1) * w])
                             for r in range(M)]) for k in range(S)]

    def distances(self, pts: Any, obstacle_p: Any, mesh_model: MeshModel | None = None
                  ) -> list[Any]:
        """Per dedicated obstacle (:func:`planner.nlp.keys.split_obstacles`), a column of
        smooth distances [m] of the rows of ``pts`` (M x 3); with ``mesh_model``, its local
        models replace the mesh fields."""
        out = []
        M = pts.size1()
        mesh_i = 0
        for j, o in enumerate(self.obstacles):
            if isinstance(o, Mesh):
                if mesh_model is None:
                    fn = self.mesh_fns[mesh_i]
                    out.append(fn.map(M)(pts.T).T)  # one call node for all M points
                else:
                    out.append(mesh_model.values(pts, mesh_i))
                mesh_i += 1
                continue
            prm = obstacle_p[j * N_SHAPE_PARAMS:(j + 1) * N_SHAPE_PARAMS]
            kind = kind_of(o)
            out.append(ca.vertcat(*[primitive_distance(kind, pts[r, :].T, prm[:12],
                                                       prm[12:], DEFAULT_EPS)
                                    for r in range(M)]))
        return out


@dataclass(frozen=True)
class MeshModel:
    """Second-order models of the mesh fields about given points, for the derivatives of
    the mesh clearance rows (:mod:`planner.nlp.assembly`).

    Differentiating the rows through the B-spline call nodes of an SX graph is costly for
    the Hessian; the field's own gradient and Hessian at every point cost a fraction of
    that in one mapped MX call. So the derivative blocks are built from ``m_i(p) = g_i . (p
    - p0) + (p - p0)^T H_i (p - p0) / 2`` per point and mesh, whose first and second
    derivatives at ``p = p0`` are the field's: with ``p0`` the point itself the chain rule
    gives the exact Jacobian ``g^T J_p`` and Hessian ``J_p^T H J_p + sum_k g_k d^2 p_k`` (the
    values themselves are not the field's; the rows keep the real field).

    ``p0``: ``(3M,)`` the points, point-major (``x0, y0, z0, x1, ...``); ``grad``: ``(3M
    n_mesh,)`` field gradients, mesh-major then point-major; ``hess``: ``(9M n_mesh,)``
    field Hessians (3 x 3 column-major each), same order."""

    p0: Any
    grad: Any
    hess: Any

    def values(self, pts: Any, mesh: int) -> Any:
        """``(M, 1)``: the model of mesh ``mesh`` (NLP order among meshes) at the rows of
        ``pts`` (M x 3)."""
        M = pts.size1()
        out = []
        for r in range(M):
            d = pts[r, :].T - self.p0[3 * r:3 * r + 3]
            k = mesh * M + r
            H = ca.reshape(self.hess[9 * k:9 * k + 9], 3, 3)
            out.append(ca.dot(self.grad[3 * k:3 * k + 3], d) + 0.5 * ca.dot(d, ca.mtimes(H, d)))
        return ca.vertcat(*out)


def config_rows(ctx: Context, rows: Rows, z: Any, e: Any, slot_p: Any, clearance: Any,
                obstacle_p: Any, *, final: bool, goal_p: Any, margin_scale: Any,
                mesh_model: MeshModel | None = None,
                clearance_rows: Rows | None = None) -> tuple[Any, Any]:
    """Add the constraints of one configuration; return ``(q, backbone points)``.
    ``slot_p``: its slots' parameters (:meth:`Context.slot_distances`); ``obstacle_p``:
    the dedicated primitives' (:func:`planner.nlp.params.dedicated_params`); ``mesh_model``:
    see :class:`MeshModel` (derivative blocks only); ``clearance_rows``: where the clearance
    rows go (``rows`` when None)."""
    robot = ctx.robot
    q = ctx.scaling.to_q(z)
    # ---- material limits ----
    rows.add(ca.vertcat(*robot.material_constraints(q)), -ca.inf, 0.0)
    # ---- actuator length limits ----
    if ctx.len_rows.size:
        lengths = robot.actuator_lengths(q)
        sel = ca.vertcat(*[lengths[int(i)] for i in ctx.len_rows])
        rows.add(sel / ctx.total_length, ctx.len_lo / ctx.total_length,
                 ctx.len_hi / ctx.total_length)
    # ---- statics: A x = b(q), x = lo + w e ----
    if ctx.statics is not None:
        x = ca.DM(ctx.e_lo) + ca.DM(ctx.e_w) * e
        rows.add(ca.DM(ctx.row_scale) * ctx.statics.residual(q, x), 0.0, 0.0)
    # ---- clearance ----
    rows = rows if clearance_rows is None else clearance_rows
    pts, _ = robot.backbone(q, ctx.m)
    dists = ctx.distances(pts, obstacle_p, mesh_model)
    need = ctx.sample_need(margin_scale)
    for d in ctx.slot_distances(pts, slot_p):
        rows.add(d - need, clearance, ca.inf)
    for j, d in enumerate(dists):
        if ctx.wrap and j == ctx.wrap_index:
            _wrapped_rows(ctx, rows, d, clearance, final=final, goal_p=goal_p,
                          margin_scale=margin_scale)
        else:
            rows.add(d - need, clearance, ca.inf)
    return q, pts


def _wrapped_rows(ctx: Context, rows: Rows, d: Any, clearance: Any, *, final: bool,
                  goal_p: Any, margin_scale: Any) -> None:
    """The rows of the wrapped object, whose smooth distances of every sample are ``d``."""
    sec_of = ctx.sec_of
    wrapping = np.isin(sec_of, ctx.wrap_sections)
    other = np.flatnonzero(~wrapping)
    mine = np.flatnonzero(wrapping)
    if other.size:
        # Between waypoints the sample margin covers the backbone between samples, as
        # for every obstacle, except at a junction with a wrapping section: that sample
        # is also the wrapping section's end, which comes into the band. The goal has
        # none: its sections must reach the object (verify proves the clearance between
        # samples, and a clearance retry raises the rows).
        margin = (np.zeros(other.size) if final else
                  ctx.margins[sec_of[other]] * np.logical_not(_junctions(ctx, other)))
        rows.add(d[other.tolist()] - ca.DM(ctx.radii[sec_of[other]])
                 - ca.DM(margin) * margin_scale, clearance, ca.inf)
    # Wrapping sections touch, never penetrate: on the way their samples keep the touch
    # parameter (WRAP_TOUCH, more where a solution's section entered the object between two
    # samples or two waypoints); at the goal they lie inside the band, whose lower edge is
    # the same parameter and whose upper edge is lowered by the
    # smooth distance's largest underestimate over every kind (SMOOTH_SPREAD *
    # DEFAULT_EPS), not by the wrapped kind's own smaller bound: goals that near the band's
    # edge make verify's proof of the path to them need fine sampling.
    r_w = ca.DM(ctx.radii[sec_of[mine]])
    if final:
        rows.add(d[mine.tolist()] - r_w, goal_p[12],
                 goal_p[1] - WRAP_TOUCH - SMOOTH_SPREAD * DEFAULT_EPS)
    else:
        margin = ca.DM(ctx.margins[sec_of[mine]]) * margin_scale
        rows.add(d[mine.tolist()] - r_w - margin, goal_p[12], ca.inf)


def _junctions(ctx: Context, samples: np.ndarray) -> np.ndarray:
    """``(len(samples),)`` bool: which of the non-wrapping ``samples`` (backbone sample
    indices) coincide with a wrapping section's end (a section's last sample and the next
    section's first are the same point)."""
    wrapping = np.isin(ctx.sec_of, ctx.wrap_sections)
    m, M = ctx.m, ctx.sec_of.size
    last, first = samples % m == m - 1, samples % m == 0
    after = np.minimum(samples + 1, M - 1)
    before = np.maximum(samples - 1, 0)
    return (last & wrapping[after] & (samples + 1 < M)) | (first & wrapping[before] & (samples > 0))


def goal_rows(ctx: Context, rows: Rows, q: Any, pts: Any, goal_p: Any) -> Any:
    """Goal constraints at the final configuration; returns the tip error expression."""
    robot = ctx.robot
    if not ctx.wrap:
        T = robot.tip_transform(q)
        err = T[:3, 3] - goal_p[:3]
        rows.add(ca.sumsqr(err) - goal_p[3] ** 2, -ca.inf, 0.0)
        if ctx.reach_direction:
            rows.add(ca.dot(T[:3, 2], goal_p[4:7]) - goal_p[7], 0.0, ca.inf)
        return ca.sumsqr(err)
    chosen = [k * ctx.m + j for k in ctx.wrap_sections for j in range(ctx.m)]
    ordered = pts[chosen, :]
    w = winding_in_plane(ordered, goal_p[3:6], goal_p[6:9], goal_p[9:12])
    rows.add(goal_p[2] * w - goal_p[0], 0.0, ca.inf)
    return w


def effort_bounds(ctx: Context) -> tuple[np.ndarray, np.ndarray]:
    """``(nx,)`` each: the box bounds of the scaled efforts, a little inside their ranges
    (statics holds at the samples, verify checks between them)."""
    if ctx.statics is None:
        return np.zeros(0), np.zeros(0)
    lo = np.where(np.isfinite(ctx.e_lo), EFFORT_MARGIN, -np.inf)
    hi = np.where(np.isfinite(ctx.e_hi), 1.0 - EFFORT_MARGIN, np.inf)
    return lo, hi


def mesh_data(ctx: Context, second_order: bool) -> Callable[[Any], list[Any]]:
    """``V (nv, c) -> [p0 (3M, c), grad (3M n_mesh, c), hess (9M n_mesh, c)]``: for each
    column ``v = (z row-major (3n,), e (nx,))`` of ``V`` (one configuration), the
    :class:`MeshModel` data at its backbone samples -- the points, then every mesh field's
    gradient and, when ``second_order``, Hessian (zeros otherwise: a Jacobian needs none).

    For the Hessians the points of all ``c`` configurations go to each field in one NumPy
    call (:class:`planner.nlp.mesh_field.FieldDerivatives` behind a Callback), which costs a
    fraction of CasADi's B-spline Hessians per point. The gradients alone stay CasADi's
    (cheap enough). ``V`` may be MX or numeric."""
    n, M = ctx.robot.n_sections, ctx.robot.n_sections * ctx.m
    v = ca.SX.sym("v", 3 * n + ctx.nx)
    pts, _ = ctx.robot.backbone(ctx.scaling.to_q(ca.reshape(v[:3 * n], 3, n).T), ctx.m)
    points = ca.Function("backbone_points", [v], [ca.vec(pts.T)])
    gradients = []
    if not second_order:
        for fn in ctx.mesh_fns:
            x = ca.MX.sym("x", 3)
            gradients.append(ca.Function(f"{fn.name()}_grad", [x], [ca.gradient(fn(x), x)]))

    def data(V: Any) -> list[Any]:
        V = V if isinstance(V, (ca.MX, ca.SX, ca.DM)) else ca.DM(np.asarray(V, float))
        c = V.size2()
        p0 = points.map(c)(V)  # (3M, c)
        P = ca.reshape(p0, 3, M * c)  # every point, configuration-major
        if not second_order:
            grads = [ca.reshape(fn.map(M * c)(P), 3 * M, c) for fn in gradients]
            return [p0, ca.vertcat(*grads), ca.DM.zeros(9 * M * len(gradients), c)]
        grads, hessians = [], []
        for derivatives in ctx.field_derivatives:
            g, h = derivatives.function(M * c)(P)
            grads.append(ca.reshape(g, 3 * M, c))
            hessians.append(ca.reshape(h, 9 * M, c))
        return [p0, ca.vertcat(*grads), ca.vertcat(*hessians)]

    return data
