"""The planner on accepted but extreme scenes: a status and a message, never a traceback,
and never a success that the judge does not accept on its own."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml
from plan_scenes import SCENES

from planner import plan, scene_from_dict
from planner.result import PlanStatus
from planner.verification import verify

BASE = yaml.safe_load((SCENES / "cluttered-reach.yaml").read_text())


def _thousands_of_obstacles(doc: dict) -> None:
    """2000 small spheres on a shell 1.5-2.5 m from the base: out of the arm's way."""
    rng = np.random.default_rng(0)
    u = rng.normal(size=(2000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    centres = u * rng.uniform(1.5, 2.5, size=(2000, 1))
    doc["obstacles"] += [{"name": f"far{i}", "kind": "sphere", "radius": 0.01,
                          "position": c.tolist()} for i, c in enumerate(centres)]


def _goal_on_a_surface(doc: dict) -> None:
    """A ball whose surface passes through the goal point."""
    goal = np.asarray(doc["goal"]["position"], float)
    doc["obstacles"].append({"name": "touching", "kind": "sphere", "radius": 0.03,
                             "position": (goal + np.array([0.03, 0.0, 0.0])).tolist()})


def _zero_clearance(doc: dict) -> None:
    doc.setdefault("planner", {})["clearance"] = 0.0


def _one_length(doc: dict) -> None:
    """Every section's length range a micrometre wide: about one length each."""
    for sec, row in zip(doc["robot"]["sections"], doc["start"], strict=True):
        sec["length"] = {"min": row["length"] - 1e-6, "max": row["length"] + 1e-6}


def _start_in_collision(doc: dict) -> None:
    doc["obstacles"].append({"name": "at-base", "kind": "sphere", "radius": 0.05,
                             "position": [0.0, 0.0, 0.05]})


CASES = {"thousands of obstacles": _thousands_of_obstacles,
         "goal on an obstacle's surface": _goal_on_a_surface,
         "zero clearance": _zero_clearance,
         "limits leaving about one length": _one_length,
         "start in collision": _start_in_collision}


@pytest.mark.parametrize("name", sorted(CASES))
def test_extreme_scenes_get_a_status_and_never_a_false_success(name: str) -> None:
    doc = copy.deepcopy(BASE)
    CASES[name](doc)
    scene = scene_from_dict(doc, source=name)
    result = plan(scene, use_ompl=False, time_limit=4.0)
    assert isinstance(result.status, PlanStatus) and result.message
    if result.success:
        assert verify(scene, result.path).accepted
    else:
        assert result.path.shape[0] == 0 or not verify(scene, result.path).accepted
    if name == "start in collision":
        assert result.status is PlanStatus.INVALID_START and "at-base" in result.message


@pytest.mark.parametrize("claims", ["Invalid_Number_Detected", "Solve_Succeeded"])
def test_non_finite_solver_values_end_the_candidate_not_the_plan(claims, monkeypatch,
                                                                 tmp_path):
    """Every trajectory solve returns NaN variables, reporting an invalid number or,
    falsely, success, on a certified detour problem (its straight line blocked): the plan
    still ends with a status and a message, and no success."""
    import planner.nlp.refine as refine
    from planner import load_scene
    from planner.bench.certified.families import generate_family

    calls = []

    def poisoned(built, p, x0, deadline, *args, **kwargs):
        calls.append(claims)
        stats = {"return_status": claims, "success": claims == "Solve_Succeeded",
                 "iter_count": 3}
        return np.full_like(np.asarray(x0, float), np.nan), stats, float("nan")

    monkeypatch.setattr(refine, "solve", poisoned)
    scene = load_scene(generate_family("detour-reach", 1, 11, tmp_path)[0]["file"])
    result = plan(scene, use_ompl=False, use_pushed=False, use_leader=False, time_limit=4.0)
    assert calls  # the NLP ran
    assert isinstance(result.status, PlanStatus) and result.message
    assert not result.success
    assert result.path.shape[0] == 0 or not verify(scene, result.path).accepted
