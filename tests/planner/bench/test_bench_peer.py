"""The OMPL-only peer (planner/bench/peer.py, peer_worker.py, baselines.run_peer): states
held by construction, the goal's efforts, determinism per seed, and verify as the judge of
its verdict."""

from __future__ import annotations

import numpy as np
import pytest
from plan_scenes import cable_section

from kinematics import Statics
from planner import scene_from_dict
from planner.bench import peer, peer_worker
from planner.bench.baselines import PLANNERS, BenchStatus, needs, resolve
from planner.nlp import PlannerWorkspace

STIFF = {"bending": 0.02, "axial": 3000.0, "rest_length": 0.2}


def _scene(gravity: bool = False) -> object:
    """Two cable sections (0.1-0.3 m, rest 0.2 m, 50 N cables), a ball beside the arm; the
    goal is the tip of :data:`Q_GOAL` (a bend held by the cables)."""
    sections = [cable_section(stiffness=STIFF), cable_section(stiffness=STIFF)]
    sections[1]["actuation"]["angle"] = 60
    if gravity:
        for sec in sections:
            sec["mass"] = 0.05
    d = {"version": 1, "name": "peer", "robot": {"sections": sections},
         "start": [{"length": 0.19}, {"length": 0.19}],
         "obstacles": [{"name": "ball", "kind": "sphere", "radius": 0.03,
                        "position": [-0.12, 0.0, 0.2]}],
         "goal": {"kind": "reach", "position": [0.0, 0.0, 0.3], "tolerance": 0.005},
         "planner": {"clearance": 0.005, "time_limit": 10}}
    if gravity:
        d["gravity"] = [0, 0, -9.81]
    scene = scene_from_dict(d)
    tip = scene.robot.tip_transform(_goal(scene))[:3, 3]
    d["goal"]["position"] = [float(x) for x in tip]
    return scene_from_dict(d)


def _goal(scene: object) -> np.ndarray:
    """A goal configuration ``(2, 3)``: the shape of mid-range tensions on one side."""
    checker = peer.PeerChecker(scene)
    u = np.array([0.3, 0.05, 0.05, 0.25, 0.05, 0.05])
    q, held = checker.map.configurations(u[None])
    assert held[0]
    return q[0]


def test_sampled_states_are_held_by_statics_and_inside_the_limits():
    scene = _scene()
    checker = peer.PeerChecker(scene)
    u = np.random.default_rng(3).random((200, checker.map.dim))
    ok, q, dist = checker.check(u)
    assert 10 < ok.sum() < 200  # some leave the limits or hit the ball
    statics = Statics(scene.robot)
    results = statics.batch(q[ok])
    assert all(r.feasible for r in results)
    for r, x in zip(results, checker.map.efforts(u[ok]), strict=True):
        assert np.allclose(r.efforts, x, atol=1e-9)  # square A: the very efforts sampled
    assert all(not scene.robot.limit_violations(qi) for qi in q[ok])
    assert np.all(dist[ok] >= checker.required)


def test_forward_statics_under_gravity_is_the_librarys():
    scene = _scene(gravity=True)
    emap = peer.EffortMap(scene)
    u = np.random.default_rng(1).random((6, emap.dim)) * 0.3
    q, held = emap.configurations(u)
    assert held.all()
    statics = Statics(scene.robot, scene.gravity, scene.payload_mass)
    for ui, qi in zip(u, q, strict=True):
        assert np.allclose(statics.shape_from_efforts(emap.efforts(ui)), qi, atol=1e-9)
        assert np.allclose(statics.residual(qi, emap.efforts(ui)), 0.0, atol=1e-7)


def test_the_goal_state_maps_back_to_the_goal_configuration():
    scene = _scene(gravity=True)
    checker = peer.PeerChecker(scene)
    q_goal = _goal(scene)
    u, why = peer.goal_state(checker, q_goal)
    assert u is not None, why
    q, held = checker.map.configurations(u[None])
    assert held[0] and np.allclose(q[0], q_goal, atol=1e-8)


def test_a_motion_checks_pieces_at_verifys_spacing():
    scene = _scene()
    checker = peer.PeerChecker(scene)
    u_a, _ = peer.goal_state(checker, scene.start)
    u_b, _ = peer.goal_state(checker, _goal(scene))
    valid, qs = checker.motion(u_a, u_b)
    assert valid
    path = np.concatenate([scene.start[None], qs])
    from planner.geometry.motion import displacement_bound

    assert np.all(displacement_bound(scene.robot, path[:-1], path[1:]) <= checker.spacing)


def test_the_same_seed_gives_the_same_path():
    scene = _scene()
    q_goal = _goal(scene)
    a = peer_worker.peer_solve(scene, q_goal, seed=7, time_limit=10.0, planner_name="RRTConnect")
    b = peer_worker.peer_solve(scene, q_goal, seed=7, time_limit=10.0, planner_name="RRTConnect")
    assert a.path is not None and b.path is not None
    assert np.array_equal(a.path, b.path)
    assert np.array_equal(a.path[0], scene.start) and np.array_equal(a.path[-1], q_goal)


class _IK:
    """A stand-in for :func:`planner.nlp.ik.solve_ik`'s result."""

    def __init__(self, q: np.ndarray) -> None:
        self.found, self.solutions = True, [q]


@pytest.mark.parametrize("spoil", [False, True])
def test_solved_means_verify_accepted_the_returned_path(monkeypatch, spoil):
    scene = _scene()
    q_goal = _goal(scene)
    path = scene.start + np.linspace(0.0, 1.0, 40)[:, None, None] * (q_goal - scene.start)
    if spoil:  # ends short of the goal: verify rejects it
        path = path[:-5]

    def fake_solve(scene, q, **kw):
        return peer.PeerResult(path.copy(), "Exact solution")

    monkeypatch.setattr("planner.nlp.ik.solve_ik", lambda *a, **kw: _IK(q_goal))
    monkeypatch.setattr(peer_worker, "peer_solve", fake_solve)
    attempt = resolve("ompl-peer-rrtconnect")(scene, seed=0, time_limit=10.0,
                                              workspace=PlannerWorkspace())
    assert attempt.verification is not None
    assert attempt.verification.accepted is (not spoil)
    assert (attempt.status is BenchStatus.SOLVED) is (not spoil)
    if spoil:
        assert attempt.status is BenchStatus.VERIFICATION_FAILED


def test_the_peers_are_registered():
    for name in ("ompl-peer-rrtconnect", "ompl-peer-bitstar", "ompl-peer-aorrtc"):
        assert name in PLANNERS and needs(name) == ("ik",) and callable(resolve(name))
