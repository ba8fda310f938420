"""The same scene, options and seed give the same plan in two fresh processes, to the bit."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from planner.bench.certified.families import generate_family

ROOT = Path(__file__).resolve().parents[2]


def _plan(scene: Path, *flags: str) -> dict:
    proc = subprocess.run([sys.executable, "-m", "planner", "plan", str(scene), "--json",
                           "--seed", "5", "--time-limit", "60", *flags],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode in (0, 1), proc.stderr[-2000:]
    return json.loads(proc.stdout)


def test_two_fresh_processes_plan_the_same_path(tmp_path: Path) -> None:
    """A certified detour problem (the straight line blocked), planned by the NLP from the
    straight line (no pushed line, no OMPL) and by the whole pipeline, each in two new
    processes: the same status, winning guess, IPOPT iterations and path, every float
    equal (JSON keeps a float's shortest round-trip digits)."""
    row = generate_family("detour-reach", 1, 11, tmp_path)[0]
    scene = Path(row["file"])
    for flags in (("--no-pushed", "--no-ompl", "--no-leader"), ()):
        a, b = _plan(scene, *flags), _plan(scene, *flags)
        assert a["status"] == b["status"] and a["seed"] == b["seed"]
        assert a["iterations"] == b["iterations"]
        assert a["path"] == b["path"] and len(a["path"]) >= 2
        assert a["success"], a["message"]
        assert a["seed"].startswith("nlp:") and a["iterations"] > 0  # IPOPT ran
