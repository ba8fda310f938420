"""One section's actuators: ``kinematics.actuators`` against geometric cable paths (guide
holes placed from backbone frames, offset curves integrated along the backbone ODE) and the
formulas of the seed's eq. (1), as printed and as corrected in the conventions doc."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from kin_reference import (
    FOUR_CABLES_DEG,
    THREE_CABLES_DEG,
    chord_cable_length,
    continuous_cable_length,
    corrected_eq1,
    corrected_four,
    seed_eq1,
    wrap_angle,
)
from kin_strategies import cable_arcs

from kinematics import actuators

R_OFF = 0.015


def own_angles(count: int, angle: float = 0.0) -> list[float]:
    """Cable angles typed from the conventions doc, rotated by the pattern angle [rad]."""
    deg = THREE_CABLES_DEG if count == 3 else FOUR_CABLES_DEG
    return [math.radians(d) + angle for d in deg]


def geometric_lengths(s, kappa, phi, r=R_OFF, count=3, segments=None, angle=0.0):
    """Each cable's length from guide holes (``segments`` = n) or the integrated offset
    curve (``segments`` None) of the arc ``(s, kappa, phi)``."""
    q = np.array([[s, kappa * math.cos(phi), kappa * math.sin(phi)]])
    if segments is None:
        return np.array([continuous_cable_length(q, psi, r, last=0)
                         for psi in own_angles(count, angle)])
    return np.array([chord_cable_length(q, psi, r, [segments], last=0)
                     for psi in own_angles(count, angle)])


ARCS_BENT = [
    (0.2, 5.0, 0.4),
    (0.25, 8.0, 2.2),  # second quadrant
    (0.3, 3.0, -2.0),  # third quadrant
    (0.15, 12.0, -0.7),
    (0.2, 0.5, math.pi),
]
ARCS = [(0.2, 0.0, 0.0), *ARCS_BENT]


def test_actuator_angles_are_the_documented_patterns():
    np.testing.assert_allclose(actuators.actuator_angles(3), np.radians([90, 210, 330]), atol=1e-15)
    np.testing.assert_allclose(actuators.actuator_angles(4), np.radians([0, 90, 180, 270]),
                               atol=1e-15)
    np.testing.assert_allclose(actuators.actuator_angles(3, math.pi / 3),
                               np.radians([150, 270, 390]), atol=1e-15)
    with pytest.raises(ValueError):
        actuators.actuator_angles(5)


@pytest.mark.parametrize("angle", [0.0, math.pi / 3, -1.0])
@pytest.mark.parametrize("segments", [1, 2, 8])
@pytest.mark.parametrize("count", [3, 4])
@pytest.mark.parametrize("arc", ARCS)
def test_chord_lengths_equal_guide_hole_distances(arc, count, segments, angle):
    got = actuators.arc_to_lengths(*arc, R_OFF, count=count, segments=segments, angle=angle)
    assert got.shape == (count,)
    np.testing.assert_allclose(got, geometric_lengths(*arc, count=count, segments=segments,
                                                      angle=angle), rtol=0, atol=1e-14)


@pytest.mark.parametrize("angle", [0.0, math.pi / 3])
@pytest.mark.parametrize("count", [3, 4])
@pytest.mark.parametrize("arc", ARCS)
def test_continuous_lengths_equal_integrated_offset_curve(arc, count, angle):
    got = actuators.arc_to_lengths(*arc, R_OFF, count=count, angle=angle)
    np.testing.assert_allclose(got, geometric_lengths(*arc, count=count, angle=angle),
                               rtol=0, atol=1e-10)


def test_continuous_lengths_are_the_limit_of_many_guides():
    # Richardson extrapolation of guide-hole sums with n and 2n segments (error O(1/n^4)).
    s, kappa, phi = 0.25, 8.0, 2.2
    coarse = geometric_lengths(s, kappa, phi, segments=400)
    fine = geometric_lengths(s, kappa, phi, segments=800)
    limit = (4 * fine - coarse) / 3
    np.testing.assert_allclose(actuators.arc_to_lengths(s, kappa, phi, R_OFF), limit,
                               rtol=0, atol=1e-11)


def test_bending_shortens_the_cable_on_the_inside():
    # phi points toward the shortened cable: bending toward +y (cable 1 at 90 deg).
    lengths = actuators.arc_to_lengths(0.2, 5.0, math.pi / 2, R_OFF)
    assert lengths[0] < 0.2 < lengths[1]
    assert lengths[1] == pytest.approx(lengths[2], abs=1e-15)


@settings(max_examples=60, deadline=None)
@given(cable_arcs(), st.sampled_from([3, 4]), st.integers(min_value=1, max_value=9),
       st.floats(min_value=-math.pi, max_value=math.pi))
def test_property_chord_lengths_equal_guide_holes(arc, count, segments, angle):
    got = actuators.arc_to_lengths(*arc, R_OFF, count=count, segments=segments, angle=angle)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, geometric_lengths(*arc, count=count, segments=segments,
                                                      angle=angle), rtol=0, atol=1e-14)


# ---------------------------------------------------------------- lengths -> arc


def _assert_arc(got, expected, tol):
    s, kappa, phi = (float(v) for v in got)
    s0, k0, p0 = expected
    assert s == pytest.approx(s0, rel=tol, abs=tol)
    assert kappa == pytest.approx(k0, rel=tol, abs=tol)
    if k0 > 0:
        assert abs(wrap_angle(phi - p0)) < tol * max(1.0, 1.0 / (k0 * s0))
    assert -math.pi <= phi <= math.pi


# Exactly straight arcs are covered by test_lengths_to_arc_straight_is_exact and
# test_lengths_to_arc_near_straight_keeps_precision.
@pytest.mark.parametrize("angle", [0.0, math.pi / 3, 2.5])
@pytest.mark.parametrize("segments", [1, 3, 8])
@pytest.mark.parametrize("count", [3, 4])
@pytest.mark.parametrize("arc", ARCS_BENT)
def test_lengths_to_arc_recovers_arc_from_guide_holes(arc, count, segments, angle):
    lengths = geometric_lengths(*arc, count=count, segments=segments, angle=angle)
    got = actuators.lengths_to_arc(lengths, R_OFF, segments=segments, angle=angle)
    _assert_arc(got, arc, 1e-11)


@pytest.mark.parametrize("angle", [0.0, math.pi / 3])
@pytest.mark.parametrize("count", [3, 4])
@pytest.mark.parametrize("arc", ARCS_BENT)
def test_lengths_to_arc_recovers_arc_from_integrated_offset_curves(arc, count, angle):
    lengths = geometric_lengths(*arc, count=count, angle=angle)
    got = actuators.lengths_to_arc(lengths, R_OFF, angle=angle)
    _assert_arc(got, arc, 1e-8)


@pytest.mark.parametrize("segments", [None, 1, 7])
@pytest.mark.parametrize("count", [3, 4])
def test_lengths_to_arc_straight_is_exact(count, segments):
    s = 0.23
    lengths = (geometric_lengths(s, 0.0, 0.0, count=count, segments=segments)
               if segments is not None else np.full(count, s))
    assert np.all(lengths == lengths[0])  # straight guide holes give identical cables
    got_s, kappa, phi = actuators.lengths_to_arc(lengths, R_OFF, segments=segments, angle=0.4)
    assert kappa == 0.0 and phi == 0.0
    assert got_s == pytest.approx(s, rel=1e-15, abs=0)


@settings(max_examples=80, deadline=None)
@given(st.floats(min_value=0.1, max_value=0.3),
       st.lists(st.floats(min_value=-0.004, max_value=0.004), min_size=3, max_size=3),
       st.sampled_from([None, 2, 5]))
def test_property_corrected_eq1_typed_from_doc_agrees(base, deltas, segments):
    l1, l2, l3 = (base + d for d in deltas)
    if abs(l2 - l3) + abs(l2 + l3 - 2 * l1) < 1e-6:
        return  # (nearly) straight: the typed formula is 0/0 there
    expected = corrected_eq1(l1, l2, l3, R_OFF, segments)
    got = actuators.lengths_to_arc([l1, l2, l3], R_OFF, segments=segments)
    assert float(got[0]) == pytest.approx(expected[0], rel=1e-12, abs=0)
    assert float(got[1]) == pytest.approx(expected[1], rel=1e-12, abs=0)
    assert abs(wrap_angle(float(got[2]) - expected[2])) < 1e-12


@settings(max_examples=50, deadline=None)
@given(st.floats(min_value=0.1, max_value=0.3),
       st.lists(st.floats(min_value=-0.004, max_value=0.004), min_size=2, max_size=2))
def test_property_four_cable_formula_typed_from_doc_agrees(base, d):
    lengths = [base + d[0], base + d[1], base - d[0], base - d[1]]
    expected = corrected_four(*lengths, R_OFF)
    got = actuators.lengths_to_arc(lengths, R_OFF)
    assert float(got[0]) == pytest.approx(expected[0], rel=1e-14, abs=0)
    assert float(got[1]) == pytest.approx(expected[1], rel=1e-12, abs=1e-12)
    if expected[1] > 1e-6:
        assert abs(wrap_angle(float(got[2]) - expected[2])) < 1e-12


def test_four_inconsistent_lengths_use_their_mean():
    lengths = [0.2, 0.21, 0.23, 0.205]
    s, kappa, phi = actuators.lengths_to_arc(lengths, R_OFF)
    assert s == pytest.approx(sum(lengths) / 4, rel=1e-15, abs=0)
    expected = 2 * math.hypot(0.03, -0.005) / (R_OFF * sum(lengths))
    assert kappa == pytest.approx(expected, rel=1e-14, abs=0)
    assert phi == pytest.approx(math.atan2(-0.005, 0.03), abs=1e-14)


@pytest.mark.parametrize("phi_deg", [30.0, -60.0, 150.0, -120.0, 100.0])
def test_seed_uncorrected_eq1_fails_where_the_correction_holds(phi_deg):
    """The seed's printed eq. (1) (double square root, one-argument arctan) does not invert
    the cable lengths; the corrected form does. Documents why the correction matters."""
    s, kappa, phi = 0.25, 6.0, math.radians(phi_deg)
    n = 8
    lengths = geometric_lengths(s, kappa, phi, segments=n)
    s_seed, k_seed, phi_seed = seed_eq1(*lengths, n, R_OFF)
    s_fix, k_fix, phi_fix = corrected_eq1(*lengths, R_OFF, n)
    # Corrected: exact recovery.
    assert s_fix == pytest.approx(s, rel=1e-11, abs=0)
    assert k_fix == pytest.approx(kappa, rel=1e-11, abs=0)
    assert abs(wrap_angle(phi_fix - phi)) < 1e-11
    # Seed: the curvature is off by the extra square root (g**(1/4) instead of g**(1/2)).
    assert abs(k_seed - kappa) > 0.5 * kappa
    assert abs(s_seed - s) > 1e-3
    # Seed: the one-argument arctan is right only for cos(phi) > 0, off by pi otherwise.
    if math.cos(phi) > 0:
        assert abs(wrap_angle(phi_seed - phi)) < 1e-11
    else:
        assert abs(abs(wrap_angle(phi_seed - phi)) - math.pi) < 1e-11
    # And the module implements the corrected form.
    got = actuators.lengths_to_arc(lengths, R_OFF, segments=n)
    _assert_arc(got, (s, kappa, phi), 1e-11)


@pytest.mark.parametrize("count", [3, 4])
@pytest.mark.parametrize("bend", [0.0, 1e-8, 1e-6, 1e-4])
def test_lengths_to_arc_near_straight_keeps_precision(count, bend):
    """Near straight, the bend vector ``s (kx, ky)`` is determined by length *differences*
    of order ``bend * r``, known to ~1e-17 m: recovering it to 1e-12 rad is well within the
    problem's conditioning (a few 1e-15 rad)."""
    s, phi = 0.2, 0.7
    angle = 0.3
    kappa = bend / s
    lengths = geometric_lengths(s, kappa, phi, count=count, segments=5, angle=angle)
    got_s, got_k, got_phi = actuators.lengths_to_arc(lengths, R_OFF, segments=5, angle=angle)
    got_bend = got_s * got_k * np.array([math.cos(got_phi), math.sin(got_phi)])
    np.testing.assert_allclose(got_bend, bend * np.array([math.cos(phi), math.sin(phi)]),
                               rtol=0, atol=1e-12)


