"""Certified problem families (planner.bench.certified.families): every feasible problem
is accepted by the judge and the independent check with a blocked straight line, every
infeasible one's reason holds by the numbers of its scene file, and the same seed gives
the same bytes."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

import planner
from kinematics import Statics
from planner.bench.certified.families import FAMILIES, generate_family
from planner.bench.certified.gen_wrap import WRAP_KINDS
from planner.verification import ViolationKind
from planner.verification.goal import wrap_measures

SEED = 7
COUNT = 2
#: Metres per unit of ``units.length``.
UNIT = {"m": 1.0, "cm": 0.01}


@pytest.fixture(scope="module")
def generated(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, list[dict]]]:
    out = tmp_path_factory.mktemp("certified")
    return out, {name: generate_family(name, COUNT, SEED, out) for name in FAMILIES}


def _feasible_rows(generated: tuple[Path, dict[str, list[dict]]]) -> list[dict]:
    return [r for rows in generated[1].values() for r in rows if r["feasible"]]


def _load(row: dict) -> tuple[dict, dict, planner.Scene]:
    doc = yaml.safe_load(Path(row["file"]).read_text(encoding="utf-8"))
    witness = json.loads(Path(row["witness"]).read_text(encoding="utf-8"))
    return doc, witness, planner.load_scene(row["file"])


def test_manifest_rows_and_files(generated: tuple[Path, dict[str, list[dict]]]) -> None:
    out, by_family = generated
    for name, rows in by_family.items():
        assert [r["id"] for r in rows] == [f"{name}-{i:04d}" for i in range(COUNT)]
        for r in rows:
            assert set(r) == {"id", "family", "file", "witness", "feasible", "seed"}
            assert Path(r["file"]) == out / name / f"{r['id']}.yaml"
            assert Path(r["witness"]) == out / name / f"{r['id']}.witness.json"
            assert r["feasible"] == FAMILIES[name].feasible
            witness = json.loads(Path(r["witness"]).read_text(encoding="utf-8"))
            assert set(witness) == {"feasible", "reason", "path", "margin",
                                    "straight_blocked", "seed"}
            assert witness["seed"] == r["seed"] and witness["reason"]


def test_feasible_witness_accepted_and_straight_line_blocked(
        generated: tuple[Path, dict[str, list[dict]]]) -> None:
    rows = _feasible_rows(generated)
    assert rows
    for row in rows:
        doc, witness, scene = _load(row)
        assert 10 <= len(doc["obstacles"]) <= 20
        path = np.asarray(witness["path"], float)
        assert path.ndim == 3 and path.shape[1:] == (scene.robot.n_sections, 3)
        verdict = planner.verify(scene, path)
        assert verdict.accepted, verdict.message
        assert verdict.min_clearance >= scene.planner.clearance
        straight = np.stack([scene.start, path[-1]])
        blocked = planner.verify(scene, straight)
        assert any(v.kind is ViolationKind.COLLISION for v in blocked.violations), \
            blocked.message
        assert witness["straight_blocked"] is True
        # statics (with the scene's gravity and payload) and limits at every waypoint
        statics = Statics(scene.robot, scene.gravity, scene.payload_mass)
        assert all(r.feasible for r in statics.batch(path))
        assert all(not scene.robot.limit_violations(q) for q in path)


def test_feasible_goals(generated: tuple[Path, dict[str, list[dict]]]) -> None:
    for row in _feasible_rows(generated):
        doc, witness, scene = _load(row)
        q_goal = np.asarray(witness["path"][-1])
        T = np.asarray(scene.robot.tip_transform(q_goal))
        goal = doc["goal"]
        if row["family"] == "wrap":
            angle, gap = wrap_measures(scene, q_goal)
            assert goal["kind"] == "wrap" and goal["sections"] == [2, 3]
            assert 180 <= goal["angle"] <= 330 and math.degrees(angle) >= goal["angle"]
            assert 0.0 < gap <= goal["gap"]
            kind = scene.obstacle(goal["object"]).__class__.__name__.lower()
            assert kind == WRAP_KINDS[int(row["id"][-4:]) % len(WRAP_KINDS)]
            assert ("axis" in goal) == (kind == "box")
            continue
        unit = UNIT[(doc.get("units") or {}).get("length", "m")]
        assert goal["kind"] == "reach" and goal["tolerance"] * unit == pytest.approx(0.005)
        assert np.linalg.norm(T[:3, 3] - np.asarray(goal["position"]) * unit) < 1e-6
        if row["family"] == "detour-direction":
            d = np.asarray(goal["direction"], float)
            assert goal["direction_tolerance"] == 10
            assert math.degrees(math.acos(min(1.0, float(T[:3, 2] @ d) / np.linalg.norm(d)))
                                ) < 1e-3
        else:
            assert "direction" not in goal


def test_feasible_independent_check(generated: tuple[Path, dict[str, list[dict]]]) -> None:
    check = pytest.importorskip("planner.bench.certified.check",
                                reason="the independent check is not written yet")
    for row in _feasible_rows(generated):
        doc, witness, scene = _load(row)
        path = np.asarray(witness["path"], float)
        folder = Path(row["file"]).parent  # mesh files resolve against it
        cert = check.certify_path(doc, path, margin=witness["margin"], base_dir=folder)
        assert cert.ok, cert.reasons
        blocked, where = check.certify_blocked(doc, np.stack([scene.start, path[-1]]), folder)
        assert blocked and where


def _box_contains(box: dict, yaw: float, centre: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Whether points ``p`` ``(N, 3)`` (in the shell frame about ``centre`` yawed by
    ``yaw``) lie inside ``box`` (a scene entry yawed by the same angle)."""
    c, s = math.cos(yaw), math.sin(yaw)
    d = np.asarray(box["position"], float) - centre
    local_centre = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])
    return np.all(np.abs(p - local_centre) <= 0.5 * np.asarray(box["size"]) + 1e-9, axis=1)


