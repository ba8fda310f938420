"""The ``tentacle`` command (planner/cli/main.py, planner/__main__.py)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from cli_helpers import run_cli as run
from plan_scenes import EXAMPLES, REPO, SCENES, one_section_yaml

from planner.cli import main as cli
from planner.scene.model import load_scene
from planner.scene.schema import scene_schema

VALID = one_section_yaml("[0.1, 0, 0.2]", obstacles=(
    "{name: ball, kind: sphere, radius: 0.04, position: [0.2, 0, 0.2]}",))


def test_check_every_example_scene():
    code, out, err = run("check", *map(str, EXAMPLES))
    assert (code, err) == (0, "")
    lines = out.splitlines()
    assert len(lines) == len(EXAMPLES)
    for path, line in zip(EXAMPLES, lines, strict=True):
        scene = load_scene(path)
        assert line == f"{path}: ok: {cli.scene_summary(scene)}"
        assert f"{scene.robot.n_sections} sections" in line
        assert line.endswith(f"goal {scene.goal.kind}")


def test_summary_line():
    scene = load_scene(SCENES / "reach-through-gap.yaml")
    assert cli.scene_summary(scene) == (
        "reach-through-gap: 2 sections, 6 obstacles (2 box, 1 sphere, 1 cylinder, 1 capsule, "
        "1 mesh), goal reach")


def test_check_in_a_real_process():
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    done = subprocess.run(
        [sys.executable, "-m", "planner", "check", *map(str, EXAMPLES)],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    assert len(done.stdout.splitlines()) == len(EXAMPLES)
    assert "wrap-pole: 3 sections" in done.stdout


def test_invalid_scene_in_a_real_process(tmp_path):
    (tmp_path / "bad.yaml").write_text(VALID.replace("min: 0.10", "min: 0.40"))
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    done = subprocess.run([sys.executable, "-m", "planner", "check", "bad.yaml"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 3
    assert done.stdout == ""
    assert done.stderr == ("bad.yaml:4: robot.sections[0].length.max: must be greater than "
                           "length.min (0.4)\n")


def test_valid_and_invalid_together(tmp_path):
    good = tmp_path / "good.yaml"
    good.write_text(VALID)
    bad = tmp_path / "bad.yaml"
    bad.write_text(VALID.replace("radius: 0.04", "radius: -1"))
    code, out, err = run("check", str(good), str(bad), str(tmp_path / "missing.yaml"))
    assert code == 3
    assert out == f"{good}: ok: good: 1 section, 1 obstacle (1 sphere), goal reach\n"
    assert err.splitlines() == [
        f"{bad}:10: obstacles[0].radius: must be > 0, got -1.0",
        f"{tmp_path / 'missing.yaml'}: cannot read scene file: No such file or directory",
    ]
    code, out, err = run("check", "--quiet", str(good))
    assert (code, out, err) == (0, "", "")


@pytest.mark.parametrize("text", [
    "version: 1\nrobot: [\n",
    "version: 1\nrobot: !!python/object/new:os.system [echo hacked]\n",
    "\x00\x01binary",
    "",
])
def test_bad_input_never_prints_a_traceback(text, tmp_path):
    path = tmp_path / "odd.yaml"
    path.write_text(text)
    code, out, err = run("check", str(path))
    assert code == 3 and out == ""
    assert err.startswith(f"{path}:") and "Traceback" not in err
    assert len(err.splitlines()) == 1


def test_directory_as_scene(tmp_path):
    code, _, err = run("check", str(tmp_path))
    assert code == 3
    assert err == f"{tmp_path}: cannot read scene file: Is a directory\n"


@pytest.mark.parametrize("argv", [
    [], ["check"], ["nope"], ["check", "--bogus", "x.yaml"], ["schema", "extra"], ["-v"],
])
def test_usage_errors_exit_2(argv, capsys):
    assert cli.main(argv) == 2
    assert "usage: tentacle" in capsys.readouterr().err


def test_help_and_version_exit_0(capsys):
    assert cli.main(["--help"]) == 0
    text = capsys.readouterr().out
    assert "check" in text and "schema" in text and "3 invalid input" in text
    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("tentacle ")


def test_schema_command():
    code, out, err = run("schema")
    assert (code, err) == (0, "")
    assert json.loads(out) == scene_schema()


def test_internal_error_exits_4_without_traceback(monkeypatch):
    def broken(path):
        raise RuntimeError("boom")

    monkeypatch.setattr(cli, "load_scene", broken)
    code, out, err = run("check", "x.yaml")
    assert code == 4 and out == ""
    assert err == ("tentacle: internal error: RuntimeError: boom (please report it; --debug "
                   "shows the traceback)\n")
    code, _, err = run("--debug", "check", "x.yaml")
    assert code == 4 and "Traceback" in err and "RuntimeError: boom" in err


def test_interrupt_exits_130(monkeypatch):
    def interrupted(path):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "load_scene", interrupted)
    code, _, err = run("check", "x.yaml")
    assert (code, err) == (130, "tentacle: interrupted\n")


def test_warnings_go_to_stderr(tmp_path):
    path = tmp_path / "far.yaml"
    path.write_text(VALID.replace("position: [0.1, 0, 0.2]}", "position: [2, 0, 0]}"))
    code, out, err = run("check", str(path))
    assert code == 0 and out.startswith(f"{path}: ok: far:")
    assert err == (f"WARNING: {path}: the goal is 2.000 m from the base, beyond the arm's "
                   "longest reach (0.300 m)\n")
    code, _, err = run("-v", "check", str(path))
    assert "INFO: loaded scene 'far'" in err


#: Modules that none of ``check`` (of primitives), ``schema`` and ``--help`` may import.
SOLVER_STACK = ("casadi", "ompl", "fcl", "trimesh", "scipy", "matplotlib")


@pytest.mark.parametrize("argv", [["check", "scenes/octarm.yaml"], ["schema"], ["--help"]],
                         ids=["check", "schema", "help"])
def test_quick_commands_load_no_solver_stack(argv: list[str]) -> None:
    """``tentacle check`` of a scene of primitives, ``tentacle schema`` and ``tentacle
    --help`` (with the whole parser built) import neither CasADi, OMPL, FCL, trimesh, SciPy
    nor matplotlib: the parser reads its defaults from light modules, the facades
    (``planner``, ``kinematics``) load their names on first use, and the kinematics import
    CasADi only for symbolic work."""
    code = ("import io, sys, planner.cli.main as m\n"
            "try:\n"
            f"    code = m.main({argv!r}, out=io.StringIO(), err=io.StringIO())\n"
            "except SystemExit as exc:\n"
            "    code = exc.code\n"
            f"heavy = set({SOLVER_STACK!r}) & set(sys.modules)\n"
            "print(code, sorted(heavy))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=REPO, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "0 []"
