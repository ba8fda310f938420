"""Forward kinematics of constant-curvature sections, written for the independent check.

Its own route to the conventions doc's arc (``docs/kinematics-conventions.md``), not the
project's ``(u, v)`` series: a section ``(s, kx, ky)`` is an arc of curvature
``kappa = |(kx, ky)|`` bending toward ``phi = atan2(ky, kx)`` about +z; its point at arc
length ``l`` is ``(cos phi, sin phi) (1 - cos kappa l)/kappa`` sideways and
``sin(kappa l)/kappa`` along z, computed as ``l sin(theta/2) sinc(theta/2)`` and
``l sinc(theta)`` with ``theta = kappa l`` (exact at straight), and its frame there is the
rotation by ``theta`` about the bending axis ``(-sin phi, cos phi, 0)`` (Rodrigues), the
torsion-free frame ``Rz(phi) Ry(theta) Rz(-phi)``. Sections chain tip to base from the
base pose. Everything is batched over configurations ``(N, n_sections, 3)``.
"""

from __future__ import annotations

import numpy as np


def _sinc(x: np.ndarray) -> np.ndarray:
    """``sin(x)/x`` [-], 1 at 0 (NumPy's ``sinc`` is ``sin(pi x)/(pi x)``)."""
    return np.sinc(np.asarray(x, float) / np.pi)


def arc_points(s: np.ndarray, kx: np.ndarray, ky: np.ndarray, fractions: np.ndarray
               ) -> np.ndarray:
    """Points of arcs ``(N,)`` each (s [m], kx, ky [1/m]) at arc fractions ``(m,)``, in
    each arc's base frame: ``(N, m, 3)`` [m]."""
    kappa = np.hypot(kx, ky)[:, None]
    phi = np.arctan2(ky, kx)[:, None]
    ell = s[:, None] * np.asarray(fractions, float)[None, :]
    theta = kappa * ell
    side = ell * np.sin(theta / 2) * _sinc(theta / 2)
    out = np.empty((*ell.shape, 3))
    out[..., 0] = side * np.cos(phi)
    out[..., 1] = side * np.sin(phi)
    out[..., 2] = ell * _sinc(theta)
    return out


def arc_rotations(s: np.ndarray, kx: np.ndarray, ky: np.ndarray, fraction: float = 1.0
                  ) -> np.ndarray:
    """Rotations ``(N, 3, 3)`` of the arcs' frames at arc fraction ``fraction``: the angle
    ``kappa s fraction`` about the bending axis ``(-sin phi, cos phi, 0)``."""
    kappa = np.hypot(kx, ky)
    phi = np.arctan2(ky, kx)
    theta = kappa * s * fraction
    ax, ay = -np.sin(phi), np.cos(phi)
    K = np.zeros((s.shape[0], 3, 3))
    K[:, 0, 2], K[:, 2, 0] = ay, -ay
    K[:, 1, 2], K[:, 2, 1] = -ax, ax
    eye = np.broadcast_to(np.eye(3), K.shape)
    return (eye + np.sin(theta)[:, None, None] * K
            + (1 - np.cos(theta))[:, None, None] * (K @ K))


