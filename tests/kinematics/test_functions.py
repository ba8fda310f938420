"""Tip pose, Jacobians and actuator maps of ``kinematics.functions.RobotFunctions``.

Independent routes: a forward kinematics written here as the matrix exponential of each
arc's body twist; central finite differences of its tip position and of its rotation
(``log(R(x+h) R(x-h)^T) / 2h``); the constant-curvature Jacobian of Webster & Jones (IJRR
2010, eq. 32) typed from the literature and checked column by column by finite differences
of transforms composed here from elementary rotations; the doc's actuator-length formulas;
and the untangle (``Robot.config_from_lengths``) for derivatives with respect to lengths.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from kin_twist import arc, rpy_deg
from scipy.spatial.transform import Rotation

from kinematics import Robot, RobotFunctions

# ------------------------------------------------------------------ independent geometry



def pose(rpy, position) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rpy_deg(*rpy)
    T[:3, 3] = position
    return T


def fk(q: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
    T = np.eye(4) if base is None else base.copy()
    for row in np.asarray(q, float).reshape(-1, 3):
        T = T @ arc(*row)
    return T


def rot_y(a: float) -> np.ndarray:
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


def rot_z(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


def fd_tip_jacobian(pose_of, x: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """``[dp/dx; omega/x]`` (6, n) by central differences of ``pose_of(x) -> (4, 4)``;
    ``omega`` is the world (spatial) angular velocity."""
    cols = []
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = h
        Tp, Tm = pose_of(x + e), pose_of(x - e)
        v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        w = Rotation.from_matrix(Tp[:3, :3] @ Tm[:3, :3].T).as_rotvec() / (2 * h)
        cols.append(np.r_[v, w])
    return np.array(cols).T


PATTERN_DEG = {3: (90.0, 210.0, 330.0), 4: (0.0, 90.0, 180.0, 270.0)}


def section(count=3, offset=0.015, angle=0.0, guides=None, diameter=0.04):
    act = {"kind": "cables", "count": count, "offset": offset, "angle": angle,
           "tension": {"min": 0.0, "max": 60.0}}
    if guides is not None:
        act["guides"] = guides
    return {"length": {"min": 0.1, "max": 0.3}, "diameter": diameter, "actuation": act}


def doc_lengths(spec: dict, q: np.ndarray) -> np.ndarray:
    """Conventions doc: a cable ending in section j sums, over sections 1..j, the
    continuous ``s (1 - kappa r cos(psi - phi))`` or the chord
    ``2 n sin(kappa s / 2n) (1/kappa - r cos(psi - phi))`` at its own angle and radius."""
    out = []
    for j, sec in enumerate(spec["sections"]):
        a = sec["actuation"]
        for deg in PATTERN_DEG[a["count"]]:
            psi = math.radians(deg + a.get("angle", 0.0))
            total = 0.0
            for k in range(j + 1):
                s, kx, ky = q[k]
                kappa, phi = math.hypot(kx, ky), math.atan2(ky, kx)
                guides = spec["sections"][k]["actuation"].get("guides")
                nk = None if guides is None else guides + 1
                if nk is None:
                    total += s * (1 - kappa * a["offset"] * math.cos(psi - phi))
                elif kappa == 0.0:
                    total += s
                else:
                    total += (2 * nk * math.sin(kappa * s / (2 * nk))
                              * (1 / kappa - a["offset"] * math.cos(psi - phi)))
            out.append(total)
    return np.array(out)


def random_config(rng, n: int, straight: tuple[int, ...] = ()) -> np.ndarray:
    q = np.column_stack([rng.uniform(0.12, 0.28, n), rng.uniform(-9, 9, n),
                         rng.uniform(-9, 9, n)])
    for k in straight:
        q[k, 1:] = 0.0
    return q


# ================================================================== tip pose and Jacobian


def test_tip_pose_and_batch_match_exponential_chain():
    base = pose([15.0, -40.0, 70.0], [0.1, 0.2, -0.3])
    spec = {"base": {"position": [0.1, 0.2, -0.3], "rpy": [15.0, -40.0, 70.0]},
            "sections": [section(), section(angle=60.0), section(count=4)]}
    robot = Robot.from_dict(spec)
    fns = RobotFunctions(robot)
    rng = np.random.default_rng(0)
    qs = [random_config(rng, 3, straight) for straight in ((), (1,), (0, 1, 2), (2,))]
    for q in qs:
        np.testing.assert_allclose(np.asarray(fns.tip_pose(q)), fk(q, base), atol=1e-12)
    batch = np.asarray(fns.batched(len(qs))(np.hstack(qs)))      # (4, 4 N)
    for i, q in enumerate(qs):
        np.testing.assert_allclose(batch[:, 4 * i:4 * i + 4], fk(q, base), atol=1e-12)


@pytest.mark.parametrize("n_sections", [1, 2, 3])
def test_jacobian_matches_finite_differences(n_sections):
    spec = {"base": {"position": [0.0, 0.05, 0.1], "rpy": [30.0, 20.0, -50.0]},
            "sections": [section(angle=20.0 * k) for k in range(n_sections)]}
    robot = Robot.from_dict(spec)
    fns = RobotFunctions(robot)
    base = pose([30.0, 20.0, -50.0], [0.0, 0.05, 0.1])
    rng = np.random.default_rng(n_sections)
    cases = [random_config(rng, n_sections), random_config(rng, n_sections),
             random_config(rng, n_sections, straight=tuple(range(n_sections))),
             random_config(rng, n_sections, straight=(0,))]
    cases[1][-1, 1:] = [1e-9, -2e-9]          # just off straight, below the series switch
    for q in cases:
        J_fd = fd_tip_jacobian(lambda x: fk(x, base), q.ravel())
        J = np.asarray(fns.jacobian(q))
        assert J.shape == (6, 3 * n_sections)
        np.testing.assert_allclose(J, J_fd, atol=2e-7)
        np.testing.assert_allclose(fns.tip_jacobian(q), J, atol=0)
    np.testing.assert_allclose(robot.jacobian(cases[0]), np.asarray(fns.jacobian(cases[0])),
                               atol=0)


def test_jacobian_of_a_straight_section_closed_form():
    """First-order bending of a straight rod of length s: the tip moves s^2/2 per unit
    curvature and turns by s about the axis normal to the bending plane."""
    robot = Robot.from_dict({"sections": [section()]})
    s = 0.23
    J = robot.jacobian(np.array([[s, 0.0, 0.0]]))
    expected = np.array([
        # ds  dkx       dky
        [0.0, s**2 / 2, 0.0],
        [0.0, 0.0, s**2 / 2],
        [1.0, 0.0, 0.0],
        [0.0, 0.0, -s],
        [0.0, s, 0.0],
        [0.0, 0.0, 0.0],
    ])
    np.testing.assert_allclose(J, expected, atol=1e-14)


# ================================================================== Webster & Jones eq. (32)


def wj_recalled(kappa: float, phi: float, l: float) -> np.ndarray:
    """Webster & Jones (IJRR 2010) eq. (32) as recalled in the brief, columns
    ``(kappa, phi, l)``, rows ``[v_s; omega]`` with ``v_s = p_dot - omega x p``."""
    c, s = math.cos(kappa * l), math.sin(kappa * l)
    return np.array([
        [math.cos(phi) * (c - 1) / kappa**2, 0, 0],
        [math.sin(phi) * (c - 1) / kappa**2, 0, 0],
        [-(s - kappa * l) / kappa**2, 0, 1],
        [-l * math.sin(phi), 0, -kappa * math.sin(phi)],
        [l * math.cos(phi), 0, kappa * math.cos(phi)],
        [0, 1, 0],
    ])


def wj_torsion_free(kappa: float, phi: float, l: float) -> np.ndarray:
    """The same Jacobian for the project's torsion-free frame ``Rz(phi) Ry(kappa l)
    Rz(-phi)``: only the phi column changes. Derived here: the appended ``Rz(-phi)`` adds
    ``-t`` to omega_phi (so ``omega_phi = e_z - t``, t the tip tangent) and the spatial
    linear part becomes ``v_phi = p_dot - omega_phi x p = t x p``."""
    J = wj_recalled(kappa, phi, l)
    c, s = math.cos(kappa * l), math.sin(kappa * l)
    J[:, 1] = [math.sin(phi) * (1 - c) / kappa, -math.cos(phi) * (1 - c) / kappa, 0.0,
               -math.cos(phi) * s, -math.sin(phi) * s, 1 - c]
    return J


def plane_arc(kappa: float, phi: float, l: float, torsion_free: bool) -> np.ndarray:
    """Composition of elementary rotations (W&J eq. 3): ``[Rz(phi) Ry(kappa l), p]``,
    times ``Rz(-phi)`` for the torsion-free frame."""
    t = kappa * l
    T = np.eye(4)
    T[:3, :3] = rot_z(phi) @ rot_y(t) @ (rot_z(-phi) if torsion_free else np.eye(3))
    T[:3, 3] = [math.cos(phi) * (1 - math.cos(t)) / kappa,
                math.sin(phi) * (1 - math.cos(t)) / kappa, math.sin(t) / kappa]
    return T


def spatial_fd(kappa: float, phi: float, l: float, torsion_free: bool) -> np.ndarray:
    x = np.array([kappa, phi, l])
    J = fd_tip_jacobian(lambda y: plane_arc(*y, torsion_free), x)
    p = plane_arc(kappa, phi, l, torsion_free)[:3, 3]
    J[:3] -= np.cross(J[3:].T, p).T            # v_s = p_dot - omega x p
    return J


ARC_CASES = [(4.0, 0.7, 0.2), (1.3, -2.4, 0.27), (9.0, 3.0, 0.15), (0.5, 1.6, 0.12)]


@pytest.mark.parametrize("kappa, phi, l", ARC_CASES)
def test_wj_eq32_columns_verified_by_finite_differences(kappa, phi, l):
    # The recalled matrix is exact for the frame of W&J eq. (3) without Rz(-phi) ...
    np.testing.assert_allclose(wj_recalled(kappa, phi, l),
                               spatial_fd(kappa, phi, l, torsion_free=False), atol=1e-8)
    # ... and for the torsion-free frame its kappa and l columns hold, its phi column not.
    fd = spatial_fd(kappa, phi, l, torsion_free=True)
    np.testing.assert_allclose(wj_torsion_free(kappa, phi, l), fd, atol=1e-8)
    diff = np.abs(wj_recalled(kappa, phi, l) - fd) > 1e-6
    assert not diff[:, 0].any() and not diff[:, 2].any()
    assert diff[:, 1].tolist() == [True, True, False, True, True, True]


@pytest.mark.parametrize("kappa, phi, l", ARC_CASES)
def test_jacobian_in_arc_parameters_matches_webster_jones(kappa, phi, l):
    robot = Robot.from_dict({"sections": [section()]})
    q = np.array([[l, kappa * math.cos(phi), kappa * math.sin(phi)]])
    J = robot.jacobian(q)
    # Chain rule: d(s, kx, ky)/d(kappa, phi, l).
    C = np.array([[0.0, 0.0, 1.0],
                  [math.cos(phi), -kappa * math.sin(phi), 0.0],
                  [math.sin(phi), kappa * math.cos(phi), 0.0]])
    Ja = J @ C
    T = fk(q)
    p, t = T[:3, 3], T[:3, 2]
    Js = np.vstack([Ja[:3] - np.cross(Ja[3:].T, p).T, Ja[3:]])   # tip velocity -> spatial
    np.testing.assert_allclose(Js, wj_torsion_free(kappa, phi, l), atol=1e-10)
    # W&J's frame is ours times Rz(phi): its phi column adds Ad_T (0; e_z) = (p x t; t).
    Js[:, 1] += np.r_[np.cross(p, t), t]
    np.testing.assert_allclose(Js, wj_recalled(kappa, phi, l), atol=1e-10)


# ================================================================== actuator maps


def test_lengths_and_length_jacobian_match_doc_formulas():
    spec = {"sections": [section(guides=6), section(angle=60.0, offset=0.011, diameter=0.03),
                         section(count=4, offset=0.01, angle=15.0, guides=3, diameter=0.03)]}
    robot = Robot.from_dict(spec)
    fns = RobotFunctions(robot)
    rng = np.random.default_rng(5)
    for straight in ((), (1,), (0, 2)):
        q = random_config(rng, 3, straight)
        np.testing.assert_allclose(np.asarray(fns.lengths(q)).ravel(), doc_lengths(spec, q),
                                   rtol=1e-12, atol=1e-14)
        h = 1e-6
        fd = np.zeros((10, 9))
        for i in range(9):
            e = np.zeros(9)
            e[i] = h
            fd[:, i] = (doc_lengths(spec, (q.ravel() + e).reshape(3, 3))
                        - doc_lengths(spec, (q.ravel() - e).reshape(3, 3))) / (2 * h)
        np.testing.assert_allclose(np.asarray(fns.length_jacobian(q)), fd, atol=1e-8)


def test_continuous_length_jacobian_closed_form():
    """``l = s (1 - r (kx cos psi + ky sin psi))``: ``dl/ds = 1 - r (...)``,
    ``dl/dkx = -s r cos psi``, ``dl/dky = -s r sin psi``."""
    robot = Robot.from_dict({"sections": [section(angle=25.0)]})
    s, kx, ky = 0.21, 3.0, -4.0
    dl = np.asarray(RobotFunctions(robot).length_jacobian(np.array([[s, kx, ky]])))
    r = 0.015
    for i, deg in enumerate(PATTERN_DEG[3]):
        psi = math.radians(deg + 25.0)
        np.testing.assert_allclose(
            dl[i], [1 - r * (kx * math.cos(psi) + ky * math.sin(psi)),
                    -s * r * math.cos(psi), -s * r * math.sin(psi)], atol=1e-15)


@pytest.mark.parametrize("count", [3, 4])
def test_actuator_jacobian_maps_consistent_length_rates(count):
    spec = {"sections": [section(count=count), section(count=count, angle=60.0, guides=4)]}
    robot = Robot.from_dict(spec)
    fns = RobotFunctions(robot)
    rng = np.random.default_rng(count)
    for straight in ((), (1,)):
        q = random_config(rng, 2, straight)
        J = np.asarray(fns.jacobian(q))
        dl = np.asarray(fns.length_jacobian(q))
        Jl = np.asarray(fns.actuator_jacobian(q))
        assert Jl.shape == (6, 2 * count)
        for _ in range(4):
            qdot = rng.normal(size=6)
            np.testing.assert_allclose(Jl @ (dl @ qdot), J @ qdot, rtol=1e-6,
                                       atol=1e-6 * np.abs(J @ qdot).max())
        if count == 4:
            # Inconsistent length rates (orthogonal to every achievable one) move nothing.
            u, sv, _ = np.linalg.svd(dl)
            assert np.sum(sv > 1e-9) == 6
            np.testing.assert_allclose(Jl @ u[:, 6:], 0.0, atol=1e-9)


def test_actuator_jacobian_matches_finite_differences_through_untangle():
    spec = {"base": {"position": [0.0, 0.0, 0.1], "rpy": [0.0, 30.0, 10.0]},
            "sections": [section(guides=5), section(angle=60.0, offset=0.011, diameter=0.03)]}
    robot = Robot.from_dict(spec)
    base = pose([0.0, 30.0, 10.0], [0.0, 0.0, 0.1])
    fns = RobotFunctions(robot)
    rng = np.random.default_rng(9)
    for straight in ((), (0,)):
        q = random_config(rng, 2, straight)
        q[:, 1:] *= 0.6
        l0 = doc_lengths(spec, q)              # the doc's lengths, not the module's
        np.testing.assert_allclose(robot.config_from_lengths(l0), q, atol=1e-9)
        # h = 1e-5: near straight the untangle's sqrt(g) makes smaller steps noisy.
        J_fd = fd_tip_jacobian(lambda lengths: fk(robot.config_from_lengths(lengths), base),
                               l0, h=1e-5)
        np.testing.assert_allclose(np.asarray(fns.actuator_jacobian(q)), J_fd,
                                   rtol=1e-5, atol=1e-5 * np.abs(J_fd).max())


def straight_actuator_jacobian(s: float, r: float, angle_deg: float = 0.0) -> np.ndarray:
    """Straight section, continuous model, derived by hand: ``l_i' = s' - s r (kx'
    cos psi_i + ky' sin psi_i)`` gives ``s' = mean(l')``, ``kx' = -2 sum l' cos psi /
    (3 s r)``, ``ky' = -2 sum l' sin psi / (3 s r)``; the tip moves ``(s^2/2 kx', s^2/2
    ky', s')`` and turns by ``(-s ky', s kx', 0)``."""
    cols = []
    for deg in PATTERN_DEG[3]:
        psi = math.radians(deg + angle_deg)
        c, sn = math.cos(psi), math.sin(psi)
        cols.append([-s * c / (3 * r), -s * sn / (3 * r), 1 / 3, 2 * sn / (3 * r),
                     -2 * c / (3 * r), 0.0])
    return np.array(cols).T


@pytest.mark.parametrize("offset", [0.015, 0.005, 0.001])
def test_actuator_jacobian_is_accurate_for_any_cable_offset(offset):
    """``J (dl/dq)^-1`` for one section: a closed form when straight, and ``J`` by finite
    differences times the inverse (LAPACK) of the doc's closed-form ``dl/dq`` when bent.
    The matrix ``dl/dq`` has condition number ~1e3 (15 mm) to ~1e4 (1 mm): a sound solve
    loses at most a few digits of the 16."""
    spec = {"sections": [section(offset=offset, diameter=max(0.004, 2 * offset))]}
    fns = RobotFunctions(Robot.from_dict(spec))
    s = 0.15
    Jl = np.asarray(fns.actuator_jacobian(np.array([[s, 0.0, 0.0]])))
    ref = straight_actuator_jacobian(s, offset)
    np.testing.assert_allclose(Jl, ref, rtol=0, atol=1e-6 * np.abs(ref).max())
    for q in (np.array([[0.2, 3.0, -2.0]]), np.array([[0.25, -8.0, 5.0]])):
        s, kx, ky = q[0]
        dl = np.array([[1 - offset * (kx * math.cos(p) + ky * math.sin(p)),
                        -s * offset * math.cos(p), -s * offset * math.sin(p)]
                       for p in np.radians(PATTERN_DEG[3])])
        ref = np.linalg.solve(dl.T, fd_tip_jacobian(fk, q.ravel()).T).T
        Jl = np.asarray(fns.actuator_jacobian(q))
        np.testing.assert_allclose(Jl, ref, rtol=0, atol=1e-6 * np.abs(ref).max())
