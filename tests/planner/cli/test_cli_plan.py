"""``tentacle plan`` (planner/cli/main.py) against a fake planner, and once end to end."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import types
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from kinematics.statics import effort_layout
from planner.cli import main as cli
from planner.options import PlanOptions
from planner.result import PlanResult, PlanStatus
from planner.scene.model import Scene

REPO = Path(__file__).resolve().parents[3]

SCENE = """\
version: 1
name: one-section
robot:
  sections:
    - length: {min: 0.10, max: 0.30}
      diameter: 0.04
      actuation: {kind: cables, count: 3, offset: 0.015, speed: 0.01, tension: {min: 0, max: 60}}
      stiffness: {bending: 0.05, axial: 200.0, rest_length: 0.2}
start:
  - {length: 0.20}
goal: {kind: reach, position: [0.05, 0, 0.19]}
"""


def fake_result(scene: Scene, status: PlanStatus = PlanStatus.SOLVED,
                seed: str = "ompl:RRTConnect:3") -> PlanResult:
    """Three waypoints from the start, bending in x; arrays from the scene's robot."""
    robot = scene.robot
    start = np.array(scene.start)
    path = np.stack([start + np.array([0.0, kx, 0.0]) for kx in (0.0, 1.5, 3.0)])
    T = robot.tip_transform(path)
    names = effort_layout(robot).names
    return PlanResult(status=status, path=path, tip_positions=T[:, :3, 3],
                      actuator_lengths=robot.actuator_lengths(path),
                      efforts=np.full((3, len(names)), 2.5), effort_names=names,
                      min_clearance=0.0123, min_tension=0.75, seed=seed,
                      timings={"total": 1.5})


class FakePlanner:
    """Stands in for ``planner.pipeline.plan``: records its calls, makes noise on stdout at the
    file-descriptor level and through Python, returns :func:`fake_result`."""

    def __init__(self, status: PlanStatus = PlanStatus.SOLVED, raises: BaseException | None = None):
        self.status, self.raises, self.calls = status, raises, []
        self.planners: list[str] = []
        self.workspaces: list[Any] = []
        # (use_ompl, use_leader, use_pushed, use_arc, use_curl)
        self.guesses: list[tuple[bool, ...]] = []

    def __call__(self, scene: Scene, options: PlanOptions | None = None, *,
                 workspace: Any = None, **overrides: Any) -> PlanResult:
        o = (options or PlanOptions()).replace(**overrides)
        self.calls.append({"seed": o.seed, "time_limit": o.time_limit,
                           "keep_best": o.keep_best})
        self.planners.append(o.ompl_planner)
        self.guesses.append((o.use_ompl, o.use_leader, o.use_pushed, o.use_arc, o.use_curl))
        self.workspaces.append(workspace)
        os.write(1, b"IPOPT-like noise written to file descriptor 1\n")
        print("python noise on sys.stdout")
        if self.raises is not None:
            raise self.raises
        return fake_result(scene, self.status)


@pytest.fixture
def scene_file(tmp_path: Path) -> Path:
    path = tmp_path / "one.yaml"
    path.write_text(SCENE)
    return path


def install(monkeypatch: pytest.MonkeyPatch, planner: Any) -> Any:
    """Make ``from planner.pipeline import plan`` return ``planner`` (and
    ``solver_options`` the real one)."""
    from planner.pipeline import solver_options

    module = types.ModuleType("planner.pipeline")
    module.plan = planner  # type: ignore[attr-defined]
    module.solver_options = solver_options  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "planner.pipeline", module)
    return planner


