"""The Ray backend on a real local cluster (loopback) gives the local backend's results."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

# Ray binds a local head node to the machine's network address unless multi-node clusters
# are disabled, which keeps every process of the cluster on loopback (127.0.0.1). Read when
# ray is imported, so set first. Ray is in the test extra: a missing ray fails here.
os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
import ray

from planner.cli.main import main

SCENE = """\
version: 1
name: small
robot:
  sections:
    - {length: {min: 0.1, max: 0.3}, diameter: 0.03,
       actuation: {kind: cables, count: 3, offset: 0.011, tension: {min: 0, max: 60}},
       stiffness: {bending: 0.02, axial: 3000.0, rest_length: 0.24}}
    - {length: {min: 0.1, max: 0.3}, diameter: 0.025,
       actuation: {kind: cables, count: 3, offset: 0.009, angle: 60, tension: {min: 0, max: 40}},
       stiffness: {bending: 0.01, axial: 2000.0, rest_length: 0.24}}
start:
  - {length: 0.22}
  - {length: 0.22}
obstacles:
  - {name: ball, kind: sphere, radius: 0.04, position: [-0.25, 0.0, 0.25]}
  - {name: post, kind: cylinder, radius: 0.02, length: 0.4, position: [0.0, -0.3, 0.2]}
goal: {kind: reach, position: [0.16, 0.02, 0.3], tolerance: 0.005}
"""


def _suite(tmp_path: Path) -> Path:
    (tmp_path / "small.yaml").write_text(SCENE)
    suite = tmp_path / "suite.yaml"
    suite.write_text("""version: 1
name: ray-check
seed: 11
time_limit: 20
families:
  - name: small
    base: small.yaml
    count: 2
    obstacles: {position: 0.01, size: 0.1}
    goal: {position: 0.02}
""")
    return suite


def _records(out: Path) -> dict[tuple[str, str], dict]:
    recs = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    return {(r["problem"], r["planner"]): r for r in recs}


@pytest.fixture
def cluster(tmp_path):
    """A real local Ray cluster on loopback (head node, raylet, object store and worker
    processes on this machine), this process its driver; shut down afterwards."""
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False,
             object_store_memory=80 * 2**20)
    try:
        yield
    finally:
        ray.shutdown()


def test_ray_backend_matches_the_local_backend(tmp_path, cluster):
    suite = _suite(tmp_path)
    planners = ["pipeline"]
    local, remote = tmp_path / "local", tmp_path / "ray"
    alive = [n for n in ray.nodes() if n["Alive"]]
    assert [n["NodeManagerAddress"] for n in alive] == ["127.0.0.1"]
    assert main(["bench", str(suite), "-o", str(remote), "--planners", *planners,
                 "--backend", "ray", "--jobs", "2"]) == 0
    assert main(["bench", str(suite), "-o", str(local), "--planners", *planners]) == 0
    a, b = _records(local), _records(remote)
    assert sorted(a) == sorted(b) and len(a) == 2
    assert all(r["solved"] for r in a.values())  # real plans, not only failures
    for key, ra in a.items():
        rb = b[key]
        for field in ("status", "solved", "seed", "winning_seed", "iterations", "path",
                      "path_length", "tip_error", "clearance"):
            assert ra[field] == rb[field], (key, field)
