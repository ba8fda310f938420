"""Resolved-rate steps (``kinematics.rate.ResolvedRate.step``).

Independent routes: the tip Jacobian by finite differences of a forward kinematics written
here (matrix exponential of each arc's twist); the damped least-squares step and the
damping law typed from the module docstring and solved with NumPy; material limits and
cable lengths evaluated with the conventions doc's formulas; the statics balance by
``Statics.residual`` (validated against a free-body derivation in ``test_statics.py``) and
by the unique solution of its linear equations.
"""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from kin_twist import arc
from scipy.spatial.transform import Rotation

from kinematics import RateStatus, ResolvedRate, Robot, Statics

G = np.array([0.0, 0.0, -9.81])
PATTERN_DEG = (90.0, 210.0, 330.0)

# ------------------------------------------------------------------ independent geometry



def fk(q) -> np.ndarray:
    T = np.eye(4)
    for row in np.asarray(q, float).reshape(-1, 3):
        T = T @ arc(*row)
    return T


def fd_jacobian(q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    x = q.ravel()
    cols = []
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = h
        Tp, Tm = fk(x + e), fk(x - e)
        w = Rotation.from_matrix(Tp[:3, :3] @ Tm[:3, :3].T).as_rotvec() / (2 * h)
        cols.append(np.r_[(Tp[:3, 3] - Tm[:3, 3]) / (2 * h), w])
    return np.array(cols).T


def section(angle=0.0, stiffness=None, tension=(0.0, 60.0), length=None, mass=None):
    sec = {"length": {"min": 0.1, "max": 0.3}, "diameter": 0.04,
           "actuation": {"kind": "cables", "count": 3, "offset": 0.015, "angle": angle,
                         "tension": {"min": tension[0], "max": tension[1]}}}
    if length is not None:
        sec["actuation"]["length"] = {"min": length[0], "max": length[1]}
    if stiffness is not None:
        sec["stiffness"] = {"bending": stiffness[0], "axial": stiffness[1],
                            "rest_length": stiffness[2]}
    if mass is not None:
        sec["mass"] = mass
    return sec


S_MIN, S_MAX, DIAM, R_OFF = 0.1, 0.3, 0.04, 0.015


def doc_length_jacobian(q: np.ndarray, angles_deg) -> np.ndarray:
    """Continuous model ``l = sum_k s_k (1 - r (kx_k cos psi + ky_k sin psi))`` over the
    sections a cable crosses (cables of section j cross 1..j)."""
    n = len(q)
    rows = []
    for j in range(n):
        for deg in PATTERN_DEG:
            psi = math.radians(deg + angles_deg[j])
            row = np.zeros(3 * n)
            for k in range(j + 1):
                s, kx, ky = q[k]
                row[3 * k:3 * k + 3] = [1 - R_OFF * (kx * math.cos(psi) + ky * math.sin(psi)),
                                        -s * R_OFF * math.cos(psi), -s * R_OFF * math.sin(psi)]
            rows.append(row)
    return np.array(rows)


def outer_fibre_excess(q: np.ndarray) -> float:
    """Largest ``s (1 + kappa d/2) - s_max`` and ``s_min - s (1 - kappa d/2)`` [m]."""
    worst = -np.inf
    for s, kx, ky in q:
        kappa = math.hypot(kx, ky)
        worst = max(worst, s * (1 + kappa * DIAM / 2) - S_MAX, S_MIN - s * (1 - kappa * DIAM / 2))
    return worst


def scales(n: int) -> np.ndarray:
    """Module docstring: ``s`` by the length range, ``kx, ky`` by ``2 / d``."""
    return np.tile([S_MAX - S_MIN, 2 / DIAM, 2 / DIAM], n)


def damping_sq(JD: np.ndarray, lam0=1e-3, lam_s=0.05, eps=0.02) -> float:
    """``lambda^2 = lambda_0^2 + lambda_s^2 (1 - (sigma_min/eps)^2)`` below ``eps``."""
    sigma = np.linalg.svd(JD, compute_uv=False).min()
    return lam0**2 + (lam_s**2 * (1 - (sigma / eps) ** 2) if sigma < eps else 0.0)


def damped_step(J: np.ndarray, v: np.ndarray, dt: float) -> tuple[np.ndarray, float]:
    """Unconstrained minimiser of ``|J dq - v dt|^2 + lambda^2 |D^-1 dq|^2``: ``dq``."""
    D = scales(J.shape[1] // 3)
    JD = J * D
    lam2 = damping_sq(JD)
    z = np.linalg.solve(JD.T @ JD + lam2 * np.eye(J.shape[1]), JD.T @ (v * dt))
    return z * D, lam2


def two_sections(**kw) -> Robot:
    return Robot.from_dict({"sections": [section(**kw), section(angle=60.0, **kw)]})


INTERIOR = [
    np.array([[0.2, 3.0, -1.0], [0.18, -2.0, 4.0]]),
    np.array([[0.16, -5.0, 2.5], [0.22, 1.0, -3.0]]),
    np.array([[0.24, 0.5, 6.0], [0.2, 0.0, 0.0]]),
]


# ================================================================== interior


def test_bad_velocity_size_is_refused():
    rr = ResolvedRate(two_sections())
    with pytest.raises(ValueError, match="3 or 6"):
        rr.step(INTERIOR[0], np.zeros(4), 0.01)


@pytest.mark.parametrize("q", INTERIOR)
def test_interior_position_request_is_achieved(q):
    robot = two_sections()
    rr = ResolvedRate(robot)
    J_fd = fd_jacobian(q)
    rng = np.random.default_rng(1)
    for _ in range(3):
        v = rng.normal(size=3) * 0.02
        step = rr.step(q, v, 0.01)
        assert step.status is RateStatus.OK
        qdot = step.q_rate.ravel()
        np.testing.assert_allclose(step.achieved, v, atol=1e-4 * np.linalg.norm(v))
        np.testing.assert_allclose(J_fd[:3] @ qdot, v, atol=1e-4 * np.linalg.norm(v))
        np.testing.assert_allclose(step.length_rate, doc_length_jacobian(q, [0, 60]) @ qdot,
                                   rtol=1e-9, atol=1e-12)
        # The step is the damped least-squares step (no limit is near).
        dq, _ = damped_step(J_fd[:3], v, 0.01)
        np.testing.assert_allclose(qdot * 0.01, dq, atol=1e-2 * np.abs(dq).max())


def test_interior_full_twist_request_is_achieved():
    robot = Robot.from_dict({"sections": [section(), section(60.0), section(30.0)]})
    rr = ResolvedRate(robot)
    q = np.array([[0.2, 3.0, -1.0], [0.18, -2.0, 4.0], [0.22, 1.0, 2.0]])
    J_fd = fd_jacobian(q)
    assert np.linalg.svd(J_fd * scales(3), compute_uv=False).min() > 0.1  # far from singular
    rng = np.random.default_rng(2)
    for _ in range(3):
        v = np.r_[rng.normal(size=3) * 0.02, rng.normal(size=3) * 0.2]
        step = rr.step(q, v, 0.01)
        assert step.status is RateStatus.OK
        np.testing.assert_allclose(step.achieved, v, atol=1e-4 * np.linalg.norm(v))
        np.testing.assert_allclose(J_fd @ step.q_rate.ravel(), v, atol=1e-4 * np.linalg.norm(v))


def test_single_section_step_is_the_damped_least_squares_step():
    robot = Robot.from_dict({"sections": [section()]})
    rr = ResolvedRate(robot)
    for q in (np.array([[0.2, 4.0, -3.0]]), np.array([[0.15, 0.0, 0.0]])):
        J_fd = fd_jacobian(q)
        for v, m in (([0.01, -0.02, 0.005], 3), ([0.01, 0.0, 0.02, 0.1, -0.2, 0.05], 6)):
            v = np.asarray(v)
            dq, _ = damped_step(J_fd[:m], v, 0.01)
            step = rr.step(q, v, 0.01)
            np.testing.assert_allclose(step.q_rate.ravel() * 0.01, dq,
                                       atol=1e-4 * np.abs(dq).max())


def test_integrating_steps_moves_the_real_tip_along_the_request():
    robot = two_sections()
    rr = ResolvedRate(robot)
    q = INTERIOR[0].copy()
    v, dt, n = np.array([0.01, -0.02, 0.015]), 0.01, 40
    p0 = fk(q)[:3, 3]
    for _ in range(n):
        q = q + rr.step(q, v, dt).q_rate * dt
    moved = fk(q)[:3, 3] - p0
    np.testing.assert_allclose(robot.tip_transform(q)[:3, 3] - p0, moved, atol=1e-12)
    np.testing.assert_allclose(moved, v * n * dt, atol=1e-3 * np.linalg.norm(v * n * dt))
    # Full twist with three sections: orientation follows omega too.
    robot3 = Robot.from_dict({"sections": [section(), section(60.0), section(30.0)]})
    rr3 = ResolvedRate(robot3)
    q = np.array([[0.2, 3.0, -1.0], [0.18, -2.0, 4.0], [0.22, 1.0, 2.0]])
    v6 = np.array([0.005, -0.01, 0.0, 0.1, 0.05, -0.05])
    T0 = fk(q)
    for _ in range(n):
        q = q + rr3.step(q, v6, dt).q_rate * dt
    T1 = fk(q)
    np.testing.assert_allclose(T1[:3, 3] - T0[:3, 3], v6[:3] * n * dt, atol=2e-5)
    turned = Rotation.from_matrix(T1[:3, :3] @ T0[:3, :3].T).as_rotvec()
    np.testing.assert_allclose(turned, v6[3:] * n * dt, atol=2e-4)


# ================================================================== at the limits


@pytest.mark.parametrize("dt", [1e-2, 1e-3])
def test_at_length_max_an_outward_tangent_request_is_refused(dt):
    robot = Robot.from_dict({"sections": [section()]})
    rr = ResolvedRate(robot)
    q = np.array([[S_MAX, 0.0, 0.0]])           # straight at length.max
    tangent = fk(q)[:3, 2]
    v = 0.01 * tangent
    step = rr.step(q, v, dt)
    q1 = q + step.q_rate * dt
    assert robot.limit_violations(q1) == []
    assert outer_fibre_excess(q1) <= 1e-9
    assert step.achieved @ tangent < 0.01 * np.linalg.norm(v)   # achieves (almost) none


@pytest.mark.parametrize("phi", [0.0, math.pi / 16, 0.3])
@pytest.mark.parametrize("speed", [0.01, 0.0, -0.01])
def test_at_the_outer_fibre_limit_of_a_bent_section_the_step_keeps_it(speed, phi):
    """A bent section whose outer fibre is at (gap 0) or 10 um inside (gap 1e-5) length.max,
    asked to move along its tip tangent (outward, stand still, inward).

    Besides keeping the limit: ``q`` is legal, so the zero step is feasible and the
    optimum costs no more than it, ``|J dq - v dt|^2 + lambda^2 |D^-1 dq|^2 <= |v dt|^2``;
    hence ``|achieved - v| <= |v|`` and a zero request gives a zero step."""
    robot = Robot.from_dict({"sections": [section()]})
    rr = ResolvedRate(robot)
    kappa = 3.0
    for gap in (0.0, 1e-5):
        s = (S_MAX - gap) / (1 + kappa * DIAM / 2)
        q = np.array([[s, kappa * math.cos(phi), kappa * math.sin(phi)]])
        assert outer_fibre_excess(q) == pytest.approx(-gap, abs=1e-15)
        assert robot.limit_violations(q) == []
        tangent = fk(q)[:3, 2]
        v = speed * tangent
        for dt in (1e-2, 1e-3):
            step = rr.step(q, v, dt)
            q1 = q + step.q_rate * dt
            assert outer_fibre_excess(q1) <= 1e-9       # second order in the step
            assert robot.limit_violations(q1) == []
            if speed > 0 and gap == 0.0:
                assert step.achieved @ tangent < 0.1 * speed      # outward is refused
            assert np.linalg.norm(step.achieved - v) <= abs(speed) * (1 + 1e-6) + 1e-12, (
                f"gap {gap} m, dt {dt} s: asked {speed} m/s along the tangent, the step "
                f"moves the tip at {step.achieved @ tangent:.3g} m/s "
                f"(|q_rate| up to {np.abs(step.q_rate).max():.3g})")


@pytest.mark.parametrize("v", [[0.01, 0.0, 0.01], [0.01, 0.005, 0.0], [0.0, -0.01, 0.002]])
def test_at_length_max_a_sideways_request_does_not_overstretch_the_outer_fibre(v):
    """Straight at ``s = s_max`` any bending lengthens the outer fibre to first order,
    ``s (1 + kappa d/2)``, unless the section shortens by ``s d/2 |dkappa|`` with it."""
    robot = Robot.from_dict({"sections": [section()]})
    rr = ResolvedRate(robot)
    q = np.array([[S_MAX, 0.0, 0.0]])
    dt = 1e-3
    step = rr.step(q, np.asarray(v), dt)
    q1 = q + step.q_rate * dt
    assert outer_fibre_excess(q1) <= 1e-9, (
        f"outer fibre exceeds length.max by {outer_fibre_excess(q1):.3g} m after one step")
    assert robot.limit_violations(q1) == []


@pytest.mark.parametrize("dt", [1e-2, 1e-3])
def test_at_an_actuator_length_max_the_step_keeps_it(dt):
    l_max = 0.23
    robot = Robot.from_dict({"sections": [section(length=(0.05, l_max))]})
    rr = ResolvedRate(robot)
    s = 0.2
    q = np.array([[s, 0.0, -(l_max / s - 1) / R_OFF]])  # bent away from cable 1: longest
    l1 = lambda q: q[0, 0] * (1 - R_OFF * q[0, 2])     # noqa: E731  (psi = 90 deg)
    assert l1(q) == pytest.approx(l_max, abs=1e-15)
    v = np.array([0.0, 0.0, 0.01])             # extend: cable 1 would exceed its maximum
    step = rr.step(q, v, dt)
    q1 = q + step.q_rate * dt
    assert l1(q1) <= l_max + 1e-9
    assert robot.limit_violations(q1) == []
    assert np.linalg.norm(step.achieved - v) > 1e-3


@pytest.mark.parametrize("dt", [1e-2, 1e-3])
def test_at_an_actuator_length_limit_the_step_keeps_it(dt):
    l_min = 0.17
    robot = Robot.from_dict({"sections": [section(length=(l_min, 0.3))]})
    rr = ResolvedRate(robot)
    s = 0.19
    q = np.array([[s, 0.0, (1 - l_min / s) / R_OFF]])   # cable 1 (+y) exactly at its minimum
    l1 = lambda q: q[0, 0] * (1 - R_OFF * q[0, 2])     # noqa: E731  (psi = 90 deg)
    assert l1(q) == pytest.approx(l_min, abs=1e-15)
    v = np.array([0.0, 0.0, -0.01])            # shorten: cable 1 would go below its minimum
    step = rr.step(q, v, dt)
    q1 = q + step.q_rate * dt
    assert l1(q1) >= l_min - 1e-9
    assert robot.limit_violations(q1) == []
    assert step.achieved[2] > -0.9 * 0.01      # achieves less than requested
    assert np.linalg.norm(step.achieved - v) > 1e-3


# ================================================================== with statics


def check_step_holds(statics: Statics, q, step, dt):
    lay = statics.layout
    tol = 1e-6 * (lay.upper - lay.lower)
    assert np.all(step.efforts >= lay.lower - tol) and np.all(step.efforts <= lay.upper + tol)
    return np.abs(statics.residual(q + step.q_rate * dt, step.efforts)).max()


STATICS_CASES = {
    # two sections with gravity and a payload, redundant for a position request
    "two sections, gravity": (
        [section(stiffness=(0.08, 400.0, 0.22), mass=0.05),
         section(angle=60.0, stiffness=(0.08, 400.0, 0.22), mass=0.03)],
        G, 0.02, [6.0, 1.0, 3.0, 2.0, 4.0, 0.5], [0.01, -0.02, 0.015]),
    # one section (3 x 3, no redundancy), cable 1 near but not at its maximum
    "one section": (
        [section(stiffness=(0.08, 4000.0, 0.22))], None, 0.0, [59.95, 10.0, 10.0],
        [0.0, 0.01, 0.0]),
}


@pytest.mark.parametrize("case", list(STATICS_CASES))
def test_statics_step_efforts_hold_the_next_configuration(case):
    sections, gravity, payload, tau, v = STATICS_CASES[case]
    robot = Robot.from_dict({"sections": sections})
    statics = Statics(robot, gravity, payload)
    rr = ResolvedRate(robot, gravity=gravity, payload_mass=payload)
    q = statics.shape_from_efforts(np.array(tau))
    assert statics.min_efforts(q).feasible
    v = np.array(v)
    residuals = []
    for dt in (0.02, 0.01):
        step = rr.step(q, v, dt)
        assert step.status is RateStatus.OK
        residuals.append(check_step_holds(statics, q, step, dt))
        # The damped least-squares step needs efforts well inside their bounds (unique:
        # as many balance equations as tensions), so it is also the constrained optimum.
        dq, _ = damped_step(fd_jacobian(q)[:3], v, dt)
        need = np.linalg.solve(statics.A, -statics.residual(q + dq.reshape(q.shape),
                                                            np.zeros(len(tau))))
        lay = statics.layout
        assert np.all(need > lay.lower + 0.1) and np.all(need < lay.upper - 0.1)
        np.testing.assert_allclose(step.q_rate.ravel() * dt, dq, atol=1e-2 * np.abs(dq).max())
        np.testing.assert_allclose(step.achieved, v, atol=1e-3 * np.linalg.norm(v))
    # The residual is the linearisation error: second order in the step.
    assert residuals[1] < max(residuals[0] / 3, 1e-9)


def test_statics_step_caps_a_tension_at_its_maximum():
    """One section, no gravity: the tensions that hold ``q`` are linear in ``q``,
    ``tau = A^-1 (EI kx, EI ky, -k (s - s0))`` with rows ``(r cos psi, r sin psi, 1)``
    (conventions doc), so the bound ``tau_1 <= 60`` is one exact linear constraint on the
    step and the constrained optimum is the damped step projected onto it (KKT)."""
    EI, kax, s0, tmax = 0.08, 4000.0, 0.22, 60.0
    robot = Robot.from_dict({"sections": [section(stiffness=(EI, kax, s0))]})
    statics = Statics(robot)
    rr = ResolvedRate(robot)
    psis = np.radians(PATTERN_DEG)
    A3 = np.array([R_OFF * np.cos(psis), R_OFF * np.sin(psis), np.ones(3)])
    B = np.array([[0.0, EI, 0.0], [0.0, 0.0, EI], [-kax, 0.0, 0.0]])  # d b / d(s, kx, ky)

    def tensions(q):
        s, kx, ky = q.ravel()
        return np.linalg.solve(A3, [EI * kx, EI * ky, -kax * (s - s0)])

    q = statics.shape_from_efforts(np.array([59.95, 10.0, 10.0]))   # cable 1 nearly at max
    np.testing.assert_allclose(tensions(q), [59.95, 10.0, 10.0], rtol=1e-12)
    J = fd_jacobian(q)[:3]
    v, dt = 3.0 * J[:, 2], 0.01                # more bending toward cable 1
    D = scales(1)
    JD = J * D
    H = JD.T @ JD + damping_sq(JD) * np.eye(3)
    z_free = np.linalg.solve(H, JD.T @ (v * dt))
    a = np.linalg.solve(A3, B)[0] * D          # tau_1(q + D z) = tau_1(q) + a.z
    room = tmax - tensions(q)[0]
    assert a @ z_free > room                   # the free step would need more than 60 N
    Hinv_a = np.linalg.solve(H, a)
    z_opt = z_free - Hinv_a * (a @ z_free - room) / (a @ Hinv_a)
    dq_opt = z_opt * D
    step = rr.step(q, v, dt)
    assert step.status is RateStatus.OK
    check_step_holds(statics, q, step, dt)
    np.testing.assert_allclose(step.efforts, tensions(q + step.q_rate * dt), rtol=1e-9,
                               atol=1e-9)
    np.testing.assert_allclose(step.q_rate.ravel() * dt, dq_opt, atol=1e-3 * np.abs(dq_opt).max())
    np.testing.assert_allclose(step.efforts[0], tmax, atol=1e-6)
    np.testing.assert_allclose(step.achieved, J @ dq_opt / dt, atol=1e-3 * np.linalg.norm(v))
    assert np.linalg.norm(step.achieved - v) > 0.05 * np.linalg.norm(v)  # less than asked


def test_statics_step_returns_for_a_low_tension_limit():
    """One step, run in a child process so that a hang fails instead of blocking."""
    code = textwrap.dedent("""
        import numpy as np
        from kinematics import ResolvedRate, Robot, Statics
        sec = {"length": {"min": 0.1, "max": 0.3}, "diameter": 0.04,
               "actuation": {"kind": "cables", "count": 3, "offset": 0.015,
                             "tension": {"min": 0, "max": 10}},
               "stiffness": {"bending": 0.08, "axial": 400.0, "rest_length": 0.22}}
        robot = Robot.from_dict({"sections": [sec]})
        q = Statics(robot).shape_from_efforts(np.array([3.0, 2.0, 1.0]))
        step = ResolvedRate(robot).step(q, np.array([0.01, 0.01, 0.01]), 0.01)
        print(*step.achieved, *step.efforts)
    """)
    try:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             timeout=6, check=True).stdout
    except subprocess.TimeoutExpired:
        pytest.fail("ResolvedRate.step did not return within 6 s (the QP solve hangs)")
    values = np.array(out.split(), float)
    np.testing.assert_allclose(values[:3], 0.01, rtol=1e-3)
    assert np.all(values[3:] >= -1e-6) and np.all(values[3:] <= 10 + 1e-5)


# ================================================================== near singular


@pytest.mark.parametrize("curvature", [0.0, 1e-7, 1e-3])
def test_near_straight_step_is_finite_and_bounded(curvature):
    """Two straight sections: ds1 and ds2 both move the tip along z (J is singular).

    Bound: the zero step is feasible, so the optimum costs no more than it,
    ``|J D z - w|^2 + lambda^2 |z|^2 <= |w|^2``, hence ``|z| <= |w| / lambda`` with
    ``z = D^-1 dq`` and ``lambda`` from the damping law."""
    robot = two_sections()
    rr = ResolvedRate(robot)
    rng = np.random.default_rng(4)
    dt = 0.01
    for _ in range(6):
        q = np.column_stack([rng.uniform(0.15, 0.25, 2), curvature * rng.normal(size=2),
                             curvature * rng.normal(size=2)])
        v = np.r_[rng.normal(size=3) * 0.02, rng.normal(size=3) * 0.2]
        J = fd_jacobian(q)
        lam2 = damping_sq(J * scales(2))
        assert lam2 > 0.04**2                   # the singular damping is on
        step = rr.step(q, v, dt)
        z = step.q_rate.ravel() * dt / scales(2)
        assert np.all(np.isfinite(z))
        w = v * dt
        cost = np.sum((J * scales(2) @ z - w) ** 2) + lam2 * z @ z
        assert cost <= w @ w * (1 + 1e-6), f"step costs {cost:.3g}, the zero step {w @ w:.3g}"
        assert np.linalg.norm(z) <= np.linalg.norm(w) / math.sqrt(lam2) * (1 + 1e-6)
        # No limit is near: the step is the damped step with the documented damping law.
        dq, _ = damped_step(J, v, dt)
        np.testing.assert_allclose(step.q_rate.ravel() * dt, dq, atol=1e-3 * np.abs(dq).max())
