"""The OMPL-only peer of the benchmark: OMPL planning in actuator space, as its users write it.

An OMPL user planning for a tendon- or chamber-driven continuum arm plans over what they
command, the actuator efforts, not over the shape: the state is the vector of efforts
(cable tensions [N], chamber and central-chamber pressures [Pa], in
:func:`kinematics.statics.effort_layout` order), normalised to ``u = (x - lower) /
(upper - lower)`` in ``[0, 1]^nx`` (a ``RealVectorStateSpace``); the configuration is a
function of it, by forward statics (:class:`EffortMap`). Every state is held by statics by
construction (its efforts hold the shape they produce and lie inside their bounds), where
a planner sampling the configuration box inside the material limits finds few held states.
The validity checker rejects the rest, with no special sampler (the uniform sampler of
the efforts' box is what a user gets). Where chambers only push (the sum of a section's
pressures is bounded by its extension limit, a corner of the pressure box) or a soft arm
hangs under gravity, few or no uniform efforts lie inside the limits, and only the direct
edge can succeed: a sampler on the statics-feasible set inside the limits would be needed
there (not provided).

Forward statics. ``A x = b(q)`` (:mod:`kinematics.statics`). Without gravity ``b`` is affine
in ``q`` and the shape is closed form (:meth:`kinematics.statics.Statics.shape_from_efforts`):
the map ``u -> q`` is affine, so a straight motion in efforts *is* a straight motion in
configuration, and verify's linear interpolation between configurations is exactly the
motion OMPL checked. With gravity ``b`` is not affine: :meth:`EffortMap.configurations`
solves ``A x = b(q)`` by a damped Newton iteration from the gravity-free shape, batched
over states (one CasADi call per iteration for all of them); a state it does not converge
for is invalid (no equilibrium near the gravity-free one: a pressurised arm far outside
its limits, typically). The configuration path is then curved; it is handed to verify as
the polyline through the states the motion validator checked (below), whose chords it
judges, so the interpolation verify makes is the one that was checked.

Validity (:class:`PeerChecker`), what :func:`planner.verification.judge.verify` holds at
a configuration: forward statics converged (efforts inside their bounds: the state space's
bounds), material and actuator-length limits (:meth:`kinematics.Robot.limit_excess`), and
every section's capsule chain at least ``VerifyOptions().required(clearance)`` from every
obstacle (one batched FCL query for all states of a call: their capsule chains are
concatenated, each section of each state a group of
:meth:`planner.geometry.world.CollisionWorld.section_clearances`; a rigorous lower bound
decides where it can, the exact distance where it cannot).

Motion validation (:meth:`PeerChecker.motion`), at verify's resolution: the edge from
``u_a`` to ``u_b`` is cut into pieces whose configurations' displacement bound
(:func:`planner.geometry.motion.section_displacement_bounds`) is at most verify's sample
spacing (the scene's clearance): verify then checks limits and statics at the pieces' ends
only, which are checked states. Every piece must be *proven* clear as verify proves it:
for each section, ``(D_a + D_b - Delta) / 2 >= required`` with ``D`` its distance at the
ends and ``Delta`` its displacement bound; a piece that is not proven is bisected (in
efforts), all pieces of a round in one batched query, up to :data:`BISECTIONS` times.

Goal. The IK's goal configuration ``q_goal`` (:func:`planner.nlp.ik.solve_ik`, as
``run_ompl`` of :mod:`planner.bench.baselines`) is mapped to its least-force efforts
(:meth:`kinematics.statics.Statics.min_efforts`), the goal state; mapping those back must
give ``q_goal`` within :data:`GOAL_TOLERANCE` in displacement bound (checked, else
``SOLVER_FAILED``), and the returned path ends on ``q_goal`` itself. Where the efforts are
redundant (a central chamber: more efforts than equations) the goal is one point of the
goal's efforts, the least-force one. Under gravity the efforts -> shape map is not one to
one (a soft arm may hang in several equilibria under the same efforts): the forward
statics follows the branch of the gravity-free shape (as
:meth:`kinematics.statics.Statics.shape_from_efforts` does), and a goal configuration on
another branch is refused (air-octor's IK goal, held by efforts whose gravity-free branch
ends 1.8 m away in displacement bound).

The run (:func:`run_peer`): IK, then one OMPL solve in a worker process
(:mod:`planner.bench.peer_worker`, seeded first) with what is left of the time limit, path
simplification, the path densified to the checked states in configuration space, and verify
as judge with the same deadline. Wrap goals are not supported.
"""

