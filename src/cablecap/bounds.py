"""SEACM bounds for zonotopes too large to enumerate: the method chosen by estimated work.

The exact SEACM (eq. 9) is the minimum over the facets of ``Z = c0 + sum_i [0, x_i]`` of
``h(n) = n.c0 + sum_i max(0, n.x_i)``, the support function along the facet normal ``n``
(the signed distance of the origin to that facet; docs/reproduction.md). Every facet normal is
the unit normal of some (d-1)-subset of the generators, so an exact answer visits
``C(m, d-1)`` subsets per pose (:func:`cablecap.sets.scan_margins`): 2.3e9 for SJTUSnake
(24 DoF, 36 cables), 1.7e19 for 8S_neck (76 cables). :func:`estimate` counts them before
anything runs; above :data:`ENUMERATION_LIMIT` per pose the caller uses
:func:`zonotope_bounds` instead, which brackets the SEACM:

- **upper bound**: the value ``h(+-n_S)`` of real facets (``n_S`` the normal of a
  non-degenerate subset ``S``), found by a local search over subsets: starts from the
  subsets most orthogonal to the best of many sampled directions, then swaps one generator
  in and one out while the value drops. Each
  value it reports is a term of the exact minimum, so it can only overstate it.
- **lower bound**, two certificates. Outside (the origin not in Z): for every facet,
  ``h(n) >= n.p >= -|p|`` for the point ``p = c0 + X t`` of a box-constrained least-squares
  solve, so ``-|p|`` is a lower bound whatever the solver's accuracy (``p`` is feasible).
  Inside, the larger of two inscribed balls: Z contains the ellipsoid ``E = mid + X/2 B``
  (the unit ball lies in the cube ``[-1, 1]^m``), and a ball of radius
  ``sqrt(a_min) (1 - |A^-1/2 mid|)`` about the origin lies in E (``A = X X^T / 4``,
  ``a_min`` its least eigenvalue); and Z contains the hull of the 2d points that rays from
  the origin along +-(the left-singular directions of X) reach (2d LPs), which contains a
  cross-polytope, which contains a ball (:func:`_inscribed_cross`). Rigorous, but each can
  be a factor up to ``sqrt(m)`` or ``sqrt(d)`` below the truth: no cheap rigorous bound
  closes that gap in high dimension (the exact value is a minimum of a convex function over
  the sphere), so the upper bound is the value to use and the gap says how far it is
  certified. On long thin sets (real robots' acceleration sets, whose singular values
  spread over orders of magnitude) the cross-polytope's is close: 14,755 against 20,544
  for SJTUSnake at its initial pose, 212.3 against 213.9 for 8S_neck.

A subset is degenerate here when one of its QR pivots is at most ``rtol``
(:data:`cablecap.sets.DEFAULT_RTOL`), not when its (d-1)-volume is: the volume is a product
of d-1 pivots, and at 24 DoF independent subsets of a real robot's generators have volumes
far below 1e-10. Both tests agree on sets whose subsets are not nearly degenerate (the
tests' random sets).

Flat sets (rank below d) are answered exactly: the enumeration's value is then
``-max_k |u_k . mid|`` over the null directions ``u_k`` (:class:`cablecap.sets.Facets`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ._errors import SolverError
from .sets import DEFAULT_RTOL

__all__ = [
    "ENUMERATION_LIMIT",
    "EXACT",
    "BOUNDS",
    "SeacmBounds",
    "WorkEstimate",
    "estimate",
    "positively_spanning",
    "zonotope_bounds",
]

#: Facet subsets per pose above which the SEACM is bounded instead of enumerated. The scan
#: runs at ~1e6-1e7 subsets/s on one core of the 2-core VM (BioBiped: C(18, 8) = 43,758 per
#: pose), so one pose at the limit costs well under a second.
ENUMERATION_LIMIT = 1_000_000

#: The two methods, as :func:`estimate` names them (and ``cablecap pose`` prints them).
EXACT = "exact (facets)"
BOUNDS = "bounds (facet local search)"

#: Directions sampled to seed the local search, and how many of the best seed it.
SAMPLED_DIRECTIONS = 4096
STARTS = 16

#: Rounds of the swap search per start; each round evaluates (d-1)(m-d+1) neighbours.
MAX_ROUNDS = 200


@dataclass(frozen=True)
class WorkEstimate:
    """What an exact SEACM would cost, known before computing.

    Attributes
    ----------
    subsets_per_pose : C(m, d-1), the facet subsets of one pose's set.
    poses : how many poses were asked for.
    method : :data:`EXACT` when ``subsets_per_pose <= ENUMERATION_LIMIT``, else :data:`BOUNDS`.
    """

    subsets_per_pose: int
    poses: int
    method: str

    @property
    def subsets(self) -> int:
        """Subsets over all poses (the exact method's work)."""
        return self.subsets_per_pose * self.poses


def estimate(d: int, m: int, poses: int = 1) -> WorkEstimate:
    """The work of an exact SEACM for ``poses`` sets of ``m`` generators in R^d."""
    subsets = math.comb(m, d - 1) if d >= 1 else 0
    chosen = EXACT if subsets <= ENUMERATION_LIMIT else BOUNDS
    return WorkEstimate(subsets, poses, chosen)


@dataclass(frozen=True)
class SeacmBounds:
    """Bounds on the SEACM at a batch of poses, shapes ``(...,)``.

    Attributes
    ----------
    lower, upper : lower <= SEACM <= upper; equal where the value is exact. NaN where the
        set is undefined (a zero-length cable).
    method : :data:`EXACT` or :data:`BOUNDS`, for the whole batch.
    """

    lower: np.ndarray
    upper: np.ndarray
    method: str

    @property
    def gap(self) -> np.ndarray:
        """upper - lower, ``(...,)``."""
        return np.asarray(self.upper - self.lower)


def _support(normals: np.ndarray, c0: np.ndarray, x: np.ndarray) -> np.ndarray:
    """h(n) = n.c0 + sum_i max(0, n.x_i) for normals ``(K, d)``: ``(K,)``."""
    return normals @ c0 + np.maximum(normals @ x, 0.0).sum(axis=-1)


def _subset_values(
    subsets: np.ndarray, unit: np.ndarray, c0: np.ndarray, x: np.ndarray, rtol: float
) -> np.ndarray:
    """min(h(n_S), h(-n_S)) of each subset ``(K, d-1)``, inf where it is degenerate: its
    normal is the last column of Q in a QR of its unit columns (in the subset's order), and
    it is degenerate when a pivot |R_kk| (the distance of a column from the span of those
    before it) is at most ``rtol``."""
    picked = np.swapaxes(unit[:, subsets], 0, 1)  # (K, d, d-1)
    q, r = np.linalg.qr(picked, mode="complete")
    normal = q[..., -1]
    pivot = np.min(np.abs(np.diagonal(r, axis1=-2, axis2=-1)), axis=-1)
    value = np.minimum(_support(normal, c0, x), _support(-normal, c0, x))
    return np.where(pivot > rtol, value, np.inf)


def _snap(direction: np.ndarray, unit: np.ndarray, rtol: float) -> np.ndarray | None:
    """The d-1 generators most orthogonal to ``direction`` that are independent (each
    farther than ``rtol`` from the span of those before it, in the order returned): the
    facet whose normal is nearest it when the direction is near one."""
    d = unit.shape[0]
    basis = np.zeros((d, 0))
    chosen: list[int] = []
    for i in np.argsort(np.abs(direction @ unit)):
        rest = unit[:, i] - basis @ (basis.T @ unit[:, i])
        norm = float(np.linalg.norm(rest))
        if norm > rtol:
            basis = np.column_stack([basis, rest / norm])
            chosen.append(int(i))
            if len(chosen) == d - 1:
                return np.array(chosen)
    return None


def _swap_values(
    current: np.ndarray, unit: np.ndarray, c0: np.ndarray, x: np.ndarray, rtol: float
) -> tuple[np.ndarray, np.ndarray]:
    """Values of every one-out, one-in exchange of the subset ``current``, and the subsets
    (T = S - {j} in its order, then k).

    Without a QR each: T's orthogonal complement is spanned by n_S and w_j (the unit row j
    of pinv(U_S): in span(S), orthogonal to T), so adding generator k gives the normal
    (w_j.x_k) n_S - (n_S.x_k) w_j. The exchange is degenerate when u_k lies within ``rtol``
    of span(T), at distance |(w_j.u_k, n_S.u_k)|: T's own pivots are no smaller than in S
    (a column's distance to a span only grows when a column before it leaves)."""
    d, m = unit.shape
    outside = np.setdiff1d(np.arange(m), current)
    q, r = np.linalg.qr(unit[:, current], mode="complete")
    normal = q[:, -1]
    pinv = np.linalg.solve(r[:-1], q[:, :-1].T)  # (d-1, d): R^-1 Q1^T
    w = pinv / np.linalg.norm(pinv, axis=1)[:, None]
    on_n, on_w = normal @ x, w @ x  # (m,), (d-1, m)
    a, b = on_w[:, outside], on_n[outside]  # (d-1, m'), (m',)
    norm = np.hypot(a, b[None])
    norm_safe = np.where(norm > 0, norm, 1.0)
    proj = (a[..., None] * on_n - b[None, :, None] * on_w[:, None, :]) / norm_safe[..., None]
    level = (a * (normal @ c0) - b[None] * (w @ c0)[:, None]) / norm_safe
    along = level + np.maximum(proj, 0.0).sum(axis=-1)
    against = np.maximum(-proj, 0.0).sum(axis=-1) - level
    sizes = np.linalg.norm(x[:, outside], axis=0)
    distance = norm / np.where(sizes > 0, sizes, 1.0)
    values = np.where(distance > rtol, np.minimum(along, against), np.inf)
    kept = np.stack([np.delete(current, j) for j in range(current.size)])  # (d-1, d-2)
    swaps = np.concatenate(
        [np.repeat(kept, outside.size, axis=0), np.tile(outside, current.size)[:, None]], axis=1
    )
    return values.ravel(), swaps


def _local_search(
    start: np.ndarray, unit: np.ndarray, c0: np.ndarray, x: np.ndarray, rtol: float
) -> float:
    """Best-improvement swap search from the subset ``start``: each round rates every
    exchange by :func:`_swap_values` and moves to the best while the facet's own value
    (recomputed by QR, so that only real facet values are reported) drops."""
    current = start
    best = float(_subset_values(current[None], unit, c0, x, rtol)[0])
    for _ in range(MAX_ROUNDS):
        values, swaps = _swap_values(current, unit, c0, x, rtol)
        k = int(np.argmin(values))
        value = float(_subset_values(swaps[k : k + 1], unit, c0, x, rtol)[0])
        if not value < best:
            break
        best, current = value, swaps[k]
    return best


def _ray_reach(x: np.ndarray, c0: np.ndarray, direction: np.ndarray) -> tuple[float, float]:
    """A point of Z on (or, to the LP's tolerance, beside) the ray from the origin along the
    unit ``direction``, as (its length along the ray, its distance off the ray): LP
    max t s.t. c0 + X f = t direction, 0 <= f <= 1, in units of the largest extent. The
    point is rebuilt from the clipped f, so it lies in Z exactly; (0, 0) when the LP fails."""
    d, m = x.shape
    scale = float(np.linalg.norm(x, axis=0).max())
    cost = np.zeros(m + 1)
    cost[-1] = -1.0
    import scipy.optimize  # here, not at import: `cablecap pose` never needs it

    res = scipy.optimize.linprog(
        cost,
        A_eq=np.hstack([x / scale, -direction[:, None]]),
        b_eq=-c0 / scale,
        bounds=[(0.0, 1.0)] * m + [(0.0, None)],
        method="highs",
    )
    if res.status != 0:
        return 0.0, 0.0
    point = c0 + x @ np.clip(res.x[:m], 0.0, 1.0)
    along = float(point @ direction)
    return along, float(np.linalg.norm(point - along * direction))


def _inscribed_cross(x: np.ndarray, c0: np.ndarray, axes: np.ndarray) -> float:
    """Radius of a ball about the origin inside Z, from the points p_k^+- of Z that rays
    along +-axes[:, k] reach: their hull contains the cross-polytope with vertices
    r_k^+- (+-axes_k) less the points' distances e off the rays (moving vertices by at
    most e moves every facet by at most e), and that cross-polytope contains the ball of
    radius 1 / sqrt(sum_k 1 / min(r_k^+, r_k^-)^2) (its nearest facet's distance)."""
    reach, off = [], 0.0
    for axis in axes.T:
        plus, minus = _ray_reach(x, c0, axis), _ray_reach(x, c0, -axis)
        reach.append(min(plus[0], minus[0]))
        off = max(off, plus[1], minus[1])
    if min(reach) <= 0.0:
        return 0.0
    return float(1.0 / np.sqrt(np.sum(1.0 / np.square(reach)))) - off


def _one(
    gens: np.ndarray, lo: np.ndarray, hi: np.ndarray, centre: np.ndarray, rng: np.random.Generator
) -> tuple[float, float]:
    """(lower, upper) for one set ``c + G f, lo <= f <= hi``."""
    if not (np.all(np.isfinite(gens)) and np.all(np.isfinite(centre))):
        return math.nan, math.nan
    d = gens.shape[0]
    x = gens * (hi - lo)
    c0 = centre + gens @ lo
    mid = c0 + 0.5 * x.sum(axis=1)
    u, sv, _ = np.linalg.svd(x, full_matrices=True)
    full = np.concatenate([sv, np.zeros(d - sv.size)])
    null = full <= DEFAULT_RTOL * full[0]
    if null.any():  # flat: the enumeration's null-direction rows decide, exactly
        value = -float(np.max(np.abs(u[:, null].T @ mid)))
        return value, value
    size = np.linalg.norm(x, axis=0)
    unit = x / np.where(size > 0, size, 1.0)
    # Upper: seeds from the lowest of many directions (h(n) >= SEACM for every unit n when
    # the origin is inside; near a low facet's normal otherwise), and the set's axes.
    sample = rng.standard_normal((SAMPLED_DIRECTIONS, d))
    sample = np.concatenate([sample, u.T, -u.T, -mid[None]])
    lengths = np.linalg.norm(sample, axis=1, keepdims=True)
    sample = sample[lengths[:, 0] > 0] / lengths[lengths[:, 0] > 0]  # -mid is 0 when centred
    seeds = sample[np.argsort(_support(sample, c0, x))[:STARTS]]
    upper = math.inf
    for direction in seeds:
        start = _snap(direction, unit, DEFAULT_RTOL)
        if start is not None:
            upper = min(upper, _local_search(start, unit, c0, x, DEFAULT_RTOL))
    # Lower, outside: -|p| for the feasible point p of Z nearest the origin.
    import scipy.optimize  # here, not at import: `cablecap pose` never needs it

    nearest = scipy.optimize.lsq_linear(x, -c0, bounds=(0.0, 1.0), method="bvls")
    lower = -float(np.linalg.norm(c0 + x @ np.clip(nearest.x, 0.0, 1.0)))
    # Lower, inside: the ball about 0 in the ellipsoid mid + (X/2) B inside Z.
    # E's matrix is A = U diag(s^2 / 4) U^T (the SVD of X above): |A^-1/2 mid| and sqrt(a_min)
    # without factoring A.
    whitened = float(np.linalg.norm(2.0 * (u.T @ mid) / sv))
    if whitened < 1.0:
        lower = max(lower, 0.5 * float(sv[-1]) * (1.0 - whitened))
    if -lower <= DEFAULT_RTOL * float(size.sum()):  # the origin in Z, to rounding
        lower = max(lower, _inscribed_cross(x, c0, u))
    if lower > 0:  # the origin certainly inside: every direction's h(n) bounds from above
        upper = min(upper, float(_support(sample, c0, x).min()))
    return lower, upper


def zonotope_bounds(
    gens: ArrayLike, lo: ArrayLike, hi: ArrayLike, centre: ArrayLike, *, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds on the SEACM of ``{c + G f : lo <= f <= hi}`` (the minimum
    over its facets of the signed distance of the origin), batch-first.

    Parameters
    ----------
    gens : array, shape (..., d, m)
    lo, hi : array, shape (..., m)
    centre : array, shape (..., d)
    seed : seeds the sampled directions (deterministic results).

    Returns
    -------
    lower, upper : arrays, shape (...,); NaN where a generator or the centre is NaN.
    """
    g = np.asarray(gens, dtype=float)
    batch, (d, m) = g.shape[:-2], g.shape[-2:]
    flat_g = g.reshape(-1, d, m)
    flat_lo = np.broadcast_to(np.asarray(lo, dtype=float), (*batch, m)).reshape(-1, m)
    flat_hi = np.broadcast_to(np.asarray(hi, dtype=float), (*batch, m)).reshape(-1, m)
    flat_c = np.broadcast_to(np.asarray(centre, dtype=float), (*batch, d)).reshape(-1, d)
    out = np.empty((flat_g.shape[0], 2))
    for k in range(flat_g.shape[0]):
        out[k] = _one(flat_g[k], flat_lo[k], flat_hi[k], flat_c[k], np.random.default_rng(seed))
    return out[:, 0].reshape(batch), out[:, 1].reshape(batch)


#: The wrench-closure LP's margin (the least force of a balanced, normalized force set)
#: below which the generators count as not positively spanning.
CLOSURE_TOL = 1e-9


def positively_spanning(gens: ArrayLike) -> np.ndarray:
    """Whether the columns of ``gens (..., d, m)`` positively span R^d (the WCW condition,
    without facets): rank d and a strictly positive f with G f = 0, i.e. the LP
    max s s.t. G f = 0, s <= f_i <= 1 has s > 0. ``(...,)`` bool; False where NaN."""
    g = np.asarray(gens, dtype=float)
    batch, (d, m) = g.shape[:-2], g.shape[-2:]
    flat = g.reshape(-1, d, m)
    out = np.zeros(flat.shape[0], bool)
    cost = np.zeros(m + 1)
    cost[-1] = -1.0  # maximize s
    rows = np.hstack([-np.eye(m), np.ones((m, 1))])  # s - f_i <= 0
    for k, one in enumerate(flat):
        if not np.all(np.isfinite(one)) or np.linalg.matrix_rank(one) < d:
            continue
        scale = np.linalg.norm(one, axis=0).max()
        import scipy.optimize  # here, not at import: `cablecap pose` never needs it

        res = scipy.optimize.linprog(
            cost,
            A_ub=rows,
            b_ub=np.zeros(m),
            A_eq=np.hstack([one / scale, np.zeros((d, 1))]),
            b_eq=np.zeros(d),
            bounds=[(0.0, 1.0)] * (m + 1),
            method="highs",
        )
        if res.status != 0:
            raise SolverError(f"wrench-closure LP (HiGHS) of a {d} x {m} set: {res.message}")
        out[k] = -res.fun > CLOSURE_TOL
    return out.reshape(batch)
