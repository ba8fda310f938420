"""Goal-only IK: goals found are accepted by verify; out-of-reach goals fail fast."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
import yaml
from kin_reference import pose as ref_pose
from kin_reference import ref_arc_xy, ref_frames
from plan_scenes import SCENES, one_section

from planner.geometry.wrap import winding_angle
from planner.nlp import PlannerWorkspace
from planner.nlp.ik import IKStatus, goal_miss, out_of_reach, solve_ik
from planner.nlp.ik_starts import reach_seeds, wrap_seeds
from planner.scene.model import load_scene, scene_from_dict
from planner.verification import ViolationKind, verify


def _far_goal_dict() -> dict:
    return one_section([3.0, 0.0, 0.5], name="far")


def test_ik_goal_is_verified_octarm() -> None:
    scene = load_scene(f"{SCENES}/octarm.yaml")
    res = solve_ik(scene, PlannerWorkspace(), np.random.default_rng(0))
    assert res.found and res.solves >= 1
    assert 0.0 < res.check_seconds < res.seconds  # its candidates were judged
    q = res.solutions[0]
    v = verify(scene, q[None])
    assert [x.kind for x in v.violations] == [ViolationKind.START]
    assert v.tip_error <= scene.goal.tolerance


def test_out_of_reach_is_reported_without_a_solve() -> None:
    scene = scene_from_dict(_far_goal_dict())
    assert out_of_reach(scene)
    ws = PlannerWorkspace()
    res = solve_ik(scene, ws, np.random.default_rng(0))
    assert res.status is IKStatus.OUT_OF_REACH
    assert res.solves == 0 and len(ws) == 0  # nothing was even built


def test_ik_is_deterministic() -> None:
    scene = load_scene(f"{SCENES}/octarm.yaml")
    ws = PlannerWorkspace()
    a = solve_ik(scene, ws, np.random.default_rng(4))
    b = solve_ik(scene, ws, np.random.default_rng(4))
    assert a.found and np.array_equal(a.solutions[0], b.solutions[0])


@pytest.mark.parametrize("name", ["octarm.yaml", "cluttered-reach.yaml"])
def test_ik_goal_meets_goal_limits_statics_and_clearance_checked_here(name: str) -> None:
    """The goal the IK returns, checked without the planner's or ``kinematics``' own
    forward kinematics, limits or distances: the tip by arcs chained from the YAML's base
    pose (:mod:`kin_reference`) within the goal's tolerance of the YAML's goal point; each section's
    outer and inner fibres (``s +- kappa s d / 2``) within its length limits; the cables or
    chambers holding it (least efforts within their bounds, the static balance met); and
    every backbone sample farther than its radius plus the clearance from every obstacle
    (the exact NumPy distance)."""
    from kinematics import Statics
    from kinematics.statics import effort_layout
    from planner.geometry.sdf import signed_distance

    doc = yaml.safe_load(Path(SCENES, name).read_text())
    scene = scene_from_dict(doc)
    res = solve_ik(scene, PlannerWorkspace(), np.random.default_rng(0))
    assert res.found
    q = res.solutions[0]
    base_doc = doc["robot"].get("base", {})
    base = ref_pose(base_doc.get("rpy", [0, 0, 0]), base_doc["position"])
    tip = ref_frames(q, base)[-1][:3, 3]
    assert np.linalg.norm(tip - doc["goal"]["position"]) <= scene.goal.tolerance
    for (s, kx, ky), sec in zip(q, doc["robot"]["sections"], strict=True):
        bend = np.hypot(kx, ky) * s * sec["diameter"] / 2
        assert sec["length"]["min"] <= s - bend and s + bend <= sec["length"]["max"]
    statics = Statics(scene.robot, scene.gravity, scene.payload_mass)
    held = statics.min_efforts(q)
    layout = effort_layout(scene.robot)
    assert held.feasible
    assert np.all(held.efforts >= layout.lower - 1e-6) and np.all(held.efforts <= layout.upper)
    assert np.abs(np.asarray(statics.residual(q, held.efforts))).max() < 1e-9
    for k, sec in enumerate(doc["robot"]["sections"], start=1):
        pts = _reference_backbone(q, base, k, 33)
        for obstacle in scene.obstacles:
            gap = signed_distance(obstacle, pts).min() - sec["diameter"] / 2
            assert gap >= scene.planner.clearance, (k, obstacle.name, gap)


def test_out_of_reach_is_farther_than_the_longest_arm_and_its_tolerance() -> None:
    """A goal straight above the one-section arm's base (0.3 m at the most) is out of reach
    just beyond 0.3 m plus the goal's tolerance, and not just within it."""
    tol = scene_from_dict(one_section([0.0, 0.0, 0.2])).goal.tolerance
    assert out_of_reach(scene_from_dict(one_section([0.0, 0.0, 0.3 + tol + 1e-4])))
    assert not out_of_reach(scene_from_dict(one_section([0.0, 0.0, 0.3 + tol - 1e-4])))
    assert not out_of_reach(scene_from_dict(one_section([0.05, 0.0, 0.2])))