def _local(p: np.ndarray, centre: np.ndarray, yaw: float) -> np.ndarray:
    """``p`` ``(3,)`` in the frame about ``centre`` yawed by ``yaw`` [rad]."""
    c, s = math.cos(yaw), math.sin(yaw)
    d = p - centre
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])


def test_infeasible_reasons_hold(generated: tuple[Path, dict[str, list[dict]]]) -> None:
    out, _ = generated
    rows = generate_family("infeasible", 4, SEED + 1, out / "four")  # one of each kind
    kinds = set()
    for row in rows + generated[1]["infeasible"]:
        doc, witness, scene = _load(row)
        assert witness["feasible"] is False and witness["path"] is None
        assert witness["straight_blocked"] is False
        # the start is valid: inside the limits, clear of every obstacle
        start_only = planner.verify(scene, scene.start[None])
        assert not [v for v in start_only.violations if v.kind is not ViolationKind.GOAL]
        base = np.asarray(doc["robot"]["base"]["position"], float)
        sections = doc["robot"]["sections"]
        reason = witness["reason"]
        kinds.add(reason.split(":")[0])
        if reason.startswith("wrap longer than the arm can wind"):
            _wrap_too_long_holds(doc, base, sections)
            result = planner.plan(scene, use_ompl=False)  # refused from bounds alone
            assert result.status.name == "UNREACHABLE_GOAL" and not result.success
            assert result.timings["build"] == 0.0
            continue
        goal = np.asarray(doc["goal"]["position"], float)
        tol = doc["goal"]["tolerance"]
        if reason.startswith("beyond reach"):
            bound = sum(sec["length"]["max"] for sec in sections)
            assert np.linalg.norm(goal - base) > bound + tol
        elif reason.startswith("goal inside an obstacle"):
            r_sec = max(sec["diameter"] / 2 for sec in sections)
            assert any(o["kind"] == "sphere" and np.linalg.norm(goal - o["position"])
                       + tol + r_sec < o["radius"] for o in doc["obstacles"])
        else:
            assert reason.startswith("goal enclosed")
            walls = [o for o in doc["obstacles"] if o["name"].startswith("shell")]
            assert len(walls) == 6
            yaw = math.radians(walls[0]["rpy"][2])
            assert all(w["kind"] == "box" and w["rpy"] == [0.0, 0.0, walls[0]["rpy"][2]]
                       for w in walls)
            centre = np.mean([w["position"] for w in walls], axis=0)
            thickness = min(min(w["size"]) for w in walls)
            full = max(walls[0]["size"])
            h = full / 2 - thickness  # cavity half extent
            assert thickness >= 0.02 and h > tol
            # the mid-surface of the walls (a cube of half extent h + w/2) is covered
            mid = h + thickness / 2
            g = np.linspace(-mid, mid, 25)
            u, v = (a.ravel() for a in np.meshgrid(g, g))
            for axis in range(3):
                for sign in (-1.0, 1.0):
                    pts = np.zeros((u.size, 3))
                    pts[:, axis] = sign * mid
                    pts[:, [i for i in range(3) if i != axis]] = np.stack([u, v], axis=1)
                    covered = np.zeros(u.size, bool)
                    for w in walls:
                        covered |= _box_contains(w, yaw, centre, pts)
                    assert covered.all()
            assert np.all(np.abs(_local(goal, centre, yaw)) + tol < h)  # tip ball in cavity
            assert np.any(np.abs(_local(base, centre, yaw)) > h + thickness)  # base outside
    assert len(kinds) == 4, kinds


