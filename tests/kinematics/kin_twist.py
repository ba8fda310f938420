"""Generic rigid-body tools for independent checks: the matrix exponential of a twist.

An arc is ``expm(s Xi)`` of the body twist with unit speed along local z and curvature
(Darboux) vector ``(-ky, kx, 0)``; this knows nothing of the closed forms under test.
"""

from __future__ import annotations

import math

import numpy as np


def hat(w) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of its Taylor series (generic: it knows
    nothing about arcs)."""
    norm = np.abs(a).sum(axis=0).max()
    k = max(0, math.ceil(math.log2(norm / 0.25))) if norm > 0 else 0
    b = a / 2.0**k
    out, term = np.eye(len(a)), np.eye(len(a))
    for i in range(1, 18):
        term = term @ b / i
        out = out + term
    for _ in range(k):
        out = out @ out
    return out


def arc(s: float, kx: float, ky: float) -> np.ndarray:
    """Arc base -> point at arc length ``s``: ``expm(s Xi)`` (see the module docstring)."""
    xi = np.zeros((4, 4))
    xi[:3, :3] = hat([-ky, kx, 0.0])
    xi[2, 3] = 1.0
    return expm(s * xi)


def rpy_deg(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` from degrees, (3, 3)."""
    r, p, y = np.radians([roll, pitch, yaw])
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx
