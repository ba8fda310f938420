"""CasADi smooth distances vs the exact NumPy SDF, and their gradients vs differences."""

from __future__ import annotations

import itertools

import casadi as ca
import numpy as np
import pytest

from planner.geometry.sdf import signed_distance
from planner.geometry.shapes import Box, Capsule, Cylinder, Sphere, pose_tuple
from planner.nlp.distance import (
    DEFAULT_EPS,
    GENERIC_EPS,
    GENERIC_SPREAD,
    N_GENERIC_PARAMS,
    SMOOTH_SPREAD,
    distance_function,
    generic_distance,
    generic_overestimate,
    generic_params,
    kind_of,
    overestimate,
    shape_distance_function,
    shape_params,
)


def _pose(rng: np.random.Generator) -> tuple[float, ...]:
    a = rng.normal(size=3)
    ang = np.linalg.norm(a)
    k = a / ang
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    T = np.eye(4)
    T[:3, :3] = np.eye(3) + np.sin(ang) * K + (1 - np.cos(ang)) * K @ K
    T[:3, 3] = rng.uniform(-0.2, 0.2, 3)
    return pose_tuple(T)


SHAPES = [
    lambda pose: Box("b", (0.10, 0.06, 0.20), pose),
    lambda pose: Sphere("s", 0.05, pose),
    lambda pose: Cylinder("c", 0.04, 0.30, pose),
    lambda pose: Capsule("k", 0.03, 0.25, pose),
]


@pytest.mark.parametrize("make", SHAPES, ids=["box", "sphere", "cylinder", "capsule"])
def test_lower_bound_within_spread_of_exact(make) -> None:
    rng = np.random.default_rng(3)
    for _ in range(4):
        shape = make(_pose(rng))
        f = shape_distance_function(shape)
        T = np.array(shape.pose).reshape(4, 4)
        pts = T[:3, 3] + np.concatenate([rng.uniform(-0.3, 0.3, (300, 3)),
                                         rng.uniform(-0.05, 0.05, (300, 3))])
        exact = signed_distance(shape, pts)
        smooth = np.asarray(f.map(len(pts))(pts.T)).ravel()
        gap = exact - smooth
        assert gap.min() >= -1e-12, "never larger than the exact distance"
        assert gap.max() <= SMOOTH_SPREAD * DEFAULT_EPS
        # inside points exist and are negative too
        assert (exact < 0).any() and (smooth[exact < -0.01] < 0).all()


def _exact_gradient(shape, x: np.ndarray) -> tuple[np.ndarray, float]:
    """The gradient of the exact signed distance at world point ``x``, derived here by hand
    in the shape's frame (the unit vector from the nearest surface point, or the inward
    normal of the nearest face), and the distance ``margin`` [m] (a lower bound) from ``x``
    to where that gradient is not smooth (medial planes, the axis, the planes through the
    faces, edges and rims), where no smooth form can match it."""
    T = np.array(shape.pose).reshape(4, 4)
    R = T[:3, :3]
    p = R.T @ (x - T[:3, 3])

    def box_like(d: np.ndarray, dirs: list[np.ndarray]) -> tuple[np.ndarray, float]:
        """``|max(d, 0)| + min(max(d), 0)`` for excesses ``d`` whose gradients are ``dirs``."""
        margin = float(np.abs(d).min())
        if d.max() > 0:
            r = np.maximum(d, 0.0)
            g = sum(ri / np.linalg.norm(r) * u for ri, u in zip(r, dirs, strict=True))
        else:
            top = np.sort(d)
            margin = min(margin, float(top[-1] - top[-2]) / 2)
            g = dirs[int(np.argmax(d))]
        return g, margin

    if isinstance(shape, Sphere):
        g, margin = p / np.linalg.norm(p), float(np.linalg.norm(p))
    elif isinstance(shape, Box):
        half = 0.5 * np.asarray(shape.size, float)
        g, margin = box_like(np.abs(p) - half, [np.sign(p[i]) * np.eye(3)[i] for i in range(3)])
        margin = min(margin, float(np.abs(p).min()))
    elif isinstance(shape, Cylinder):
        rho = float(np.hypot(p[0], p[1]))
        radial = np.array([p[0], p[1], 0.0]) / rho
        g, margin = box_like(np.array([rho - shape.radius, abs(p[2]) - 0.5 * shape.length]),
                             [radial, np.sign(p[2]) * np.eye(3)[2]])
        margin = min(margin, rho, abs(float(p[2])))
    else:  # capsule: from the nearest point of its axis segment
        beyond = max(abs(p[2]) - 0.5 * shape.length, 0.0)
        v = np.array([p[0], p[1], np.sign(p[2]) * beyond])
        g = v / np.linalg.norm(v)
        margin = min(abs(abs(float(p[2])) - 0.5 * shape.length), float(np.linalg.norm(v)))
    return R @ g, margin


