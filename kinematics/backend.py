"""Operations that work on NumPy values and CasADi symbols alike.

The kinematic core is written once against this module. NumPy inputs broadcast
elementwise (so a whole batch of configurations evaluates in one call) and return NumPy
arrays; CasADi ``SX``/``MX``/``DM`` inputs return CasADi expressions.

Matrices are assembled from nested lists of scalar entries: ``matrix(rows)`` returns an
array of shape ``(..., R, C)`` for NumPy (the batch axes first) and an ``R x C`` CasADi
matrix for symbols.

CasADi is never imported here: a value can only be a CasADi object once CasADi is in
``sys.modules``, so :func:`is_symbolic` looks there, and only the symbolic branches ask for
the module (:func:`casadi_module`). NumPy work (``tentacle check``, the vectorised
kinematics) thus runs without loading CasADi.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from types import ModuleType
from typing import Any

import numpy as np


def _symbol_types() -> tuple[type, ...]:
    """CasADi's matrix types if CasADi is (fully) imported, else ``()``."""
    ca = sys.modules.get("casadi")
    dm = getattr(ca, "DM", None)  # None while casadi is still half-imported
    return () if dm is None else (ca.SX, ca.MX, dm)


def is_symbolic(*values: Any) -> bool:
    """True if any value is a CasADi SX, MX or DM object (never imports CasADi)."""
    types = _symbol_types()
    return bool(types) and any(isinstance(v, types) for v in values)


def casadi_module() -> ModuleType:
    """The CasADi module, imported on first call (a symbolic branch needs it)."""
    import casadi as ca

    return ca


def sin(x: Any) -> Any:
    return casadi_module().sin(x) if is_symbolic(x) else np.sin(x)


def cos(x: Any) -> Any:
    return casadi_module().cos(x) if is_symbolic(x) else np.cos(x)


def sqrt(x: Any) -> Any:
    return casadi_module().sqrt(x) if is_symbolic(x) else np.sqrt(x)


def atan2(y: Any, x: Any) -> Any:
    return casadi_module().atan2(y, x) if is_symbolic(y, x) else np.arctan2(y, x)


def fmax(a: Any, b: Any) -> Any:
    return casadi_module().fmax(a, b) if is_symbolic(a, b) else np.maximum(a, b)


def fmin(a: Any, b: Any) -> Any:
    return casadi_module().fmin(a, b) if is_symbolic(a, b) else np.minimum(a, b)


def where(cond: Any, if_true: Any, if_false: Any) -> Any:
    """Select elementwise. Both branches are evaluated: keep both finite."""
    if is_symbolic(cond, if_true, if_false):
        return casadi_module().if_else(cond, if_true, if_false)
    return np.where(cond, if_true, if_false)


def matrix(rows: Sequence[Sequence[Any]]) -> Any:
    """Assemble a matrix from a nested list of scalar entries (see module docstring)."""
    flat = [e for row in rows for e in row]
    if is_symbolic(*flat):
        ca = casadi_module()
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
        return casadi_module().vertcat(*entries)
    if all(np.ndim(e) == 0 for e in entries):
        return np.array(entries, dtype=float)
    arrays = np.broadcast_arrays(*[np.asarray(e, dtype=float) for e in entries])
    return np.stack(arrays, axis=-1)


def matmul(a: Any, b: Any) -> Any:
    """Matrix product, batched over leading axes for NumPy."""
    if is_symbolic(a, b):
        return casadi_module().mtimes(a, b)
    return np.matmul(a, b)


def asin(x: Any) -> Any:
    return casadi_module().asin(x) if is_symbolic(x) else np.arcsin(x)
