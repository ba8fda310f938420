"""Derivatives of a mesh's distance field (:class:`planner.nlp.mesh_field.MeshField`) at
many points at once, in NumPy, and the CasADi callback that hands them to the NLPs.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from scipy.interpolate import BSpline

from planner.geometry.shapes import pose_matrix
from planner.nlp.mesh_field import MeshField, identifier

__all__ = ["FieldDerivatives", "FieldDerivativesCallback"]


class FieldDerivatives:
    """Gradient and Hessian of :meth:`MeshField.function` at many world points at once, in
    NumPy: the spline's bases per axis (SciPy's ``BSpline``), its 4 x 4 x 4 coefficients
    per point gathered and contracted, and outside the grid box the chain rule through
    ``sqrt(max(S(q), 0)^2 + s^2 + 2 m s~)`` (``s~`` the smoothed ``s`` of the Function).
    The same values as CasADi's derivatives of the Function (tested), several times faster
    than its B-spline's for hundreds of points.
    """

    def __init__(self, fld: MeshField) -> None:
        self._field = fld
        self._bases = []
        for t in fld.knots:
            b0 = BSpline(t, np.eye(len(t) - 4), 3)  # evaluated inside the grid box only
            self._bases.append((np.asarray(t), len(t) - 4, b0, b0.derivative(1),
                                b0.derivative(2)))
        T = pose_matrix(fld.pose)
        self._R, self._t = T[:3, :3], T[:3, 3]
        self._margin = float(np.min(fld.margin))
        self._delta = 1e-6 * fld.spacing
        self._functions: dict[int, FieldDerivativesCallback] = {}

    def function(self, n_points: int) -> ca.Function:
        """These derivatives as a CasADi Function of ``n_points`` points (a
        :class:`FieldDerivativesCallback`, made once per count and kept alive here)."""
        if n_points not in self._functions:
            self._functions[n_points] = FieldDerivativesCallback(
                f"derivatives_{identifier(self._field.name)}_{n_points}", self, n_points)
        return self._functions[n_points]

    def _spline(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The spline's value ``(N,)``, gradient ``(N, 3)`` and Hessian ``(N, 3, 3)`` at
        shape-frame points ``q`` ``(N, 3)`` inside the grid box."""
        idx, bases = [], []
        for k, (t, n, *b) in enumerate(self._bases):
            x = q[:, k]
            span = np.clip(np.searchsorted(t, x, side="right") - 1, 3, n - 1)
            cols = span[:, None] + np.arange(-3, 1)[None]
            bases.append([np.take_along_axis(f(x), cols, axis=1) for f in b])
            idx.append(cols)
        c = self._field.coefficients[idx[0][:, :, None, None], idx[1][:, None, :, None],
                                     idx[2][:, None, None, :]]  # (N, 4, 4, 4)
        bx, by, bz = bases
        n_pts = q.shape[0]
        # Contract z, then y, then x, for the 10 derivative orders (i, j, k) needed.
        cz = [np.matmul(c.reshape(n_pts, 16, 4), bz[k][:, :, None]).reshape(n_pts, 4, 4)
              for k in range(3)]
        cyz = {(j, k): np.matmul(cz[k], by[j][:, :, None])[:, :, 0]
               for j, k in ((0, 0), (1, 0), (2, 0), (0, 1), (1, 1), (0, 2))}

        def term(i: int, j: int, k: int) -> np.ndarray:
            return (cyz[j, k] * bx[i]).sum(axis=1)

        grad = np.stack([term(1, 0, 0), term(0, 1, 0), term(0, 0, 1)], axis=1)
        hess = np.empty((n_pts, 3, 3))
        for (a, b), order in {(0, 0): (2, 0, 0), (1, 1): (0, 2, 0), (2, 2): (0, 0, 2),
                              (0, 1): (1, 1, 0), (0, 2): (1, 0, 1),
                              (1, 2): (0, 1, 1)}.items():
            hess[:, a, b] = hess[:, b, a] = term(*order)
        return term(0, 0, 0), grad, hess

    def __call__(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(gradient (N, 3), Hessian (N, 3, 3))`` [1/m, 1/m^2] at world points ``(N, 3)``
        [m]."""
        fld = self._field
        p = (np.asarray(points, float).reshape(-1, 3) - self._t) @ self._R
        q = np.clip(p, fld.origin, fld.upper)
        free = (p > fld.origin) & (p < fld.upper)  # axes not clamped (dq/dp = 1)
        w = p - q
        sq = (w * w).sum(axis=1)
        value, gs, hs = self._spline(q)
        g_loc, h_loc = gs.copy(), hs.copy()
        out = sq > 0.0
        if out.any():
            m, delta = self._margin, self._delta
            pos = (value[out] > 0.0)[:, None]
            f = free[out].astype(float)
            u = np.where(pos[:, 0], value[out], 0.0)
            du = pos * f * gs[out]  # (K, 3)
            d2u = pos[:, :, None] * (f[:, :, None] * f[:, None, :]) * hs[out]
            wo, r = w[out], np.sqrt(sq[out] + delta ** 2)
            clamped = 1.0 - f
            F = u ** 2 + sq[out] + 2.0 * m * (r - delta) + 1e-30
            dF = 2.0 * u[:, None] * du + 2.0 * wo + 2.0 * m * wo / r[:, None]
            eye = np.eye(3)[None]
            d2F = (2.0 * du[:, :, None] * du[:, None, :] + 2.0 * u[:, None, None] * d2u
                   + 2.0 * clamped[:, :, None] * eye
                   + 2.0 * m * (clamped[:, :, None] * eye / r[:, None, None]
                                - wo[:, :, None] * wo[:, None, :] / r[:, None, None] ** 3))
            d = np.sqrt(F)
            g_loc[out] = dF / (2.0 * d[:, None])
            h_loc[out] = (d2F / (2.0 * d[:, None, None])
                          - dF[:, :, None] * dF[:, None, :] / (4.0 * d[:, None, None] ** 3))
        R = self._R
        return g_loc @ R.T, np.einsum("ij,njk,lk->nil", R, h_loc, R)


class FieldDerivativesCallback(ca.Callback):
    """:class:`FieldDerivatives` as a CasADi Function of a fixed number of points: ``(3,
    n) world points -> (3, n) gradients, (9, n) Hessians`` (each 3 x 3, column-major).
    Not differentiable (its outputs are data to derivative blocks). Keep a reference while
    any Function built from it is in use (:meth:`FieldDerivatives.function` does)."""

    def __init__(self, name: str, derivatives: FieldDerivatives, n_points: int) -> None:
        ca.Callback.__init__(self)
        self._derivatives, self._n = derivatives, int(n_points)
        self.construct(name, {})

    def get_n_in(self) -> int:
        return 1

    def get_n_out(self) -> int:
        return 2

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(3, self._n)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(3 if i == 0 else 9, self._n)

    def eval(self, arg: list) -> list:
        grad, hess = self._derivatives(np.asarray(arg[0]).T)
        return [grad.T, hess.reshape(-1, 9).T]
