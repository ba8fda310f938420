"""The independent check of certified witnesses (``planner.bench.certified.check``),
cross-checked against the code it must not use: its forward kinematics against
``kinematics.Robot``, its distances against ``planner.geometry.sdf`` and brute force, its
statics verdicts against ``kinematics.Statics.batch``, its motion bound against dense
sampling, and ``certify_path`` / ``certify_blocked`` end to end on shipped scenes.

Statics agreement: configurations whose best efforts lie within :data:`STATICS_BAND` (a
fraction of each effort's range) of a bound may get either verdict (the two sides use
different tolerances: kinematics 1e-6 of the width, the check 1e-9); all others must agree.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import grimp
import numpy as np
import pytest
import yaml
from importlinter import api
from importlinter.contracts.forbidden import ForbiddenContract

from kinematics import Robot, Statics
from planner.bench.certified.check import certify_blocked, certify_path
from planner.bench.certified.indep_distance import signed_distance
from planner.bench.certified.indep_fk import backbone_points, segment_speed_bound, tip_poses
from planner.bench.certified.indep_scene import read_scene
from planner.bench.certified.indep_statics import StaticsCheck
from planner.geometry import sdf
from planner.geometry.shapes import pose_matrix
from planner.scene.model import scene_from_dict

REPO = Path(__file__).resolve().parents[3]
SCENES = REPO / "scenes"
#: The shipped scenes in metres (the robot blocks :func:`_random_configs` reads as SI).
METRE_SCENES = sorted(p.name for p in SCENES.glob("*.yaml")
                      if "units" not in yaml.safe_load(p.read_text()))
#: Verdicts may differ where the best efforts are this close (in range widths) to a bound.
STATICS_BAND = 1e-6
#: An octarm goal configuration found by the planner's IK (seed 0) that ``verify`` accepts,
#: as does the straight line to it from the start (24 waypoints, 25.5 mm clearance).
OCTARM_GOAL = np.array([[0.374185, 0.116295, 0.040332], [0.335703, 2.053607, 0.543977],
                        [0.286704, 1.035461, 0.39444]])


def _doc(name: str) -> dict:
    return yaml.safe_load((SCENES / name).read_text())


def _line(qa: np.ndarray, qb: np.ndarray, K: int = 24) -> np.ndarray:
    """``(K, n, 3)``: the straight line from ``qa`` to ``qb`` in configuration space."""
    return qa[None] + np.linspace(0.0, 1.0, K)[:, None, None] * (qb - qa)[None]


def _random_configs(doc: dict, rng: np.random.Generator, N: int) -> np.ndarray:
    """``(N, n, 3)`` inside each section's material limits (random length, curvature up
    to eq. 4's limit at that length, random direction)."""
    out = np.empty((N, len(doc["robot"]["sections"]), 3))
    for k, sec in enumerate(doc["robot"]["sections"]):
        lo, hi, d = sec["length"]["min"], sec["length"]["max"], sec["diameter"]
        s = rng.uniform(lo, hi, N)
        kmax = np.minimum(hi / s - 1, 1 - lo / s) * 2 / d
        kappa = rng.uniform(0, 1, N) * kmax
        phi = rng.uniform(-np.pi, np.pi, N)
        out[:, k] = np.stack([s, kappa * np.cos(phi), kappa * np.sin(phi)], axis=1)
    return out


# ---- forward kinematics ----
@pytest.mark.parametrize("name", METRE_SCENES)
def test_fk_matches_kinematics_on_random_configurations(name):
    doc = _doc(name)
    scene = read_scene(doc, base_dir=SCENES)
    robot = Robot.from_dict(doc["robot"])
    qs = _random_configs(doc, np.random.default_rng(1), 40)
    qs[0, :, 1:] = 0.0  # straight
    R, p = tip_poses(qs, scene.base_R, scene.base_p)
    T = robot.tip_transform(qs)
    np.testing.assert_allclose(p, T[:, :3, 3], atol=1e-12)
    np.testing.assert_allclose(R, T[:, :3, :3], atol=1e-12)
    pts_ref, _ = robot.backbone(qs, 10)
    pts = backbone_points(qs, scene.base_R, scene.base_p, [np.linspace(0, 1, 10)] * scene.n)
    np.testing.assert_allclose(np.stack(pts, axis=1), pts_ref, atol=1e-12)


