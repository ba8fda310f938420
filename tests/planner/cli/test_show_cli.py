"""``tentacle show`` (planner/cli/show.py): files written, exit codes, messages."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from cli_helpers import run_cli as run
from PIL import Image
from plan_scenes import one_section_yaml, write_scene

from kinematics.statics import effort_layout
from planner.output.trajectory import write_result
from planner.result import PlanResult, PlanStatus
from planner.scene.model import load_scene

SCENE = one_section_yaml("[0.05, 0, 0.19]", name="one-section", obstacles=(
    "{name: block, kind: box, size: [0.05, 0.05, 0.05], position: [-0.1, 0, 0.1]}",))


@pytest.fixture
def scene_file(tmp_path: Path) -> Path:
    return write_scene(tmp_path, SCENE, "one.yaml")


@pytest.fixture
def result_file(tmp_path: Path, scene_file: Path) -> Path:
    scene = load_scene(scene_file)
    robot = scene.robot
    start = np.array(scene.start)
    path = np.stack([start + np.array([0.0, kx, 0.0]) for kx in (0.0, 2.0, 4.0)])
    names = effort_layout(robot).names
    result = PlanResult(status=PlanStatus.SOLVED, path=path,
                        tip_positions=robot.tip_transform(path)[:, :3, 3],
                        actuator_lengths=robot.actuator_lengths(path),
                        efforts=np.ones((3, len(names))), effort_names=names)
    return write_result(tmp_path / "plan.json", result, scene)


def test_png_of_the_start_and_of_a_plan(tmp_path, scene_file, result_file):
    code, out, err = run("show", str(scene_file), "-o", str(tmp_path / "start.png"))
    assert code == 0 and out == "" and "wrote" in err
    code, _, err = run("show", str(scene_file), "--result", str(result_file), "-o",
                       str(tmp_path / "plan.png"), "--view", "30,-45", "--waypoints", "2")
    assert code == 0, err
    a = np.asarray(Image.open(tmp_path / "start.png").convert("RGB"))
    b = np.asarray(Image.open(tmp_path / "plan.png").convert("RGB"))
    assert a.shape == b.shape == (750, 1000, 3) and not np.array_equal(a, b)


def test_gif_has_a_frame_per_waypoint_and_html_is_self_contained(tmp_path, scene_file,
                                                                  result_file):
    code, _, err = run("show", str(scene_file), "--result", str(result_file), "-o",
                       str(tmp_path / "plan.gif"))
    assert code == 0, err
    assert Image.open(tmp_path / "plan.gif").n_frames == 3
    code, _, err = run("show", str(scene_file), "--result", str(result_file), "-o",
                       str(tmp_path / "plan.HTML"))
    assert code == 0, err
    page = (tmp_path / "plan.HTML").read_text()
    assert page.startswith("<!DOCTYPE html>") and "one-section: solved" in page
    assert "<script src" not in page and "THREE.GLTFLoader" in page


@pytest.mark.parametrize("case, message", [
    ("bad extension", "unknown picture format"),
    ("missing folder", "does not exist"),
    ("missing scene", "cannot read scene file"),
    ("invalid scene", "robot"),
    ("missing result", "cannot read"),
    ("result of another robot", "another robot"),
    ("result not json", "not a JSON result"),
])
def test_bad_input_exits_3_without_a_traceback(tmp_path, scene_file, result_file, case,
                                               message):
    out_png = str(tmp_path / "x.png")
    args = {
        "bad extension": [str(scene_file), "-o", str(tmp_path / "x.bmp")],
        "missing folder": [str(scene_file), "-o", str(tmp_path / "nope" / "x.png")],
        "missing scene": [str(tmp_path / "nope.yaml"), "-o", out_png],
        "invalid scene": [str(tmp_path / "bad.yaml"), "-o", out_png],
        "missing result": [str(scene_file), "--result", str(tmp_path / "no.json"), "-o",
                           out_png],
        "result of another robot": [str(tmp_path / "four.yaml"), "--result",
                                    str(result_file), "-o", out_png],
        "result not json": [str(scene_file), "--result", str(tmp_path / "bad.json"), "-o",
                            out_png],
    }[case]
    (tmp_path / "bad.yaml").write_text("version: 1\nrobot: {}\n")
    (tmp_path / "four.yaml").write_text(SCENE.replace("count: 3", "count: 4"))
    (tmp_path / "bad.json").write_text("{not json")
    code, out, err = run("show", *args)
    assert code == 3, err
    assert message in err and "Traceback" not in err and out == ""
    assert not (tmp_path / "x.png").exists()


def test_usage_errors_exit_2(scene_file):
    assert run("show", str(scene_file))[0] == 2  # no -o
    assert run("show", str(scene_file), "-o", "x.png", "--view", "up")[0] == 2
    assert run("show", str(scene_file), "-o", "x.png", "--waypoints", "0")[0] == 2