#: Points at least this far [m] (10 eps) from where the exact gradient is not smooth are
#: compared. At a distance ``m`` from it every smoothing ``sqrt(x^2 + eps^2)`` turns the
#: gradient by about ``(eps / m)^2 / 2`` (measured: at most 0.5 of it on these shapes), so
#: the tolerance is ``(eps / m)^2``: at most 1e-2, ten times below a 10 % error.
SMOOTH_MARGIN = 10 * DEFAULT_EPS


def _typed_gradient(shape) -> ca.Function:
    f = distance_function(kind_of(shape))
    prm = shape_params(shape)
    p = ca.SX.sym("p", 3)
    return ca.Function("g", [p], [ca.gradient(f(p, prm[:12], prm[12:]), p)])


def _gradient_points(shape, rng: np.random.Generator) -> np.ndarray:
    """30 points around the shape and 30 near its centre (inside points too)."""
    T = np.array(shape.pose).reshape(4, 4)
    return T[:3, 3] + np.concatenate([rng.uniform(-0.25, 0.25, (30, 3)),
                                      rng.uniform(-0.05, 0.05, (30, 3))])


def _assert_gradient_of_the_exact_field(shape, grad, points: np.ndarray) -> None:
    """``grad(x)`` against :func:`_exact_gradient` at every point at least
    :data:`SMOOTH_MARGIN` from its non-smooth set; inside and outside points are both
    compared (at least 5 of each, so the check is never vacuous)."""
    compared = {True: 0, False: 0}
    for x in points:
        ref, margin = _exact_gradient(shape, x)
        if margin < SMOOTH_MARGIN:
            continue
        np.testing.assert_allclose(np.asarray(grad(x)).ravel(), ref, rtol=0,
                                   atol=(DEFAULT_EPS / margin) ** 2 + 1e-9,
                                   err_msg=f"at {x}, {margin:.4f} m from a crease")
        compared[bool(signed_distance(shape, x[None])[0] < 0)] += 1
    assert min(compared.values()) >= 5, compared


@pytest.mark.parametrize("make", SHAPES, ids=["box", "sphere", "cylinder", "capsule"])
def test_gradient_matches_finite_differences(make) -> None:
    """CasADi's gradient of the smooth distance equals its own central differences, and,
    away from the exact field's creases, the gradient of the exact distance derived by hand
    (:func:`_exact_gradient`, itself checked here against central differences of the NumPy
    SDF): a unit vector along the right direction, for every kind."""
    rng = np.random.default_rng(5)
    shape = make(_pose(rng))
    kind = kind_of(shape)
    f = distance_function(kind)
    prm = shape_params(shape)
    g = _typed_gradient(shape)
    points = _gradient_points(shape, rng)
    h = 1e-6
    for x in points:
        grad = np.asarray(g(x)).ravel()
        fd = np.array([(float(f(x + h * e, prm[:12], prm[12:]))
                        - float(f(x - h * e, prm[:12], prm[12:]))) / (2 * h)
                       for e in np.eye(3)])
        assert np.all(np.isfinite(grad))
        np.testing.assert_allclose(grad, fd, atol=1e-5)
        ref, margin = _exact_gradient(shape, x)
        if margin >= SMOOTH_MARGIN:  # the hand derivation against the NumPy SDF
            exact_fd = np.array([(signed_distance(shape, (x + 1e-7 * e)[None])[0]
                                  - signed_distance(shape, (x - 1e-7 * e)[None])[0]) / 2e-7
                                 for e in np.eye(3)])
            np.testing.assert_allclose(ref, exact_fd, rtol=0, atol=1e-6)
    _assert_gradient_of_the_exact_field(shape, g, points)