def test_fk_quarter_circle_by_hand():
    """A quarter circle of radius 0.1 bending toward +y ends at (0, 0.1, 0.1), tangent +y;
    a second straight section continues along +y."""
    doc = _one_section_doc()
    scene = read_scene(doc)
    q = np.array([[[0.05 * np.pi, 0.0, 10.0]]])
    R, p = tip_poses(q, scene.base_R, scene.base_p)
    np.testing.assert_allclose(p[0], [0.0, 0.1, 0.1], atol=1e-15)
    np.testing.assert_allclose(R[0, :, 2], [0.0, 1.0, 0.0], atol=1e-15)


def test_motion_bound_covers_dense_sampling():
    """Every backbone point's largest speed, measured by differences over 400 steps of
    random segments, stays below the bound (and the bound is not vacuous: within 30 x)."""
    doc = _doc("cluttered-reach.yaml")
    scene = read_scene(doc)
    rng = np.random.default_rng(3)
    qa, qb = _random_configs(doc, rng, 12), _random_configs(doc, rng, 12)
    V = segment_speed_bound(qa, qb)
    t = np.linspace(0, 1, 401)
    fr = [np.linspace(0, 1, 21)] * scene.n
    ratios = []
    for i in range(qa.shape[0]):
        qs = qa[i] + t[:, None, None] * (qb[i] - qa[i])
        pts = np.stack(backbone_points(qs, scene.base_R, scene.base_p, fr), axis=1)
        speed = np.linalg.norm(np.diff(pts, axis=0), axis=-1).max() / (t[1] - t[0])
        assert speed <= V[i], (i, speed, V[i])
        ratios.append(V[i] / speed)
    assert max(ratios) < 30


# ---- distances ----
def test_distances_match_planner_sdf_and_brute_force():
    doc = _doc("cluttered-reach.yaml")
    mine = read_scene(doc)
    theirs = scene_from_dict(doc)
    rng = np.random.default_rng(5)
    kinds = set()
    for o in mine.obstacles:
        shape = theirs.obstacle(o.name)
        pts = o.p + rng.normal(scale=0.15, size=(500, 3))
        np.testing.assert_allclose(signed_distance(o, pts), sdf.signed_distance(shape, pts),
                                   atol=1e-12)
        kinds.add(o.kind)
    assert kinds == {"box", "sphere", "cylinder", "capsule"}
    # Brute force: the distance to a dense cloud of surface points is within its spacing.
    cyl = mine.obstacle("post-a")
    z = np.linspace(-cyl.length / 2, cyl.length / 2, 176)
    a = np.linspace(0, 2 * np.pi, 128, endpoint=False)
    rr = np.linspace(0, cyl.radius, 16)
    side = np.stack(np.broadcast_arrays(cyl.radius * np.cos(a)[None], cyl.radius *
                                        np.sin(a)[None], z[:, None]), axis=-1).reshape(-1, 3)
    caps = np.concatenate([np.stack(np.broadcast_arrays(
        rr[:, None] * np.cos(a)[None], rr[:, None] * np.sin(a)[None], np.full((1, 1), h)),
        axis=-1).reshape(-1, 3) for h in (-cyl.length / 2, cyl.length / 2)])
    surface = np.concatenate([side, caps]) @ cyl.R.T + cyl.p
    pts = cyl.p + rng.normal(scale=0.1, size=(100, 3))
    d = signed_distance(cyl, pts)
    outside = pts[d > 0]
    brute = np.linalg.norm(outside[:, None] - surface[None], axis=-1).min(axis=1)
    assert np.all(brute >= d[d > 0] - 1e-12)
    assert np.all(brute - d[d > 0] <= 1.5e-3)