@pytest.mark.parametrize("segments", [None, 5])
@pytest.mark.parametrize("count", [3, 4])
def test_lengths_one_ulp_apart_are_almost_straight(count, segments):
    """Lengths of a straight section as measured (or integrated) agree only to the last bit.
    One ulp (2.8e-17 m) on one cable at r = 15 mm is a bend of ~1e-15 rad; the recovered
    bend angle ``kappa s`` must stay far below 1e-12 rad."""
    s = 0.2
    lengths = np.full(count, s)
    lengths[0] = np.nextafter(s, 0.0)
    got_s, kappa, _ = actuators.lengths_to_arc(lengths, R_OFF, segments=segments)
    assert got_s == pytest.approx(s, rel=1e-15, abs=0)
    assert kappa * s < 1e-12


@pytest.mark.parametrize("segments", [1, 2, 5])
@pytest.mark.parametrize("y", [5e-4, 9.9e-4, 1e-3, 1.01e-3, 0.05, 0.3])
def test_chord_arc_length_across_the_asin_series_switch(y, segments):
    """``y = sqrt(g) / (3 n r) = sin(kappa s / 2n)``: the arc length ``s = S/3 asin(y)/y``
    must be exact to rounding on both sides of the series switch of asin(y)/y at 1e-3."""
    s = 0.2
    kappa = 2 * segments * math.asin(y) / s
    lengths = geometric_lengths(s, kappa, 0.9, segments=segments)
    got_s, got_k, _ = actuators.lengths_to_arc(lengths, R_OFF, segments=segments)
    assert got_s == pytest.approx(s, rel=2e-15, abs=0)
    assert got_k == pytest.approx(kappa, rel=1e-11, abs=0)