def run(capfd: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    """``tentacle ARGV`` in this process with the real stdout/stderr (fd-captured)."""
    code = cli.main(list(argv))
    captured = capfd.readouterr()
    return code, captured.out, captured.err


def test_json_is_the_only_thing_on_stdout_even_when_the_planner_prints(
        monkeypatch, capfd, scene_file):
    fake = install(monkeypatch, FakePlanner())
    code, out, err = run(capfd, "plan", str(scene_file), "--json", "--seed", "7",
                         "--time-limit", "2.5")
    assert code == 0, err
    doc = json.loads(out)  # the whole of stdout is one JSON document
    assert doc["status"] == "solved" and doc["success"] is True
    assert doc["seed"] == "ompl:RRTConnect:3"
    assert doc["scene"]["name"] == "one-section"
    assert doc["waypoints"] == 3 and len(doc["times"]) == 3
    assert "IPOPT-like noise" in err and "python noise" in err  # sent to stderr instead
    assert fake.calls == [{"seed": 7, "time_limit": 2.5, "keep_best": False}]
    os.write(1, b"after\n")  # descriptor 1 is stdout again
    assert capfd.readouterr().out == "after\n"


def test_summary_goes_to_stderr(monkeypatch, capfd, scene_file):
    fake = install(monkeypatch, FakePlanner())
    code, out, err = run(capfd, "plan", str(scene_file))
    assert (code, out) == (0, "")
    assert fake.calls == [{"seed": None, "time_limit": None, "keep_best": False}]
    assert "one-section: solved" in err
    for text in ("time            1.50 s", "3 waypoints", "min clearance   0.0123 m",
                 "min tension     0.75 N", "seed            ompl:RRTConnect:3"):
        assert text in err, text


def test_keep_best_is_passed_on(monkeypatch, capfd, scene_file):
    fake = install(monkeypatch, FakePlanner())
    code, _, err = run(capfd, "plan", str(scene_file), "--keep-best", "-q")
    assert code == 0, err
    assert fake.calls == [{"seed": None, "time_limit": None, "keep_best": True}]
    assert fake.planners == ["RRTConnect"]


@pytest.mark.parametrize(("flags", "guesses"), [
    ((), (True,) * 5), (("--no-ompl",), (False, True, True, True, True)),
    (("--no-leader",), (True, False, True, True, True)),
    (("--no-pushed",), (True, True, False, True, True)),
    (("--no-arc",), (True, True, True, False, True)),
    (("--no-curl",), (True, True, True, True, False)),
    (("--no-ompl", "--no-leader", "--no-pushed", "--no-arc", "--no-curl"), (False,) * 5)])
def test_the_guess_switches_are_passed_on(monkeypatch, capfd, scene_file, flags, guesses):
    fake = install(monkeypatch, FakePlanner())
    code, _, err = run(capfd, "plan", str(scene_file), *flags, "-q")
    assert code == 0, err
    assert fake.guesses == [guesses]


def test_the_ompl_planner_is_passed_on(monkeypatch, capfd, scene_file):
    fake = install(monkeypatch, FakePlanner())
    code, _, err = run(capfd, "plan", str(scene_file), "--ompl-planner", "BITstar", "-q")
    assert code == 0, err
    assert fake.planners == ["BITstar"]


def test_compile_asks_for_compiled_derivatives(monkeypatch, capfd, scene_file):
    fake = install(monkeypatch, FakePlanner())
    assert run(capfd, "plan", str(scene_file), "-q")[0] == 0
    assert run(capfd, "plan", str(scene_file), "--compile", "-q")[0] == 0
    assert [w.options.compile_derivatives for w in fake.workspaces] == [False, True]


def test_the_summary_says_how_long_a_compile_before_the_limit_took(scene_file):
    from planner.scene.model import load_scene

    scene = load_scene(scene_file)
    result = fake_result(scene)
    assert not any("compile" in line for line in cli.plan_summary(scene, result, 1.5))
    compiled = dataclasses.replace(result, timings={"total": 1.5, "compile": 61.25})
    lines = cli.plan_summary(scene, compiled, 1.5)
    assert "  compile         61.25 s, before the time limit began" in lines
    assert "  time            1.50 s" in lines


def test_slots_set_the_obstacle_slots_of_the_workspace(monkeypatch, capfd, scene_file):
    fake = install(monkeypatch, FakePlanner())
    assert run(capfd, "plan", str(scene_file), "-q")[0] == 0
    assert run(capfd, "plan", str(scene_file), "--slots", "6", "-q")[0] == 0
    assert [w.options.obstacle_slots for w in fake.workspaces] == [3, 6]


def test_a_missing_compiler_exits_4_with_the_reason(monkeypatch, capfd, scene_file):
    from planner.nlp.compiled import CompileError

    install(monkeypatch, FakePlanner(raises=CompileError("C compiler 'gcc' not found on PATH")))
    code, out, err = run(capfd, "plan", str(scene_file), "--compile")
    assert (code, out) == (cli.EXIT_INTERNAL, "")
    assert "--compile: C compiler 'gcc' not found on PATH" in err and "Traceback" not in err


def test_quiet_prints_no_summary(monkeypatch, capfd, scene_file):
    install(monkeypatch, FakePlanner())
    code, out, err = run(capfd, "plan", str(scene_file), "-q")
    assert (code, out) == (0, "")
    assert "one-section" not in err


def test_no_plan_found_exits_1(monkeypatch, capfd, scene_file):
    install(monkeypatch, FakePlanner(PlanStatus.SOLVER_FAILED))
    code, out, err = run(capfd, "plan", str(scene_file), "--json")
    assert code == cli.EXIT_NO_PLAN == 1
    doc = json.loads(out)
    assert (doc["status"], doc["success"]) == ("solver_failed", False)
    code, out, err = run(capfd, "plan", str(scene_file))
    assert code == 1 and "solver_failed: the optimiser found no feasible path" in err


@pytest.mark.parametrize("argv", [
    ["plan"],
    ["plan", "SCENE", "--seed", "-1"],
    ["plan", "SCENE", "--seed", "one"],
    ["plan", "SCENE", "--time-limit", "0"],
    ["plan", "SCENE", "--time-limit", "nan"],
    ["plan", "SCENE", "--slots", "-1"],
    ["plan", "SCENE", "--slots", "two"],
    ["plan", "SCENE", "--no-such-option"],
    ["plan", "SCENE", "--ompl-planner", "NoSuchPlanner"],
    ["plan", "SCENE", "--ompl-planner", "PRM"],
])
def test_bad_arguments_exit_2(monkeypatch, capfd, scene_file, argv):
    fake = install(monkeypatch, FakePlanner())
    code, _, err = run(capfd, *[str(scene_file) if a == "SCENE" else a for a in argv])
    assert code == cli.EXIT_USAGE == 2
    assert "usage:" in err and "Traceback" not in err
    assert fake.calls == []


@pytest.mark.parametrize("text", [None, "version: 1\nrobot: {}\n", "version: [1\n"])
def test_an_invalid_scene_exits_3_without_a_traceback(monkeypatch, capfd, tmp_path, text):
    fake = install(monkeypatch, FakePlanner())
    path = tmp_path / "bad.yaml"
    if text is not None:
        path.write_text(text)
    code, out, err = run(capfd, "plan", str(path), "--json")
    assert (code, out) == (cli.EXIT_INVALID_INPUT, "")
    assert err.startswith(str(path)) and "Traceback" not in err
    assert fake.calls == []


@pytest.mark.parametrize("name", ["plan.txt", "plan", "no-such-folder/plan.json"])
def test_a_bad_output_path_exits_3_before_planning(monkeypatch, capfd, scene_file, tmp_path,
                                                   name):
    fake = install(monkeypatch, FakePlanner())
    target = tmp_path / name
    code, out, err = run(capfd, "plan", str(scene_file), "-o", str(target))
    assert (code, out) == (3, "")
    assert f"tentacle plan: -o {target}" in err and "Traceback" not in err
    expected = "does not exist" if "/" in name else "unknown output format"
    assert expected in err and (".json, .csv, .npz" in err or "/" in name)
    assert fake.calls == [] and not target.exists()


@pytest.mark.parametrize("ext", [".json", ".csv", ".npz"])
def test_output_file_is_written(monkeypatch, capfd, scene_file, tmp_path, ext):
    install(monkeypatch, FakePlanner())
    target = tmp_path / f"plan{ext}"
    code, out, err = run(capfd, "plan", str(scene_file), "-o", str(target), "--json")
    assert code == 0, err
    assert json.loads(out)["output"] == str(target)
    assert target.stat().st_size > 0


def test_interrupt_exits_130_and_restores_stdout(monkeypatch, capfd, scene_file):
    install(monkeypatch, FakePlanner(raises=KeyboardInterrupt()))
    code, out, err = run(capfd, "plan", str(scene_file), "--json")
    assert (code, out) == (cli.EXIT_INTERRUPTED, "")
    assert "interrupted" in err
    os.write(1, b"after\n")
    assert capfd.readouterr().out == "after\n"


def test_a_planner_bug_exits_4_without_a_traceback(monkeypatch, capfd, scene_file):
    install(monkeypatch, FakePlanner(raises=RuntimeError("boom")))
    code, out, err = run(capfd, "plan", str(scene_file), "--json")
    assert (code, out) == (cli.EXIT_INTERNAL, "")
    assert "internal error: RuntimeError: boom" in err and "Traceback" not in err


C_NOISE = """
import ctypes, sys, types
sys.path.insert(0, {tests!r})
from test_cli_plan import FakePlanner
libc = ctypes.CDLL(None)
c_stdout = ctypes.c_void_p.in_dll(libc, "stdout")
libc.setvbuf(c_stdout, None, 0, 65536)  # _IOFBF: fully buffered, flushed only on demand
class Noisy(FakePlanner):
    def __call__(self, scene, *args, **kw):
        libc.printf(b"C stdio noise, buffered on a pipe\\n")  # as IPOPT does
        return super().__call__(scene, *args, **kw)
from planner.pipeline import solver_options
module = types.ModuleType("planner.pipeline")
module.plan = Noisy()
module.solver_options = solver_options
sys.modules["planner.pipeline"] = module
from planner.cli.main import main
raise SystemExit(main(["plan", {scene!r}, "--json"]))
"""


def test_c_level_stdout_of_the_planner_never_reaches_stdout(scene_file):
    """In a child process whose stdout is a pipe (fully buffered C stdio)."""
    code = C_NOISE.format(tests=str(Path(__file__).parent), scene=str(scene_file))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["status"] == "solved"
    assert "C stdio noise" in proc.stderr and "IPOPT-like noise" in proc.stderr


def test_end_to_end_octarm_with_the_real_planner(tmp_path):
    """The real planner (planner/plan.py) through the installed command's module."""
    target = tmp_path / "octarm.npz"
    proc = subprocess.run(
        [sys.executable, "-m", "planner", "plan", str(REPO / "scenes" / "octarm.yaml"),
         "--json", "-o", str(target)],
        capture_output=True, text=True, timeout=600, cwd=REPO)
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.stdout, (proc.returncode, proc.stderr[-2000:])
    doc = json.loads(proc.stdout)  # stdout is exactly one JSON document
    assert proc.returncode == 0, (doc["status"], doc["message"], proc.stderr[-2000:])
    assert doc["success"] and doc["scene"]["name"] == "octarm"
    times = np.array(doc["times"])
    assert times[0] == 0 and np.all(np.diff(times) >= 0) and times[-1] > 0
    with np.load(target) as z:
        np.testing.assert_allclose(z["times"], times)
        assert z["path"].shape == (doc["waypoints"], 3, 3)
