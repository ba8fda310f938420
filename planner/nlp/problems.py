"""The optimisation problems of the planner: goal-only IK and the trajectory NLP (CasADi).

Both are built from one per-configuration block (:func:`_config_rows`): material limits
(``robot.material_constraints``), per-actuator length limits, statics ``A x = b(q)`` with the
efforts ``x`` as bounded variables, and clearance ``d_o(p_j) - r_k >= clearance +
mu h_k / 4`` for every backbone sample ``p_j`` of section ``k`` (spacing at most ``h_k``) and
obstacle ``o`` -- a point of the backbone lies within ``h_k / 2`` of a sample, so the tube
keeps nearly the clearance between samples too (see :func:`sample_margins`). The margin
scale ``mu`` is a parameter (1 by default): the planner lowers it where the full margin
leaves no room (:data:`MARGIN_LADDER`), since verify judges the motion anyway. Distances are
the smooth lower bounds of :mod:`planner.nlp.distance` (primitives) or the mesh fields
of :mod:`planner.nlp.mesh_field`.

Which obstacles ``o`` (:func:`split_obstacles`): the IK, and any NLP of a scene with no
more primitives than :attr:`SolverOptions.obstacle_slots` (a wrap goal's object not
counted), has rows for every sample and every obstacle (typed distances). The trajectory
NLP of a more cluttered scene keeps only a wrap goal's object and the meshes that way;
every other primitive enters through *slots* (:mod:`planner.nlp.slots`): each sample of each
configuration has rows for the ``S`` primitives nearest it on the guess, as parameters of
the kind-generic distance. On cluttered-reach's suite problems (20 obstacles, 24
waypoints) that cuts the rows from 25 830 to 4 716 and an IPOPT iteration from ~0.25 to
~0.07 s.

Scaling: every section's configuration is optimised as ``z = ((s - s_min) / (s_max -
s_min), kx d / 2, ky d / 2)`` (all O(1) inside the material limits), efforts as fractions
of their ranges; statics rows are divided by the norm of their (scaled) row of ``A``.

Obstacle and goal data are parameters ``p`` where the formulas allow, so one built solver
(:class:`BuiltProblem`, cached by :class:`PlannerWorkspace` per :class:`ProblemKey`) serves
every scene with the same robot, obstacle kinds (none for slotted obstacles: one
trajectory solver serves every scene of a robot whose primitives all fit the slots),
waypoint count and goal structure. Mesh fields and a wrap goal's object and axis are baked
in (they are part of the key).

Trajectory cost (weights in :class:`CostWeights`): ``w_path sum |dz_i|^2`` (configuration
path length, squared normalised steps), ``w_smooth sum |z_{i+1} - 2 z_i + z_{i-1}|^2``,
``w_tip sum |dtip_i|^2 / L^2`` (tip path, ``L`` the longest arm) and ``w_cable sum |dl_i|^2
/ L^2`` (actuator travel). Constraints hold at every waypoint and at the midpoint of each
segment; a step bound ``|dz_i|^2 <= step^2`` and a bound on every backbone sample's
displacement in space ``|p_j(z_{i+1}) - p_j(z_i)|^2 <= travel^2`` (both parameters, from
the guess: :func:`planner.pipeline.step_bound`) keep the waypoints close enough for the
midpoint checks to be representative; :func:`planner.verification.judge.verify` judges the motion in
between.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from kinematics import Robot, Statics
from planner.geometry.shapes import Mesh, Shape
from planner.geometry.wrap import winding_angle
from planner.nlp.assembly import (
    DerivativeBlocks,
    TrajectoryLayout,
    TrajectoryParts,
    trajectory_hessian,
    trajectory_jacobian,
)
from planner.nlp.compiled import compile_functions, compile_library
from planner.nlp.distance import (
    DEFAULT_EPS,
    N_GENERIC_PARAMS,
    N_SHAPE_PARAMS,
    PRIMITIVE_KINDS,
    SMOOTH_SPREAD,
    generic_distance,
    kind_of,
    primitive_distance,
    shape_params,
)
from planner.nlp.slots import Slots, assign
from planner.scene.model import ReachGoal, Scene, WrapGoal
from planner.verification.judge import JudgePool

if TYPE_CHECKING:
    from planner.nlp.mesh_field import FieldDerivatives

logger = logging.getLogger(__name__)

#: Mesh distance fields by :func:`_field_key`: the field's Function and its NumPy
#: derivatives.
Fields = dict[str, tuple[ca.Function, "FieldDerivatives"]]

#: Parameters of a reach goal: position (3), tolerance (1), direction (3), cos of the
#: direction tolerance (1).
N_REACH_PARAMS = 8
#: Parameters of a wrap goal: angle (1), gap (1), winding sign (1).
N_WRAP_PARAMS = 3
#: Fraction of the goal tolerances the optimiser aims inside (verify gets the rest).
GOAL_SAFETY = 0.6
#: A trajectory's reach goal admits its goal configuration from the IK (which may end
#: anywhere inside the scene's tolerances): each tolerance is at least that configuration's
#: error plus this fraction of the tolerance, and at most :data:`GOAL_CAP` of it.
GOAL_ROOM = 0.2
#: The largest fraction of a reach tolerance the optimiser may use.
GOAL_CAP = 0.95
#: Wrapping sections keep at least this much [m] off the wrapped object's surface.
WRAP_TOUCH = 5.0e-4
#: Fraction of every effort range kept free at the constrained samples.
EFFORT_MARGIN = 0.02
#: Extra winding [rad] asked of the optimiser beyond the goal's angle.
WRAP_EXTRA = math.radians(3.0)
#: Primal feasibility tolerance of the IK's Gauss-Newton SQP (``sqpmethod``'s ``tol_pr``).
SQP_TOL_PR = 1e-8
#: Sample-margin scales ``mu`` tried in turn when a solve ends where verify rejects it:
#: the full quarter spacing, then a sixteenth (a tight passage leaves no room for the full
#: margin, while the samples alone let the tube between them dip ~1 mm too close; measured
#: on ``scenes/reach-through-gap.yaml``: 1 -> none of 8 IK starts accepted, 0.25 -> found).
MARGIN_LADDER: tuple[float, ...] = (1.0, 0.25)


@dataclass(frozen=True)
class CostWeights:
    """Weights of the trajectory cost (see the module docstring); dimensionless."""

    path: float = 1.0
    smooth: float = 0.5
    tip: float = 1.0
    cable: float = 1.0


@dataclass(frozen=True)
class SolverOptions:
    """IPOPT settings shared by every solve (IPOPT's own option names and units)."""

    tol: float = 1e-5
    constr_viol_tol: float = 1e-7
    max_iter: int = 300
    mu_strategy: str = "adaptive"
    hessian_approximation: str = "exact"
    #: the trajectory NLP's constraint Jacobian and Lagrangian Hessian assembled from
    #: per-configuration blocks (:mod:`planner.nlp.assembly`) instead of CasADi's whole-graph
    #: derivatives (same values, a fraction of the cost)
    assembled_derivatives: bool = True
    #: a reach IK without a tip direction is tried first with a Gauss-Newton SQP
    #: (``sqpmethod`` + ``daqp``), then IPOPT where that fails (:mod:`planner.nlp.ik`)
    gauss_newton_ik: bool = True
    #: iterations of the Gauss-Newton SQP, at most
    gauss_newton_iter: int = 40
    #: the SQP's dual-infeasibility tolerance (``sqpmethod``'s ``tol_du``; the objective is
    #: in units of the goal tolerance squared, and every goal is judged by ``verify``).
    #: Median iterations on 40 cluttered-reach suite problems, the same 40 goals found:
    #: 1e-6 22.5, 1e-3 16.5; with the line search below 1e-3 11, 1e-2 10 (mean 12.0 ->
    #: 10.1; octarm 8 -> 7). At 1e-2 the tips of 20 of those goals are within 1.1e-8 m.
    gauss_newton_tol: float = 1e-2
    #: the SQP's line search: at most this many backtracking steps (``max_iter_ls``), each
    #: shrinking the step by ``gauss_newton_beta``. CasADi's defaults (3, 0.8) often end the
    #: search unsatisfied far from the goal; on 40 cluttered-reach suite problems, iterations
    #: median 16 -> 11 and mean 20.4 -> 12.0 (fewer fallbacks to IPOPT), the same 40 goals
    #: found, 37 instead of 36 of them reachable by the straight line; octarm 8 -> 8
    gauss_newton_line_search: int = 8
    gauss_newton_beta: float = 0.6
    #: the assembled derivative blocks of the trajectory NLP and the Gauss-Newton SQP's
    #: functions compiled with the C compiler and cached on disk (:mod:`planner.nlp.compiled`):
    #: several times faster per evaluation, ~15-200 s of compile on the first build of a
    #: problem structure (off by default: a library does not start compilers unasked)
    compile_derivatives: bool = False
    #: where compiled blocks are kept; None: :func:`planner.nlp.compiled.cache_dir`
    cache_dir: str | None = None
    #: obstacle slots per backbone sample of the trajectory NLP (:mod:`planner.nlp.slots`): the
    #: primitives nearest each sample of the guess (the IK, one configuration, has typed
    #: rows for every obstacle instead). On the 9 cluttered-reach suite problems that need
    #: the NLP (10 s each, one run): 2 slots solved 8, 3 solved 9 (median plan 1.07 s), 4
    #: and 6 solved 9 (2.11 s, 2.34 s)
    obstacle_slots: int = 3

    def ipopt(self) -> dict[str, Any]:
        return {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.tol": self.tol, "ipopt.constr_viol_tol": self.constr_viol_tol,
                "ipopt.acceptable_tol": 1e-3, "ipopt.max_iter": self.max_iter,
                "ipopt.mu_strategy": self.mu_strategy,
                "ipopt.hessian_approximation": self.hessian_approximation,
                "error_on_fail": False, "verbose_init": False, "calc_lam_p": False}


@dataclass(frozen=True)
class ProblemKey:
    """What a built solver depends on (its structure and everything baked into it)."""

    robot: Robot
    kinds: tuple[str, ...]  # of the obstacles with rows of their own (split_obstacles)
    meshes: tuple[str, ...]
    slots: int  # obstacle slots per sample (:mod:`planner.nlp.slots`)
    waypoints: int
    goal: tuple
    gravity: tuple[float, ...] | None
    payload_mass: float
    points: int


# ---- scene structure -> parameters ----
def ordered_obstacles(scene: Scene) -> list[Shape]:
    """Obstacles in the NLP's order: primitives grouped by kind, then meshes."""
    order = {kind: i for i, kind in enumerate((*PRIMITIVE_KINDS, "mesh"))}
    return sorted(scene.obstacles, key=lambda s: order[kind_of(s)])


def _slottable(scene: Scene) -> list[Shape]:
    """Every primitive but a wrap goal's object, in the scene's order."""
    wrapped = scene.goal.object if isinstance(scene.goal, WrapGoal) else None
    return [o for o in scene.obstacles if not isinstance(o, Mesh) and o.name != wrapped]


def slot_count(scene: Scene, slots: int) -> int:
    """The obstacle slots per sample of an NLP of ``scene`` asked for ``slots``: that many
    when the scene has more slottable obstacles (:func:`_slottable`), else none (every
    obstacle its own rows: slots would not cut the rows, and the kind-generic distance
    costs more to evaluate than the typed ones)."""
    return slots if 0 < slots < len(_slottable(scene)) else 0


def split_obstacles(scene: Scene, slots: int) -> tuple[list[Shape], list[Shape]]:
    """``(dedicated, slotted)`` for an NLP of ``scene`` with ``slots`` obstacle slots per
    sample (:func:`slot_count`). Dedicated obstacles have rows of their own (every sample
    against each, typed distances in :func:`ordered_obstacles` order): all of them without
    slots, else a wrap goal's object and the meshes. The slotted ones (every other
    primitive, in the scene's order) are kept clear through slots (:mod:`planner.nlp.slots`)."""
    if slots == 0:
        return ordered_obstacles(scene), []
    slotted = _slottable(scene)
    return [o for o in ordered_obstacles(scene) if not any(o is s for s in slotted)], slotted


def points_per_section(robot: Robot, goal: Any) -> int:
    """Backbone samples per section used by the constraints (both ends included)."""
    return 12 if isinstance(goal, WrapGoal) else 9


def sample_margins(robot: Robot, m: int) -> np.ndarray:
    """``(n_sections,)`` [m]: a quarter of the largest sample spacing of every section (a
    rigorous bound would be half of it, needed only beside sharp edges; verify judges)."""
    return np.array([sec.length[1] / (m - 1) / 4.0 for sec in robot.sections])


def goal_signature(scene: Scene, slots: int = 0) -> tuple:
    """What a built solver takes from the goal: a reach goal's structure; a wrap goal's
    sections, axis and the object's place among the dedicated obstacles of an NLP with
    ``slots`` slots (:func:`split_obstacles`; its rows are the object's)."""
    goal = scene.goal
    if isinstance(goal, ReachGoal):
        return ("reach", goal.direction is not None)
    index = [o.name for o in split_obstacles(scene, slots)[0]].index(goal.object)
    return ("wrap", tuple(goal.sections), index, tuple(goal.axis_point),
            tuple(goal.axis_direction))


def _field_key(mesh: Mesh) -> str:
    """What a mesh's distance field (baked into a solver) depends on: its data and pose."""
    return mesh.digest + repr(mesh.pose)


def problem_key(scene: Scene, waypoints: int, slots: int = 0) -> ProblemKey:
    """The key of ``scene``'s NLP over ``waypoints`` configurations asked for ``slots``
    obstacle slots per sample (:func:`slot_count`)."""
    slots = slot_count(scene, slots)
    own, _ = split_obstacles(scene, slots)
    return ProblemKey(
        robot=scene.robot, kinds=tuple(kind_of(o) for o in own),
        meshes=tuple(_field_key(o) for o in own if isinstance(o, Mesh)),
        slots=slots,
        waypoints=waypoints, goal=goal_signature(scene, slots),
        gravity=None if scene.gravity is None else tuple(float(v) for v in scene.gravity),
        payload_mass=float(scene.payload_mass),
        points=points_per_section(scene.robot, scene.goal))


def dedicated_params(scene: Scene, slots: int) -> np.ndarray:
    """``(15 k,)``: :func:`planner.nlp.distance.shape_params` of the ``k`` primitives among
    the dedicated obstacles (:func:`split_obstacles`)."""
    rows = [shape_params(o) for o in split_obstacles(scene, slots)[0]
            if not isinstance(o, Mesh)]
    return np.concatenate(rows) if rows else np.zeros(0)


def goal_params(scene: Scene, wrap_sign: float = 1.0, goal_q: np.ndarray | None = None
                ) -> np.ndarray:
    """The goal's parameters (:data:`N_REACH_PARAMS` or :data:`N_WRAP_PARAMS`). A reach
    goal's tolerances are :data:`GOAL_SAFETY` of the scene's; with ``goal_q`` ``(n_sections,
    3)``, a configuration the final waypoint must be able to take (the IK's goal), they
    are widened to admit it with room (:data:`GOAL_ROOM`, :data:`GOAL_CAP`): a final
    waypoint with no feasible point nearby makes the NLP degenerate (its multipliers
    diverge; measured on ``scenes/reach-through-gap.yaml``, whose IK goal is 8.7 deg off
    the direction against the 6 deg the safety factor asks)."""
    goal = scene.goal
    if isinstance(goal, ReachGoal):
        direction = goal.direction if goal.direction is not None else np.array([0, 0, 1.0])
        tol, angle = GOAL_SAFETY * goal.tolerance, GOAL_SAFETY * goal.direction_tolerance
        if goal_q is not None:
            T = scene.robot.tip_transform(np.asarray(goal_q, float))
            err = float(np.linalg.norm(T[:3, 3] - goal.position))
            tol = min(max(tol, err + GOAL_ROOM * goal.tolerance), GOAL_CAP * goal.tolerance)
            if goal.direction is not None:
                off = math.acos(float(np.clip(np.dot(T[:3, 2], direction), -1.0, 1.0)))
                angle = min(max(angle, off + GOAL_ROOM * goal.direction_tolerance),
                            GOAL_CAP * goal.direction_tolerance)
        return np.concatenate([goal.position, [tol], direction, [math.cos(angle)]])
    return np.array([goal.angle + WRAP_EXTRA, goal.gap, wrap_sign])


# ---- scaling ----
@dataclass(frozen=True)
class Scaling:
    """``q = offset + scale * z`` per entry, ``(n_sections, 3)`` each."""

    offset: np.ndarray
    scale: np.ndarray

    @classmethod
    def of(cls, robot: Robot) -> Scaling:
        off = np.zeros((robot.n_sections, 3))
        sc = np.zeros((robot.n_sections, 3))
        for k, sec in enumerate(robot.sections):
            off[k, 0] = sec.length[0]
            sc[k, 0] = sec.length[1] - sec.length[0]
            sc[k, 1:] = 2.0 / sec.diameter
        return cls(off, sc)

    def to_z(self, q: np.ndarray) -> np.ndarray:
        return (np.asarray(q, float) - self.offset) / self.scale

    def to_q(self, z: Any) -> Any:
        if isinstance(z, ca.SX | ca.MX):
            return ca.DM(self.offset) + z * ca.DM(self.scale)
        return self.offset + self.scale * np.asarray(z, float)


def z_bounds(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """``(n_sections, 3)`` box bounds of ``z`` (material limits give |kappa| d/2 < 1)."""
    lo = np.tile([0.0, -1.0, -1.0], (robot.n_sections, 1))
    hi = np.tile([1.0, 1.0, 1.0], (robot.n_sections, 1))
    return lo, hi


# ---- the symbolic building blocks ----
@dataclass
class _Rows:
    """Constraint rows ``lb <= g <= ub`` collected while building."""

    g: list[Any] = field(default_factory=list)
    lb: list[Any] = field(default_factory=list)
    ub: list[Any] = field(default_factory=list)

    def extend(self, other: _Rows) -> None:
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


class _Context:
    """Everything the per-configuration rows need, built once per key."""

    def __init__(self, scene: Scene, key: ProblemKey,
                 fields: Fields | None = None) -> None:
        robot = scene.robot
        self.robot = robot
        self.key = key
        self.slots = key.slots
        # the building scene's: only their kinds, meshes and the wrapped object's place
        # (all in the key) are used
        self.obstacles = split_obstacles(scene, key.slots)[0]
        self.n_prim = sum(1 for o in self.obstacles if not isinstance(o, Mesh))
        self.has_mesh = self.n_prim < len(self.obstacles)
        self.scaling = Scaling.of(robot)
        self.m = key.points
        self.margins = sample_margins(robot, self.m)
        self.radii = np.array([sec.diameter / 2.0 for sec in robot.sections])
        self.sec_of = np.repeat(np.arange(robot.n_sections), self.m)  # section of each sample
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
        lo, hi = robot.actuator_length_bounds()
        self.len_rows = np.flatnonzero(np.isfinite(lo) | np.isfinite(hi))
        self.len_lo, self.len_hi = lo[self.len_rows], hi[self.len_rows]
        self.mesh_fns: list[ca.Function] = []
        self.field_derivatives: list[FieldDerivatives] = []
        if self.has_mesh:
            from planner.nlp.mesh_field import FieldDerivatives, build_mesh_field  # lazy

            fields = {} if fields is None else fields
            for o in self.obstacles:
                if isinstance(o, Mesh):
                    name = _field_key(o)
                    if name not in fields:
                        fld = build_mesh_field(o)
                        fields[name] = (fld.function(), FieldDerivatives(fld))
                    fn, derivatives = fields[name]
                    self.mesh_fns.append(fn)
                    self.field_derivatives.append(derivatives)
        goal = scene.goal
        self.wrap = isinstance(goal, WrapGoal)
        if self.wrap:
            self.wrap_sections = tuple(k - 1 for k in goal.sections)
            self.wrap_index = key.goal[2]
            self.axis_point = np.asarray(goal.axis_point, float)
            self.axis_direction = np.asarray(goal.axis_direction, float)
        self.reach_direction = isinstance(goal, ReachGoal) and goal.direction is not None
        self.total_length = robot.max_length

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
        """``scene``'s slotted obstacles (:func:`split_obstacles`; the solver serves many
        scenes, so never those of the scene it was built for)."""
        return split_obstacles(scene, self.slots)[1]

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
        """Per dedicated obstacle (:func:`split_obstacles`), a column of smooth distances [m] of
        the rows of ``pts`` (M x 3); with ``mesh_model``, its local models replace the mesh
        fields."""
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

    Differentiating the rows through the B-spline call nodes of an SX graph costs ~75 us
    per point and mesh for the Hessian (measured on ``mesh-clutter``); the field's own
    gradient and Hessian at every point cost a fraction of that in one mapped MX call.
    So the derivative blocks are built from ``m_i(p) = g_i . (p - p0) + (p - p0)^T H_i (p -
    p0) / 2`` per point and mesh, whose first and second derivatives at ``p = p0`` are the
    field's: with ``p0`` the point itself the chain rule gives the exact Jacobian
    ``g^T J_p`` and Hessian ``J_p^T H J_p + sum_k g_k d^2 p_k`` (the values themselves are
    not the field's; the rows keep the real field).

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


def _config_rows(ctx: _Context, rows: _Rows, z: Any, e: Any, slot_p: Any, clearance: Any,
                 obstacle_p: Any, *, final: bool, goal_p: Any, margin_scale: Any,
                 mesh_model: MeshModel | None = None,
                 clearance_rows: _Rows | None = None) -> tuple[Any, Any]:
    """Add the constraints of one configuration; return ``(q, backbone points)``.
    ``slot_p``: its slots' parameters (:meth:`_Context.slot_distances`); ``obstacle_p``:
    the dedicated primitives' (:func:`dedicated_params`); ``mesh_model``: see
    :class:`MeshModel` (derivative blocks only); ``clearance_rows``: where the clearance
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
    sec_of = ctx.sec_of
    need = ctx.sample_need(margin_scale)
    for d in ctx.slot_distances(pts, slot_p):
        rows.add(d - need, clearance, ca.inf)
    for j, d in enumerate(dists):
        if ctx.wrap and j == ctx.wrap_index:
            wrapping = np.isin(sec_of, ctx.wrap_sections)
            other = np.flatnonzero(~wrapping)
            mine = np.flatnonzero(wrapping)
            if other.size:
                # No sample margin here: the section before the first wrapping one ends
                # inside the band, so its last samples must be allowed near the object
                # (verify proves the clearance between samples).
                rows.add(d[other.tolist()] - ca.DM(ctx.radii[sec_of[other]]), clearance,
                         ca.inf)
            # wrapping sections touch, never penetrate; at the goal inside the band, whose
            # upper edge is lowered by the smooth distance's largest underestimate over
            # every kind (1.1 mm). The proven bound of a cylinder's alone (0.76 mm,
            # exact <= smooth + overestimate, planner.nlp.distance) lost 5 of the suite's
            # 80 wrap-pole problems: the straight lines to its goals, which verify had
            # proven in 0.4-0.5 s, it then sampled finely up to the deadline.
            r_w = ca.DM(ctx.radii[sec_of[mine]])
            if final:
                rows.add(d[mine.tolist()] - r_w, WRAP_TOUCH,
                         goal_p[1] - WRAP_TOUCH - SMOOTH_SPREAD * DEFAULT_EPS)
            else:
                rows.add(d[mine.tolist()] - r_w, WRAP_TOUCH, ca.inf)
        else:
            rows.add(d - need, clearance, ca.inf)
    return q, pts


def _goal_rows(ctx: _Context, rows: _Rows, q: Any, pts: Any, goal_p: Any) -> Any:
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
    w = winding_angle(ordered, ctx.axis_point, ctx.axis_direction)
    rows.add(goal_p[2] * w - goal_p[0], 0.0, ca.inf)
    return w


# ---- built problems ----
@dataclass
class BuiltProblem:
    """A built ``nlpsol`` and how to pack its variables and parameters."""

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
    extra: dict[str, Any] = field(default_factory=dict)


def _param_symbols(ctx: _Context, n: int) -> tuple[Any, Any, Any, Any, Any, Any, Any]:
    """``(start_z_flat, start_z, slots, clearance, obstacles, goal, extra)``; the
    configuration is a plain flat symbol (row-major) and its (n, 3) view."""
    sym = ca.SX  # a mesh field enters as a call node
    start_flat = sym.sym("start_z", 3 * n)
    start_z = ca.reshape(start_flat, 3, n).T
    slot_p = sym.sym("slots", ctx.slot_size)
    clearance = sym.sym("clearance")
    obstacle_p = sym.sym("obstacles", ctx.n_prim * N_SHAPE_PARAMS)
    goal_p = sym.sym("goal", N_WRAP_PARAMS if ctx.wrap else N_REACH_PARAMS)
    # step bound and travel bound (trajectory only), margin scale (last)
    extra = sym.sym("extra", 3)
    return start_flat, start_z, slot_p, clearance, obstacle_p, goal_p, extra


def _effort_bounds(ctx: _Context) -> tuple[np.ndarray, np.ndarray]:
    if ctx.statics is None:
        return np.zeros(0), np.zeros(0)
    # A little inside the ranges: statics holds at the samples, verify checks between them.
    lo = np.where(np.isfinite(ctx.e_lo), EFFORT_MARGIN, -np.inf)
    hi = np.where(np.isfinite(ctx.e_hi), 1.0 - EFFORT_MARGIN, np.inf)
    return lo, hi


def build_ik(scene: Scene, key: ProblemKey, options: SolverOptions,
             fields: Fields | None = None) -> BuiltProblem:
    """Goal-only IK: one configuration and its efforts under every constraint (``fields``:
    see :func:`build_trajectory`).

    Reach: least squares ``|tip - goal|^2 / tol^2 + (max(0, cos_tol - t.d) / (1 - cos_tol))^2``
    (tolerances shrunk by ``GOAL_SAFETY``) plus a
    small pull ``1e-4 |z - z_start|^2`` (prefer goals near the start: the straight line
    then often suffices), kept as residuals for the Gauss-Newton SQP that
    ``extra["gauss_newton"]`` holds (:func:`_gauss_newton_sqp`, when
    ``options.gauss_newton_ik`` and the goal has no tip direction), and for a second SQP
    without the clearance rows, ``extra["gauss_newton_free"]`` (a reach goal's clearance
    rows come last, after ``extra["n_free_rows"]`` others; see :func:`clearance_holds`).
    Wrap: the goal rows as
    constraints, cost ``|z - z_start|^2`` (IPOPT only)."""
    t0 = time.perf_counter()
    ctx = _Context(scene, key, fields)
    n = ctx.robot.n_sections
    start_flat, start_z, slot_p, clearance, obstacle_p, goal_p, extra = _param_symbols(
        ctx, n)
    z_flat = ca.SX.sym("z", 3 * n)
    z = ca.reshape(z_flat, 3, n).T
    e = ca.SX.sym("e", ctx.nx)

    def ik_rows(mesh_model: MeshModel | None = None) -> tuple[_Rows, _Rows, int, Any]:
        rows, clear = _Rows(), _Rows()
        q, pts = _config_rows(ctx, rows, z, e, slot_p, clearance, obstacle_p, final=True,
                              goal_p=goal_p, margin_scale=extra[2], clearance_rows=clear,
                              mesh_model=mesh_model)
        n_free = len(rows.g)  # the rows before the clearance rows
        rows.extend(clear)
        if ctx.wrap:
            _goal_rows(ctx, rows, q, pts, goal_p)
        return rows, clear, n_free, q

    rows, clear, n_free, q = ik_rows()
    if ctx.wrap:
        cost = ca.sumsqr(z - start_z) + 1e-3 * ca.sumsqr(e)
        residuals = None
    else:
        # Least squares on the goal (a local minimum instead of a local infeasibility
        # when a start is poor); the solution is accepted only within tolerance.
        T = ctx.robot.tip_transform(q)
        res = [(T[:3, 3] - goal_p[:3]) / goal_p[3]]
        if ctx.reach_direction:
            res.append(ca.fmax(0.0, goal_p[7] - ca.dot(T[:3, 2], goal_p[4:7]))
                       / (1.0 - goal_p[7]))
        residuals = ca.vertcat(*res, 1e-2 * (z_flat - start_flat), math.sqrt(1e-5) * e)
        cost = ca.sumsqr(residuals)
    x = ca.vertcat(z_flat, e)
    p = ca.vertcat(start_flat, clearance, slot_p, obstacle_p, goal_p, extra)
    g = ca.vertcat(*rows.g)
    derivatives = None
    if ctx.has_mesh and options.assembled_derivatives:
        derivatives = {"hess_lag": _modelled_hessian(ctx, x, p, cost, g.numel(), ik_rows)}
    solver, stop = _nlpsol("ik", x, p, cost, g, options, derivatives)
    # Not with a tip direction: the optimum then often sits on the direction cone, where
    # the hinge's Gauss-Newton model jumps and the SQP cycles (air-octor, reach-through-gap:
    # every solve ran out of iterations).
    gauss_newton = free = None
    if residuals is not None and options.gauss_newton_ik and not ctx.reach_direction:
        gauss_newton = _gauss_newton_sqp("ik_gn", x, p, residuals, g, options)
        free = _gauss_newton_sqp("ik_gn_free", x, p, residuals, ca.vertcat(*rows.g[:n_free]),
                                 options)
    zlo, zhi = z_bounds(ctx.robot)
    elo, ehi = _effort_bounds(ctx)
    built = BuiltProblem(key, "ik", solver, 1, ctx.nx,
                         np.concatenate([zlo.ravel(), elo]), np.concatenate([zhi.ravel(), ehi]),
                         ctx.scaling, time.perf_counter() - t0, g.numel())
    built.extra["stop"] = stop
    built.extra["ctx"] = ctx
    built.extra["ub_fn"] = ca.Function("ik_ubg", [p], [ca.vertcat(*rows.ub)])
    built.extra["lb_fn"] = ca.Function("ik_lbg", [p], [ca.vertcat(*rows.lb)])
    if gauss_newton is not None:
        built.extra["gauss_newton"] = gauss_newton
        built.extra["gauss_newton_free"] = free
        built.extra["n_free_rows"] = int(sum(r.numel() for r in rows.g[:n_free]))
        g_c, lb_c, ub_c = (ca.vertcat(*part) for part in (clear.g, clear.lb, clear.ub))
        built.extra["clearance_slack"] = ca.Function("ik_clearance_slack", [x, p],
                                                     [ca.vertcat(g_c - lb_c, ub_c - g_c)])
    return built


def _modelled_hessian(ctx: _Context, x: Any, p: Any, cost: Any, n_rows: int,
                      rows_of: Callable[[MeshModel], tuple[_Rows, ...]]) -> ca.Function:
    """IPOPT's ``hess_lag`` of a one-configuration NLP with meshes (the IK): the exact
    Lagrangian Hessian, with the rows' mesh fields replaced by their :class:`MeshModel` s
    about the configuration's own backbone points (same derivatives), whose field
    gradients and Hessians come from :class:`planner.nlp.mesh_field.FieldDerivatives` in one
    NumPy call per mesh (:func:`_mesh_data`) instead of CasADi's B-spline Hessians (~37 us
    a point). ``rows_of(model)``: the rows, in the order of ``g``, built on ``model``;
    ``x = (z row-major, e)``, the layout :func:`_mesh_data` reads."""
    M, n_mesh = ctx.robot.n_sections * ctx.m, len(ctx.mesh_fns)
    model = MeshModel(ca.SX.sym("p0", 3 * M), ca.SX.sym("grad", 3 * M * n_mesh),
                      ca.SX.sym("hess", 9 * M * n_mesh))
    g_model = ca.vertcat(*rows_of(model)[0].g)
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", n_rows)
    lagrangian = lam_f * cost + ca.dot(lam_g, g_model)
    hess = ca.Function("ik_hess_model", [x, p, lam_f, lam_g, model.p0, model.grad, model.hess],
                       [ca.triu(ca.hessian(lagrangian, x)[0])])
    data = _mesh_data(ctx, True)
    xs, ps = ca.MX.sym("x", x.numel()), ca.MX.sym("p", p.numel())
    lf, lg = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_rows)
    return ca.Function("hess_lag", [xs, ps, lf, lg], [hess(xs, ps, lf, lg, *data(xs))],
                       ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])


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
    opts = {"qpsol": "daqp", "qpsol_options": {"error_on_fail": False},
            "max_iter": options.gauss_newton_iter, "tol_pr": SQP_TOL_PR,
            "tol_du": options.gauss_newton_tol,
            "max_iter_ls": options.gauss_newton_line_search,
            "beta": options.gauss_newton_beta,
            "hessian_approximation": "exact", "hess_lag": hess,
            "print_header": False, "print_iteration": False, "print_time": False,
            "print_status": False, "error_on_fail": False, "calc_lam_p": False}
    solver = ca.nlpsol(name, "sqpmethod",
                       {"x": x, "p": p, "f": ca.sumsqr(residuals), "g": g}, opts)
    if not options.compile_derivatives:
        return solver
    # The oracle and the functions sqpmethod evaluates it through, as one library (the
    # Gauss-Newton Hessian, ~2 % of the instructions, stays an option in the VM).
    fns = [solver.oracle()] + [solver.get_function(n) for n in _SQP_FUNCTIONS]
    library = compile_library(name, fns, options.cache_dir, cse=True)
    return ca.nlpsol(name, "sqpmethod", str(library), opts)


#: The oracle functions ``sqpmethod`` builds and evaluates (CasADi 3.8).
_SQP_FUNCTIONS = ("nlp_fg", "nlp_grad", "nlp_jac_fg")


def _config_function(ctx: _Context, *, final: bool, modelled: bool = False
                     ) -> tuple[ca.Function, ca.Function]:
    """The rows of one configuration as SX Functions built once (a mesh field enters as a
    call node): ``(z, e, slots, clearance, obstacles, goal, margin_scale) -> g`` and
    ``(clearance, obstacles, goal) -> (lb, ub)``. ``modelled`` (with meshes): the mesh
    fields replaced by :class:`MeshModel` s, whose ``p0, grad, hess`` are three further
    inputs of ``g`` (for the derivative blocks).

    The trajectory NLP calls it at every waypoint and midpoint, so its expression graph is
    built once instead of ``2K - 1`` times (the NLP's build time drops accordingly)."""
    robot = ctx.robot
    n = robot.n_sections
    sym = ca.SX  # a mesh field enters as a call node
    z = sym.sym("z", n, 3)
    e = sym.sym("e", ctx.nx)
    slot_p = sym.sym("slots", ctx.slot_size)
    clearance = sym.sym("clearance")
    obstacle_p = sym.sym("obstacles", ctx.n_prim * N_SHAPE_PARAMS)
    goal_p = sym.sym("goal", N_WRAP_PARAMS if ctx.wrap else N_REACH_PARAMS)
    rows = _Rows()
    margin = sym.sym("margin_scale")
    model, further = None, []
    if modelled and ctx.mesh_fns:
        M, n_mesh = n * ctx.m, len(ctx.mesh_fns)
        further = [sym.sym("p0", 3 * M), sym.sym("grad", 3 * M * n_mesh),
                   sym.sym("hess", 9 * M * n_mesh)]
        model = MeshModel(*further)
    q, pts = _config_rows(ctx, rows, z, e, slot_p, clearance, obstacle_p, final=final,
                          goal_p=goal_p, margin_scale=margin, mesh_model=model)
    if final:
        _goal_rows(ctx, rows, q, pts, goal_p)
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


def build_trajectory(scene: Scene, key: ProblemKey, options: SolverOptions,
                     weights: CostWeights = CostWeights(),
                     fields: Fields | None = None) -> BuiltProblem:
    """The trajectory NLP over ``key.waypoints`` waypoints (the first fixed to the start):
    variables ``z_1 .. z_{K-1}`` and efforts at every waypoint and segment midpoint.
    ``fields``: mesh distance fields already built (see :class:`PlannerWorkspace`), filled
    in with those built here.

    An MX graph of calls to the per-configuration Functions of :func:`_config_function`."""
    t0 = time.perf_counter()
    ctx = _Context(scene, key, fields)
    robot = ctx.robot
    n, K = robot.n_sections, key.waypoints
    inner, last = _config_function(ctx, final=False), _config_function(ctx, final=True)
    sym = ca.MX
    # MX inputs must be plain symbols: flat row-major vectors, reshaped to (n, 3).
    flat = [sym.sym("start_z", 3 * n)] + [sym.sym(f"z{i}", 3 * n) for i in range(1, K)]
    Z = [ca.reshape(f, 3, n).T for f in flat]
    clearance = sym.sym("clearance")
    # slots of every configuration but the start: the inner ones in the layout's order
    # (waypoints 1..K-2, midpoints 0..K-2), then the final waypoint (:func:`slot_configs`)
    slot_p = sym.sym("slots", ctx.slot_size * (2 * K - 2))
    slot_cols = ca.reshape(slot_p, ctx.slot_size, 2 * K - 2)
    slots_inner, slots_last = slot_cols[:, :2 * K - 3], slot_cols[:, 2 * K - 3]
    obstacle_p = sym.sym("obstacles", ctx.n_prim * N_SHAPE_PARAMS)
    goal_p = sym.sym("goal", N_WRAP_PARAMS if ctx.wrap else N_REACH_PARAMS)
    extra = sym.sym("extra", 3)  # step bound, travel bound, margin scale
    step, travel_bound, margin = extra[0], extra[1], extra[2]
    E_way = [sym.sym(f"e{i}", ctx.nx) for i in range(1, K)]
    E_mid = [sym.sym(f"em{i}", ctx.nx) for i in range(K - 1)]
    rows = _Rows()
    # ---- per-configuration constraints: waypoints 1..K-1 and every midpoint ----
    (inner, inner_bounds), (last, last_bounds) = inner, last
    lb_in, ub_in = inner_bounds(clearance, obstacle_p, goal_p)
    lb_last, ub_last = last_bounds(clearance, obstacle_p, goal_p)
    # One mapped call for the start, waypoints 1..K-2 and every midpoint (their derivatives
    # are then built once, for the map); the final waypoint has the goal rows as well.
    configs = [*Z[:K - 1], *[0.5 * (Z[i] + Z[i + 1]) for i in range(K - 1)]]
    efforts = [ca.DM.zeros(ctx.nx), *E_way[:K - 2], *E_mid]
    count = len(configs)
    g_all = inner.map(count)(
        ca.horzcat(*configs), ca.horzcat(*efforts),
        ca.horzcat(slots_inner[:, 0], slots_inner),  # the start's rows are dropped
        clearance, obstacle_p, goal_p, margin)
    g_last = last(Z[K - 1], E_way[K - 2], slots_last, clearance, obstacle_p, goal_p, margin)
    for c in range(1, count):  # column 0 is the fixed start: no rows
        rows.add(g_all[:, c], lb_in, ub_in)
    rows.add(g_last, lb_last, ub_last)
    # ---- step bounds: normalised, and every backbone sample's travel in space ----
    for i in range(K - 1):
        rows.add(ca.sumsqr(Z[i + 1] - Z[i]) - step ** 2, -ca.inf, 0.0)
    travel = _travel(ctx)
    for i in range(K - 1):
        rows.add(travel(ca.vertcat(flat[i], flat[i + 1])) - travel_bound ** 2, -ca.inf, 0.0)
    # ---- cost: segment terms (their own small Function: the cost's gradient never
    # sweeps the constraint rows), smoothness, effort regularisation ----
    segment = _segment_cost(ctx, weights, K)
    cost = ca.sum2(segment.map(K - 1)(ca.horzcat(*[ca.vertcat(flat[i], flat[i + 1])
                                                   for i in range(K - 1)])))
    for i in range(1, K - 1):
        cost += (K - 1) * weights.smooth * ca.sumsqr(Z[i + 1] - 2 * Z[i] + Z[i - 1])
    for e in E_way + E_mid:
        cost += 1e-4 * ca.sumsqr(e) / (2 * K)
    x = ca.vertcat(*flat[1:], *E_way, *E_mid)
    p = ca.vertcat(flat[0], clearance, slot_p, obstacle_p, goal_p, extra)
    g = ca.vertcat(*rows.g)
    derivatives: dict[str, ca.Function] = {}
    if options.assembled_derivatives:
        layout = TrajectoryLayout(K, n, ctx.nx, inner.size1_out(0), last.size1_out(0),
                                  travel.size1_out(0))
        modelled = ctx.has_mesh  # the rows' mesh fields replaced by local models
        row_fns = ([_config_function(ctx, final=final, modelled=True)[0]
                    for final in (False, True)] if modelled else [inner, last])
        blocks = DerivativeBlocks.of(*(_flat_rows(ctx, fn) for fn in row_fns))
        if options.compile_derivatives:
            blocks = DerivativeBlocks(*compile_functions(blocks.functions(),
                                                         options.cache_dir))
        parts = TrajectoryParts(
            layout, blocks, segment, travel, _constant_hessian(layout, weights), flat,
            E_way, E_mid, (slots_inner, slots_last), [clearance, obstacle_p, goal_p, margin],
            _mesh_data(ctx, False) if modelled else None,
            _mesh_data(ctx, True) if modelled else None)
        lam_f, lam_g = sym.sym("lam_f"), sym.sym("lam_g", g.numel())
        derivatives["jac_g"] = ca.Function("jac_g", [x, p], [g, trajectory_jacobian(parts)],
                                           ["x", "p"], ["g", "jac_g_x"])
        derivatives["hess_lag"] = ca.Function(
            "hess_lag", [x, p, lam_f, lam_g], [trajectory_hessian(parts, lam_f, lam_g)],
            ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
    solver, stop = _nlpsol(f"trajectory_{K}", x, p, cost, g, options, derivatives)
    zlo, zhi = z_bounds(robot)
    elo, ehi = _effort_bounds(ctx)
    lbx = np.concatenate([np.tile(zlo.ravel(), K - 1), np.tile(elo, 2 * (K - 1))])
    ubx = np.concatenate([np.tile(zhi.ravel(), K - 1), np.tile(ehi, 2 * (K - 1))])
    built = BuiltProblem(key, "trajectory", solver, K - 1, ctx.nx, lbx, ubx,
                         ctx.scaling, time.perf_counter() - t0, g.numel())
    built.extra["stop"] = stop
    built.extra["ctx"] = ctx
    built.extra["inner_rows"] = inner.size1_out(0)  # rows of each inner configuration
    built.extra["ub_fn"] = ca.Function("traj_ubg", [p], [ca.vertcat(*rows.ub)])
    built.extra["lb_fn"] = ca.Function("traj_lbg", [p], [ca.vertcat(*rows.lb)])
    logger.info("built trajectory NLP: %d variables, %d constraints, %.2f s", x.numel(),
                g.numel(), built.build_seconds)
    return built


def _mesh_data(ctx: _Context, second_order: bool) -> Callable[[Any], list[Any]]:
    """``V (nv, c) -> [p0 (3M, c), grad (3M n_mesh, c), hess (9M n_mesh, c)]``: for each
    column ``v = (z row-major (3n,), e (nx,))`` of ``V`` (one configuration), the
    :class:`MeshModel` data at its backbone samples -- the points, then every mesh field's
    gradient and, when ``second_order``, Hessian (zeros otherwise: a Jacobian needs none).

    For the Hessians the points of all ``c`` configurations go to each field in one NumPy
    call (:class:`planner.nlp.mesh_field.FieldDerivatives` behind a Callback): CasADi's
    B-spline Hessians cost ~37 us a point (810 points: 30 vs 7.3-8 ms; reach-through-gap's
    Hessian evaluations 1.20-1.38 -> 0.89-0.94 s per plan). The gradients alone stay
    CasADi's (~6 us a point). ``V`` may be MX or numeric."""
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


def _flat_rows(ctx: _Context, fn: ca.Function) -> ca.Function:
    """``(v, slots, clearance, obstacles, goal, margin_scale) -> rows`` of the configuration
    function ``fn`` with ``v = (z row-major (3n,), e (nx,))`` (SX)."""
    n = ctx.robot.n_sections
    v = ca.SX.sym("v", 3 * n + ctx.nx)
    params = [ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(2, fn.n_in())]
    z = ca.reshape(v[:3 * n], 3, n).T
    rows = fn(z, v[3 * n:], *params)
    return ca.Function(f"{fn.name()}_flat", [v, *params], [rows])


def _segment_cost(ctx: _Context, weights: CostWeights, K: int) -> ca.Function:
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
    return ca.Function("segment_cost", [zab], [cost])


def _travel(ctx: _Context) -> ca.Function:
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


class PlannerWorkspace:
    """Per-process cache of built solvers (never stored in a Scene), keyed by
    ``(kind, ProblemKey)``, of the mesh distance fields they share (keyed by the mesh's
    digest and pose: the IK and the trajectory NLP of a scene sample each mesh once), and
    of the FCL state that judging builds (``judging``, the
    :class:`planner.verification.judge.JudgePool` of :meth:`planner.verification.judge.Worlds.of`:
    a plan that made its own arm objects spent ~5 ms of 50 on building them on
    cluttered-reach). Not thread-safe; make one per process."""

    def __init__(self, options: SolverOptions | None = None,
                 weights: CostWeights | None = None) -> None:
        self.options = options or SolverOptions()
        self.weights = weights or CostWeights()
        self._built: dict[tuple[str, ProblemKey], BuiltProblem] = {}
        self._statics: dict[tuple, Statics] = {}
        self._fields: Fields = {}  # mesh distance fields, shared
        #: collision worlds and arm objects, for Worlds.of
        self.judging = JudgePool()

    def ik(self, scene: Scene) -> BuiltProblem:
        key = problem_key(scene, 1, 0)  # one configuration: every obstacle its own rows
        if ("ik", key) not in self._built:
            self._built[("ik", key)] = build_ik(scene, key, self.options, self._fields)
        return self._built[("ik", key)]

    def trajectory(self, scene: Scene, waypoints: int) -> BuiltProblem:
        key = problem_key(scene, waypoints, self.options.obstacle_slots)
        if ("trajectory", key) not in self._built:
            self._built[("trajectory", key)] = build_trajectory(
                scene, key, self.options, self.weights, self._fields)
        return self._built[("trajectory", key)]

    def statics(self, scene: Scene) -> Statics | None:
        robot = scene.robot
        if not all(sec.stiffness is not None for sec in robot.sections):
            return None
        key = (robot, None if scene.gravity is None else tuple(scene.gravity),
               scene.payload_mass)
        if key not in self._statics:
            self._statics[key] = Statics(robot, scene.gravity, scene.payload_mass)
        return self._statics[key]

    def __len__(self) -> int:
        return len(self._built)


# ---- solving ----
def slot_configs(path: np.ndarray) -> np.ndarray:
    """``(2K - 2, n, 3)``: the configurations of a trajectory ``path`` ``(K, n, 3)`` that
    have slots, in the trajectory NLP's order: waypoints ``1 .. K-2``, the midpoints of
    every segment, the final waypoint."""
    path = np.asarray(path, float)
    return np.concatenate([path[1:-1], 0.5 * (path[:-1] + path[1:]), path[-1:]])


def parameters(scene: Scene, built: BuiltProblem, slots: Slots | None, *,
               wrap_sign: float = 1.0,
               step: float = 1.0, travel: float | None = None, margin_scale: float = 1.0,
               clearance: float | None = None, goal_q: np.ndarray | None = None
               ) -> np.ndarray:
    """The parameter vector of ``built`` for ``scene``: ``slots`` of its configurations
    (``built.extra["ctx"].assign_slots(scene, slot_configs(path))`` of a trajectory; None
    for a problem without slots, such as every IK), ``step`` bounds the normalised step
    between waypoints (trajectory), ``travel`` [m] every backbone sample's displacement
    between them (trajectory; None: twice the arm's length, which no step exceeds),
    ``margin_scale`` is ``mu`` of the sample margins,
    ``clearance`` [m] replaces the scene's ``planner.clearance`` when given, ``goal_q``:
    see :func:`goal_params`.

    Raises:
        ValueError: ``slots`` of another number of configurations or slots."""
    given = np.zeros(0) if slots is None else slots.params.ravel()
    want = built.extra["ctx"].slot_size * (1 if built.kind == "ik" else 2 * built.n_configs)
    if given.size != want:
        raise ValueError(f"{given.size} slot parameters for a problem with {want}")
    start_z = built.scaling.to_z(scene.start)
    clearance = scene.planner.clearance if clearance is None else float(clearance)
    return np.concatenate([start_z.ravel(), [clearance], given,
                           dedicated_params(scene, built.key.slots),
                           goal_params(scene, wrap_sign, goal_q),
                           [step, 2.0 * scene.robot.max_length if travel is None
                            else travel, margin_scale]])


def initial_efforts(statics: Statics | None, ctx: _Context, qs: np.ndarray) -> np.ndarray:
    """Scaled efforts ``(N, nx)`` holding each configuration of ``qs`` ``(N, n_sections,
    3)`` (:meth:`kinematics.Statics.batch`: the least-force LP's, in closed form when the
    statics matrix is square; clipped into range)."""
    if statics is None:
        return np.zeros((len(qs), 0))
    x = np.array([res.efforts for res in statics.batch(qs)]).reshape(len(qs), ctx.nx)
    e = (x - ctx.e_lo) / ctx.e_w
    return np.clip(np.where(np.isfinite(e), e, 0.5), 0.0, 1.0)


def solve(built: BuiltProblem, p: np.ndarray, x0: np.ndarray, deadline: float,
          gauss_newton: bool = False, clearance: bool = True
          ) -> tuple[np.ndarray, dict[str, Any], float]:
    """Run IPOPT silently until it converges or ``time.perf_counter()`` passes
    ``deadline`` [s] (checked every iteration): ``(x, stats, cost)``. ``gauss_newton``
    (an IK with a least-squares goal, ``"gauss_newton" in built.extra``): the
    Gauss-Newton SQP instead, bounded by its iteration count, not the deadline; with
    ``clearance=False`` the SQP of the same problem without its clearance rows (see
    :func:`clearance_holds`)."""
    lbg = np.asarray(built.extra["lb_fn"](p)).ravel()
    ubg = np.asarray(built.extra["ub_fn"](p)).ravel()
    if gauss_newton:
        gn = built.extra["gauss_newton" if clearance else "gauss_newton_free"]
        if not clearance:
            lbg, ubg = lbg[:built.extra["n_free_rows"]], ubg[:built.extra["n_free_rows"]]
        sol = gn(x0=x0, p=p, lbx=built.lbx, ubx=built.ubx, lbg=lbg, ubg=ubg)
        try:
            stats = gn.stats()
        except RuntimeError:  # CasADi 3.8.2: no return status after a failed QP
            stats = {"return_status": "QP_failure", "success": False, "iter_count": 0}
        return np.asarray(sol["x"]).ravel(), stats, float(sol["f"])
    built.extra["stop"].deadline = deadline
    sol = built.solver(x0=x0, p=p, lbx=built.lbx, ubx=built.ubx, lbg=lbg, ubg=ubg)
    built.extra["stop"].deadline = math.inf
    return np.asarray(sol["x"]).ravel(), built.solver.stats(), float(sol["f"])


def clearance_holds(built: BuiltProblem, p: np.ndarray, x: np.ndarray) -> bool:
    """Whether the IK variables ``x`` keep every clearance row of ``built`` under the
    parameters ``p`` (to :data:`SQP_TOL_PR`, the tolerance the full SQP holds its rows
    to). A solution of the SQP without those
    rows (``solve(..., clearance=False)``) that keeps them is a solution of the whole
    problem: the rows it leaves out are inactive there."""
    slack = np.asarray(built.extra["clearance_slack"](x, p)).ravel()
    return bool(np.all(slack >= -SQP_TOL_PR))


class _Deadline(ca.Callback):
    """IPOPT iteration callback that stops the solve once ``deadline`` has passed (the
    wall-clock limit without rebuilding the solver for every budget)."""

    def __init__(self, name: str, nx: int, ng: int, n_p: int) -> None:
        ca.Callback.__init__(self)
        self.sizes = {"x": nx, "lam_x": nx, "g": ng, "lam_g": ng, "lam_p": n_p, "f": 1}
        self.deadline = math.inf
        self.construct(name, {})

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
        return [1 if time.perf_counter() > self.deadline else 0]


def _nlpsol(name: str, x: Any, p: Any, f: Any, g: Any, options: SolverOptions,
            derivatives: dict[str, ca.Function] | None = None
            ) -> tuple[ca.Function, _Deadline]:
    """IPOPT for ``min f(x; p) s.t. g``; ``derivatives``: nlpsol's ``jac_g`` / ``hess_lag``
    Functions to use instead of CasADi's own."""
    stop = _Deadline(f"{name}_deadline", x.numel(), g.numel(), p.numel())
    opts = options.ipopt()
    opts["iteration_callback"] = stop
    for option, fn in (derivatives or {}).items():
        if option != "hess_lag" or options.hessian_approximation == "exact":
            opts[option] = fn
    return ca.nlpsol(name, "ipopt", {"x": x, "p": p, "f": f, "g": g}, opts), stop