def section_bases(qs: np.ndarray, base_R: np.ndarray, base_p: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """World frames where each section starts, and the tip's: rotations ``(N, n + 1, 3,
    3)`` and origins ``(N, n + 1, 3)`` [m] for configurations ``qs`` ``(N, n, 3)``; entry
    ``n`` is the tip frame."""
    qs = np.asarray(qs, float)
    N, n = qs.shape[:2]
    R = np.empty((N, n + 1, 3, 3))
    o = np.empty((N, n + 1, 3))
    R[:, 0] = base_R
    o[:, 0] = base_p
    for k in range(n):
        s, kx, ky = qs[:, k, 0], qs[:, k, 1], qs[:, k, 2]
        tip = arc_points(s, kx, ky, np.array([1.0]))[:, 0]
        o[:, k + 1] = o[:, k] + np.einsum("nij,nj->ni", R[:, k], tip)
        R[:, k + 1] = R[:, k] @ arc_rotations(s, kx, ky)
    return R, o


def tip_poses(qs: np.ndarray, base_R: np.ndarray, base_p: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """Tip rotations ``(N, 3, 3)`` and positions ``(N, 3)`` [m] of ``qs`` ``(N, n, 3)``;
    the tip tangent is ``R[:, :, 2]``."""
    R, o = section_bases(qs, base_R, base_p)
    return R[:, -1], o[:, -1]


def backbone_points(qs: np.ndarray, base_R: np.ndarray, base_p: np.ndarray,
                    fractions: list[np.ndarray]) -> list[np.ndarray]:
    """Backbone points per section: for section ``k``, ``(N, m_k, 3)`` [m] at its arc
    fractions ``fractions[k]`` ``(m_k,)`` (0 its base, 1 its tip)."""
    qs = np.asarray(qs, float)
    R, o = section_bases(qs, base_R, base_p)
    out = []
    for k, fr in enumerate(fractions):
        local = arc_points(qs[:, k, 0], qs[:, k, 1], qs[:, k, 2], fr)
        out.append(o[:, k, None, :] + np.einsum("nij,nmj->nmi", R[:, k], local))
    return out


def segment_speed_bound(qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
    """A bound [m per unit t] on the speed of every backbone point (at a fixed arc fraction
    of its section) along ``q(t) = qa + t (qb - qa)``, ``t in [0, 1]``, per segment:
    ``qa, qb`` ``(M, n, 3)`` -> ``(M,)``.

    Derivation. With ``w = (-ky, kx, 0)`` the frame at arc length ``l`` of an arc is
    ``exp(l [w]x)`` and its point ``p(l) = int_0^l exp(t [w]x) e_z dt``. Changing the
    curvature by ``dk`` turns the frame at ``l`` by ``|J(l w) l dk| <= l |dk|`` (the SO(3)
    Jacobian has norm <= 1) and moves ``p(l)`` by at most ``int_0^l t |dk| dt = l^2/2
    |dk|``; changing ``s`` by ``ds`` moves the point at fraction ``sigma`` along its
    tangent by ``sigma |ds|`` and turns its frame by ``sigma kappa |ds|``. Section ``j``'s
    change moves a point distal to its tip by at most its tip's displacement plus its
    frame's turn times the distance, which is at most the arc length between them. Along
    the segment ``|ds_j|`` and ``|dk_j|`` are constant, ``s_j(t) <= S_j = max(s_a, s_b)``
    and ``kappa_j(t) <= C_j = max(kappa_a, kappa_b)`` (linear, convex). So every point of
    section ``k`` moves at most at
    ``sum_{j<=k} |ds_j| + S_j^2/2 |dk_j| + (C_j |ds_j| + S_j |dk_j|) sum_{j<i<=k} S_i``,
    largest at the tip (``k = n``), which is returned: a bound on the speed, so a
    displacement over ``dt`` is at most it times ``dt``.
    """
    qa, qb = np.asarray(qa, float), np.asarray(qb, float)
    ds = np.abs(qb[..., 0] - qa[..., 0])
    dk = np.hypot(qb[..., 1] - qa[..., 1], qb[..., 2] - qa[..., 2])
    S = np.maximum(qa[..., 0], qb[..., 0])
    C = np.maximum(np.hypot(qa[..., 1], qa[..., 2]), np.hypot(qb[..., 1], qb[..., 2]))
    # arc length distal to each section's tip: sum_{i>j} S_i
    distal = np.cumsum(S[..., ::-1], axis=-1)[..., ::-1] - S
    terms = ds + S * S / 2 * dk + (C * ds + S * dk) * distal
    return terms.sum(axis=-1)
