"""The compiled route, one program per robot structure: the normal equations on a unit
diagonal by an unrolled Cholesky, the closed forms and the faces, pose by pose, batch last."""

from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .. import _soa as s
from .._soa import Mat, Scalar, Vec
from ..model import Robot
from ..multibody import (
    is_dense,
)
from ._numpy import (
    face_count,
    problem,
)
from ._tolerances import (
    BOUND_RTOL,
    GRAM_DET_MIN,
    NORMAL_COND_MAX,
    WRENCH_RTOL,
)


def is_fused(robot: Robot) -> bool:
    """Whether the closed forms run in the compiled kernel: A A^T can be positive definite
    (m >= d), and d small enough to unroll its factorization (the dense robots,
    :data:`cablecap.multibody.DENSE_DOF`, take the numpy path)."""
    return robot.n_cables >= robot.dof and not is_dense(robot.dof)


def gram(cols: Sequence[Sequence[Scalar]]) -> Mat:
    """The lower triangle of ``cols cols^T`` (d x d, entries above the diagonal 0.0)."""
    d = len(cols)
    return [[s.dot(cols[i], cols[j]) if j <= i else 0.0 for j in range(d)] for i in range(d)]


def _lower_inverse(low: Mat) -> Mat:
    """The inverse of a lower-triangular matrix (d x d), row by row:
    ``X_ij = -(sum_{j <= k < i} L_ik X_kj) / L_ii``."""
    d = len(low)
    inv: Mat = [[0.0] * d for _ in range(d)]
    for i in range(d):
        diag = 1.0 / jnp.asarray(low[i][i])
        inv[i][i] = diag
        for j in range(i):
            inv[i][j] = s.neg(
                s.mul(s.total([s.mul(low[i][k], inv[k][j]) for k in range(j, i)]), diag)
            )
    return inv


class NormalEquations(NamedTuple):
    """A factorization of the normal equations ``G y = b``, G = A K A^T (d x d): the
    Jacobi scaling ``scale`` (d, 1 / sqrt(G_ii)), the inverse ``inv`` of the Cholesky
    factor of the scaled ``S G S`` (unit diagonal), and ``solid (B,)``, whether the scaled
    matrix's condition number is at most :data:`NORMAL_COND_MAX`."""

    scale: Vec
    inv: Mat
    solid: jax.Array

    def solve(self, b: Vec) -> Vec:
        """``G^-1 b`` (d entries): ``S X^T X S b``, X = :attr:`inv`; each stage
        materialized, as every entry of the next reads it (see :func:`cablecap._soa.barrier`)."""
        d = len(b)
        scaled = s.barrier([s.mul(x, c) for x, c in zip(b, self.scale, strict=True)])
        z = s.barrier([s.dot(self.inv[i][: i + 1], scaled[: i + 1]) for i in range(d)])
        y = [s.dot([self.inv[i][j] for i in range(j, d)], z[j:]) for j in range(d)]
        out: Vec = s.barrier([s.mul(c, x) for c, x in zip(self.scale, y, strict=True)])
        return out


def normal_equations(gram: Mat) -> NormalEquations:
    """:class:`NormalEquations` of the symmetric ``gram`` (lower triangle read).

    Scaling G to a unit diagonal (the rows of A to unit norm, which leaves the solutions of
    A f = w as they are) brings its condition number within a factor d of the best over
    diagonal scalings (van der Sluis); a cable robot's A mixes forces and moments, whose
    rows differ in scale by the platform's size. The scaled matrix's eigenvalues sum to d,
    so its condition number is at most ``d ||X||_F^2`` (X the inverse factor,
    ``||G^-1||_2 <= ||X||_F^2``): a bound read off the factor the solve uses anyway."""
    d = len(gram)
    roots = [1.0 / jnp.sqrt(jnp.asarray(gram[i][i])) for i in range(d)]
    scale: Vec = list(roots)
    unit: Mat = [
        [
            1.0 if i == j else s.mul(s.mul(gram[i][j], scale[i]), scale[j]) if j < i else 0.0
            for j in range(d)
        ]
        for i in range(d)
    ]
    inv = _lower_inverse(s.barrier(s.cholesky(unit)))
    bound = d * s.as_array(s.total([s.mul(x, x) for row in inv for x in row]), roots[0])
    # NaN (a zero row, or a matrix not positive definite) compares False: not solid.
    return s.barrier(NormalEquations(scale, inv, bound <= NORMAL_COND_MAX))