def test_ik_is_deterministic_per_seed_on_a_cluttered_scene() -> None:
    """The same seed, the same goals to the bit, in a fresh workspace too."""
    scene = load_scene(f"{SCENES}/cluttered-reach.yaml")
    a = solve_ik(scene, PlannerWorkspace(), np.random.default_rng(7), sqp_only=True)
    b = solve_ik(scene, PlannerWorkspace(), np.random.default_rng(7), sqp_only=True)
    assert a.found and a.returns == b.returns
    assert len(a.solutions) == len(b.solutions)
    for qa, qb in zip(a.solutions, b.solutions, strict=True):
        assert np.array_equal(qa, qb)


def test_reach_seeds_lie_in_the_goal_plane_near_the_goal() -> None:
    scene = load_scene(f"{SCENES}/octarm.yaml")
    seeds = reach_seeds(scene)
    assert seeds
    tip = scene.robot.tip_transform(seeds[0].q)[:3, 3]
    base = scene.robot.T_world_base[:3, 3]
    assert np.linalg.norm(tip - scene.goal.position) < 0.5 * np.linalg.norm(
        scene.goal.position - base)


def test_wrap_seeds_wind_about_the_axis_both_ways() -> None:
    scene = load_scene(f"{SCENES}/wrap-pole.yaml")
    seeds = wrap_seeds(scene, np.random.default_rng(0))
    angles = []
    for s in seeds:
        pts = np.asarray(scene.robot.backbone(s.q, 32)[0])
        ordered = np.concatenate([pts[k - 1] for k in scene.goal.sections])
        angles.append(float(winding_angle(ordered, scene.goal.axis_point,
                                          scene.goal.axis_direction)))
    assert sorted(np.sign(angles)) == [-1.0, 1.0]
    assert min(abs(a) for a in angles) > 0.9 * scene.goal.angle


def test_the_curl_the_cables_come_nearer_to_holding_is_tried_first() -> None:
    """The example wrap: one winding sense needs more than the 60 N cables give, the
    other only a slight push; the IK starts from the latter and finds its goal there (one
    start: the obstacle-free stage and the full one)."""
    from kinematics import Statics
    from planner.nlp.ik_starts import starts as _starts

    scene = load_scene(f"{SCENES}/wrap-pole.yaml")
    statics = Statics(scene.robot, scene.gravity, scene.payload_mass)
    first, second = itertools.islice(_starts(scene, np.random.default_rng(0), statics), 2)
    assert first.label == second.label == "curl" and first.sign == -second.sign
    assert statics.shortfall(first.q) < 10.0 < statics.shortfall(second.q)
    res = solve_ik(scene, PlannerWorkspace(), np.random.default_rng(0))
    assert res.found and res.solves == 2


# ---- the example scenes are feasible for the planner (statics: cables only pull) ----

