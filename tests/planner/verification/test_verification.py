"""The path judge: every kind of violation, with the waypoint that has it."""

from __future__ import annotations

import copy
import math
import time

import numpy as np
import pytest
from scipy.optimize import linprog

from kinematics import Robot, arc_transform_xy
from planner import load_scene, scene_from_dict
from planner.geometry.motion import displacement_bound
from planner.geometry.world import CollisionWorld
from planner.verification import VerifyOptions, ViolationKind, verify, wrap_measures
from planner.verification.result import ENGINES

SECTION = {"length": {"min": 0.05, "max": 0.35}, "diameter": 0.02,
           "actuation": {"kind": "cables", "count": 3, "offset": 0.008,
                         "tension": {"min": 0, "max": 40}}}
A = np.array([[0.2, 5.0, 0.0]])  # bends toward +x
B = np.array([[0.2, 0.0, 5.0]])  # bends toward +y


def tip(q: np.ndarray) -> np.ndarray:
    """Tip position of one section from the base at the origin, by the arc's geometry:
    a circle of radius 1/kappa in the plane of (kx, ky)."""
    s, kx, ky = q[0]
    kappa = math.hypot(kx, ky)
    theta = kappa * s
    r = (1 - math.cos(theta)) / kappa
    return np.array([r * kx / kappa, r * ky / kappa, math.sin(theta) / kappa])


def scene(obstacles, start=A, goal_q=B, section=SECTION, clearance=0.001, **extra):
    s, kx, ky = start[0]
    data = {
        "version": 1,
        "robot": {"sections": [section]},
        "start": [{"length": float(s), "curvature": float(math.hypot(kx, ky)),
                   "direction": float(math.degrees(math.atan2(ky, kx)))}],
        "obstacles": obstacles,
        "goal": {"kind": "reach", "position": tip(goal_q).tolist(), "tolerance": 1e-3},
        "planner": {"clearance": clearance},
    }
    data.update(extra)
    return scene_from_dict(data)


def corner_box(offset: float = 0.002) -> dict:
    """A box whose corner sits just past the tip at the middle of the A -> B motion."""
    mid_tip = tip(0.5 * (A + B))
    corner = mid_tip - offset
    size = 0.1
    return {"name": "corner", "kind": "box", "size": [size] * 3,
            "position": (corner + size / 2).tolist()}


@pytest.mark.parametrize("engine", ENGINES)
def test_a_path_that_clips_a_corner_between_clear_waypoints_is_rejected(engine: str):
    sc = scene([corner_box()])
    world = CollisionWorld.from_shapes(sc.obstacles)
    # Both waypoints are clear of the box (their arms lie in the planes y = 0 and x = 0,
    # the box starts beyond x, y = 0.044 m) ...
    assert not world.in_collision(sc.robot, A) and not world.in_collision(sc.robot, B)
    # ... but halfway the tip is inside it (the box corner is 2 mm short of the tip).
    mid_tip = tip(0.5 * (A + B))
    assert np.all(mid_tip > np.array(corner_box()["position"]) - 0.05)
    result = verify(sc, np.stack([A, B]), VerifyOptions(engine=engine))
    assert not result.accepted
    kinds = {v.kind for v in result.violations}
    assert ViolationKind.COLLISION in kinds
    hits = [v for v in result.violations if v.kind is ViolationKind.COLLISION]
    assert all(v.waypoint == 0 and 0.0 < v.t < 1.0 for v in hits)
    assert any(abs(v.t - 0.5) < 0.2 for v in hits)
    assert "corner" in hits[0].detail and "between waypoints 0 and 1" in str(hits[0])
    # The goal (B's tip) is reached: the box (hit, and too close around the hit) is the
    # only complaint. (The FCL engine steps through the band too close to the box on its
    # way in; the batched one need not sample it.)
    if engine == "fcl":
        assert kinds == {ViolationKind.COLLISION, ViolationKind.CLEARANCE}
    else:
        assert kinds <= {ViolationKind.COLLISION, ViolationKind.CLEARANCE}


def test_the_same_motion_past_a_distant_box_is_accepted():
    far = corner_box()
    far["position"] = [0.5, 0.5, 0.5]
    sc = scene([far])
    result = verify(sc, np.stack([A, 0.5 * (A + B), B]))
    assert result.accepted, result.message
    assert result.tip_error == pytest.approx(0.0, abs=1e-12)
    # The nearest approach is the box corner (0.45, 0.45, 0.45) to the tip region: what
    # is proven along the motion cannot exceed the true smallest distance.
    corner = np.array([0.45, 0.45, 0.45])
    ts = np.linspace(0, 1, 101)
    true = min(np.linalg.norm(p - corner) for t in ts
               for p in _backbone(sc.robot, A + t * (B - A))) - SECTION["diameter"] / 2
    assert 0.9 * 0.001 <= result.proven_clearance <= true + 1e-9
    assert result.proven_clearance <= result.min_clearance
    # Far from every obstacle the collision samples step by the margin (~0.4 m here), not
    # by the 1 mm clearance: a handful instead of hundreds.
    moves = [displacement_bound(sc.robot, a, b) for a, b in [(A, 0.5 * (A + B)),
                                                             (0.5 * (A + B), B)]]
    assert result.samples < sum(math.ceil(m / 0.001) for m in moves) / 10


def _two_sections(obstacles: list[dict], first: np.ndarray, clearance: float = 0.002):
    """Two sections: the first held at ``first`` ``(3,)``, the second bending from +x to
    +y on top of it (what moves is the second only). ``(scene, path (2, 2, 3))``."""
    qa, qb = np.stack([first, A[0]]), np.stack([first, B[0]])
    robot = Robot.from_dict({"sections": [SECTION, SECTION]})
    sc = scene_from_dict({
        "version": 1, "robot": {"sections": [SECTION, SECTION]},
        "start": [{"length": float(q[0]), "curvature": float(math.hypot(q[1], q[2])),
                   "direction": float(math.degrees(math.atan2(q[2], q[1])))} for q in qa],
        "obstacles": obstacles,
        "goal": {"kind": "reach", "position": robot.tip_transform(qb)[:3, 3].tolist(),
                 "tolerance": 1e-3},
        "planner": {"clearance": clearance}})
    return sc, np.stack([qa, qb])


def _body_distance(robot: Robot, path: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray,
                   steps: int = 201) -> float:
    """Smallest distance from the arm's surface to an axis-aligned box along the straight
    motion, on dense backbone points (each section's arc composed onto its base frame)."""
    best = math.inf
    for t in np.linspace(0, 1, steps):
        q = path[0] + t * (path[1] - path[0])
        frames = robot.section_frames(q)
        for k in range(robot.n_sections):
            for f in np.linspace(0, 1, 60):
                p = (frames[k] @ arc_transform_xy(f * q[k, 0], q[k, 1], q[k, 2]))[:3, 3]
                best = min(best, float(np.linalg.norm(p - np.clip(p, box_lo, box_hi))))
    return best - SECTION["diameter"] / 2


def test_a_still_section_near_an_obstacle_does_not_slow_the_check_of_the_moving_one():
    # The first section stands straight 4 mm from a wall (on -x, up to 5 cm below the
    # section's tip); the second sweeps from +x to +y above it, away from the wall.
    wall = {"name": "wall", "kind": "box", "size": [0.05, 0.5, 0.3],
            "position": [-(0.01 + 0.004 + 0.025), 0.0, 0.0]}
    sc, path = _two_sections([wall], np.array([0.2, 0.0, 0.0]))
    result = verify(sc, path)
    assert result.accepted, result.message
    # The whole arm's bound would need a sample every 2 mm of the tip's travel.
    whole = displacement_bound(sc.robot, path[0], path[1])
    assert result.samples < whole / 0.002 / 5
    lo, hi = np.array([-0.064, -0.25, -0.15]), np.array([-0.014, 0.25, 0.15])
    true = _body_distance(sc.robot, path, lo, hi)
    assert true == pytest.approx(0.004, abs=1e-6)  # the straight first section, all along
    assert 0.9 * 0.002 <= result.proven_clearance <= true + 1e-9


def test_a_moving_section_that_clips_a_corner_is_caught_while_the_one_below_stands_still():
    # The corner of a box 2 mm inside the tip's path halfway through the second section's
    # sweep: the first section does not move (its bound is 0), the second's is what counts.
    sc0, path = _two_sections([], np.array([0.2, 0.0, 0.0]))
    mid_tip = sc0.robot.tip_transform(0.5 * (path[0] + path[1]))[:3, 3]
    corner = mid_tip - 0.002
    box = {"name": "corner", "kind": "box", "size": [0.1] * 3,
           "position": (corner + 0.05).tolist()}
    sc, path = _two_sections([box], np.array([0.2, 0.0, 0.0]))
    world = CollisionWorld.from_shapes(sc.obstacles)
    assert not world.in_collision(sc.robot, path[0]) and not world.in_collision(sc.robot,
                                                                               path[1])
    assert _body_distance(sc.robot, path, corner, corner + 0.1) < 0.0
    result = verify(sc, path)
    hits = [v for v in result.violations if v.kind is ViolationKind.COLLISION]
    assert hits and all(v.waypoint == 0 and 0.0 < v.t < 1.0 for v in hits)
    assert "corner" in hits[0].detail


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("offset", [-0.03, -0.012, -0.0075, -0.007, -0.0066, -0.0062, -0.003])
def test_the_step_factor_moves_the_samples_not_the_verdict(offset: float, engine: str) -> None:
    """The corner of a box near the tip's sweep, from 42 mm clear to 4.8 mm inside: against
    the true distance of the body (dense backbone points), every step factor rejects a
    motion closer than the required clearance and accepts one clear of it by the capsules'
    slack; a larger factor takes no more samples when nothing is near."""
    sc = scene([corner_box(offset)], clearance=0.002)
    path = np.stack([A, B])
    corner = tip(0.5 * (A + B)) - offset
    true = _body_distance(sc.robot, path, corner, corner + 0.1, steps=401)
    required = 0.9 * 0.002
    verdicts, samples = set(), {}
    for factor in (1.0, 1.5, 3.0):
        result = verify(sc, path, VerifyOptions(step_factor=factor, engine=engine))
        verdicts.add(result.accepted)
        samples[factor] = result.samples
        if result.accepted:
            assert result.proven_clearance <= true + 1e-9
    assert len(verdicts) == 1
    if true < required:
        assert verdicts == {False}
    elif true > required + 1e-3:
        assert verdicts == {True}
    if true > 0.01 and engine == "fcl":  # (the batched engine's rounds need not shrink)
        assert samples[1.5] <= samples[1.0]
    with pytest.raises(ValueError, match="step_factor"):
        VerifyOptions(step_factor=0.0)


def test_a_check_cut_at_its_deadline_rejects_the_path():
    far = corner_box()
    far["position"] = [0.5, 0.5, 0.5]
    sc = scene([far])
    path = np.stack([A, 0.5 * (A + B), B])
    assert verify(sc, path, deadline=math.inf) == verify(sc, path)
    cut = verify(sc, path, deadline=time.perf_counter() - 1.0)
    assert not cut.accepted and cut.samples == 0
    assert [v.kind for v in cut.violations] == [ViolationKind.INCOMPLETE]
    assert "stopped at the deadline" in cut.message


def _backbone(robot: Robot, q: np.ndarray) -> np.ndarray:
    return np.array([arc_transform_xy(f * q[0, 0], q[0, 1], q[0, 2])[:3, 3]
                     for f in np.linspace(0, 1, 50)])


def test_clearance_below_the_required_between_waypoints_is_reported():
    # The box corner 8 mm (per axis) beyond the middle tip: 8 sqrt(3) - 10 = 3.9 mm from
    # the arm's surface there, so every sample clears it, some by less than 10 mm.
    sc = scene([corner_box(offset=-0.008)], clearance=0.01)
    result = verify(sc, np.stack([A, B]))
    assert not result.accepted
    assert {v.kind for v in result.violations} == {ViolationKind.CLEARANCE}
    assert 0.0 < result.min_clearance < 0.01


