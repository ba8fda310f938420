"""``kinematics.robot.Robot``: reading the scene-format robot block, forward kinematics with
a base pose, actuator lengths and the untangle against geometric cable paths, and material
and actuator-length limits against fibre lengths computed here."""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import yaml
from kin_reference import (
    FOUR_CABLES_DEG,
    THREE_CABLES_DEG,
    ode_chain,
    pose,
    rot_x,
    rot_y,
    rot_z,
    section_by_section_length,
)

from kinematics.robot import ActuationKind, Robot
from kinematics.spec import SpecError

# ---------------------------------------------------------------- the documented example

#: The ``robot:`` block of the scene-format example, copied from docs/scene-format.md.
EXAMPLE_ROBOT_YAML = """
robot:
  base: {position: [0, 0, 0], rpy: [0, 0, 0]}
  sections:                      # proximal first
    - length: {min: 0.10, max: 0.30}   # material limits s_l, s_m of eqs. (2)-(4)
      diameter: 0.04                   # outer diameter d of eqs. (2)-(4)
      actuation:
        kind: cables                   # cables | chambers
        count: 3                       # 3 (at 90, 210, 330 deg) or 4 (at 0, 90, 180, 270 deg)
        offset: 0.015                  # radial distance of cables from the backbone
        angle: 0                       # rotation of this section's cable pattern about z (deg)
        guides: 7                      # cable guides per section; omit for the continuous model
        tension: {min: 0.0, max: 60.0} # newtons; min >= 0: cables only pull
        length: {min: 0.08, max: 0.34} # optional per-actuator length limits
      stiffness: {bending: 0.08, axial: 400.0, rest_length: 0.20}  # EI [N m^2], k [N/m], s0 [m]
      pressure: {min: 0, max: 150000, area: 0.0006}  # optional central chamber [Pa, m^2]
      mass: 0.12                       # optional, kg, spread along the section
    - length: {min: 0.10, max: 0.30}
      diameter: 0.03
      actuation: {kind: cables, count: 3, offset: 0.011, angle: 60, tension: {min: 0, max: 40}}
      stiffness: {bending: 0.03, axial: 300.0, rest_length: 0.20}
"""

SCENE_FORMAT_DOC = Path(__file__).resolve().parents[2] / "docs" / "scene-format.md"


def example_block() -> dict:
    return yaml.safe_load(EXAMPLE_ROBOT_YAML)["robot"]


def doc_example_block() -> dict:
    text = SCENE_FORMAT_DOC.read_text()
    first_yaml = re.search(r"```yaml\n(.*?)```", text, re.S)
    assert first_yaml, f"no yaml block in {SCENE_FORMAT_DOC}"
    return yaml.safe_load(first_yaml.group(1))["robot"]


def test_copied_block_is_the_documented_one():
    assert SCENE_FORMAT_DOC.is_file(), f"the scene format doc is missing: {SCENE_FORMAT_DOC}"
    assert doc_example_block() == example_block()


@pytest.mark.parametrize("source", [example_block, doc_example_block], ids=["copy", "doc"])
def test_example_robot_block_loads(source):
    robot = Robot.from_dict(source())
    assert robot.n_sections == 2 and robot.n_actuators == 6
    np.testing.assert_array_equal(robot.T_world_base, np.eye(4))
    s0, s1 = robot.sections
    assert s0.length == (0.10, 0.30) and s0.diameter == 0.04 and s0.mass == 0.12
    a0 = s0.actuation
    assert a0.kind is ActuationKind.CABLES and a0.count == 3 and a0.offset == 0.015
    assert a0.angle == 0.0 and a0.segments == 8  # 7 guides -> 8 straight segments
    assert a0.tension == (0.0, 60.0) and a0.length == (0.08, 0.34)
    st = s0.stiffness
    assert (st.bending, st.axial, st.rest_length) == (0.08, 400.0, 0.2)
    assert s0.chamber.pressure == (0.0, 150000.0) and s0.chamber.area == 0.0006
    a1 = s1.actuation
    assert a1.angle == pytest.approx(math.pi / 3, rel=1e-15, abs=0) and a1.segments is None
    assert a1.tension == (0.0, 40.0) and a1.length is None
    assert s1.chamber is None and s1.mass == 0.0 and s1.diameter == 0.03
    np.testing.assert_allclose(a1.angles, np.radians([150, 270, 390]), atol=1e-15)
    assert robot.segments == (8, None)
    assert robot.actuator_names() == [f"section {k} cable {i}" for k in (1, 2) for i in (1, 2, 3)]
    lo, hi = robot.actuator_length_bounds()
    np.testing.assert_array_equal(lo, [0.08] * 3 + [-np.inf] * 3)
    np.testing.assert_array_equal(hi, [0.34] * 3 + [np.inf] * 3)


