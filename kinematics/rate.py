"""Resolved-rate control: configuration and cable rates for a desired tip velocity.

One step solves the damped least-squares problem

    min_dq  |W (J dq - v dt)|^2 + lambda^2 |D^-1 dq|^2
    s.t.    material limits, actuator length limits and (with stiffness) statics,
            all linearised at q and imposed on q + dq,

as a small convex QP (CasADi ``conic`` with HiGHS). ``D`` normalises each coordinate by
its range (``s`` by the section's length range, ``kx, ky`` by the largest curvature
``2 / d``), so the damping treats metres and curvature alike. The damping grows near
singularities: ``lambda^2 = lambda_0^2 + lambda_s^2 (1 - (sigma_min / eps)^2)`` when the
smallest singular value ``sigma_min`` of ``J D`` falls below ``eps`` (Nakamura & Hanafusa).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from kinematics.functions import RobotFunctions
from kinematics.robot import Robot
from kinematics.statics import effort_layout, statics_matrix, statics_rhs

#: Support directions bounding ``|kappa|`` of a nearly straight section.
POLYGON = 16
#: ``kappa d / 2`` above which a section counts as bent for the material rows.
KAPPA_SWITCH = 1e-4
#: Smallest step length [m] used to normalise the QP (a zero request still solves).
STEP_SCALE_MIN = 1e-6


class RateStatus(enum.Enum):
    """Outcome of a resolved-rate step."""

    OK = "step found inside every limit"
    INFEASIBLE = "no step keeps every limit (the current configuration may violate one)"


@dataclass(frozen=True)
class RateStep:
    """One resolved-rate step over ``dt`` [s].

    ``q_rate`` ``(n_sections, 3)`` [m/s, 1/(m s)]; ``length_rate`` ``(n_actuators,)`` [m/s];
    ``achieved`` ``(6,)`` or ``(3,)`` tip velocity the step gives (linearised);
    ``efforts`` ``(nx,)`` that hold ``q + q_rate dt`` (empty without statics).
    """

    status: RateStatus
    q_rate: np.ndarray = field(repr=False)
    length_rate: np.ndarray = field(repr=False)
    achieved: np.ndarray = field(repr=False)
    efforts: np.ndarray = field(repr=False)


class ResolvedRate:
    """Resolved-rate stepper for ``robot``: build once, call :meth:`step` every cycle.

    Args:
        robot: the robot. gravity, payload_mass: load case for statics (see
            :mod:`kinematics.statics`); statics constraints are used when every section has
            stiffness. damping: ``lambda_0``. singular_damping: ``lambda_s``.
            singular_threshold: ``eps``.
    """

    def __init__(self, robot: Robot, gravity: Any = None, payload_mass: float = 0.0,
                 damping: float = 1e-3, singular_damping: float = 0.05,
                 singular_threshold: float = 0.02):
        self.robot = robot
        self.functions = RobotFunctions(robot)
        self.damping = damping
        self.singular_damping = singular_damping
        self.singular_threshold = singular_threshold
        n = robot.n_sections
        q = ca.SX.sym("q", n, 3)
        x = ca.vec(q.T)
        self.with_statics = all(sec.stiffness is not None for sec in robot.sections)
        if self.with_statics:
            b = statics_rhs(robot, q, gravity, payload_mass)
            self._rhs = ca.Function("statics_rhs", [q], [b, ca.jacobian(b, x)])
            self._A = statics_matrix(robot)
            self._layout = effort_layout(robot)
        scale = []
        for sec in robot.sections:
            scale += [sec.length[1] - sec.length[0], 2.0 / sec.diameter, 2.0 / sec.diameter]
        self._D = np.array(scale)
        self._qp: dict[tuple[int, int], ca.Function] = {}

    def _material_rows(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Linear rows ``dg dq <= -g`` for eqs. (2)-(3) at ``q + dq``.

        The fibre limits ``s (1 +- |k| d/2)`` have a kink at straight, where a smooth
        (squared) form has zero gradient and would let a straight section at its length
        limit bend freely. A bent section (``|k| >= kappa_switch``) uses the exact first-order
        row (``|k + dk| ~ |k| + k_hat . dk``); a nearly straight one bounds ``|k + dk|`` by
        :data:`POLYGON` support rows ``(k + dk) . e_i / cos(pi/N)``, conservative by
        ``1/cos(pi/N)`` on a term that is itself tiny there. ``s |k|`` is linearised in
        ``ds``.
        """
        rows, rhs = [], []
        n3 = 3 * self.robot.n_sections
        angles = 2 * np.pi * np.arange(POLYGON) / POLYGON
        polygon = np.stack([np.cos(angles), np.sin(angles)], axis=-1) / np.cos(np.pi / POLYGON)
        for k, sec in enumerate(self.robot.sections):
            s, kx, ky = q[k]
            kappa = np.hypot(kx, ky)
            half_d = sec.diameter / 2
            s_min, s_max = sec.length
            bent = kappa * half_d >= KAPPA_SWITCH
            dirs = [np.array([kx, ky]) / kappa] if bent else polygon
            for sign, bound in ((1.0, s_max), (-1.0, s_min)):
                # sign * [s + ds + sign * half_d * (s |k_new| + |k| ds)] <= sign * bound
                for e in dirs:
                    row = np.zeros(n3)
                    row[3 * k] = sign + half_d * kappa
                    row[3 * k + 1:3 * k + 3] = half_d * s * e
                    rows.append(row)
                    rhs.append(sign * bound - sign * s - half_d * s * (kx * e[0] + ky * e[1]))
        return -np.array(rhs), np.array(rows)

    def _solver(self, a_shape: tuple[int, int]) -> ca.Function:
        # Dense patterns, one solver per row count (bent and straight sections contribute
        # different numbers of material rows), each built once.
        if a_shape not in self._qp:
            nz = a_shape[1]
            self._qp[a_shape] = ca.conic(
                "rate_qp", "highs",
                {"h": ca.Sparsity.dense(nz, nz), "a": ca.Sparsity.dense(*a_shape)},
                {"error_on_fail": False, "highs": {"output_flag": False}})
        return self._qp[a_shape]

    def step(self, q: Any, tip_velocity: Any, dt: float) -> RateStep:
        """Rates that best achieve ``tip_velocity`` over ``dt`` [s] inside every limit.

        Args:
            q: ``(n_sections, 3)`` current configuration (inside the limits).
            tip_velocity: ``(6,)`` ``[v (m/s); omega (rad/s)]`` world frame, or ``(3,)``
                linear velocity only.
            dt: step duration [s] over which the limits are imposed.
        """
        q = np.asarray(q, dtype=float)
        self.robot.check_config(q)
        v = np.asarray(tip_velocity, dtype=float).ravel()
        if v.size not in (3, 6):
            raise ValueError(f"tip_velocity has 3 or 6 entries, got {v.size}")
        J = np.asarray(self.functions.jacobian(q))[: v.size]
        dl = np.asarray(self.functions.length_jacobian(q))
        l0 = np.asarray(self.functions.lengths(q)).ravel()
        nq = J.shape[1]
        JD = J * self._D
        sigma_min = np.linalg.svd(JD, compute_uv=False).min()
        lam2 = self.damping**2
        if sigma_min < self.singular_threshold:
            lam2 += self.singular_damping**2 * (1 - (sigma_min / self.singular_threshold) ** 2)
        # Decision z = (dq / (D sigma), efforts / xs): O(1) entries and an O(1) cost, which
        # HiGHS needs (its tolerances are absolute; an unscaled cost ~|v dt|^2 stops early).
        sigma = max(float(np.linalg.norm(v)) * dt, STEP_SCALE_MIN)
        Dq = self._D * sigma
        nx = self._A.shape[1] if self.with_statics else 0
        H = np.zeros((nq + nx, nq + nx))
        H[:nq, :nq] = 2 * (JD.T @ JD + lam2 * np.eye(nq))
        grad = np.zeros(nq + nx)
        grad[:nq] = -2 * JD.T @ (v * dt / sigma)
        rows, lo, hi = [], [], []
        g, dg = self._material_rows(q)
        rows.append(np.hstack([dg * self._D, np.zeros((dg.shape[0], nx))]))
        lo.append(np.full(dg.shape[0], -np.inf))
        hi.append(-g.ravel() / sigma)
        l_lo, l_hi = self.robot.actuator_length_bounds()
        rows.append(np.hstack([dl * self._D, np.zeros((dl.shape[0], nx))]))
        lo.append((l_lo - l0) / sigma)
        hi.append((l_hi - l0) / sigma)
        lbx = np.full(nq + nx, -np.inf)
        ubx = np.full(nq + nx, np.inf)
        xs = np.ones(0)
        if self.with_statics:
            b, db = (np.asarray(a) for a in self._rhs(q))
            width = self._layout.upper - self._layout.lower
            xs = np.where(np.isfinite(width) & (width > 0), width, 1.0)
            rows.append(np.hstack([-db * Dq, self._A * xs]))
            lo.append(b.ravel())
            hi.append(b.ravel())
            lbx[nq:] = self._layout.lower / xs
            ubx[nq:] = self._layout.upper / xs
        A = np.vstack(rows)
        solver = self._solver(A.shape)
        sol = solver(h=H, g=grad, a=A, lba=np.concatenate(lo), uba=np.concatenate(hi),
                     lbx=lbx, ubx=ubx)
        ok = solver.stats()["success"]
        z = np.asarray(sol["x"]).ravel()
        dq = z[:nq] * Dq
        efforts = z[nq:] * xs
        status = RateStatus.OK if ok else RateStatus.INFEASIBLE
        return RateStep(status, (dq / dt).reshape(q.shape), dl @ dq / dt, J @ dq / dt, efforts)