from __future__ import annotations

import itertools
import logging
import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from kinematics import Statics
from kinematics.statics import statics_rhs
from planner.geometry.broadphase import ObstacleBoxes
from planner.geometry.capsules import ArmCapsules, arm_capsules
from planner.geometry.motion import displacement_bound, section_displacement_bounds
from planner.geometry.world import ArmObjects
from planner.scene.model import Scene, WrapGoal
from planner.verification import VerifyOptions, Worlds

logger = logging.getLogger(__name__)

__all__ = ["ANYTIME", "BISECTIONS", "GOAL_TOLERANCE", "PEER_PLANNERS", "EffortMap",
           "PeerChecker", "PeerResult", "goal_state"]

#: The peer's planners: configuration suffix -> ``ompl.geometric`` planner.
PEER_PLANNERS: dict[str, str] = {"rrtconnect": "RRTConnect", "bitstar": "BITstar",
                                 "aorrtc": "AORRTC"}
#: Asymptotically optimal planners: stopped :data:`ANYTIME_EXTRA` termination checks after
#: their first exact solution, or after ``ANYTIME_CAP`` checks (work caps, determinism).
ANYTIME: frozenset[str] = frozenset({"BITstar", "AORRTC"})
ANYTIME_EXTRA = 200
ANYTIME_CAP = 1500
#: Halvings of a motion piece that the clearance proof may ask for.
BISECTIONS = 4
#: Largest displacement bound [m] between ``q_goal`` and the shape of its efforts.
GOAL_TOLERANCE = 1e-6
#: Newton iterations of the forward statics under gravity, and its residual tolerance
#: (relative to ``1 + |A x|``).
NEWTON_ITERATIONS = 40
NEWTON_TOLERANCE = 1e-10
#: States whose check :class:`PeerChecker` remembers (motions start at known states).
REMEMBERED = 4096
#: Seconds the parent waits beyond the time limit before killing the worker.
KILL_GRACE = 5.0


def axial_bounds(scene: Scene, statics: Statics) -> np.ndarray:
    """``(nx,)``: the largest value [N or Pa] each effort takes in any configuration held
    inside the section-length limits, from the axial equations alone (inf where they do
    not bound it).

    Section ``k``'s axial row reads ``sum_j A_kj x_j = f_t - k_k (s_k - s0_k)`` with
    ``|f_t| <= W_k`` (the weight of the arm and payload). Where every effort of the row
    pushes the same way (all cables, ``A_kj > 0``, or all chambers, ``A_kj < 0``; efforts
    ``>= lower >= 0``), each is at most the row's total: ``A_kj x_j <= W_k + k_k (s0_k -
    s_min_k)`` for cables, ``|A_kj| x_j <= W_k + k_k (s_max_k - s0_k)`` for chambers.
    The material limits cut the efforts' box of a pneumatic arm to a fraction (OctArm's
    550 kPa chambers would stretch a section by up to 0.44 m, its limits allow 0.12 m)."""
    robot, A = scene.robot, statics.A
    lower = np.asarray(statics.layout.lower, float)
    out = np.full(A.shape[1], np.inf)
    if np.any(lower < 0.0):
        return out
    g = 0.0 if scene.gravity is None else float(np.linalg.norm(scene.gravity))
    weight = g * (sum(sec.mass for sec in robot.sections) + float(scene.payload_mass))
    for k, sec in enumerate(robot.sections):
        row = A[3 * k + 2]
        used = np.flatnonzero(row != 0.0)
        st, (s_min, s_max) = sec.stiffness, sec.length
        if used.size and np.all(row[used] > 0.0):
            total = weight + st.axial * (st.rest_length - s_min)
        elif used.size and np.all(row[used] < 0.0):
            total = weight + st.axial * (s_max - st.rest_length)
        else:
            continue
        if total < 0.0:
            continue  # no configuration inside the limits: leave it to the limits
        out[used] = np.minimum(out[used], total / np.abs(row[used]))
    return out