def _cm(block: dict) -> dict:
    """The same robot written in centimetres."""
    out = copy.deepcopy(block)
    out["base"]["position"] = [12.0, -3.0, 50.0]
    for sec in out["sections"]:
        sec["length"] = {k: v * 100 for k, v in sec["length"].items()}
        sec["diameter"] *= 100
        sec["actuation"]["offset"] *= 100
        if "length" in sec["actuation"]:
            sec["actuation"]["length"] = {k: v * 100 for k, v in sec["actuation"]["length"].items()}
        sec["stiffness"]["rest_length"] *= 100
    return out


def test_max_length_is_every_section_at_its_maximum():
    block = example_block()
    expected = sum(sec["length"]["max"] for sec in block["sections"])  # the file's metres
    assert Robot.from_dict(block).max_length == pytest.approx(expected, rel=1e-15)
    assert Robot.from_dict(_cm(example_block()), length_scale=0.01).max_length == \
        pytest.approx(expected, rel=1e-12)


def test_length_scale_scales_lengths_not_stiffness():
    si = example_block()
    si["base"]["position"] = [0.12, -0.03, 0.5]
    a, b = Robot.from_dict(si), Robot.from_dict(_cm(example_block()), length_scale=0.01)
    np.testing.assert_allclose(b.T_world_base, a.T_world_base, atol=1e-15)
    for sa, sb in zip(a.sections, b.sections, strict=True):
        np.testing.assert_allclose(sb.length, sa.length, rtol=1e-15)
        assert sb.diameter == pytest.approx(sa.diameter, rel=1e-15, abs=0)
        assert sb.actuation.offset == pytest.approx(sa.actuation.offset, rel=1e-15, abs=0)
        assert sb.stiffness.rest_length == pytest.approx(sa.stiffness.rest_length, rel=1e-15, abs=0)
        # Not lengths: unchanged.
        assert sb.stiffness.bending == sa.stiffness.bending
        assert sb.stiffness.axial == sa.stiffness.axial
        assert sb.actuation.tension == sa.actuation.tension
        assert sb.actuation.angle == sa.actuation.angle
        assert sb.mass == sa.mass
        assert sb.chamber == sa.chamber
    np.testing.assert_allclose(b.sections[0].actuation.length, (0.08, 0.34), rtol=1e-15)
    # Error messages quote the file's units.
    bad = _cm(example_block())
    bad["sections"][0]["length"] = {"min": 30, "max": 10}
    with pytest.raises(SpecError, match=re.escape("robot.sections[0].length.max: must be greater "
                                                  "than length.min (30)")):
        Robot.from_dict(bad, length_scale=0.01)


@pytest.mark.parametrize("rpy", [(90, 0, 0), (0, 90, 0), (0, 0, 90), (30, -45, 120)])
def test_base_rpy_and_quaternion(rpy):
    block = example_block()
    block["base"] = {"position": [0.1, 0.2, 0.3], "rpy": list(rpy)}
    T = Robot.from_dict(block).T_world_base
    roll, pitch, yaw = np.radians(rpy)
    R = rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)  # fixed axes x, then y, then z
    np.testing.assert_allclose(T[:3, :3], R, atol=1e-15)
    np.testing.assert_allclose(T[:3, 3], [0.1, 0.2, 0.3], atol=0)
    # The same rotation as a quaternion (w, x, y, z) built from half-angle products.
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    quat = [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]
    # Deliberately not normalised.
    block["base"] = {"position": [0.1, 0.2, 0.3], "quaternion": [2 * v for v in quat]}
    np.testing.assert_allclose(Robot.from_dict(block).T_world_base, T, atol=1e-15)


def _set(path, value):
    def mutate(block):
        target = block
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
    return mutate


def _delete(path):
    def mutate(block):
        target = block
        for key in path[:-1]:
            target = target[key]
        del target[path[-1]]
    return mutate


