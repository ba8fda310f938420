"""Multi-section chains of arcs: section frames, tip pose, sampled backbone.

A configuration ``q`` is ``(n_sections, 3)`` rows of ``(s [m], kx [1/m], ky [1/m])``,
proximal first. NumPy ``q`` may carry leading batch axes, ``(..., n_sections, 3)``, and is
evaluated vectorised; a CasADi ``q`` (an ``n_sections x 3`` SX/MX) gives expressions. Each
section's arc starts in the tip frame of the previous one (torsion-free chaining), the first
in the base frame ``T_world_base``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from kinematics import backend as bk
from kinematics.arc import arc_transform_xy, bend_coefficients


def n_sections_of(q: Any) -> int:
    """Number of sections of a configuration (NumPy ``(..., n, 3)`` or CasADi ``n x 3``)."""
    if bk.is_symbolic(q):
        if q.size2() != 3:
            raise ValueError(f"a configuration has 3 columns (s, kx, ky), got {q.size2()}")
        return int(q.size1())
    q = np.asarray(q)
    if q.ndim < 2 or q.shape[-1] != 3:
        raise ValueError(f"a configuration has shape (..., n_sections, 3), got {q.shape}")
    return int(q.shape[-2])


def section_params(q: Any, k: int) -> tuple[Any, Any, Any]:
    """``(s, kx, ky)`` of section ``k`` (0-based) of ``q``; batched for NumPy."""
    if bk.is_symbolic(q):
        return q[k, 0], q[k, 1], q[k, 2]
    q = np.asarray(q, dtype=float)
    return q[..., k, 0], q[..., k, 1], q[..., k, 2]


def section_frames(q: Any, T_world_base: Any = None) -> list[Any]:
    """World frames at the base and at every section's tip.

    Returns:
        A list of ``n_sections + 1`` transforms ``T_world_k`` (each ``(..., 4, 4)`` or
        4x4 CasADi): index 0 is the base, index ``k`` the tip of section ``k`` (1-based).
    """
    n = n_sections_of(q)
    base = np.eye(4) if T_world_base is None else T_world_base
    frames = [base]
    if bk.is_symbolic(q):
        for k in range(n):
            frames.append(bk.matmul(frames[-1], arc_transform_xy(*section_params(q, k))))
        return frames
    q = np.asarray(q, dtype=float)
    arcs = arc_transform_xy(q[..., 0], q[..., 1], q[..., 2])  # (..., n, 4, 4), one call
    for k in range(n):
        frames.append(frames[-1] @ arcs[..., k, :, :])
    batch = q.shape[:-2]
    return [np.broadcast_to(f, (*batch, 4, 4)) for f in frames]


def tip_transform(q: Any, T_world_base: Any = None) -> Any:
    """``T_world_tip``: ``(..., 4, 4)`` for NumPy ``q``, 4x4 CasADi for symbolic ``q``."""
    return section_frames(q, T_world_base)[-1]


def sample_fractions(points_per_section: int) -> np.ndarray:
    """Arc-length fractions ``sigma_j = j / (m - 1)``, ``j = 0..m-1``: both ends included."""
    if points_per_section < 2:
        raise ValueError("points_per_section must be >= 2 (both ends of each section)")
    return np.linspace(0.0, 1.0, points_per_section)


def backbone(
    q: Any, T_world_base: Any = None, points_per_section: int = 10
) -> tuple[Any, Any]:
    """Backbone points and unit tangents sampled along every section.

    Section ``k`` is sampled at arc lengths ``sigma_j s_k`` for the fractions of
    ``sample_fractions(points_per_section)``.

    Returns:
        ``(points, tangents)``: NumPy arrays of shape ``(..., n_sections, m, 3)`` [m] (views
        of coordinate-major storage: ``np.ascontiguousarray`` them if you need to), or for
        CasADi ``q`` two ``(n_sections * m) x 3`` matrices, rows section-major.
    """
    sigma = sample_fractions(points_per_section)
    frames = section_frames(q, T_world_base)
    n = n_sections_of(q)
    if bk.is_symbolic(q):
        ca = bk.casadi_module()
        pts, tans = [], []
        for k in range(n):
            s, kx, ky = section_params(q, k)
            for sg in sigma:
                T = ca.mtimes(frames[k], arc_transform_xy(sg * s, kx, ky))
                pts.append(T[:3, 3].T)
                tans.append(T[:3, 2].T)
        return ca.vertcat(*pts), ca.vertcat(*tans)

    return _backbone_numpy(np.asarray(q, dtype=float), frames, points_per_section)


def _backbone_numpy(
    q: np.ndarray, frames: list[np.ndarray], m: int
) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised backbone for uniform fractions ``j / (m - 1)``.

    With bend angle ``theta = kappa s`` and step ``h = theta / (m - 1)``, the sample at
    ``sigma_j`` of a section with base frame ``(R, o)`` is
    ``o + s F_j (u R_x + v R_y) + s G_j R_z`` with tangent ``G_j (u R_x + v R_y) + C_j R_z``,
    where ``u, v = s kx, s ky``, ``C_j = cos(j h)``, ``G_j = sin(j h)/theta`` and
    ``F_j = (1 - cos(j h))/theta^2``. All three obey the Chebyshev recurrence
    ``X_{j+1} = 2 C_1 X_j - X_{j-1}`` (``F`` with the constant ``2 F_1``), started from the
    singularity-free ``bend_coefficients(h^2)``: no trigonometry per sample, exact at
    straight, rounding growth ~ m^2 eps.
    """
    s, kx, ky = q[..., 0], q[..., 1], q[..., 2]  # (..., n)
    u, v = s * kx, s * ky
    steps = m - 1
    a1, b1 = bend_coefficients((u * u + v * v) / (steps * steps))
    C1 = 1.0 - (u * u + v * v) / (steps * steps) * b1
    F1 = b1 / (steps * steps)
    G1 = a1 / steps
    # Recur with the sample axis first: each step works on contiguous slices.
    C, F, G = np.empty((m, *s.shape)), np.empty((m, *s.shape)), np.empty((m, *s.shape))
    C[0], F[0], G[0] = 1.0, 0.0, 0.0
    C[1], F[1], G[1] = C1, F1, G1
    two_c1, two_f1 = 2.0 * C1, 2.0 * F1
    for j in range(1, steps):
        C[j + 1] = two_c1 * C[j] - C[j - 1]
        F[j + 1] = two_f1 + two_c1 * F[j] - F[j - 1]
        G[j + 1] = two_c1 * G[j] - G[j - 1]
    base = np.stack(frames[:-1], axis=-3)  # (..., n, 4, 4): frame at each section's base
    # Coordinate-major storage (3, m, ..., n): every operation is contiguous and in place;
    # the results are returned as (..., n, m, 3) views of it (no interleaving copy).
    points = np.empty((3, *F.shape))
    tangents = np.empty((3, *F.shape))
    tmp = np.empty(F.shape)
    for i in range(3):
        bend = u * base[..., i, 0] + v * base[..., i, 1]
        z_axis = np.ascontiguousarray(base[..., i, 2])
        np.multiply(F, s * bend, out=points[i])
        points[i] += np.multiply(G, s * z_axis, out=tmp)
        points[i] += np.ascontiguousarray(base[..., i, 3])
        np.multiply(G, bend, out=tangents[i])
        tangents[i] += np.multiply(C, z_axis, out=tmp)
    order = (*range(2, points.ndim), 1, 0)
    return points.transpose(order), tangents.transpose(order)
