"""Per-structure compiled Functions (:mod:`planner.nlp.structure`): named by what they are
built from, loaded only when intact, compiled in the background one at a time."""

from __future__ import annotations

import dataclasses
import os
import time

import numpy as np
from plan_scenes import one_section

from planner import scene_from_dict
from planner.nlp import PlannerWorkspace, SolverOptions, parameters, slot_configs, trajectory
from planner.nlp.keys import problem_key
from planner.nlp.options import CostWeights
from planner.nlp.structure import (
    TrajectoryFunctions,
    failure_record,
    hold_lock,
    load_structure,
    structure_digest,
)


def _scene(length: float = 0.19):
    doc = one_section([0.12, 0.0, 0.3], obstacles=[
        {"name": "ball", "kind": "sphere", "radius": 0.03, "position": [0.1, 0.05, 0.25]},
        {"name": "slab", "kind": "box", "size": [0.05, 0.05, 0.02],
         "position": [-0.1, 0.0, 0.2]},
        {"name": "post", "kind": "cylinder", "radius": 0.01, "length": 0.1,
         "position": [0.0, -0.12, 0.1]}])
    sec = doc["robot"]["sections"][0]
    doc["robot"]["sections"].append({**sec, "actuation": {**sec["actuation"], "angle": 60}})
    doc["start"].append({"length": length})
    doc["planner"] = {"waypoints": 4}
    return scene_from_dict(doc)


def test_the_digest_names_what_the_functions_are_built_from():
    scene = _scene()
    options = SolverOptions(obstacle_slots=1)
    key = problem_key(scene, 4, 1)
    weights = CostWeights()
    base = structure_digest("trajectory", key, options, weights)
    # where the compiled files live, whether to compile, the settings the solvers take
    # when loaded and the slot counts (the key holds the one used) do not change the
    # Functions
    for same in (dataclasses.replace(options, cache_dir="/elsewhere"),
                 dataclasses.replace(options, compile_derivatives=True),
                 dataclasses.replace(options, background_compile=False),
                 dataclasses.replace(options, load_compiled=False),
                 dataclasses.replace(options, tol=1e-4, max_iter=50, mu_strategy="monotone"),
                 dataclasses.replace(options, mumps_permuting_scaling=7),
                 dataclasses.replace(options, gauss_newton_tol=1e-3, gauss_newton_iter=9),
                 dataclasses.replace(options, obstacle_slots=8, ik_slots=2)):
        assert structure_digest("trajectory", key, same, weights) == base
    # the structure, the weights and the options the Functions are built from do
    assert structure_digest("trajectory", problem_key(scene, 5, 1), options, weights) != base
    assert structure_digest("trajectory", problem_key(scene, 4, 2), options, weights) != base
    assert structure_digest("trajectory", key, options,
                            CostWeights(smooth=0.7)) != base
    for other in (dataclasses.replace(options, assembled_derivatives=False),
                  dataclasses.replace(options, hessian_approximation="limited-memory"),
                  dataclasses.replace(options, gauss_newton_ik=False)):
        assert structure_digest("trajectory", key, other, weights) != base
    assert structure_digest("ik", key, options, weights) != base


def test_the_digested_sources_cover_every_module_the_builders_import():
    """A module the builders import (directly or through others) is in the digest; one
    that only drives built solvers (the IK's search) is not, so editing it keeps the
    compiled structures. The one exception the builders import is the iteration callback
    (:mod:`planner.nlp.deadline`): they hand it to IPOPT, but no compiled library holds
    its code, and it imports no formula of its own (only digested modules)."""
    from pathlib import Path

    import grimp

    from planner.nlp.structure import _SOURCES

    root = Path(__file__).resolve().parents[3]
    digested = {p.resolve() for pattern in _SOURCES for p in root.glob(pattern)}
    graph = grimp.build_graph("planner", "kinematics")
    builders = {"planner.nlp.trajectory", "planner.nlp.ik_problem"}
    needed = set(builders)
    for module in builders:
        needed |= graph.find_upstream_modules(module)
    runtime_only = {"planner.nlp.deadline"}

    def path_of(module: str) -> Path:
        path = root / Path(*module.split("."))
        return (path / "__init__.py" if path.is_dir() else path.with_suffix(".py")).resolve()

    for module in needed - runtime_only:
        assert path_of(module) in digested, module
    for module in runtime_only:
        assert module in needed and path_of(module) not in digested
        assert all(path_of(m) in digested for m in graph.find_upstream_modules(module)), module
    assert (root / "planner/nlp/ik.py").resolve() not in digested
    assert (root / "planner/nlp/ik_starts.py").resolve() not in digested


