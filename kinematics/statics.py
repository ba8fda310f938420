"""Statics of cable- and chamber-driven sections: which efforts hold a shape.

Model (conventions doc, "Statics: cables only pull"): straight routing, frictionless
guides, a linear elastic backbone. Unknowns ``x`` are the actuator efforts in actuator
order -- cable tensions [N] (``>= 0``: cables only pull) and, for chamber-driven sections,
chamber pressures [Pa] (chambers only push, with force ``p * area``) -- followed by the
central-chamber pressure [Pa] of every section that has one. For each section ``k``, in its
own (torsion-free) frame at the section's middle, three equations hold:

- bending: ``EI_k (kx_k, ky_k) = sum_j r_j tau_j e_j - sum_i r_i a_i p_i e_i + m_ext,k``
  over cables ``j`` that end in section ``k`` or beyond and chambers ``i`` of section ``k``,
  ``e = (cos psi, sin psi)``;
- axial: ``sum_j tau_j - sum_i a_i p_i - A_k P_k = F_ext,k . t_k - k_k (s_k - s0_k)``.

Both are linear in ``x``: ``A x = b(q)`` with a constant ``A`` (3 rows per section) and
``b(q)`` from the shape. External loads (when a gravity vector is given): each section's
mass is lumped into :data:`MASS_POINTS` equal point masses at arc fractions
``(j + 1/2)/MASS_POINTS``, the payload sits at the tip; ``F_ext,k`` and ``M_ext,k`` are the
total weight and its moment about the middle of section ``k`` of every load distal to that
point, and ``m_ext = (M_y, -M_x)`` in the local frame. Evaluating the (in reality varying)
load moment at the middle is the constant-curvature approximation of a distributed load.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from kinematics import backend as bk
from kinematics.arc import arc_transform_xy
from kinematics.chain import section_frames, section_params
from kinematics.description import ActuationKind, RobotDescription

#: Point masses per section used to model its distributed mass.
MASS_POINTS = 4


@dataclass(frozen=True)
class EffortLayout:
    """The unknowns ``x`` of the statics: names, units and bounds ``(nx,)``."""

    names: tuple[str, ...]
    units: tuple[str, ...]
    lower: np.ndarray = field(repr=False)
    upper: np.ndarray = field(repr=False)
    #: Force per unit of each unknown [N per N or N per Pa]: 1 for tensions, area otherwise.
    force_per_unit: np.ndarray = field(repr=False)
    n_actuators: int = 0
    central_sections: tuple[int, ...] = ()

    def min_tension(self, efforts: np.ndarray) -> float:
        """Smallest cable tension [N] in ``efforts`` ``(N, n_efforts)`` (rows of NaN, for
        configurations nothing holds, ignored); NaN without cables or a held row."""
        cables = [j for j, u in enumerate(self.units) if u == "N"]
        values = np.asarray(efforts, float)[:, cables]
        return float(np.nanmin(values)) if np.isfinite(values).any() else float("nan")


def effort_layout(robot: RobotDescription) -> EffortLayout:
    """Unknowns of ``A x = b``: the actuators, then the central chambers."""
    names, units, lo, hi, fpu = [], [], [], [], []
    for name, k in zip(robot.actuator_names(), _actuator_section(robot), strict=True):
        a = robot.sections[k].actuation
        names.append(name)
        if a.kind is ActuationKind.CABLES:
            units.append("N")
            lo.append(a.tension[0])
            hi.append(a.tension[1])
            fpu.append(1.0)
        else:
            units.append("Pa")
            lo.append(a.pressure[0])
            hi.append(a.pressure[1])
            fpu.append(a.area)
    central = tuple(k for k, sec in enumerate(robot.sections) if sec.chamber is not None)
    for k in central:
        ch = robot.sections[k].chamber
        names.append(f"section {k + 1} central chamber")
        units.append("Pa")
        lo.append(ch.pressure[0])
        hi.append(ch.pressure[1])
        fpu.append(ch.area)
    return EffortLayout(tuple(names), tuple(units), np.array(lo, float), np.array(hi, float),
                        np.array(fpu, float), robot.n_actuators, central)


def _actuator_section(robot: RobotDescription) -> list[int]:
    return [k for k, sec in enumerate(robot.sections) for _ in range(sec.actuation.count)]


def statics_matrix(robot: RobotDescription) -> np.ndarray:
    """The constant ``A`` of ``A x = b(q)``: ``(3 n_sections, nx)``, rows per section
    ``(moment x, moment y, axial)``."""
    layout = effort_layout(robot)
    n = robot.n_sections
    A = np.zeros((3 * n, len(layout.names)))
    owner = _actuator_section(robot)
    for j, route in enumerate(robot.routes):
        e = np.array([np.cos(route.psi), np.sin(route.psi)])
        if robot.sections[owner[j]].actuation.kind is ActuationKind.CABLES:
            for k in range(route.first, route.last + 1):
                A[3 * k:3 * k + 2, j] = route.offset * e
                A[3 * k + 2, j] = 1.0
        else:
            k, area = owner[j], robot.sections[owner[j]].actuation.area
            A[3 * k:3 * k + 2, j] = -route.offset * area * e
            A[3 * k + 2, j] = -area
    for col, k in enumerate(layout.central_sections, start=robot.n_actuators):
        A[3 * k + 2, col] = -robot.sections[k].chamber.area
    return A


def _require_stiffness(robot: RobotDescription) -> None:
    missing = [k + 1 for k, sec in enumerate(robot.sections) if sec.stiffness is None]
    if missing:
        raise ValueError(f"statics need stiffness for every section; missing in section(s) "
                         f"{', '.join(map(str, missing))}")


def statics_rhs(
    robot: RobotDescription, q: Any, gravity: Any = None, payload_mass: float = 0.0
) -> Any:
    """``b(q)`` of ``A x = b(q)``: ``(3 n_sections,)`` NumPy or a CasADi column.

    Args:
        robot: with stiffness on every section.
        q: one configuration, ``(n_sections, 3)`` NumPy or ``n x 3`` CasADi.
        gravity: ``(3,)`` [m/s^2] in the world frame, or None for no external loads.
        payload_mass: [kg] at the tip (used only with gravity).
    """
    _require_stiffness(robot)
    frames = section_frames(q, robot.T_world_base)
    loads = _point_loads(robot, q, frames, gravity, payload_mass)
    rows = []
    for k, sec in enumerate(robot.sections):
        s, kx, ky = section_params(q, k)
        st = sec.stiffness
        m_x, m_y, f_t = 0.0, 0.0, 0.0
        if loads:
            T_mid = bk.matmul(frames[k], arc_transform_xy(0.5 * s, kx, ky))
            R_mid, c_mid = T_mid[:3, :3], T_mid[:3, 3]
            force = (bk.casadi_module().DM.zeros(3, 1) if bk.is_symbolic(q)
                     else np.zeros(3))
            moment = 0.0 * force
            for (sec_idx, frac), point, weight in loads:
                if sec_idx > k or (sec_idx == k and frac > 0.5):
                    force = force + weight
                    moment = moment + _cross(point - c_mid, weight)
            local_m = bk.matmul(R_mid.T, moment)
            local_f = bk.matmul(R_mid.T, force)
            m_x, m_y, f_t = local_m[0], local_m[1], local_f[2]
        # A x = EI kappa - m_ext, with m_ext = (M_y, -M_x).
        rows += [st.bending * kx - m_y, st.bending * ky + m_x,
                 f_t - st.axial * (s - st.rest_length)]
    return bk.vector(rows)


def _cross(a: Any, b: Any) -> Any:
    return bk.casadi_module().cross(a, b) if bk.is_symbolic(a, b) else np.cross(a, b)


def _point_loads(robot: RobotDescription, q: Any, frames: list[Any], gravity: Any,
                 payload_mass: float) -> list[tuple[tuple[int, float], Any, Any]]:
    """``[((section, arc fraction), world point (3,), weight force (3,) [N]), ...]``."""
    if gravity is None:
        return []
    g = np.asarray(gravity, dtype=float).reshape(3)
    loads = []
    for k, sec in enumerate(robot.sections):
        if sec.mass <= 0.0:
            continue
        s, kx, ky = section_params(q, k)
        for j in range(MASS_POINTS):
            frac = (j + 0.5) / MASS_POINTS
            T = bk.matmul(frames[k], arc_transform_xy(frac * s, kx, ky))
            loads.append(((k, frac), T[:3, 3], g * (sec.mass / MASS_POINTS)))
    if payload_mass > 0.0:
        loads.append(((robot.n_sections - 1, 1.0), frames[-1][:3, 3], g * payload_mass))
    return loads


class StaticsStatus(enum.Enum):
    """Outcome of a statics query, with a human message."""

    FEASIBLE = "the shape is held with every effort inside its range"
    INFEASIBLE = "no efforts inside their ranges hold this shape"


@dataclass(frozen=True)
class StaticsResult:
    """Efforts that hold a shape.

    ``efforts``: ``(nx,)`` in :func:`effort_layout` order (tensions [N], chamber pressures
    [Pa], central-chamber pressures [Pa]); ``tensions`` is its first ``n_actuators``
    entries. When infeasible, ``efforts`` is the closest solution (least total bound
    violation) and ``violations`` names each actuator out of range and by how much.
    """

    status: StaticsStatus
    efforts: np.ndarray = field(repr=False)
    tensions: np.ndarray = field(repr=False)
    central_pressures: np.ndarray = field(repr=False)
    violations: tuple[str, ...] = ()

    @property
    def feasible(self) -> bool:
        return self.status is StaticsStatus.FEASIBLE

    @property
    def message(self) -> str:
        if self.feasible:
            return self.status.value
        return f"{self.status.value}: " + "; ".join(self.violations)


#: Configurations per LP in :meth:`Statics.batch` when the efforts are not unique.
BLOCK = 32
#: Fewer configurations than this (a last, partial block) get an LP each: the padded block
#: LP costs the same whatever its use, several times one configuration's LP.
BLOCK_MIN = 4


@dataclass(frozen=True)
class _NullBlock:
    """One block of ``A``'s null space: the direction ``null`` ``(nx,)`` (nonzero only on
    ``support``, its largest entry 1 and its first nonzero entry positive) and the change
    of total force along it, ``slope`` (0 when the force does not change)."""

    support: np.ndarray
    null: np.ndarray
    slope: float


@dataclass(frozen=True)
class _ClosedForm:
    """Every solution of ``A x = b``: ``x = pinv b + sum_k t_k null_k`` over the blocks,
    for a full-row-rank, well-conditioned ``A`` whose null space splits into blocks of one
    dimension on disjoint efforts. The efforts in no block (``fixed``) are then the same
    in every solution, and each ``t_k`` is free within the bounds of its block's efforts
    alone."""

    pinv: np.ndarray  # (nx, 3 n_sections)
    norm: float  # row-sum norm of pinv: how far x moves per unit change of b
    blocks: tuple[_NullBlock, ...]
    fixed: np.ndarray  # (nx,) bool

    @classmethod
    def of(cls, A: np.ndarray, force: np.ndarray) -> _ClosedForm | None:
        """The closed form of ``A`` ``(m, nx)`` with the force per unit of each effort
        ``force`` ``(nx,)``, or None where it does not apply. The efforts are grouped by
        the sections they act on (rows of three per section); a group's own null space,
        where it has one dimension, is a block, and the blocks must span ``A``'s."""
        m, nx = A.shape
        sv = np.linalg.svd(A, compute_uv=False)
        if m > nx or sv.min() <= 1e-10 * sv.max():
            return None
        pinv = np.linalg.pinv(A)
        groups: dict[bytes, list[int]] = {}
        acts = np.any(A.reshape(m // 3, 3, nx) != 0.0, axis=1)  # (sections, nx)
        for j in range(nx):
            groups.setdefault(acts[:, j].tobytes(), []).append(j)
        blocks = []
        for cols in groups.values():
            _, s_g, vt = np.linalg.svd(A[:, cols])
            rank = int(np.sum(s_g > 1e-10 * sv.max()))
            if len(cols) - rank > 1:
                return None
            if len(cols) - rank == 1:
                null = np.zeros(nx)
                null[cols] = vt[-1]
                null[np.abs(null) < 1e-12 * np.abs(null).max()] = 0.0
                support = np.flatnonzero(null)
                null /= np.sign(null[support[0]]) * np.abs(null).max()
                slope = float(force @ null)
                blocks.append(_NullBlock(support, null,
                                         0.0 if abs(slope) <= 1e-12 * np.abs(force).max()
                                         else slope))
        if len(blocks) != nx - m:
            return None
        fixed = np.ones(nx, bool)
        for block in blocks:
            fixed[block.support] = False
        return cls(pinv, float(np.abs(pinv).sum(axis=1).max()), tuple(blocks), fixed)

    def solve(self, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, band: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x (N, nx), held (N,), not held (N,))`` for the right-hand sides ``b``
        ``(m, N)``, bounds ``lo``, ``hi`` ``(nx,)`` and the guard band ``band``
        ``(N, nx)``: held where a solution keeps ``band`` inside every bound, not held
        where none comes within ``band`` of them; ``x`` the solution of least force
        within the bounds (where the force ties along a block, the least sum of squares
        there) when held, ``pinv b`` shifted into each block's interval where it is not empty."""
        x0 = (self.pinv @ b).T
        x = x0.copy()
        f = self.fixed
        inside = np.all((x0[:, f] >= lo[f] + band[:, f]) & (x0[:, f] <= hi[f] - band[:, f]),
                        axis=1)
        outside = np.any((x0[:, f] < lo[f] - band[:, f]) | (x0[:, f] > hi[f] + band[:, f]),
                         axis=1)
        for block in self.blocks:
            sup = block.support
            n, xs, bs = block.null[sup], x0[:, sup], band[:, sup]
            t_lo, t_hi = _interval(xs, n, lo[sup] + bs, hi[sup] - bs)
            inside &= t_lo <= t_hi
            t_lo, t_hi = _interval(xs, n, lo[sup] - bs, hi[sup] + bs)
            outside |= t_lo > t_hi
            t_lo, t_hi = _interval(xs, n, np.broadcast_to(lo[sup], xs.shape),
                                   np.broadcast_to(hi[sup], xs.shape))
            t = (t_lo if block.slope > 0 else t_hi if block.slope < 0
                 else np.clip(-(xs @ n) / (n @ n), t_lo, t_hi))
            t = np.where(np.isfinite(t), t, np.where(np.isfinite(t_lo), t_lo,
                                                     np.where(np.isfinite(t_hi), t_hi, 0.0)))
            t = np.where(t_lo <= t_hi, t, 0.0)
            x[:, sup] += t[:, None] * n
        return x, inside, outside


def _interval(xs: np.ndarray, n: np.ndarray, lo: np.ndarray, hi: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """``(t_lo, t_hi)`` ``(N,)``: the amounts ``t`` with ``lo <= xs + t n <= hi`` for the
    rows of ``xs`` ``(N, k)`` along the direction ``n`` ``(k,)`` without zeros; empty
    where ``t_lo > t_hi``."""
    with np.errstate(invalid="ignore"):
        a, c = (lo - xs) / n, (hi - xs) / n
    return np.where(n > 0, a, c).max(axis=1), np.where(n > 0, c, a).min(axis=1)


class Statics:
    """Per-process statics workspace for one robot and load case (holds built solvers).

    Args:
        robot: description with stiffness on every section.
        gravity: ``(3,)`` [m/s^2] world gravity, or None.
        payload_mass: tip payload [kg].
        tol: feasibility tolerance on the efforts, in units of each effort's range width
            times 1e-6 by default.
    """

    def __init__(self, robot: RobotDescription, gravity: Any = None, payload_mass: float = 0.0,
                 tol: float = 1e-6):
        _require_stiffness(robot)
        self.robot = robot
        self.gravity = None if gravity is None else np.asarray(gravity, float).reshape(3)
        self.payload_mass = float(payload_mass)
        self.layout = effort_layout(robot)
        self.A = statics_matrix(robot)
        self.tol = tol
        nx = self.A.shape[1]
        # The closed form's pseudo-inverse and null-space blocks, once per A (None when
        # the null space needs an LP: see :class:`_ClosedForm`).
        self._closed = _ClosedForm.of(self.A, self.layout.force_per_unit)
        # Scale every unknown by its range so the LPs are well conditioned.
        width = self.layout.upper - self.layout.lower
        self._scale = np.where(np.isfinite(width) & (width > 0), width, 1.0)
        ca = bk.casadi_module()
        q = ca.SX.sym("q", robot.n_sections, 3)
        self.rhs = ca.Function("statics_rhs", [q],
                               [statics_rhs(robot, q, self.gravity, self.payload_mass)],
                               ["q"], ["b"])
        opts = {"error_on_fail": False, "highs": {"output_flag": False}}
        As = self.A * self._scale
        self._lp = ca.conic("statics_lp", "highs",
                            {"a": ca.DM(As).sparsity(), "h": ca.Sparsity(nx, nx)}, opts)
        ident = np.eye(nx)
        a1 = np.block([[As, np.zeros((As.shape[0], 2 * nx))],
                       [ident, ident, np.zeros((nx, nx))],
                       [ident, np.zeros((nx, nx)), -ident]])
        self._phase1_a = a1
        self._phase1 = ca.conic("statics_phase1", "highs",
                                {"a": ca.DM(a1).sparsity(), "h": ca.Sparsity(3 * nx, 3 * nx)},
                                opts)
        # The LP of BLOCK configurations at once (block diagonal), for batch; built on use.
        self._block: tuple[Any, ca.DM] | None = None

    def residual(self, q: Any, efforts: Any) -> Any:
        """``A x - b(q)``: ``(3 n_sections,)``, zero at equilibrium. NumPy or CasADi."""
        b = statics_rhs(self.robot, q, self.gravity, self.payload_mass)
        if bk.is_symbolic(q, efforts):
            ca = bk.casadi_module()
            return ca.mtimes(ca.DM(self.A), efforts) - b
        return self.A @ np.asarray(efforts, dtype=float) - b

    def min_efforts(self, q: Any) -> StaticsResult:
        """The efforts of least total force that hold ``q`` ``(n_sections, 3)`` with every
        effort inside its range; if none exists, the closest one and what is violated.
        Where the least force is not unique (see :meth:`batch`), the tied efforts of least
        sum of squares along each section's null direction."""
        return self.batch(np.asarray(q, dtype=float)[None])[0]

    def _lp_efforts(self, b: np.ndarray) -> StaticsResult:
        """:meth:`min_efforts` by one LP, for the right-hand side ``b`` ``(3 n_sections,)``."""
        lo, hi, sc = self.layout.lower, self.layout.upper, self._scale
        cost = self.layout.force_per_unit * sc
        sol = self._lp(g=cost, a=self.A * sc, lba=b, uba=b, lbx=lo / sc, ubx=hi / sc)
        z = np.asarray(sol["x"]).ravel()
        x = z * sc
        balanced = np.allclose(self.A @ x, b, atol=1e-7 * (1 + np.abs(b).max()))
        if self._lp.stats()["success"] and balanced:
            return self._result(StaticsStatus.FEASIBLE, x)
        return self._closest(b)

    def shortfall(self, q: Any) -> float:
        """How far [N] the efforts of :meth:`min_efforts` for ``q`` ``(n_sections, 3)`` lie
        outside their ranges, summed (pressures as the force on their area): 0 when ``q``
        is held. A measure of how nearly a shape can be held."""
        x = self.min_efforts(q).efforts
        lay = self.layout
        outside = np.maximum(np.maximum(lay.lower - x, x - lay.upper), 0.0)
        return float(outside @ lay.force_per_unit)

    def unheld(self, qs: Any) -> list[tuple[int, StaticsResult]]:
        """``[(index, result)]`` for every configuration of ``qs`` ``(N, n_sections, 3)``
        that no efforts in range hold; the same verdicts and messages as
        :meth:`min_efforts`, batched (see :meth:`batch`)."""
        qs = self._checked(qs)
        if self._closed is None:
            return [(n, res) for n, res in enumerate(self._block_batch(qs))
                    if not res.feasible]
        b = self._rhs(qs)
        x, inside, outside = self._closed_form(b)
        # Results only for the configurations not held by the closed form (most are).
        out = []
        for n in np.flatnonzero(~inside):
            res = self._decided(x[n], b[:, n], False, bool(outside[n]))
            if not res.feasible:
                out.append((int(n), res))
        return out

    def held_efforts(self, qs: Any) -> np.ndarray:
        """``(N, n_efforts)``: the efforts of :meth:`min_efforts` for every configuration of
        ``qs`` ``(N, n_sections, 3)``, NaN rows where none in range hold; batched (see
        :meth:`batch`)."""
        rows = [res.efforts if res.feasible else np.full(self.A.shape[1], np.nan)
                for res in self.batch(qs)]
        return np.array(rows).reshape(len(rows), self.A.shape[1])

    def batch(self, qs: Any) -> list[StaticsResult]:
        """:meth:`min_efforts` of every configuration of ``qs`` ``(N, n_sections, 3)``.

        Where ``A`` has full row rank, is well conditioned and its null space splits into
        one-dimensional blocks on disjoint sets of efforts (a square ``A``: no blocks; four
        cables per section without a central chamber: one block per section, its opposite
        pairs traded against each other), the check is closed form (:class:`_ClosedForm`):
        the efforts are ``A^+ b(q)`` plus a free amount of each block's null direction,
        and each amount ranges over an interval that the bounds give. Inside the bounds by
        more than the LP's tolerances -> held, with each amount at the end of its interval
        of least force (where the force does not change along the block, the amount of
        least sum of squared efforts in the interval: the least co-contraction);
        outside by more -> not held, with the closest efforts (for a square ``A`` the
        unique ones, else one LP's); in the guard band between, one LP decides. Otherwise
        one LP of :data:`BLOCK` configurations at a time decides (block diagonal, its cost
        the sum of theirs: feasible iff each is, and then each block is that
        configuration's least force; where efforts tie, possibly another of the tied
        ones); a block that is not feasible is decided configuration by configuration, and
        so are fewer than :data:`BLOCK_MIN`.
        """
        qs = self._checked(qs)
        if self._closed is None:
            return self._block_batch(qs)
        b = self._rhs(qs)
        x, inside, outside = self._closed_form(b)
        return [self._decided(x[n], b[:, n], bool(inside[n]), bool(outside[n]))
                for n in range(qs.shape[0])]

    def _checked(self, qs: Any) -> np.ndarray:
        """``qs`` as a float array ``(N, n_sections, 3)``, each checked by the robot."""
        qs = np.asarray(qs, dtype=float)
        for q in qs:
            self.robot.check_config(q)
        return qs

    def _rhs(self, qs: np.ndarray) -> np.ndarray:
        """``b(q)`` of every configuration: ``(3 n_sections, N)``."""
        N = qs.shape[0]
        if N == 0:
            return np.zeros((self.A.shape[0], 0))
        return np.asarray(self.rhs.map(N)(np.concatenate(list(qs), axis=1)))

    def _block_batch(self, qs: np.ndarray) -> list[StaticsResult]:
        """:meth:`batch` without the closed form: block LPs of :data:`BLOCK`
        configurations (the last block padded with copies of its last one; one of fewer
        than :data:`BLOCK_MIN` configurations goes one by one), then one LP for every
        configuration of a block that the joint LP does not hold."""
        N, nx = qs.shape[0], self.A.shape[1]
        if N == 0:
            return []
        if self._block is None:
            ca = bk.casadi_module()
            big = ca.DM(np.kron(np.eye(BLOCK), self.A * self._scale))
            lp = ca.conic("statics_block_lp", "highs",
                          {"a": big.sparsity(), "h": ca.Sparsity(BLOCK * nx, BLOCK * nx)},
                          {"error_on_fail": False, "highs": {"output_flag": False}})
            self._block = (lp, big)
        lp, big = self._block
        b = self._rhs(qs)
        lo, hi, sc = self.layout.lower, self.layout.upper, self._scale
        cost = np.tile(self.layout.force_per_unit * sc, BLOCK)
        lbx, ubx = np.tile(lo / sc, BLOCK), np.tile(hi / sc, BLOCK)
        out: list[StaticsResult] = []
        for k in range(0, N, BLOCK):
            bk_ = b[:, k:k + BLOCK]
            n_real = bk_.shape[1]
            if n_real < BLOCK_MIN:
                out += [self._lp_efforts(bk_[:, j]) for j in range(n_real)]
                continue
            rhs = np.concatenate([bk_, np.repeat(bk_[:, -1:], BLOCK - n_real, axis=1)],
                                 axis=1).T.ravel()
            sol = lp(g=cost, a=big, lba=rhs, uba=rhs, lbx=lbx, ubx=ubx)
            x = np.asarray(sol["x"]).reshape(BLOCK, nx)[:n_real] * sc
            ok = lp.stats()["success"]
            for j in range(n_real):
                bj = bk_[:, j]
                if ok and np.allclose(self.A @ x[j], bj, atol=1e-7 * (1 + np.abs(bj).max())):
                    out.append(self._result(StaticsStatus.FEASIBLE, x[j]))
                else:
                    out.append(self._lp_efforts(bj))
        return out

    def _closed_form(self, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x (N, nx), held (N,), not held (N,))`` of :meth:`batch`'s closed form for the
        right-hand sides ``b`` ``(3 n_sections, N)`` (neither: in the guard band)."""
        closed = self._closed
        assert closed is not None
        lo, hi, sc = self.layout.lower, self.layout.upper, self._scale
        # What an LP answer may deviate from x by (bound tolerance 1e-7 on the scaled
        # unknowns, balance tolerance 1e-7 (1 + |b|)), with a factor 100 of safety, plus
        # the violation slack of the report.
        scale_b = (1.0 + np.abs(b).max(axis=0))[:, None]
        band = (100.0 * (1e-7 * sc + closed.norm * 1e-7 * scale_b) + 10.0 * self.tol * sc)
        return closed.solve(b, lo, hi, band)

    def _decided(self, x: np.ndarray, b: np.ndarray, held: bool, unheld: bool
                 ) -> StaticsResult:
        """The result for the right-hand side ``b`` of the closed form's efforts ``x`` and
        verdict: held; not held (``x`` itself where the efforts are unique, as it is then
        the closest, else the closest efforts by one LP); neither (one LP decides)."""
        if held:
            return self._result(StaticsStatus.FEASIBLE, x)
        if not unheld:
            return self._lp_efforts(b)
        assert self._closed is not None
        if not self._closed.blocks:
            return self._result(StaticsStatus.INFEASIBLE, x)
        return self._closest(b)

    def _closest(self, b: np.ndarray) -> StaticsResult:
        nx = self.A.shape[1]
        lo, hi, sc = self.layout.lower, self.layout.upper, self._scale
        inf = np.inf
        g = np.concatenate([np.zeros(nx), np.ones(2 * nx)])
        lba = np.concatenate([b, np.where(np.isfinite(lo), lo / sc, -inf), np.full(nx, -inf)])
        uba = np.concatenate([b, np.full(nx, inf), np.where(np.isfinite(hi), hi / sc, inf)])
        lbx = np.concatenate([np.full(nx, -inf), np.zeros(2 * nx)])
        sol = self._phase1(g=g, a=self._phase1_a, lba=lba, uba=uba, lbx=lbx,
                           ubx=np.full(3 * nx, inf))
        x = np.asarray(sol["x"]).ravel()[:nx] * sc
        return self._result(StaticsStatus.INFEASIBLE, x)

    def _result(self, status: StaticsStatus, x: np.ndarray) -> StaticsResult:
        lay = self.layout
        violations = []
        for name, unit, v, a, b_ in zip(lay.names, lay.units, x, lay.lower, lay.upper,
                                        strict=True):
            slack = self.tol * (b_ - a if np.isfinite(b_ - a) else 1.0)
            if v < a - slack:
                kind = "push (cables only pull)" if unit == "N" and v < 0 else "go below"
                violations.append(f"{name} would need {v:.4g} {unit}: {kind}, min {a:g} {unit}")
            elif v > b_ + slack:
                violations.append(f"{name} would need {v:.4g} {unit}, above max {b_:g} {unit}")
        if status is StaticsStatus.INFEASIBLE and not violations:
            violations.append("the equilibrium equations have no solution for this shape")
        x = np.clip(x, lay.lower, lay.upper) if status is StaticsStatus.FEASIBLE else x
        central = np.full(self.robot.n_sections, np.nan)
        for col, k in enumerate(lay.central_sections, start=lay.n_actuators):
            central[k] = x[col]
        return StaticsResult(status, x, x[:lay.n_actuators].copy(), central, tuple(violations))

    def shape_from_efforts(self, efforts: Any, q_guess: Any = None) -> np.ndarray:
        """Forward statics: the configuration ``(n_sections, 3)`` that the efforts ``(nx,)``
        hold (Newton on ``A x = b(q)``; closed form without gravity)."""
        x = np.asarray(efforts, dtype=float).reshape(-1)
        if x.size != self.A.shape[1]:
            raise ValueError(f"expected {self.A.shape[1]} efforts "
                             f"({', '.join(self.layout.names)}), got {x.size}")
        ax = self.A @ x
        q0 = np.zeros((self.robot.n_sections, 3))
        for k, sec in enumerate(self.robot.sections):
            st = sec.stiffness
            q0[k] = (st.rest_length - ax[3 * k + 2] / st.axial, ax[3 * k] / st.bending,
                     ax[3 * k + 1] / st.bending)
        if self.gravity is None:
            return q0
        return self._continuation(x, q0 if q_guess is None else np.asarray(q_guess, float))

    def _continuation(self, x: np.ndarray, start: np.ndarray) -> np.ndarray:
        """Newton on ``A x = b_0(q) + lam (b_g(q) - b_0(q))`` (``b`` is linear in gravity),
        raising ``lam`` from 0 to 1 in steps that halve whenever Newton fails."""
        n = self.robot.n_sections
        ca = bk.casadi_module()
        qs = ca.SX.sym("q", n, 3)
        lam = ca.SX.sym("lam")
        b0 = statics_rhs(self.robot, qs)
        bg = statics_rhs(self.robot, qs, self.gravity, self.payload_mass)
        res = ca.mtimes(ca.DM(self.A), ca.DM(x)) - (b0 + lam * (bg - b0))
        solver = ca.rootfinder("forward_statics", "newton",
                               ca.Function("r", [ca.vec(qs), lam], [res]),
                               {"error_on_fail": False, "abstol": 1e-12, "max_iter": 50})
        z = ca.DM(ca.vec(ca.DM(start)))
        done, step = 0.0, 1.0
        while done < 1.0:
            target = min(1.0, done + step)
            trial = solver(z, target)
            if solver.stats()["success"] and np.all(np.isfinite(np.asarray(trial))):
                z, done = trial, target
                step *= 2.0
            else:
                step /= 2.0
                if step < 1e-4:
                    raise RuntimeError(f"forward statics: no equilibrium found beyond "
                                       f"{done:.0%} of the gravity load")
        return np.asarray(ca.reshape(z, n, 3))