def _wrap_too_long_holds(doc: dict, base: np.ndarray, sections: list[dict]) -> None:
    """The bar's numbers, read from the scene file: a cylinder whose straight part reaches
    past the arm on both sides of the base's projection onto its axis, so a wrapping
    backbone stays its radius or more from the axis and turns at most (greatest length of
    the wrapping sections) / radius, less than the goal's angle."""
    goal = doc["goal"]
    bar = next(o for o in doc["obstacles"] if o["name"] == goal["object"])
    assert goal["kind"] == "wrap" and bar["kind"] == "cylinder"
    roll, pitch, yaw = (math.radians(a) for a in bar["rpy"])
    axis = _rotation(roll, pitch, yaw) @ np.array([0.0, 0.0, 1.0])
    along = float(np.dot(base - np.asarray(bar["position"], float), axis))
    reach = sum(sec["length"]["max"] for sec in sections)
    assert abs(along) + reach < bar["length"] / 2
    wound = sum(sections[k - 1]["length"]["max"] for k in goal["sections"])
    assert math.degrees(wound / bar["radius"]) < goal["angle"]
    dist = np.linalg.norm(np.cross(base - np.asarray(bar["position"], float), axis))
    assert dist > bar["radius"]  # the base is outside the bar


def _rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)``, written out here."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch),
                              math.sin(pitch), math.cos(yaw), math.sin(yaw))
    return (np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
            @ np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
            @ np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]]))


def test_the_plans_certificates_refuse_every_infeasible_kind_and_no_feasible_problem(
        generated: tuple[Path, dict[str, list[dict]]]) -> None:
    """:func:`planner.nlp.unreachable.unreachable` against the generator's own verdicts:
    a certificate for each of the four infeasible kinds (beyond reach, buried, enclosed, a
    winding too long), none for a problem with a witness path the judge accepts."""
    from planner.nlp.unreachable import unreachable

    out, _ = generated
    for row in generate_family("infeasible", 4, SEED + 1, out / "certs"):  # one per kind
        assert unreachable(_load(row)[2]) is not None, row["id"]
    for row in _feasible_rows(generated):
        assert unreachable(_load(row)[2]) is None, row["id"]


def test_same_seed_same_bytes(generated: tuple[Path, dict[str, list[dict]]],
                              tmp_path: Path) -> None:
    for name, rows in generated[1].items():
        again = generate_family(name, COUNT, SEED, tmp_path)
        for a, b in zip(rows, again, strict=True):
            assert Path(a["file"]).read_bytes() == Path(b["file"]).read_bytes()
            assert Path(a["witness"]).read_bytes() == Path(b["witness"]).read_bytes()
            assert a["seed"] == b["seed"]


def test_robot_is_cluttered_reach() -> None:
    from planner.bench.certified.gen_robots import ROBOT

    scene_file = Path(__file__).parents[3] / "scenes" / "cluttered-reach.yaml"
    assert yaml.safe_load(scene_file.read_text(encoding="utf-8"))["robot"] == ROBOT


def test_wrap_robot_is_wrap_pole() -> None:
    from planner.bench.certified.gen_robots import WRAP_ROBOT

    scene_file = Path(__file__).parents[3] / "scenes" / "wrap-pole.yaml"
    doc = yaml.safe_load(scene_file.read_text(encoding="utf-8"))
    assert doc["robot"] == WRAP_ROBOT
    assert FAMILIES["wrap"].robot.clearance == doc["planner"]["clearance"]


def test_air_octor_is_the_shipped_air_octor() -> None:
    from planner.bench.certified.gen_robots import AIR_OCTOR

    scene_file = Path(__file__).parents[3] / "scenes" / "air-octor.yaml"
    doc = yaml.safe_load(scene_file.read_text(encoding="utf-8"))
    assert doc["robot"] == AIR_OCTOR
    spec = FAMILIES["air-octor-detour"].robot
    assert spec.units == doc["units"]["length"] == "cm"
    assert list(spec.gravity) == doc["gravity"] and spec.payload == doc["payload"]["mass"]


