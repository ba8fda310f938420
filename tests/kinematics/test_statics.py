"""Statics (``kinematics.statics``, ``Robot.min_tensions`` / ``shape_from_tensions``).

Every expected number comes from an independent route, typed here from the conventions
doc ("Statics: cables only pull") or derived in this file:

- the published three-cable closed form ``tau_i = F/3 + (2/3) M.e_i`` and its feasibility
  condition ``F >= 2 max_i(-M.e_i)`` (generalised here to ``tau_min > 0``);
- a world-frame free-body balance of the arm distal to the middle of each section, built
  from a separate forward kinematics (matrix exponential of the arc twist), with every
  cable pull, chamber push and lumped weight placed by this file;
- a linear programme of least total force set up from the doc's equations and solved by
  ``scipy.optimize.linprog``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from kin_twist import arc, rpy_deg
from scipy.optimize import linprog

from kinematics import Robot, Statics, StaticsStatus
from kinematics.statics import MASS_POINTS  # the documented lumping: equal points per section

G = np.array([0.0, 0.0, -9.81])

# ------------------------------------------------------------------ independent geometry

PATTERN_DEG = {3: (90.0, 210.0, 330.0), 4: (0.0, 90.0, 180.0, 270.0)}


def psi_of(count: int, angle_deg: float = 0.0) -> list[float]:
    """Actuator angles [rad] typed from the conventions doc (cable 1 on +y for three)."""
    return [math.radians(a + angle_deg) for a in PATTERN_DEG[count]]


def e_of(psi: float) -> np.ndarray:
    return np.array([math.cos(psi), math.sin(psi)])



def base_of(spec: dict) -> np.ndarray:
    T = np.eye(4)
    base = spec.get("base", {})
    T[:3, :3] = rpy_deg(*base.get("rpy", [0.0, 0.0, 0.0]))
    T[:3, 3] = base.get("position", [0.0, 0.0, 0.0])
    return T


def section_starts(spec: dict, q: np.ndarray) -> list[np.ndarray]:
    frames = [base_of(spec)]
    for row in q:
        frames.append(frames[-1] @ arc(*row))
    return frames


# ------------------------------------------------------------------ robot descriptions


def cable_section(count=3, offset=0.015, angle=0.0, tension=(0.0, 60.0), bending=0.08,
                  axial=400.0, rest=0.2, mass=None, central=None, diameter=0.04):
    sec = {
        "length": {"min": 0.1, "max": 0.3},
        "diameter": diameter,
        "actuation": {"kind": "cables", "count": count, "offset": offset, "angle": angle,
                      "tension": {"min": tension[0], "max": tension[1]}},
        "stiffness": {"bending": bending, "axial": axial, "rest_length": rest},
    }
    if mass is not None:
        sec["mass"] = mass
    if central is not None:
        sec["pressure"] = {"min": central[0], "max": central[1], "area": central[2]}
    return sec


def chamber_section(count=3, offset=0.01, angle=0.0, pressure=(0.0, 3e5), area=5e-5,
                    bending=0.02, axial=250.0, rest=0.18, mass=None, diameter=0.03):
    sec = {
        "length": {"min": 0.1, "max": 0.3},
        "diameter": diameter,
        "actuation": {"kind": "chambers", "count": count, "offset": offset, "angle": angle,
                      "pressure": {"min": pressure[0], "max": pressure[1], "area": area}},
        "stiffness": {"bending": bending, "axial": axial, "rest_length": rest},
    }
    if mass is not None:
        sec["mass"] = mass
    return sec


# ------------------------------------------------------------------ free-body balance


def free_body_defects(spec: dict, q: np.ndarray, efforts: np.ndarray, gravity=None,
                      payload: float = 0.0) -> np.ndarray:
    """Cut the arm at the middle of every section; return, per section, the defect of the
    balance of the distal piece ``(d_x, d_y, d_axial)`` in the local frame at the cut.

    Loads on the distal piece (arm beyond the cut plus the distal parts of every cable and
    chamber gas column crossing it), all in world coordinates:
    - each cable crossing the cut (ends in this section or beyond; cables start at the
      base) is pulled back by the proximal cable with force ``-tau t`` at its hole
      ``c + R r (cos psi, sin psi, 0)`` (in the continuous model the cable is parallel to
      the backbone tangent ``t``);
    - each chamber of this section pushes the distal gas column with ``+p a t`` at its
      position, a central chamber with ``+P A t`` on the backbone;
    - weights ``m g / MASS_POINTS`` at arc fractions ``(j + 1/2) / MASS_POINTS`` of every
      section beyond the cut, the payload at the tip.
    The internal moment the proximal material must take is their moment about the cut
    centre; the elastic backbone carries ``EI R (-ky, kx, 0)`` (bending about the local
    x, y axes; torsion and shear are not modelled) and the axial force ``k (s - s0)``.
    """
    secs = spec["sections"]
    n = len(secs)
    starts = section_starts(spec, q)
    g = np.zeros(3) if gravity is None else np.asarray(gravity, float)
    loads = []  # (section, fraction, world point, weight)
    if gravity is not None:
        for k, sec in enumerate(secs):
            m = sec.get("mass", 0.0)
            for j in range(MASS_POINTS):
                f = (j + 0.5) / MASS_POINTS
                T = starts[k] @ arc(f * q[k, 0], q[k, 1], q[k, 2])
                loads.append((k, f, T[:3, 3], g * m / MASS_POINTS))
        loads.append((n - 1, 1.0, starts[-1][:3, 3], g * payload))
    actuators = []  # (section, kind, psi, offset, area, effort)
    i = 0
    for k, sec in enumerate(secs):
        a = sec["actuation"]
        for psi in psi_of(a["count"], a.get("angle", 0.0)):
            area = a["pressure"]["area"] if a["kind"] == "chambers" else None
            actuators.append((k, a["kind"], psi, a["offset"], area, efforts[i]))
            i += 1
    central = {}
    for k, sec in enumerate(secs):
        if "pressure" in sec:
            central[k] = (sec["pressure"]["area"], efforts[i])
            i += 1
    assert i == len(efforts)
    out = []
    for k, sec in enumerate(secs):
        T = starts[k] @ arc(0.5 * q[k, 0], q[k, 1], q[k, 2])
        R, c = T[:3, :3], T[:3, 3]
        t = R[:, 2]
        force, moment = np.zeros(3), np.zeros(3)
        for m, kind, psi, r, area, x in actuators:
            if kind == "cables" and m >= k:
                f = -x * t
            elif kind == "chambers" and m == k:
                f = x * area * t
            else:
                continue
            hole = R @ np.array([r * math.cos(psi), r * math.sin(psi), 0.0])
            force += f
            moment += np.cross(hole, f)
        if k in central:
            force += central[k][0] * central[k][1] * t
        for m, frac, point, w in loads:
            if m > k or (m == k and frac > 0.5):
                force += w
                moment += np.cross(point - c, w)
        stf = sec["stiffness"]
        s, kx, ky = q[k]
        m_local, f_local = R.T @ moment, R.T @ force
        d_bend = m_local[:2] - stf["bending"] * np.array([-ky, kx])
        d_axial = f_local[2] - stf["axial"] * (s - stf["rest_length"])
        out.append([d_bend[0], d_bend[1], d_axial])
    return np.array(out)


def effort_bounds(spec: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(lower, upper, force per unit)`` of the efforts in the doc's order (actuators
    section by section, then central chambers), typed from ``spec``."""
    lo, hi, force = [], [], []
    for sec in spec["sections"]:
        a = sec["actuation"]
        rng = a["tension"] if a["kind"] == "cables" else a["pressure"]
        for _ in range(a["count"]):
            lo.append(rng["min"])
            hi.append(rng["max"])
            force.append(1.0 if a["kind"] == "cables" else a["pressure"]["area"])
    for sec in spec["sections"]:
        if "pressure" in sec:
            lo.append(sec["pressure"]["min"])
            hi.append(sec["pressure"]["max"])
            force.append(sec["pressure"]["area"])
    return np.array(lo), np.array(hi), np.array(force)


