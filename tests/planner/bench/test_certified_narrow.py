"""The ``narrow-passage`` family (planner.bench.certified.gen_narrow), registered here only:
its problems are certified (judge, independent check, blocked straight line), the witness
threads the wall's hole by a follow-the-leader motion, the hole read back from the scene
file's boxes is 5-15 mm wider than the passing section's diameter plus twice the
clearance, and the same seed gives the same bytes."""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import yaml

import planner
from kinematics import Statics
from planner.bench.certified import families
from planner.bench.certified.check import certify_blocked, certify_path
from planner.bench.certified.families import generate_family
from planner.bench.certified.gen_narrow import _leg_cover, _passing, narrow_draw
from planner.bench.certified.gen_robots import CABLE3
from planner.bench.certified.gen_scene import Context, Reject
from planner.bench.certified.indep_fk import backbone_points
from planner.verification import ViolationKind

NAME = "narrow-passage"
SEED = 3
COUNT = 3
WALL = ("wall-left", "wall-right", "wall-bottom", "wall-top")


@pytest.fixture(scope="module")
def rows(tmp_path_factory: pytest.TempPathFactory) -> Iterator[list[dict]]:
    assert families.FAMILIES[NAME].draw is narrow_draw
    yield generate_family(NAME, COUNT, SEED, tmp_path_factory.mktemp("narrow"))


def _load(row: dict) -> tuple[dict, np.ndarray, planner.Scene, dict]:
    doc = yaml.safe_load(Path(row["file"]).read_text(encoding="utf-8"))
    witness = json.loads(Path(row["witness"]).read_text(encoding="utf-8"))
    return doc, np.asarray(witness["path"], float), planner.load_scene(row["file"]), witness


