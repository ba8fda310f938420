"""Differentiable CasADi signed distances of the primitive obstacle shapes.

Each function maps world points to a smooth *lower bound* of the exact signed distance of
:mod:`planner.geometry.sdf` (negative inside), for the optimiser:

    exact - SMOOTH_SPREAD * eps  <=  smooth  <=  exact          (every point)

The non-smooth operations of the exact SDFs are replaced by smooth majorants with a
length scale ``eps`` [m]: ``|x| -> sqrt(x^2 + eps^2)`` (at most ``eps`` larger),
``max(x, 0) -> (x + sqrt(x^2 + eps^2)) / 2`` (at most ``eps / 2`` larger), the largest of
``m`` values by a log-sum-exp of temperature ``eps`` (at most ``eps log m`` larger),
``min(x, 0) -> (x - sqrt(x^2 + eps^2)) / 2`` (at most ``eps / 2`` smaller). Each formula's
worst overestimate (:func:`overestimate`) is then subtracted, so the result never exceeds
the exact distance; it is at most ``SMOOTH_SPREAD * eps`` below it. Every expression is
infinitely differentiable, also at the centre, on axes and on the medial surfaces.

The unshifted form is also an upper bound of the exact distance, so ``exact <= smooth +
overestimate(kind)``: a kind's spread is its overestimate. Only the box rule
``|relu(d)| + min(max(d), 0)`` needs an argument, as its smooth minimum is low by up to
``eps / 2``. With ``s(y) = (y + sqrt(y^2 + eps^2)) / 2`` the smooth relu and ``s(y) +
smooth_min0(y) = y``: the smooth excesses ``d'`` are ``>= d``, their smooth maximum ``M >=
m = max(d')`` and ``smooth_min0`` increases, so the form is ``>= |s(d')| + smooth_min0(m)
>= s(m) + smooth_min0(m) = m >= max(d)``, the exact value inside. Outside, with ``r =
relu(d)``, ``c_i = s(d_i) - r_i >= 0`` and ``k`` the largest excess: ``|s(d')| >= |r + c|
>= |r| + (r . c) / |r| >= |r| + c_k`` (``c_i`` falls as ``d_i`` grows, and ``sum r_i >=
|r|``), while ``smooth_min0(M) >= smooth_min0(d_k) = -c_k``.

Obstacle data enter as CasADi values (``DM`` or symbols: parameters of an NLP), so one
built solver serves every scene with the same kinds of obstacles:

- ``pose``: ``(12,)`` -- the rotation ``R_world_shape`` column-major (9) then the
  translation (3) [m] (:func:`pose_params`);
- ``dims``: ``(3,)`` -- box half extents; sphere ``(radius, 0, 0)``; cylinder and capsule
  ``(radius, half length, 0)`` [m] (:func:`shape_params`).

:func:`generic_distance` covers all four kinds with one formula (one slot of the trajectory
NLP can then hold an obstacle of any kind, :mod:`planner.nlp.slots`): every primitive is a
box of half extents ``(a, b, c)`` swept by a disc of radius ``r`` in its local ``xy``
plane and then by a ball of radius ``rho``: box ``(a, b, c, 0, 0)``, sphere ``(0, 0, 0, 0,
R)``, capsule ``(0, 0, h, 0, R)``, cylinder ``(0, 0, h, R, 0)`` (:func:`generic_params`).
Its exact signed distance: with ``q = (|x| - a, |y| - b)``, the rounded rectangle's
``d2 = |max(q, 0)| + min(max(q), 0) - r``; extruded, ``w = (d2, |z| - c)``, ``d = |max(w,
0)| + min(max(w), 0) - rho`` (exact for these convex shapes, inside too).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from planner.geometry.shapes import Box, Capsule, Cylinder, Shape, Sphere, pose_matrix

#: Default smoothing length [m].
DEFAULT_EPS = 2e-4
#: ``exact - smooth <= SMOOTH_SPREAD * eps`` for every kind (box: 1.5 sqrt(3) + 1 + log 3
#: + 1/2 < 5.5; the others are smaller).
SMOOTH_SPREAD = 5.5
#: Obstacle kinds with an analytic distance here, in the order the NLP groups them.
PRIMITIVE_KINDS = ("box", "sphere", "cylinder", "capsule")
#: Parameters per obstacle: pose (12) and dims (3).
N_SHAPE_PARAMS = 15
#: Parameters of the kind-generic form: pose (12) and ``(a, b, c, r, rho)`` (5).
N_GENERIC_PARAMS = 17
#: Smoothing length [m] of :func:`generic_distance` (its bound is looser than the typed
#: forms', so a smaller length keeps the spread near theirs: ``GENERIC_SPREAD * GENERIC_EPS``
#: = 0.96 mm against the box's 1.1 mm at :data:`DEFAULT_EPS`).
GENERIC_EPS = 1e-4
#: ``exact - generic <= GENERIC_SPREAD * eps`` (see :func:`generic_overestimate`; the
#: unshifted form undershoots by at most ``eps``: each of its two smooth minima by
#: ``eps / 2``, the inner one passed on by the outer form, a quadrant's signed distance,
#: monotone and 1-Lipschitz).
GENERIC_SPREAD = 9.6


def kind_of(shape: Shape) -> str:
    """``"box" | "sphere" | "cylinder" | "capsule" | "mesh"``."""
    return type(shape).__name__.lower()


def pose_params(shape: Shape) -> np.ndarray:
    """``(12,)``: ``R_world_shape`` column-major, then the translation [m]."""
    T = pose_matrix(shape.pose)
    return np.concatenate([T[:3, :3].ravel(order="F"), T[:3, 3]])


def shape_params(shape: Shape) -> np.ndarray:
    """``(15,)``: :func:`pose_params` then the dims (see the module docstring) [m]."""
    if isinstance(shape, Box):
        dims = 0.5 * np.asarray(shape.size, float)
    elif isinstance(shape, Sphere):
        dims = np.array([shape.radius, 0.0, 0.0])
    elif isinstance(shape, Cylinder | Capsule):
        dims = np.array([shape.radius, 0.5 * shape.length, 0.0])
    else:
        raise TypeError(f"no analytic distance for {type(shape).__name__}")
    return np.concatenate([pose_params(shape), dims])


def generic_params(shape: Shape) -> np.ndarray:
    """``(17,)``: :func:`pose_params` then ``(a, b, c, r, rho)`` [m] of the kind-generic form
    (module docstring)."""
    if isinstance(shape, Box):
        dims = np.r_[0.5 * np.asarray(shape.size, float), 0.0, 0.0]
    elif isinstance(shape, Sphere):
        dims = np.array([0.0, 0.0, 0.0, 0.0, shape.radius])
    elif isinstance(shape, Capsule):
        dims = np.array([0.0, 0.0, 0.5 * shape.length, 0.0, shape.radius])
    elif isinstance(shape, Cylinder):
        dims = np.array([0.0, 0.0, 0.5 * shape.length, shape.radius, 0.0])
    else:
        raise TypeError(f"no analytic distance for {type(shape).__name__}")
    return np.concatenate([pose_params(shape), dims])


# ---- smooth building blocks (exact - bound <= value, see module docstring) ----
def smooth_abs(x: Any, eps: float) -> Any:
    """``sqrt(x^2 + eps^2)``: in ``[|x|, |x| + eps]``."""
    return ca.sqrt(x * x + eps * eps)


def smooth_relu(x: Any, eps: float) -> Any:
    """In ``[max(x, 0), max(x, 0) + eps/2]``."""
    return 0.5 * (x + ca.sqrt(x * x + eps * eps))


def smooth_min0(x: Any, eps: float) -> Any:
    """In ``[min(x, 0) - eps/2, min(x, 0)]``."""
    return 0.5 * (x - ca.sqrt(x * x + eps * eps))


def smooth_max(values: list[Any], eps: float) -> Any:
    """Log-sum-exp of temperature ``eps``: in ``[max, max + eps log m]`` (stabilised)."""
    m = values[0]
    for v in values[1:]:
        m = ca.fmax(m, v)  # shift only: the result does not depend on it
    total = 0.0
    for v in values:
        total += ca.exp((v - m) / eps)
    return m + eps * ca.log(total)


def _box_sd(d: list[Any], eps: float,
            maximum: Callable[[list[Any], float], Any] = smooth_max) -> Any:
    """Smooth ``|max(d, 0)| + min(max(d), 0)`` for the per-axis excesses ``d``, with the
    smooth ``maximum`` of them."""
    outside = ca.sqrt(sum(smooth_relu(v, eps) ** 2 for v in d) + 1e-30)
    return outside + smooth_min0(maximum(d, eps), eps)


def overestimate(kind: str, eps: float) -> float:
    """Largest amount [m] the unshifted smooth form of ``kind`` exceeds the exact one."""
    # Box and cylinder: every excess d_i grows by <= eps (smooth |.|), so the norm of the
    # smooth relus grows by <= 1.5 eps sqrt(m), the largest excess by <= eps + eps log m.
    if kind == "box":
        return eps * (1.5 * math.sqrt(3.0) + 1.0 + math.log(3.0))
    if kind == "sphere":
        return eps
    if kind == "cylinder":
        return eps * (1.5 * math.sqrt(2.0) + 1.0 + math.log(2.0))
    if kind == "capsule":  # |z| (eps) + relu (eps/2) + the norm's eps
        return eps * 2.5
    raise ValueError(f"no analytic distance for {kind!r}")


# ---- the distances ----
def local_point(p: Any, pose: Any) -> Any:
    """World point ``p`` (3x1) in the shape frame: ``R^T (p - t)``."""
    R = ca.reshape(pose[:9], 3, 3)
    return ca.mtimes(R.T, p - pose[9:12])


def primitive_distance(kind: str, p: Any, pose: Any, dims: Any, eps: float = DEFAULT_EPS
                       ) -> Any:
    """Smooth lower bound [m] of the signed distance from world point ``p`` (3x1) to a
    primitive of ``kind`` with parameters ``pose`` (12) and ``dims`` (3)."""
    x = local_point(p, pose)
    if kind == "box":
        d = [smooth_abs(x[i], eps) - dims[i] for i in range(3)]
        value = _box_sd(d, eps)
    elif kind == "sphere":
        value = ca.sqrt(ca.sumsqr(x) + eps * eps) - dims[0]
    elif kind == "cylinder":
        rho = ca.sqrt(x[0] ** 2 + x[1] ** 2 + eps * eps)
        value = _box_sd([rho - dims[0], smooth_abs(x[2], eps) - dims[1]], eps)
    elif kind == "capsule":
        beyond = smooth_relu(smooth_abs(x[2], eps) - dims[1], eps)
        value = ca.sqrt(x[0] ** 2 + x[1] ** 2 + beyond ** 2 + eps * eps) - dims[0]
    else:
        raise ValueError(f"no analytic distance for {kind!r}")
    return value - overestimate(kind, eps)


def smooth_max2(values: list[Any], eps: float) -> Any:
    """Of two ``values`` ``(a, b)``: ``(a + b + sqrt((a - b)^2 + eps^2)) / 2``, in
    ``[max(a, b), max(a, b) + eps/2]`` (cheaper than :func:`smooth_max`'s exponentials,
    and tighter for two values)."""
    a, b = values
    return 0.5 * (a + b + ca.sqrt((a - b) ** 2 + eps * eps))


def generic_overestimate(eps: float) -> float:
    """Largest amount [m] the unshifted smooth generic form exceeds the exact one.

    ``|.|`` grows each ``q`` and ``w_2`` by ``<= eps``; the relus add ``eps / 2``, so the
    rectangle's norm grows by ``<= 1.5 sqrt(2) eps`` and its smooth ``min(max(q), 0)`` by
    ``<= 1.5 eps``: ``d2`` by ``delta2 = eps (1.5 sqrt(2) + 1.5)``. Then the norm of
    ``(relu(d2), relu(w_2))`` grows by ``<= |(delta2 + eps/2, 1.5 eps)|`` and the last
    smooth minimum by ``<= delta2 + eps/2`` (every step is monotone and 1-Lipschitz in
    each argument)."""
    delta2 = eps * (1.5 * math.sqrt(2.0) + 1.5)
    return math.hypot(delta2 + 0.5 * eps, 1.5 * eps) + delta2 + 0.5 * eps


def generic_distance(p: Any, prm: Any, eps: float = GENERIC_EPS) -> Any:
    """Smooth lower bound [m] of the signed distance from world point ``p`` (3x1) to the
    primitive of kind-generic parameters ``prm`` (17, :func:`generic_params`):
    ``exact - GENERIC_SPREAD * eps <= value <= exact``."""
    x = local_point(p, prm[:12])
    a, b, c, r, rho = (prm[12 + i] for i in range(5))
    d2 = _box_sd([smooth_abs(x[0], eps) - a, smooth_abs(x[1], eps) - b], eps, smooth_max2) - r
    value = _box_sd([d2, smooth_abs(x[2], eps) - c], eps, smooth_max2) - rho
    return value - generic_overestimate(eps)


def distance_function(kind: str, eps: float = DEFAULT_EPS) -> ca.Function:
    """Named ``casadi.Function`` ``sd_<kind>(p[3], pose[12], dims[3]) -> d`` [m]."""
    p = ca.SX.sym("p", 3)
    pose = ca.SX.sym("pose", 12)
    dims = ca.SX.sym("dims", 3)
    return ca.Function(f"sd_{kind}", [p, pose, dims],
                       [primitive_distance(kind, p, pose, dims, eps)],
                       ["p", "pose", "dims"], ["d"])


def shape_distance_function(shape: Shape, eps: float = DEFAULT_EPS) -> ca.Function:
    """``casadi.Function`` ``p[3] -> d`` [m] of one primitive ``shape`` (data baked in)."""
    kind = kind_of(shape)
    params = shape_params(shape)
    p = ca.SX.sym("p", 3)
    d = primitive_distance(kind, p, ca.DM(params[:12]), ca.DM(params[12:]), eps)
    return ca.Function(f"sd_{shape.name}", [p], [d], ["p"], ["d"])
