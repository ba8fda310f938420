"""Multi-section chains: ``kinematics.chain`` against numerical integration of the backbone
ODE and against chained rotation compositions."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from kin_reference import ode_chain, pose, ref_frames
from kin_strategies import configs

from kinematics import chain

BASE = pose([20.0, -35.0, 110.0], [0.1, -0.2, 0.05])

ODE_CONFIGS = [
    np.array([[0.25, 4.0, -2.0]]),
    np.array([[0.2, 3.0, 1.0], [0.15, -6.0, 2.0]]),
    np.array([[0.2, 0.0, 0.0], [0.3, 2.0, 5.0], [0.1, -20.0, -15.0]]),  # straight, then bent
    np.array([[0.3, 1e-8 / 0.3, 0.0], [0.2, 8.0, 0.0], [0.25, 0.0, -9.0]]),  # near straight
    np.array([[0.1, 70.0, 10.0], [0.2, -5.0, 1.0]]),  # bend angle > 2 pi in section 1
]


@pytest.mark.parametrize("base", [None, BASE], ids=["identity-base", "posed-base"])
@pytest.mark.parametrize("q", ODE_CONFIGS)
def test_tip_and_frames_match_backbone_ode(q, base):
    ode = ode_chain(q, base)
    frames = chain.section_frames(q, base)
    assert len(frames) == len(q) + 1
    for F, G in zip(frames, ode["frames"], strict=True):
        np.testing.assert_allclose(F, G, rtol=0, atol=1e-8)
    np.testing.assert_allclose(chain.tip_transform(q, base), ode["frames"][-1], rtol=0, atol=1e-8)


@pytest.mark.parametrize("base", [None, BASE], ids=["identity-base", "posed-base"])
@pytest.mark.parametrize("q", ODE_CONFIGS)
def test_backbone_points_and_tangents_match_ode(q, base):
    m = 7
    ode = ode_chain(q, base, fractions=np.linspace(0, 1, m))
    pts, tans = chain.backbone(q, base, points_per_section=m)
    assert pts.shape == (len(q), m, 3) and tans.shape == (len(q), m, 3)
    for k in range(len(q)):
        np.testing.assert_allclose(pts[k], ode["points"][k], rtol=0, atol=1e-8)
        np.testing.assert_allclose(tans[k], ode["tangents"][k], rtol=0, atol=1e-8)
    np.testing.assert_allclose(np.linalg.norm(tans, axis=-1), 1.0, atol=1e-13)


def test_sample_fractions_include_both_ends():
    np.testing.assert_allclose(chain.sample_fractions(5), [0, 0.25, 0.5, 0.75, 1.0], atol=0)
    with pytest.raises(ValueError):
        chain.sample_fractions(1)


def test_configuration_shape_errors():
    with pytest.raises(ValueError):
        chain.tip_transform(np.zeros((2, 2)))
    with pytest.raises(ValueError):
        chain.n_sections_of(np.zeros(3))
    with pytest.raises(ValueError):
        chain.n_sections_of(ca.SX.sym("q", 2, 2))
    assert chain.n_sections_of(np.zeros((5, 4, 3))) == 4
    assert chain.n_sections_of(ca.SX.sym("q", 3, 3)) == 3


def test_straight_chain_is_a_line_along_base_z():
    q = np.array([[0.2, 0.0, 0.0], [0.3, 0.0, 0.0]])
    T = chain.tip_transform(q, BASE)
    np.testing.assert_allclose(T[:3, :3], BASE[:3, :3], atol=1e-15)
    np.testing.assert_allclose(T[:3, 3], BASE[:3, 3] + 0.5 * BASE[:3, 2], atol=1e-15)


def test_planar_two_section_s_curve_closed_form():
    # Two quarter circles bending opposite ways in the x-z plane: the first ends at
    # (1/k, 0, 1/k) with tangent +x, the second turns back to tangent +z and ends at
    # (2/k, 0, 2/k).
    k = 5.0
    s = (math.pi / 2) / k
    q = np.array([[s, k, 0.0], [s, -k, 0.0]])
    T = chain.tip_transform(q)
    np.testing.assert_allclose(T[:3, 3], [2 / k, 0, 2 / k], atol=1e-14)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-14)


def test_torsion_free_chaining_keeps_bending_plane():
    # Second section bends in the same world direction as the first for equal (kx, ky):
    # a single arc of the combined length.
    q = np.array([[0.1, 3.0, 4.0], [0.2, 3.0, 4.0]])
    single = np.array([[0.3, 3.0, 4.0]])
    np.testing.assert_allclose(chain.tip_transform(q), chain.tip_transform(single), atol=1e-14)


# ---------------------------------------------------------------- symbolic and batched


def _sym_functions(n, base):
    Q = ca.SX.sym("q", n, 3)
    pts, tans = chain.backbone(Q, base, points_per_section=4)
    return ca.Function("f", [Q], [chain.tip_transform(Q, base), pts, tans])


@pytest.mark.parametrize("base", [None, BASE], ids=["identity-base", "posed-base"])
@pytest.mark.parametrize("q", ODE_CONFIGS)
def test_symbolic_chain_equals_numeric(q, base):
    f = _sym_functions(len(q), base)
    T, pts, tans = (np.array(v) for v in f(q))
    np.testing.assert_allclose(T, chain.tip_transform(q, base), rtol=0, atol=1e-13)
    p_num, t_num = chain.backbone(q, base, points_per_section=4)
    np.testing.assert_allclose(pts, p_num.reshape(-1, 3), rtol=0, atol=1e-13)
    np.testing.assert_allclose(tans, t_num.reshape(-1, 3), rtol=0, atol=1e-13)


@settings(max_examples=60, deadline=None)
@given(configs())
def test_property_chain_equals_chained_compositions(q):
    frames = chain.section_frames(q, BASE)
    for F, G in zip(frames, ref_frames(q, BASE), strict=True):
        assert np.all(np.isfinite(F))
        np.testing.assert_allclose(F, G, rtol=0, atol=1e-11)
        R = F[:3, :3]
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    # The backbone's section ends are the section frames.
    pts, tans = chain.backbone(q, BASE, points_per_section=3)
    for k in range(len(q)):
        np.testing.assert_allclose(pts[k, 0], frames[k][:3, 3], atol=1e-12)
        np.testing.assert_allclose(pts[k, -1], frames[k + 1][:3, 3], atol=1e-12)
        np.testing.assert_allclose(tans[k, -1], frames[k + 1][:3, 2], atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.integers(min_value=1, max_value=3).flatmap(
    lambda n: st.lists(configs(n, n), min_size=1, max_size=6)))
def test_property_batched_equals_single(batch):
    Q = np.stack(batch)
    T = chain.tip_transform(Q, BASE)
    pts, tans = chain.backbone(Q, BASE, points_per_section=5)
    frames = chain.section_frames(Q)
    assert T.shape == (len(batch), 4, 4)
    for i, q in enumerate(batch):
        np.testing.assert_allclose(T[i], chain.tip_transform(q, BASE), rtol=0, atol=1e-15)
        p1, t1 = chain.backbone(q, BASE, points_per_section=5)
        np.testing.assert_allclose(pts[i], p1, rtol=0, atol=1e-15)
        np.testing.assert_allclose(tans[i], t1, rtol=0, atol=1e-15)
        np.testing.assert_allclose(frames[0][i], np.eye(4), atol=0)
    # Two batch axes.
    Q2 = np.stack([Q, Q[::-1]])
    T2 = chain.tip_transform(Q2)
    assert T2.shape == (2, len(batch), 4, 4)
    np.testing.assert_allclose(T2[1, 0], chain.tip_transform(batch[-1]), atol=1e-15)
