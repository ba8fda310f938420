"""Robot-level actuator paths: ``kinematics.routing`` against cable paths built from guide
holes placed along the chained backbone frames and offset curves integrated along the
backbone ODE, with distal cables running through the proximal sections."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from kin_reference import (
    FOUR_CABLES_DEG,
    THREE_CABLES_DEG,
    chord_cable_length,
    continuous_cable_length,
    section_by_section_length,
)
from kin_strategies import cable_arcs

from kinematics.routing import Route, SectionActuators, route_lengths, untangle


def pattern(count: int, angle_deg: float) -> list[float]:
    deg = THREE_CABLES_DEG if count == 3 else FOUR_CABLES_DEG
    return [math.radians(d + angle_deg) for d in deg]


def cable_robot(sections):
    """``sections``: (count, offset, angle_deg, segments) per section, cables from the base.
    Returns (routes, section actuators, segments)."""
    routes, secs, start = [], [], 0
    for k, (count, offset, angle_deg, segments) in enumerate(sections):
        routes += [Route(0, k, psi, offset) for psi in pattern(count, angle_deg)]
        secs.append(SectionActuators(tuple(range(start, start + count)), offset,
                                     math.radians(angle_deg), segments))
        start += count
    return routes, secs, [sec[3] for sec in sections]


def geometric_lengths(q, routes, segments) -> np.ndarray:
    """Each route's path length from guide holes / integrated offset curves."""
    return np.array([section_by_section_length(q, r.psi, r.offset, r.first, r.last, segments)
                     for r in routes])


AIR_OCTOR = [(3, 0.015, 0.0, 8), (3, 0.011, 60.0, 6)]
AIR_OCTOR_CONT = [(3, 0.015, 0.0, None), (3, 0.011, 60.0, None)]
THREE_SECTIONS = [(3, 0.015, 0.0, 6), (4, 0.012, 45.0, None), (3, 0.008, 60.0, 3)]
ROBOTS = {"air-octor-guides": AIR_OCTOR, "air-octor-continuous": AIR_OCTOR_CONT,
          "three-sections": THREE_SECTIONS}

CONFIGS = {
    2: [np.array([[0.2, 3.0, -2.0], [0.25, -4.0, 6.0]]),
        np.array([[0.3, -1.0, 0.5], [0.15, 8.0, 8.0]]),
        np.array([[0.2, 0.0, 0.0], [0.25, 5.0, -1.0]])],
    3: [np.array([[0.2, 3.0, -2.0], [0.25, -4.0, 6.0], [0.1, 10.0, 12.0]]),
        np.array([[0.22, 0.0, 0.0], [0.18, 2.0, 0.0], [0.12, -9.0, 4.0]]),
        np.array([[0.3, -2.0, -2.0], [0.3, 1.0, -3.0], [0.2, 6.0, -6.0]])],
}


def _cases():
    for name, spec in ROBOTS.items():
        for i, q in enumerate(CONFIGS[len(spec)]):
            yield pytest.param(spec, q, id=f"{name}-{i}")


@pytest.mark.parametrize("spec, q", list(_cases()))
def test_route_lengths_equal_geometric_cable_paths(spec, q):
    routes, _, segments = cable_robot(spec)
    got = route_lengths(q, routes, segments)
    assert got.shape == (len(routes),)
    tol = 1e-14 if all(n is not None for n in segments) else 1e-10
    np.testing.assert_allclose(got, geometric_lengths(q, routes, segments), rtol=0, atol=tol)


def test_distal_cable_through_guides_of_all_sections():
    # One guide-hole polyline from the base to the tip of section 2 (not per-section sums).
    routes, _, segments = cable_robot(AIR_OCTOR)
    q = CONFIGS[2][0]
    got = route_lengths(q, routes, segments)
    for i in (3, 4, 5):
        expected = chord_cable_length(q, routes[i].psi, routes[i].offset, segments, last=1)
        assert got[i] == pytest.approx(expected, abs=1e-14)


