"""Small scenes built in code for the planner's tests."""

from __future__ import annotations


def one_section(goal: list[float], start_length: float = 0.19,
                obstacles: list | None = None, name: str = "small") -> dict:
    """A one-section cable arm (0.1-0.3 m, rest 0.2 m) reaching for ``goal`` [m]."""
    return {
        "version": 1, "name": name,
        "robot": {"sections": [{"length": {"min": 0.1, "max": 0.3}, "diameter": 0.03,
                                "actuation": {"kind": "cables", "count": 3, "offset": 0.01,
                                              "tension": {"min": 0, "max": 50}},
                                "stiffness": {"bending": 0.05, "axial": 300.0,
                                              "rest_length": 0.2}}]},
        "start": [{"length": start_length}],
        "obstacles": obstacles or [],
        "goal": {"kind": "reach", "position": goal},
    }
