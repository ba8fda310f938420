"""The NLPs' parameters and building blocks (planner/nlp/problems.py)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from plan_scenes import SCENES, one_section

from planner import scene_from_dict
from planner.geometry.shapes import pose_matrix
from planner.nlp import (
    GOAL_CAP,
    GOAL_ROOM,
    GOAL_SAFETY,
    Context,
    MeshModel,
    PlannerWorkspace,
    clearance_holds,
    goal_params,
    mesh_data,
    parameters,
    points_per_section,
    problem_key,
    sample_margins,
)
from planner.nlp.mesh_field import build_mesh_field

MESHES = SCENES / "meshes"


def _reach_scene(goal: list[float], direction: list[float] | None = None) -> object:
    doc = one_section(goal)
    if direction is not None:
        doc["goal"].update({"direction": direction, "direction_tolerance": 20,
                            "tolerance": 0.01})
    else:
        doc["goal"]["tolerance"] = 0.01
    return scene_from_dict(doc)


def _straight(length: float) -> np.ndarray:
    """A straight section along the base's z axis: its tip is at ``(0, 0, length)``."""
    return np.array([[length, 0.0, 0.0]])


def test_reach_tolerances_are_the_safety_share_without_a_goal_configuration() -> None:
    scene = _reach_scene([0.0, 0.05, 0.2], direction=[0, 1, 0])
    p = goal_params(scene)
    assert p[3] == pytest.approx(GOAL_SAFETY * 0.01)
    assert p[7] == pytest.approx(math.cos(math.radians(GOAL_SAFETY * 20)))


@pytest.mark.parametrize("offset", [0.001, 0.005, 0.0098])
def test_reach_tolerance_admits_the_goal_configuration_with_room(offset: float) -> None:
    # goal `offset` beside the tip of a straight 0.2 m section: its error is `offset`
    scene = _reach_scene([offset, 0.0, 0.2])
    p = goal_params(scene, goal_q=_straight(0.2))
    expected = min(max(GOAL_SAFETY * 0.01, offset + GOAL_ROOM * 0.01), GOAL_CAP * 0.01)
    assert p[3] == pytest.approx(expected, rel=1e-9)
    if offset + GOAL_ROOM * 0.01 <= GOAL_CAP * 0.01:
        assert p[3] >= offset + GOAL_ROOM * 0.01 - 1e-12  # the IK goal lies inside


def test_direction_tolerance_admits_the_goal_configuration() -> None:
    # a straight section points along +z; the goal asks for a tangent 12 deg from it
    tilt = math.radians(12.0)
    scene = _reach_scene([0.0, 0.0, 0.2], direction=[math.sin(tilt), 0.0, math.cos(tilt)])
    p = goal_params(scene, goal_q=_straight(0.2))
    angle = math.degrees(math.acos(p[7]))
    assert angle == pytest.approx(12.0 + GOAL_ROOM * 20, rel=1e-9)
    # beyond the cap the tolerance stops at GOAL_CAP of the scene's
    tilt = math.radians(19.0)
    scene = _reach_scene([0.0, 0.0, 0.2], direction=[math.sin(tilt), 0.0, math.cos(tilt)])
    angle = math.degrees(math.acos(goal_params(scene, goal_q=_straight(0.2))[7]))
    assert angle == pytest.approx(GOAL_CAP * 20, rel=1e-9)


def test_mesh_model_derivatives_at_p0_are_the_given_ones() -> None:
    """Gradient and Hessian of the model at ``p0`` (CasADi AD of the model) are the given
    ones, in the documented layout: mesh-major, then point-major, 3x3 column-major."""
    rng = np.random.default_rng(2)
    M, n_mesh = 3, 2
    p0 = rng.normal(size=3 * M)
    grad = rng.normal(size=3 * M * n_mesh)
    hess = np.concatenate([(lambda A: (A + A.T).ravel(order="F"))(rng.normal(size=(3, 3)))
                           for _ in range(M * n_mesh)])
    model = MeshModel(ca.DM(p0), ca.DM(grad), ca.DM(hess))
    pts = ca.SX.sym("pts", M, 3)
    for mesh in range(n_mesh):
        values = model.values(pts, mesh)
        for r in range(M):
            p = pts[r, :].T
            H, g = ca.hessian(values[r], p)
            at = ca.Function("at", [pts], [g, H])(p0.reshape(M, 3))
            k = mesh * M + r
            np.testing.assert_allclose(np.array(at[0]).ravel(), grad[3 * k:3 * k + 3],
                                       rtol=1e-14)
            np.testing.assert_allclose(np.array(at[1]),
                                       hess[9 * k:9 * k + 9].reshape(3, 3, order="F"),
                                       rtol=1e-14)
            assert float(ca.Function("v", [pts], [values[r]])(p0.reshape(M, 3))) == 0.0


