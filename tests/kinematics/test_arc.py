"""One arc: ``kinematics.arc`` against rotation composition, closed-form circle geometry
and finite differences."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from kin_reference import ref_arc, ref_arc_xy
from kin_strategies import arcs, arcs_xy

from kinematics import arc

SETTINGS = settings(max_examples=80, deadline=None)


def _sym_arc_xy():
    x = ca.SX.sym("x", 3)
    return ca.Function("T", [x], [arc.arc_transform_xy(x[0], x[1], x[2])]), x


T_XY_FUN, _X = _sym_arc_xy()


def _eval_sym(s, kx, ky):
    return np.array(T_XY_FUN([s, kx, ky]))


# ---------------------------------------------------------------- values


@pytest.mark.parametrize(
    "s, kappa, phi",
    [
        (0.2, 5.0, 0.0),
        (0.2, 5.0, 0.7),
        (0.3, 2.0, -2.5),
        (0.15, 30.0, math.pi),
        (0.4, 1e-6, 1.0),
        (0.25, 0.4 / 0.25, 2.0),  # theta^2 = 0.16
        (0.25, 0.1 / 0.25, -1.0),  # theta^2 = 1e-2: the series threshold
        (0.1, 7 * math.pi / 0.1, 0.3),  # bend angle 7 pi
    ],
)
def test_arc_transform_equals_rotation_composition(s, kappa, phi):
    T = arc.arc_transform(s, kappa, phi)
    np.testing.assert_allclose(T, ref_arc(s, kappa, phi), rtol=0, atol=1e-13)


@pytest.mark.parametrize("phi", [0.0, 1.0, -2.0, math.pi])
def test_straight_arc_is_pure_translation(phi):
    s = 0.37
    T = arc.arc_transform(s, 0.0, phi)
    expected = np.eye(4)
    expected[2, 3] = s
    np.testing.assert_array_equal(T, expected)
    np.testing.assert_array_equal(arc.arc_transform_xy(s, 0.0, 0.0), expected)


def test_phi_zero_bends_toward_plus_x_and_phi_half_pi_toward_plus_y():
    s, kappa = 0.2, 5.0
    theta = kappa * s
    T0 = arc.arc_transform(s, kappa, 0.0)
    rise, height = (1 - math.cos(theta)) / kappa, math.sin(theta) / kappa
    np.testing.assert_allclose(T0[:3, 3], [rise, 0, height], atol=1e-15)
    np.testing.assert_allclose(T0[:3, 2], [math.sin(theta), 0, math.cos(theta)], atol=1e-15)
    T90 = arc.arc_transform(s, kappa, math.pi / 2)
    np.testing.assert_allclose(T90[:3, 3], [0, rise, height], atol=1e-15)


@pytest.mark.parametrize("phi", [0.0, 0.9, -2.4])
def test_full_circle_returns_to_base(phi):
    s = 0.3
    T = arc.arc_transform(s, 2 * math.pi / s, phi)
    np.testing.assert_allclose(T, np.eye(4), atol=1e-13)


@pytest.mark.parametrize("phi", [0.0, 0.9, -2.4])
def test_half_circle_geometry(phi):
    s = 0.3
    kappa = math.pi / s
    T = arc.arc_transform(s, kappa, phi)
    # The tip is a diameter 2/kappa away in the bending plane, pointing back down.
    np.testing.assert_allclose(T[:3, 3], [2 / kappa * math.cos(phi), 2 / kappa * math.sin(phi), 0],
                               atol=1e-14)
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-14)
    # The bending-plane normal (binormal) Rz(phi) e_y is unchanged by a torsion-free arc.
    binormal = [-math.sin(phi), math.cos(phi), 0]
    np.testing.assert_allclose(T[:3, :3] @ binormal, binormal, atol=1e-14)


@pytest.mark.parametrize("t2", [0.0, 1e-20, 1e-8, 1e-4, 9.999e-3, 1e-2, 1.0001e-2, 0.5, 4.0, 90.0])
def test_bend_coefficients_against_numpy_sinc(t2):
    # np.sinc(x) = sin(pi x)/(pi x) is an independent implementation; (1 - cos t)/t^2 is
    # (1/2) (sin(t/2)/(t/2))^2.
    theta = math.sqrt(t2)
    a, b = arc.bend_coefficients(t2)
    # The exact form of B loses ~eps/B(1 - cos) near the threshold (1 - cos 0.1 ~ 5e-3), so
    # allow a few 1e-14 relative there.
    assert a == pytest.approx(np.sinc(theta / math.pi), rel=1e-15, abs=1e-16)
    assert b == pytest.approx(0.5 * np.sinc(theta / (2 * math.pi)) ** 2, rel=5e-14, abs=1e-16)


def test_series_and_exact_branches_meet_at_threshold():
    t = arc.SERIES_THRESHOLD
    below = np.nextafter(t, 0.0)
    a_lo, b_lo = arc.bend_coefficients(below)
    a_hi, b_hi = arc.bend_coefficients(t)
    assert abs(a_lo - a_hi) < 1e-15
    assert abs(b_lo - b_hi) < 2e-14


def test_polar_xy_conversions():
    s, kx, ky = arc.xy_from_polar(0.2, 3.0, 2.5)
    assert (s, kx, ky) == (0.2, pytest.approx(3 * math.cos(2.5)), pytest.approx(3 * math.sin(2.5)))
    s, kappa, phi = arc.polar_from_xy(0.2, -1.0, -1.0)
    assert kappa == pytest.approx(math.sqrt(2))
    assert phi == pytest.approx(-3 * math.pi / 4)
    assert arc.polar_from_xy(0.2, 0.0, 0.0) == (0.2, 0.0, 0.0)
    assert arc.polar_from_xy(0.2, -2.0, 0.0)[2] == pytest.approx(math.pi)


# ---------------------------------------------------------------- properties


@SETTINGS
@given(arcs())
def test_property_arc_matches_composition_and_is_rigid(a):
    s, kappa, phi = a
    T = arc.arc_transform(s, kappa, phi)
    assert np.all(np.isfinite(T))
    np.testing.assert_allclose(T, ref_arc(s, kappa, phi), rtol=0, atol=1e-12)
    R = T[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-13)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-13)
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1])


@SETTINGS
@given(arcs_xy())
def test_property_symbolic_equals_numeric(a):
    s, kx, ky = a
    num = arc.arc_transform_xy(s, kx, ky)
    np.testing.assert_allclose(_eval_sym(s, kx, ky), num, rtol=0, atol=1e-14)
    np.testing.assert_allclose(num, ref_arc_xy(s, kx, ky), rtol=0, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.lists(arcs_xy(), min_size=1, max_size=12))
def test_property_batched_equals_single(batch):
    q = np.array(batch)
    T = arc.arc_transform_xy(q[:, 0], q[:, 1], q[:, 2])
    assert T.shape == (len(batch), 4, 4)
    for i, (s, kx, ky) in enumerate(batch):
        np.testing.assert_array_equal(T[i], arc.arc_transform_xy(s, kx, ky))
        np.testing.assert_allclose(T[i], ref_arc_xy(s, kx, ky), atol=1e-12)
    # Broadcasting a scalar length against curvature vectors.
    T2 = arc.arc_transform_xy(0.2, q[:, 1, None], q[None, :, 2])
    assert T2.shape == (len(batch), len(batch), 4, 4)
    np.testing.assert_allclose(T2[-1, 0], ref_arc_xy(0.2, q[-1, 1], q[0, 2]), atol=1e-12)


def test_symbolic_polar_arc_transform():
    y = ca.SX.sym("y", 3)
    f = ca.Function("T", [y], [arc.arc_transform(y[0], y[1], y[2])])
    for s, kappa, phi in [(0.2, 0.0, 1.0), (0.3, 4.0, -2.0), (0.1, 50.0, 3.0)]:
        np.testing.assert_allclose(np.array(f([s, kappa, phi])), ref_arc(s, kappa, phi), atol=1e-13)


# ---------------------------------------------------------------- derivatives

_T_SYM = ca.vec(arc.arc_transform_xy(_X[0], _X[1], _X[2]))
_J_FUN = ca.Function("J", [_X], [ca.jacobian(_T_SYM, _X)])
_H_FUN = ca.Function(
    "H",
    [_X],
    [ca.vertcat(*[ca.vec(ca.hessian(e, _X)[0]) for e in ca.vertsplit(_T_SYM)])],
)


def _ref_vec(x):
    # Column-major vec, as CasADi's vec.
    return ref_arc_xy(*x).ravel(order="F")


def _fd_jacobian(x, h=1e-6):
    x = np.asarray(x, dtype=float)
    cols = []
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        cols.append((_ref_vec(x + e) - _ref_vec(x - e)) / (2 * h))
    return np.stack(cols, axis=1)


def _fd_hessians(x, h=2e-4):
    """(16, 3, 3) second derivatives of each transform entry by central differences."""
    x = np.asarray(x, dtype=float)
    H = np.zeros((16, 3, 3))
    for i in range(3):
        for j in range(3):
            ei, ej = np.eye(3)[i] * h, np.eye(3)[j] * h
            H[:, i, j] = (_ref_vec(x + ei + ej) - _ref_vec(x + ei - ej)
                          - _ref_vec(x - ei + ej) + _ref_vec(x - ei - ej)) / (4 * h * h)
    return H


JAC_POINTS = [
    (0.2, 0.0, 0.0),  # exactly straight
    (0.3, 1e-9, -2e-9),  # near straight
    (0.25, 0.4, 0.0),  # theta^2 = 1e-2, at the series threshold
    (0.25, 0.0, 0.39999),  # just below the threshold
    (0.3, 3.0, -4.0),
    (0.1, 40.0, 30.0),  # bend angle 5 rad
]


@pytest.mark.parametrize("x", JAC_POINTS)
def test_jacobian_matches_finite_differences(x):
    J = np.array(_J_FUN(x))
    assert np.all(np.isfinite(J))
    np.testing.assert_allclose(J, _fd_jacobian(x), rtol=1e-8, atol=1e-8)


def test_jacobian_at_straight_closed_form():
    # At kappa = 0: p = (s^2 kx/2, s^2 ky/2, s) + O(kappa^2) and R = I + s[(-ky, kx, 0)]x.
    s = 0.2
    J = np.array(_J_FUN([s, 0.0, 0.0])).reshape(4, 4, 3, order="F")
    np.testing.assert_allclose(J[:3, 3, 0], [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(J[:3, 3, 1], [s * s / 2, 0, 0], atol=1e-15)
    np.testing.assert_allclose(J[:3, 3, 2], [0, s * s / 2, 0], atol=1e-15)
    np.testing.assert_allclose(J[:3, :3, 1], s * np.array([[0, 0, 1], [0, 0, 0], [-1, 0, 0]]),
                               atol=1e-15)
    np.testing.assert_allclose(J[:3, :3, 2], s * np.array([[0, 0, 0], [0, 0, 1], [0, -1, 0]]),
                               atol=1e-15)


@pytest.mark.parametrize("x", [(0.2, 0.0, 0.0), (0.3, 1e-9, 2e-9), (0.25, 0.4, 0.0),
                               (0.3, 3.0, -4.0), (0.0, 0.0, 0.0)])
def test_second_derivatives_finite_and_match_finite_differences(x):
    H = np.array(_H_FUN(x)).reshape(16, 3, 3)
    assert np.all(np.isfinite(H))
    if x[0] > 0:
        np.testing.assert_allclose(H, _fd_hessians(x), rtol=1e-6, atol=2e-6)


def test_second_derivative_at_straight_closed_form():
    # d^2 p_x / ds dkx = s at straight (p_x = s^2 kx / 2 + O(kappa^3)); d^2 p_z / dkx^2 = -s^3/3
    # (p_z = s A(theta^2) = s (1 - s^2 kappa^2 / 6 + ...)).
    s = 0.2
    H = np.array(_H_FUN([s, 0.0, 0.0])).reshape(16, 3, 3)
    px, pz = 12, 14  # column-major indices of (0, 3) and (2, 3)
    assert H[px, 0, 1] == pytest.approx(s, abs=1e-15)
    assert H[pz, 1, 1] == pytest.approx(-(s**3) / 3, abs=1e-15)
    assert H[pz, 2, 2] == pytest.approx(-(s**3) / 3, abs=1e-15)