@pytest.mark.parametrize("angle", [0.0, math.pi / 3, -math.pi / 2])
@pytest.mark.parametrize("count", [3, 4])
def test_lengths_to_arc_phi_in_half_open_interval(count, angle):
    """The docstring promises ``phi`` in (-pi, pi]: bending toward -x must give +pi."""
    lengths = geometric_lengths(0.2, 0.5, math.pi, count=count, segments=4, angle=angle)
    _, kappa, phi = actuators.lengths_to_arc(lengths, R_OFF, segments=4, angle=angle)
    assert kappa == pytest.approx(0.5, rel=1e-11, abs=0)
    assert abs(wrap_angle(float(phi) - math.pi)) < 1e-11
    assert -math.pi < phi <= math.pi


# ---------------------------------------------------------------- symbolic, batched, errors


def test_symbolic_arc_to_lengths_equals_numeric():
    x = ca.SX.sym("x", 3)
    for count in (3, 4):
        for segments in (None, 6):
            f = ca.Function("l", [x], [actuators.arc_to_lengths(x[0], x[1], x[2], R_OFF, count,
                                                                segments, 0.3)])
            for arc in ARCS:
                np.testing.assert_allclose(
                    np.array(f(arc)).ravel(),
                    actuators.arc_to_lengths(*arc, R_OFF, count, segments, 0.3), rtol=0,
                    atol=1e-15)