def _nearest_point(
    a: Mat, cols: Sequence[Sequence[Scalar]], normal: NormalEquations, g: Sequence[Scalar], w: Vec
) -> Vec:
    """The point of ``A f = w`` nearest ``g`` (m entries) moving only the columns kept in
    ``cols`` (A's, the others 0.0): ``f = g + cols^T G^-1 (w - A g)``, G = cols cols^T
    factored in ``normal``."""
    gap = [s.sub(wi, s.dot(row, g)) for wi, row in zip(w, a, strict=True)]
    y = normal.solve(gap)
    out: Vec = s.barrier([s.add(gc, s.dot([col[c] for col in cols], y)) for c, gc in enumerate(g)])
    return out


def _first_max(values: Sequence[jax.Array]) -> tuple[jax.Array, jax.Array]:
    """The largest of the entries and the index of its first occurrence, as numpy's
    ``max`` and ``argmax`` along the cables (NaN propagates into the maximum)."""
    best, index = values[0], jnp.zeros(values[0].shape, jnp.int32)
    for c, v in enumerate(values[1:], 1):
        index = jnp.where(v > best, c, index)
        best = jnp.maximum(best, v)
    return best, index


def closed_last(
    robot: Robot, q: jax.Array, qd: jax.Array, qdd: jax.Array, ext: jax.Array, method: str
) -> dict[str, jax.Array]:
    """:func:`closed_form` or :func:`improved_closed_form`, then :func:`accept`, at poses
    ``q (d, B)`` (speeds, accelerations, external wrenches ``(d, B)``): forces ``(m, B)``,
    feasible, residual ``(B,)``, the wrench ``(d, B)``, and ``exact (B,)``, False where a
    factorization was not trustworthy (the pose is to be solved again by numpy)."""
    a, w, lo, hi = s.barrier(problem(robot, q, qd, qdd, ext))
    like = q[0]
    d, m = robot.dof, robot.n_cables
    mid = [0.5 * (x + y) for x, y in zip(lo, hi, strict=True)]
    tol = BOUND_RTOL * bound_scale(lo, hi)
    normal = normal_equations(gram(a))
    f, exact = _nearest_point(a, a, normal, mid, w), normal.solid
    if method == "improved_closed_form":
        free = [jnp.ones(like.shape, bool)] * m
        # Each pass fixes one cable of every pose still violating, so a pose in pass p has
        # m - p free cables: fewer than d in the last pass, which only gives up (NaN) on
        # the poses still violating, as fewer than d cables cannot produce a wrench of R^d.
        for fixed in range(1, m - d + 2):
            over_max, over_at = _first_max([x - y for x, y in zip(f, hi, strict=True)])
            under_max, under_at = _first_max([x - y for x, y in zip(lo, f, strict=True)])
            todo = jnp.maximum(over_max, under_max) > tol
            if fixed > m - d:
                f = [jnp.where(todo, jnp.nan, fc) for fc in f]
                break
            up = over_max > under_max
            cable = jnp.where(up, over_at, under_at)
            hit = [todo & (cable == c) for c in range(m)]
            free = [fr & ~h for fr, h in zip(free, hit, strict=True)]
            f = [
                jnp.where(h, jnp.where(up, y, x), fc)
                for h, x, y, fc in zip(hit, lo, hi, f, strict=True)
            ]
            cols = [[jnp.where(fr, x, 0.0) for x, fr in zip(row, free, strict=True)] for row in a]
            normal = normal_equations(gram(cols))
            target = [jnp.where(fr, mc, fc) for fr, mc, fc in zip(free, mid, f, strict=True)]
            moved = _nearest_point(a, cols, normal, target, w)
            f = [jnp.where(todo, x, fc) for x, fc in zip(moved, f, strict=True)]
            exact = exact & ~(todo & ~normal.solid)
    return accepted(a, w, lo, hi, f, exact)