def _chambers(block):
    a = block["sections"][0]["actuation"]
    a["kind"] = "chambers"
    a["pressure"] = {"min": 0, "max": 1e5, "area": 1e-4}
    del block["sections"][0]["pressure"]
    del a["guides"]
    del a["tension"]


def _chambers_with(key, value):
    def mutate(block):
        _chambers(block)
        if key == "section-pressure":
            block["sections"][0]["pressure"] = {"min": 0, "max": 1e5, "area": 1e-4}
        else:
            block["sections"][0]["actuation"][key] = value
    return mutate


S0, S1 = ("sections", 0), ("sections", 1)
BAD_INPUTS = [
    # unknown keys
    (_set(("colour",), "red"), "robot.colour", "unknown key"),
    (_set((*S1, "colour"), "red"), "robot.sections[1].colour", "unknown key"),
    (_set((*S0, "actuation", "pulleys"), 2), "robot.sections[0].actuation.pulleys", "unknown key"),
    (_set((*S0, "length", "mean"), 0.2), "robot.sections[0].length.mean", "unknown key"),
    (_set((*S0, "stiffness", "torsion"), 1.0), "robot.sections[0].stiffness.torsion",
     "unknown key"),
    (_set(("base", "scale"), 2.0), "robot.base.scale", "unknown key"),
    # wrong types
    (_set((*S0, "diameter"), "0.04"), "robot.sections[0].diameter", "must be a number"),
    (_set((*S0, "length", "min"), True), "robot.sections[0].length.min", "must be a number"),
    (_set((*S0, "diameter"), float("nan")), "robot.sections[0].diameter", "must be finite"),
    (_set((*S0, "diameter"), None), "robot.sections[0].diameter", ""),
    (_set((*S0, "actuation", "guides"), 7.5), "robot.sections[0].actuation.guides",
     "must be an integer"),
    (_set((*S0, "actuation", "guides"), -1), "robot.sections[0].actuation.guides", ">= 0"),
    (_set((*S0, "actuation", "angle"), "60"), "robot.sections[0].actuation.angle",
     "must be a number"),
    (_set(("base", "position"), [0, 0]), "robot.base.position", "list of 3"),
    (_set(("base", "position"), ["a", 0, 0]), "robot.base.position[0]", "must be a number"),
    (_set(("sections",), {"a": 1}), "robot.sections", "non-empty list"),
    (_set(("sections",), []), "robot.sections", "non-empty list"),
    (_set((*S1,), [1, 2]), "robot.sections[1]", "must be a mapping"),
    (_set((*S0, "actuation"), "cables"), "robot.sections[0].actuation", "must be a mapping"),
    (_set((*S0, "actuation", "kind"), "tendons"), "robot.sections[0].actuation.kind", "one of"),
    # count must be 3 or 4
    (_set((*S0, "actuation", "count"), 5), "robot.sections[0].actuation.count", "one of"),
    (_set((*S1, "actuation", "count"), 2), "robot.sections[1].actuation.count", "one of"),
    (_set((*S0, "actuation", "count"), "3"), "robot.sections[0].actuation.count", ""),
    (_set((*S0, "actuation", "count"), 3.0), "robot.sections[0].actuation.count", ""),
    # ranges
    (_set((*S1, "actuation", "tension", "min"), -1.0), "robot.sections[1].actuation.tension.min",
     "must be >= 0"),
    (_set((*S0, "length"), {"min": 0.3, "max": 0.1}), "robot.sections[0].length.max",
     "must be greater than length.min"),
    (_set((*S1, "length"), {"min": 0.2, "max": 0.2}), "robot.sections[1].length.max",
     "must be greater than length.min"),
    (_set((*S0, "length", "min"), 0.0), "robot.sections[0].length.min", "must be > 0"),
    (_set((*S0, "actuation", "tension"), {"min": 5, "max": 1}),
     "robot.sections[0].actuation.tension.max", "must be at least tension.min"),
    (_set((*S0, "actuation", "length"), {"min": 0.3, "max": 0.1}),
     "robot.sections[0].actuation.length.max", "must be greater than length.min"),
    (_set((*S0, "actuation", "offset"), 0.021), "robot.sections[0].actuation.offset",
     "at most the section's radius"),
    (_set((*S1, "actuation", "offset"), -0.01), "robot.sections[1].actuation.offset", "> 0"),
    (_set((*S0, "stiffness", "bending"), -0.08), "robot.sections[0].stiffness.bending", "> 0"),
    (_set((*S0, "mass"), -1.0), "robot.sections[0].mass", ">= 0"),
    (_set((*S0, "pressure"), {"min": 10, "max": 5, "area": 1e-4}), "robot.sections[0].pressure.max",
     "at least pressure.min"),
    # missing
    (_delete((*S0, "diameter")), "robot.sections[0].diameter", "is required"),
    (_delete((*S1, "actuation")), "robot.sections[1].actuation", "is required"),
    (_delete((*S1, "actuation", "tension")), "robot.sections[1].actuation.tension", "is required"),
    (_delete(("sections",)), "robot.sections", "is required"),
    # orientation given twice
    (_set(("base", "quaternion"), [1, 0, 0, 0]), "robot.base.quaternion", "never both"),
    (_set(("base",), {"quaternion": [0, 0, 0, 0]}), "robot.base.quaternion", "must not be zero"),
    # chambers
    (_chambers_with("tension", {"min": 0, "max": 1}), "robot.sections[0].actuation.tension",
     "unknown key"),
    (_chambers_with("section-pressure", None), "robot.sections[0].pressure", "central chamber"),
]