def _assert_ik_goal_verified(name: str) -> np.ndarray:
    scene = load_scene(f"{SCENES}/{name}")
    res = solve_ik(scene, PlannerWorkspace(), np.random.default_rng(0))
    assert res.found, res.status
    q = res.solutions[0]
    v = verify(scene, q[None])  # the judge, re-run here: only the start mismatch remains
    assert [x.kind for x in v.violations] == [ViolationKind.START]
    return q


def test_ik_goal_is_verified_cluttered_reach() -> None:
    scene = load_scene(f"{SCENES}/cluttered-reach.yaml")
    q = _assert_ik_goal_verified("cluttered-reach.yaml")
    assert verify(scene, q[None]).tip_error <= scene.goal.tolerance


def test_ik_goal_is_verified_air_octor() -> None:
    scene = load_scene(f"{SCENES}/air-octor.yaml")
    q = _assert_ik_goal_verified("air-octor.yaml")
    v = verify(scene, q[None])
    assert v.tip_error <= scene.goal.tolerance
    assert v.direction_error <= scene.goal.direction_tolerance


#: The wrap of scenes/wrap-pole.yaml's header comment, as (s [m], kappa [1/m], phi [deg]).
WRAP_POLE_GOAL = [[0.2194, 1.944, 0.0], [0.1658, 15.94, 0.0], [0.1686, 16.20, 0.0]]


def test_wrap_pole_goal_of_the_scene_comment_is_feasible() -> None:
    """Statics, limits, clearance and the wrap itself hold at the documented goal, and the
    start is held too."""
    from kinematics import Statics

    scene = load_scene(f"{SCENES}/wrap-pole.yaml")
    q = scene.robot.config_from_polar(WRAP_POLE_GOAL)
    v = verify(scene, q[None])
    assert [x.kind for x in v.violations] == [ViolationKind.START]
    assert abs(v.wrap_angle) >= scene.goal.angle
    statics = Statics(scene.robot, scene.gravity, scene.payload_mass)
    assert statics.min_efforts(q).feasible
    assert statics.min_efforts(np.array(scene.start)).feasible


def _reference_backbone(q: np.ndarray, base: np.ndarray, section: int, n: int = 65
                        ) -> np.ndarray:
    """``(n, 3)`` points along section ``section`` (1-based) of ``q``, by chaining
    :func:`kin_reference.ref_arc_xy` from ``base`` (no ``kinematics`` code)."""
    frames = ref_frames(q, base)
    s, kx, ky = q[section - 1]
    return np.array([(frames[section - 1] @ ref_arc_xy(t * s, kx, ky))[:3, 3]
                     for t in np.linspace(0.0, 1.0, n)])


def _winding(points: np.ndarray, axis_point, axis_direction) -> float:
    """Signed angle [rad] the polyline ``points`` turns about the axis: its projections
    on the plane normal to it, their polar angles unwrapped, last minus first."""
    a = np.asarray(axis_direction, float) / np.linalg.norm(axis_direction)
    r = points - np.asarray(axis_point, float)
    r = r - np.outer(r @ a, a)
    u = r[0] / np.linalg.norm(r[0])
    angles = np.unwrap(np.arctan2(r @ np.cross(a, u), r @ u))
    return float(angles[-1] - angles[0])


def test_ik_goal_is_verified_wrap_pole() -> None:
    """The goal verify accepts winds the goal's sections (2 and 3) at least the goal's
    300 deg about the pole's axis, by backbones and angles computed here."""
    scene = load_scene(f"{SCENES}/wrap-pole.yaml")
    q = _assert_ik_goal_verified("wrap-pole.yaml")
    goal = scene.goal
    pts = np.concatenate([_reference_backbone(q, scene.robot.T_world_base, k)
                          for k in goal.sections])
    assert abs(_winding(pts, goal.axis_point, goal.axis_direction)) >= goal.angle


