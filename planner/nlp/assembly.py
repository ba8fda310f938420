"""The trajectory NLP's derivatives, assembled from small per-configuration blocks.

IPOPT needs the constraint Jacobian and the Hessian of the Lagrangian ``lam_f grad^2 f +
sum_r lam_r grad^2 g_r`` (upper triangle) at every iteration. CasADi derives both from the
whole expression graph by colouring, which costs many sweeps of the graph per evaluation
(the Hessian costs orders of magnitude more than the constraints themselves). The NLP's
structure makes that unnecessary:

* every configuration (waypoint ``i``, or the midpoint of waypoints ``i`` and ``i + 1``)
  has its own rows, depending only on its ``z`` and its efforts ``e``: one small block
  per configuration (Jacobian ``rows x (3n + nx)``, Hessian ``(3n + nx)^2``, in their
  structural sparsity), from one SX function mapped over all of them. A midpoint's ``z`` is
  ``(z_i + z_{i+1}) / 2``: its Jacobian enters the columns of ``z_i`` and ``z_{i+1}`` with
  weight 1/2, its Hessian the four blocks of ``i, i + 1`` with 1/4 (``z``-``e`` with 1/2);
* the cost is a sum over segments of a function of ``(z_i, z_{i+1})`` (path, tip and
  actuator travel: one ``(6n)^2`` block per segment) plus a constant quadratic
  (smoothness, effort regularisation); the step rows ``|z_{i+1} - z_i|^2 <= step^2`` have
  the Jacobian ``2 (z_{i+1} - z_i)`` and the Hessian ``2 [[I, -I], [-I, I]]``; the travel
  rows ``|p_j(z_{i+1}) - p_j(z_i)|^2`` are segment blocks like the cost's.

:class:`Scatter` adds every block's nonzeros into the global sparse matrix with one
constant sparse matrix product. The first waypoint (the start) is a parameter, not a
variable: its columns are dropped. Both results equal CasADi's own derivatives (a test
compares them at random points and multipliers, with and without a mesh obstacle).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from scipy.sparse import coo_matrix


@dataclass
class Scatter:
    """A sparse ``(n_rows, n_cols)`` MX assembled as a constant linear map of registered
    value vectors: entry ``(r, c)`` is the sum of ``weight * values[local]`` over the
    entries added there. ``upper``: a symmetric matrix kept as its upper triangle (entries
    below the diagonal are reflected). Index ``-1`` marks a column or row that is not a
    variable: such entries are dropped."""

    n_rows: int
    n_cols: int
    upper: bool = False
    _key: list[np.ndarray] = field(default_factory=list)
    _local: list[np.ndarray] = field(default_factory=list)
    _weight: list[np.ndarray] = field(default_factory=list)
    _values: list[Any] = field(default_factory=list)
    _size: int = 0

    def add_values(self, values: Any) -> int:
        """Register the structural nonzeros of ``values`` (column-major); returns their
        offset."""
        offset = self._size
        self._values.append(ca.vec(values.nz[:]) if values.nnz() else ca.MX(0, 1))
        self._size += values.nnz()
        return offset

    def add_entries(self, local: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                    weight: float | np.ndarray = 1.0) -> None:
        """Add ``weight * values[local]`` at ``(rows, cols)``."""
        local, rows, cols = (np.asarray(a, dtype=np.int64).ravel() for a in (local, rows, cols))
        weight = np.broadcast_to(np.asarray(weight, float), local.shape)
        keep = (rows >= 0) & (cols >= 0)
        rows, cols = rows[keep], cols[keep]
        if self.upper:
            rows, cols = np.minimum(rows, cols), np.maximum(rows, cols)
        self._key.append(cols * self.n_rows + rows)  # column-major, as CasADi stores
        self._local.append(local[keep])
        self._weight.append(weight[keep])

    def add_blocks(self, values: Any, block: ca.Sparsity, count: int, place: Any) -> None:
        """Register ``values``, ``count`` blocks side by side with sparsity ``block`` each
        (a mapped Function's output), and call ``place(c, local_rows, local_cols,
        local_index)`` for every block ``c`` with the block's nonzero triplets and their
        indices into the registered values; ``place`` adds the entries."""
        offset = self.add_values(values)
        r, c = (np.asarray(a) for a in block.get_triplet())
        nnz = block.nnz()
        for k in range(count):
            place(k, r, c, offset + k * nnz + np.arange(nnz))

    def add_constant(self, H: np.ndarray, scale: Any) -> None:
        """Add ``scale * H`` for a constant ``(n_rows, n_cols)`` matrix ``H`` (symmetric,
        only its upper triangle read, when ``upper``)."""
        r, c = np.nonzero(np.triu(H) if self.upper else H)
        if r.size:
            offset = self.add_values(ca.MX(scale * ca.DM(H[r, c])))
            self.add_entries(offset + np.arange(r.size), r, c)

    def matrix(self) -> Any:
        keys = np.concatenate(self._key)
        unique, slot = np.unique(keys, return_inverse=True)
        S = coo_matrix((np.concatenate(self._weight), (slot, np.concatenate(self._local))),
                       shape=(unique.size, self._size)).tocsc()
        nz = ca.mtimes(ca.DM(S), ca.vertcat(*self._values))
        rows, cols = unique % self.n_rows, unique // self.n_rows
        sp = ca.Sparsity.triplet(self.n_rows, self.n_cols, rows.tolist(), cols.tolist())
        return ca.MX(sp, nz)  # keys sorted column-major: the sparsity's own order


def block_jacobian(fn: ca.Function, name: str | None = None) -> ca.Function:
    """``(v, *params) -> d rows / d v`` (SX, structural sparsity) of ``fn: (v, *params) ->
    rows`` with ``v`` its first input; named ``name`` (default ``jac_<fn>``)."""
    ins = [ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
    return ca.Function(name or f"jac_{fn.name()}", ins, [ca.jacobian(fn(*ins), ins[0])])


def block_hessian(fn: ca.Function, name: str | None = None) -> ca.Function:
    """``(v, *params, lam) -> lam^T grad^2 rows(v)`` (SX, structural sparsity, both
    triangles) of ``fn: (v, *params) -> rows`` with ``v`` its first input; named ``name``
    (default ``hess_<fn>``)."""
    ins = [ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
    rows = fn(*ins)
    lam = ca.SX.sym("lam", rows.numel())
    H, _ = ca.hessian(ca.dot(lam, rows), ins[0])
    return ca.Function(name or f"hess_{fn.name()}", [*ins, lam], [H])


@dataclass(frozen=True)
class TrajectoryLayout:
    """Where the trajectory NLP keeps its variables and rows.

    Variables: ``z_1 .. z_{K-1}`` (``3n`` each, row-major ``(n, 3)``), then the efforts
    at waypoints ``1 .. K-1`` and at the ``K-1`` midpoints (``nx`` each). Rows: the inner
    configurations' rows (waypoints ``1 .. K-2``, then midpoints ``0 .. K-2``; ``inner``
    each), the final waypoint's (``last``), then the ``K-1`` step rows, then ``travel``
    travel rows per segment (segment-major).
    """

    K: int
    n: int
    nx: int
    inner: int
    last: int
    travel: int

    @property
    def n_vars(self) -> int:
        return (self.K - 1) * 3 * self.n + 2 * (self.K - 1) * self.nx

    @property
    def n_rows(self) -> int:
        return self.n_inner_configs * self.inner + self.last + (self.K - 1) * (1 + self.travel)

    @property
    def n_inner_configs(self) -> int:
        return 2 * self.K - 3

    def z(self, i: int) -> np.ndarray:
        """Variable indices of ``z_i`` (``-1`` for the fixed start, ``i = 0``)."""
        m = 3 * self.n
        return np.full(m, -1) if i == 0 else (i - 1) * m + np.arange(m)

    def e_way(self, i: int) -> np.ndarray:
        return (self.K - 1) * 3 * self.n + (i - 1) * self.nx + np.arange(self.nx)

    def e_mid(self, i: int) -> np.ndarray:
        return (self.K - 1) * (3 * self.n + self.nx) + i * self.nx + np.arange(self.nx)

    def config_columns(self, c: int) -> tuple[np.ndarray, np.ndarray, float]:
        """Inner configuration ``c`` (0-based: waypoints ``1 .. K-2``, then midpoints):
        ``(columns of v, second z columns or empty, z weight)``; a midpoint's ``z`` columns
        are those of both of its waypoints, each with weight 1/2."""
        if c < self.K - 2:
            return np.r_[self.z(c + 1), self.e_way(c + 1)], np.zeros(0, int), 1.0
        i = c - (self.K - 2)
        return np.r_[self.z(i), self.e_mid(i)], self.z(i + 1), 0.5


@dataclass(frozen=True)
class DerivativeBlocks:
    """The per-configuration derivative blocks (:func:`block_jacobian`,
    :func:`block_hessian`) of the inner configurations' rows and of the final one's, in
    this order; built once per NLP and mapped over the configurations (and compiled when
    asked, :mod:`planner.nlp.compiled`: same inputs, outputs and values)."""

    jac_inner: ca.Function
    jac_last: ca.Function
    hess_inner: ca.Function
    hess_last: ca.Function

    @classmethod
    def of(cls, inner: ca.Function, last: ca.Function) -> DerivativeBlocks:
        return cls(block_jacobian(inner), block_jacobian(last), block_hessian(inner),
                   block_hessian(last))

    def functions(self) -> tuple[ca.Function, ...]:
        return (self.jac_inner, self.jac_last, self.hess_inner, self.hess_last)


@dataclass(frozen=True)
class TrajectoryParts:
    """The Functions and symbols the trajectory NLP's derivatives are assembled from.

    ``blocks``: the derivative blocks of the rows ``(v, slots, *params, *data) -> rows`` of
    an inner / the final configuration, ``v = (z row-major (3n,), e (nx,))``;
    ``segment_hessian``: the Hessian block (:func:`block_hessian`) of ``(z_i, z_{i+1})
    (6n,) -> cost``, the terms coupling neighbouring waypoints (weights included);
    ``travel_jacobian``, ``travel_hessian``: the blocks of ``(z_i, z_{i+1}) (6n,) ->
    (travel,)``, the travel rows' function; ``constant``: ``(n_vars, n_vars)`` Hessian of
    the cost's constant quadratic terms; ``flat``: the ``K`` flat configurations (the
    start, a parameter, first);
    ``e_way``, ``e_mid``: the effort variables; ``slots``: the input of the rows that
    follows ``v`` and differs between configurations (parameters, a column per inner
    configuration, and the final one's column); ``params``: the further inputs of the rows
    shared by every configuration. ``jac_data``, ``hess_data`` (both or neither): ``V (nv,
    c) -> [d_1 (., c), .., d_k (., c)]``, inputs of the rows after ``params`` that depend
    on the configuration (such as local models of costly terms, differentiated in place of
    them), for ``c`` configurations at once (a column each), evaluated at every
    configuration for the Jacobian / the Hessian."""

    layout: TrajectoryLayout
    blocks: DerivativeBlocks
    segment_hessian: ca.Function
    travel_jacobian: ca.Function
    travel_hessian: ca.Function
    constant: np.ndarray
    flat: list[Any]
    e_way: list[Any]
    e_mid: list[Any]
    slots: tuple[Any, Any]
    params: list[Any]
    jac_data: Callable[[Any], list[Any]] | None = None
    hess_data: Callable[[Any], list[Any]] | None = None

    def _data(self, fn: Callable[[Any], list[Any]] | None) -> tuple[list[Any], list[Any]]:
        """``fn`` at the inner configurations (one column each) and at the last one."""
        if fn is None:
            return [], []
        return fn(self._inner_args()), fn(self._last_arg())

    def _inner_args(self) -> Any:
        L, flat = self.layout, self.flat
        return ca.horzcat(
            *[ca.vertcat(flat[c], self.e_way[c - 1]) for c in range(1, L.K - 1)],
            *[ca.vertcat(0.5 * (flat[i] + flat[i + 1]), self.e_mid[i]) for i in range(L.K - 1)])

    def _last_arg(self) -> Any:
        return ca.vertcat(self.flat[self.layout.K - 1], self.e_way[self.layout.K - 2])


def trajectory_jacobian(parts: TrajectoryParts) -> Any:
    """The trajectory NLP's constraint Jacobian ``(n_rows, n_vars)`` (sparse MX)."""
    L = parts.layout
    K, m, count = L.K, 3 * L.n, L.n_inner_configs
    acc = Scatter(L.n_rows, L.n_vars)
    blocks = parts.blocks
    jac_in = blocks.jac_inner
    block = jac_in.sparsity_out(0)

    def place_inner(c: int, r: np.ndarray, col: np.ndarray, local: np.ndarray) -> None:
        cols, second, w = L.config_columns(c)
        rows = c * L.inner + r
        is_z = col < m
        acc.add_entries(local, rows, cols[col], np.where(is_z, w, 1.0))
        if second.size:
            acc.add_entries(local[is_z], rows[is_z], second[col[is_z]], w)

    data_in, data_last = parts._data(parts.jac_data)
    acc.add_blocks(jac_in.map(count)(parts._inner_args(), parts.slots[0], *parts.params,
                                     *data_in), block,
                   count, place_inner)
    jac_last = blocks.jac_last
    row0, cols = count * L.inner, np.r_[L.z(K - 1), L.e_way(K - 1)]
    acc.add_blocks(jac_last(parts._last_arg(), parts.slots[1], *parts.params, *data_last),
                   jac_last.sparsity_out(0), 1,
                   lambda _, r, col, local: acc.add_entries(local, row0 + r, cols[col]))
    # step rows |z_{i+1} - z_i|^2: 2 (z_{i+1} - z_i) and its negative
    diffs = ca.vertcat(*[2.0 * (parts.flat[i + 1] - parts.flat[i]) for i in range(K - 1)])
    off = acc.add_values(ca.densify(diffs))
    for i in range(K - 1):
        row, local = np.full(m, row0 + L.last + i), off + i * m + np.arange(m)
        acc.add_entries(local, row, L.z(i + 1), 1.0)
        acc.add_entries(local, row, L.z(i), -1.0)
    # travel rows: one (travel, 6n) block per segment, over (z_i, z_{i+1})
    jac_travel = parts.travel_jacobian
    travel0 = row0 + L.last + K - 1

    def place_travel(i: int, r: np.ndarray, col: np.ndarray, local: np.ndarray) -> None:
        acc.add_entries(local, travel0 + i * L.travel + r, np.r_[L.z(i), L.z(i + 1)][col])

    acc.add_blocks(jac_travel.map(K - 1)(_segment_args(parts)), jac_travel.sparsity_out(0),
                   K - 1, place_travel)
    return acc.matrix()


def _segment_args(parts: TrajectoryParts) -> Any:
    """``(6n, K - 1)``: ``(z_i, z_{i+1})`` of every segment, a column each."""
    flat = parts.flat
    return ca.horzcat(*[ca.vertcat(flat[i], flat[i + 1]) for i in range(parts.layout.K - 1)])


def trajectory_hessian(parts: TrajectoryParts, lam_f: Any, lam_g: Any) -> Any:
    """The upper triangle of the trajectory NLP's Lagrangian Hessian (sparse MX) for
    IPOPT's multipliers ``lam_f`` (cost) and ``lam_g`` (rows)."""
    L = parts.layout
    K, m, count = L.K, 3 * L.n, L.n_inner_configs
    acc = Scatter(L.n_vars, L.n_vars, upper=True)
    blocks = parts.blocks
    hess_in = blocks.hess_inner

    def place_inner(c: int, r: np.ndarray, col: np.ndarray, local: np.ndarray) -> None:
        keep = r <= col  # each symmetric pair once (reflected into the upper triangle)
        r, col, local = r[keep], col[keep], local[keep]
        cols, second, w = L.config_columns(c)
        zr, zc = r < m, col < m
        weight = np.where(zr & zc, w * w, np.where(zr | zc, w, 1.0))
        acc.add_entries(local, cols[r], cols[col], weight)
        if second.size:  # a midpoint: the same block for the second waypoint's z
            both, anyz = zr & zc, zr | zc
            rr = np.where(zr, second[np.minimum(r, m - 1)], cols[r])
            cc = np.where(zc, second[np.minimum(col, m - 1)], cols[col])
            acc.add_entries(local[anyz], rr[anyz], cc[anyz], weight[anyz])  # (b, b), (b, e)
            # cross blocks (a, b) and (b, a) of the z-z part
            acc.add_entries(local[both], cols[r[both]], second[col[both]], w * w)
            off = both & (r != col)
            acc.add_entries(local[off], second[r[off]], cols[col[off]], w * w)

    lam_in = ca.reshape(lam_g[:count * L.inner], L.inner, count)
    data_in, data_last = parts._data(parts.hess_data)
    acc.add_blocks(hess_in.map(count)(parts._inner_args(), parts.slots[0], *parts.params,
                                      *data_in, lam_in),
                   hess_in.sparsity_out(0), count, place_inner)
    hess_last = blocks.hess_last
    lam_last = lam_g[count * L.inner:count * L.inner + L.last]
    cols = np.r_[L.z(K - 1), L.e_way(K - 1)]

    def place_last(_: int, r: np.ndarray, col: np.ndarray, local: np.ndarray) -> None:
        keep = r <= col
        acc.add_entries(local[keep], cols[r[keep]], cols[col[keep]])

    acc.add_blocks(hess_last(parts._last_arg(), parts.slots[1], *parts.params, *data_last,
                             lam_last),
                   hess_last.sparsity_out(0), 1, place_last)
    # step rows: lam_i |z_{i+1} - z_i|^2
    first = count * L.inner + L.last
    off = acc.add_values(ca.densify(2.0 * lam_g[first:first + K - 1]))
    for i in range(K - 1):
        za, zb, loc = L.z(i), L.z(i + 1), np.full(m, off + i)
        acc.add_entries(loc, za, za, 1.0)
        acc.add_entries(loc, zb, zb, 1.0)
        acc.add_entries(loc, za, zb, -1.0)
    # cost: segment blocks and the constant quadratic; travel rows: segment blocks too
    hess_seg, hess_travel = parts.segment_hessian, parts.travel_hessian
    Zab = _segment_args(parts)

    def place_segment(i: int, r: np.ndarray, col: np.ndarray, local: np.ndarray) -> None:
        glob = np.r_[L.z(i), L.z(i + 1)]
        keep = r <= col
        acc.add_entries(local[keep], glob[r[keep]], glob[col[keep]])

    acc.add_blocks(hess_seg.map(K - 1)(Zab, lam_f), hess_seg.sparsity_out(0), K - 1,
                   place_segment)
    travel0, T = first + K - 1, L.travel
    lam_travel = ca.reshape(lam_g[travel0:travel0 + T * (K - 1)], T, K - 1)
    acc.add_blocks(hess_travel.map(K - 1)(Zab, lam_travel), hess_travel.sparsity_out(0), K - 1,
                   place_segment)
    acc.add_constant(parts.constant, lam_f)
    return acc.matrix()