def test_mesh_obstacles_resolve_against_the_scene_folder():
    """Mesh files are read relative to ``base_dir`` (a missing one is named); the start of
    the mesh scene is clear (only the goal fails). Mesh distances are tested in
    test_certified_mesh.py."""
    doc = _doc("mesh-obstacles.yaml")
    path = read_scene(doc, base_dir=SCENES).start[None]
    cert = certify_path(doc, path, margin=1e-3, base_dir=SCENES)
    assert cert.reasons and all(r.startswith("final waypoint") for r in cert.reasons)
    assert cert.min_distance > 0.05
    with pytest.raises(ValueError, match=r"ring\.ply"):
        certify_path(doc, path, margin=1e-3, base_dir=SCENES / "meshes")


# ---- statics ----
def _cable4_doc() -> dict:
    """Two sections of four cables each, the first with a central chamber: ``A`` is not
    square, so the LP decides."""
    sec = {"length": {"min": 0.1, "max": 0.3}, "diameter": 0.03,
           "actuation": {"kind": "cables", "count": 4, "offset": 0.01, "angle": 15,
                         "tension": {"min": 0, "max": 40}},
           "stiffness": {"bending": 0.03, "axial": 2000.0, "rest_length": 0.2}}
    first = copy.deepcopy(sec)
    first["pressure"] = {"min": 0, "max": 100000, "area": 0.0003}
    return {"version": 1, "robot": {"sections": [first, sec]},
            "start": [{"length": 0.19}, {"length": 0.19}],
            "goal": {"kind": "reach", "position": [0.1, 0, 0.3]}}


def _statics_configs(doc: dict, rng: np.random.Generator, N: int, shift: float = 0.0,
                     kmax: float = 5.0) -> np.ndarray:
    """Configurations near what the arm can hold: lengths about the rest length (plus
    ``shift`` [m]), curvatures up to ``kmax`` [1/m], so both verdicts occur."""
    out = np.empty((N, len(doc["robot"]["sections"]), 3))
    for k, sec in enumerate(doc["robot"]["sections"]):
        s0 = sec["stiffness"]["rest_length"]
        s = np.clip(s0 + shift + rng.uniform(-0.05, 0.01, N), sec["length"]["min"] + 0.01,
                    sec["length"]["max"] - 0.01)
        kappa = rng.uniform(0, kmax, N)
        phi = rng.uniform(-np.pi, np.pi, N)
        out[:, k] = np.stack([s, kappa * np.cos(phi), kappa * np.sin(phi)], axis=1)
    return out


@pytest.mark.parametrize("name", ["cluttered-reach.yaml", "octarm.yaml", "wrap-pole.yaml",
                                  "cable4"])
def test_statics_verdicts_agree_with_kinematics(name):
    doc = _cable4_doc() if name == "cable4" else _doc(name)
    scene = read_scene(doc)
    mine = StaticsCheck(scene)
    theirs = Statics(Robot.from_dict(doc["robot"]), gravity=doc.get("gravity"),
                     payload_mass=(doc.get("payload") or {}).get("mass", 0.0))
    N = 48 if name == "cable4" else 300
    # chambers only push: octarm holds its shapes extended beyond rest, under gravity
    shift, kmax = (0.11, 2.0) if name == "octarm.yaml" else (0.0, 5.0)
    qs = _statics_configs(doc, np.random.default_rng(7), N, shift, kmax)
    held = mine.held(qs)
    ref = np.array([r.feasible for r in theirs.batch(qs)])
    slack = np.array([mine.slack(q)[0] for q in qs])
    # held iff slack >= 0 (up to the tolerance), and slack matches the verdict's side
    assert np.array_equal(held, slack >= -1e-9)
    clear = np.abs(slack) > STATICS_BAND
    assert clear.sum() >= 0.9 * N
    assert 0.05 * N <= held[clear].sum() <= 0.95 * N, "both verdicts should occur"
    disagree = np.flatnonzero(clear & (held != ref))
    assert disagree.size == 0, (disagree, slack[disagree])
    # where the efforts are unique, they are kinematics' efforts
    if mine.inverse is not None:
        i = int(np.flatnonzero(held)[0])
        np.testing.assert_allclose(mine.slack(qs[i])[1], theirs.min_efforts(qs[i]).efforts,
                                   rtol=1e-7, atol=1e-9)


