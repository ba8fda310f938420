"""The seed's D-H formulation: ``kinematics.dh`` against the seed's matrix A typed from the
paper, against elementary-rotation compositions, and against the project's arc."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from kin_reference import homog, ref_arc, rot_x, rot_y, rot_z, seed_matrix_A, trans

from kinematics import actuators, arc, dh

ARCS = [
    (0.2, 5.0, 0.0),
    (0.2, 5.0, 0.7),
    (0.3, 2.0, 2.5),
    (0.15, 12.0, -2.0),
    (0.25, 1.0 / 0.25, -0.4),
    (0.1, 50.0, 1.3),  # bend angle 5 rad
]


@pytest.mark.parametrize(
    "theta, d, a, alpha",
    [(0.3, 0.1, 0.2, -math.pi / 2), (-1.2, 0.0, 0.05, math.pi / 2), (2.0, -0.3, 0.0, 0.4)],
)
def test_dh_link_is_rz_tz_tx_rx(theta, d, a, alpha):
    expected = homog(rot_z(theta)) @ trans(0, 0, d) @ trans(a, 0, 0) @ homog(rot_x(alpha))
    np.testing.assert_allclose(dh.dh_link(theta, d, a, alpha), expected, atol=1e-15)


@pytest.mark.parametrize("s, kappa, phi", ARCS)
def test_seed_matrix_A_equals_dh_product_and_arc_rotated_by_pi(s, kappa, phi):
    A = seed_matrix_A(s, kappa, phi)  # typed from the paper
    np.testing.assert_allclose(dh.dh_transform(*dh.seed_dh_parameters(s, kappa, phi)), A,
                               rtol=0, atol=1e-14)
    np.testing.assert_allclose(arc.arc_transform(s, kappa, phi + math.pi), A, rtol=0, atol=1e-14)
    # And A itself is the composition with phi + pi.
    np.testing.assert_allclose(ref_arc(s, kappa, phi + math.pi), A, rtol=0, atol=1e-14)


@pytest.mark.parametrize("s, kappa, phi", ARCS)
def test_dh_transform_is_the_documented_joint_composition(s, kappa, phi):
    t1, t2, d3, t4, t5 = dh.seed_dh_parameters(s, kappa, phi)
    expected = (homog(rot_z(t1)) @ homog(rot_y(t2)) @ trans(0, 0, d3) @ homog(rot_y(t4))
                @ homog(rot_z(t5)))
    np.testing.assert_allclose(dh.dh_transform(t1, t2, d3, t4, t5), expected, atol=1e-14)


@pytest.mark.parametrize("s, kappa, phi", [*ARCS, (0.3, 1e-9, 0.5)])
def test_seed_dh_parameters(s, kappa, phi):
    t1, t2, d3, t4, t5 = dh.seed_dh_parameters(s, kappa, phi)
    assert (t1, t5) == (phi, -phi)
    assert t2 == pytest.approx(-kappa * s / 2, rel=1e-15, abs=0)
    assert t4 == pytest.approx(-kappa * s / 2, rel=1e-15, abs=0)
    # The chord of the arc, typed from the seed's geometry.
    assert d3 == pytest.approx(2 * math.sin(kappa * s / 2) / kappa, rel=1e-14, abs=0)


def test_straight_dh_is_exact():
    params = dh.seed_dh_parameters(0.3, 0.0, 1.1)
    assert params[2] == 0.3
    T = dh.dh_transform(*params)
    assert np.all(np.isfinite(T))
    np.testing.assert_allclose(T, trans(0, 0, 0.3), atol=1e-16)


def test_seed_A_bends_away_from_the_pulled_cable():
    """Eq. (1) points phi toward the shortened cable. The project's arc bends toward it,
    the seed's A (phi + pi) bends away: the reason the project uses T, not A."""
    s, kappa = 0.2, 5.0
    lengths = actuators.arc_to_lengths(s, kappa, math.pi / 2, 0.01)  # bend toward +y
    assert np.argmin(lengths) == 0  # cable 1, on +y, is the pulled one
    assert arc.arc_transform(s, kappa, math.pi / 2)[1, 3] > 0
    assert seed_matrix_A(s, kappa, math.pi / 2)[1, 3] < 0
    assert dh.dh_transform(*dh.seed_dh_parameters(s, kappa, math.pi / 2))[1, 3] < 0


def test_batched_and_symbolic_dh_equal_single():
    arcs = np.array(ARCS)
    T = dh.dh_transform(*dh.seed_dh_parameters(arcs[:, 0], arcs[:, 1], arcs[:, 2]))
    assert T.shape == (len(ARCS), 4, 4)
    x = ca.SX.sym("x", 3)
    f = ca.Function("A", [x], [dh.dh_transform(*dh.seed_dh_parameters(x[0], x[1], x[2]))])
    for i, a in enumerate(ARCS):
        np.testing.assert_allclose(T[i], seed_matrix_A(*a), atol=1e-14)
        np.testing.assert_allclose(np.array(f(a)), seed_matrix_A(*a), atol=1e-14)