def bound_scale(lo: Sequence[jax.Array], hi: Sequence[jax.Array]) -> jax.Array:
    """The pose's largest bound in magnitude ``(B,)``: :func:`accept`'s scale (its rounding
    allowance is :data:`BOUND_RTOL` of it)."""
    return functools.reduce(
        jnp.maximum, [jnp.maximum(jnp.abs(x), jnp.abs(y)) for x, y in zip(lo, hi, strict=True)]
    )


def accepted(
    a: Mat,
    w: Vec,
    lo: Sequence[jax.Array],
    hi: Sequence[jax.Array],
    forces: Sequence[Scalar],
    exact: jax.Array,
) -> dict[str, jax.Array]:
    """:func:`accept` entry by entry on the ``forces`` (m entries) of the problem
    ``(a, w, lo, hi)``: forces within rounding of their bounds clipped onto them, the pose
    feasible when they produce the wrench to :data:`WRENCH_RTOL`. Returns the kernels'
    outputs: forces ``(m, B)`` (NaN where infeasible), feasible, residual, ``exact``
    ``(B,)`` and the wrench ``(d, B)``. A pose with a NaN row of A (a zero-length cable)
    has NaN normal equations, so it is not ``exact``: the numpy route flags it."""
    scale = bound_scale(lo, hi)
    f = [s.as_array(x, scale) for x in forces]
    like = f[0]
    tol = BOUND_RTOL * scale
    inside = functools.reduce(
        jnp.logical_and,
        [(fc >= x - tol) & (fc <= y + tol) for fc, x, y in zip(f, lo, hi, strict=True)],
    )
    f = [jnp.clip(fc, x, y) for fc, x, y in zip(f, lo, hi, strict=True)]
    safe = [jnp.where(jnp.isnan(fc), 0.0, fc) for fc in f]
    miss = [s.sub(s.dot(row, safe), wi) for row, wi in zip(a, w, strict=True)]
    residual = jnp.sqrt(s.as_array(s.dot(miss, miss), like))
    size = jnp.sqrt(s.as_array(s.dot(w, w), like))
    column = jnp.sqrt(
        functools.reduce(
            jnp.maximum, [s.as_array(s.dot(col, col), like) for col in zip(*a, strict=True)]
        )
    )
    feasible = inside & (residual <= WRENCH_RTOL * (size + column * scale))
    return {
        "forces": jnp.stack([jnp.where(feasible, fc, jnp.nan) for fc in f]),
        "feasible": feasible,
        "residual": jnp.where(feasible, residual, jnp.nan),
        "wrench": s.stack(w, like),
        "exact": exact,
    }


# ---------------------------------------------------------------------------------------------
# Exact QP and LP by face enumeration (see the module's docstring)
# ---------------------------------------------------------------------------------------------


#: The most faces per pose (sum over k <= m - d of C(m, k) 2^k for the QP) that the
#: compiled kernel enumerates, each unrolled in its program: the 8-cable spatial robots
#: (6 DoF, 8 cables) need 129, the paper's 33 and 15. More redundant robots, and faces of
#: more than 2 fixed forces, are enumerated by numpy.
FUSED_FACES = 256


def faces_fused(robot: Robot) -> bool:
    """Whether ``"min_norm"`` and ``"min_sum"`` run in the compiled kernel: a cable-only
    robot that the closed forms' kernel takes (:func:`fused`), at most 2 redundant cables
    (every face's Gram matrix 1 x 1 or 2 x 2, solved by formula) and at most
    :data:`FUSED_FACES` faces."""
    m, r = robot.n_cables, robot.n_cables - robot.dof
    return (
        is_fused(robot)
        and not robot.joint_actuators
        and r <= 2
        and face_count(m, range(r + 1)) <= FUSED_FACES
    )


