"""Forward kinematics: the pose whose cable lengths best match measured ones.

The inverse kinematics, pose -> cable lengths, is :func:`cablecap.cable_lengths`. Its
inverse has no closed form for a general robot (several links, pulleys, more cables than
coordinates), so :func:`forward_kinematics` solves the nonlinear least-squares problem

    q* = argmin_q || l(q) - lengths ||^2

by Levenberg-Marquardt: at each iterate the Gauss-Newton step of the linearization
``l(q + h) ~ l(q) + L(q) h``, damped by ``(L^T L + mu D) h = -L^T r`` (Marquardt's
scaling, D the diagonal of L^T L; K. Madsen, H. B. Nielsen, O. Tingleff, "Methods for
non-linear least squares problems", 2nd ed., DTU 2004, Sec. 3.2, whose damping update is
used). ``l`` and ``L = dl/dq`` are the library's own: the cable segments of
:mod:`cablecap.multibody` and their forward-mode autodiff Jacobian
(:func:`cablecap.multibody.cable_jacobian`), the same function :func:`cablecap.cable_lengths`
and :attr:`cablecap.Dynamics.L` evaluate, so every joint type, multi-link robot, multi-segment
cable and base pulley is covered, with no second kinematics to keep in step.

The iteration is one compiled batch-last kernel per robot structure
(:mod:`cablecap._programs`): a ``lax.while_loop`` over the whole chunk of poses, each pose
with its own damping and a mask that freezes it once it has converged; the 6 x 6 (d x d)
normal equations are factored by an unrolled Cholesky (:func:`cablecap._soa.cholesky`),
elementwise over the batch.

With more cables than coordinates the answer is a least-squares fit. If the lengths carry
independent errors of standard deviation sigma, the fit's covariance to first order is the
Gauss-Newton ``sigma^2 (L^T L)^-1`` at the solution (``noise=sigma``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from numpy.typing import ArrayLike

from . import _soa as s
from ._batch import batched, check_batch, check_q
from ._errors import InputError
from ._jax import float64
from ._soa import Mat
from .joints import OWN_AXIS
from .model import Robot
from .multibody import cable_jacobian

Array = jax.Array

#: Iterations (Jacobian evaluations) per start, at most.
MAX_ITERATIONS = 100

#: A step no longer than this fraction of ``1 + max |q|`` (inf-norm) ends the iteration:
#: the pose is then known to about this precision. Below about 1e-10 the decrease of
#: ``||r||^2`` a step brings is lost in the rounding of the lengths, so a smaller step
#: carries no information the test could use.
STEP_TOL = 1e-12

#: Lengths matched to this fraction of ``1 + max length`` (every cable) end the iteration:
#: consistent lengths, fitted to rounding.
RESIDUAL_RTOL = 1e-14

#: A pose where the cosine between the residual and every column of L is at most this
#: is stationary (MINPACK's ``gtol`` test): a least-squares fit, or a local minimum of the
#: misfit, where steps no longer shrink fast enough for :data:`STEP_TOL` to see.
GRAD_TOL = 1e-8

#: A pose where the next step's predicted decrease of ``||r||^2`` is at most this fraction
#: of it has converged (MINPACK's ``ftol``): a step could not show a smaller one through
#: the rounding of the lengths (about 1e-16 ||r|| m^2).
FLAT_RTOL = 1e-10

#: The damping mu starts here (relative to D, Marquardt's scaling: a step 1e-3 shorter than
#: Gauss-Newton's along each coordinate's own scale).
MU_START = 1e-3

#: A small step counts as convergence only while mu is at most this: a step shortened by
#: heavy damping (a region of undefined lengths, a pose pushed against a singularity) is
#: stagnation, not convergence.
MU_CONVERGED = 1.0

#: A pose whose damping grows past this (every step rejected) has stalled: it stops,
#: not converged.
MU_MAX = 1e16

#: The largest turn (rad) of any angle in one step.
MAX_TURN = 0.5

#: Floor of Marquardt's D relative to its largest entry: a coordinate the lengths do not
#: see (L^T L singular) still gets a damped, finite step.
D_FLOOR = 1e-12

#: Two converged starts are one solution when their coordinates differ by at most this
#: (m or rad, inf-norm; periodic angles compared modulo 2 pi).
DISTINCT_TOL = 1e-6

#: L^T L with eigenvalues below this fraction of its largest is singular for the
#: covariance: the lengths do not determine the pose along some direction (NaN covariance).
COV_RCOND = 1e-12


@dataclass(frozen=True)
class ForwardKinematics:
    """Poses fitted to cable lengths (leading axes ``...`` of the lengths).

    Attributes
    ----------
    q : array, shape (..., d) — the pose whose cable lengths best match: among the starts,
        the converged one of least residual (the least residual of all if none converged).
    residual : array, shape (...,) — ``||l(q) - lengths||`` (m): rounding for consistent
        lengths; with more cables than coordinates and noisy lengths, the misfit of the
        least-squares fit.
    converged : array, shape (...,) bool — whether the iteration for ``q`` met a stopping
        test within ``max_iter`` iterations: the lengths matched to rounding
        (:data:`RESIDUAL_RTOL`), a step shorter than :data:`STEP_TOL`, the residual
        orthogonal to L (:data:`GRAD_TOL`) or no decrease left that rounding would show
        (:data:`FLAT_RTOL`). False where the start's lengths are undefined or the damping
        stalled. A converged pose of large residual is a local minimum of the misfit, or
        lengths no pose has: compare ``residual`` with the lengths' accuracy.
    iterations : array, shape (...,) int — Levenberg-Marquardt iterations (Jacobian
        evaluations after the first) the start that gave ``q`` took.
    solutions : array, shape (..., K, d) — the distinct converged solutions over the K
        starts, least residual first (``solutions[..., 0, :]`` is ``q`` where any start
        converged), NaN rows after the last.
    solution_residuals : array, shape (..., K) — their residuals (m), NaN after the last.
    n_solutions : array, shape (...,) int — how many distinct converged solutions.
    covariance : array, shape (..., d, d), or None — with ``noise=sigma``, the estimate's
        covariance to first order, ``sigma^2 (L^T L)^-1`` at ``q`` (m^2, m rad, rad^2); NaN
        where L^T L is singular (the lengths do not fix the pose along some direction).
    """

    q: np.ndarray
    residual: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    solutions: np.ndarray
    solution_residuals: np.ndarray
    n_solutions: np.ndarray
    covariance: np.ndarray | None = None


def _jacobian_last(robot: Robot, q: Array) -> Array:
    """``L (m, d, B)`` at poses ``q (d, B)`` as the iteration forms it
    (:func:`cablecap.multibody.cable_jacobian`; tests compare it with central differences
    of :func:`cablecap.cable_lengths`)."""
    return s.stack_mat(cable_jacobian(robot, list(q))[1], q[0])


def _normal(robot: Robot, q: Array, lengths: Array) -> tuple[list[Array], list[Array], Mat]:
    """At poses ``q (d, B)``: the residual ``r = l(q) - lengths`` (m entries), the gradient
    ``g = L^T r`` (d) and the lower triangle of ``L^T L`` (row i holds i + 1 entries), each
    an array over the batch, from :func:`cablecap.multibody.cable_jacobian` (NaN rows where
    a segment has no direction or a pulley's geometry is undefined, which reach the
    diagonal of ``L^T L``)."""
    d, like = robot.dof, q[0]
    values, rows = cable_jacobian(robot, list(q))
    r = [s.as_array(v, like) - lengths[c] for c, v in enumerate(values)]
    rows, r = s.barrier((rows, r))
    grad = [
        s.as_array(s.total([row[i] * rc for row, rc in zip(rows, r, strict=True)]), like)
        for i in range(d)
    ]
    jtj: Mat = [
        [s.as_array(s.total([row[i] * row[j] for row in rows]), like) for j in range(i + 1)]
        for i in range(d)
    ]
    return r, grad, jtj


def _fk_last(
    robot: Robot, lengths: Array, q0: Array, max_iter: int, step_tol: float
) -> dict[str, Array]:
    """Levenberg-Marquardt from ``q0 (d, B)`` towards ``lengths (m, B)``: the fitted
    ``q (d, B)``, ``residual (B,)``, ``converged (B,)``, ``iterations (B,)`` and ``L^T L``
    ``(d, d, B)`` at ``q``.

    Each pass evaluates the lengths and L once, at the trial pose (the start, on the first
    pass), accepts or rejects it, and solves for the next trial: the kinematics and its
    derivatives appear once in the program (compiling it dominates a first call). The
    loop carries ``r``, ``L^T r`` and ``L^T L`` (the normal equations), not L."""
    d, m = robot.dof, robot.n_cables
    angles = [i for i, unit in enumerate(robot.units) if unit == "rad"]
    like = lengths[0]
    scale = 1.0 + jnp.max(jnp.abs(lengths), axis=0)
    zeros = jnp.zeros_like(like)
    state = (
        jnp.asarray(0),
        q0,  # the accepted pose
        [zeros] * m,  # r, L^T r and L^T L there (set on the first pass)
        [zeros] * d,
        [[zeros] * (i + 1) for i in range(d)],
        q0,  # the trial pose, and its step from the accepted one
        jnp.zeros_like(q0),
        zeros,  # the decrease of ||r||^2 / 2 the linear model predicts for the step
        jnp.full_like(like, MU_START),
        jnp.full_like(like, 2.0),
        jnp.zeros(like.shape, bool),  # done
        jnp.zeros(like.shape, bool),  # converged
        jnp.zeros(like.shape, jnp.int32),
    )

    def running(state: tuple[Any, ...]) -> Array:
        k, done = state[0], state[10]
        return (k <= max_iter) & ~jnp.all(done)

    def step(state: tuple[Any, ...]) -> tuple[Any, ...]:
        k, q, r, grad, jtj, trial, h, predicted, mu, nu, done, conv, iters = state
        first = k == 0
        r_new, grad_new, jtj_new = _normal(robot, trial, lengths)
        # A NaN or infinite entry of L reaches the diagonal of L^T L.
        ok = jnp.isfinite(sum(x * x for x in r_new))
        ok = functools.reduce(jnp.logical_and, [jnp.isfinite(jtj_new[i][i]) for i in range(d)], ok)
        # The decrease of ||r||^2 / 2, as (r - r_new) . (r + r_new) / 2: r - r_new is a
        # difference of lengths, exact to their rounding, where F - F_new would lose F's.
        gain = 0.5 * sum((a - b) * (a + b) for a, b in zip(r, r_new, strict=True))
        active = ~done
        take = active & ok & (first | (gain >= 0.0))
        rho = jnp.where(predicted > 0, gain / jnp.where(predicted > 0, predicted, 1.0), 0.0)
        # Madsen et al. eq. (3.16): shrink mu by up to 3 after a good step, grow it
        # geometrically after each rejected one; the start's evaluation leaves it.
        shrink = jnp.maximum(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
        moved = active & ~first
        mu_next = jnp.where(moved, jnp.where(take, mu * shrink, mu * nu), mu)
        nu_next = jnp.where(moved, jnp.where(take, 2.0, 2.0 * nu), nu)
        q = jnp.where(take, trial, q)
        r, grad, jtj = jax.tree.map(
            lambda new, old: jnp.where(take, new, old), (r_new, grad_new, jtj_new), (r, grad, jtj)
        )
        norm_r = jnp.sqrt(sum(x * x for x in r))
        matched = functools.reduce(jnp.maximum, [jnp.abs(x) for x in r]) <= RESIDUAL_RTOL * scale
        small = jnp.max(jnp.abs(h), axis=0) <= step_tol * (1.0 + jnp.max(jnp.abs(q), axis=0))
        # MINPACK's gtol test: r (nearly) orthogonal to every column of L, a stationary
        # point of the misfit (a least-squares fit, or a local minimum of it).
        cosine = functools.reduce(
            jnp.maximum,
            [jnp.abs(grad[i]) / jnp.sqrt(jnp.maximum(jtj[i][i], 1e-300)) for i in range(d)],
        ) / jnp.where(norm_r > 0, norm_r, 1.0)
        stationary = cosine <= GRAD_TOL
        now = take & (matched | stationary | (~first & small & (mu <= MU_CONVERGED)))
        # A start whose lengths are undefined (a zero-length segment, a pulley's undefined
        # geometry) cannot be linearized: it stops there, not converged.
        stalled = active & ((mu_next > MU_MAX) | (first & ~ok))

        # The next trial, from the damped normal equations (L^T L + mu D) h = -L^T r.
        top = functools.reduce(jnp.maximum, [jtj[i][i] for i in range(d)])
        diag = [jnp.maximum(jtj[i][i], D_FLOOR * top + 1e-300) for i in range(d)]
        damped: Mat = [
            [jtj[i][j] + mu_next * diag[i] if i == j else jtj[i][j] for j in range(i + 1)]
            for i in range(d)
        ]
        # Materialized: the factor's every entry reads them (see _soa.barrier).
        damped = s.barrier(damped)
        low = s.barrier(s.cholesky(damped))
        h = -jnp.stack([jnp.asarray(x) for x in s.cho_solve(low, grad)])
        if angles:
            # No angle turns more than MAX_TURN in one step: the linearization of a
            # rotation says nothing about a turn of radians (from far starts, unbounded
            # steps flung the angles to other, wrong minima), and a shortened LM step is
            # still a descent direction.
            turn = functools.reduce(jnp.maximum, [jnp.abs(h[i]) for i in angles])
            h = h * jnp.minimum(1.0, MAX_TURN / jnp.maximum(turn, 1e-300))
        # The linear model's decrease for the step, -g^T h - h^T L^T L h / 2.
        quad = sum(
            jtj[i][j] * h[i] * h[j] * (1.0 if i == j else 2.0)
            for i in range(d)
            for j in range(i + 1)
        )
        predicted = -sum(grad[i] * h[i] for i in range(d)) - 0.5 * quad
        # MINPACK's ftol test: the model (barely damped) promises a relative decrease of
        # ||r||^2 below what rounding lets a step show (a fit of noisy lengths, whose
        # stationarity the cosine test cannot resolve once ||r|| is a few mm).
        flat = (ok | ~first) & (predicted <= FLAT_RTOL * 0.5 * norm_r**2)
        flat = active & flat & (mu_next <= MU_CONVERGED)
        now = now | flat
        done = done | now | stalled
        return (
            k + 1,
            q,
            r,
            grad,
            jtj,
            q + h,
            h,
            predicted,
            mu_next,
            nu_next,
            done,
            conv | now,
            iters + moved.astype(jnp.int32),
        )

    out = jax.lax.while_loop(running, step, state)
    _, q, r, _, jtj, *_, conv, iters = out
    full = [[jtj[max(i, j)][min(i, j)] for j in range(d)] for i in range(d)]
    return {
        "q": q,
        "residual": jnp.sqrt(sum(x * x for x in r)),
        "converged": conv,
        "iterations": iters,
        "JtJ": s.stack_mat(full, like),
    }


def _base_points(robot: Robot) -> np.ndarray:
    """Where the cables leave the base (world, m): each cable's base attachments and its
    pulley's entry point, ``(k, 3)``."""
    pts = [loc for path in robot.attachment_points() for link, loc in path if link == 0]
    pts += [c.pulley.location for c in robot.cables if c.pulley is not None]
    return np.asarray(pts, dtype=np.float64).reshape(-1, 3)


