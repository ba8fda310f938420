"""Winding angle against curves whose winding is known by construction."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from planner.geometry.wrap import winding_angle


def helix(turn_rad: float, axis_point, axis_dir, radius=0.05, pitch=0.02, n=200):
    a = np.asarray(axis_dir, float) / np.linalg.norm(axis_dir)
    e1 = np.cross(a, [0.3, 0.5, 0.8])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    t = np.linspace(0, turn_rad, n)
    return (np.asarray(axis_point) + radius * (np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2)
            + (pitch * t / (2 * np.pi))[:, None] * a)


@pytest.mark.parametrize("turn", [np.radians(30), np.radians(300), 2 * np.pi + 1.0,
                                  -np.radians(400)])
def test_winding_of_a_helix_is_its_turn(turn):
    p, d = np.array([0.1, -0.2, 0.3]), np.array([0.0, 1.0, 0.2])
    assert winding_angle(helix(turn, p, d), p, d) == pytest.approx(turn, abs=1e-9)


def test_a_curve_that_does_not_encircle_the_axis_winds_zero_net():
    p, d = np.zeros(3), np.array([0, 0, 1.0])
    t = np.linspace(0, 2 * np.pi, 100)
    circle_beside = np.stack([0.3 + 0.05 * np.cos(t), 0.05 * np.sin(t), 0 * t], axis=1)
    assert winding_angle(circle_beside, p, d) == pytest.approx(0.0, abs=1e-12)


def test_symbolic_winding_equals_numeric_and_has_the_right_gradient():
    p, d = np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    pts = helix(np.radians(200), p, d, n=12)
    X = ca.SX.sym("X", 12, 3)
    f = ca.Function("w", [X], [winding_angle(X, p, d)])
    assert float(f(pts)) == pytest.approx(winding_angle(pts, p, d), abs=1e-12)
    # Moving the last point along its circle by a distance delta adds delta / rho.
    g = np.asarray(ca.Function("g", [X], [ca.gradient(winding_angle(X, p, d), X)])(pts))
    last = pts[-1]
    rho = np.linalg.norm(last[:2])
    unit_tangent = np.cross(d, last) / rho
    assert g[-1] @ unit_tangent == pytest.approx(1.0 / rho, rel=1e-9)
    assert g[-1] @ d == pytest.approx(0.0, abs=1e-12)


def test_one_function_with_the_axis_as_parameters_winds_about_every_axis():
    """The NLP's form: the axis point and plane basis are CasADi symbols, so one Function
    serves every axis; about each of three axes a helix winds by its own turn."""
    from planner.geometry.wrap import plane_basis, winding_in_plane

    X = ca.SX.sym("X", 40, 3)
    p, e1, e2 = (ca.SX.sym(name, 3) for name in ("p", "e1", "e2"))
    f = ca.Function("w", [X, p, e1, e2], [winding_in_plane(X, p, e1, e2)])
    for point, direction, turn in (([0.0, 0.0, 0.0], [0, 0, 1.0], np.radians(250)),
                                   ([0.1, -0.2, 0.3], [1.0, 1.0, 0.0], -np.radians(120)),
                                   ([-0.3, 0.0, 0.5], [0.2, -0.4, 0.9], np.radians(370))):
        b1, b2 = plane_basis(np.array(direction))
        assert np.cross(b1, b2) @ direction > 0  # the positive sense is about the axis
        pts = helix(turn, point, direction, n=40)
        assert float(f(pts, point, b1, b2)) == pytest.approx(turn, abs=1e-9)