class EffortMap:
    """Normalised efforts ``u`` ``(nx,)`` in ``[0, 1]`` <-> efforts ``x`` <-> configurations.

    ``x = lower + u (upper - lower)`` in :func:`kinematics.statics.effort_layout` order,
    ``upper`` the effort's own bound cut to :func:`axial_bounds` (no valid state is lost);
    :meth:`configurations` is forward statics, batched. Built once per process (the
    gravity case builds a CasADi function of ``b(q)`` and its Jacobian).
    """

    def __init__(self, scene: Scene, statics: Statics | None = None) -> None:
        robot = scene.robot
        self.robot = robot
        self.statics = statics or Statics(robot, scene.gravity, scene.payload_mass)
        lay = self.statics.layout
        self.lower = np.asarray(lay.lower, float)
        self.upper = np.minimum(np.asarray(lay.upper, float), axial_bounds(scene, self.statics))
        if not (np.all(np.isfinite(self.lower)) and np.all(np.isfinite(self.upper))):
            raise ValueError("the peer needs finite bounds on every effort")
        self.width = np.where(self.upper > self.lower, self.upper - self.lower, 1.0)
        self.dim = self.lower.size
        self.A = self.statics.A
        self.gravity = self.statics.gravity
        n = robot.n_sections
        self._stiff = np.array([(s.stiffness.bending, s.stiffness.axial, s.stiffness.rest_length)
                                for s in robot.sections], float)
        self._bj: ca.Function | None = None
        if self.gravity is not None:
            q = ca.SX.sym("q", n, 3)
            b = statics_rhs(robot, q, self.gravity, self.statics.payload_mass)
            self._bj = ca.Function("peer_statics", [ca.vec(q)], [b, ca.jacobian(b, ca.vec(q))])
        self._mapped: dict[int, ca.Function] = {}

    def efforts(self, u: np.ndarray) -> np.ndarray:
        """Efforts ``(..., nx)`` of normalised ``u`` ``(..., nx)``."""
        return self.lower + np.asarray(u, float) * self.width

    def normalised(self, x: np.ndarray) -> np.ndarray:
        """Normalised ``u`` ``(..., nx)`` of efforts ``x`` ``(..., nx)``."""
        return (np.asarray(x, float) - self.lower) / self.width

    def configurations(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Forward statics of every row of ``u`` ``(N, nx)``: ``(q (N, n_sections, 3),
        held (N,) bool)``; ``held`` is False where Newton (gravity) did not converge (then
        ``q`` is its last iterate, NaN where not finite)."""
        x = self.efforts(np.atleast_2d(np.asarray(u, float)))
        ax = x @ self.A.T  # (N, 3n)
        N, n = x.shape[0], self.robot.n_sections
        ax3 = ax.reshape(N, n, 3)
        st = self._stiff
        q0 = np.stack([st[:, 2] - ax3[..., 2] / st[:, 1], ax3[..., 0] / st[:, 0],
                       ax3[..., 1] / st[:, 0]], axis=-1)
        if self._bj is None or N == 0:
            return q0, np.ones(N, bool)
        return self._newton(ax, q0)

    def _newton(self, ax: np.ndarray, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Damped Newton on ``b(q) = A x`` from ``q0`` ``(N, n, 3)``, all states at once."""
        N, n = q0.shape[0], q0.shape[1]
        fn = self._mapped.get(N)
        if fn is None:
            fn = self._mapped[N] = self._bj.map(N)
            if len(self._mapped) > 64:
                self._mapped.pop(next(iter(self._mapped)))
        # CasADi's vec(q) is column-major: (s_1..s_n, kx_1..kx_n, ky_1..ky_n)
        z = q0.transpose(0, 2, 1).reshape(N, 3 * n)
        tol = NEWTON_TOLERANCE * (1.0 + np.abs(ax).max(axis=1))

        def residual(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            b, J = fn(z.T)
            b = np.asarray(b).T
            J = np.asarray(J).reshape(3 * n, N, 3 * n).transpose(1, 0, 2)
            return b - ax, J

        r, J = residual(z)
        norm = np.linalg.norm(r, axis=1)
        done = norm <= tol
        for _ in range(NEWTON_ITERATIONS):
            if done.all():
                break
            live = ~done
            try:
                step = np.linalg.solve(J[live], -r[live][..., None])[..., 0]
            except np.linalg.LinAlgError:
                break
            alpha = np.ones(int(live.sum()))
            z_live = z[live]
            for _ in range(6):  # backtracking, per state
                trial = z.copy()
                trial[live] = z_live + alpha[:, None] * step
                r_t, J_t = residual(trial)
                better = np.linalg.norm(r_t[live], axis=1) < norm[live] * (1 - 1e-4 * alpha)
                better &= np.all(np.isfinite(r_t[live]), axis=1)
                if better.all():
                    break
                alpha = np.where(better, alpha, alpha / 2)
            idx = np.flatnonzero(live)
            z[idx] = np.where(better[:, None], trial[idx], z[idx])
            r[idx], J[idx] = np.where(better[:, None], r_t[idx], r[idx]), np.where(
                better[:, None, None], J_t[idx], J[idx])
            norm = np.linalg.norm(r, axis=1)
            done = norm <= tol
            stuck = np.zeros(N, bool)
            stuck[idx] = ~better
            if np.all(done | stuck):
                break
        q = z.reshape(N, 3, n).transpose(0, 2, 1)
        held = done & np.all(np.isfinite(q), axis=(1, 2)) & np.all(q[..., 0] > 0.0, axis=1)
        return np.where(np.isfinite(q), q, np.nan), held


@dataclass
class PeerChecker:
    """State and motion validity of the peer (module docstring), on normalised efforts.

    Args:
        scene: a reach-goal scene (wrap goals are refused: ValueError).
        clearance: [m] the scene's ``planner.clearance`` when None; states keep
            ``VerifyOptions().required(clearance)``.
    """

    scene: Scene
    clearance: float | None = None
    statics: Statics | None = None
    map: EffortMap = field(init=False, repr=False)
    required: float = field(init=False)
    spacing: float = field(init=False)
    states: int = field(init=False, default=0)
    motions: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        if isinstance(self.scene.goal, WrapGoal):
            raise ValueError("the OMPL peer plans reach goals only")
        c = self.scene.planner.clearance if self.clearance is None else float(self.clearance)
        self.clearance = c
        self.required = VerifyOptions().required(c)
        self.spacing = c if c > 0.0 else 5e-3  # verify's sample spacing
        self.map = EffortMap(self.scene, self.statics)
        self.world = Worlds.of(self.scene).main
        self._boxes = ObstacleBoxes.of(self.world.shapes)
        self._arm = ArmObjects()
        self._known: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    # ---- states ----
    def check(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(valid (N,), q (N, n, 3), distances (N, n))`` of the states ``u`` ``(N, nx)``:
        per section the capsule distance [m] to the nearest obstacle (inf without
        obstacles; a lower bound at least ``required`` where that decided validity; -inf
        where not measured: unheld or outside a limit)."""
        u = np.atleast_2d(np.asarray(u, float))
        N, n = u.shape[0], self.scene.robot.n_sections
        self.states += N
        inside = np.all((u >= 0.0) & (u <= 1.0), axis=1)
        q, held = self.map.configurations(np.clip(u, 0.0, 1.0))
        ok = inside & held
        dist = np.full((N, n), -math.inf)
        if ok.any():
            outer, inner, lengths = self.scene.robot.limit_excess(
                np.where(ok[:, None, None], q, self.scene.start[None]))
            ok &= (np.all(outer <= 0.0, axis=1) & np.all(inner <= 0.0, axis=1)
                   & np.all(lengths <= 0.0, axis=1))
        idx = np.flatnonzero(ok)
        if idx.size:
            dist[idx] = self._distances(q[idx])
            ok[idx] = np.all(dist[idx] >= self.required, axis=1)
        return ok, q, dist

    def reasons(self, u: np.ndarray) -> list[str]:
        """Why the state ``u`` ``(nx,)`` is invalid (empty when valid)."""
        u = np.asarray(u, float)
        if np.any((u < 0.0) | (u > 1.0)):
            return ["efforts outside their bounds"]
        q, held = self.map.configurations(u[None])
        if not held[0]:
            return ["forward statics found no equilibrium"]
        problems = self.scene.robot.limit_violations(q[0], tol=0.0)
        if problems:
            return problems
        d = self._distances(q)[0]
        if np.any(d < self.required):
            return [f"section {int(np.argmin(d)) + 1} is {d.min():.4g} m from an obstacle, "
                    f"below {self.required:.4g} m"]
        return []

    def _distances(self, qs: np.ndarray) -> np.ndarray:
        """``(M, n)``: each section's capsule distance [m] to the world for the
        configurations ``qs`` ``(M, n, 3)``, in one batch: the NumPy broad phase bounds
        every (capsule, obstacle) pair from below; a section whose bound is at least
        ``required + spacing`` (clear, and every piece of verify's spacing from it proven
        whatever its other end, if that end is clear) keeps the bound, the others get FCL's
        distance in one :meth:`~planner.geometry.world.CollisionWorld.section_clearances`
        query (exact where its lower bound is below ``required``)."""
        M, n = qs.shape[0], qs.shape[1]
        out = np.full((M, n), math.inf)
        if not len(self.world) or M == 0:
            return out
        chains = [arm_capsules(self.scene.robot, q) for q in qs]
        group = np.concatenate([c.sections + n * m for m, c in enumerate(chains)])
        caps = ArmCapsules.from_segments(
            np.concatenate([c.starts for c in chains]), np.concatenate([c.ends for c in chains]),
            np.concatenate([c.radii for c in chains]), group)
        lower = np.full(M * n, math.inf)
        np.minimum.at(lower, group, self._boxes.bounds(caps).min(axis=1))
        out.ravel()[:] = lower
        near = np.flatnonzero(lower < self.required + self.spacing)
        if near.size:  # overlaps first: their depth (costly) is not needed
            pick = np.isin(group, near)
            sub = ArmCapsules.from_segments(caps.starts[pick], caps.ends[pick],
                                            caps.radii[pick], group[pick])
            hit = {int(sub.sections[o.capsule]) for o in
                   self.world.capsule_collisions(sub).overlaps}
            if hit:
                out.ravel()[list(hit)] = -math.inf
                near = near[~np.isin(near, list(hit))]
        if near.size:
            pick = np.isin(group, near)
            sub = ArmCapsules.from_segments(caps.starts[pick], caps.ends[pick],
                                            caps.radii[pick], np.searchsorted(near, group[pick]))
            found = self.world.section_clearances(sub, range(near.size), arm=self._arm)
            out.ravel()[near] = [c.lower if c.lower >= self.required else c.exact().distance
                                 for c in found]
        return out

    # ---- motions ----
    def motion(self, u_a: np.ndarray, u_b: np.ndarray, q_a: np.ndarray | None = None,
               d_a: np.ndarray | None = None) -> tuple[bool, np.ndarray]:
        """Whether the straight motion in efforts from ``u_a`` to ``u_b`` ``(nx,)`` is
        valid at verify's resolution (module docstring), and the configurations ``(m, n,
        3)`` of its checked states after ``u_a`` (the last one ``u_b``'s). ``q_a``, ``d_a``:
        ``u_a``'s configuration and section distances when known (``u_a`` is assumed
        valid, as OMPL does)."""
        self.motions += 1
        u_a, u_b = np.asarray(u_a, float), np.asarray(u_b, float)
        robot = self.scene.robot
        if q_a is None or d_a is None:
            q_a, d_a = self._state(u_a)
        q_b, d_b = self._state(u_b)
        if not np.all(d_b >= self.required):
            return False, q_b[None]
        # pieces of at most `spacing` (verify's grid then holds only the pieces' ends)
        t = np.array([0.0, 1.0])
        qs, ds = np.stack([q_a, q_b]), np.stack([d_a, d_b])
        okay = np.ones(2, bool)
        for _ in range(64):
            bound = displacement_bound(robot, qs[:-1], qs[1:])
            long = np.flatnonzero(~(bound <= self.spacing))
            if not long.size:
                break
            cuts = np.ceil(np.where(np.isfinite(bound[long]), bound[long], 2 * self.spacing)
                           / self.spacing).astype(int)
            new_t = np.concatenate([t[i] + (t[i + 1] - t[i]) * np.arange(1, c) / c
                                    for i, c in zip(long, cuts, strict=True)])
            t, qs, ds, okay = self._insert(u_a, u_b, t, qs, ds, okay, new_t)
            if not okay.all():
                return False, qs[1:]
        else:
            return False, qs[1:]
        # the clearance proof of every piece, bisecting the unproven ones
        for round_ in range(BISECTIONS + 1):
            bounds = section_displacement_bounds(robot, qs[:-1], qs[1:])  # (m, n)
            proven = np.all((ds[:-1] + ds[1:] - bounds) / 2.0 >= self.required, axis=1)
            if proven.all():
                return True, qs[1:]
            if round_ == BISECTIONS:
                return False, qs[1:]
            bad = np.flatnonzero(~proven)
            t, qs, ds, okay = self._insert(u_a, u_b, t, qs, ds, okay,
                                           (t[bad] + t[bad + 1]) / 2.0)
            if not okay.all():
                return False, qs[1:]
        return False, qs[1:]

    def _state(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(q (n, 3), distances (n,))`` of the state ``u`` (:meth:`check`; -inf distances
        when invalid), remembered for the last :data:`REMEMBERED` states asked."""
        key = u.tobytes()
        found = self._known.get(key)
        if found is None:
            ok, q, d = self.check(u[None])
            found = self._known[key] = (q[0], d[0] if ok[0] else np.full_like(d[0], -math.inf))
            if len(self._known) > REMEMBERED:
                self._known.pop(next(iter(self._known)))
        return found

    def _insert(self, u_a: np.ndarray, u_b: np.ndarray, t: np.ndarray, qs: np.ndarray,
                ds: np.ndarray, okay: np.ndarray, new_t: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The states at fractions ``new_t`` checked (one batch) and merged in order."""
        ok, q, d = self.check(u_a[None] + new_t[:, None] * (u_b - u_a)[None])
        t = np.concatenate([t, new_t])
        order = np.argsort(t, kind="stable")
        return (t[order], np.concatenate([qs, q])[order], np.concatenate([ds, d])[order],
                np.concatenate([okay, ok])[order])

    def path(self, u: np.ndarray) -> np.ndarray:
        """The configuration path ``(K, n, 3)`` of the effort path ``u`` ``(m, nx)``: its
        first state's configuration, then every checked state of each edge (the same
        states :meth:`motion` checked while planning)."""
        u = np.asarray(u, float)
        _ok, q, _d = self.check(u[:1])
        out = [q]
        for a, b in itertools.pairwise(u):
            valid, qs = self.motion(a, b)
            if not valid:
                raise RuntimeError("an edge of the simplified path fails the motion check")
            out.append(qs)
        return np.concatenate(out)


@dataclass(frozen=True)
class PeerResult:
    """One peer solve: the configuration ``path`` ``(K, n, 3)`` [m, 1/m] or None, OMPL's
    ``status``, the simplified path's ``vertices``, the seconds of ``solve_time``,
    ``simplify_time``, ``total_time``, and the ``states`` and ``motions`` checked."""

    path: np.ndarray | None
    status: str
    vertices: int = 0
    solve_time: float = math.nan
    simplify_time: float = math.nan
    total_time: float = math.nan
    states: int = 0
    motions: int = 0
    extra: dict[str, Any] = field(default_factory=dict)


def goal_state(checker: PeerChecker, q_goal: np.ndarray) -> tuple[np.ndarray | None, str]:
    """The normalised efforts ``(nx,)`` of ``q_goal`` (least force), or None with why:
    not held, or their shape not ``q_goal`` within :data:`GOAL_TOLERANCE`."""
    res = checker.map.statics.min_efforts(q_goal)
    if not res.feasible:
        return None, "the goal configuration is not held: " + res.message
    u = np.clip(checker.map.normalised(res.efforts), 0.0, 1.0)
    q, held = checker.map.configurations(u[None])
    gap = float(displacement_bound(checker.scene.robot, q[0], q_goal)) if held[0] else math.inf
    if not gap <= GOAL_TOLERANCE:
        return None, (f"the goal's efforts hold a shape {gap:.3g} m (displacement bound) "
                      f"from the goal configuration")
    return u, ""