def faces_last(
    robot: Robot, q: jax.Array, qd: jax.Array, qdd: jax.Array, ext: jax.Array, objective: str
) -> dict[str, jax.Array]:
    """:func:`best_face` (``objective`` ``"norm"`` or ``"sum"``), then :func:`accept`, at
    poses ``q (d, B)`` (speeds, accelerations, external wrenches ``(d, B)``); the outputs
    of :func:`accepted`, ``exact`` False where the normal equations were not trustworthy.

    f0 = A^+ w and the projector P onto null(A) come from the normal equations' factor
    (:func:`normal_equations`): with ``B = X S A``, ``A^T (A A^T)^-1 A = B^T B``, so
    ``P = I - B^T B``. A face fixing the forces S at bounds b_S has the point
    ``f = f0 + P[:, S] y``, ``P[S, S] y = b_S - f0_S`` (1 x 1 or 2 x 2, by formula), and
    the objective ``||f0||^2 + y . (b_S - f0_S)`` (f0 is orthogonal to null(A)) or
    ``sum f0 + y . (1^T P)_S``; it counts where its Gram matrix is regular
    (:data:`GRAM_DET_MIN`) and its point lies within the bounds. The faces are scanned in
    numpy's order, the first least kept: the single forces all at once, the pairs in a
    loop (one compiled body, not C(m, 2) unrolled ones: seconds of compilation, not a
    minute), and only the winner's forces are formed."""
    a, w, lo, hi = s.barrier(problem(robot, q, qd, qdd, ext))
    d, m = robot.dof, robot.n_cables
    like = q[0]
    normal = normal_equations(gram(a))
    scaled = [[s.mul(c, x) for x in row] for c, row in zip(normal.scale, a, strict=True)]
    rows = [
        [s.dot(normal.inv[i][: i + 1], [scaled[k][c] for k in range(i + 1)]) for c in range(m)]
        for i in range(d)
    ]
    y0 = normal.solve(w)
    f0 = s.stack([s.dot([row[c] for row in a], y0) for c in range(m)], like)  # (m, B)
    b = s.stack_mat(rows, like)  # (d, m, B)
    proj = jnp.eye(m)[:, :, None] - jnp.einsum("icn,ien->cen", b, b)  # (m, m, B)
    bounds = jnp.stack([s.stack(lo, like), s.stack(hi, like)])  # (2, m, B): lower, upper
    tol = BOUND_RTOL * bound_scale(lo, hi)
    floor, ceiling = bounds[0] - tol, bounds[1] + tol
    if objective == "norm":
        base, sizes = jnp.sum(f0 * f0, axis=0), range(m - d + 1)
    else:
        base, sizes = jnp.sum(f0, axis=0), range(m - d, m - d + 1)
    weight = jnp.sum(proj, axis=0)  # (m, B): 1^T P, the LP's gain per unit step
    diag = jnp.diagonal(proj, axis1=0, axis2=1).T  # (m, B)
    cables = jnp.arange(m)

    def inside(cand: jax.Array, fixed: jax.Array) -> jax.Array:
        """Whether candidates ``(..., m, B)`` lie within the bounds, the cables ``fixed``
        (``(..., m, 1)``, broadcast) excepted: those sit on their bounds exactly."""
        slack = jnp.minimum(cand - floor, ceiling - cand)
        return jnp.min(jnp.where(fixed, jnp.inf, slack), axis=-2) >= 0

    def gain(step: jax.Array, gap: jax.Array, own: jax.Array) -> jax.Array:
        """The objective's change for a step along fixed cables' columns."""
        return step * (gap if objective == "norm" else own)

    def keep(
        best: jax.Array, index: jax.Array, value: jax.Array, first: int | jax.Array
    ) -> tuple[jax.Array, jax.Array]:
        """The running least ``best`` and its face ``index`` after the faces ``value``
        ``(k, B)`` numbered from ``first``: a face replaces only a strictly larger one."""
        low = jnp.min(value, axis=0)
        better = low < best
        face = (first + jnp.argmin(value, axis=0)).astype(index.dtype)
        return jnp.where(better, low, best), jnp.where(better, face, index)

    # Faces numbered in numpy's order: k = 0; k = 1 cable by cable, the lower bound first;
    # k = 2 the pairs in combinations order, their bounds in product order.
    best, index = jnp.full(like.shape, jnp.inf), jnp.zeros(like.shape, jnp.int32)
    if 0 in sizes:
        best = jnp.where(inside(f0, jnp.zeros((m, 1), bool)), base, jnp.inf)
    if 1 in sizes:
        solid = diag > GRAM_DET_MIN
        gap = bounds - f0  # (2, m, B)
        step = gap / jnp.where(solid, diag, 1.0)
        cand = f0 + proj[None] * step[:, :, None]  # [u, i, c]: cable i at bound u
        ok = solid & inside(cand, jnp.eye(m, dtype=bool)[:, :, None])
        value = jnp.where(ok, base + gain(step, gap, weight), jnp.inf)
        best, index = keep(best, index, jnp.swapaxes(value, 0, 1).reshape(2 * m, -1), 1)
    pairs = list(itertools.combinations(range(m), 2))
    ups = jnp.asarray(list(itertools.product((0, 1), repeat=2)))  # (4, 2)
    if 2 in sizes:
        table = jnp.asarray(pairs)

        def scan(p: jax.Array, carry: tuple[jax.Array, jax.Array]) -> tuple[jax.Array, jax.Array]:
            i, j = table[p, 0], table[p, 1]
            col_i, col_j = proj[i], proj[j]  # (m, B)
            pii, pjj, pij = col_i[i], col_j[j], col_i[j]
            det = pii * pjj - pij * pij
            solid = det > GRAM_DET_MIN
            inv = 1.0 / jnp.where(solid, det, 1.0)
            gap_i = bounds[ups[:, 0], i] - f0[i]  # (4, B)
            gap_j = bounds[ups[:, 1], j] - f0[j]
            y_i = (pjj * gap_i - pij * gap_j) * inv
            y_j = (pii * gap_j - pij * gap_i) * inv
            cand = f0 + col_i * y_i[:, None] + col_j * y_j[:, None]  # (4, m, B)
            ok = solid & inside(cand, ((cables == i) | (cables == j))[:, None])
            value = base + gain(y_i, gap_i, weight[i]) + gain(y_j, gap_j, weight[j])
            return keep(*carry, jnp.where(ok, value, jnp.inf), 1 + 2 * m + 4 * p)

        best, index = jax.lax.fori_loop(0, len(pairs), scan, (best, index))
    # The winner's forces from its fixed cables, in two slots (cable -1: slot unused).
    faces = [[(-1, 0), (-1, 0)]] + [[(i, u), (-1, 0)] for i in range(m) for u in (0, 1)]
    faces += [
        [(i, ui), (j, uj)] for i, j in pairs for ui, uj in itertools.product((0, 1), repeat=2)
    ]
    slots = jnp.asarray(faces)[index]  # (B, 2, 2): per slot its cable and bound

    def at(values: jax.Array, cable: jax.Array) -> jax.Array:
        """``values[cable]`` per pose, for values ``(m, ..., B)`` and cables ``(B,)``."""
        where = jnp.maximum(cable, 0).reshape(1, *[1] * (values.ndim - 2), -1)
        return jnp.take_along_axis(values, where, axis=0)[0]

    cable, upper = slots[:, :, 0].T, slots[:, :, 1].T  # (2, B) each
    fixed = [
        jnp.where(u == 1, at(bounds[1], c), at(bounds[0], c))
        for c, u in zip(cable, upper, strict=True)
    ]
    gaps = [jnp.where(c >= 0, x - at(f0, c), 0.0) for c, x in zip(cable, fixed, strict=True)]
    cols = [at(proj, c) for c in cable]  # (m, B): P's columns of the fixed cables
    p00, p11, p01 = at(diag, cable[0]), at(diag, cable[1]), at(cols[0], cable[1])
    two = cable[1] >= 0
    det = jnp.where(two, p00 * p11 - p01 * p01, p00)
    det = jnp.where(det > 0, det, 1.0)
    y = [
        jnp.where(two, p11 * gaps[0] - p01 * gaps[1], gaps[0]) / det,
        jnp.where(two, p00 * gaps[1] - p01 * gaps[0], 0.0) / det,
    ]
    f = f0 + cols[0] * y[0] + cols[1] * y[1]
    for c, x in zip(cable, fixed, strict=True):
        f = jnp.where(cables[:, None] == c, x, f)
    f = jnp.where(jnp.isfinite(best), f, jnp.nan)
    return accepted(a, w, lo, hi, list(f), normal.solid)