#: Goal configurations given in the header comments of shipped scenes, as (s [m],
#: kappa [1/m], phi [deg]): each is checked by verify as a one-waypoint path.
DOCUMENTED_GOALS = {
    "mesh-obstacles.yaml": [[0.2466, 3.166, 0.0], [0.2502, 3.696, 0.0]],
    "reach-through-gap.yaml": [[0.2224, 3.752, 0.0], [0.2390, 2.444, 0.0]],
    "wrap-pole.yaml": WRAP_POLE_GOAL,
    "wrap-thin-pole.yaml": [[0.16, 2.5, 0.0], [0.04972, 46.51, 0.0], [0.04972, 46.51, 0.0]],
}


@pytest.mark.parametrize("name", sorted(DOCUMENTED_GOALS))
def test_documented_goal_configurations_are_accepted(name: str) -> None:
    from kinematics import Statics

    scene = load_scene(f"{SCENES}/{name}")
    q = scene.robot.config_from_polar(DOCUMENTED_GOALS[name])
    v = verify(scene, q[None])
    assert [x.kind for x in v.violations] == [ViolationKind.START]
    start = np.array(scene.start)
    statics = Statics(scene.robot, scene.gravity, scene.payload_mass)
    assert statics.min_efforts(start).feasible and not scene.robot.limit_violations(start)
    assert verify(scene, start[None]).min_clearance >= scene.planner.clearance


def test_cluttered_reach_straight_line_to_the_ik_goal_is_accepted() -> None:
    scene = load_scene(f"{SCENES}/cluttered-reach.yaml")
    q = _assert_ik_goal_verified("cluttered-reach.yaml")
    assert verify(scene, np.linspace(np.array(scene.start), q, 2)).accepted


def test_gauss_newton_solves_the_ipopt_problem_to_the_same_cost() -> None:
    """The Gauss-Newton SQP minimises the same least squares under the same rows: from the
    scene's start its goal is feasible (rows and bounds within 1e-6, tip within the NLP's
    tolerance by forward kinematics) and its cost is no worse than IPOPT's to 1e-6."""
    from planner.nlp import initial_efforts, parameters
    from planner.nlp.params import slots_at
    from planner.nlp.solve import solve

    scene = load_scene(f"{SCENES}/octarm.yaml")
    ws = PlannerWorkspace()
    built = ws.ik(scene)
    assert built.gauss_newton is not None
    p = parameters(scene, built, slots_at(scene, built, np.array(scene.start)[None]))
    z0 = built.scaling.to_z(scene.start)
    x0 = np.concatenate([z0.ravel(), initial_efforts(ws.statics(scene), built.context,
                                                     np.array(scene.start)[None])[0]])
    x_gn, st_gn, f_gn = solve(built, p, x0, float("inf"), gauss_newton=True)
    _, st_ip, f_ip = solve(built, p, x0, float("inf"))
    assert st_gn["success"] and st_ip["success"]
    assert f_gn <= f_ip + 1e-6
    g = np.asarray(built.solver.get_function("nlp_g")(x_gn, p)).ravel()
    lbg = np.asarray(built.lb_fn(p)).ravel()
    ubg = np.asarray(built.ub_fn(p)).ravel()
    assert np.all(g >= lbg - 1e-6) and np.all(g <= ubg + 1e-6)
    assert np.all(x_gn >= built.lbx - 1e-9) and np.all(x_gn <= built.ubx + 1e-9)
    n = scene.robot.n_sections
    tip = scene.robot.tip_transform(built.scaling.to_q(x_gn[:3 * n].reshape(n, 3)))[:3, 3]
    assert np.linalg.norm(tip - scene.goal.position) <= 0.6 * scene.goal.tolerance + 1e-6


def _scene_start_x(scene, ws: PlannerWorkspace) -> tuple[object, np.ndarray, np.ndarray]:
    from planner.nlp import initial_efforts, parameters
    from planner.nlp.params import slots_at

    built = ws.ik(scene)
    z0 = built.scaling.to_z(scene.start)
    e0 = initial_efforts(ws.statics(scene), built.context, np.array(scene.start)[None])
    slots = slots_at(scene, built, np.array(scene.start)[None])
    return built, parameters(scene, built, slots), np.concatenate([z0.ravel(), e0[0]])