def _wrap(obj: str, point: list[float]) -> dict:
    """A wrap goal of ``obj`` about the z axis through ``point`` [m]: a wrapped mesh keeps
    its distance field (the NLPs see every other mesh as its convex pieces)."""
    return {"kind": "wrap", "object": obj, "sections": [1], "angle": 90,
            "axis": {"point": point, "direction": [0, 0, 1]}}


_WRAP_ROCK = _wrap("rock", [0.06, 0.0, 0.12])


def test_mesh_data_are_the_fields_spline_derivatives() -> None:
    """``mesh_data``: the backbone points, and at those inside the grid the gradient and
    Hessian of the B-spline field, checked against SciPy's own evaluation of the same
    spline (an independent implementation), turned into the world frame."""
    from scipy.interpolate import NdBSpline

    doc = one_section([0.1, 0.0, 0.2], obstacles=[
        {"name": "rock", "kind": "mesh", "file": "rock.stl", "scale": 0.01,
         "position": [0.06, 0.0, 0.12], "rpy": [20, -10, 35]}])
    doc["goal"] = _WRAP_ROCK
    scene = scene_from_dict(doc, base_dir=MESHES)
    ctx = Context(scene, problem_key(scene, 5))
    field = build_mesh_field(scene.obstacles[0])
    q = np.array([[0.2, 4.0, -2.0]])
    v = np.concatenate([ctx.scaling.to_z(q).ravel(), np.full(ctx.nx, 0.5)])
    p0, grad, hess = (np.array(a).ravel() for a in mesh_data(ctx, True)(v))
    pts = np.asarray(scene.robot.backbone(q, ctx.m)[0]).reshape(-1, 3)
    np.testing.assert_allclose(p0.reshape(-1, 3), pts, atol=1e-14)
    T = pose_matrix(field.pose)
    R, t = T[:3, :3], T[:3, 3]
    spline = NdBSpline(field.knots, field.coefficients, 3)
    local = (pts - t) @ R
    inside = np.all((local > field.origin) & (local < field.upper), axis=1)
    assert inside.sum() >= 5
    for r in np.flatnonzero(inside):
        g_local = np.array([spline(local[r], nu=tuple(np.eye(3, dtype=int)[k]))
                            for k in range(3)]).ravel()
        H_local = np.array([[spline(local[r], nu=tuple(np.eye(3, dtype=int)[a]
                                                      + np.eye(3, dtype=int)[b]))
                             for b in range(3)] for a in range(3)]).reshape(3, 3)
        np.testing.assert_allclose(grad[3 * r:3 * r + 3], R @ g_local, atol=1e-9)
        np.testing.assert_allclose(hess[9 * r:9 * r + 9].reshape(3, 3, order="F"),
                                   R @ H_local @ R.T, atol=1e-7)
    first_order = np.array(mesh_data(ctx, False)(v)[2]).ravel()
    assert not first_order.any()  # a Jacobian needs no Hessian


def test_the_workspace_samples_each_mesh_once_for_all_its_solvers() -> None:
    from planner.nlp import PlannerWorkspace

    doc = one_section([0.1, 0.0, 0.2], obstacles=[
        {"name": "rock", "kind": "mesh", "file": "rock.stl", "scale": 0.01,
         "position": [0.2, -0.1, 0.0]}])
    doc["goal"] = _wrap("rock", [0.2, -0.1, 0.0])
    doc["planner"] = {"waypoints": 4}
    scene = scene_from_dict(doc, base_dir=MESHES)
    ws = PlannerWorkspace()
    ik, traj = ws.ik(scene), ws.trajectory(scene, 4)
    assert ik.context.mesh_fns[0] is traj.context.mesh_fns[0]
    # the same mesh elsewhere is another field
    doc["obstacles"][0]["position"] = [0.2, 0.1, 0.0]
    doc["goal"] = _wrap("rock", [0.2, 0.1, 0.0])
    moved = scene_from_dict(doc, base_dir=MESHES)
    assert ws.ik(moved).context.mesh_fns[0] is not ik.context.mesh_fns[0]



