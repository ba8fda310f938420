"""Statics for the independent check: do efforts in range hold a configuration?

The model of the conventions doc ("Statics: cables only pull"), written here: straight
routing, frictionless guides, a linear elastic backbone. Unknowns ``x``: the actuators in
order (section by section, pattern order) -- cable tensions [N] or chamber pressures [Pa]
-- then the central-chamber pressure [Pa] of every section that has one. For section
``k`` in its own frame at its middle, with ``e = (cos psi, sin psi)``:

- bending ``EI_k kappa_k = sum_{cables ending in k or beyond} r tau e
  - sum_{chambers of k} r a p e + m_ext,k``;
- axial ``sum tau - sum a p - A_k P_k = F_ext,k . t_k - k_k (s_k - s0_k)``;

so ``A x = b(q)`` with ``A`` constant and ``b = (EI kx - M_y, EI ky + M_x, F_t - k (s -
s0))`` per section, where ``(M_x, M_y)`` and ``F_t`` are the moment and the force of the
loads distal to the section's middle, in its middle frame. Loads (with gravity): each
section's mass as :data:`MASS_POINTS` equal point masses at fractions ``(j + 1/2)/4``, the
payload at the tip; a load at exactly the middle fraction counts as proximal.

Feasibility: when ``A`` is square and well conditioned the efforts are unique, ``x = A^-1
b`` (closed form, all configurations at once); otherwise an LP (scipy's HiGHS) per block of
configurations, zero cost, ``A x = b``, bounds on ``x``, every unknown scaled by its
range. :meth:`StaticsCheck.slack` gives the signed distance of the best efforts to their
bounds, in units of each range (the LP ``max t`` with ``lo + t w <= x <= hi - t w``):
> 0 held with room, < 0 not held; the verdict is ``slack >= -TOL``.
"""

from __future__ import annotations

import numpy as np
import scipy.optimize
import scipy.sparse

from planner.bench.certified.indep_fk import arc_points, arc_rotations, section_bases
from planner.bench.certified.indep_scene import SceneData

#: Point masses per section modelling its distributed mass (the conventions doc's four).
MASS_POINTS = 4
#: Efforts may leave their range by this fraction of its width (rounding of ``A^-1 b``).
TOL = 1e-9
#: Configurations per block LP.
BLOCK = 64


