"""The assembled derivatives of the trajectory NLP equal CasADi's own."""

from __future__ import annotations

import numpy as np
import pytest
from plan_scenes import SCENES, one_section

from planner import scene_from_dict
from planner.nlp import PlannerWorkspace, SolverOptions, parameters, slot_configs

MESHES = SCENES / "meshes"


def _two_section_scene(with_mesh: bool) -> dict:
    doc = one_section([0.12, 0.0, 0.3], obstacles=[
        {"name": "ball", "kind": "sphere", "radius": 0.03, "position": [0.1, 0.05, 0.25]},
        {"name": "slab", "kind": "box", "size": [0.05, 0.05, 0.02],
         "position": [-0.1, 0.0, 0.2], "rpy": [10, 20, 30]}])
    sec = doc["robot"]["sections"][0]
    doc["robot"]["sections"].append({**sec, "actuation": {**sec["actuation"], "angle": 60}})
    doc["start"].append({"length": 0.19})
    doc["planner"] = {"waypoints": 5}
    if with_mesh:
        doc["obstacles"].append({"name": "rock", "kind": "mesh", "file": "rock.stl",
                                 "scale": 0.01, "position": [0.2, -0.1, 0.0]})
    return doc


def _params(scene, built, **kw) -> np.ndarray:
    """Parameters with the slots of a path bending away from the start."""
    K = scene.planner.waypoints
    path = np.array(scene.start, float)[None] + np.linspace(0, 1, K)[:, None, None] * [
        0.02, 3.0, -2.0]
    slots = built.context.assign_slots(scene, slot_configs(path))
    return parameters(scene, built, slots, **kw)


@pytest.mark.parametrize(("with_mesh", "compiled"), [(False, False), (True, False),
                                                     (False, True)])
def test_assembled_derivatives_match_casadi(with_mesh, compiled, tmp_path):
    """... and so do they compiled (:mod:`planner.nlp.compiled`)."""
    scene = scene_from_dict(_two_section_scene(with_mesh), base_dir=MESHES)
    K = scene.planner.waypoints
    mine = PlannerWorkspace(SolverOptions(assembled_derivatives=True, obstacle_slots=1,
                                          compile_derivatives=compiled,
                                          cache_dir=str(tmp_path))).trajectory(scene, K)
    assert len(list(tmp_path.glob("*.so"))) == (4 if compiled else 0)
    auto = PlannerWorkspace(SolverOptions(assembled_derivatives=False, obstacle_slots=1)
                            ).trajectory(scene, K)
    assert mine.key.slots == auto.key.slots == 1  # ball and slab share one slot per sample
    h_mine = mine.solver.get_function("nlp_hess_l")
    h_auto = auto.solver.get_function("nlp_hess_l")
    j_mine = mine.solver.get_function("nlp_jac_g")
    j_auto = auto.solver.get_function("nlp_jac_g")
    assert "hess_lag" in str(h_mine) and "hess_lag" not in str(h_auto)  # ours vs CasADi's
    assert str(j_mine).startswith("jac_g:") and str(j_auto).startswith("nlp_jac_g:")
    rng = np.random.default_rng(3)
    p = _params(scene, mine, step=0.4, margin_scale=0.7)
    for _ in range(3):
        x = rng.uniform(mine.lbx.clip(-1, 1), mine.ubx.clip(-1, 1))
        x[:3 * 2 * (K - 1)] = rng.uniform(0.1, 0.9, 3 * 2 * (K - 1)) * np.tile(
            [1.0, 0.6, 0.6], 2 * (K - 1))
        lam_f = rng.uniform(0.5, 2.0)
        lam_g = rng.normal(size=mine.n_constraints)
        A = np.array(h_mine(x, p, lam_f, lam_g).full())
        B = np.array(h_auto(x, p, lam_f, lam_g).full())
        assert A.shape == B.shape
        scale = np.abs(B).max()
        assert scale > 0
        np.testing.assert_allclose(np.triu(A), np.triu(B), atol=1e-9 * scale, rtol=1e-9)
        g_a, J_a = (np.array(v.full()) for v in j_mine(x, p))
        g_b, J_b = (np.array(v.full()) for v in j_auto(x, p))
        np.testing.assert_allclose(g_a, g_b, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(J_a, J_b, atol=1e-9 * np.abs(J_b).max(), rtol=1e-9)


def test_no_statics_and_a_mesh_named_with_a_dash():
    """A robot without stiffness has no effort variables; mesh names need not be C names."""
    doc = _two_section_scene(with_mesh=True)
    for sec in doc["robot"]["sections"]:
        del sec["stiffness"]
    doc["obstacles"][-1]["name"] = "rock-1"
    scene = scene_from_dict(doc, base_dir=MESHES)
    K = scene.planner.waypoints
    mine = PlannerWorkspace(SolverOptions(assembled_derivatives=True, obstacle_slots=1)
                            ).trajectory(scene, K)
    auto = PlannerWorkspace(SolverOptions(assembled_derivatives=False, obstacle_slots=1)
                            ).trajectory(scene, K)
    assert mine.key.slots == 1
    assert mine.nx == 0
    p = _params(scene, mine, step=0.4)
    x = np.tile([0.5, 0.2, -0.1], 2 * (K - 1))
    lam_g = np.random.default_rng(1).normal(size=mine.n_constraints)
    A = np.array(mine.solver.get_function("nlp_hess_l")(x, p, 1.0, lam_g).full())
    B = np.array(auto.solver.get_function("nlp_hess_l")(x, p, 1.0, lam_g).full())
    np.testing.assert_allclose(np.triu(A), np.triu(B), atol=1e-9 * np.abs(B).max())