def test_limits_are_reported_at_the_waypoint_that_breaks_them():
    # Curvature 80 /m on a 0.2 m, 20 mm section: the outer fibre is 0.2 (1 + 0.8) > 0.35.
    bent = np.array([[0.2, 80.0, 0.0]])
    sc = scene([], goal_q=bent)
    result = verify(sc, np.stack([A, A, bent]))
    limits = [v for v in result.violations if v.kind is ViolationKind.LIMITS]
    assert limits and any(v.waypoint == 2 and v.t == 0.0 for v in limits)
    at_two = " ".join(v.detail for v in limits if v.waypoint == 2 and v.t == 0.0)
    assert "outer fibre 0.36 m" in at_two and "inner fibre 0.04 m" in at_two
    assert not any(v.waypoint == 1 and v.t == 0.0 for v in limits)


def _weak_cables():
    """A stiff section with 10 N cables, from straight to A: curvature 5 /m needs a moment
    EI kappa = 0.25 N m from cables 8 mm out, about 31 N more on the +x side than
    elsewhere, beyond the bound. ``(scene, path)``."""
    section = copy.deepcopy(SECTION)
    section["stiffness"] = {"bending": 0.05, "axial": 300.0, "rest_length": 0.2}
    section["actuation"]["tension"] = {"min": 0, "max": 10}
    straight = np.array([[0.19, 0.0, 0.0]])
    return scene([], start=straight, goal_q=A, section=section), np.stack([straight, A])


def test_statics_violations_name_the_cable():
    sc, path = _weak_cables()
    result = verify(sc, path)
    statics = [v for v in result.violations if v.kind is ViolationKind.STATICS]
    assert statics and statics[-1].waypoint == 1 and statics[-1].t == 0.0
    assert "section 1 cable" in statics[-1].detail
    assert "above max 10 N" in statics[-1].detail or "push" in statics[-1].detail


def test_stopping_at_the_first_violation_keeps_the_verdict():
    fast = VerifyOptions(first_violation=True)
    far = corner_box()
    far["position"] = [0.5, 0.5, 0.5]
    cases = [(scene([corner_box()]), np.stack([A, B])),                 # collision
             (scene([far]), np.stack([A, 0.5 * (A + B), B])),           # accepted
             (scene([]), np.stack([A, 0.5 * (A + B)])),                 # goal missed
             (scene([], goal_q=np.array([[0.2, 80.0, 0.0]])),           # limits
              np.stack([A, A, np.array([[0.2, 80.0, 0.0]])]))]
    for sc, path in cases:
        full, quick = verify(sc, path), verify(sc, path, fast)
        assert quick.accepted == full.accepted
        assert quick.samples <= full.samples
        assert {str(v) for v in quick.violations} <= {str(v) for v in full.violations}
        assert full.complete  # a full check covers the path, accepted or not
        if not full.accepted:
            assert quick.violations
            assert not quick.complete  # its statistics are of the part checked
        else:
            assert quick == full
    # the colliding motion: stopped on the approach to the box, before the full count
    sc, path = cases[0]
    quick = verify(sc, path, fast)
    assert len(quick.violations) == 1
    assert quick.violations[0].kind in {ViolationKind.CLEARANCE, ViolationKind.COLLISION}
    assert quick.samples < verify(sc, path).samples



def test_a_goal_missed_by_a_hair_says_by_how_much():
    """A tip direction 20.004 deg off a 20 deg tolerance: the message tells them apart
    (one section bent by kappa s = 20.004 deg turns its tangent by that much, closed form).
    """
    theta = math.radians(20.004)
    q = np.array([[0.2, theta / 0.2, 0.0]])
    sc = scene([], start=q, goal_q=q, goal={
        "kind": "reach", "position": tip(q).tolist(), "tolerance": 1e-3,
        "direction": [0, 0, 1], "direction_tolerance": 20})
    v = verify(sc, np.stack([q, q]))
    assert [x.detail for x in v.violations] == [
        "tip direction 20.004 deg off, tolerance 20 deg"]
    assert v.direction_error == pytest.approx(theta, abs=1e-12)