def free_body_lp(spec: dict, q: np.ndarray, gravity=None, payload: float = 0.0):
    """``linprog``'s least total force over the free-body balance of this file (affine in
    the efforts, so its rows come from the defects of zero and of unit efforts), pressures
    in kPa for conditioning: its result, with ``x`` back in N and Pa."""
    lo, hi, force = effort_bounds(spec)
    unit = np.where(force == 1.0, 1.0, 1e3)
    nx = len(lo)
    d0 = free_body_defects(spec, q, np.zeros(nx), gravity, payload).ravel()
    M = np.column_stack([free_body_defects(spec, q, unit[j] * np.eye(nx)[j], gravity,
                                           payload).ravel() - d0 for j in range(nx)])
    lp = linprog(force * unit, A_eq=M, b_eq=-d0, method="highs",
                 bounds=list(zip(lo / unit, hi / unit, strict=True)))
    if lp.status == 0:
        lp.x = lp.x * unit
    return lp


# ------------------------------------------------------------------ closed forms


def three_cable_closed_form(F: float, M: np.ndarray, psis: list[float]) -> np.ndarray:
    """Conventions doc: ``tau_i = F/3 + (2/3) M.e_i``."""
    return np.array([F / 3.0 + 2.0 / 3.0 * M @ e_of(p) for p in psis])


def least_force_three(M: np.ndarray, psis: list[float], tau_min: float) -> float:
    """Smallest ``F`` with every ``tau_i >= tau_min``: ``3 tau_min + 2 max_i(-M.e_i)``
    (the doc's ``F >= 2 max(-M.e)`` for ``tau_min = 0``)."""
    return 3.0 * tau_min + 2.0 * max(-(M @ e_of(p)) for p in psis)