@pytest.mark.parametrize("name", ["octarm.yaml", "cluttered-reach.yaml"])
def test_sqp_without_the_clearance_rows_solves_the_whole_problem_where_they_hold(
        name: str) -> None:
    """From the scene's start, the SQP without the clearance rows ends at the full SQP's
    minimum (the rows stay inactive): within 1e-4 of its solution (both stop at a dual
    tolerance of 1e-2), at no higher cost, and keeping every row of the full problem (its
    constraint function against the built bounds)."""
    from planner.nlp.solve import clearance_holds, solve

    scene = load_scene(f"{SCENES}/{name}")
    built, p, x0 = _scene_start_x(scene, PlannerWorkspace())
    x_free, st_free, f_free = solve(built, p, x0, float("inf"), True, clearance=False)
    x_full, st_full, f_full = solve(built, p, x0, float("inf"), True)
    assert st_free["success"] and st_full["success"]
    assert f_free <= f_full + 1e-9
    np.testing.assert_allclose(x_free, x_full, rtol=0, atol=1e-4)
    assert clearance_holds(built, p, x_free)
    g = np.asarray(built.solver.get_function("nlp_g")(x_free, p)).ravel()
    lbg = np.asarray(built.lb_fn(p)).ravel()
    ubg = np.asarray(built.ub_fn(p)).ravel()
    assert np.all(g >= lbg - 1e-8) and np.all(g <= ubg + 1e-8)


def test_a_goal_without_the_obstacles_that_collides_falls_back_to_the_full_problem() -> None:
    """octarm with a ball of 3 cm put on the middle of the second section of the goal the
    SQP finds without the obstacles: that goal breaks its clearance rows, so solve_ik goes
    on to the full problem, and the goal it returns is clear of the ball (every backbone
    point of 33 per section farther than its section's radius plus the clearance from the
    ball's surface) and accepted by verify."""
    import yaml

    from planner.nlp.solve import clearance_holds, solve

    doc = yaml.safe_load(Path(SCENES, "octarm.yaml").read_text())
    scene = scene_from_dict(doc)
    built, p, x0 = _scene_start_x(scene, PlannerWorkspace())
    x_free, st, _ = solve(built, p, x0, float("inf"), True, clearance=False)
    assert st["success"] and clearance_holds(built, p, x_free)
    n = scene.robot.n_sections
    q_free = built.scaling.to_q(x_free[:3 * n].reshape(n, 3))
    centre = np.asarray(scene.robot.backbone(q_free, 9)[0])[1, 4]
    doc["obstacles"].append({"name": "ball", "kind": "sphere", "radius": 0.03,
                             "position": centre.tolist()})
    blocked = scene_from_dict(doc)
    ws = PlannerWorkspace()
    built, p, _ = _scene_start_x(blocked, ws)
    assert not clearance_holds(built, p, x_free)
    res = solve_ik(blocked, ws, np.random.default_rng(0))
    assert res.found and accepted_goal(blocked, res.solutions[0])
    assert res.returns[0] == "gn:free:Solve_Succeeded" and len(res.returns) > 1
    pts = np.asarray(blocked.robot.backbone(res.solutions[0], 33)[0])
    for sec, section_pts in zip(blocked.robot.sections, pts, strict=True):
        gaps = np.linalg.norm(section_pts - centre, axis=1) - 0.03 - sec.diameter / 2
        assert gaps.min() >= blocked.planner.clearance


