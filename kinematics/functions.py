"""Named CasADi functions of one robot: tip pose, Jacobians, actuator lengths.

:class:`RobotFunctions` is the per-process workspace built from an immutable
:class:`~kinematics.description.RobotDescription` (a :class:`~kinematics.robot.Robot` is
one); build it once and call its functions many times. The Jacobians are by algorithmic
differentiation of the one arc definition.

Velocity convention: ``J(q)`` maps ``q_dot`` (``3 n`` entries, row-major over ``(s, kx,
ky)`` per section) to the tip's velocity in the world frame ``[v; omega]`` (6,): ``v`` is
the velocity of the tip point [m/s], ``omega`` the angular velocity [rad/s].
The actuator Jacobian follows the chain rule the seed describes: ``J_l = J (dl/dq)^+``,
with ``dl/dq`` the Jacobian of every actuator length (square and invertible for three
actuators per section; for four, the pseudo-inverse acts on consistent length rates).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from kinematics.chain import tip_transform
from kinematics.description import RobotDescription
from kinematics.routing import route_lengths


def angular_velocity_jacobian(R: ca.SX, x: ca.SX) -> ca.SX:
    """``(3, n)`` Jacobian of the world angular velocity of rotation ``R(x)`` w.r.t. ``x``:
    column ``i`` is ``vee(dR/dx_i R^T)``."""
    dR = ca.jacobian(ca.vec(R), x)  # (9, n), column-major vec
    cols = []
    for i in range(x.numel()):
        Omega = ca.mtimes(ca.reshape(dR[:, i], 3, 3), R.T)
        cols.append(ca.vertcat(Omega[2, 1], Omega[0, 2], Omega[1, 0]))
    return ca.horzcat(*cols)


class RobotFunctions:
    """Compiled-once CasADi functions of ``robot`` (SX graphs, evaluated by CasADi's VM).

    Attributes (all ``casadi.Function``; ``q`` is ``n_sections x 3``):
        tip_pose: ``q -> T_world_tip`` (4, 4).
        jacobian: ``q -> J`` (6, 3n), see the module docstring.
        lengths: ``q -> l`` (n_actuators, 1) [m].
        length_jacobian: ``q -> dl/dq`` (n_actuators, 3n).
        tip_pose_batch: ``tip_pose`` mapped over ``N`` configurations stacked horizontally
            (``n x 3N``), built on demand by :meth:`batched`.
    """

    def __init__(self, robot: RobotDescription):
        self.robot = robot
        n = robot.n_sections
        q = ca.SX.sym("q", n, 3)
        x = ca.vec(q.T)  # (s1, kx1, ky1, s2, ...): row-major order of q
        T = tip_transform(q, robot.T_world_base)
        J = ca.vertcat(ca.jacobian(T[:3, 3], x), angular_velocity_jacobian(T[:3, :3], x))
        l = route_lengths(q, robot.routes, robot.segments)
        dl = ca.jacobian(l, x)
        self.tip_pose = ca.Function("tip_pose", [q], [T], ["q"], ["T_world_tip"])
        self.jacobian = ca.Function("tip_jacobian", [q], [J], ["q"], ["J"])
        self.lengths = ca.Function("actuator_lengths", [q], [l], ["q"], ["l"])
        self.length_jacobian = ca.Function("length_jacobian", [q], [dl], ["q"], ["dl_dq"])

    def batched(self, count: int) -> ca.Function:
        """``tip_pose`` mapped over ``count`` configurations (CasADi ``map``, serial)."""
        return self.tip_pose.map(count)

    def actuator_jacobian(self, q: np.ndarray) -> np.ndarray:
        """``(6, n_actuators)`` tip velocity per actuator length rate, ``J (dl/dq)^+``.

        Solved numerically (least squares, minimum norm for four actuators per section)
        rather than through a symbolic pseudo-inverse, which squares ``dl/dq``'s condition
        number (~1e4 for millimetre cable offsets).
        """
        q = np.asarray(q, dtype=float)
        J = np.asarray(self.jacobian(q))
        dl = np.asarray(self.length_jacobian(q))
        return np.linalg.lstsq(dl.T, J.T, rcond=None)[0].T

    def tip_jacobian(self, q: np.ndarray) -> np.ndarray:
        """``(6, 3 n)`` NumPy Jacobian at ``q`` ``(n_sections, 3)``."""
        return np.asarray(self.jacobian(np.asarray(q, dtype=float)))