def _rotation(rpy_deg: list[float]) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` of the scene format (degrees)."""
    r, p, y = np.radians(rpy_deg)
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    return rz @ ry @ rx


def _plate(doc: dict) -> dict:
    """The wall read from the scene's boxes: their common rotation ``R`` (columns: the
    plate's x, y and normal), the hole's centre ``c`` (3,), widths ``wx``, ``wy``,
    thickness ``t`` and the plate's half extent ``half`` [m]. Asserts that the four boxes
    share one plane and orientation and tile a square plate around the hole."""
    boxes = {o["name"]: o for o in doc["obstacles"] if o["name"] in WALL}
    assert set(boxes) == set(WALL) and all(b["kind"] == "box" for b in boxes.values())
    R = _rotation(boxes["wall-left"]["rpy"])
    t = boxes["wall-left"]["size"][2]
    local = {}
    for name, b in boxes.items():
        assert b["rpy"] == boxes["wall-left"]["rpy"] and b["size"][2] == t
        local[name] = (R.T @ np.asarray(b["position"], float), np.asarray(b["size"], float))
    zs = [p[2] for p, _ in local.values()]
    assert max(zs) - min(zs) < 1e-6  # one plane

    def lo(name: str, axis: int) -> float:
        return local[name][0][axis] - local[name][1][axis] / 2

    def hi(name: str, axis: int) -> float:
        return local[name][0][axis] + local[name][1][axis] / 2

    wx = lo("wall-right", 0) - hi("wall-left", 0)
    wy = lo("wall-top", 1) - hi("wall-bottom", 1)
    # bottom and top fill the gap between left and right; left and right span it all
    for name in ("wall-bottom", "wall-top"):
        assert lo(name, 0) == pytest.approx(hi("wall-left", 0), abs=1e-6)
        assert hi(name, 0) == pytest.approx(lo("wall-right", 0), abs=1e-6)
    assert lo("wall-left", 1) == pytest.approx(lo("wall-bottom", 1), abs=1e-6)
    assert hi("wall-left", 1) == pytest.approx(hi("wall-top", 1), abs=1e-6)
    centre_local = np.array([(lo("wall-right", 0) + hi("wall-left", 0)) / 2,
                             (lo("wall-top", 1) + hi("wall-bottom", 1)) / 2, zs[0]])
    half = (hi("wall-right", 0) - lo("wall-left", 0)) / 2
    return {"R": R, "c": R @ centre_local, "wx": wx, "wy": wy, "t": t, "half": half}


def _local(plate: dict, p: np.ndarray) -> np.ndarray:
    """Points ``p`` ``(..., 3)`` [m] in the plate's frame about the hole's centre."""
    return (p - plate["c"]) @ plate["R"]


def _goal_backbone(doc: dict, q: np.ndarray) -> list[np.ndarray]:
    """Backbone points ``(m_k, 3)`` per section of ``q`` ``(n, 3)``, 0.25 mm apart or
    closer, by the independent kinematics (the base at the scene's origin, unrotated)."""
    base = doc["robot"]["base"]
    assert "rpy" not in base
    fractions = [np.linspace(0.0, 1.0, math.ceil(s / 2.5e-4) + 1) for s in q[:, 0]]
    pts = backbone_points(q[None], np.eye(3), np.asarray(base["position"], float), fractions)
    return [p[0] for p in pts]


def test_witness_certified_and_straight_line_blocked(rows: list[dict]) -> None:
    assert [r["id"] for r in rows] == [f"{NAME}-{i:04d}" for i in range(COUNT)]
    for row in rows:
        doc, path, scene, witness = _load(row)
        assert witness["feasible"] is True and "narrow passage of width" in witness["reason"]
        assert 10 <= len(doc["obstacles"]) <= 20
        verdict = planner.verify(scene, path)
        assert verdict.accepted, verdict.message
        cert = certify_path(doc, path, margin=witness["margin"])
        assert cert.ok, cert.reasons
        straight = np.stack([scene.start, path[-1]])
        blocked = planner.verify(scene, straight)
        assert any(v.kind is ViolationKind.COLLISION for v in blocked.violations)
        assert certify_blocked(doc, straight)[0]
        T = np.asarray(scene.robot.tip_transform(path[-1]))
        assert np.linalg.norm(T[:3, 3] - np.asarray(doc["goal"]["position"])) < 1e-6
        assert doc["goal"]["tolerance"] == pytest.approx(0.005)
        statics = Statics(scene.robot)
        assert not statics.unheld(path)
        # forward statics of the holding tensions gives the witness back (cable-only)
        lay = statics.layout
        for q in path:
            x = np.linalg.solve(statics.A, np.asarray(statics.rhs(q)).ravel())
            assert np.all(x >= lay.lower) and np.all(x <= lay.upper)
            np.testing.assert_allclose(statics.shape_from_efforts(x), q, rtol=0, atol=1e-9)


def test_last_leg_threads_the_hole(rows: list[dict]) -> None:
    """From the via on, every section has the goal's curvature (one circle), lengths only
    grow, the via's and the goal's tips lie on opposite sides of the wall, and the goal's
    backbone crosses the wall's mid-plane, where the plate is, only inside the hole."""
    for row in rows:
        doc, path, _, _ = _load(row)
        plate = _plate(doc)
        assert np.ptp(path[-1][:, 1:], axis=0).max() == 0.0  # one curvature, one plane
        on_circle = [i for i, q in enumerate(path)
                     if np.allclose(q[:, 1:], path[-1][:, 1:], rtol=0, atol=1e-12)]
        assert len(on_circle) >= 2 and on_circle == list(range(on_circle[0], len(path)))
        leg = path[on_circle]
        assert np.all(np.diff(leg[:, :, 0], axis=0) >= 0.0)
        tips = [_local(plate, _goal_backbone(doc, q)[-1][-1]) for q in (leg[0], leg[-1])]
        assert min(abs(tips[0][2]), abs(tips[1][2])) > plate["t"] / 2
        assert np.sign(tips[0][2]) != np.sign(tips[1][2])
        radius = min(sec["diameter"] for sec in doc["robot"]["sections"]) / 2
        pts = _local(plate, np.concatenate(_goal_backbone(doc, leg[-1])))
        cross = np.flatnonzero(np.sign(pts[:-1, 2]) != np.sign(pts[1:, 2]))
        hits = pts[cross][np.hypot(pts[cross, 0], pts[cross, 1]) < 2 * plate["half"]]
        assert hits.shape[0] >= 1
        assert np.all(np.abs(hits[:, 0]) < plate["wx"] / 2 - radius)
        assert np.all(np.abs(hits[:, 1]) < plate["wy"] / 2 - radius)


def test_opening_width_from_the_boxes(rows: list[dict]) -> None:
    """The hole (both ways) is 5-15 mm wider than the diameter of the thickest section
    passing the wall (coming within half the thickness plus its radius plus the clearance
    of the wall's mid-plane, along the hole's axis, at the goal) plus twice the clearance;
    the plate is at least 50 cm across."""
    for row in rows:
        doc, path, _, witness = _load(row)
        plate = _plate(doc)
        clearance = doc["planner"]["clearance"]
        passing = []
        for k, pts in enumerate(_goal_backbone(doc, path[-1])):
            d = doc["robot"]["sections"][k]["diameter"]
            loc = _local(plate, pts)
            near = (np.abs(loc[:, 2]) <= plate["t"] / 2 + d / 2 + clearance) & (
                np.hypot(loc[:, 0], loc[:, 1]) < plate["half"])
            if near.any():
                passing.append(d)
        assert passing
        extra = [w - max(passing) - 2 * clearance for w in (plate["wx"], plate["wy"])]
        assert all(0.005 - 1e-6 <= e <= 0.015 + 1e-6 for e in extra), extra
        assert extra[0] == pytest.approx(extra[1], abs=1e-6)  # square
        assert f"width {plate['wx'] * 1e3:.1f} mm" in witness["reason"]
        assert 2 * plate["half"] >= 0.5 and 0.01 - 1e-9 <= plate["t"] <= 0.025 + 1e-9


def test_same_seed_same_bytes(rows: list[dict], tmp_path: Path) -> None:
    again = generate_family(NAME, 2, SEED, tmp_path / "again")
    for a, b in zip(rows, again, strict=False):
        assert Path(a["file"]).read_bytes() == Path(b["file"]).read_bytes()
        assert Path(a["witness"]).read_bytes() == Path(b["witness"]).read_bytes()
    other = generate_family(NAME, 1, SEED + 1, tmp_path / "other")
    assert Path(other[0]["file"]).read_bytes() != Path(rows[0]["file"]).read_bytes()


@pytest.fixture(scope="module")
def ctx() -> Context:
    robot, statics = CABLE3.build()
    return Context(robot, statics, CABLE3)


def test_passing_section_is_the_thickest_near_the_wall(ctx: Context) -> None:
    """The wall's mid-plane inside section 2 -> section 2; inside section 3 far from
    section 2's end -> section 3; inside section 3 but within half the thickness plus
    section 2's radius plus the clearance of its end -> section 2; at the threshold's
    edge -> rejected."""
    s_goal, kappa, half_t = np.array([0.2, 0.22, 0.23]), 2.0, 0.01
    reach2 = half_t + 0.015 + 0.005  # section 2's radius, the clearance
    assert _passing(ctx, kappa, s_goal, 0.30, half_t) == 1
    assert _passing(ctx, kappa, s_goal, 0.42 + reach2 + 0.01, half_t) == 2
    assert _passing(ctx, kappa, s_goal, 0.42 + reach2 - 0.002, half_t) == 1
    with pytest.raises(Reject):
        _passing(ctx, kappa, s_goal, 0.42 + reach2, half_t)


def test_leg_cover_holds_every_arm_of_the_leg(ctx: Context) -> None:
    """Every ball of the arm (radius of its section about a backbone point) anywhere on a
    via -> goal leg of one curvature lies inside the cover's capsules."""
    kx, ky = 3.0 * math.cos(0.7), 3.0 * math.sin(0.7)
    s_via, s_goal = np.array([0.13, 0.15, 0.19]), np.array([0.21, 0.22, 0.23])
    cover = _leg_cover(ctx, kx, ky, s_via, s_goal)
    assert cover.step == 0.0
    for t in np.linspace(0.0, 1.0, 11):
        s = (1 - t) * s_via + t * s_goal
        q = np.column_stack([s, np.full(3, kx), np.full(3, ky)])
        pts = np.asarray(ctx.robot.backbone(q, 40)[0])  # (n, m, 3)
        for k, sec in enumerate(ctx.robot.sections):
            inside = cover.point_distance(pts[k], 0.05)
            assert np.all(inside <= -sec.diameter / 2 + 1e-9), (t, k, inside.max())
