"""Independent reference geometry for the kinematics tests.

Nothing here imports ``kinematics``: every quantity is rebuilt from first principles so the
tests compare the code against a separate derivation.

- ``ref_arc``: composition of elementary rotations ``Rz(phi) [Ry(kappa s), p] Rz(-phi)``
  with the plane position of a circular arc (straight handled separately).
- ``ode_chain``: numerical integration of the backbone ODE ``dp/ds = R e_z``,
  ``dR/ds = R [w]x``, ``w = (-ky, kx, 0)`` (body curvature per unit length), section after
  section, optionally integrating the length of a cable's offset curve alongside.
- ``chord_cable_length``: guide holes placed from backbone frames at arc lengths ``j s/n``,
  summed straight distances between consecutive holes.
- ``seed_matrix_A`` / ``seed_eq1`` / ``corrected_eq1``: formulas typed from the paper and from
  the conventions doc.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from fractions import Fraction

import numpy as np
from scipy.integrate import solve_ivp

# ---------------------------------------------------------------- elementary transforms


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def homog(R: np.ndarray | None = None, p: Sequence[float] | None = None) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def trans(x: float, y: float, z: float) -> np.ndarray:
    return homog(p=(x, y, z))


def skew(w: Sequence[float]) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def pose(rpy_deg: Sequence[float], position: Sequence[float]) -> np.ndarray:
    """A base pose from roll/pitch/yaw about fixed x, y, z axes [deg] and a position."""
    r, p, y = np.deg2rad(rpy_deg)
    return homog(rot_z(y) @ rot_y(p) @ rot_x(r), position)


# ---------------------------------------------------------------- one arc, by composition


def ref_arc(s: float, kappa: float, phi: float) -> np.ndarray:
    """``Rz(phi) [Ry(kappa s), p_plane] Rz(-phi)``; straight: a pure translation s e_z.

    ``p_plane = ((1 - cos t)/kappa, 0, sin t/kappa)`` is written as ``2 sin^2(t/2)/kappa``
    (the same number, without cancellation) so near-straight arcs stay accurate.
    """
    if kappa < 1e-100:  # straight (also subnormal curvatures, whose bend underflows)
        return trans(0.0, 0.0, s)
    t = kappa * s
    plane = homog(rot_y(t), (2.0 * math.sin(t / 2.0) ** 2 / kappa, 0.0, math.sin(t) / kappa))
    return homog(rot_z(phi)) @ plane @ homog(rot_z(-phi))


def ref_arc_xy(s: float, kx: float, ky: float) -> np.ndarray:
    return ref_arc(s, math.hypot(kx, ky), math.atan2(ky, kx))


def ref_frames(q: np.ndarray, base: np.ndarray | None = None) -> list[np.ndarray]:
    """Base frame and each section's tip frame by chaining ``ref_arc_xy``."""
    frames = [np.eye(4) if base is None else np.asarray(base, dtype=float)]
    for s, kx, ky in np.asarray(q, dtype=float):
        frames.append(frames[-1] @ ref_arc_xy(s, kx, ky))
    return frames


# ---------------------------------------------------------------- backbone ODE


def _rhs(kx: float, ky: float, rho: np.ndarray | None):
    w_hat = skew((-ky, kx, 0.0))

    def f(_s, y):
        R = y[3:12].reshape(3, 3)
        dR = R @ w_hat
        out = np.zeros_like(y)
        out[:3] = R[:, 2]
        out[3:12] = dR.ravel()
        if rho is not None:
            # d/ds of the offset curve c = p + R rho is R e_z + (dR/ds) rho.
            out[12] = np.linalg.norm(R[:, 2] + dR @ rho)
        return out

    return f


def ode_chain(
    q: np.ndarray,
    base: np.ndarray | None = None,
    fractions: Sequence[float] | None = None,
    rho: Sequence[float] | None = None,
    last: int | None = None,
    first: int = 0,
) -> dict:
    """Integrate the backbone ODE through the sections of ``q``.

    Returns a dict with ``frames`` (base and every section tip, 4x4), ``points`` and
    ``tangents`` (per section, sampled at ``fractions`` of its length), and ``length``: the
    length of the offset curve ``p + R rho`` over sections ``first..last`` when ``rho`` is
    given.
    """
    q = np.asarray(q, dtype=float)
    T0 = np.eye(4) if base is None else np.asarray(base, dtype=float)
    rho_arr = None if rho is None else np.asarray(rho, dtype=float)
    last = len(q) - 1 if last is None else last
    y = np.concatenate([T0[:3, 3], T0[:3, :3].ravel(), [0.0]])
    frames = [T0.copy()]
    points, tangents = [], []
    for k, (s, kx, ky) in enumerate(q):
        use_rho = rho_arr if (rho_arr is not None and first <= k <= last) else None
        t_eval = None if fractions is None else np.asarray(fractions) * s
        if s == 0.0:
            sol_y = np.repeat(y[:, None], 1 if t_eval is None else len(t_eval), axis=1)
            y_end = y.copy()
        else:
            sol = solve_ivp(
                _rhs(kx, ky, use_rho), (0.0, s), y, method="DOP853", rtol=1e-11, atol=1e-12,
                t_eval=t_eval,
            )
            assert sol.success, sol.message
            sol_y = sol.y
            sol_end = solve_ivp(
                _rhs(kx, ky, use_rho), (0.0, s), y, method="DOP853", rtol=1e-11, atol=1e-12
            )
            y_end = sol_end.y[:, -1]
        if fractions is not None:
            points.append(sol_y[:3].T.copy())
            tangents.append(np.stack([sol_y[3:12, j].reshape(3, 3)[:, 2]
                                      for j in range(sol_y.shape[1])]))
        y = y_end
        T = np.eye(4)
        T[:3, 3] = y[:3]
        T[:3, :3] = y[3:12].reshape(3, 3)
        frames.append(T)
    return {"frames": frames, "points": points, "tangents": tangents, "length": y[12]}