def search_box(robot: Robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The default start and the box further starts are drawn from, each ``(d,)``.

    Per coordinate: with both joint limits, their midpoint and the limits. Otherwise an
    angle starts at 0 (moved onto a one-sided limit) and ranges over +-pi around it; a
    translation of a link hung from the base starts at the centroid of the points where
    the cables leave the base (projected on its axis, less the joint's location), any other
    at 0, and ranges over half the base points' largest extent (1 m if they coincide)
    around it; a one-sided limit clips the range.

    Returns
    -------
    home, low, high : arrays, shape (d,)
    """
    base = _base_points(robot)
    centre = base.mean(axis=0) if len(base) else np.zeros(3)
    extent = float(np.ptp(base, axis=0).max()) if len(base) else 0.0
    reach = 0.5 * extent if extent > 0 else 1.0
    home, low, high = [], [], []
    for lk in robot.links:
        jt = lk.joint_type
        nt = len(jt.translations)
        for k in range(jt.dof):
            lo = lk.q_min[k] if lk.q_min is not None else -math.inf
            hi = lk.q_max[k] if lk.q_max is not None else math.inf
            if math.isfinite(lo) and math.isfinite(hi):
                home.append(0.5 * (lo + hi))
                low.append(lo)
                high.append(hi)
                continue
            if k < nt:
                axis_name = jt.translations[k]
                if axis_name == OWN_AXIS:
                    axis = np.asarray(jt.axis, dtype=np.float64)
                else:
                    axis = np.eye(3)["xyz".index(axis_name)]
                at = float((centre - np.asarray(lk.location)) @ axis) if lk.parent == 0 else 0.0
                half = reach
            else:
                at, half = 0.0, math.pi
            at = min(max(at, lo), hi)
            home.append(at)
            low.append(max(at - half, lo))
            high.append(min(at + half, hi))
    return np.asarray(home), np.asarray(low), np.asarray(high)


def _check_lengths(robot: Robot, lengths: ArrayLike) -> np.ndarray:
    """``lengths`` as a float64 array ``(..., m)``, or :class:`InputError` naming the
    problem (the cable, the index)."""
    names = [c.name for c in robot.cables]
    what = f"m = {robot.n_cables}, one per cable of robot {robot.name!r}"
    arr = check_batch(lengths, "lengths", robot.n_cables, what, [f"cable {n!r}" for n in names])
    if (arr < 0).any():
        at = tuple(int(i) for i in np.argwhere(arr < 0)[0])
        raise InputError(
            f"lengths: negative at index {at} (cable {names[at[-1]]!r}): {arr[at]:.6g} m"
        )
    return arr


def _periodic_distance(a: np.ndarray, b: np.ndarray, periodic: np.ndarray) -> np.ndarray:
    """Inf-norm distance of poses ``a`` and ``b`` (``(..., d)``), periodic coordinates
    modulo 2 pi."""
    diff = np.abs(a - b)
    wrapped = np.abs(np.remainder(a - b + np.pi, 2 * np.pi) - np.pi)
    return np.max(np.where(periodic, np.minimum(diff, wrapped), diff), axis=-1)


def _covariance(jtj: np.ndarray, sigma: float) -> np.ndarray:
    """``sigma^2 (L^T L)^-1`` per pose, ``jtj (..., d, d)`` -> ``(..., d, d)``; NaN where
    L^T L is singular (:data:`COV_RCOND`) or not finite."""
    good = np.all(np.isfinite(jtj), axis=(-2, -1))
    jtj = np.where(good[..., None, None], jtj, np.eye(jtj.shape[-1]))
    w, v = np.linalg.eigh(jtj)
    good &= w[..., 0] > COV_RCOND * w[..., -1]
    w = np.where(good[..., None], w, 1.0)
    cov = np.einsum("...ik,...k,...jk->...ij", v, sigma**2 / w, v)
    return np.where(good[..., None, None], cov, np.nan)


@float64
def forward_kinematics(
    robot: Robot,
    lengths: ArrayLike,
    q0: ArrayLike | None = None,
    *,
    starts: int = 1,
    seed: int = 0,
    noise: float | None = None,
    max_iter: int = MAX_ITERATIONS,
) -> ForwardKinematics:
    """The pose(s) whose cable lengths best match ``lengths``.

    Levenberg-Marquardt on the library's own cable lengths and their autodiff Jacobian
    (module docstring), batched over the leading axes of ``lengths``; a least-squares fit
    where there are more cables than coordinates.

    Parameters
    ----------
    robot : the robot.
    lengths : array, shape (..., m) — cable lengths (m), finite and non-negative, per cable
        as :func:`cablecap.cable_lengths` gives them.
    q0 : array, shape (d,) or broadcastable to (..., d), optional — the start; default the
        robot's home, the midpoint of its joint limits (:func:`search_box`, which says what
        stands in for a missing limit). A previous pose, when tracking a motion, converges
        in a few iterations.
    starts : the number of starts K per pose (default 1): ``q0``, then K - 1 more drawn
        uniformly from :func:`search_box`'s box, the same for every pose, from ``seed``
        (deterministic). The distinct converged solutions are reported in ``solutions``
        and the best is ``q``.
    seed : the seed of the further starts.
    noise : the standard deviation sigma (m) of independent errors on the lengths; when
        given, :attr:`ForwardKinematics.covariance` is ``sigma^2 (L^T L)^-1`` at ``q``.
    max_iter : iterations per start, at most.

    Returns
    -------
    ForwardKinematics with ``q (..., d)``, ``residual``, ``converged``, ``iterations`` and
    ``n_solutions (...,)``, ``solutions (..., K, d)``, ``solution_residuals (..., K)``, and
    ``covariance (..., d, d)`` with ``noise``.

    Raises
    ------
    InputError : lengths of the wrong trailing size, not finite or negative (naming the
        index and the cable); a bad ``q0``, ``starts``, ``noise`` or ``max_iter``.
    """
    arr = _check_lengths(robot, lengths)
    if isinstance(starts, bool) or not isinstance(starts, (int, np.integer)) or starts < 1:
        raise InputError(f"starts: expected a positive integer, got {starts!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise InputError(f"max_iter: expected a positive integer, got {max_iter!r}")
    if noise is not None:
        try:
            sigma = float(noise)
        except (TypeError, ValueError):
            raise InputError(f"noise: expected a standard deviation (m), got {noise!r}") from None
        if not math.isfinite(sigma) or sigma < 0:
            raise InputError(f"noise: expected a finite standard deviation >= 0, got {noise!r}")
    batch = arr.shape[:-1]
    d, m, k_starts = robot.dof, robot.n_cables, int(starts)
    home, low, high = search_box(robot)
    first = home if q0 is None else check_q(robot, q0, "q0")
    try:
        first = np.broadcast_to(first, (*batch, d))
    except ValueError:
        raise InputError(
            f"q0: shape {np.shape(first)} does not broadcast to the lengths' poses {(*batch, d)}"
        ) from None
    n = int(np.prod(batch, dtype=np.int64))
    flat = first.reshape(n, d)
    more = np.random.default_rng(seed).uniform(low, high, (k_starts - 1, d))
    begin = np.concatenate([flat[:, None], np.broadcast_to(more, (n, k_starts - 1, d))], axis=1)
    target = np.repeat(arr.reshape(n, 1, m), k_starts, axis=1)
    out = batched(
        robot,
        _fk_last,
        target.reshape(n * k_starts, m),
        begin.reshape(n * k_starts, d),
        static=(int(max_iter), STEP_TOL),
        batch_ndim=1,
    )
    q = out["q"].reshape(n, k_starts, d)
    res = out["residual"].reshape(n, k_starts)
    conv = out["converged"].reshape(n, k_starts)
    iters = out["iterations"].reshape(n, k_starts)
    jtj = out["JtJ"].reshape(n, k_starts, d, d)
    if k_starts > 1:
        # Converged starts first, each group by residual (NaN last).
        order = np.lexsort((np.where(np.isnan(res), np.inf, res), ~conv), axis=-1)
        q = np.take_along_axis(q, order[..., None], 1)
        res, conv = np.take_along_axis(res, order, 1), np.take_along_axis(conv, order, 1)
        iters = np.take_along_axis(iters, order, 1)
        jtj = np.take_along_axis(jtj, order[..., None, None], 1)
    periodic = np.asarray(robot.periodic)
    keep = conv.copy()
    for j in range(1, k_starts):
        for i in range(j):
            twin = keep[:, i] & (_periodic_distance(q[:, j], q[:, i], periodic) <= DISTINCT_TOL)
            keep[:, j] &= ~twin
    # The distinct solutions moved to the front, in their order.
    rank = np.argsort(~keep, axis=1, kind="stable")
    kept = np.take_along_axis(keep, rank, 1)
    solutions = np.where(kept[..., None], np.take_along_axis(q, rank[..., None], 1), np.nan)
    solution_res = np.where(kept, np.take_along_axis(res, rank, 1), np.nan)
    return ForwardKinematics(
        q=q[:, 0].reshape(*batch, d),
        residual=res[:, 0].reshape(batch),
        converged=conv[:, 0].reshape(batch),
        iterations=iters[:, 0].reshape(batch),
        solutions=solutions.reshape(*batch, k_starts, d),
        solution_residuals=solution_res.reshape(*batch, k_starts),
        n_solutions=keep.sum(axis=1).reshape(batch),
        covariance=None if noise is None else _covariance(jtj[:, 0], sigma).reshape(*batch, d, d),
    )