def test_statics_closed_form_of_a_straight_compressed_section():
    """Straight and k (s0 - s) of compression: each of three cables pulls a third of it;
    longer than rest, a cable would have to push."""
    doc = _one_section_doc(stiffness=True)
    st = StaticsCheck(read_scene(doc))
    t, x = st.slack(np.array([[0.18, 0.0, 0.0]]))
    np.testing.assert_allclose(x, [300.0 * 0.02 / 3] * 3, rtol=1e-12)
    assert t > 0
    assert not st.held(np.array([[[0.21, 0.0, 0.0]]]))[0]


# ---- certify_path and certify_blocked end to end ----
def test_octarm_straight_line_to_a_goal_is_certified():
    doc = _doc("octarm.yaml")
    scene = read_scene(doc)
    path = _line(scene.start, OCTARM_GOAL)
    cert = certify_path(doc, path, margin=2e-3)
    assert cert.ok, cert.reasons
    assert cert.reasons == ()
    assert 0.02 < cert.min_distance < 0.03  # the judge measures 25.5 mm
    assert cert.min_margin == pytest.approx(cert.min_distance - 0.01)
    assert cert.samples > path.shape[0]
    assert certify_blocked(doc, path) == (False, "")
    more = certify_path(doc, path, margin=2e-3, gap_samples=20)
    assert more.ok and more.samples >= 23 * 21 + 1


def test_octarm_path_through_an_obstacle_is_rejected_and_blocked():
    doc = _doc("octarm.yaml")
    scene = read_scene(doc)
    curled = np.array([[0.35, 2.5, 0.0], [0.32, 2.5, 0.0], [0.3, 2.5, 0.0]])  # bends down
    path = _line(scene.start, curled)
    cert = certify_path(doc, path, margin=2e-3)
    assert not cert.ok
    assert cert.min_distance < 0.0
    assert any("from box 'wall'" in r or "from box 'ground'" in r for r in cert.reasons)
    blocked, where = certify_blocked(doc, path)
    assert blocked and "overlaps box" in where and where.startswith("waypoint ")


def test_length_limit_violation_is_rejected():
    doc = _doc("octarm.yaml")
    scene = read_scene(doc)
    goal = OCTARM_GOAL.copy()
    goal[0, 0] = 0.43  # above length.max 0.42 of section 1
    cert = certify_path(doc, _line(scene.start, goal, 8), margin=2e-3)
    assert not cert.ok
    assert any("section 1 outer fibre" in r for r in cert.reasons), cert.reasons


def test_actuator_length_limit_is_checked():
    doc = _one_section_doc()
    doc["robot"]["sections"][0]["actuation"]["length"] = {"min": 0.15, "max": 0.25}
    start = read_scene(doc).start
    assert certify_path(doc, start[None], margin=1e-3).ok
    # straight at 0.24 m, bent by 4 /m: the cable on the outside is 0.24 (1 + 4 0.012) m long
    bent = _line(start, np.array([[0.24, 4.0 * math.cos(math.radians(90)),
                                   -4.0 * math.sin(math.radians(90))]]), 4)
    cert = certify_path(doc, bent, margin=1e-3)
    assert not cert.ok and any("cable 1 length" in r for r in cert.reasons), cert.reasons