def continuous_cable_length(
    q: np.ndarray, psi: float, r: float, last: int, first: int = 0
) -> float:
    """Length of the curve at radius ``r``, angle ``psi`` in the backbone frames, through
    sections ``first..last``: the continuous (n -> infinity) cable or chamber path."""
    rho = (r * math.cos(psi), r * math.sin(psi), 0.0)
    return float(ode_chain(q, rho=rho, first=first, last=last)["length"])


# ---------------------------------------------------------------- cables through guide holes


def guide_holes(
    q: np.ndarray, psi: float, r: float, segments: Sequence[int], last: int, first: int = 0
) -> list[np.ndarray]:
    """Guide-hole positions of one cable: in section ``k`` the frames at arc lengths
    ``j s_k / n_k`` (``j = 0..n_k``) times the point ``(r cos psi, r sin psi, 0)``."""
    q = np.asarray(q, dtype=float)
    local = np.array([r * math.cos(psi), r * math.sin(psi), 0.0, 1.0])
    T = np.eye(4)
    holes = []
    for k in range(last + 1):
        s, kx, ky = q[k]
        n = segments[k]
        if k >= first:
            for j in range(n + 1):
                hole = (T @ ref_arc_xy(j * s / n, kx, ky) @ local)[:3]
                if not holes or j > 0:
                    holes.append(hole)
        T = T @ ref_arc_xy(s, kx, ky)
    return holes


def chord_cable_length(
    q: np.ndarray, psi: float, r: float, segments: Sequence[int], last: int, first: int = 0
) -> float:
    """Sum of straight distances between consecutive guide holes of one cable."""
    holes = guide_holes(q, psi, r, segments, last, first)
    return float(sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(holes)))


def section_by_section_length(
    q: np.ndarray, psi: float, r: float, first: int, last: int,
    segments: Sequence[int | None],
) -> float:
    """One actuator's path through sections ``first..last``: per crossed section, the
    guide-hole chord sum (``segments[k]`` guides + 1) or, for ``None``, the integrated
    offset-curve length."""
    filled = [1 if n is None else n for n in segments]
    total = 0.0
    for k in range(first, last + 1):
        if segments[k] is None:
            total += continuous_cable_length(q, psi, r, last=k, first=k)
        else:
            total += chord_cable_length(q, psi, r, filled, last=k, first=k)
    return total


# ---------------------------------------------------------------- typed from the paper / doc

THREE_CABLES_DEG = (90.0, 210.0, 330.0)
FOUR_CABLES_DEG = (0.0, 90.0, 180.0, 270.0)


def _g_exact(l1: float, l2: float, l3: float) -> float:
    """``l1^2 + l2^2 + l3^2 - l1 l2 - l2 l3 - l1 l3`` evaluated exactly (rational arithmetic
    on the given floats, rounded once), so the typed formula carries no cancellation error."""
    a, b, c = Fraction(l1), Fraction(l2), Fraction(l3)
    return float(a * a + b * b + c * c - a * b - b * c - a * c)


def seed_matrix_A(s: float, kappa: float, phi: float) -> np.ndarray:
    """The seed's matrix A of section 5A, entry by entry as printed (kappa > 0)."""
    c, sp = math.cos(phi), math.sin(phi)
    C, S = math.cos(kappa * s), math.sin(kappa * s)
    return np.array([
        [c * c * (C - 1) + 1, sp * c * (C - 1), -c * S, c * (C - 1) / kappa],
        [sp * c * (C - 1), c * c * (1 - C) + C, -sp * S, sp * (C - 1) / kappa],
        [c * S, sp * S, C, S / kappa],
        [0.0, 0.0, 0.0, 1.0],
    ])


def seed_eq1(l1: float, l2: float, l3: float, n: int, d: float) -> tuple[float, float, float]:
    """The seed's eq. (1) exactly as printed: ``a`` is already a square root, and then
    ``sqrt(a)`` is taken again; one-argument arctangent."""
    a = math.sqrt(_g_exact(l1, l2, l3))
    S = l1 + l2 + l3
    s = n * d * S / a * math.asin(math.sqrt(a) / (3 * n * d))
    kappa = 2 * math.sqrt(a) / (d * S)
    phi = math.atan(math.sqrt(3) / 3 * (l3 + l2 - 2 * l1) / (l2 - l3))
    return s, kappa, phi


def corrected_eq1(
    l1: float, l2: float, l3: float, r: float, n: int | None
) -> tuple[float, float, float]:
    """The conventions doc's corrected eq. (1) (three cables at 90, 210, 330 deg)."""
    g = _g_exact(l1, l2, l3)
    S = l1 + l2 + l3
    kappa = 2 * math.sqrt(g) / (r * S)
    phi = math.atan2(math.sqrt(3) * (l2 + l3 - 2 * l1), 3 * (l2 - l3))
    s = S / 3 if n is None else n * r * S / math.sqrt(g) * math.asin(math.sqrt(g) / (3 * n * r))
    return s, kappa, phi


def corrected_four(l1: float, l2: float, l3: float, l4: float, r: float):
    """Conventions doc, four cables, continuous model."""
    S = l1 + l2 + l3 + l4
    return (S / 4, 2 * math.hypot(l3 - l1, l4 - l2) / (r * S), math.atan2(l4 - l2, l3 - l1))


def wrap_angle(a: float) -> float:
    """Angle difference wrapped into (-pi, pi]."""
    return math.remainder(a, 2 * math.pi)