def test_the_ik_hessian_with_meshes_is_casadis_own() -> None:
    """With a mesh field (a wrap goal's mesh object) the IK's ``hess_lag`` is built on the
    field's local model (:func:`planner.nlp.ik_problem._modelled_hessian`); it equals the
    Hessian CasADi derives through the B-spline call node (``assembled_derivatives=False``),
    at random configurations near two rocks (the other one as its convex pieces), with
    random multipliers."""
    from planner.nlp import PlannerWorkspace, SolverOptions

    doc = one_section([0.1, 0.0, 0.2], obstacles=[
        {"name": "rock", "kind": "mesh", "file": "rock.stl", "scale": 0.01,
         "position": [0.06, 0.0, 0.12], "rpy": [20, -10, 35]},
        {"name": "rock-2", "kind": "mesh", "file": "rock.stl", "scale": 0.01,
         "position": [-0.05, 0.03, 0.15]}])
    doc["goal"] = _WRAP_ROCK
    scene = scene_from_dict(doc, base_dir=MESHES)
    fields: dict = {}
    ws, ws_own = PlannerWorkspace(), PlannerWorkspace(SolverOptions(assembled_derivatives=False))
    ws._fields = ws_own._fields = fields  # the same fields: only the derivatives differ
    modelled = ws.ik(scene).solver.get_function("nlp_hess_l")
    own = ws_own.ik(scene).solver.get_function("nlp_hess_l")
    assert (modelled.name(), own.name()) == ("hess_lag", "nlp_hess_l")  # ours, CasADi's
    rng = np.random.default_rng(6)
    built = ws.ik(scene)
    for _ in range(5):
        x = rng.uniform(np.maximum(built.lbx, -1.0), np.minimum(built.ubx, 1.0))
        p = rng.uniform(0.0, 1.0, modelled.size1_in(1))
        lam_g = rng.normal(size=modelled.size1_in(3))
        a = np.array(ca.DM(modelled(x, p, 1.3, lam_g)).full())
        b = np.array(ca.DM(own(x, p, 1.3, lam_g)).full())
        assert np.abs(b).max() > 0.0
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(b).max())

@pytest.mark.parametrize("name", ["cluttered-reach", "octarm"])
def test_initial_efforts_are_the_least_force_lps_scaled_into_range(name: str) -> None:
    """Batched (closed form where the statics matrix is square) against the LP of each
    configuration on its own, mapped to [0, 1] by hand from the effort ranges."""
    from planner import load_scene
    from planner.nlp import PlannerWorkspace, initial_efforts

    scene = load_scene(SCENES / f"{name}.yaml")
    ws = PlannerWorkspace()
    statics, ctx = ws.statics(scene), ws.ik(scene).context
    rng = np.random.default_rng(4)
    start = np.array(scene.start, float)
    qs = start[None] + rng.normal(0.0, 1.0, (12, *start.shape)) * [0.005, 0.4, 0.4]
    got = initial_efforts(statics, ctx, qs)
    assert got.shape == (12, statics.A.shape[1])
    lay = statics.layout
    held = 0
    for q, row in zip(qs, got, strict=True):
        res = statics.min_efforts(q)
        held += res.feasible
        want = np.clip((res.efforts - lay.lower) / (lay.upper - lay.lower), 0.0, 1.0)
        np.testing.assert_allclose(row, want, atol=1e-6)
    assert 0 < held < 12


def test_a_wrap_goals_object_keeps_its_own_rows_whatever_the_obstacle_order() -> None:
    """Two wrap scenes that differ only in where a second cylinder is listed: the wrapped
    pole is at another place among the typed obstacles, so they get different solvers,
    each with the wrap rows on its own scene's pole."""
    import dataclasses

    from planner import load_scene
    from planner.geometry.shapes import Cylinder, pose_tuple
    from planner.nlp import PlannerWorkspace, split_obstacles

    scene = load_scene(SCENES / "wrap-pole.yaml")
    T = np.eye(4)
    T[:3, 3] = [0.5, 0.5, 0.1]
    post = Cylinder("post", 0.02, 0.2, pose_tuple(T))
    after = dataclasses.replace(scene, obstacles=(*scene.obstacles, post))
    before = dataclasses.replace(scene, obstacles=(post, *scene.obstacles))
    ws = PlannerWorkspace()
    built = {name: ws.ik(s) for name, s in (("after", after), ("before", before))}
    assert built["after"] is not built["before"]
    for name, s in (("after", after), ("before", before)):
        ctx = built[name].context
        assert split_obstacles(s, 0)[0][ctx.wrap_index].name == "pole"


@pytest.mark.parametrize("extra_gap, holds", [(0.05, True), (0.001, True), (-0.001, False),
                                              (-0.05, False)])