# ================================================================== inverse statics


STATICS_CACHE: dict = {}


def single_section_statics(angle: float, tmax: float) -> tuple[dict, Statics]:
    key = (angle, tmax)
    if key not in STATICS_CACHE:
        spec = {"sections": [cable_section(angle=angle, tension=(0.0, tmax))]}
        STATICS_CACHE[key] = (spec, Statics(Robot.from_dict(spec)))
    return STATICS_CACHE[key]


@settings(max_examples=60, deadline=None)
@given(s=st.floats(0.11, 0.215), kappa=st.floats(0.0, 6.0),
       phi=st.floats(-math.pi, math.pi), angle=st.sampled_from([0.0, 60.0, -35.0]),
       tmax=st.sampled_from([60.0, 15.0]))
def test_three_cables_match_published_closed_form(s, kappa, phi, angle, tmax):
    spec, statics = single_section_statics(angle, tmax)
    sec = spec["sections"][0]
    r, EI = sec["actuation"]["offset"], sec["stiffness"]["bending"]
    k, s0 = sec["stiffness"]["axial"], sec["stiffness"]["rest_length"]
    psis = psi_of(3, angle)
    F = k * (s0 - s)                          # axial: sum tau + k (s - s0) = 0
    M = EI * kappa * np.array([math.cos(phi), math.sin(phi)]) / r
    expected = three_cable_closed_form(F, M, psis)
    # a closed-form tension of -1e-16 (rounding of an exact 0) needs no push
    need_push = [i for i in range(3) if expected[i] < -1e-9]
    too_high = [i for i in range(3) if expected[i] > tmax]
    # Stay away from the feasibility boundary (the LP tolerance decides there).
    assume(min(abs(F - least_force_three(M, psis, 0.0)), *np.abs(expected - tmax)) > 1e-4)
    assert (F >= least_force_three(M, psis, 0.0)) == (not need_push)

    q = np.array([[s, kappa * math.cos(phi), kappa * math.sin(phi)]])
    res = statics.min_efforts(q)
    # Unique solution (3 equations, 3 unknowns): the closest one when infeasible too.
    np.testing.assert_allclose(res.tensions, expected, rtol=1e-7, atol=1e-7)
    if need_push or too_high:
        assert res.status is StaticsStatus.INFEASIBLE and not res.feasible
        for i in range(3):
            named = [v for v in res.violations if v.startswith(f"section 1 cable {i + 1} ")]
            if i in need_push:
                assert len(named) == 1 and "push" in named[0]
            elif i in too_high:
                assert len(named) == 1 and "above max" in named[0]
            else:
                assert named == []
    else:
        assert res.feasible, res.message
        assert res.violations == ()


def test_infeasible_shape_names_the_cable_that_would_push():
    robot = Robot.from_dict({"sections": [cable_section()]})
    EI, r, k = 0.08, 0.015, 400.0
    # Bend toward phi = 30 deg: cable 2 (210 deg) is on the outside, M.e_2 = -|M|.
    kappa, phi = 2.0, math.radians(30.0)
    m = EI * kappa / r
    F = m                                      # below the needed 2 |M|
    s = 0.2 - F / k
    q = np.array([[s, kappa * math.cos(phi), kappa * math.sin(phi)]])
    res = robot.min_tensions(q)
    assert not res.feasible
    assert "section 1 cable 2" in res.message and "push" in res.message
    assert "cable 1" not in res.message and "cable 3" not in res.message
    # Closest solution = the unique solution of the balance, tau_2 = F/3 - 2m/3 = -m/3.
    np.testing.assert_allclose(res.tensions, [2 * m / 3, -m / 3, 2 * m / 3], rtol=1e-9)
    # Just enough compression (F = 2|M| + margin) makes it feasible with cable 2 ~ slack.
    q_ok = np.array([[0.2 - (2 * m + 0.03) / k, q[0, 1], q[0, 2]]])
    ok = robot.min_tensions(q_ok)
    assert ok.feasible, ok.message
    np.testing.assert_allclose(ok.tensions[1], 0.01, atol=1e-9)


def test_shortfall_is_the_force_outside_the_ranges():
    """The shape of the test above: cable 2 would push with m/3, the others are in range;
    with just enough compression nothing is outside."""
    robot = Robot.from_dict({"sections": [cable_section()]})
    statics = Statics(robot)
    m = 0.08 * 2.0 / 0.015
    kx, ky = 2.0 * math.cos(math.radians(30.0)), 2.0 * math.sin(math.radians(30.0))
    assert statics.shortfall(np.array([[0.2 - m / 400.0, kx, ky]])) == \
        pytest.approx(m / 3, rel=1e-9)
    assert statics.shortfall(np.array([[0.2 - (2 * m + 0.03) / 400.0, kx, ky]])) == 0.0
    # with 5 N cables the two pulling 2 m / 3 = 7.1 N are over by 2.1 N each as well
    weak = Statics(Robot.from_dict({"sections": [cable_section(tension=(0.0, 5.0))]}))
    assert weak.shortfall(np.array([[0.2 - m / 400.0, kx, ky]])) == \
        pytest.approx(m / 3 + 2 * (2 * m / 3 - 5.0), rel=1e-9)