def test_path_needing_a_pushing_cable_is_rejected():
    """Section 3 of cluttered-reach longer than its 0.24 m rest length: its cables would have
    to push (kinematics agrees); 5 mm short of rest it is held."""
    doc = _doc("cluttered-reach.yaml")
    scene = read_scene(doc)
    theirs = Statics(Robot.from_dict(doc["robot"]))
    longer = scene.start.copy()
    longer[2, 0] = 0.245
    path = _line(scene.start, longer, 4)
    cert = certify_path(doc, path, margin=2e-3)
    assert not cert.ok
    assert any("statics: section 3 cable" in r for r in cert.reasons), cert.reasons
    assert all("statics:" in r or "tip" in r for r in cert.reasons), cert.reasons
    assert not theirs.batch(path[-1:])[0].feasible
    longer[2, 0] = 0.235
    path = _line(scene.start, longer, 4)
    cert = certify_path(doc, path, margin=2e-3)
    assert not any("statics" in r for r in cert.reasons), cert.reasons
    assert all(r.feasible for r in theirs.batch(path))


def test_wrong_start_and_malformed_paths_are_rejected():
    doc = _doc("octarm.yaml")
    scene = read_scene(doc)
    path = _line(scene.start, OCTARM_GOAL)
    path[0, 0, 0] += 1e-6
    cert = certify_path(doc, path, margin=2e-3)
    assert not cert.ok and cert.reasons[0].startswith("waypoint 0: differs")
    assert not certify_path(doc, path[:, :2], margin=2e-3).ok
    with pytest.raises(ValueError):
        certify_path(doc, path, margin=0.0)


def _one_section_doc(*, stiffness: bool = False, goal: dict | None = None,
                     obstacles: list | None = None, start: dict | None = None) -> dict:
    sec = {"length": {"min": 0.1, "max": 0.3}, "diameter": 0.024,
           "actuation": {"kind": "cables", "count": 3, "offset": 0.012,
                         "tension": {"min": 0, "max": 50}}}
    if stiffness:
        sec["stiffness"] = {"bending": 0.05, "axial": 300.0, "rest_length": 0.2}
    return {"version": 1, "robot": {"sections": [sec]},
            "start": [start or {"length": 0.2}], "obstacles": obstacles or [],
            "goal": goal or {"kind": "reach", "position": [0.0, 0.0, 0.2]}}


def test_reach_goal_with_direction():
    """A quarter circle toward +x (radius 0.1): tip at (0.1, 0, 0.1), tangent +x."""
    start = {"length": 0.05 * math.pi, "curvature": 10.0, "direction": 0}
    reach = {"kind": "reach", "position": [0.1, 0.0, 0.1], "tolerance": 0.002,
             "direction": [1, 0, 0.1]}  # 5.7 deg off
    doc = _one_section_doc(goal=reach, start=start)
    q = read_scene(doc).start[None]
    assert certify_path(doc, q, margin=1e-3).ok
    doc["goal"]["direction_tolerance"] = 5
    cert = certify_path(doc, q, margin=1e-3)
    assert not cert.ok and "tip direction 5.711 deg off" in cert.reasons[0]
    doc["goal"] = {"kind": "reach", "position": [0.1, 0.0, 0.104], "tolerance": 0.003}
    cert = certify_path(doc, q, margin=1e-3)
    assert not cert.ok and "tip 4 mm from the goal" in cert.reasons[0]