def test_clearance_holds_says_whether_every_clearance_row_is_kept(extra_gap: float,
                                                                  holds: bool) -> None:
    """A straight 0.2 m section along z and a ball of 2 cm beside its middle. The rows are
    kept when the ball's surface is farther from the arm's surface than the clearance plus
    the largest sample margin (by 1 mm or 5 cm), and broken when it is nearer than the
    clearance alone; the efforts play no part."""
    doc = one_section([0.05, 0.0, 0.25])
    radius = 0.015  # half of one_section's 0.03 m diameter
    free = scene_from_dict(doc)
    margin = float(np.max(sample_margins(free.robot, points_per_section(free.robot,
                                                                        free.goal))))
    gap = free.planner.clearance + radius + (margin if holds else 0.0) + extra_gap
    # the ball's nearest point is beside z = 0.1 m, a sample point (8 spacings of 25 mm)
    doc["obstacles"] = [{"name": "ball", "kind": "sphere", "radius": 0.02,
                         "position": [gap + 0.02, 0.0, 0.1]}]
    scene = scene_from_dict(doc)
    built = PlannerWorkspace().ik(scene)
    x = np.concatenate([built.scaling.to_z(_straight(0.2)).ravel(), np.zeros(built.nx)])
    for efforts in (0.0, 1.0):
        x[3:] = efforts
        assert clearance_holds(built, parameters(scene, built, None), x) is holds


def _pole_beside_the_tip(gap_to_surface: float) -> object:
    """wrap-pole's arm held straight up (sections 2 and 3 from z = 0.225 to 0.565 m) and a
    vertical pole of radius 5 cm beside its tip section (z 0.35-0.55 m), its surface
    ``gap_to_surface`` [m] from the arm's surface; the goal winds about the pole's axis
    and allows 5 cm off the surface."""
    import yaml

    doc = yaml.safe_load((SCENES / "wrap-pole.yaml").read_text())
    radius = 0.018 / 2  # the tip section's
    doc["obstacles"] = [{"name": "pole", "kind": "cylinder", "radius": 0.05, "length": 0.2,
                         "position": [0.05 + radius + gap_to_surface, 0.0, 0.45]}]
    doc["goal"]["gap"] = 0.05  # the axis: the cylinder's own
    return scene_from_dict(doc)


@pytest.mark.parametrize("beyond_margin, inner_holds", [(0.5, False), (1.5, True)])
def test_wrapping_rows_keep_the_sample_margin_between_waypoints_not_at_the_goal(
        beyond_margin: float, inner_holds: bool) -> None:
    """The tip section's surface lies ``WRAP_TOUCH`` plus ``beyond_margin`` times its sample
    margin (plus 2 mm for the smooth distance's spread when 1.5) off the pole. A waypoint
    or midpoint (inner rows) must keep the margin too, as the motion between them is only
    checked there; the goal (final rows) lies in the contact band and keeps ``WRAP_TOUCH``
    alone."""
    from planner.nlp.context import WRAP_TOUCH
    from planner.nlp.params import dedicated_params
    from planner.nlp.trajectory import config_function

    probe = _pole_beside_the_tip(0.0)
    m = points_per_section(probe.robot, probe.goal)
    margin = float(sample_margins(probe.robot, m)[2])
    gap = WRAP_TOUCH + beyond_margin * margin + (0.002 if inner_holds else 0.0)
    scene = _pole_beside_the_tip(gap)
    key = problem_key(scene, 12)
    ctx = Context(scene, key)
    q = np.array([[0.225, 0.0, 0.0], [0.17, 0.0, 0.0], [0.17, 0.0, 0.0]])
    z = ctx.scaling.to_z(q)
    args = (np.zeros(ctx.slot_size), scene.planner.clearance,
            dedicated_params(scene, key.slots), goal_params(scene))
    for final, holds in ((False, inner_holds), (True, True)):
        rows, bounds = config_function(ctx, final=final)
        g = np.asarray(rows(z, np.zeros(ctx.nx), *args, 1.0)).ravel()
        lb = np.asarray(bounds(*args[1:])[0]).ravel()
        wrap_rows = lb == WRAP_TOUCH
        assert wrap_rows.sum() == 2 * m  # the samples of sections 2 and 3
        assert bool(np.all(g[wrap_rows] >= lb[wrap_rows])) is holds


