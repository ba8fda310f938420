"""The displacement bound against displacements measured on the real arm body."""

from __future__ import annotations

import numpy as np
import pytest

from kinematics import Robot
from planner.geometry.motion import displacement_bound, section_displacement_bounds

SECTION = {"length": {"min": 0.05, "max": 0.35}, "diameter": 0.04,
           "actuation": {"kind": "cables", "count": 3, "offset": 0.012,
                         "tension": {"min": 0, "max": 50}}}


def robot(n: int, base_rpy=(0, 0, 0)) -> Robot:
    return Robot.from_dict({"base": {"position": [0.1, -0.2, 0.3], "rpy": list(base_rpy)},
                            "sections": [SECTION] * n})


def body_points(rb: Robot, q: np.ndarray, m: int = 40, sections: int | None = None
                ) -> np.ndarray:
    """Material points of the body (of its first ``sections`` sections): backbone samples
    and a ring of 12 surface points around each, placed with the backbone frames built
    here from the section frames."""
    from kinematics import arc_transform_xy

    frames = rb.section_frames(q)
    pts = []
    ring = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    r = SECTION["diameter"] / 2
    offsets = np.stack([r * np.cos(ring), r * np.sin(ring), np.zeros(12), np.ones(12)])
    for k in range(rb.n_sections if sections is None else sections):
        for sg in np.linspace(0, 1, m):
            T = frames[k] @ arc_transform_xy(sg * q[k, 0], q[k, 1], q[k, 2])
            pts.append(T[:3, 3])
            pts.extend((T @ offsets)[:3].T)
    return np.array(pts)


def random_config(rng: np.random.Generator, n: int) -> np.ndarray:
    s = rng.uniform(0.08, 0.3, n)
    kappa = rng.uniform(0, 12, n) * (rng.random(n) > 0.2)
    phi = rng.uniform(-np.pi, np.pi, n)
    return np.stack([s, kappa * np.cos(phi), kappa * np.sin(phi)], axis=1)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_bound_covers_the_largest_displacement_of_any_body_point(n):
    rng = np.random.default_rng(n)
    rb = robot(n, base_rpy=(20, -30, 45))
    ratios = []
    for _ in range(40):
        qa, qb = random_config(rng, n), random_config(rng, n)
        qb = qa + rng.uniform(0.02, 1.0) * (qb - qa)
        bound = displacement_bound(rb, qa, qb)
        # Along the whole segment, sub-intervals [t1, t2] move no point by more than
        # bound * (t2 - t1): measured on dense material points.
        ts = np.linspace(0, 1, 9)
        bodies = [body_points(rb, qa + t * (qb - qa)) for t in ts]
        for i in range(len(ts) - 1):
            moved = np.linalg.norm(bodies[i + 1] - bodies[i], axis=1).max()
            assert moved <= bound * (ts[i + 1] - ts[i]) * (1 + 1e-9)
        ratios.append(np.linalg.norm(bodies[-1] - bodies[0], axis=1).max() / bound)
    # The bound is conservative but not absurdly so: typical ratios are far from zero.
    assert max(ratios) > 0.5


def test_bound_is_zero_without_motion_and_exact_for_pure_extension():
    rb = robot(1)
    q = np.array([[0.2, 0.0, 0.0]])
    assert displacement_bound(rb, q, q) == 0.0
    q2 = np.array([[0.25, 0.0, 0.0]])
    # A straight section that extends by 5 cm moves its tip by exactly 5 cm.
    assert displacement_bound(rb, q, q2) == pytest.approx(0.05, rel=1e-12)
    moved = np.linalg.norm(body_points(rb, q2) - body_points(rb, q), axis=1).max()
    assert moved == pytest.approx(0.05, rel=1e-12)


def test_batched_bound_is_the_bound_of_each_pair() -> None:
    rb = robot(3)
    rng = np.random.default_rng(11)
    qa = np.stack([rng.uniform([0.1, -8, -8], [0.3, 8, 8], (3, 3)) for _ in range(5)])
    qb = np.stack([rng.uniform([0.1, -8, -8], [0.3, 8, 8], (3, 3)) for _ in range(5)])
    batched = displacement_bound(rb, qa, qb)
    assert batched.shape == (5,)
    each = [displacement_bound(rb, a, b) for a, b in zip(qa, qb, strict=True)]
    np.testing.assert_allclose(batched, each, rtol=1e-14)
    # one configuration against many broadcasts
    np.testing.assert_allclose(displacement_bound(rb, qa, qb[0]),
                               [displacement_bound(rb, a, qb[0]) for a in qa], rtol=1e-14)


def test_each_section_bound_covers_the_motion_of_the_sections_up_to_it() -> None:
    rng = np.random.default_rng(7)
    rb = robot(3, base_rpy=(10, 40, -20))
    shares = []
    for _ in range(12):
        qa, qb = random_config(rng, 3), random_config(rng, 3)
        bounds = section_displacement_bounds(rb, qa, qb)
        assert bounds.shape == (3,) and np.all(np.diff(bounds) >= 0.0)
        assert bounds[-1] == pytest.approx(displacement_bound(rb, qa, qb), rel=1e-14)
        ts = np.linspace(0, 1, 9)
        for k in range(3):
            bodies = [body_points(rb, qa + t * (qb - qa), sections=k + 1) for t in ts]
            for i in range(len(ts) - 1):
                moved = np.linalg.norm(bodies[i + 1] - bodies[i], axis=1).max()
                assert moved <= bounds[k] * (ts[i + 1] - ts[i]) * (1 + 1e-9)
        shares.append(bounds[0] / bounds[-1])
    # the base section's bound is well below the whole arm's
    assert np.median(shares) < 0.5
    # batched: one bound row per pair
    qa = np.stack([random_config(rng, 3) for _ in range(4)])
    qb = np.stack([random_config(rng, 3) for _ in range(4)])
    each = [section_displacement_bounds(rb, a, b) for a, b in zip(qa, qb, strict=True)]
    np.testing.assert_allclose(section_displacement_bounds(rb, qa, qb), each, rtol=1e-14)
