"""The numpy route: the problem at each pose, the closed forms by QR, the QP and the LP by
face enumeration (HiGHS past :data:`MAX_CANDIDATES`), and the acceptance test."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import jax
import numpy as np

from .. import _soa as s
from .._soa import Mat, Vec
from ..model import Robot
from ..multibody import (
    cable_rows,
    force_bounds,
    frame_motion,
    inverse_dynamics,
)
from ._tolerances import (
    BOUND_RTOL,
    CHUNK_FLOATS,
    GRAM_DET_MIN,
    MAX_CANDIDATES,
    QR_RANK_RTOL,
    WRENCH_RTOL,
)


def problem(
    robot: Robot, q: jax.Array, qd: jax.Array, qdd: jax.Array, ext: jax.Array
) -> tuple[Mat, Vec, list[jax.Array], list[jax.Array]]:
    """At poses ``q (d, B)`` with speeds, accelerations and external wrenches ``(d, B)``:
    A = -L^T (d x m entries), the wrench ``M qdd + C + G + w_ext`` (d) and the force
    bounds (m each) of eq. (1), entries over the batch: A and the wrench from one pass of
    the frames' derivatives (:func:`cablecap.multibody.frame_motion`)."""
    qs = list(q)
    motion = frame_motion(robot, qs)
    _, rows = cable_rows(robot, qs, motion)
    a = [[s.neg(row[i]) for row in rows] for i in range(robot.dof)]
    need = inverse_dynamics(robot, qs, list(qd), list(qdd), motion)
    wrench = [s.add(n, e) for n, e in zip(need, list(ext), strict=True)]
    lo, hi = force_bounds(robot, qs)
    return a, wrench, lo, hi


def problem_last(
    robot: Robot, q: jax.Array, qd: jax.Array, qdd: jax.Array, ext: jax.Array
) -> dict[str, jax.Array]:
    """:func:`problem` as arrays: a ``(d, m, B)``, wrench ``(d, B)``, f_min, f_max ``(m, B)``."""
    a, wrench, lo, hi = problem(robot, q, qd, qdd, ext)
    like = q[0]
    return {
        "a": s.stack_mat(a, like),
        "wrench": s.stack(wrench, like),
        "f_min": s.stack(lo, like),
        "f_max": s.stack(hi, like),
    }