def test_a_prebuilt_statics_gives_the_same_verdict_and_must_match():
    from kinematics import Statics

    sc, path = _weak_cables()
    built = Statics(sc.robot, sc.gravity, sc.payload_mass)
    assert verify(sc, path, statics=built) == verify(sc, path)
    with pytest.raises(ValueError, match="another robot"):
        verify(sc, path, statics=Statics(sc.robot, [0.0, 0.0, -9.81], sc.payload_mass))


def test_start_shape_and_goal_violations():
    sc = scene([])
    wrong_start = verify(sc, np.stack([B, B]))
    assert ViolationKind.START in {v.kind for v in wrong_start.violations}
    bad = verify(sc, np.zeros((2, 2, 3)))
    assert [v.kind for v in bad.violations] == [ViolationKind.SHAPE]
    nan = verify(sc, np.full((2, 1, 3), np.nan))
    assert [v.kind for v in nan.violations] == [ViolationKind.SHAPE]
    short = verify(sc, np.stack([A, 0.5 * (A + B)]))
    goal = [v for v in short.violations if v.kind is ViolationKind.GOAL]
    assert goal and goal[0].waypoint == 1
    assert short.tip_error == pytest.approx(np.linalg.norm(tip(0.5 * (A + B)) - tip(B)),
                                            rel=1e-9)


def test_wrap_measures_of_the_example_wrap():
    """The wrap-pole scene's own recipe: sections 2-3 on a circle of radius 1/16 m about
    the pole axis wind their total bend angle, 2 x 0.166 x 16 rad."""
    sc = load_scene("scenes/wrap-pole.yaml")
    q = sc.robot.config_from_polar([[0.22, 2.0, 0.0], [0.166, 16.0, 0.0], [0.166, 16.0, 0.0]])
    angle, gap = wrap_measures(sc, q)
    assert abs(angle) == pytest.approx(2 * 0.166 * 16, abs=math.radians(1.0))
    assert 0.0 < gap <= 0.004



def test_a_wrapping_section_inside_its_object_is_a_collision_of_that_section():
    """The example wrap's IK goal, around a pole 4 mm thicker and with every section
    wrapping: they enter the pole, which they may only touch. verify names the deepest
    section and its depth (within twice the capsules' tolerance of the backbone's, computed
    here from the closed-form signed distance of the cylinder), where it said only the
    other sections' distance before (none here, so "inf m from pole")."""
    import yaml

    from planner.geometry.sdf import signed_distance
    from planner.nlp import PlannerWorkspace
    from planner.nlp.ik import solve_ik

    sc = load_scene("scenes/wrap-pole.yaml")
    q = solve_ik(sc, PlannerWorkspace(), np.random.default_rng(0)).solutions[0]
    with open("scenes/wrap-pole.yaml") as f:
        spec = yaml.safe_load(f)
    next(o for o in spec["obstacles"] if o["name"] == "pole")["radius"] = 0.054
    spec["goal"]["sections"] = [1, 2, 3]
    thick = scene_from_dict(spec)
    pts, _ = thick.robot.backbone(q, 400)
    depth = {k: -(signed_distance(thick.obstacle("pole"), pts[k]).min()
                  - thick.robot.sections[k].diameter / 2) for k in (0, 1, 2)}
    deepest = max(depth, key=depth.get)
    assert depth[deepest] > 3e-4
    v = verify(thick, np.stack([np.asarray(thick.start, float), q]))
    hits = [x for x in v.violations if x.kind is ViolationKind.COLLISION and x.waypoint == 1
            and x.t == 0.0]
    assert len(hits) == 1, v.message
    assert hits[0].detail.startswith(f"wrapping section {deepest + 1} enters pole by ")
    reported = float(hits[0].detail.split(" by ")[1].split(" m")[0])
    # the capsules contain the body (never less deep) and come within twice their radius
    # tolerance of it (a chord inside the arc by the sagitta, its radius grown by as much)
    tol = 2 * VerifyOptions().capsule_tolerance
    assert depth[deepest] - 1e-5 <= reported <= depth[deepest] + tol + 1e-5