@pytest.mark.parametrize("mutate, path, phrase", BAD_INPUTS,
                         ids=[f"{p}-{i}" for i, (_, p, _) in enumerate(BAD_INPUTS)])
def test_bad_robot_blocks_raise_spec_error_naming_the_field(mutate, path, phrase):
    block = example_block()
    mutate(block)
    with pytest.raises(SpecError) as info:
        Robot.from_dict(block)
    message = str(info.value)
    assert message.startswith(path + ": "), message
    assert phrase in message, message


def test_non_mapping_robot_block():
    with pytest.raises(SpecError, match=r"^robot: must be a mapping"):
        Robot.from_dict([1, 2, 3])


def test_chamber_section_loads():
    block = example_block()
    _chambers(block)
    robot = Robot.from_dict(block)
    a = robot.sections[0].actuation
    assert a.kind is ActuationKind.CHAMBERS and a.pressure == (0.0, 1e5) and a.area == 1e-4
    assert a.tension is None and a.segments is None
    # Chambers span only their own section; the distal cables run from the base.
    assert [(r.first, r.last) for r in robot.routes] == [(0, 0)] * 3 + [(0, 1)] * 3


# ---------------------------------------------------------------- independent cable geometry


def sec_dict(count, offset, angle=0.0, guides=None, diameter=0.04, kind="cables",
             length=(0.05, 0.5), actuator_length=None):
    act = {"kind": kind, "count": count, "offset": offset, "angle": angle}
    if kind == "cables":
        act["tension"] = {"min": 0, "max": 50}
    else:
        act["pressure"] = {"min": 0, "max": 1e5, "area": 1e-4}
    if guides is not None:
        act["guides"] = guides
    if actuator_length is not None:
        act["length"] = {"min": actuator_length[0], "max": actuator_length[1]}
    return {"length": {"min": length[0], "max": length[1]}, "diameter": diameter,
            "actuation": act}


def geometric_robot_lengths(block: dict, q: np.ndarray) -> np.ndarray:
    """Every actuator's length computed from the block itself (not from Robot's routes):
    cables from the base to their section, chambers in their own section, at the documented
    pattern angles, via guide holes or integrated offset curves."""
    segs = [None if "guides" not in s["actuation"] else s["actuation"]["guides"] + 1
            for s in block["sections"]]
    out = []
    for k, sec in enumerate(block["sections"]):
        a = sec["actuation"]
        pattern = THREE_CABLES_DEG if a["count"] == 3 else FOUR_CABLES_DEG
        first = 0 if a["kind"] == "cables" else k
        for deg in pattern:
            psi = math.radians(deg + a.get("angle", 0.0))
            out.append(section_by_section_length(q, psi, a["offset"], first, k, segs))
    return np.array(out)


AIR_OCTOR_GUIDES = {"sections": [sec_dict(3, 0.015, 0, 7), sec_dict(3, 0.011, 60, 5, 0.03)]}
AIR_OCTOR_CONT = {"sections": [sec_dict(3, 0.015, 0), sec_dict(3, 0.011, 60, diameter=0.03)]}
THREE_SECTIONS = {
    "base": {"position": [0.1, -0.2, 0.3], "rpy": [10, 170, -35]},
    "sections": [sec_dict(3, 0.018, 0, 5), sec_dict(4, 0.012, 45, diameter=0.03),
                 sec_dict(3, 0.008, 60, 3, diameter=0.02)],
}
CHAMBER_ROBOT = {"sections": [sec_dict(3, 0.015, 0, kind="chambers"),
                              sec_dict(4, 0.01, 30, kind="chambers", diameter=0.03)]}