def test_new_families_write_their_robot_and_units(
        generated: tuple[Path, dict[str, list[dict]]]) -> None:
    from planner.bench.certified.gen_robots import AIR_OCTOR, TRUNK

    for name, block, unit in (("trunk-detour", TRUNK, None), ("air-octor-detour", AIR_OCTOR,
                                                                "cm")):
        for row in generated[1][name]:
            doc, witness, scene = _load(row)
            assert doc["robot"] == block
            assert (doc.get("units") or {}).get("length") == unit
            assert scene.planner.clearance == pytest.approx(0.005)
            if unit == "cm":
                assert doc["planner"]["clearance"] == 0.5 and doc["goal"]["tolerance"] == 0.5
                assert doc["gravity"] == [0.0, 0.0, -9.81] and doc["payload"] == {"mass": 0.02}
                assert scene.gravity is not None
                # the start rows are in cm (and 1/cm): the loader's start is what they say
                row0 = doc["start"][0]
                assert scene.start[0, 0] == pytest.approx(row0["length"] * 0.01, rel=1e-12)
            np.testing.assert_allclose(np.asarray(witness["path"])[0], scene.start,
                                       rtol=0.0, atol=0.0)


def test_trunk_robot_limits_and_draws() -> None:
    """The trunk's block keeps the format's limits (offsets within the radius, rest lengths
    inside the material range, sizes decreasing base to tip), and random tension draws
    give usable shapes: most inside the limits, bent and extended to varied tips."""
    from kinematics import Robot
    from planner.bench.certified.gen_robots import TRUNK
    from planner.bench.certified.witness import draw_held

    secs = TRUNK["sections"]
    assert len(secs) == 4
    for sec in secs:
        act = sec["actuation"]
        assert act["kind"] == "cables" and act["count"] == 4
        assert 0 < act["offset"] <= sec["diameter"] / 2
        assert sec["length"]["min"] < sec["stiffness"]["rest_length"] < sec["length"]["max"]
        assert set(sec["stiffness"]) == {"bending", "axial", "rest_length"}
    for key in (lambda s: s["length"]["max"], lambda s: s["diameter"],
                lambda s: s["actuation"]["offset"], lambda s: s["actuation"]["tension"]["max"],
                lambda s: s["stiffness"]["bending"], lambda s: s["stiffness"]["rest_length"]):
        values = [key(s) for s in secs]
        assert values == sorted(values, reverse=True) and len(set(values)) == 4
    robot = Robot.from_dict(TRUNK)
    statics = Statics(robot)
    rng = np.random.default_rng(0)
    qs = [draw_held(rng, robot, statics, tries=1) for _ in range(100)]
    held = np.array([q for q in qs if q is not None])
    assert len(held) >= 90  # one try each: nearly every draw is inside the limits
    assert not statics.unheld(held)
    kappa = np.hypot(held[..., 1], held[..., 2])
    assert np.all(np.median(kappa, axis=0) > 1.0)  # every section bends
    tips = np.array([np.asarray(robot.tip_transform(q))[:3, 3] for q in held])
    assert np.ptp(tips, axis=0).min() > 0.3  # tips spread over 30 cm or more each way


def test_wrap_around_a_box(generated: tuple[Path, dict[str, list[dict]]]) -> None:
    """Problem 2 of wrap wraps a box (index mod 3): its goal gives the box's axis, the
    judge and the independent check accept the witness, and the straight line is blocked."""
    from planner.bench.certified.check import certify_blocked, certify_path

    row = generate_family("wrap", 3, SEED, generated[0] / "wrap3")[2]
    doc, witness, scene = _load(row)
    box = next(o for o in doc["obstacles"] if o["name"] == doc["goal"]["object"])
    assert box["kind"] == "box" and box["size"][0] == box["size"][1]
    assert doc["goal"]["axis"]["point"] == box["position"]
    path = np.asarray(witness["path"], float)
    assert planner.verify(scene, path).accepted
    angle, gap = wrap_measures(scene, path[-1])
    assert math.degrees(angle) >= doc["goal"]["angle"] and gap <= doc["goal"]["gap"]
    assert certify_path(doc, path, margin=witness["margin"]).ok
    straight = np.stack([scene.start, path[-1]])
    assert any(v.kind is ViolationKind.COLLISION
               for v in planner.verify(scene, straight).violations)
    assert certify_blocked(doc, straight)[0]