# ---- the fast paths agree with the straightforward per-sample checks ----

def _random_configs_of(robot: Robot, rng: np.random.Generator, n: int) -> np.ndarray:
    k = robot.n_sections
    return np.stack([np.column_stack([rng.uniform(0.12, 0.3, k), rng.uniform(-6.0, 6.0, (k, 2))])
                     for _ in range(n)])


def test_closed_form_statics_agrees_with_the_lp_on_random_configurations():
    from kinematics import Statics
    from planner.verification.limits import _statics_failures

    sc = load_scene("scenes/cluttered-reach.yaml")
    statics = Statics(sc.robot, sc.gravity, sc.payload_mass)
    assert statics.A.shape[0] == statics.A.shape[1]  # the closed form applies
    rng = np.random.default_rng(3)
    lay = statics.layout
    held_shapes = [statics.shape_from_efforts(rng.uniform(lay.lower, lay.upper))
                   for _ in range(40)]  # held by efforts in range (some near a bound)
    qs = np.concatenate([_random_configs_of(sc.robot, rng, 100), np.stack(held_shapes)])
    qs[-10:] = np.stack(held_shapes[:10]) * (1.0 + rng.normal(0.0, 0.05, (10, 1, 1)))
    fast = dict(_statics_failures(statics, qs))
    held = 0
    bounds = list(zip(lay.lower, lay.upper, strict=True))
    for n, q in enumerate(qs):
        b = np.asarray(statics.rhs(q)).ravel()
        lp = linprog(lay.force_per_unit, A_eq=statics.A, b_eq=b, bounds=bounds,
                     method="highs")  # scipy's LP of the same equations
        held += lp.status == 0
        assert (n not in fast) == (lp.status == 0)
        if n in fast:
            assert fast[n] == "; ".join(statics.min_efforts(q).violations)
    assert 0 < held < len(qs)  # both outcomes exercised


def test_vectorised_limit_screen_never_misses_a_violation():
    from planner.verification.limits import _maybe_outside_limits

    sc = load_scene("scenes/cluttered-reach.yaml")
    robot = sc.robot
    qs = _random_configs_of(robot, np.random.default_rng(5), 300)
    qs[:, :, 0] *= np.random.default_rng(6).uniform(0.5, 1.3, qs.shape[:2])
    flags = _maybe_outside_limits(robot, qs, 1e-7)
    bad = np.array([bool(robot.limit_violations(q, tol=1e-7)) for q in qs])
    assert bad.any() and (~bad).any()
    np.testing.assert_array_equal(flags, bad)


def test_fast_verify_matches_exact_evaluation_at_every_sample(monkeypatch):
    """With every sample refined at once (no deferred refinement) the verdict, the samples
    and the reported clearances are the same."""
    import planner.verification.motion as pv

    sc = load_scene("scenes/cluttered-reach.yaml")
    q0 = np.array(sc.start)
    q1 = q0.copy()
    q1[:, 1] = [2.0, -3.0, 4.0]
    q1[:, 2] = [1.0, 2.0, -2.0]
    path = np.linspace(q0, q1, 4)
    fcl = VerifyOptions(engine="fcl")
    fast = verify(sc, path, fcl)
    original = pv._Sample.__init__

    def eager(self, *args):
        original(self, *args)
        self.exact()

    monkeypatch.setattr(pv._Sample, "__init__", eager)
    slow = verify(sc, path, fcl)
    assert fast.violations == slow.violations and fast.accepted == slow.accepted
    assert fast.samples == slow.samples
    assert fast.min_clearance == slow.min_clearance
    assert fast.proven_clearance == slow.proven_clearance