@pytest.mark.parametrize("final", [True, False])
@pytest.mark.parametrize("touch, holds", [(5e-4, True), (5e-3, False)])
def test_the_wrapping_samples_keep_the_touch_parameter_off_the_object(
        final: bool, touch: float, holds: bool) -> None:
    """The tip section's surface 3 mm off the pole (and its sample margin more for the
    inner rows, which take the margin off): the lower bound of the final rows, and of the
    inner rows (waypoints and midpoints) too, is the goal's ``touch`` parameter (WRAP_TOUCH
    unless a retry raises it, where a section entered the object at the goal or between
    two waypoints), so 0.5 mm holds and 5 mm does not."""
    from planner.nlp.params import dedicated_params
    from planner.nlp.trajectory import config_function

    probe = _pole_beside_the_tip(0.0)
    m = points_per_section(probe.robot, probe.goal)
    margin = 0.0 if final else float(sample_margins(probe.robot, m)[2])
    scene = _pole_beside_the_tip(margin + 0.003)
    key = problem_key(scene, 12)
    ctx = Context(scene, key)
    q = np.array([[0.225, 0.0, 0.0], [0.17, 0.0, 0.0], [0.17, 0.0, 0.0]])
    args = (np.zeros(ctx.slot_size), scene.planner.clearance,
            dedicated_params(scene, key.slots), goal_params(scene, touch=touch))
    rows, bounds = config_function(ctx, final=final)
    g = np.asarray(rows(ctx.scaling.to_z(q), np.zeros(ctx.nx), *args, 1.0)).ravel()
    lb = np.asarray(bounds(*args[1:])[0]).ravel()
    wrap_rows = lb == touch
    assert wrap_rows.sum() == 2 * m  # the samples of sections 2 and 3
    tip_rows = np.flatnonzero(wrap_rows)[m:]  # section 3's, beside the pole
    assert bool(np.all(g[tip_rows] >= lb[tip_rows])) is holds


def _winding_by_hand(points: np.ndarray, point: np.ndarray, direction: np.ndarray) -> float:
    """The winding [rad] of ``points`` ``(M, 3)`` about the axis, summed from the turn
    between consecutive points' projections: the signed angle about the unit axis ``a``
    from ``r_j`` to ``r_{j+1}`` is ``atan2(a . (r_j x r_{j+1}), r_j . r_{j+1})``."""
    a = np.asarray(direction, float) / np.linalg.norm(direction)
    rel = points - point
    r = rel - np.outer(rel @ a, a)
    return float(sum(math.atan2(a @ np.cross(r[j], r[j + 1]), r[j] @ r[j + 1])
                     for j in range(len(r) - 1)))


def test_wraps_about_other_axes_share_one_solver_and_wind_about_their_own() -> None:
    """wrap-pole and the same scene with its pole moved and turned: one key, one built
    IK and trajectory NLP (the axis is a parameter), and the winding row of the shared
    NLP under each scene's parameters is that scene's winding, measured independently
    about its own axis (:func:`_winding_by_hand`)."""
    import yaml

    from planner.nlp.params import WRAP_EXTRA, dedicated_params
    from planner.nlp.trajectory import config_function

    doc = yaml.safe_load((SCENES / "wrap-pole.yaml").read_text())
    here = scene_from_dict(doc)
    doc["obstacles"][0].update({"position": [0.09, 0.03, 0.2], "rpy": [80, 0, 15]})
    there = scene_from_dict(doc)
    assert not np.allclose(here.goal.axis_direction, there.goal.axis_direction)
    assert problem_key(here, 12) == problem_key(there, 12)
    ws = PlannerWorkspace()
    assert ws.ik(here) is ws.ik(there)
    built = ws.trajectory(here, 12)
    assert ws.trajectory(there, 12) is built
    ctx = built.context
    rows, _ = config_function(ctx, final=True)
    q = np.array([[0.2, 3.0, 1.0], [0.17, -6.0, 8.0], [0.15, 10.0, -4.0]])
    points = np.asarray(here.robot.backbone(q, ctx.m)[0])
    ordered = np.concatenate([points[k - 1] for k in here.goal.sections])
    wants = []
    for scene in (here, there):
        g = np.asarray(rows(ctx.scaling.to_z(q), np.zeros(ctx.nx), np.zeros(ctx.slot_size),
                            scene.planner.clearance, dedicated_params(scene, built.key.slots),
                            goal_params(scene), 1.0)).ravel()
        want = _winding_by_hand(ordered, scene.goal.axis_point, scene.goal.axis_direction)
        assert g[-1] == pytest.approx(want - (scene.goal.angle + WRAP_EXTRA), abs=1e-9)
        wants.append(want)
    assert abs(wants[0] - wants[1]) > 0.1  # the axes wind the arm differently