ROBOTS = {"air-octor-guides": AIR_OCTOR_GUIDES, "air-octor-continuous": AIR_OCTOR_CONT,
          "three-sections": THREE_SECTIONS, "chambers": CHAMBER_ROBOT}


def polar_config(rows):
    return np.array([[s, k * math.cos(math.radians(p)), k * math.sin(math.radians(p))]
                     for s, k, p in rows])


CONFIGS = {
    2: [polar_config([(0.2, 4.0, 30), (0.25, 6.0, 200)]),
        polar_config([(0.3, 2.5, -100), (0.15, 12.0, 80)]),
        polar_config([(0.2, 0.0, 0), (0.25, 5.0, -170)]),
        polar_config([(0.2, 0.0, 0), (0.25, 0.0, 0)])],
    3: [polar_config([(0.2, 4.0, 30), (0.25, 6.0, 200), (0.12, 15.0, -60)]),
        polar_config([(0.3, 1.0, 135), (0.2, 3.0, -45), (0.1, 20.0, 10)])],
}


def _robot_cases():
    for name, block in ROBOTS.items():
        for i, q in enumerate(CONFIGS[len(block["sections"])]):
            yield pytest.param(block, q, id=f"{name}-{i}")


def _tol(block):
    exact = all("guides" in s["actuation"] for s in block["sections"])
    return 1e-14 if exact else 1e-10


@pytest.mark.parametrize("block, q", list(_robot_cases()))
def test_actuator_lengths_equal_geometric_cable_paths(block, q):
    robot = Robot.from_dict(block)
    np.testing.assert_allclose(robot.actuator_lengths(q), geometric_robot_lengths(block, q),
                               rtol=0, atol=_tol(block))


@pytest.mark.parametrize("block, q", list(_robot_cases()))
def test_config_from_lengths_untangles_geometric_lengths(block, q):
    robot = Robot.from_dict(block)
    got = robot.config_from_lengths(geometric_robot_lengths(block, q))
    tol = 1e-11 if _tol(block) < 1e-12 else 1e-8
    np.testing.assert_allclose(got, q, rtol=0, atol=tol)
    np.testing.assert_allclose(robot.polar_from_config(got)[:, :2],
                               robot.polar_from_config(q)[:, :2], rtol=0, atol=tol)


def test_config_from_lengths_example_robot():
    block = example_block()
    robot = Robot.from_dict(block)
    q = polar_config([(0.22, 5.0, 110), (0.18, 9.0, -20)])
    got = robot.config_from_lengths(geometric_robot_lengths(block, q))
    np.testing.assert_allclose(got, q, rtol=0, atol=1e-8)


@pytest.mark.parametrize("block", [AIR_OCTOR_GUIDES, AIR_OCTOR_CONT], ids=["guides", "continuous"])
def test_straight_distal_section_behind_bent_one_is_recovered_straight(block):
    """After subtracting a bent proximal section, a straight distal section's three cable
    lengths agree to rounding (~1e-17 m); its recovered bend must be ~0, not ~1e-7 rad."""
    robot = Robot.from_dict(block)
    q = polar_config([(0.3, 2.5, -100), (0.15, 0.0, 0)])
    got = robot.config_from_lengths(geometric_robot_lengths(block, q))
    np.testing.assert_allclose(got[0], q[0], rtol=0, atol=1e-8)
    assert got[1, 0] == pytest.approx(0.15, abs=1e-9)
    assert math.hypot(got[1, 1], got[1, 2]) * got[1, 0] < 1e-10


def test_air_octor_distal_cables_sit_sixty_degrees_off():
    robot = Robot.from_dict(AIR_OCTOR_GUIDES)
    np.testing.assert_allclose([r.psi for r in robot.routes],
                               np.radians([90, 210, 330, 150, 270, 390]), atol=1e-15)
    assert [(r.first, r.last) for r in robot.routes] == [(0, 0)] * 3 + [(0, 1)] * 3
    assert [r.offset for r in robot.routes] == [0.015] * 3 + [0.011] * 3