def accept(
    a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray, f: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Forces within rounding of their bounds are clipped onto them; the pose is feasible
    when they then produce the wrench to :data:`WRENCH_RTOL`. The others become NaN."""
    scale = np.maximum(np.abs(lo), np.abs(hi)).max(-1, initial=0.0)
    tol = BOUND_RTOL * scale[:, None]
    with np.errstate(invalid="ignore"):
        inside = np.all((f >= lo - tol) & (f <= hi + tol), axis=-1)
    f = np.clip(f, lo, hi)
    residual = np.linalg.norm(np.einsum("ndm,nm->nd", a, np.nan_to_num(f)) - w, axis=-1)
    reach = np.linalg.norm(a, axis=1).max(-1, initial=0.0) * scale
    feasible = inside & (residual <= WRENCH_RTOL * (np.linalg.norm(w, axis=-1) + reach))
    f[~feasible] = np.nan
    return f, feasible, np.where(feasible, residual, np.nan)


# ---------------------------------------------------------------------------------------------
# Closed forms (Pott 2009, 2014): least-squares steps towards the mid-range forces
# ---------------------------------------------------------------------------------------------


def _nearest(a: np.ndarray, w: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The point of ``a f = w`` nearest ``target`` (n, m): ``target + a^+ (w - a target)``.
    Zero columns of ``a`` (cables taken out) get no change."""
    gap = w - np.einsum("ndm,nm->nd", a, target)
    return target + least_norm(a, gap, null=False)[0]


def closed_form(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Pott, Bruckmann, Mikelsons 2009: f = f_m + A^+ (w - A f_m), f_m the mid-range."""
    return _nearest(a, w, 0.5 * (lo + hi))


def improved_closed_form(
    a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> np.ndarray:
    """Pott 2014: while some free force is out of bounds, fix the most violated one at the
    bound it broke (its wrench moves to the right-hand side) and re-solve the closed form
    for the free cables; give up when fewer than d would be left free."""
    n, d, m = a.shape
    mid = 0.5 * (lo + hi)
    tol = BOUND_RTOL * np.maximum(np.abs(lo), np.abs(hi)).max(-1)
    free = np.ones((n, m), dtype=bool)
    f = _nearest(a, w, mid)
    for _ in range(m - d + 1):  # each pass fixes one cable of every pose still violating
        over, under = f - hi, lo - f
        worst = np.maximum(over, under).max(-1)
        todo = np.flatnonzero(worst > tol)
        if todo.size == 0:
            break
        up = over[todo].max(-1) > under[todo].max(-1)
        cable = np.where(up, over[todo].argmax(-1), under[todo].argmax(-1))
        free[todo, cable] = False
        f[todo, cable] = np.where(up, hi[todo, cable], lo[todo, cable])
        alive = free[todo].sum(-1) >= d
        f[todo[~alive]] = np.nan
        rows = todo[alive]
        if rows.size:
            keep = free[rows]
            a_free = a[rows] * keep[:, None, :]
            fixed = np.where(keep, 0.0, f[rows])
            rhs = w[rows] - np.einsum("ndm,nm->nd", a[rows], fixed)
            f[rows] = np.where(keep, _nearest(a_free, rhs, np.where(keep, mid[rows], 0.0)), fixed)
    return f


# ---------------------------------------------------------------------------------------------
# Closed forms in the compiled kernel: every pose's scalars as arrays over the batch
# ---------------------------------------------------------------------------------------------


def _faces(m: int, sizes: range) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per size k: the k-subsets of the m cables (K, k) and the 2^k choices of upper (True)
    or lower bound for each (2^k, k)."""
    out = []
    for k in sizes:
        subsets = list(itertools.combinations(range(m), k))
        ups = list(itertools.product((False, True), repeat=k))
        out.append(
            (
                np.array(subsets, dtype=np.intp).reshape(len(subsets), k),
                np.array(ups, dtype=bool).reshape(len(ups), k),
            )
        )
    return out


def face_count(m: int, sizes: range) -> int:
    return sum(math.comb(m, k) * 2**k for k in sizes)


def least_norm(
    a: np.ndarray, w: np.ndarray, null: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``f0 = A^+ w`` (n, m), the projector P onto null(A) (n, m, m; when ``null``, else
    left empty) and rank A (n,).

    From a QR factorization of A^T (four times cheaper than an SVD at these sizes: 3.7 vs
    13 us per 6 x 7 pose, measured): its last m - d columns of Q span null(A) orthonormally
    to rounding, whatever the conditioning. Poses whose R has a small diagonal entry (A
    nearly rank-deficient: QR does not reveal the rank) take the SVD."""
    n, d, m = a.shape
    f0, proj = np.empty((n, m)), np.empty((n, m, m) if null else (0, m, m))
    rank = np.full(n, d)
    svd = np.ones(n, dtype=bool)
    if m >= d:
        qmat, rmat = np.linalg.qr(np.swapaxes(a, 1, 2), mode="complete" if null else "reduced")
        diag = np.abs(np.diagonal(rmat[:, :d], axis1=1, axis2=2))
        svd = diag.min(-1) <= QR_RANK_RTOL * diag.max(-1)
        qr = ~svd
        top = qmat[qr, :, :d]
        # A = R^T Q1^T, so A^+ w = Q1 R^-T w
        f0[qr] = np.einsum(
            "nmk,nk->nm",
            top,
            np.linalg.solve(np.swapaxes(rmat[qr, :d], 1, 2), w[qr][..., None])[..., 0],
        )
        if null:  # the last m - d columns of Q span null(A)
            rest = qmat[qr, :, d:]
            proj[qr] = np.einsum("nmk,njk->nmj", rest, rest)
    if svd.any():
        u, sv, vt = np.linalg.svd(a[svd], full_matrices=False)
        # numpy's pinv cut-off: singular values below max(d, m) eps sigma_max are zero.
        kept = sv > max(d, m) * np.finfo(float).eps * sv[:, :1]
        inv = np.where(kept, 1.0 / np.where(kept, sv, 1.0), 0.0)
        rows = vt * kept[..., None]  # the row space of A, orthonormal
        f0[svd] = np.einsum("nkm,nk->nm", rows, inv * np.einsum("ndk,nd->nk", u, w[svd]))
        if null:
            proj[svd] = np.eye(m) - np.einsum("nkm,nkj->nmj", rows, rows)
        rank[svd] = kept.sum(-1)
    return f0, proj, rank


def _solve_gram(gram: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Whether each Gram matrix ``(..., k, k)`` is well-conditioned (determinant over
    :data:`GRAM_DET_MIN`), and ``gram^-1 rhs`` for ``rhs (..., k, s)`` (garbage where not).
    k = 1 and 2 (every face of the paper's robots) by formula, elementwise: a LAPACK call
    per face costs more than its arithmetic (measured 20 -> 8 us per planar pose)."""
    k = gram.shape[-1]
    if k == 1:
        det = gram[..., 0, 0]
        return det > GRAM_DET_MIN, rhs / np.where(det > GRAM_DET_MIN, det, 1.0)[..., None, None]
    if k == 2:
        g00, g01, g11 = gram[..., 0, 0], gram[..., 0, 1], gram[..., 1, 1]
        det = g00 * g11 - g01 * g01
        solid = det > GRAM_DET_MIN
        inv = 1.0 / np.where(solid, det, 1.0)
        r0, r1 = rhs[..., 0, :], rhs[..., 1, :]
        y0 = (g11[..., None] * r0 - g01[..., None] * r1) * inv[..., None]
        y1 = (g00[..., None] * r1 - g01[..., None] * r0) * inv[..., None]
        return solid, np.stack([y0, y1], axis=-2)
    solid = np.linalg.det(gram) > GRAM_DET_MIN
    return solid, np.linalg.solve(np.where(solid[..., None, None], gram, np.eye(k)), rhs)


def best_face(
    a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray, objective: str
) -> np.ndarray:
    """The feasible candidate of least objective (``"norm"``: ||f||^2, ``"sum"``: sum f)
    over the faces of the solution polytope; NaN where none is feasible."""
    n, d, m = a.shape
    f0, proj, rank = least_norm(a, w)
    top = m - int(rank.min())
    sizes = range(0, top + 1) if objective == "norm" else range(m - int(rank.max()), top + 1)
    tol = BOUND_RTOL * np.maximum(np.abs(lo), np.abs(hi)).max(-1, keepdims=True)
    floor, ceiling = (lo - tol)[:, None], (hi + tol)[:, None]
    best = np.full((n, m), np.inf)
    score = np.full(n, np.inf)
    for subsets, ups in _faces(m, sizes):
        k = subsets.shape[1]
        if k == 0:  # no force fixed: f0 itself
            cand, solid = f0[:, None, :], np.ones((n, 1), dtype=bool)
        else:
            gram = proj[:, subsets[:, :, None], subsets[:, None, :]]  # (n, K, k, k)
            bound = np.where(ups, hi[:, subsets][:, :, None, :], lo[:, subsets][:, :, None, :])
            gap = np.swapaxes(bound - f0[:, subsets][:, :, None, :], -1, -2)  # (n, K, k, 2^k)
            solid, y = _solve_gram(gram, gap)
            # P[S, :] = P[:, S]^T (P is symmetric): the steps of all 2^k sign choices at once
            cand = f0[:, None, None, :] + np.swapaxes(y, -1, -2) @ proj[:, subsets, :]
            # the fixed forces exactly at their bounds, not a rounding either side
            where = np.broadcast_to(subsets[None, :, None, :], bound.shape)
            np.put_along_axis(cand, where, bound, axis=-1)
            cand = cand.reshape(n, -1, m)
            solid = np.repeat(solid, len(ups), axis=1)
        inside = solid & ((cand >= floor) & (cand <= ceiling)).all(-1)
        value = np.einsum("nkm,nkm->nk", cand, cand) if objective == "norm" else cand.sum(-1)
        value = np.where(inside, value, np.inf)
        pick = value.argmin(-1)
        low = value[np.arange(n), pick]
        better = low < score
        score = np.where(better, low, score)
        best[better] = cand[better, pick[better]]
    best[~np.isfinite(score)] = np.nan
    return best


def _enumerated(objective: str) -> Callable[..., np.ndarray]:
    def solve(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        n, d, m = a.shape
        r = max(m - d, 0)  # the redundancy where A has full rank
        sizes = range(r + 1) if objective == "norm" else range(r, r + 1)
        count = face_count(m, sizes)
        if count > MAX_CANDIDATES:
            return _linprog(a, w, lo, hi) if objective == "sum" else _highs_qp(a, w, lo, hi)
        per = max(1, CHUNK_FLOATS // (count * m))
        out = [
            best_face(a[i : i + per], w[i : i + per], lo[i : i + per], hi[i : i + per], objective)
            for i in range(0, n, per)
        ]
        return np.concatenate(out)

    return solve


def _linprog(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """min sum f per pose by HiGHS (``scipy.optimize.linprog``), for robots too redundant to
    enumerate; NaN where the LP is infeasible."""
    from scipy.optimize import linprog

    out = np.full(lo.shape, np.nan)
    for k in range(a.shape[0]):
        res = linprog(
            np.ones(a.shape[2]),
            A_eq=a[k],
            b_eq=w[k],
            bounds=np.stack([lo[k], hi[k]], axis=-1),
            method="highs",
        )
        if res.status == 0:
            out[k] = res.x
    return out


def _highs_qp(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """min ||f||^2 per pose by HiGHS' QP solver (``highspy``), for robots too redundant to
    enumerate; NaN where the QP is infeasible."""
    import highspy  # lazily: only the most redundant robots need it

    n, d, m = a.shape
    solver = highspy.Highs()
    solver.setOptionValue("output_flag", False)
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = m, d
    lp.col_cost_ = np.zeros(m)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = np.arange(0, d * m + 1, d)
    lp.a_matrix_.index_ = np.tile(np.arange(d), m)
    hessian = highspy.HighsHessian()  # the identity: 1/2 f^T I f
    hessian.dim_, hessian.format_ = m, highspy.HessianFormat.kTriangular
    hessian.start_, hessian.index_, hessian.value_ = np.arange(m + 1), np.arange(m), np.ones(m)
    out = np.full((n, m), np.nan)
    for k in range(n):
        lp.col_lower_, lp.col_upper_ = lo[k], hi[k]
        lp.row_lower_ = lp.row_upper_ = w[k]
        lp.a_matrix_.value_ = a[k].T.ravel()
        solver.passModel(lp)
        solver.passHessian(hessian)
        solver.run()
        if solver.getModelStatus() == highspy.HighsModelStatus.kOptimal:
            out[k] = solver.getSolution().col_value
    return out


SOLVERS: dict[str, Callable[..., np.ndarray]] = {
    "min_norm": _enumerated("norm"),
    "min_sum": _enumerated("sum"),
    "closed_form": closed_form,
    "improved_closed_form": improved_closed_form,
}
