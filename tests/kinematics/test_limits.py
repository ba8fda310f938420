"""Material length limits (seed section 5B): ``kinematics.limits`` against the seed's
Figure 10 numbers and against fibre lengths computed as arc angle times fibre radius."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinematics import limits

# Figure 10 of the seed: s_m = 30, s_l = 10, d = 3.
S_L, S_M, D = 10.0, 30.0, 3.0


def fibres(s: float, kappa: float, d: float) -> tuple[float, float]:
    """(outermost, innermost) fibre lengths of a bent section: the bend angle kappa s times
    the fibre's radius of curvature 1/kappa +- d/2 (straight: both equal s)."""
    if kappa == 0.0:
        return s, s
    theta = kappa * s
    return theta * (1 / kappa + d / 2), theta * (1 / kappa - d / 2)


def feasible(s, kappa, s_min, s_max, d, margin=0.0):
    outer, inner = fibres(s, kappa, d)
    return outer <= s_max - margin and inner >= s_min + margin


# ---------------------------------------------------------------- Figure 10


def test_figure_10_maximum_curvature_is_one_third_at_s_20():
    assert limits.curvature_limit(20.0, S_L, S_M, D) == pytest.approx(1 / 3, rel=1e-14, abs=0)
    s = np.linspace(10.0, 30.0, 2001)
    k = limits.curvature_limit(s, S_L, S_M, D)
    assert s[np.argmax(k)] == pytest.approx(20.0, abs=1e-12)
    assert k.max() == pytest.approx(1 / 3, rel=1e-14, abs=0)


def test_figure_10_length_limits():
    lo, hi = limits.length_limits(1 / 3, S_L, S_M, D)
    assert lo == pytest.approx(20.0, rel=1e-14, abs=0)
    assert hi == pytest.approx(20.0, rel=1e-14, abs=0)
    lo, hi = limits.length_limits(0.0, S_L, S_M, D)
    assert (lo, hi) == (10.0, 30.0)
    lo, hi = limits.length_limits(0.34, S_L, S_M, D)  # "kappa > 0.333 physically impossible"
    assert lo > hi
    lo, hi = limits.length_limits(0.2, S_L, S_M, D)
    assert lo == pytest.approx(10 / 0.7, rel=1e-14, abs=0)
    assert hi == pytest.approx(30 / 1.3, rel=1e-14, abs=0)


@pytest.mark.parametrize("kappa", [0.05, 0.1, 0.2, 0.3, 1 / 3])
def test_length_limits_put_a_fibre_exactly_on_its_limit(kappa):
    lo, hi = limits.length_limits(kappa, S_L, S_M, D)
    assert fibres(float(hi), kappa, D)[0] == pytest.approx(S_M, rel=1e-14, abs=0)
    assert fibres(float(lo), kappa, D)[1] == pytest.approx(S_L, rel=1e-14, abs=0)
    if hi > lo * (1 + 1e-8):  # at kappa = 1/3 the interval is the single point s = 20
        for s in (lo * (1 + 1e-9), hi * (1 - 1e-9)):
            assert feasible(s, kappa, S_L, S_M, D)
    assert not feasible(lo * (1 - 1e-9), kappa, S_L, S_M, D)
    assert not feasible(hi * (1 + 1e-9), kappa, S_L, S_M, D)


def test_length_limits_beyond_half_diameter_curvature():
    lo, hi = limits.length_limits(np.array([2 / D, 1.0]), S_L, S_M, D)
    assert np.all(np.isinf(lo))
    np.testing.assert_allclose(hi, [S_M / 2, S_M / 2.5], rtol=1e-15)


@pytest.mark.parametrize("s", [11.0, 15.0, 19.5, 20.0, 24.0, 29.0])
def test_curvature_limit_puts_a_fibre_exactly_on_its_limit(s):
    k = float(limits.curvature_limit(s, S_L, S_M, D))
    outer, inner = fibres(s, k, D)
    # The binding fibre is the inner one below s = 20 and the outer one above (eq. 4).
    if s < 20:
        assert inner == pytest.approx(S_L, rel=1e-13, abs=0) and outer < S_M
    elif s > 20:
        assert outer == pytest.approx(S_M, rel=1e-13, abs=0) and inner > S_L
    assert feasible(s, k * (1 - 1e-9), S_L, S_M, D)
    assert not feasible(s, k * (1 + 1e-9), S_L, S_M, D)


