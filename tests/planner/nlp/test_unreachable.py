"""Certificates of unreachable goals from bounds alone (:mod:`planner.nlp.unreachable`)."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from planner import plan, scene_from_dict
from planner.geometry.wrap import winding_angle
from planner.nlp.unreachable import inscribed_radius, unreachable
from planner.result import PlanStatus

ROOT = Path(__file__).resolve().parents[3]
BASE = yaml.safe_load((ROOT / "scenes" / "wrap-pole.yaml").read_text())
WOUND = 0.60  # sections 2 and 3 of wrap-pole: 0.30 m at most each


def _scene(radius: float, length: float, angle_deg: float, kind: str = "cylinder",
           **extra: object):
    """wrap-pole with its pole (along y, 10 cm in front of the base) replaced."""
    doc = copy.deepcopy(BASE)
    pole = {"name": "pole", "kind": kind, "position": [0.104 + radius, 0, 0.186],
            "rpy": [90, 0, 0]}
    if kind == "box":
        pole["size"] = [2 * radius, 2 * radius + 0.04, length]
    else:
        pole.update(radius=radius, length=length)
    doc["obstacles"] = [pole]
    doc["goal"]["angle"] = angle_deg
    doc["goal"].update(extra)
    return scene_from_dict(doc)


def test_a_winding_longer_than_the_sections_is_refused_with_the_reason() -> None:
    """A 2 m pole of radius 0.2 m (the arm reaches 0.9 m along it): sections of 0.6 m in
    all wind at most 0.6 / 0.2 rad = 171.9 deg about it, so 200 deg has no configuration,
    and 150 deg no certificate."""
    why = unreachable(_scene(0.2, 2.0, 200))
    assert why is not None and "171.9 deg" in why and "200 deg" in why
    assert unreachable(_scene(0.2, 2.0, 150)) is None


def test_the_plan_says_unreachable_before_building_anything() -> None:
    result = plan(_scene(0.2, 2.0, 200), use_ompl=False)
    assert result.status is PlanStatus.UNREACHABLE_GOAL and not result.success
    assert "wind at most" in result.message
    assert result.timings["build"] == 0.0 and result.timings["ik"] == 0.0
    assert result.path.shape[0] == 0


def test_no_certificate_where_the_arm_reaches_past_an_end() -> None:
    """A pole 0.4 m long: the arm (0.9 m) reaches past its ends, where a curve can wind
    close to the axis, so the bound does not apply."""
    assert unreachable(_scene(0.2, 0.4, 200)) is None


def test_the_bound_holds_for_circles_about_the_axis() -> None:
    """Independent check of the bound's premise: backbone points on circles of radius
    rho' >= rho about the axis, 0.6 m of arc in all, wind exactly 0.6 / rho' rad (the
    polyline's winding), never more than 0.6 / rho."""
    rho = 0.2
    for rho_p in (0.2, 0.25, 0.4):
        t = np.linspace(0.0, WOUND / rho_p, 400)
        pts = np.stack([rho_p * np.cos(t), 0.3 * t / t[-1], rho_p * np.sin(t)], axis=1)
        turned = abs(winding_angle(pts, np.zeros(3), np.array([0.0, 1.0, 0.0])))
        assert turned == pytest.approx(WOUND / rho_p, rel=1e-9)
        assert turned <= WOUND / rho + 1e-12


def test_a_box_wound_about_its_own_axis_uses_its_smaller_half_side() -> None:
    scene = _scene(0.2, 2.0, 200, kind="box",
                   axis={"point": [0.304, 0.0, 0.186], "direction": [0, 1, 0]})
    box = scene.obstacle("pole")
    base = scene.robot.T_world_base[:3, 3]
    goal = scene.goal
    assert inscribed_radius(box, goal.axis_point, goal.axis_direction, base,
                            scene.robot.max_length) == pytest.approx(0.2)
    assert unreachable(scene) is not None
    # an axis off the box's centre line has no bound
    off = goal.axis_point + np.array([0.05, 0.0, 0.0])
    assert inscribed_radius(box, off, goal.axis_direction, base, 0.9) is None


def test_a_reach_goal_beyond_the_reach_bound_is_refused() -> None:
    doc = yaml.safe_load((ROOT / "scenes" / "cluttered-reach.yaml").read_text())
    scene = scene_from_dict(doc)
    longest = scene.robot.max_length
    base = scene.robot.T_world_base[:3, 3]
    doc["goal"]["position"] = (base + np.array([0, 0, longest + 0.05])).tolist()
    why = unreachable(scene_from_dict(doc))
    assert why is not None and "beyond the arm's reach" in why
    doc["goal"]["position"] = (base + np.array([0, 0, longest - 0.05])).tolist()
    assert unreachable(scene_from_dict(doc)) is None
    assert math.isfinite(longest)


def _reach(obstacles: list[dict], goal: list[float] | None = None):
    """cluttered-reach with its obstacles replaced (the goal kept unless given)."""
    doc = yaml.safe_load((ROOT / "scenes" / "cluttered-reach.yaml").read_text())
    doc["obstacles"] = obstacles
    if goal is not None:
        doc["goal"]["position"] = goal
    return scene_from_dict(doc)


def _shell(centre: np.ndarray, cavity: float, wall: float, skip: int | None = None
           ) -> list[dict]:
    """Six boxes closing a cubic cavity of half side ``cavity`` about ``centre`` with walls
    ``wall`` thick (wall ``skip`` left out), corners overlapping."""
    out = []
    side = 2 * (cavity + wall)
    for i, (axis, sign) in enumerate((a, s) for a in range(3) for s in (-1, 1)):
        if i == skip:
            continue
        size = [side] * 3
        size[axis] = wall
        pos = np.array(centre, float)
        pos[axis] += sign * (cavity + wall / 2)
        out.append({"name": f"wall{i}", "kind": "box", "size": size, "position": pos.tolist()})
    return out


def test_a_goal_deeper_inside_an_obstacle_than_the_tolerance_is_refused() -> None:
    """A ball of radius R about the goal: a tip within the tolerance t lies R - t inside
    it when R > t; with R < t a tip can meet the goal outside the ball."""
    scene = _reach([])
    goal, t = scene.goal.position, scene.goal.tolerance
    ball = {"name": "ball", "kind": "sphere", "radius": 3 * t, "position": goal.tolist()}
    why = unreachable(_reach([ball]))
    assert why is not None and f"{3 * t:.4g} m inside 'ball'" in why
    ball["radius"] = 0.8 * t
    assert unreachable(_reach([ball])) is None


def test_a_goal_closed_in_by_six_walls_is_refused_and_an_open_box_is_not() -> None:
    """Walls 3 cm thick about a 6 cm cavity around the goal, the base outside: every curve
    from the base to the goal crosses a wall. With a wall left out, or walls thinner than
    the finest grid can see (1 mm), there is no certificate (and none is claimed)."""
    scene = _reach([])
    goal = scene.goal.position
    why = unreachable(_reach(_shell(goal, 0.03, 0.03)))
    assert why is not None and "enclosed" in why
    for skip in range(6):
        assert unreachable(_reach(_shell(goal, 0.03, 0.03, skip=skip))) is None
    assert unreachable(_reach(_shell(goal, 0.03, 0.001))) is None
    # the goal off-centre in the cavity (the grid's cells then straddle the walls): shut
    shifted = _shell(np.add(goal, (0.012, -0.008, 0.005)), 0.03, 0.03)
    assert unreachable(_reach(shifted)) is not None


def test_the_plan_refuses_an_enclosed_goal_before_building_anything() -> None:
    scene = _reach(_shell(_reach([]).goal.position, 0.03, 0.03))
    result = plan(scene, use_ompl=False)
    assert result.status is PlanStatus.UNREACHABLE_GOAL and "enclosed" in result.message
    assert result.timings["build"] == 0.0 and result.timings["ik"] == 0.0