def test_reused_worlds_give_the_same_verdict_and_belong_to_their_scene() -> None:
    from planner.guesses.straight import straight_line
    from planner.verification import Worlds

    for name in ("cluttered-reach", "wrap-pole"):
        scene = load_scene(f"scenes/{name}.yaml")
        goal = np.array(scene.start, float)
        goal[-1, 1] += 3.0  # bend the last section: a motion that sweeps near things
        path = straight_line(scene.start, goal, 6)
        worlds = Worlds.of(scene)
        for _ in range(2):  # the worlds keep no state between calls
            a, b = verify(scene, path, worlds=worlds), verify(scene, path)
            assert a.accepted == b.accepted and a.message == b.message
            assert a.min_clearance == b.min_clearance
        other = load_scene(f"scenes/{name}.yaml")
        with pytest.raises(ValueError, match="another scene"):
            verify(other, path, worlds=worlds)


def test_a_pool_of_arm_objects_shared_across_scenes_gives_each_its_own_verdict() -> None:
    from planner.guesses.straight import straight_line
    from planner.verification import JudgePool, Worlds

    pool = JudgePool()
    for name in ("cluttered-reach", "octarm", "cluttered-reach"):
        scene = load_scene(f"scenes/{name}.yaml")
        goal = np.array(scene.start, float)
        goal[-1, 1] += 3.0
        path = straight_line(scene.start, goal, 6)
        shared = verify(scene, path, worlds=Worlds.of(scene, pool))
        fresh = verify(scene, path)
        assert shared.accepted == fresh.accepted and shared.message == fresh.message
        assert shared.min_clearance == fresh.min_clearance
        assert shared.samples == fresh.samples
    # verify filled the pool it was given (FCL arms for meshes only, by default)
    assert len(pool.batches) == 2 and len(pool.worlds) == 2


def test_a_judge_pool_builds_each_world_once_and_keeps_the_latest() -> None:
    from planner.geometry.shapes import Box, Sphere
    from planner.verification import POOL_WORLDS, JudgePool

    pool = JudgePool()
    balls = [(Sphere(f"ball-{n}", 0.01 * (n + 1)),) for n in range(POOL_WORLDS + 1)]
    first = pool.world(balls[0])
    assert pool.world(list(balls[0])) is first  # equal shapes, the same world
    assert pool.world((Sphere("ball-0", 0.5),)) is not first
    assert first.shapes == balls[0]
    for shapes in balls[1:4]:
        pool.world(shapes)
    assert pool.world(balls[0]) is first  # used again: now the most recent
    for shapes in balls[4:]:
        pool.world(shapes)
    assert len(pool.worlds) == POOL_WORLDS
    # least recently used out first: the 0.5 m ball and balls[1], not balls[0]
    assert balls[0] in pool.worlds and balls[1] not in pool.worlds
    assert (Sphere("ball-0", 0.5),) not in pool.worlds and balls[-1] in pool.worlds
    # shapes that cannot be hashed (a list for a size) still get a world, never cached
    listed = (Box("crate", [0.1, 0.1, 0.1]),)  # type: ignore[arg-type]
    assert len(pool.world(listed)) == 1 and len(pool.worlds) == POOL_WORLDS


def test_a_mesh_digest_follows_its_arrays() -> None:
    """The pool's (and the fields') key of a mesh: computed from the arrays at
    construction, also for a mesh made directly or by dataclasses.replace."""
    import dataclasses
    import hashlib

    import trimesh

    from planner.geometry.shapes import Mesh

    ball = trimesh.creation.icosphere(subdivisions=1, radius=0.05)
    mesh = Mesh.from_arrays("rock", ball.vertices, ball.faces)
    v, f = np.asarray(ball.vertices, float), np.asarray(ball.faces, np.int64)
    assert mesh.digest == hashlib.sha1(v.tobytes() + f.tobytes()).hexdigest()
    assert Mesh("rock", ball.vertices, ball.faces) == mesh
    bigger = dataclasses.replace(mesh, vertices=mesh.vertices * 2.0)
    assert bigger.digest != mesh.digest and bigger != mesh