def test_gauss_newton_first_ipopt_where_it_fails(monkeypatch, capfd) -> None:
    """solve_ik tries the Gauss-Newton SQP first and IPOPT from the same start when it
    fails; either way the goal returned is verified. Both solvers are silent."""
    from planner.nlp import SolverOptions

    scene = load_scene(f"{SCENES}/cluttered-reach.yaml")
    res = solve_ik(scene, PlannerWorkspace(), np.random.default_rng(0))
    assert res.found and any(r.startswith("gn:") for r in res.returns)
    assert accepted_goal(scene, res.solutions[0])
    # a Gauss-Newton SQP of one iteration fails every time: IPOPT finds the goal
    starved = PlannerWorkspace(SolverOptions(gauss_newton_iter=1))
    res = solve_ik(scene, starved, np.random.default_rng(0))
    assert res.found and accepted_goal(scene, res.solutions[0])
    gn = [r for r in res.returns if r.startswith("gn:")]
    assert gn and not any(r == "gn:Solve_Succeeded" for r in gn)
    assert any(not r.startswith("gn:") for r in res.returns)
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    # without it, IPOPT alone
    plain = PlannerWorkspace(SolverOptions(gauss_newton_ik=False))
    res = solve_ik(scene, plain, np.random.default_rng(0))
    assert res.found and not any(r.startswith("gn:") for r in res.returns)


def test_sqp_only_leaves_ipopt_out() -> None:
    """With ``sqp_only``, a Gauss-Newton SQP that fails is the end of a start: the SQP
    of one iteration fails everywhere, so nothing is found, and no IPOPT solve ran; where
    the SQP succeeds, the same goal as without it."""
    from planner.nlp import SolverOptions

    scene = load_scene(f"{SCENES}/cluttered-reach.yaml")
    starved = PlannerWorkspace(SolverOptions(gauss_newton_iter=1))
    res = solve_ik(scene, starved, np.random.default_rng(0), starts=3, sqp_only=True)
    assert not res.found and res.solves > 0
    assert all(r.startswith("gn:") for r in res.returns)
    ws = PlannerWorkspace()
    a = solve_ik(scene, ws, np.random.default_rng(0), sqp_only=True)
    b = solve_ik(scene, ws, np.random.default_rng(0))
    assert a.found and all(r.startswith("gn:") for r in a.returns)
    np.testing.assert_array_equal(a.solutions[0], b.solutions[0])
    assert accepted_goal(scene, a.solutions[0])


def test_goal_miss_against_the_arc_tip() -> None:
    """One arc in the x-z plane, s = 0.24 m, kappa = 5 /m: its tip is at ((1 - cos ks) / k,
    0, sin(ks) / k); a goal there is met, one 1.5 tolerances off it is not."""
    import math

    s, k = 0.24, 5.0
    tip = [(1 - math.cos(k * s)) / k, 0.0, math.sin(k * s) / k]
    q = np.array([[s, k, 0.0]])
    scene = scene_from_dict(one_section(tip))
    assert goal_miss(scene, q) is None
    off = scene_from_dict(one_section([tip[0], 1.5 * scene.goal.tolerance, tip[2]]))
    why = goal_miss(off, q)
    assert why is not None and why.startswith("goal: tip 0.0075 m from the goal")


def test_unjudged_ik_goals_meet_the_tip_tolerance_without_the_check() -> None:
    """``judge=False``: no verify of the candidates, and the
    goal returned still has its tip within the tolerance (measured here) and, on this scene,
    is one verify accepts."""
    scene = load_scene(f"{SCENES}/cluttered-reach.yaml")
    res = solve_ik(scene, PlannerWorkspace(), np.random.default_rng(0), sqp_only=True,
                   judge=False)
    assert res.found
    tip = scene.robot.tip_transform(res.solutions[0])[:3, 3]
    assert np.linalg.norm(tip - scene.goal.position) <= scene.goal.tolerance
    assert accepted_goal(scene, res.solutions[0])


def test_gauss_newton_tolerance_reaches_the_sqp() -> None:
    """A tighter dual tolerance costs the SQP more iterations from the same starts, and
    every goal it returns is still one verify accepts."""
    from planner.nlp import SolverOptions

    scene = load_scene(f"{SCENES}/cluttered-reach.yaml")
    iterations = []
    for tol in (1e-1, 1e-7):
        res = solve_ik(scene, PlannerWorkspace(SolverOptions(gauss_newton_tol=tol)),
                       np.random.default_rng(0))
        assert res.found and accepted_goal(scene, res.solutions[0])
        assert res.returns[0] == "gn:free:Solve_Succeeded"
        iterations.append(res.iterations)
    assert iterations[0] < iterations[1]