def test_wrap_goal_winding_and_gap():
    """A section of curvature 10 /m and length 0.55 m winds 315 deg about the axis through
    its centre of curvature (0.1, 0, 0), along y; a cylinder of radius 0.086 there leaves
    it 2 mm off the surface."""
    pole = {"name": "pole", "kind": "cylinder", "radius": 0.086, "length": 0.2,
            "position": [0.1, 0.0, 0.0], "rpy": [90, 0, 0]}
    wrap = {"kind": "wrap", "object": "pole", "sections": [1], "angle": 300, "gap": 0.004}
    doc = _one_section_doc(goal=wrap, obstacles=[pole],
                           start={"length": 0.55, "curvature": 10.0})
    doc["robot"]["sections"][0]["length"] = {"min": 0.3, "max": 0.8}
    q = read_scene(doc).start[None]
    cert = certify_path(doc, q, margin=1e-3)
    assert cert.ok, cert.reasons
    assert cert.min_distance == pytest.approx(0.002, abs=1e-6)
    doc["goal"]["angle"] = 330
    assert any("wind 315.1 deg" in r for r in certify_path(doc, q, margin=1e-3).reasons)
    doc["goal"]["angle"], doc["goal"]["gap"] = 300, 0.002
    assert any("from 'pole'" in r for r in certify_path(doc, q, margin=1e-3).reasons)


# ---- length units ----
#: Metres per unit of ``units.length``.
UNIT = {"m": 1.0, "cm": 0.01, "mm": 0.001}


def _in_unit(doc: dict, unit: str) -> dict:
    """A metre scene ``doc`` rewritten in ``unit``: every length field of the format doc
    divided by the unit's metres (curvatures multiplied), everything else unchanged."""
    f = UNIT[unit]
    out = copy.deepcopy(doc)
    out["units"] = {"length": unit}

    def scale(block: dict, *keys: str) -> None:
        for key in keys:
            if key in block:
                v = block[key]
                block[key] = [x / f for x in v] if isinstance(v, list) else v / f

    scale(out["robot"].setdefault("base", {}), "position")
    for sec in out["robot"]["sections"]:
        scale(sec["length"], "min", "max")
        scale(sec, "diameter")
        scale(sec["actuation"], "offset", "speed")
        if "length" in sec["actuation"]:
            scale(sec["actuation"]["length"], "min", "max")
        if "stiffness" in sec:
            scale(sec["stiffness"], "rest_length")
    for e in out["start"]:
        scale(e, "length")
        if "curvature" in e:
            e["curvature"] *= f
    for o in out.get("obstacles") or ():
        scale(o, "position", "size", "radius", "length")
    scale(out["goal"], "position", "tolerance", "gap")
    if "axis" in out["goal"]:
        scale(out["goal"]["axis"], "point")
    if "planner" in out:
        scale(out["planner"], "clearance")
    return out


def _same_scene(a, b, rtol: float = 1e-12) -> None:
    """Two :class:`SceneData` agree field by field (metres)."""
    close = {"rtol": rtol, "atol": 1e-15}
    np.testing.assert_allclose(a.base_p, b.base_p, **close)
    np.testing.assert_allclose(a.base_R, b.base_R, **close)
    np.testing.assert_allclose(a.start, b.start, **close)
    assert a.clearance == pytest.approx(b.clearance, rel=rtol)
    for sa, sb in zip(a.sections, b.sections, strict=True):
        for key in ("s_min", "s_max", "diameter", "offset", "mass"):
            assert getattr(sa, key) == pytest.approx(getattr(sb, key), rel=rtol), key
        assert (sa.length is None) == (sb.length is None)
        if sa.length is not None:
            np.testing.assert_allclose(sa.length, sb.length, **close)
        np.testing.assert_allclose(sa.stiffness, sb.stiffness, **close)
        assert sa.effort == sb.effort and sa.central == sb.central
    for oa, ob in zip(a.obstacles, b.obstacles, strict=True):
        np.testing.assert_allclose(oa.p, ob.p, **close)
        assert oa.radius == pytest.approx(ob.radius, rel=rtol)
        assert oa.length == pytest.approx(ob.length, rel=rtol)
        if oa.size is not None:
            np.testing.assert_allclose(oa.size, ob.size, **close)
    for key in ("position", "tolerance", "gap", "axis_point"):
        if hasattr(a.goal, key):
            np.testing.assert_allclose(getattr(a.goal, key), getattr(b.goal, key), **close)