class StaticsCheck:
    """The statics ``A x = b(q)`` of one scene's robot, gravity and payload.

    Attributes: ``A`` ``(3 n, nx)``; ``lower``, ``upper`` ``(nx,)`` effort bounds
    (tensions [N] >= 0, pressures [Pa]); ``names`` ``(nx,)``.

    Raises:
        ValueError: a section without stiffness (statics is checked only with every one).
    """

    def __init__(self, scene: SceneData):
        if any(sec.stiffness is None for sec in scene.sections):
            raise ValueError("statics needs stiffness on every section")
        self.scene = scene
        cols, lower, upper, names = [], [], [], []
        n = scene.n
        for k, sec in enumerate(scene.sections):
            word = "cable" if sec.kind == "cables" else "chamber"
            for i, psi in enumerate(sec.psi):
                col = np.zeros(3 * n)
                e = np.array([np.cos(psi), np.sin(psi)])
                if sec.kind == "cables":  # from the base through section k
                    for j in range(k + 1):
                        col[3 * j:3 * j + 2] = sec.offset * e
                        col[3 * j + 2] = 1.0
                else:  # a chamber pushes, in its own section only
                    col[3 * k:3 * k + 2] = -sec.offset * sec.area * e
                    col[3 * k + 2] = -sec.area
                cols.append(col)
                lower.append(sec.effort[0])
                upper.append(sec.effort[1])
                names.append(f"section {k + 1} {word} {i + 1}")
        for k, sec in enumerate(scene.sections):
            if sec.central is not None:
                col = np.zeros(3 * n)
                col[3 * k + 2] = -sec.central[2]
                cols.append(col)
                lower.append(sec.central[0])
                upper.append(sec.central[1])
                names.append(f"section {k + 1} central chamber")
        self.A = np.stack(cols, axis=1)
        self.lower, self.upper = np.array(lower, float), np.array(upper, float)
        self.names = tuple(names)
        width = self.upper - self.lower
        self.width = np.where(np.isfinite(width) & (width > 0), width, 1.0)
        square = self.A.shape[0] == self.A.shape[1]
        self.inverse = (np.linalg.inv(self.A)
                        if square and np.linalg.cond(self.A) < 1e10 else None)

    def rhs(self, qs: np.ndarray) -> np.ndarray:
        """``b(q)`` ``(N, 3 n)`` for configurations ``qs`` ``(N, n, 3)``."""
        qs = np.asarray(qs, float)
        sc = self.scene
        N, n = qs.shape[:2]
        b = np.empty((N, 3 * n))
        loads: list[tuple[int, float, np.ndarray, np.ndarray]] = []  # (section, frac, x, w)
        R, o = section_bases(qs, sc.base_R, sc.base_p)
        if sc.gravity is not None:
            fr = (np.arange(MASS_POINTS) + 0.5) / MASS_POINTS
            for k, sec in enumerate(sc.sections):
                if sec.mass <= 0:
                    continue
                pts = o[:, k, None] + np.einsum(
                    "nij,nmj->nmi", R[:, k], arc_points(qs[:, k, 0], qs[:, k, 1],
                                                        qs[:, k, 2], fr))
                for j in range(MASS_POINTS):
                    loads.append((k, fr[j], pts[:, j], sc.gravity * sec.mass / MASS_POINTS))
            if sc.payload > 0:
                loads.append((n - 1, 1.0, o[:, n], sc.gravity * sc.payload))
        for k, sec in enumerate(sc.sections):
            s, kx, ky = qs[:, k, 0], qs[:, k, 1], qs[:, k, 2]
            EI, stiff, s0 = sec.stiffness
            force, moment = np.zeros((N, 3)), np.zeros((N, 3))
            if loads:
                mid = o[:, k] + np.einsum("nij,nj->ni", R[:, k],
                                          arc_points(s, kx, ky, np.array([0.5]))[:, 0])
                R_mid = R[:, k] @ arc_rotations(s, kx, ky, 0.5)
                for sec_idx, frac, x, w in loads:
                    if sec_idx > k or (sec_idx == k and frac > 0.5):
                        force = force + w
                        moment = moment + np.cross(x - mid, w)
                force = np.einsum("nji,nj->ni", R_mid, force)  # R_mid^T force
                moment = np.einsum("nji,nj->ni", R_mid, moment)
            b[:, 3 * k] = EI * kx - moment[:, 1]
            b[:, 3 * k + 1] = EI * ky + moment[:, 0]
            b[:, 3 * k + 2] = force[:, 2] - stiff * (s - s0)
        return b

    def _closed_slack(self, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(x (N, nx), slack (N,))`` of the unique efforts ``A^-1 b``."""
        x = b @ self.inverse.T
        slack = np.minimum((x - self.lower) / self.width, (self.upper - x) / self.width)
        return x, slack.min(axis=1)

    def held(self, qs: np.ndarray) -> np.ndarray:
        """``(N,)`` bool: efforts inside their ranges (to :data:`TOL` of each width) hold
        each configuration of ``qs`` ``(N, n, 3)``."""
        b = self.rhs(qs)
        if self.inverse is not None:
            return self._closed_slack(b)[1] >= -TOL
        out = np.zeros(b.shape[0], bool)
        for k in range(0, b.shape[0], BLOCK):
            out[k:k + BLOCK] = self._held_lp(b[k:k + BLOCK])
        return out

    def _held_lp(self, b: np.ndarray) -> np.ndarray:
        """Block LP verdicts for ``b`` ``(N, 3 n)``: one LP of all; where it fails, halve."""
        N = b.shape[0]
        As = self.A * self.width
        big = scipy.sparse.block_diag([scipy.sparse.csr_matrix(As)] * N, format="csr")
        lo = np.tile((self.lower - TOL * self.width) / self.width, N)
        hi = np.tile((self.upper + TOL * self.width) / self.width, N)
        bounds = np.stack([lo, np.where(np.isfinite(hi), hi, np.inf)], axis=1)
        res = scipy.optimize.linprog(np.zeros(big.shape[1]), A_eq=big, b_eq=b.ravel(),
                                     bounds=bounds, method="highs")
        if res.status == 0:
            return np.ones(N, bool)
        if N == 1:
            return np.zeros(1, bool)
        half = N // 2
        return np.concatenate([self._held_lp(b[:half]), self._held_lp(b[half:])])

    def slack(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        """``(slack, efforts (nx,))`` for one configuration ``q`` ``(n, 3)``: the largest
        ``t`` with efforts ``lo + t w <= x <= hi - t w`` (``w`` each range's width) that hold
        ``q``, and those efforts; ``t < 0`` when nothing in range holds it (the efforts
        then leave their ranges by ``-t`` widths at most)."""
        b = self.rhs(np.asarray(q, float)[None])[0]
        if self.inverse is not None:
            x, t = self._closed_slack(b[None])
            return float(t[0]), x[0]
        nx = self.A.shape[1]
        As = self.A * self.width  # z = x / w
        # variables (z, t): maximise t; z - t >= lo / w, z + t <= hi / w
        eye = np.eye(nx)
        A_ub = np.block([[-eye, np.ones((nx, 1))], [eye, np.ones((nx, 1))]])
        b_ub = np.concatenate([-self.lower / self.width, self.upper / self.width])
        finite = np.isfinite(b_ub)
        res = scipy.optimize.linprog(
            np.r_[np.zeros(nx), -1.0], A_ub=A_ub[finite], b_ub=b_ub[finite],
            A_eq=np.hstack([As, np.zeros((As.shape[0], 1))]), b_eq=b,
            bounds=[(None, None)] * (nx + 1), method="highs")
        if res.status == 3:  # unbounded: infinite ranges everywhere
            return float("inf"), np.full(nx, np.nan)
        if res.status != 0:
            return float("-inf"), np.full(nx, np.nan)
        return float(res.x[-1]), res.x[:nx] * self.width

    def describe(self, q: np.ndarray) -> str:
        """Why ``q`` ``(n, 3)`` is not held: the effort that leaves its range furthest."""
        t, x = self.slack(q)
        if not np.all(np.isfinite(x)):
            return "no efforts hold the shape (A x = b has no solution)"
        out = np.maximum(self.lower - x, x - self.upper) / self.width
        i = int(np.argmax(out))
        return (f"statics: {self.names[i]} needs {x[i]:.4g} outside "
                f"[{self.lower[i]:.4g}, {self.upper[i]:.4g}] (slack {t:.3g} of its range)")