@pytest.mark.parametrize("spec, q", list(_cases()))
def test_untangle_recovers_configuration_from_geometric_lengths(spec, q):
    routes, secs, segments = cable_robot(spec)
    lengths = geometric_lengths(q, routes, segments)
    got = untangle(lengths, routes, secs)
    tol = 1e-11 if all(n is not None for n in segments) else 1e-8
    np.testing.assert_allclose(got, q, rtol=0, atol=tol)


def test_chambers_span_only_their_own_section():
    # Pneumatic chambers: first == last == k.
    q = CONFIGS[2][1]
    routes = ([Route(0, 0, psi, 0.015) for psi in pattern(3, 0.0)]
              + [Route(1, 1, psi, 0.011) for psi in pattern(3, 60.0)])
    secs = [SectionActuators((0, 1, 2), 0.015, 0.0, None),
            SectionActuators((3, 4, 5), 0.011, math.radians(60.0), None)]
    lengths = geometric_lengths(q, routes, [None, None])
    np.testing.assert_allclose(route_lengths(q, routes, [None, None]), lengths, atol=1e-10)
    # A distal chamber does not feel the proximal section: its length is the section's alone.
    for i in (3, 4, 5):
        assert lengths[i] == pytest.approx(continuous_cable_length(q, routes[i].psi, 0.011, 1, 1))
    np.testing.assert_allclose(untangle(lengths, routes, secs), q, atol=1e-8)


@settings(max_examples=40, deadline=None)
@given(cable_arcs(max_bend=2.0), cable_arcs(max_bend=2.0), cable_arcs(max_bend=2.0))
def test_property_three_section_round_trip_via_guide_holes(a1, a2, a3):
    spec = [(3, 0.015, 0.0, 5), (3, 0.011, 60.0, 4), (4, 0.008, 20.0, 3)]
    routes, secs, segments = cable_robot(spec)
    q = np.array([[s, k * math.cos(p), k * math.sin(p)] for s, k, p in (a1, a2, a3)])
    lengths = geometric_lengths(q, routes, segments)
    np.testing.assert_allclose(route_lengths(q, routes, segments), lengths, rtol=0, atol=1e-14)
    if all(k > 0 for _, k, _ in (a1, a2, a3)):
        np.testing.assert_allclose(untangle(lengths, routes, secs), q, rtol=0, atol=1e-9)


def test_continuous_lengths_linear_in_s_and_bend_vector():
    """In the continuous model every length is linear in (s_k, s_k kx_k, s_k ky_k)."""
    routes, _, segments = cable_robot(AIR_OCTOR_CONT)
    a, b = CONFIGS[2][0], CONFIGS[2][1]

    def lin(q):
        return np.column_stack([q[:, 0], q[:, 0] * q[:, 1], q[:, 0] * q[:, 2]])

    def unlin(x):
        return np.column_stack([x[:, 0], x[:, 1] / x[:, 0], x[:, 2] / x[:, 0]])

    mid = unlin(0.3 * lin(a) + 0.7 * lin(b))
    np.testing.assert_allclose(
        route_lengths(mid, routes, segments),
        0.3 * route_lengths(a, routes, segments) + 0.7 * route_lengths(b, routes, segments),
        rtol=0, atol=1e-15)
    np.testing.assert_allclose(route_lengths(mid, routes, segments),
                               geometric_lengths(mid, routes, segments), atol=1e-10)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_symbolic_and_batched_route_lengths(name):
    routes, secs, segments = cable_robot(ROBOTS[name])
    qs = np.stack(CONFIGS[len(segments)])
    Q = ca.SX.sym("q", len(segments), 3)
    f = ca.Function("l", [Q], [route_lengths(Q, routes, segments)])
    batch = route_lengths(qs, routes, segments)
    assert batch.shape == (len(qs), len(routes))
    back = untangle(batch, routes, secs)
    assert back.shape == qs.shape
    for i, q in enumerate(qs):
        single = route_lengths(q, routes, segments)
        np.testing.assert_allclose(batch[i], single, rtol=0, atol=1e-16)
        np.testing.assert_allclose(np.array(f(q)).ravel(), single, rtol=0, atol=1e-15)
        np.testing.assert_allclose(back[i], untangle(single, routes, secs), rtol=0, atol=1e-15)
