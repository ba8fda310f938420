"""CasADi is loaded only for symbolic work (kinematics/__init__.py, kinematics/backend.py)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import kinematics
from kinematics import backend as bk

ROOT = Path(__file__).resolve().parents[2]

ROBOT = {"sections": [
    {"length": {"min": 0.1, "max": 0.3}, "diameter": 0.04,
     "stiffness": {"bending": 0.05, "axial": 200.0, "rest_length": 0.2}, "mass": 0.1,
     "actuation": {"kind": "cables", "count": 3, "offset": 0.015,
                   "tension": {"min": 0, "max": 60}}}] * 2}


def test_numeric_kinematics_do_not_import_casadi() -> None:
    """Building a robot and evaluating its NumPy kinematics, limits, routing and statics
    right-hand side in a fresh process leaves CasADi unimported."""
    code = ("import sys, numpy as np, kinematics\n"
            "from kinematics.statics import effort_layout, statics_matrix, statics_rhs\n"
            f"robot = kinematics.Robot.from_dict({ROBOT!r})\n"
            "q = np.array([[0.2, 1.0, 0.5], [0.15, -2.0, 0.0]])\n"
            "robot.tip_transform(q); robot.actuator_lengths(q)\n"
            "kinematics.backbone(q, points_per_section=5)\n"
            "effort_layout(robot); statics_matrix(robot); statics_rhs(robot, q, [0, 0, -9.81])\n"
            "print('casadi' in sys.modules)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "False"


def test_every_public_name_imports() -> None:
    """``from kinematics import NAME`` works for every name of ``__all__``, the CasADi
    workspaces (``RobotFunctions``, ``ResolvedRate``, ...) on first use."""
    from kinematics import RateStatus, RateStep, ResolvedRate, RobotFunctions
    from kinematics.functions import RobotFunctions as home
    from kinematics.rate import ResolvedRate as rate_home

    assert RobotFunctions is home and ResolvedRate is rate_home
    assert RateStatus.OK.name == "OK" and RateStep.__name__ == "RateStep"
    assert all(hasattr(kinematics, name) for name in kinematics.__all__)
    assert set(kinematics.__all__) <= set(dir(kinematics))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        kinematics.nope  # noqa: B018


def test_symbolic_values_still_give_casadi_expressions() -> None:
    """With CasADi loaded, the backend dispatches SX, MX and DM to CasADi."""
    q = ca.SX.sym("q", 2, 3)
    assert bk.is_symbolic(q) and bk.is_symbolic(ca.MX.sym("m")) and bk.is_symbolic(ca.DM(1))
    assert not bk.is_symbolic(np.zeros(3), 1.0)
    assert isinstance(kinematics.tip_transform(q), ca.SX)
    points, tangents = kinematics.backbone(q, points_per_section=3)
    assert isinstance(points, ca.SX) and points.shape == (6, 3) and tangents.shape == (6, 3)
    robot = kinematics.Robot.from_dict(ROBOT)
    numeric = np.array([[0.2, 1.0, 0.5], [0.15, -2.0, 0.0]])
    f = ca.Function("tip", [q], [kinematics.tip_transform(q)])
    assert np.allclose(np.asarray(f(numeric)), kinematics.tip_transform(numeric), atol=1e-14)
    jac = robot.jacobian(numeric)
    assert jac.shape == (6, 6) and np.all(np.isfinite(jac))