def test_gauss_newton_line_search_reaches_the_sqp() -> None:
    """CasADi's default line search (3 backtracking steps of 0.8) takes more SQP
    iterations than the planner's (8 of 0.6) from the scene's start on cluttered-reach;
    both end at goals verify accepts, and the default options take the planner's."""
    from planner.nlp import SolverOptions

    scene = load_scene(f"{SCENES}/cluttered-reach.yaml")
    iterations, goals = {}, {}
    for search, beta in ((3, 0.8), (8, 0.6)):
        options = SolverOptions(gauss_newton_line_search=search, gauss_newton_beta=beta)
        res = solve_ik(scene, PlannerWorkspace(options), np.random.default_rng(0))
        assert res.found and accepted_goal(scene, res.solutions[0])
        assert res.returns[0] == "gn:free:Solve_Succeeded"
        iterations[search] = res.iterations
        goals[search] = res.solutions[0]
    assert iterations[8] < iterations[3]
    # the default options search as the planner's: the same iterations to the same goal
    res = solve_ik(scene, PlannerWorkspace(SolverOptions()), np.random.default_rng(0))
    assert res.iterations == iterations[8]
    np.testing.assert_array_equal(res.solutions[0], goals[8])


def test_compiled_gauss_newton_finds_the_same_goals(tmp_path) -> None:
    """The IK compiled (``compile_derivatives``: the structure's cached libraries, one per
    solver with its oracle and derivative functions) takes the same SQP iterations to the
    same goals as in the VM, each accepted by verify; a second build loads the libraries
    instead of compiling again."""
    from plan_scenes import one_section

    from planner.nlp import SolverOptions

    scene = scene_from_dict(one_section([0.012, 0.006, 0.138], obstacles=[
        {"name": "ball", "kind": "sphere", "radius": 0.02, "position": [0.1, 0.05, 0.12]},
        {"name": "slab", "kind": "box", "size": [0.05, 0.05, 0.02],
         "position": [-0.05, -0.05, 0.1], "rpy": [10, 20, 30]}]))
    options = SolverOptions(compile_derivatives=True, cache_dir=str(tmp_path))
    compiled = PlannerWorkspace(options)
    built = compiled.ik(scene)
    for sqp in (built.gauss_newton.full, built.gauss_newton.free):
        assert "External" in str(sqp.get_function("nlp_jac_fg"))
    assert "External" in str(built.solver.get_function("nlp_hess_l"))
    libraries = list(tmp_path.glob("ik-*.so"))
    # IPOPT, the SQP with and without the clearance rows, the bounds
    assert sorted(lib.name.rsplit("-", 1)[1] for lib in libraries) == [
        "aux.so", "gn.so", "gn_free.so", "ipopt.so"]
    stamps = sorted(lib.stat().st_mtime_ns for lib in libraries)
    vm = PlannerWorkspace()
    for seed in range(3):
        a = solve_ik(scene, compiled, np.random.default_rng(seed))
        b = solve_ik(scene, vm, np.random.default_rng(seed))
        assert a.found and b.found and a.returns == b.returns
        assert a.returns[0] == "gn:free:Solve_Succeeded"
        assert a.iterations == b.iterations
        np.testing.assert_allclose(a.solutions[0], b.solutions[0], rtol=1e-9, atol=1e-12)
        assert accepted_goal(scene, a.solutions[0])
    PlannerWorkspace(options).ik(scene)  # from the cache
    assert sorted(lib.stat().st_mtime_ns for lib in tmp_path.glob("ik-*.so")) == stamps


def accepted_goal(scene, q: np.ndarray) -> bool:
    v = verify(scene, q[None])
    return [x.kind for x in v.violations] == [ViolationKind.START]
