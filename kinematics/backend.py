"""Operations that work on NumPy values and CasADi symbols alike.

The kinematic core is written once against this module. NumPy inputs broadcast
elementwise (so a whole batch of configurations evaluates in one call) and return NumPy
arrays; CasADi ``SX``/``MX``/``DM`` inputs return CasADi expressions.

Matrices are assembled from nested lists of scalar entries: ``matrix(rows)`` returns an
array of shape ``(..., R, C)`` for NumPy (the batch axes first) and an ``R x C`` CasADi
matrix for symbols.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

_CASADI_TYPES = (ca.SX, ca.MX, ca.DM)


def is_symbolic(*values: Any) -> bool:
    """True if any value is a CasADi SX, MX or DM object."""
    return any(isinstance(v, _CASADI_TYPES) for v in values)


def sin(x: Any) -> Any:
    return ca.sin(x) if is_symbolic(x) else np.sin(x)


def cos(x: Any) -> Any:
    return ca.cos(x) if is_symbolic(x) else np.cos(x)


def sqrt(x: Any) -> Any:
    return ca.sqrt(x) if is_symbolic(x) else np.sqrt(x)


def atan2(y: Any, x: Any) -> Any:
    return ca.atan2(y, x) if is_symbolic(y, x) else np.arctan2(y, x)


def fmax(a: Any, b: Any) -> Any:
    return ca.fmax(a, b) if is_symbolic(a, b) else np.maximum(a, b)


def fmin(a: Any, b: Any) -> Any:
    return ca.fmin(a, b) if is_symbolic(a, b) else np.minimum(a, b)


def where(cond: Any, if_true: Any, if_false: Any) -> Any:
    """Select elementwise. Both branches are evaluated: keep both finite."""
    if is_symbolic(cond, if_true, if_false):
        return ca.if_else(cond, if_true, if_false)
    return np.where(cond, if_true, if_false)


def matrix(rows: Sequence[Sequence[Any]]) -> Any:
    """Assemble a matrix from a nested list of scalar entries (see module docstring)."""
    flat = [e for row in rows for e in row]
    if is_symbolic(*flat):
        return ca.vertcat(*[ca.horzcat(*row) for row in rows])
    if all(np.ndim(e) == 0 for e in flat):  # one matrix: skip the broadcasting machinery
        return np.array(rows, dtype=float)
    arrays = np.broadcast_arrays(*[np.asarray(e, dtype=float) for e in flat])
    shape = arrays[0].shape
    out = np.stack(arrays, axis=-1)
    return out.reshape((*shape, len(rows), len(rows[0])))


def vector(entries: Sequence[Any]) -> Any:
    """Assemble a vector: ``(..., N)`` for NumPy, an ``N x 1`` CasADi column for symbols."""
    if is_symbolic(*entries):
        return ca.vertcat(*entries)
    if all(np.ndim(e) == 0 for e in entries):
        return np.array(entries, dtype=float)
    arrays = np.broadcast_arrays(*[np.asarray(e, dtype=float) for e in entries])
    return np.stack(arrays, axis=-1)


def matmul(a: Any, b: Any) -> Any:
    """Matrix product, batched over leading axes for NumPy."""
    if is_symbolic(a, b):
        return ca.mtimes(a, b)
    return np.matmul(a, b)


def asin(x: Any) -> Any:
    return ca.asin(x) if is_symbolic(x) else np.arcsin(x)