def test_batched_actuator_maps():
    robot = Robot.from_dict(THREE_SECTIONS)
    qs = np.stack(CONFIGS[3])
    L = robot.actuator_lengths(qs)
    assert L.shape == (2, 10)
    back = robot.config_from_lengths(L)
    for i, q in enumerate(qs):
        np.testing.assert_allclose(L[i], robot.actuator_lengths(q), rtol=0, atol=1e-16)
        np.testing.assert_allclose(back[i], q, rtol=0, atol=1e-11)


def test_configuration_checks():
    robot = Robot.from_dict(AIR_OCTOR_GUIDES)
    with pytest.raises(ValueError):
        robot.tip_transform(np.zeros((3, 3)))
    with pytest.raises(ValueError):
        robot.config_from_lengths(np.zeros(5))
    rows = np.array([[0.2, 3.0, math.radians(30)], [0.1, 0.0, 0.0]])
    q = robot.config_from_polar(rows)
    np.testing.assert_allclose(q, [[0.2, 3 * math.cos(math.radians(30)),
                                    3 * math.sin(math.radians(30))], [0.1, 0, 0]], atol=1e-15)
    np.testing.assert_allclose(robot.polar_from_config(q), rows, atol=1e-15)


# ---------------------------------------------------------------- kinematics with a base pose


@pytest.mark.parametrize("q", CONFIGS[3])
def test_tip_and_backbone_with_base_pose_match_ode(q):
    robot = Robot.from_dict(THREE_SECTIONS)
    base = pose([10, 170, -35], [0.1, -0.2, 0.3])
    np.testing.assert_allclose(robot.T_world_base, base, atol=1e-15)
    ode = ode_chain(q, base, fractions=np.linspace(0, 1, 6))
    np.testing.assert_allclose(robot.tip_transform(q), ode["frames"][-1], rtol=0, atol=1e-8)
    frames = robot.section_frames(q)
    for F, G in zip(frames, ode["frames"], strict=True):
        np.testing.assert_allclose(F, G, rtol=0, atol=1e-8)
    pts, tans = robot.backbone(q, points_per_section=6)
    np.testing.assert_allclose(pts, np.stack(ode["points"]), rtol=0, atol=1e-8)
    np.testing.assert_allclose(tans, np.stack(ode["tangents"]), rtol=0, atol=1e-8)
    # Symbolic path agrees.
    Q = ca.SX.sym("q", 3, 3)
    f = ca.Function("f", [Q], [robot.tip_transform(Q), robot.actuator_lengths(Q)])
    T, L = (np.array(v) for v in f(q))
    np.testing.assert_allclose(T, robot.tip_transform(q), rtol=0, atol=1e-14)
    np.testing.assert_allclose(L.ravel(), robot.actuator_lengths(q), rtol=0, atol=1e-15)


# ---------------------------------------------------------------- limits

LIMIT_ROBOT = {"sections": [sec_dict(3, 0.015, 0, 7, length=(0.1, 0.3)),
                            sec_dict(3, 0.011, 60, diameter=0.03, length=(0.1, 0.3))]}


def fibres(s: float, kappa: float, d: float) -> tuple[float, float]:
    """(outer, inner) fibre lengths: bend angle times radius 1/kappa +- d/2."""
    if kappa == 0:
        return s, s
    return kappa * s * (1 / kappa + d / 2), kappa * s * (1 / kappa - d / 2)


def _outer_limit_kappa(s, s_max, d):
    return (s_max / s - 1) * 2 / d


def _inner_limit_kappa(s, s_min, d):
    return (1 - s_min / s) * 2 / d