def _against_loader(mine, doc: dict) -> None:
    """``mine`` (a :class:`SceneData`) agrees with ``planner``'s loader reading ``doc``."""
    theirs = scene_from_dict(doc, source="units")
    np.testing.assert_allclose(mine.start, theirs.start, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(mine.base_p, theirs.robot.T_world_base[:3, 3], atol=1e-15)
    assert mine.clearance == pytest.approx(theirs.planner.clearance, rel=1e-12)
    for sec, ref in zip(mine.sections, theirs.robot.sections, strict=True):
        assert (sec.s_min, sec.s_max) == pytest.approx(ref.length, rel=1e-12)
        assert sec.diameter == pytest.approx(ref.diameter, rel=1e-12)
        assert sec.offset == pytest.approx(ref.actuation.offset, rel=1e-12)
        assert sec.stiffness[2] == pytest.approx(ref.stiffness.rest_length, rel=1e-12)
    for o, shape in zip(mine.obstacles, theirs.obstacles, strict=True):
        T = pose_matrix(shape.pose)
        np.testing.assert_allclose(o.p, T[:3, 3], atol=1e-12)
        np.testing.assert_allclose(o.R, T[:3, :3], atol=1e-12)
        if o.kind == "box":
            np.testing.assert_allclose(o.size, shape.size, rtol=1e-12)
        else:
            assert o.radius == pytest.approx(shape.radius, rel=1e-12)
            if o.kind != "sphere":
                assert o.length == pytest.approx(shape.length, rel=1e-12)
    goal = theirs.goal
    if hasattr(goal, "tolerance"):
        assert mine.goal.tolerance == pytest.approx(goal.tolerance, rel=1e-12)
        np.testing.assert_allclose(mine.goal.position, goal.position, rtol=1e-12, atol=1e-15)
    else:
        assert mine.goal.gap == pytest.approx(goal.gap, rel=1e-12)


@pytest.mark.parametrize("unit", ["cm", "mm"])
@pytest.mark.parametrize("name", ["octarm.yaml", "cluttered-reach.yaml", "wrap-pole.yaml"])
def test_units_scale_every_length_to_metres(name, unit):
    doc = _doc(name)
    scaled = _in_unit(doc, unit)
    mine = read_scene(scaled)
    _same_scene(mine, read_scene(doc))
    _against_loader(mine, scaled)


def test_air_octor_in_centimetres_reads_as_the_loader_reads_it():
    doc = _doc("air-octor.yaml")
    assert doc["units"] == {"length": "cm"}
    scene = read_scene(doc)
    _against_loader(scene, doc)
    assert scene.sections[0].s_max == pytest.approx(0.25)
    assert scene.sections[0].stiffness == pytest.approx((0.02, 200.0, 0.15))  # EI, k SI
    assert scene.sections[0].central == (0.0, 200000.0, 0.00045)  # pressures, areas SI
    assert scene.sections[0].effort == (0.0, 80.0)  # tensions SI
    assert scene.clearance == pytest.approx(0.005) and scene.goal.tolerance == pytest.approx(
        0.005)
    np.testing.assert_array_equal(scene.gravity, [0.0, 0.0, -9.81])  # not a length
    robot = Robot.from_dict(doc["robot"], length_scale=0.01)
    qs = _random_configs(_in_unit_back(doc), np.random.default_rng(3), 20)
    _, p = tip_poses(qs, scene.base_R, scene.base_p)
    np.testing.assert_allclose(p, robot.tip_transform(qs)[:, :3, 3], atol=1e-12)
    mine = StaticsCheck(scene)
    theirs = Statics(robot, gravity=doc["gravity"], payload_mass=doc["payload"]["mass"])
    held = mine.held(qs)
    ref = np.array([r.feasible for r in theirs.batch(qs)])
    slack = np.array([mine.slack(q)[0] for q in qs])
    clear = np.abs(slack) > STATICS_BAND
    assert clear.sum() >= 15
    assert np.array_equal(held[clear], ref[clear])


def _in_unit_back(doc: dict) -> dict:
    """The robot block of a centimetre ``doc`` in metres (what :func:`_random_configs`
    reads)."""
    out = copy.deepcopy(doc)
    for sec in out["robot"]["sections"]:
        sec["length"] = {k: v * 0.01 for k, v in sec["length"].items()}
        sec["diameter"] *= 0.01
    return out


def test_defaults_stay_si_whatever_the_units():
    doc = _in_unit(_one_section_doc(), "cm")
    assert "tolerance" not in doc["goal"] and "planner" not in doc
    scene = read_scene(doc)
    assert scene.goal.tolerance == 0.005 and scene.clearance == 0.005  # metres, not cm
    np.testing.assert_allclose(scene.goal.position, [0.0, 0.0, 0.2])
    doc["units"]["length"] = "inch"
    with pytest.raises(ValueError, match=r"units\.length"):
        read_scene(doc)


@pytest.mark.parametrize("unit", ["cm", "mm"])
def test_the_same_scene_in_metres_and_centimetres_certifies_the_same(unit):
    doc = _doc("octarm.yaml")
    scaled = _in_unit(doc, unit)
    scene = read_scene(doc)
    for path in (_line(scene.start, OCTARM_GOAL),
                 _line(scene.start, np.array([[0.35, 2.5, 0.0], [0.32, 2.5, 0.0],
                                              [0.3, 2.5, 0.0]]))):
        a = certify_path(doc, path, margin=2e-3)
        b = certify_path(scaled, path, margin=2e-3)
        assert a.ok == b.ok and a.samples == b.samples
        assert b.min_distance == pytest.approx(a.min_distance, rel=1e-9, abs=1e-12)
        assert len(a.reasons) == len(b.reasons)
        assert certify_blocked(doc, path)[0] == certify_blocked(scaled, path)[0]
    assert certify_path(scaled, _line(scene.start, OCTARM_GOAL), margin=2e-3).ok


# ---- independence ----
PYPROJECT = REPO / "pyproject.toml"


@pytest.fixture(scope="module")
def graph() -> grimp.ImportGraph:
    return grimp.build_graph("kinematics", "planner", exclude_type_checking_imports=False,
                             cache_dir=None)


def _kept(graph: grimp.ImportGraph, extra: tuple[str, str] | None = None) -> bool:
    config = api.read_configuration(str(PYPROJECT))
    options = {c["id"]: c for c in config["contracts_options"]}["certified-independent"]
    g = copy.deepcopy(graph)
    if extra is not None:
        g.add_import(importer=extra[0], imported=extra[1], line_number=1,
                     line_contents=f"import {extra[1]}")
    contract = ForbiddenContract(name=options["name"], session_options=config["session_options"],
                                 contract_options=options)
    return contract.check(g, verbose=False).kept


@pytest.mark.parametrize(("importer", "imported", "kept"), [
    ("planner.bench.certified.check", "planner.bench.certified.indep_fk", True),
    ("planner.bench.certified.indep_statics", "planner.bench.certified.indep_scene", True),
    ("planner.bench.certified.check", "kinematics.arc", False),
    ("planner.bench.certified.indep_fk", "kinematics", False),
    ("planner.bench.certified.indep_distance", "planner.geometry.sdf", False),
    ("planner.bench.certified.check", "planner.bench.runner", False),
    ("planner.bench.certified.indep_scene", "planner.bench.certified.check", False),
])
def test_independence_contract(graph, importer, imported, kept):
    assert _kept(graph)
    assert _kept(graph, (importer, imported)) is kept