@pytest.mark.parametrize("segments", [None, 4])
@pytest.mark.parametrize("count", [3, 4])
def test_batched_maps_equal_single(count, segments):
    arcs = np.array(ARCS)
    L = actuators.arc_to_lengths(arcs[:, 0], arcs[:, 1], arcs[:, 2], R_OFF, count, segments, 0.5)
    assert L.shape == (len(ARCS), count)
    s, kappa, phi = actuators.lengths_to_arc(L, R_OFF, segments, 0.5)
    L2 = L.reshape(2, 3, count)
    s2, _, _ = actuators.lengths_to_arc(L2, R_OFF, segments, 0.5)
    assert s2.shape == (2, 3)
    for i, arc in enumerate(ARCS):
        np.testing.assert_array_equal(L[i], actuators.arc_to_lengths(*arc, R_OFF, count,
                                                                     segments, 0.5))
        one = actuators.lengths_to_arc(L[i], R_OFF, segments, 0.5)
        assert (s[i], kappa[i], phi[i]) == tuple(float(v) for v in one)
        assert s2.ravel()[i] == s[i]


def test_argument_errors():
    with pytest.raises(ValueError):
        actuators.path_length_xy(0.2, 1.0, 0.0, R_OFF, 0.0, segments=0)
    with pytest.raises(ValueError):
        actuators.lengths_to_arc([0.2, 0.2], R_OFF)
    with pytest.raises(ValueError):
        actuators.arc_to_lengths(0.2, 1.0, 0.0, R_OFF, count=6)