@pytest.mark.parametrize("phi_deg", [0, 135, -80])
def test_limit_violations_just_inside_and_outside_eq2_and_eq3(phi_deg):
    robot = Robot.from_dict(LIMIT_ROBOT)
    eps = 1e-6
    # Section 1 at s = 0.25 is limited by its outer fibre (eq. 2), section 2 at s = 0.12 by
    # its inner fibre (eq. 3).
    k_outer = _outer_limit_kappa(0.25, 0.3, 0.04)
    k_inner = _inner_limit_kappa(0.12, 0.1, 0.03)
    assert fibres(0.25, k_outer, 0.04)[0] == pytest.approx(0.3, rel=1e-14, abs=0)
    assert fibres(0.12, k_inner, 0.03)[1] == pytest.approx(0.1, rel=1e-14, abs=0)
    assert fibres(0.25, k_outer, 0.04)[1] > 0.1 and fibres(0.12, k_inner, 0.03)[0] < 0.3

    def q_of(f1, f2):
        return polar_config([(0.25, k_outer * f1, phi_deg), (0.12, k_inner * f2, -phi_deg)])

    assert robot.limit_violations(q_of(1 - eps, 1 - eps)) == []
    out = robot.limit_violations(q_of(1 + eps, 1 - eps))
    assert len(out) == 1 and out[0].startswith("section 1: outer fibre") and "eq. 2" in out[0]
    out = robot.limit_violations(q_of(1 - eps, 1 + eps))
    assert len(out) == 1 and out[0].startswith("section 2: inner fibre") and "eq. 3" in out[0]
    assert len(robot.limit_violations(q_of(1 + eps, 1 + eps))) == 2
    # The smooth constraints agree.
    for f1, f2, inside in ((1 - eps, 1 - eps, True), (1 + eps, 1 - eps, False),
                           (1 - eps, 1 + eps, False)):
        g = robot.material_constraints(q_of(f1, f2))
        assert len(g) == 8
        assert bool(max(g) <= 0) is inside


def test_limit_violations_of_plain_length_limits():
    robot = Robot.from_dict(LIMIT_ROBOT)
    assert robot.limit_violations(np.array([[0.3 - 1e-8, 0, 0], [0.1 + 1e-8, 0, 0]])) == []
    out = robot.limit_violations(np.array([[0.3 + 1e-7, 0, 0], [0.1 - 1e-7, 0, 0]]))
    assert len(out) == 2 and "outer fibre" in out[0] and "inner fibre" in out[1]


def test_limit_violations_of_actuator_lengths():
    q = polar_config([(0.2, 4.0, 40), (0.25, 6.0, 200)])  # no two cables of equal length
    block = copy.deepcopy(LIMIT_ROBOT)
    lengths = geometric_robot_lengths(block, q)
    own, distal = lengths[:3], lengths[3:]
    margin = 1e-7
    block["sections"][0]["actuation"]["length"] = {"min": own.min() - margin,
                                                    "max": own.max() + margin}
    block["sections"][1]["actuation"]["length"] = {"min": distal.min() - margin,
                                                    "max": distal.max() + margin}
    assert Robot.from_dict(block).limit_violations(q) == []
    # Tighten section 2's upper limit just below its longest cable.
    block["sections"][1]["actuation"]["length"]["max"] = distal.max() - margin
    out = Robot.from_dict(block).limit_violations(q)
    assert len(out) == 1 and out[0].startswith(
        f"section 2 cable {int(np.argmax(distal)) + 1}: length")
    # And section 1's lower limit just above its shortest cable.
    block["sections"][1]["actuation"]["length"]["max"] = distal.max() + margin
    block["sections"][0]["actuation"]["length"]["min"] = own.min() + margin
    out = Robot.from_dict(block).limit_violations(q)
    assert len(out) == 1 and out[0].startswith(f"section 1 cable {int(np.argmin(own)) + 1}: length")


def test_material_constraints_symbolic_equals_numeric():
    robot = Robot.from_dict(LIMIT_ROBOT)
    Q = ca.SX.sym("q", 2, 3)
    f = ca.Function("g", [Q], [ca.vertcat(*robot.material_constraints(Q))])
    for q in CONFIGS[2]:
        np.testing.assert_allclose(np.array(f(q)).ravel(), robot.material_constraints(q),
                                   rtol=0, atol=1e-15)


def test_material_constraints_batched_over_two_axes():
    """Configurations may carry leading batch axes ``(..., n_sections, 3)``: each constraint
    must come back with the batch shape, entry [i, j] belonging to q[i, j]."""
    robot = Robot.from_dict(LIMIT_ROBOT)
    rng = np.random.default_rng(0)
    qs = np.stack([np.stack(CONFIGS[2][:3])] * 2) + rng.uniform(0, 0.01, (2, 3, 2, 3))
    g = robot.material_constraints(qs)
    assert len(g) == 8
    for c, gc in enumerate(g):
        assert np.shape(gc) == (2, 3)
        for i in range(2):
            for j in range(3):
                assert gc[i, j] == pytest.approx(robot.material_constraints(qs[i, j])[c], abs=1e-15)