@pytest.mark.parametrize("wrong", ["negated", "scaled", "local frame", "one axis dropped"])
@pytest.mark.parametrize("make", SHAPES, ids=["box", "sphere", "cylinder", "capsule"])
def test_the_gradient_check_rejects_a_wrong_gradient(make, wrong: str) -> None:
    """The comparison above fails for gradients that are wrong: the right one negated,
    scaled by 0.9, left in the shape's frame (the pose's rotation not applied) or with its
    largest world component dropped (the right one passes it, in the test above)."""
    rng = np.random.default_rng(5)
    shape = make(_pose(rng))
    g = _typed_gradient(shape)
    R = np.array(shape.pose).reshape(4, 4)[:3, :3]

    def bad(x: np.ndarray) -> np.ndarray:
        right = np.asarray(g(x)).ravel()
        if wrong == "negated":
            return -right
        if wrong == "scaled":
            return 0.9 * right
        if wrong == "local frame":
            return R.T @ right
        dropped = right.copy()
        dropped[np.argmax(np.abs(right))] = 0.0
        return dropped

    with pytest.raises(AssertionError):
        _assert_gradient_of_the_exact_field(shape, bad, _gradient_points(shape, rng))


def test_smooth_at_centre_and_axis() -> None:
    """The exact forms are not differentiable at the centre / on the axis: these are."""
    for make in SHAPES:
        shape = make(pose_tuple(np.eye(4)))
        f = distance_function(kind_of(shape))
        prm = shape_params(shape)
        p = ca.SX.sym("p", 3)
        H = ca.Function("H", [p], [ca.hessian(f(p, prm[:12], prm[12:]), p)[0]])
        assert np.all(np.isfinite(np.asarray(H(np.zeros(3)))))


# ---- the kind-generic form ----
def _generic(shape):
    p = ca.SX.sym("p", 3)
    prm = ca.SX.sym("prm", N_GENERIC_PARAMS)
    f = ca.Function("f", [p, prm], [generic_distance(p, prm)])
    return f, generic_params(shape)


def _probe_points(shape, rng: np.random.Generator) -> np.ndarray:
    """Random points near the shape, and points near its medial planes, axis, faces and
    edges in its own frame (where the smooth terms depart most from the exact ones)."""
    T = np.array(shape.pose).reshape(4, 4)
    ext = signed_distance(shape, T[:3, 3][None])[0]  # negative: the centre is inside
    near = rng.uniform(-0.3, 0.3, (2000, 3))
    flat = near.copy()
    flat[:500, 0] = rng.normal(0.0, 2e-4, 500)  # on a medial plane / the axis
    flat[500:1000, :2] = rng.normal(0.0, 2e-4, (500, 2))
    flat[1000:1500] *= abs(ext) / np.abs(flat[1000:1500]).max(axis=1, keepdims=True)
    local = np.concatenate([near, flat])
    return T[:3, 3] + local @ T[:3, :3].T


@pytest.mark.parametrize("make", SHAPES, ids=["box", "sphere", "cylinder", "capsule"])
def test_generic_form_is_a_lower_bound_within_its_spread(make) -> None:
    """One formula for every kind: never above the exact distance of :mod:`planner.geometry.sdf`,
    at most ``GENERIC_SPREAD * GENERIC_EPS`` below it, negative well inside."""
    rng = np.random.default_rng(8)
    for _ in range(3):
        shape = make(_pose(rng))
        f, prm = _generic(shape)
        pts = _probe_points(shape, rng)
        exact = signed_distance(shape, pts)
        smooth = np.asarray(f.map(len(pts))(pts.T, prm)).ravel()
        gap = exact - smooth
        assert gap.min() >= -1e-12
        assert gap.max() <= GENERIC_SPREAD * GENERIC_EPS
        assert (smooth[exact < -0.005] < 0).all()


@pytest.mark.parametrize("make", SHAPES, ids=["box", "sphere", "cylinder", "capsule"])
def test_generic_overestimate_bounds_the_unshifted_form_at_a_coarse_eps(make) -> None:
    """At eps = 1 cm, where the smoothing is visible everywhere near the shapes, the
    unshifted smooth form exceeds the exact distance by at most the proven overestimate
    and falls short of it by at most eps (the spread's other part)."""
    eps = 0.01
    rng = np.random.default_rng(12)
    p = ca.SX.sym("p", 3)
    prm = ca.SX.sym("prm", N_GENERIC_PARAMS)
    f = ca.Function("f", [p, prm], [generic_distance(p, prm, eps) + generic_overestimate(eps)])
    for _ in range(3):
        shape = make(_pose(rng))
        pts = _probe_points(shape, rng)
        excess = np.asarray(f.map(len(pts))(pts.T, generic_params(shape))).ravel() \
            - signed_distance(shape, pts)
        assert excess.max() <= generic_overestimate(eps)
        assert excess.min() >= -eps
    assert GENERIC_SPREAD * GENERIC_EPS >= generic_overestimate(GENERIC_EPS) + GENERIC_EPS


