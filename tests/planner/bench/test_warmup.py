"""``tentacle bench --warmup`` compiles the structures problems share, and only those."""

from __future__ import annotations

import yaml
from plan_scenes import one_section

from planner.bench.warmup import warm_shared
from planner.nlp import SolverOptions
from planner.nlp.compiled import cache_dir
from planner.nlp.keys import problem_key
from planner.nlp.options import CostWeights
from planner.nlp.structure import read_manifest, structure_digest
from planner.scene.model import load_scene


def _write(path, ball_x: float, waypoints: int):
    doc = one_section([0.012, 0.006, 0.138], obstacles=[
        {"name": "ball", "kind": "sphere", "radius": 0.02, "position": [ball_x, 0.05, 0.12]},
        {"name": "slab", "kind": "box", "size": [0.05, 0.05, 0.02],
         "position": [-0.05, -0.05, 0.1]}])
    doc["planner"] = {"waypoints": waypoints}
    path.write_text(yaml.safe_dump(doc))
    return path


def test_shared_structures_are_compiled_and_single_ones_left(tmp_path, monkeypatch):
    monkeypatch.setenv("TENTACLE_CACHE", str(tmp_path / "cache"))
    shared = [_write(tmp_path / f"s{i}.yaml", 0.1 + 0.01 * i, 4) for i in range(2)]
    single = _write(tmp_path / "one.yaml", 0.1, 5)
    done = warm_shared([*shared, single])
    assert (done.structures, done.scenes) == (1, 1)
    options = SolverOptions(compile_derivatives=True)

    def digest(path, kind="trajectory", waypoints=None):
        scene = load_scene(path)
        k = waypoints or scene.planner.waypoints
        slots = options.ik_slots if kind == "ik" else options.obstacle_slots
        return structure_digest(kind, problem_key(scene, k, slots), options, CostWeights())

    assert digest(shared[0]) == digest(shared[1]) != digest(single)
    assert read_manifest(cache_dir(), digest(shared[0])) is not None
    assert read_manifest(cache_dir(), digest(shared[0], "ik", 1)) is not None
    assert read_manifest(cache_dir(), digest(single)) is None