def test_curvature_limit_zero_at_material_ends_and_negative_outside():
    k = limits.curvature_limit(np.array([10.0, 30.0, 9.0, 31.0]), S_L, S_M, D)
    np.testing.assert_allclose(k[:2], 0.0, atol=1e-15)
    assert np.all(k[2:] < 0)


# ---------------------------------------------------------------- smooth constraints

SEC = (0.1, 0.3, 0.04)  # s_min, s_max, diameter [m]


@settings(max_examples=100, deadline=None)
@given(st.floats(min_value=0.05, max_value=0.35),
       st.one_of(st.just(0.0), st.floats(min_value=1e-6, max_value=60.0)),
       st.floats(min_value=-math.pi, max_value=math.pi))
def test_property_material_constraints_agree_with_fibres(s, kappa, phi):
    kx, ky = kappa * math.cos(phi), kappa * math.sin(phi)
    g = limits.material_constraints_xy(s, kx, ky, *SEC)
    assert len(g) == 4 and all(np.isfinite(v) for v in g)
    if feasible(s, kappa, SEC[0], SEC[1], SEC[2], margin=1e-9):
        assert max(g) <= 0
        assert limits.within_material_limits(s, kx, ky, *SEC)
    elif not feasible(s, kappa, SEC[0], SEC[1], SEC[2], margin=-1e-9):
        assert max(g) > 0
        assert not limits.within_material_limits(s, kx, ky, *SEC)


@pytest.mark.parametrize("phi", [0.0, 2.0, -2.9])
@pytest.mark.parametrize("s", [0.12, 0.2, 0.28])
def test_material_constraints_just_inside_and_outside(s, phi):
    kmax = float(limits.curvature_limit(s, *SEC))
    for factor, inside in ((1 - 1e-7, True), (1 + 1e-7, False)):
        kappa = kmax * factor
        assert feasible(s, kappa, *SEC) is inside
        g = limits.material_constraints_xy(s, kappa * math.cos(phi), kappa * math.sin(phi), *SEC)
        assert bool(max(g) <= 0) is inside
        assert bool(limits.within_material_limits(s, kappa * math.cos(phi),
                                                  kappa * math.sin(phi), *SEC, tol=0.0)) is inside


def test_within_material_limits_tolerance_and_batch():
    s_min, s_max, _ = SEC
    s = np.array([s_max + 5e-10, s_max + 2e-9, s_min - 5e-10, s_min - 2e-9, 0.2])
    got = limits.within_material_limits(s, 0.0 * s, 0.0 * s, *SEC)
    np.testing.assert_array_equal(got, [True, False, True, False, True])


def test_material_constraints_symbolic_and_differentiable_at_straight():
    x = ca.SX.sym("x", 3)
    g = ca.vertcat(*limits.material_constraints_xy(x[0], x[1], x[2], *SEC))
    f = ca.Function("g", [x], [g, ca.jacobian(g, x), ca.hessian(ca.sum1(g), x)[0]])
    for point in ([0.2, 0.0, 0.0], [0.15, 3.0, -4.0], [0.3, 1e-9, 0.0]):
        val, jac, hess = (np.array(v) for v in f(point))
        np.testing.assert_allclose(val.ravel(), limits.material_constraints_xy(*point, *SEC),
                                   atol=1e-15)
        assert np.all(np.isfinite(jac)) and np.all(np.isfinite(hess))
    # At straight the bending terms have zero gradient in (kx, ky).
    _, jac, _ = (np.array(v) for v in f([0.2, 0.0, 0.0]))
    np.testing.assert_allclose(jac[:, 1:], 0.0, atol=0)