def _shell_points(shape, width: float, rng: np.random.Generator) -> np.ndarray:
    """Points within ``width`` [m] of the shape's surface (exact distance), drawn in its
    bounding box grown by ``width``, and around every corner of the box (and both rims of
    a cylinder) where the smooth terms of several axes meet."""
    T = np.array(shape.pose).reshape(4, 4)
    if isinstance(shape, Box):
        half = 0.5 * np.asarray(shape.size, float)
    elif isinstance(shape, Sphere):
        half = np.full(3, shape.radius)
    else:
        half = np.array([shape.radius, shape.radius, 0.5 * shape.length
                         + (shape.radius if isinstance(shape, Capsule) else 0.0)])
    corners = half * np.array(list(itertools.product((-1, 1), repeat=3)))
    if isinstance(shape, Cylinder):  # points on the two rims
        ang = rng.uniform(0.0, 2 * np.pi, 8)
        corners = np.c_[shape.radius * np.cos(ang), shape.radius * np.sin(ang),
                        np.repeat([-half[2], half[2]], 4)]
    local = np.concatenate([rng.uniform(-half - width, half + width, (6000, 3)),
                            np.repeat(corners, 200, axis=0)
                            + rng.uniform(-width, width, (200 * len(corners), 3))])
    pts = T[:3, 3] + local @ T[:3, :3].T
    return pts[np.abs(signed_distance(shape, pts)) <= width]


@pytest.mark.parametrize("make", SHAPES, ids=["box", "sphere", "cylinder", "capsule"])
def test_typed_overestimate_bounds_the_unshifted_form_at_a_coarse_eps(make) -> None:
    """At eps = 1 cm the typed smooth distance plus its kind's overestimate is never below
    the exact distance (the bound proven in planner.nlp.distance's docstring), and exceeds
    it by at most that overestimate (the smooth form itself never exceeds it): at the
    probe points and at points within 3 eps of the surface, corners and rims included."""
    eps = 0.01
    rng = np.random.default_rng(13)
    for _ in range(3):
        shape = make(_pose(rng))
        kind = kind_of(shape)
        f = distance_function(kind, eps)
        pts = np.concatenate([_probe_points(shape, rng), _shell_points(shape, 3 * eps, rng)])
        unshifted = np.asarray(f.map(len(pts))(pts.T, shape_params(shape)[:12],
                                               shape_params(shape)[12:])).ravel() \
            + overestimate(kind, eps)
        excess = unshifted - signed_distance(shape, pts)
        assert excess.min() >= -1e-12
        assert excess.max() <= overestimate(kind, eps) + 1e-12


@pytest.mark.parametrize("make", SHAPES, ids=["box", "sphere", "cylinder", "capsule"])
def test_generic_gradient_matches_finite_differences(make) -> None:
    rng = np.random.default_rng(9)
    shape = make(_pose(rng))
    f, prm = _generic(shape)
    p = ca.SX.sym("p", 3)
    g = ca.Function("g", [p], [ca.gradient(f(p, prm), p)])
    T = np.array(shape.pose).reshape(4, 4)
    h = 1e-7
    for x in T[:3, 3] + rng.uniform(-0.25, 0.25, (30, 3)):
        fd = np.array([(float(f(x + h * e, prm)) - float(f(x - h * e, prm))) / (2 * h)
                       for e in np.eye(3)])
        np.testing.assert_allclose(np.asarray(g(x)).ravel(), fd, atol=1e-5)
    # and the hand-derived gradient of the exact field (its eps is below DEFAULT_EPS)
    _assert_gradient_of_the_exact_field(shape, g, _gradient_points(shape, rng))


def test_generic_params_of_each_kind() -> None:
    """Box (a, b, c, 0, 0), sphere (0, 0, 0, 0, R), capsule (0, 0, h, 0, R), cylinder
    (0, 0, h, R, 0), after the pose."""
    pose = pose_tuple(np.eye(4))
    cases = [(Box("b", (0.1, 0.2, 0.3), pose), [0.05, 0.1, 0.15, 0, 0]),
             (Sphere("s", 0.04, pose), [0, 0, 0, 0, 0.04]),
             (Capsule("k", 0.03, 0.2, pose), [0, 0, 0.1, 0, 0.03]),
             (Cylinder("c", 0.02, 0.4, pose), [0, 0, 0.2, 0.02, 0])]
    for shape, dims in cases:
        prm = generic_params(shape)
        np.testing.assert_array_equal(prm[:9], np.eye(3).ravel())
        np.testing.assert_allclose(prm[12:], dims)
