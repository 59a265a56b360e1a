"""Certified braking speeds: how fast the robot may move at a pose and still stop.

For a pose q and a unit direction u of joint space, the braking speed is the largest
speed v (in the norm ||qdot|| of joint space, metres and radians mixed as the paper's
MCS) such that the robot starting at q with qdot = v u can brake to rest along the
straight line q + s u (s >= 0) with every cable force (and a hybrid robot's joint
actuator forces) within bounds at every state, stopping at a pose where it can be held
at rest (G in W) inside the bounds (the robot's joint limits or the caller's box; periodic
coordinates have none). A pose outside the static workspace, or outside the bounds, has
braking speed 0.

Along the line q' = u and q'' = 0, so with x = sd^2 and u_s = sdd the needed wrench is

    w = M(q) u u_s + C(q, u) x + G(q) + w_ext,

and the phase plane of :mod:`cablecap.timeopt` applies unchanged (its machinery lives in
:mod:`cablecap._phase_plane`): at each s the feasible (u_s, x) set is a polygon cut out
by the facets of W, with the largest feasible x (the limit curve) by Fourier-Motzkin
elimination and, at a given x, the interval of feasible u_s read off the rows.

Algorithm
---------
1. At s = 0 the limit curve x_hi(0) bounds v^2 from above: no motion through (0, x)
   with x > x_hi(0) exists, so v <= sqrt(x_hi(0)).
2. From v = sqrt(x_hi(0)) the maximum-deceleration curve (u_s = u_min(s, x), the least
   feasible sdd) is integrated with the speed sd as independent variable, from v down to
   0: ``ds/dsd = sd / u_min``, ``dt/dsd = 1 / u_min``, both smooth while u_min < 0, on the
   fixed domain [0, v], so that one fixed-step classical Runge-Kutta scheme (``steps``
   steps, 4 stages each) runs batched over all poses and directions. Of all motions from
   (0, v^2) the maximum-deceleration one stops soonest along the line (phase-plane curves
   of the same ODE do not cross, and any other admissible curve lies above it), so if it
   stays feasible (u_min < 0 and every facet row satisfied at every stage, within
   :data:`FEASIBILITY_RTOL` of W's size) and ends at a pose held at rest within the
   bounds, v = sqrt(x_hi(0)) exactly, the bound of step 1.
3. Otherwise (the curve leaves the feasible set, or stops past a bound) v is bisected
   between the largest speed known to pass (0, or the fast path's doubling below) and the
   smallest known to fail, each trial a full integration, for those problems only, until
   the bracket is within ``xtol`` (relative; or its top below ``xtol`` times the first
   bracket's, the speed then being what passed, perhaps 0); the lower end, which passed,
   is returned.
   Where no facet bounds the speed at s = 0 (x_hi(0) = inf, e.g. a translation without
   Coriolis terms), a trial speed is doubled from ``sqrt(2 |u_min(0, 0)| D)`` (D the
   distance to the bound along u, or 1) until one fails; ``inf`` if none of 64 does.

What is certified. The returned speed passed step 2's test: the discrete
maximum-deceleration profile (``steps`` RK4 steps in sd) satisfies every facet row of W
at every stage evaluation (4 ``steps`` of them) and ends held within the bounds. Where
step 2 passes, the speed is exact (the limit curve's, no integration error enters it).
Where the search of step 3 decides, the speed is within ``xtol`` of the threshold of the
discrete test, which differs from the exact one in two ways:

- the stopping distance carries the integrator's error (fourth order where the active
  facet does not change, lower across a change of active facet, a kink of u_min); where
  the bound or a smooth failure decides, this is small: the spatial robot at the centre
  of its cube along +x, +a and (near it) +z agrees with the LP + ``solve_ivp`` reference
  of ``tests/test_braking.py`` within 1e-6 at ``steps=32``;
- feasibility is sampled at the stages: where the curve grazes the limit curve x_hi(s)
  further along the line (a dip of the limit curve), it may cross it between two stages
  unseen, and the speed is then too high, converging to first order in 1 / steps. On the
  planar robot at q = (1, -0.5) along +q1 the reference gives 19.0621 rad/s; 32 steps
  give 19.1319 (+0.37 %), 128 give 19.0802 (+0.095 %). On such problems the certificate
  holds at the stages only; raise ``steps`` for a tighter one.

The search of step 3 bisects, except where both ends of its bracket stopped feasibly and
only the bound decided: there the stopping distance is smooth in v^2 (linear for a
constant deceleration), so the speed that stops at the bound is interpolated and tried
at 1 -+ xtol / 4 of it, which usually ends the search in one round. Bisection assumes
that a speed below a passing one passes too (true where the limit curve is the only
boundary met; where a lower boundary x_lo(s) > 0 exists it may not be, and the speed
returned is then a passing, certified, possibly not the largest one).

Cost. Each trial speed costs 4 ``steps`` + 1 batched evaluations of the dynamics and of
the facets of W (:func:`cablecap.sets.facets`, the dominant cost: ~150,000 poses/s on the
planar robot, ~10,000 on the spatial one, 2 cores), and a problem the limit curve does not
decide costs ~20 trials at ``xtol = 1e-6``: see ``benchmarks/bench_braking.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._batch import check_q
from ._errors import InputError
from ._phase_plane import Rows, point_rows, u_range, wrench_facets, x_range
from .model import Robot
from .multibody import dynamics
from .tension_distribution import joint_columns, tensions, wrench_generators

__all__ = [
    "FEASIBILITY_RTOL",
    "BrakingMCS",
    "BrakingProfile",
    "BrakingSpeed",
    "braking_directions",
    "braking_mcs",
    "braking_speed",
]

#: A facet row counts as satisfied where ``a u + b x - c`` is at most this fraction of the
#: size of W (sum_j |g_j| max(|lo_j|, |hi_j|) over its generators): the limit curve's
#: point (0, x_hi(0)) lies on two facets, and rounding must not fail it.
FEASIBILITY_RTOL = 1e-9

#: Problems (pose x direction) integrated together: bounds the memory of the facet rows.
_CHUNK = 8192

#: Poses per call of the facet kernel here (one compiled size per robot).
_FACET_BLOCK = 2048

#: The facet kernel's block for small batches.
_SMALL_BLOCK = 128

#: Doublings of the trial speed where no facet bounds the speed at the start.
_DOUBLINGS = 64


@dataclass(frozen=True, eq=False)
class BrakingProfile:
    """The certified maximum-deceleration profiles, ``n = steps + 1`` nodes each.

    Attributes
    ----------
    sd : array, shape (..., K, n) — speed along the line, from the braking speed to 0.
    s : array, shape (..., K, n) — distance along the line (joint space).
    t : array, shape (..., K, n) — time, s.
    sdd : array, shape (..., K, n) — the deceleration used, u_min(s, sd^2) < 0.
    q, qdot, qddot : array, shape (..., K, n, d) — the motion q + s u, sd u, sdd u.
    forces : array, shape (..., K, n, m) — least-norm cable forces
        (:func:`cablecap.tensions`, ``"min_norm"``) producing it.
    tau : array, shape (..., K, n, k) — a hybrid robot's joint actuator forces.
    feasible : array of bool, shape (..., K, n) — whether ``tensions`` found forces.
    """

    sd: np.ndarray
    s: np.ndarray
    t: np.ndarray
    sdd: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    forces: np.ndarray
    tau: np.ndarray
    feasible: np.ndarray


@dataclass(frozen=True, eq=False)
class BrakingSpeed:
    """Braking speeds of poses ``(...)`` along K directions.

    Attributes
    ----------
    speed : array, shape (..., K) — the braking speed (>= 0, ``inf`` where no bound was
        found), in the norm of joint space.
    distance : array, shape (..., K) — the stopping distance s_end at that speed.
    directions : array, shape (K, d) — the unit directions.
    bisected : array of bool, shape (..., K) — where the limit curve's speed failed and
        bisection decided (accuracy ``xtol`` plus the integration's, see the module).
    profile : the braking profiles (``profile=True``), else None.
    """

    speed: np.ndarray
    distance: np.ndarray
    directions: np.ndarray
    bisected: np.ndarray
    profile: BrakingProfile | None = None


@dataclass(frozen=True, eq=False)
class BrakingMCS:
    """The least braking speed over directions, per pose ``(...)``.

    Attributes
    ----------
    speed : array, shape (...,) — min over the K directions evaluated.
    direction : array, shape (..., d) — the direction attaining it (the first on ties).
    distance : array, shape (...,) — the stopping distance along it.
    """

    speed: np.ndarray
    direction: np.ndarray
    distance: np.ndarray


def braking_directions(d: int, k: int = 26) -> np.ndarray:
    """A deterministic near-uniform set of K unit directions of R^d, ``(K, d)``.

    The first 2d rows are +e_1, -e_1, ..., +e_d, -e_d. For d = 3 and K = 26 the set is
    the 26 neighbours of a cube's centre (faces, edges, corners), normalised. Otherwise
    the rest is chosen by farthest-point selection, in antipodal pairs (a single row last
    when K is odd), from a fixed candidate set: the unscrambled Sobol points of [0, 1)^d
    (2^p of them, 2^p >= 64 K and >= 1024; the first, 0, and (1/2, ..., 1/2) left out)
    mapped to the sphere by the normal quantile function and normalised.

    Raises
    ------
    InputError : d < 1 or K < 2d.
    """
    if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or d < 1:
        raise InputError(f"braking_directions: d must be an integer >= 1, got {d!r}")
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 2 * d:
        raise InputError(
            f"braking_directions: K must be an integer >= 2 d = {2 * d} (the +-e_i), got {k!r}"
        )
    d, k = int(d), int(k)
    axes = np.zeros((2 * d, d))
    axes[np.arange(2 * d), np.repeat(np.arange(d), 2)] = np.tile([1.0, -1.0], d)
    if d == 3 and k == 26:
        cube = np.array(np.meshgrid(*[[-1, 0, 1]] * 3, indexing="ij")).reshape(3, -1).T
        cube = cube[np.any(cube != 0, axis=1)].astype(float)
        rest = cube[np.sum(cube != 0, axis=1) > 1]
        return np.concatenate([axes, rest / np.linalg.norm(rest, axis=1, keepdims=True)])
    from scipy.special import ndtri
    from scipy.stats import qmc

    power = max(10, math.ceil(math.log2(64 * k)))
    cand = ndtri(qmc.Sobol(d, scramble=False).random_base2(power)[1:])
    norm = np.linalg.norm(cand, axis=1, keepdims=True)
    # (1/2, ..., 1/2) maps to the origin: no direction.
    cand = cand[norm[:, 0] > 1e-9] / norm[norm[:, 0] > 1e-9]
    chosen = [axes]
    # Least distance of every candidate to the chosen rows (their antipodes are chosen too).
    near = np.min(np.linalg.norm(cand[:, None, :] - axes[None], axis=-1), axis=1)
    left = k - 2 * d
    while left > 0:
        pick = cand[int(np.argmax(near))]
        new = np.stack([pick, -pick]) if left >= 2 else pick[None]
        chosen.append(new)
        near = np.minimum(near, np.min(np.linalg.norm(cand[:, None, :] - new[None], axis=-1), 1))
        left -= new.shape[0]
    return np.concatenate(chosen)


def _directions(robot: Robot, directions: Any) -> np.ndarray:
    d = robot.dof
    if isinstance(directions, (int, np.integer)) and not isinstance(directions, bool):
        return braking_directions(d, int(directions))
    try:
        u = np.asarray(directions, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"directions: expected an int K or a (K, {d}) array") from None
    if u.ndim != 2 or u.shape[1] != d or u.shape[0] < 1:
        raise InputError(f"directions: expected shape (K, {d}), got {u.shape}")
    if not np.all(np.isfinite(u)):
        bad = np.argwhere(~np.isfinite(u))[0]
        raise InputError(f"directions: not finite at index {tuple(int(i) for i in bad)}")
    norm = np.linalg.norm(u, axis=1)
    if np.any(norm == 0):
        raise InputError(f"directions: row {int(np.flatnonzero(norm == 0)[0])} is zero")
    return u / norm[:, None]


def _bounds(robot: Robot, bounds: Any) -> tuple[np.ndarray, np.ndarray]:
    """Per coordinate ``(lo (d,), hi (d,))``: the caller's, else the joint limits; none
    (+-inf) on periodic coordinates."""
    d = robot.dof
    if bounds is None:
        lo, hi = [], []
        for lk in robot.links:
            n = lk.joint_type.dof
            lo += list(lk.q_min) if lk.q_min is not None else [-np.inf] * n
            hi += list(lk.q_max) if lk.q_max is not None else [np.inf] * n
        low, high = np.array(lo, dtype=float), np.array(hi, dtype=float)
    else:
        try:
            low, high = (np.broadcast_to(np.asarray(b, dtype=float), (d,)) for b in bounds)
        except (TypeError, ValueError):
            raise InputError(f"bounds: expected (lo, hi), each ({d},)") from None
        if np.any(np.isnan(low)) or np.any(np.isnan(high)) or np.any(low > high):
            raise InputError(f"bounds: need lo <= hi without NaN, got {low} and {high}")
    per = np.asarray(robot.periodic, dtype=bool)
    return np.where(per, -np.inf, low), np.where(per, np.inf, high)


@dataclass(frozen=True)
class _Lines:
    """The problems of one chunk: start poses and directions ``(P, d)``, how far each may
    go before a bound ``(P,)``."""

    robot: Robot
    q: np.ndarray
    u: np.ndarray
    w_ext: np.ndarray
    reach: np.ndarray


def _rows(lines: _Lines, index: np.ndarray, s: np.ndarray) -> tuple[Rows, np.ndarray]:
    """Facet rows ``(n, 2, H)`` of problems ``index`` at distances ``s (n,)`` along their
    lines, and the tolerance of each (FEASIBILITY_RTOL times W's size), ``(n,)``."""
    q = lines.q[index] + s[:, None] * lines.u[index]
    u = lines.u[index]
    dyn = dynamics(lines.robot, q)
    gens, lo, hi = wrench_generators(dyn, joint_columns(lines.robot))
    # Two compiled sizes: a small batch (bisection's last problems) is not padded to a
    # large block.
    block = _FACET_BLOCK if q.shape[0] > 4 * _SMALL_BLOCK else _SMALL_BLOCK
    hrep = wrench_facets(gens, lo, hi, block)
    wa = np.einsum("nij,nj->ni", dyn.M, u)
    rows = point_rows(hrep, wa, dyn.coriolis(u), dyn.G + lines.w_ext)
    size = np.sum(np.linalg.norm(gens, axis=-2) * np.maximum(np.abs(lo), np.abs(hi)), axis=-1)
    bad = ~np.isfinite(size)  # a cable without direction: nothing is certified there
    return rows, np.where(bad, -np.inf, FEASIBILITY_RTOL * size)


def _decel(rows: Rows, tol: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The maximum deceleration u_min at x ``(n,)`` and whether (u_min, x) satisfies every
    row within ``tol`` with u_min < 0."""
    lo, _ = u_range(rows, x)
    with np.errstate(invalid="ignore", over="ignore"):
        excess = rows.a * lo[:, None, None] + rows.b * x[:, None, None] - rows.c
    ok = np.isfinite(lo) & (lo < 0) & np.all(excess <= tol[:, None, None], axis=(1, 2))
    return lo, ok


def _held(rows: Rows, tol: np.ndarray) -> np.ndarray:
    """Whether (u, x) = (0, 0) satisfies every row: G (+ w_ext) in W. ``(n,)``."""
    return np.all(rows.c >= -tol[:, None, None], axis=(1, 2))


def _brake(
    lines: _Lines, index: np.ndarray, v: np.ndarray, steps: int, keep: bool = False
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray] | None]:
    """Integrate the maximum-deceleration curve of problems ``index`` from speeds ``v``
    (n,) to rest: RK4 in sigma = 1 - sd / v on [0, 1], ``steps`` steps.

    Returns whether each curve is feasible (at every stage, and held at the end; whether
    it stops within the bounds, ``s <= reach``, is the caller's to check), the stopping
    distance, and (``keep``) the nodes' sd, s, t, sdd ``(n, steps+1)``.
    """
    n = index.size
    h = 1.0 / steps
    ok = np.ones(n, dtype=bool)
    s, t = np.zeros(n), np.zeros(n)
    nodes = {k: np.zeros((n, steps + 1)) for k in ("sd", "s", "t", "sdd")} if keep else None

    def rate(sigma: float, s_at: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # Only the problems still passing are evaluated; the others move on with a
        # harmless rate (their result is discarded).
        live = np.flatnonzero(ok)
        if not live.size:
            return np.zeros(n), np.zeros(n), np.full(n, -1.0)
        sd = v[live] * (1.0 - sigma)
        rows, tol = _rows(lines, index[live], s_at[live])
        lo = np.full(n, -1.0)
        lo[live], good = _decel(rows, tol, sd * sd)
        ok[live[~good]] = False
        # d s / d sigma = v sd / |u_min|, d t / d sigma = v / |u_min|.
        speed = np.where(ok, -lo, 1.0)
        return v * v * (1.0 - sigma) / speed, v / speed, lo

    for k in range(steps):
        sigma = k * h
        k1s, k1t, lo = rate(sigma, s)
        if nodes is not None:
            nodes["sd"][:, k], nodes["s"][:, k], nodes["t"][:, k] = v * (1 - sigma), s, t
            nodes["sdd"][:, k] = lo
        k2s, k2t, _ = rate(sigma + h / 2, s + h / 2 * k1s)
        k3s, k3t, _ = rate(sigma + h / 2, s + h / 2 * k2s)
        k4s, k4t, _ = rate(sigma + h, s + h * k3s)
        s = s + h / 6 * (k1s + 2 * k2s + 2 * k3s + k4s)
        t = t + h / 6 * (k1t + 2 * k2t + 2 * k3t + k4t)
    live = np.flatnonzero(ok)
    lo = np.full(n, np.nan)
    if live.size:
        rows, tol = _rows(lines, index[live], s[live])
        lo[live] = u_range(rows, np.zeros(live.size))[0]
        ok[live] &= _held(rows, tol)
    if nodes is not None:
        nodes["sd"][:, steps], nodes["s"][:, steps], nodes["t"][:, steps] = 0.0, s, t
        nodes["sdd"][:, steps] = lo
    return ok, s, nodes


def _solve(lines: _Lines, steps: int, xtol: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Braking speed, distance and whether the search of step 3 decided, ``(P,)`` each."""
    p = lines.q.shape[0]
    all_ = np.arange(p)
    rows, tol = _rows(lines, all_, np.zeros(p))
    start = _held(rows, tol) & (lines.reach >= 0)
    _, x_hi = x_range(rows)
    speed, dist = np.zeros(p), np.zeros(p)
    searched = np.zeros(p, dtype=bool)
    hi_v = np.zeros(p)
    # Stopping distances past the bound of the smallest failing speed where that was its
    # only failure (NaN otherwise), and of the largest passing one (0 at speed 0).
    over, under = np.full(p, np.nan), -lines.reach.copy()

    def trial(index: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        feasible, s_end, _ = _brake(lines, index, v, steps)
        return feasible & (s_end <= lines.reach[index]), feasible, s_end

    # Step 2: the limit curve's speed, where finite.
    idx = np.flatnonzero(start & np.isfinite(x_hi) & (x_hi > 0))
    if idx.size:
        v = np.sqrt(x_hi[idx])
        passed, feasible, s_end = trial(idx, v)
        speed[idx[passed]], dist[idx[passed]] = v[passed], s_end[passed]
        under[idx[passed]] = s_end[passed] - lines.reach[idx[passed]]
        hi_v[idx[~passed]] = v[~passed]
        over[idx[~passed & feasible]] = (s_end - lines.reach[idx])[~passed & feasible]
        searched[idx[~passed]] = True
    # No facet bounds the speed at the start: double a trial speed until one fails.
    free = np.flatnonzero(start & ~np.isfinite(x_hi))
    if free.size:
        u0, _ = u_range(Rows(*(x[free] for x in rows)), np.zeros(free.size))
        reach = np.where(np.isfinite(lines.reach[free]), lines.reach[free], 1.0)
        guess = np.sqrt(2.0 * np.abs(np.where(np.isfinite(u0), u0, -1.0)) * reach)
        guess = np.where(guess > 0, guess, 1.0)
        open_ = np.ones(free.size, dtype=bool)
        for _ in range(_DOUBLINGS):
            at = np.flatnonzero(open_)
            if not at.size:
                break
            passed, feasible, s_end = trial(free[at], guess[at])
            good, bad = at[passed], at[~passed]
            speed[free[good]], dist[free[good]] = guess[good], s_end[passed]
            under[free[good]] = s_end[passed] - lines.reach[free[good]]
            hi_v[free[bad]] = guess[bad]
            bad_reach = at[~passed & feasible]
            over[free[bad_reach]] = (s_end - lines.reach[free[at]])[~passed & feasible]
            open_[bad] = False
            guess[good] *= 2.0
        speed[free[open_]] = np.inf
        searched[free[~open_]] = True
    # Step 3: search between the last passing speed and the first failing one.
    lo_v = speed.copy()
    first = hi_v.copy()
    work = np.flatnonzero(searched)
    while work.size:
        lo, hi = lo_v[work], hi_v[work]
        # Where both ends stopped feasibly and only the bound decided, the stopping
        # distance is smooth in v^2 (linear for a constant deceleration): interpolate the
        # speed that stops at the bound and try just below and just above it, which ends
        # the search in one round when the estimate is within xtol / 4. Elsewhere: bisect.
        smooth = np.isfinite(over[work]) & np.isfinite(under[work])
        with np.errstate(invalid="ignore", divide="ignore"):
            frac = -under[work] / (over[work] - under[work])
        est = np.sqrt(lo * lo + np.clip(frac, 0.0, 1.0) * (hi * hi - lo * lo))
        a = np.where(smooth, np.clip(est * (1 - xtol / 4), lo, hi), 0.5 * (lo + hi))
        b = np.clip(est * (1 + xtol / 4), lo, hi)
        two = smooth & (a < b)
        index = np.concatenate([work, work[two]])
        v = np.concatenate([a, b[two]])
        passed, feasible, s_end = trial(index, v)
        # Lower trials first, then the upper ones: each problem at most once per update.
        for part in (slice(0, work.size), slice(work.size, None)):
            ids, vv, ok, fe, se = index[part], v[part], passed[part], feasible[part], s_end[part]
            good = ok & (vv > lo_v[ids])
            lo_v[ids[good]], dist[ids[good]] = vv[good], se[good]
            under[ids[good]] = se[good] - lines.reach[ids[good]]
            bad = ~ok & (vv < hi_v[ids])
            hi_v[ids[bad]] = vv[bad]
            over[ids[bad]] = np.where(fe[bad], se[bad] - lines.reach[ids[bad]], np.nan)
        # Done within xtol of the speed, or below xtol of the first bracket (a speed 0).
        width = hi_v[work] - lo_v[work]
        work = work[(width > xtol * hi_v[work]) & (hi_v[work] > xtol * first[work])]
    speed[searched] = lo_v[searched]
    return speed, dist, searched


def braking_speed(
    robot: Robot,
    q: ArrayLike,
    directions: int | ArrayLike = 26,
    *,
    bounds: tuple[ArrayLike, ArrayLike] | None = None,
    w_ext: ArrayLike | None = None,
    profile: bool = False,
    steps: int = 16,
    xtol: float = 1e-6,
) -> BrakingSpeed:
    """The largest speed at which the robot can still brake to rest along each direction.

    Parameters
    ----------
    robot : the robot.
    q : array, shape (..., d) — poses.
    directions : int K (:func:`braking_directions` ``(d, K)``), or array (K, d) of
        directions (normalised here; zero rows refused).
    bounds : (lo, hi), each (d,) — where the robot must stop (e.g. a grid's box); default
        the robot's joint limits (none where it has none). Periodic coordinates have none.
    w_ext : array, shape (d,), optional — a constant external wrench, eq. (1).
    profile : also return the certified braking profiles with their cable forces.
    steps : RK4 steps of the maximum-deceleration curve (4 dynamics evaluations each).
    xtol : relative width of the bisection's final bracket (where bisection decides).

    Returns
    -------
    BrakingSpeed with arrays (..., K).

    Raises
    ------
    InputError : on a malformed q, directions, bounds, w_ext, steps or xtol.
    """
    qa = check_q(robot, q)
    u = _directions(robot, directions)
    low, high = _bounds(robot, bounds)
    d = robot.dof
    ext = np.zeros(d) if w_ext is None else np.asarray(w_ext, dtype=float)
    if ext.shape != (d,) or not np.all(np.isfinite(ext)):
        raise InputError(f"w_ext: expected a finite ({d},) wrench, got {w_ext!r}")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise InputError(f"steps: expected an integer >= 1, got {steps!r}")
    if not (isinstance(xtol, (int, float)) and 0 < xtol < 1):
        raise InputError(f"xtol: expected a number in (0, 1), got {xtol!r}")
    lead = qa.shape[:-1]
    k = u.shape[0]
    flat = qa.reshape(-1, d)
    npose = flat.shape[0]
    speed, dist = np.zeros(npose * k), np.zeros(npose * k)
    bisected = np.zeros(npose * k, dtype=bool)
    prof: dict[str, list[np.ndarray]] = {}
    for start in range(0, npose * k, _CHUNK):
        ids = np.arange(start, min(start + _CHUNK, npose * k))
        qs, us = flat[ids // k], u[ids % k]
        lines = _Lines(robot, qs, us, ext, _reach(qs, us, low, high))
        part = slice(start, start + ids.size)
        speed[part], dist[part], bisected[part] = _solve(lines, int(steps), float(xtol))
        if profile:
            for key, val in _profile(lines, speed[part], int(steps)).items():
                prof.setdefault(key, []).append(val)
    shape = (*lead, k)
    out_profile = None
    if profile:
        joined = {key: np.concatenate(val) for key, val in prof.items()}
        out_profile = BrakingProfile(
            **{key: val.reshape(*shape, *val.shape[1:]) for key, val in joined.items()}
        )
    return BrakingSpeed(
        speed.reshape(shape), dist.reshape(shape), u, bisected.reshape(shape), out_profile
    )


def _reach(q: np.ndarray, u: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """How far ``(P,)`` each line q + s u may go within [low, high]; -1 where q is outside."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ahead = np.where(u > 0, (high - q) / u, np.where(u < 0, (low - q) / u, np.inf))
    outside = np.any((q < low) | (q > high), axis=1)
    return np.where(outside, -1.0, np.min(ahead, axis=1))


def _profile(lines: _Lines, speed: np.ndarray, steps: int) -> dict[str, np.ndarray]:
    """The certified profile of every problem at its braking speed (rest where 0 or inf)."""
    p = speed.size
    v = np.where(np.isfinite(speed), speed, 0.0)
    _, _, nodes = _brake(lines, np.arange(p), v, steps, keep=True)
    assert nodes is not None
    zero = v == 0
    for key in ("sd", "s", "t", "sdd"):
        nodes[key][zero] = 0.0
    q = lines.q[:, None, :] + nodes["s"][..., None] * lines.u[:, None, :]
    qdot = nodes["sd"][..., None] * lines.u[:, None, :]
    qddot = nodes["sdd"][..., None] * lines.u[:, None, :]
    got = tensions(lines.robot, q, qdot, qddot, method="min_norm", w_ext=lines.w_ext)
    return {
        **nodes,
        "q": q,
        "qdot": qdot,
        "qddot": qddot,
        "forces": got.forces,
        "tau": got.tau,
        "feasible": got.feasible,
    }


def braking_mcs(
    robot: Robot,
    q: ArrayLike,
    directions: int | ArrayLike = 26,
    **options: Any,
) -> BrakingMCS:
    """The least braking speed over a set of directions, per pose.

    This certifies that from q, at any speed up to ``speed`` along any of the directions
    evaluated, the robot can brake to rest along that straight line within its force
    bounds (see :func:`braking_speed`, whose ``options`` it takes). It certifies nothing
    for directions in between, nor for braking along curves (which may do better: this is
    a property of straight-line braking).

    Returns
    -------
    BrakingMCS with speed (...,), direction (..., d), distance (...,).
    """
    if options.get("profile"):
        raise InputError("braking_mcs: profile is for braking_speed")
    got = braking_speed(robot, q, directions, **options)
    arg = np.argmin(got.speed, axis=-1)
    speed = np.take_along_axis(got.speed, arg[..., None], axis=-1)[..., 0]
    dist = np.take_along_axis(got.distance, arg[..., None], axis=-1)[..., 0]
    return BrakingMCS(speed, got.directions[arg], dist)
