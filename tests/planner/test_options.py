"""PlanOptions: one validated set of knobs, the scene's values where a field is None."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.options import OMPL_PLANNERS, PlanOptions, ompl_planner_problem


@pytest.mark.parametrize(("field", "value"), [
    ("seed", -1), ("seed", 1.5), ("seed", True), ("time_limit", 0.0),
    ("time_limit", -2.0), ("time_limit", math.inf), ("time_limit", math.nan),
    ("time_limit", "10"), ("waypoints", 1), ("waypoints", 2.0), ("keep_best", 1),
    ("use_ompl", "yes"), ("compile", None), ("ompl_planner", "PRM"),
    ("ompl_planner", "NoSuchPlanner"), ("ompl_planner", 3), ("obstacle_slots", -1),
    ("obstacle_slots", 2.5), ("obstacle_slots", True), ("obstacle_slots", "3")])
def test_a_bad_value_is_refused_naming_its_field(field, value) -> None:
    with pytest.raises(ValueError, match=rf"^PlanOptions\.{field}: "):
        PlanOptions(**{field: value})


def test_an_unknown_planner_is_accepted_when_ompl_is_off() -> None:
    assert PlanOptions(use_ompl=False, ompl_planner="PRM").ompl_planner == "PRM"


def test_numpy_numbers_become_python_numbers() -> None:
    o = PlanOptions(seed=np.int64(4), time_limit=np.float32(2.5), waypoints=np.int32(7))
    assert (o.seed, o.time_limit, o.waypoints) == (4, 2.5, 7)
    assert type(o.seed) is int and type(o.time_limit) is float and type(o.waypoints) is int


def test_resolved_fills_only_the_fields_left_open() -> None:
    o = PlanOptions(seed=3).resolved(seed=0, time_limit=10.0, waypoints=12)
    assert (o.seed, o.time_limit, o.waypoints) == (3, 10.0, 12)
    o = PlanOptions(time_limit=1.0, waypoints=5).resolved(seed=9, time_limit=10.0,
                                                          waypoints=12)
    assert (o.seed, o.time_limit, o.waypoints) == (9, 1.0, 5)


def test_replace_validates_and_refuses_unknown_names() -> None:
    base = PlanOptions()
    assert base.replace(keep_best=True).keep_best and not base.keep_best  # frozen copy
    with pytest.raises(ValueError, match="waypoints"):
        base.replace(waypoints=0)
    with pytest.raises(TypeError):
        base.replace(no_such_knob=1)


def test_the_planner_names_and_the_refused_ones() -> None:
    assert all(ompl_planner_problem(name) is None for name in OMPL_PLANNERS)
    assert "GIL" in ompl_planner_problem("PRMstar")
    assert "choose one of" in ompl_planner_problem("rrtconnect")