def _values(built, scene, K):
    """The NLP's cost gradient, constraint Jacobian and Lagrangian Hessian at fixed random
    points (the same points for every call)."""
    path = np.array(scene.start, float)[None] + np.linspace(0, 1, K)[:, None, None] * [
        0.02, 3.0, -2.0]
    p = parameters(scene, built, built.context.assign_slots(scene, slot_configs(path)),
                   step=0.4, margin_scale=0.7)
    rng = np.random.default_rng(5)
    solver = built.solver
    fns = [solver.get_function(n) for n in ("nlp_grad_f", "nlp_jac_g", "nlp_hess_l")]
    out = []
    for _ in range(2):
        x = rng.uniform(built.lbx.clip(-1, 1), built.ubx.clip(-1, 1))
        lam_g = rng.normal(size=built.n_constraints)
        out += [np.array(v.full()) for v in fns[0](x, p)]
        out += [np.array(v.full()) for v in fns[1](x, p)]
        out.append(np.array(fns[2](x, p, 1.3, lam_g).full()))
    return out


def test_a_background_compile_is_loaded_by_later_builds_with_the_same_values(tmp_path,
                                                                            monkeypatch):
    """The first build starts one detached compile and uses the virtual machine; once it
    has finished, a build in a new workspace loads the compiled Functions (no SX is
    built) and its derivatives equal the virtual machine's."""
    scene = _scene()
    K = scene.planner.waypoints
    options = SolverOptions(obstacle_slots=1, background_compile=True,
                            cache_dir=str(tmp_path))
    first = PlannerWorkspace(options).trajectory(scene, K)
    digest = structure_digest("trajectory", problem_key(scene, K, 1), options,
                              CostWeights())
    deadline = time.monotonic() + 600
    while load_structure(tmp_path, digest) is None:
        assert not failure_record(tmp_path, digest).exists(), \
            failure_record(tmp_path, digest).read_text()
        assert time.monotonic() < deadline, "the background compile did not finish"
        time.sleep(1.0)
    loaded = load_structure(tmp_path, digest)
    assert isinstance(loaded, TrajectoryFunctions)
    assert all(f.is_a("External") for f in loaded.named().values())
    def no_build(*args, **kwargs):
        raise AssertionError("built the SX Functions although they are compiled")

    monkeypatch.setattr(trajectory, "trajectory_functions", no_build)
    second = PlannerWorkspace(options).trajectory(scene, K)
    for a, b in zip(_values(second, scene, K), _values(first, scene, K), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(b).max()))
    # a scene with other obstacle positions and start, same structure: loaded too
    PlannerWorkspace(options).trajectory(_scene(0.17), K)
    # a damaged library is never loaded (written as a new file: this process maps the
    # old one)
    lib = next(tmp_path.glob(f"{digest}-hess_inner.so"))
    data = bytearray(lib.read_bytes())
    data[len(data) // 2] ^= 0xFF
    damaged = tmp_path / "damaged"
    damaged.write_bytes(bytes(data))
    os.replace(damaged, lib)
    assert load_structure(tmp_path, digest) is None


def test_one_background_compile_at_a_time_and_none_after_a_failure(tmp_path):
    scene = _scene()
    K = scene.planner.waypoints
    options = SolverOptions(obstacle_slots=1, background_compile=True,
                            cache_dir=str(tmp_path))
    digest = structure_digest("trajectory", problem_key(scene, K, 1), options,
                              CostWeights())
    held = hold_lock(tmp_path)
    assert held is not None
    try:
        assert hold_lock(tmp_path) is None  # the lock is exclusive
        PlannerWorkspace(options).trajectory(scene, K)  # another compile is running
        assert not list(tmp_path.glob("*.job"))
    finally:
        held.close()
    failure_record(tmp_path, digest).write_text("CompileError: no compiler\n")
    PlannerWorkspace(options).trajectory(scene, K)
    assert not list(tmp_path.glob("*.job"))
    lock = hold_lock(tmp_path)
    assert lock is not None  # nobody started
    lock.close()


def test_without_compiling_nothing_is_written(tmp_path):
    """With none of the three options set, the cache is never read nor written."""
    scene = _scene()
    options = SolverOptions(obstacle_slots=1, background_compile=False, load_compiled=False,
                            compile_derivatives=False, cache_dir=str(tmp_path / "c"))
    PlannerWorkspace(options).trajectory(scene, scene.planner.waypoints)
    assert not (tmp_path / "c").exists()
