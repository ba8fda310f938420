"""Small scenes built in code for the planner's tests, and the shipped scenes' folder."""

from __future__ import annotations

from pathlib import Path

#: The repository, its shipped scenes and their YAML files (sorted).
REPO = Path(__file__).resolve().parents[2]
SCENES = REPO / "scenes"
EXAMPLES = sorted(SCENES.glob("*.yaml"))

#: The stiffness of :func:`one_section`'s arm.
STIFFNESS = {"bending": 0.05, "axial": 300.0, "rest_length": 0.2}


def cable_section(*, length: tuple[float, float] = (0.1, 0.3), diameter: float = 0.03,
                  offset: float = 0.01, tension: float = 50, stiffness: dict | None = None
                  ) -> dict:
    """A section dict with three cables (tension 0 to ``tension`` [N]); with ``stiffness``
    (a copy of it) when given."""
    section = {"length": {"min": length[0], "max": length[1]}, "diameter": diameter,
               "actuation": {"kind": "cables", "count": 3, "offset": offset,
                             "tension": {"min": 0, "max": tension}}}
    if stiffness is not None:
        section["stiffness"] = dict(stiffness)
    return section


def one_section(goal: list[float], start_length: float = 0.19,
                obstacles: list | None = None, name: str = "small") -> dict:
    """A one-section cable arm (0.1-0.3 m, rest 0.2 m) reaching for ``goal`` [m]."""
    return {
        "version": 1, "name": name,
        "robot": {"sections": [cable_section(stiffness=STIFFNESS)]},
        "start": [{"length": start_length}],
        "obstacles": obstacles or [],
        "goal": {"kind": "reach", "position": goal},
    }


def one_section_yaml(goal: str, *, name: str | None = None, obstacles: tuple[str, ...] = (),
                     speed: str | None = None, stiffness: str | None = None) -> str:
    """The YAML text of a one-section cable arm (0.10-0.30 m, 4 cm, cables of 60 N at
    most, starting straight at 0.20 m) reaching for ``goal`` (a YAML list, e.g. ``"[0.1, 0,
    0.2]"``); ``obstacles``: YAML flow mappings, one a line; ``speed``, ``stiffness``: the
    actuation's speed and the stiffness mapping, as YAML text."""
    lines = ["version: 1"] + ([f"name: {name}"] if name else []) + [
        "robot:", "  sections:", "    - length: {min: 0.10, max: 0.30}", "      diameter: 0.04",
        "      actuation: {kind: cables, count: 3, offset: 0.015, "
        + (f"speed: {speed}, " if speed else "") + "tension: {min: 0, max: 60}}"]
    if stiffness:
        lines.append(f"      stiffness: {stiffness}")
    lines += ["start:", "  - {length: 0.20}"]
    if obstacles:
        lines += ["obstacles:"] + [f"  - {o}" for o in obstacles]
    lines.append(f"goal: {{kind: reach, position: {goal}}}")
    return "\n".join(lines) + "\n"


def write_scene(folder: Path, text: str, name: str = "scene.yaml") -> Path:
    """``text`` written to ``folder / name``; its path."""
    path = Path(folder) / name
    path.write_text(text)
    return path


def narrow_passage(tmp_path: Path):
    """A certified narrow-passage problem, written into ``tmp_path`` and loaded
    (planner.bench.certified.gen_narrow: the goal behind a square hole in a wall, its
    straight line blocked, which the single arc to the goal threads)."""
    from planner import load_scene
    from planner.bench.certified.families import generate_family

    return load_scene(generate_family("narrow-passage", 1, 5, tmp_path)[0]["file"])