def test_infeasible_distal_section_is_named_with_its_section():
    spec = {"sections": [cable_section(), cable_section(angle=0.0)]}
    robot = Robot.from_dict(spec)
    EI, r, k = 0.08, 0.015, 400.0
    m = EI * 1.5 / r
    # Section 2 at its rest length (F_2 = 0) bent toward -y: its cable 1 (+y) must push.
    q2 = [0.2, 0.0, -1.5]
    M2 = np.array([0.0, -m])
    tau2 = three_cable_closed_form(0.0, M2, psi_of(3))
    # Section 1 straight: its cables cancel section 2's moment, total force k (s0 - s1).
    F1 = 3 * m
    tau1 = three_cable_closed_form(F1, -M2, psi_of(3))
    q = np.array([[0.2 - F1 / k, 0.0, 0.0], q2])
    res = robot.min_tensions(q)
    assert not res.feasible
    assert len(res.violations) == 1
    assert res.violations[0].startswith("section 2 cable 1 ") and "push" in res.violations[0]
    np.testing.assert_allclose(res.tensions, np.r_[tau1, tau2], rtol=1e-8, atol=1e-9)


@pytest.mark.parametrize(
    "q, tau_min, p_min",
    [
        ([0.215, 3.0, -2.0], 0.0, 0.0),      # extended: the chamber both extends and
        ([0.205, -1.0, 4.0], 0.5, 0.0),      # balances the cables' compression
        ([0.17, 0.5, 0.2], 0.0, 2000.0),     # compressed hard: the chamber's minimum binds
        ([0.2, 0.0, 0.0], 0.25, 1000.0),
    ],
)
def test_central_chamber_least_total_force(q, tau_min, p_min):
    area, EI, r, k, s0 = 6e-4, 0.08, 0.015, 400.0, 0.2
    spec = {"sections": [cable_section(tension=(tau_min, 60.0),
                                       central=(p_min, 2e5, area))]}
    robot = Robot.from_dict(spec)
    s, kx, ky = q
    psis = psi_of(3)
    M = EI * np.array([kx, ky]) / r
    # Axial: sum tau + k (s - s0) = P A with P >= p_min, so F >= k (s0 - s) + A p_min; the
    # cost sum tau + P A = 2 F + k (s - s0) grows with F: the least feasible F wins.
    F = max(least_force_three(M, psis, tau_min), k * (s0 - s) + area * p_min)
    tau = three_cable_closed_form(F, M, psis)
    P = (F + k * (s - s0)) / area
    res = robot.min_tensions(np.array([q]))
    assert res.feasible, res.message
    np.testing.assert_allclose(res.tensions, tau, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(res.central_pressures, [P], rtol=1e-7, atol=1e-4)
    np.testing.assert_allclose(res.efforts, np.r_[tau, P], rtol=1e-7, atol=1e-4)
    assert tau.min() >= tau_min - 1e-9
    if F > k * (s0 - s) + area * p_min + 1e-9:
        assert np.isclose(tau.min(), tau_min)  # one cable at its minimum


def test_four_cables_least_force_matches_linprog():
    """Two sections of four cables, central chambers in both, ``tau_min > 0``."""
    area = (6e-4, 3e-4)
    spec = {"sections": [
        cable_section(count=4, offset=0.015, tension=(0.3, 60.0), central=(0.0, 3e5, area[0])),
        cable_section(count=4, offset=0.011, angle=45.0, tension=(0.2, 40.0), bending=0.03,
                      axial=300.0, rest=0.18, central=(500.0, 3e5, area[1]), diameter=0.03),
    ]}
    robot = Robot.from_dict(spec)
    statics = Statics(robot)
    secs = spec["sections"]
    r = [sec["actuation"]["offset"] for sec in secs]
    EI = [sec["stiffness"]["bending"] for sec in secs]
    kax = [sec["stiffness"]["axial"] for sec in secs]
    s0 = [sec["stiffness"]["rest_length"] for sec in secs]
    psis = psi_of(4, 0.0) + psi_of(4, 45.0)
    owner = [0] * 4 + [1] * 4
    lo = [0.3] * 4 + [0.2] * 4 + [0.0, 500.0]
    hi = [60.0] * 4 + [40.0] * 4 + [3e5, 3e5]
    rng = np.random.default_rng(7)
    for _ in range(6):
        q = np.column_stack([rng.uniform(0.16, 0.24, 2), rng.uniform(-5, 5, 2),
                             rng.uniform(-5, 5, 2)])
        # Unknowns: 8 tensions, P1, P2 (scaled to kPa for conditioning).
        A_eq, b_eq = [], []
        for k in range(2):
            rows = np.zeros((3, 10))
            for j in range(8):
                if owner[j] >= k:              # cables ending in section k or beyond
                    rows[:2, j] = r[owner[j]] * e_of(psis[j])
                    rows[2, j] = 1.0
            rows[2, 8 + k] = -area[k] * 1e3
            A_eq.append(rows)
            b_eq += [EI[k] * q[k, 1], EI[k] * q[k, 2], -kax[k] * (q[k, 0] - s0[k])]
        cost = np.r_[np.ones(8), area[0] * 1e3, area[1] * 1e3]
        bounds = [(a, b) for a, b in zip(lo[:8], hi[:8], strict=True)]
        bounds += [(lo[8] / 1e3, hi[8] / 1e3), (lo[9] / 1e3, hi[9] / 1e3)]
        lp = linprog(cost, A_eq=np.vstack(A_eq), b_eq=b_eq, bounds=bounds, method="highs")
        res = statics.min_efforts(q)
        if lp.status != 0:
            assert not res.feasible
            continue
        assert res.feasible, res.message
        ours = np.r_[lp.x[:8], lp.x[8:] * 1e3]
        total = lambda x: x[:8].sum() + area[0] * x[8] + area[1] * x[9]  # noqa: E731
        np.testing.assert_allclose(total(res.efforts), total(ours), rtol=1e-7)
        # Unique optimum: each pair of opposite cables has its slacker one at tau_min.
        np.testing.assert_allclose(res.efforts[:8], ours[:8], rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(res.efforts[8:], ours[8:], rtol=1e-6, atol=1e-2)


def test_four_cables_per_section_tie_at_least_squares_and_match_linprog():
    """Three sections of four cables and no central chamber (the trunk's layout): a
    section's own tensions sum to what its axial balance fixes, so the least total force
    ties along the trade of its opposite pairs, ``(1, -1, 1, -1)``. Held / not held and
    the total force agree with the free body's LP; every held row balances the free body
    and, section by section, has the least sum of squared tensions along the trade that
    the bounds allow (orthogonal to it, or at the end of the trade's range)."""
    spec = {"sections": [
        cable_section(count=4, offset=0.02, tension=(0.5, 50.0), bending=0.1, axial=800.0,
                      rest=0.22),
        cable_section(count=4, offset=0.016, angle=45.0, tension=(0.4, 40.0), bending=0.05,
                      axial=600.0, rest=0.2, diameter=0.035),
        cable_section(count=4, offset=0.012, angle=10.0, tension=(0.3, 30.0), bending=0.03,
                      axial=400.0, rest=0.18, diameter=0.03),
    ]}
    robot = Robot.from_dict(spec)
    statics = Statics(robot)
    lo, hi, _ = effort_bounds(spec)
    rng = np.random.default_rng(11)
    free = np.stack([rng.uniform(0.12, 0.2, (30, 3)), rng.uniform(-6, 6, (30, 3)),
                     rng.uniform(-6, 6, (30, 3))], axis=-1)  # (30, sections, (s, kx, ky))
    qs = np.concatenate([free,
                         np.stack([statics.shape_from_efforts(rng.uniform(lo, hi))
                                   for _ in range(20)])])
    results = statics.batch(qs)
    verdicts = [res.feasible for res in results]
    assert 0 < sum(verdicts) < len(qs)  # both outcomes exercised
    assert [n for n, _ in statics.unheld(qs)] == [n for n, v in enumerate(verdicts) if not v]
    trade = np.array([1.0, -1.0, 1.0, -1.0])
    ends = 0
    for q, res in zip(qs, results, strict=True):
        lp = free_body_lp(spec, q)
        assert res.feasible == (lp.status == 0)
        if not res.feasible:
            assert any("section" in v for v in res.violations)
            continue
        x = res.efforts
        assert np.abs(free_body_defects(spec, q, x)).max() < 1e-6
        assert x.sum() == pytest.approx(lp.x.sum(), rel=1e-9, abs=1e-9)
        assert np.all(x >= lo - 1e-9) and np.all(x <= hi + 1e-9)
        for k in range(3):
            own = slice(4 * k, 4 * k + 4)
            up = np.where(trade > 0, hi[own] - x[own], x[own] - lo[own]).min()
            down = np.where(trade > 0, x[own] - lo[own], hi[own] - x[own]).min()
            # d/dt |x + t trade|^2 = 2 x.trade: zero inside, pointing out at an end
            slope = x[own] @ trade
            assert (abs(slope) < 1e-7 or (slope < 0 and up < 1e-7)
                    or (slope > 0 and down < 1e-7)), (slope, up, down)
            ends += up < 1e-7 or down < 1e-7
    assert 0 < ends  # an end of a trade's range exercised


# ================================================================== forward statics


def test_forward_statics_without_gravity_closed_form():
    spec = {"sections": [
        cable_section(offset=0.015, bending=0.08, axial=400.0, rest=0.2),
        cable_section(offset=0.011, angle=60.0, bending=0.03, axial=300.0, rest=0.19,
                      diameter=0.03),
    ]}
    robot = Robot.from_dict(spec)
    rng = np.random.default_rng(11)
    for _ in range(5):
        tau = rng.uniform(0.0, 8.0, 6)
        q = robot.shape_from_tensions(tau)
        psis = psi_of(3, 0.0) + psi_of(3, 60.0)
        r = [0.015] * 3 + [0.011] * 3
        owner = [0] * 3 + [1] * 3
        for k, (EI, kax, s0) in enumerate([(0.08, 400.0, 0.2), (0.03, 300.0, 0.19)]):
            crossing = [j for j in range(6) if owner[j] >= k]
            vec = sum(r[j] * tau[j] * e_of(psis[j]) for j in crossing)
            kappa = np.linalg.norm(vec) / EI           # kappa = r |sum tau e| / EI
            phi = math.atan2(vec[1], vec[0])           # phi = angle of sum tau e
            s = s0 - sum(tau[j] for j in crossing) / kax
            np.testing.assert_allclose(q[k], [s, kappa * math.cos(phi), kappa * math.sin(phi)],
                                       rtol=1e-10, atol=1e-12)
            polar = Robot.polar_from_config(q)[k]
            np.testing.assert_allclose(polar[1], kappa, rtol=1e-10)
            assert abs(math.remainder(polar[2] - phi, 2 * math.pi)) < 1e-9
        # Additional (round trip): the unique inverse gives the tensions back.
        np.testing.assert_allclose(robot.min_tensions(q).tensions, tau, rtol=1e-7, atol=1e-7)


def test_pulled_cable_bends_toward_itself():
    robot = Robot.from_dict({"sections": [cable_section()]})
    for i, psi in enumerate(psi_of(3)):
        tau = np.zeros(3)
        tau[i] = 5.0
        s, kx, ky = robot.shape_from_tensions(tau)[0]
        np.testing.assert_allclose([kx, ky], 0.015 * 5.0 / 0.08 * e_of(psi), rtol=1e-10)
        np.testing.assert_allclose(s, 0.2 - 5.0 / 400.0, rtol=1e-12)


def test_central_chamber_pressure_extends_the_section():
    area, k, s0, EI, r = 6e-4, 400.0, 0.2, 0.08, 0.015
    spec = {"sections": [cable_section(central=(5000.0, 2e5, area))]}
    robot = Robot.from_dict(spec)
    tau = np.array([1.0, 2.0, 0.5])
    vec = sum(r * t * e_of(p) for t, p in zip(tau, psi_of(3), strict=True))
    for P in (0.0, 3e4, 1.2e5):
        q = robot.shape_from_tensions(tau, pressures=[P])
        np.testing.assert_allclose(q[0], [s0 + (P * area - tau.sum()) / k, *(vec / EI)],
                                   rtol=1e-10, atol=1e-12)
    q = robot.shape_from_tensions(tau)  # None: the chamber at its minimum pressure
    np.testing.assert_allclose(q[0, 0], s0 + (5000.0 * area - tau.sum()) / k, rtol=1e-12)
    assert robot.shape_from_tensions(tau, pressures=[1.2e5])[0, 0] > s0


def test_chamber_bends_away_from_itself_and_extends():
    a, r, EI, k, s0 = 5e-5, 0.01, 0.02, 250.0, 0.18
    robot = Robot.from_dict({"sections": [chamber_section()]})
    p = 1e5
    for i, psi in enumerate(psi_of(3)):
        pressures = np.zeros(3)
        pressures[i] = p
        s, kx, ky = robot.shape_from_tensions(pressures)[0]
        np.testing.assert_allclose([kx, ky], -r * a * p / EI * e_of(psi), rtol=1e-10)
        np.testing.assert_allclose(s, s0 + a * p / k, rtol=1e-12)
    s, kx, ky = robot.shape_from_tensions([p, 0.0, 0.0])[0]
    assert ky < 0 and abs(kx) < 1e-12          # chamber 1 on +y pushes the arc to -y


def test_chamber_min_pressures_closed_form_and_cannot_compress():
    a, r, EI, k, s0 = 5e-5, 0.01, 0.02, 250.0, 0.18
    robot = Robot.from_dict({"sections": [chamber_section()]})
    psis = psi_of(3)
    kappa, phi = 3.0, math.radians(90.0)    # toward +y: chambers 2 and 3 push hardest
    # Push forces f_i = a p_i: -r sum f e = EI kappa, sum f = k (s - s0): the same closed
    # form with M' = -EI kappa e_phi / r; feasible iff F >= 2 max(-M'.e) = 12 N here.
    Mp = -EI * kappa * e_of(phi) / r
    assert least_force_three(Mp, psis, 0.0) == pytest.approx(12.0)
    for F, feasible in ((15.0, True), (12.0 + 1e-3, True), (9.0, False)):
        s = s0 + F / k
        f = three_cable_closed_form(F, Mp, psis)
        res = robot.min_tensions(np.array([[s, 0.0, kappa]]))
        np.testing.assert_allclose(res.efforts, f / a, rtol=1e-7, atol=1e-2)
        assert res.feasible == feasible, res.message
        if not feasible:
            assert len(res.violations) == 1
            assert res.violations[0].startswith("section 1 chamber 1 ")
    np.testing.assert_allclose(three_cable_closed_form(15.0, Mp, psis), [1.0, 7.0, 7.0])
    # Shorter than rest: chambers would have to pull.
    bad = robot.min_tensions(np.array([[s0 - 0.01, 0.0, 0.0]]))
    assert not bad.feasible
    assert all(v.startswith("section 1 chamber ") and "go below" in v for v in bad.violations)
    assert len(bad.violations) == 3
    np.testing.assert_allclose(bad.efforts, -k * 0.01 / 3 / a * np.ones(3), rtol=1e-7)


# ================================================================== gravity


def test_horizontal_section_droops_and_is_in_equilibrium():
    mass, payload, EI = 0.12, 0.05, 0.08
    spec = {"base": {"position": [0.0, 0.0, 0.5], "rpy": [0.0, 90.0, 0.0]},  # arm along +x
            "sections": [cable_section(mass=mass)]}
    robot = Robot.from_dict(spec)
    np.testing.assert_allclose(base_of(spec)[:3, 2], [1.0, 0.0, 0.0], atol=1e-15)
    zero = np.zeros(3)
    q = robot.shape_from_tensions(zero, gravity=G, payload_mass=payload)
    s, kx, ky = q[0]
    tip = section_starts(spec, q)[-1][:3, 3]
    np.testing.assert_allclose(robot.tip_transform(q)[:3, 3], tip, atol=1e-12)
    assert tip[2] < 0.5 - 0.005                # droops by millimetres, not by round-off
    assert abs(tip[1]) < 1e-12
    # Local x of the base frame is world -z: drooping is positive kx, no ky.
    assert kx > 0 and abs(ky) < 1e-12
    np.testing.assert_allclose(free_body_defects(spec, q, zero, G, payload), 0.0, atol=1e-10)
    # Small-deflection estimate at the middle: M = g (m_p s/2 + m/4 (s/8 + 3s/8)).
    m_mid = 9.81 * (payload * s / 2 + mass / 4 * (s / 8 + 3 * s / 8))
    assert kx == pytest.approx(m_mid / EI, rel=0.05)
    # Additional: the zero efforts are what the inverse needs for this shape.
    back = robot.min_tensions(q, gravity=G, payload_mass=payload)
    assert back.feasible
    np.testing.assert_allclose(back.tensions, zero, atol=1e-7)


MIXED = {
    "base": {"position": [0.1, -0.2, 0.3], "rpy": [20.0, -30.0, 40.0]},
    "sections": [
        cable_section(angle=10.0, tension=(0.0, 200.0), mass=0.03, central=(0.0, 2e5, 6e-4)),
        cable_section(count=4, offset=0.011, angle=45.0, tension=(0.2, 100.0), bending=0.03,
                      axial=300.0, rest=0.2, mass=0.02, diameter=0.03),
        chamber_section(angle=-20.0, mass=0.01),
    ],
}
MIXED_GRAVITY = np.array([1.0, -2.0, -9.5])


@pytest.fixture(scope="module")
def mixed():
    robot = Robot.from_dict(MIXED)
    return robot, Statics(robot, MIXED_GRAVITY, 0.01)


def test_free_body_balance_of_min_efforts_in_3d(mixed):
    _, statics = mixed
    x0 = np.array([3, 1, 0.5, 1, 0.3, 0.2, 2.0, 0, 1e5, 5e4, 2e4])
    q = statics.shape_from_efforts(x0)
    assert np.abs(q[:, 1:]).max() > 0.5         # a genuinely bent 3-D shape
    # The efforts that produced q balance it (forward statics) ...
    scale = np.array([0.1, 0.1, 10.0])
    defect = free_body_defects(MIXED, q, x0, MIXED_GRAVITY, 0.01)
    np.testing.assert_allclose(defect / scale, 0.0, atol=1e-9)
    # ... and so do the least-force efforts of the inverse, which cost no more.
    res = statics.min_efforts(q)
    assert res.feasible, res.message
    defect = free_body_defects(MIXED, q, res.efforts, MIXED_GRAVITY, 0.01)
    np.testing.assert_allclose(defect / scale, 0.0, atol=1e-9)
    fpu = np.r_[np.ones(7), 5e-5 * np.ones(3), 6e-4]
    assert fpu @ res.efforts <= fpu @ x0 + 1e-9
    lay = statics.layout
    assert np.all(res.efforts >= lay.lower - 1e-9) and np.all(res.efforts <= lay.upper + 1e-9)


@pytest.mark.parametrize("load", ["gravity", "none"])
def test_residual_is_the_free_body_defect_for_any_efforts(mixed, load):
    """``A x - b(q)`` equals the free-body defect rotated: ``d = (-res_y, res_x, -res_z)``
    for arbitrary shapes and efforts, not only at equilibrium."""
    robot, statics = mixed
    gravity, payload = (MIXED_GRAVITY, 0.01) if load == "gravity" else (None, 0.0)
    if load == "none":
        statics = Statics(robot)
    rng = np.random.default_rng(3)
    for trial in range(5):
        q = np.column_stack([rng.uniform(0.12, 0.28, 3), rng.uniform(-8, 8, 3),
                             rng.uniform(-8, 8, 3)])
        if trial == 0:
            q[1, 1:] = 0.0                      # one exactly straight section
        x = np.r_[rng.uniform(0, 20, 7), rng.uniform(0, 3e5, 3), rng.uniform(0, 2e5)]
        res = statics.residual(q, x).reshape(3, 3)
        d = free_body_defects(MIXED, q, x, gravity, payload)
        np.testing.assert_allclose(d, np.column_stack([-res[:, 1], res[:, 0], -res[:, 2]]),
                                   rtol=1e-10, atol=1e-11)


@pytest.mark.parametrize("kind", ["square", "mixed"])
def test_batched_efforts_balance_and_agree_with_the_lp(kind, mixed):
    """:meth:`Statics.held_efforts` (closed form where ``A`` is square, block LPs of
    ``BLOCK`` configurations where not: 40 of them, so the last block is padded): every row
    it holds balances the free body built in this file with the least total force, and
    held / not held agrees with the free body's own LP (:func:`free_body_lp`)."""
    if kind == "square":
        spec = {"sections": [cable_section(axial=3000.0, rest=0.22),
                             cable_section(angle=60.0, offset=0.011, axial=3000.0, rest=0.22,
                                           tension=(0.0, 40.0))]}
        robot = Robot.from_dict(spec)
        statics, gravity, payload = Statics(robot), None, 0.0
        assert statics.A.shape[0] == statics.A.shape[1]
    else:
        spec, (robot, statics), gravity, payload = MIXED, mixed, MIXED_GRAVITY, 0.01
    rng = np.random.default_rng(4)
    n = robot.n_sections
    s = rng.uniform(0.17, 0.23, (40, n))
    kappa, phi = rng.uniform(0.0, 4.0, (40, n)), rng.uniform(-np.pi, np.pi, (40, n))
    qs = np.stack([s, kappa * np.cos(phi), kappa * np.sin(phi)], axis=-1)
    efforts = statics.held_efforts(qs)
    assert efforts.shape == (40, statics.A.shape[1])
    held = np.isfinite(efforts).all(axis=1)
    assert held.any() and (~held).any()  # both outcomes exercised
    force = statics.layout.force_per_unit
    for q, x, ok in zip(qs, efforts, held, strict=True):
        lp = free_body_lp(spec, q, gravity, payload)
        assert ok == (lp.status == 0)
        assert ok == statics.min_efforts(q).feasible
        if ok:
            defect = free_body_defects(spec, q, x, gravity, payload)
            assert np.abs(defect).max() < 1e-6
            # the least total force, as the free body's own LP finds it
            assert force @ x == pytest.approx(force @ lp.x, rel=1e-6, abs=1e-6)
    # 34: a full block and two configurations on their own (fewer than BLOCK_MIN)
    part = statics.held_efforts(qs[:34])
    np.testing.assert_array_equal(np.isfinite(part).all(axis=1), held[:34])
    np.testing.assert_allclose(part[held[:34]] @ force, efforts[held][:int(held[:34].sum())]
                               @ force, rtol=1e-6, atol=1e-6)
    # unheld: the configurations the LP does not hold, with its messages
    unheld = statics.unheld(qs)
    assert [n for n, _ in unheld] == list(np.flatnonzero(~held))
    for n, res in unheld:
        assert not res.feasible and res.violations == statics.min_efforts(qs[n]).violations
    # no configurations: empty answers, not a degenerate CasADi map
    assert statics.batch(qs[:0]) == [] and statics.unheld(qs[:0]) == []
    assert statics.held_efforts(qs[:0]).shape == (0, statics.A.shape[1])


def test_min_tension_reads_cables_only_and_skips_unheld_rows(mixed):
    _, statics = mixed
    lay = statics.layout
    cables = [j for j, u in enumerate(lay.units) if u == "N"]
    assert 0 < len(cables) < len(lay.units)  # cables and chambers both present
    efforts = np.full((3, len(lay.units)), 7.0)
    efforts[0, cables[1]] = 2.5
    efforts[1] = np.nan                              # a configuration nothing holds
    efforts[2, next(j for j in range(len(lay.units)) if j not in cables)] = 0.1  # a pressure
    assert lay.min_tension(efforts) == 2.5
    assert math.isnan(lay.min_tension(np.full((2, len(lay.units)), np.nan)))
