"""One seeded draw of a benchmark problem: a family's base scene mapping, varied.

:func:`draw_problem` copies the base scene mapping (plain data, in the base scene's length
unit) and applies the family's variant and random variations: the section-length scale,
obstacle pose and size jitter, the reach goal's jitter and the extra clutter obstacles.
Mesh poses come from the *layout* generator (one per mesh layout; layout 0 keeps the base
scene's mesh poses), everything else from the problem's own generator, because a built
NLP bakes the mesh poses in (see :mod:`planner.bench.suite`). Amounts given in metres are
converted to the base scene's unit (:data:`UNIT_METRES`). Floats are rounded to 7
decimals: the problem's scene is built from the rounded mapping, the numbers its written
file holds.
"""

from __future__ import annotations

import copy
import zlib
from typing import Any

import numpy as np

from planner.bench.spec import Family, Jitter

#: Metres per scene length unit.
UNIT_METRES = {"m": 1.0, "cm": 0.01, "mm": 0.001}


class DrawError(ValueError):
    """A random draw that cannot make a problem (counts as an ill-posed attempt)."""


# ---- seeds ----
def text_key(text: str) -> int:
    """The CRC-32 of ``text`` (UTF-8): a stable integer key of a family name or problem id."""
    return zlib.crc32(text.encode("utf-8"))


def seeded_rng(suite_seed: int, *key: int) -> np.random.Generator:
    """The generator of ``SeedSequence(suite_seed, spawn_key=key)``."""
    return np.random.default_rng(np.random.SeedSequence(int(suite_seed), spawn_key=key))


# ---- variations of a scene mapping ----
def _size_keys(kind: str) -> tuple[str, ...]:
    return {"box": ("size",), "sphere": ("radius",), "cylinder": ("radius", "length"),
            "capsule": ("radius", "length"), "mesh": ()}[kind]


def _scale_lengths(doc: dict, factor: float) -> None:
    """Scale every section's length range, rest length, actuator lengths and start."""
    if factor == 1.0:
        return
    for sec in doc["robot"]["sections"]:
        sec["length"] = {k: v * factor for k, v in sec["length"].items()}
        if "stiffness" in sec and "rest_length" in sec["stiffness"]:
            sec["stiffness"]["rest_length"] *= factor
        act = sec.get("actuation", {})
        if "length" in act:
            act["length"] = {k: v * factor for k, v in act["length"].items()}
    for row in doc["start"]:
        row["length"] = row["length"] * factor
        if "curvature" in row:
            row["curvature"] = row["curvature"] / factor


def _jitter_pose(ob: dict, rng: np.random.Generator, jit: Jitter, unit: float) -> None:
    if jit.position > 0:
        pos = np.asarray(ob.get("position", [0, 0, 0]), float)
        ob["position"] = (pos + rng.uniform(-1, 1, 3) * jit.position / unit).tolist()
    if jit.yaw > 0 and "quaternion" not in ob:
        rpy = list(ob.get("rpy", [0.0, 0.0, 0.0]))
        rpy[2] = float(rpy[2]) + float(rng.uniform(-1, 1)) * jit.yaw
        ob["rpy"] = rpy


def _jitter_size(ob: dict, rng: np.random.Generator, jit: Jitter) -> None:
    if jit.size <= 0:
        return
    for key in _size_keys(ob["kind"]):
        value = ob[key]
        if isinstance(value, list):
            ob[key] = [v * (1 + float(rng.uniform(-1, 1)) * jit.size) for v in value]
        else:
            ob[key] = value * (1 + float(rng.uniform(-1, 1)) * jit.size)


def _clutter_items(fam: Family, rng: np.random.Generator, count: int, unit: float,
                   goal_m: np.ndarray | None, base_m: np.ndarray) -> list[dict]:
    c = fam.clutter
    assert c is not None
    lo, hi = np.asarray(c.region[0]), np.asarray(c.region[1])
    items: list[dict] = []
    for _ in range(200 * count):
        if len(items) == count:
            break
        p = rng.uniform(lo, hi)
        size = float(rng.uniform(*c.size))
        reach = size if c.kind != "mesh" else 0.05 * size  # a rock is ~5 cm at scale 1
        if np.hypot(*(p - base_m)[:2]) < c.keep_out_axis + reach:
            continue
        if goal_m is not None and np.linalg.norm(p - goal_m) < c.keep_out_goal + reach:
            continue
        name = f"clutter{len(items)}"  # CasADi names: no "-"
        pos = (p / unit).tolist()
        if c.kind == "sphere":
            items.append({"name": name, "kind": "sphere", "radius": size / unit,
                          "position": pos})
        elif c.kind == "box":
            items.append({"name": name, "kind": "box", "size": [2 * size / unit] * 3,
                          "position": pos,
                          "rpy": [0.0, 0.0, float(rng.uniform(0, 90))]})
        else:
            items.append({"name": name, "kind": "mesh", "file": c.file,
                          "scale": 0.01 * size / unit, "position": pos,
                          "rpy": rng.uniform(0, 360, 3).tolist()})
    if len(items) < count:
        raise DrawError(f"clutter: placed {len(items)} of {count} obstacles in the region "
                        "outside the keep-out distances")
    return items


def _round(x: Any) -> Any:
    if isinstance(x, float):
        return round(x, 7)
    if isinstance(x, list):
        return [_round(v) for v in x]
    if isinstance(x, dict):
        return {k: _round(v) for k, v in x.items()}
    return x


def draw_problem(fam: Family, base: dict, suite_seed: int, index: int, attempt: int
                 ) -> tuple[dict, int]:
    """One candidate scene mapping of problem ``index`` (mesh paths absolute) and its
    variant.

    Raises:
        DrawError: the clutter does not fit the region outside the keep-out distances.
    """
    variant = index % fam.variants
    scale, count, layout = fam.variant(variant)
    doc = copy.deepcopy(base)
    unit = UNIT_METRES[doc.get("units", {}).get("length", "m")]
    fam_key = text_key(fam.name)
    rng = seeded_rng(suite_seed, fam_key, index, attempt)
    layout_rng = seeded_rng(suite_seed, fam_key, 0xA11, layout)
    _scale_lengths(doc, scale)
    doc["name"] = f"{fam.name}-{index:04d}"
    for ob in doc.get("obstacles", []):
        if ob["kind"] == "mesh":
            ob["file"] = str((fam.base.parent / ob["file"]).resolve())
        if ob["name"] in fam.fixed:
            continue
        # mesh poses are baked into the NLP: drawn per layout, not per problem
        pose_rng = layout_rng if ob["kind"] == "mesh" else rng
        if ob["name"] not in fam.fixed_pose and (ob["kind"] != "mesh" or layout > 0):
            _jitter_pose(ob, pose_rng, fam.obstacles, unit)
        if ob["kind"] != "mesh":
            _jitter_size(ob, rng, fam.obstacles)
    goal = doc["goal"]
    goal_m = None
    if goal["kind"] == "reach":
        if fam.goal.position > 0:
            goal["position"] = (np.asarray(goal["position"], float) + rng.uniform(-1, 1, 3)
                                * fam.goal.position / unit).tolist()
        goal_m = np.asarray(goal["position"], float) * unit
    if fam.clutter and count:
        base_m = np.asarray(doc.get("robot", {}).get("base", {}).get("position", [0, 0, 0]),
                            float) * unit
        crng = layout_rng if fam.clutter.kind == "mesh" else rng
        doc.setdefault("obstacles", []).extend(
            _clutter_items(fam, crng, count, unit, goal_m, base_m))
    return _round(doc), variant
