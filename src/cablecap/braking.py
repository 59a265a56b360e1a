"""Certified braking speeds: how fast the robot may move at a pose and still stop.

For a pose q and a unit direction u of joint space, the braking speed is the largest
speed v (in the norm ||qdot|| of joint space, metres and radians mixed as the paper's
MCS) such that the robot starting at q with qdot = v u can come to rest along the
straight line q + s u (s >= 0) with every cable force (and a hybrid robot's joint
actuator forces) within bounds at every state, stopping at a pose where it can be held
at rest (G in W) inside the bounds (the robot's joint limits or the caller's box; periodic
coordinates have none) and within :data:`MAX_DISTANCE` of it. A pose outside the static
workspace, or outside the bounds, has braking speed 0.

Along the line q' = u and q'' = 0, so with x = sd^2 and u_s = sdd the needed wrench is

    w = M(q) u u_s + C(q, u) x + G(q) + w_ext,

and the phase plane of :mod:`cablecap.timeopt` applies unchanged (its machinery lives in
:mod:`cablecap._phase_plane`): at each s the feasible (u_s, x) set is a polygon cut out
by the facets of W, projected on x exactly by Fourier-Motzkin elimination.

Algorithm (reachability analysis, H. Pham and Q.-C. Pham, IEEE T-RO 34(3), 2018, with
"at rest anywhere" as the target)
-----------------------------------------------------------------------------------
On n + 1 points of a horizon [0, S] of each line (u_s constant on each step, so
x_i+1 = x_i + 2 ds u_s exactly; the wrench constraints at both ends of the step, their
interpolation scheme) the controllable sets K_i, the speeds at s_i from which the robot
can still come to rest at a held grid point, are computed from the last point back:
K_n = {0} where s_n is held; K_i is what reaches K_i+1, or rest exactly at s_i+1, in one
step, plus rest at s_i where that is held. Each is an interval of x (two intervals whose
union is not one keep the faster: the sets stay inside the true ones) from two
Fourier-Motzkin projections, batched over every line: no LP solver, no bisection, no
integration tolerance. The braking speed is sqrt(max K_0); a forward pass then brakes as
hard as K_i+1 allows (resting at the first point it can) for the distance and the
profile. S starts at twice the distance a constant deceleration stops in from the limit
curve's speed at s = 0 (the way to the bound where nothing bounds that speed) and is
tried again, the fastest stop of every horizon tried kept (each is certified): doubled
(within the bounds) where the stop needs more than half of it, and again while a doubling
raises the speed (a faster braking may rest further on, beyond the horizon); cut to
twice the stop's distance, once, where the stop needs less than a quarter of it (its
steps were too long for it); quartered where its steps are too long to allow any speed
from a held pose. At most :data:`_GROWTHS` + 2 horizons a line.

The profile may speed up before it slows down: at a high speed the Coriolis term can only
be balanced with an acceleration along the line, and the robot comes to rest further on.
It may also pass at speed through poses where it could not be held. A method that follows
only the maximum-deceleration curve from (0, v^2) while it decelerates finds neither, and
misses such speeds.

What is certified. The profile satisfies every facet of W (within
:data:`FEASIBILITY_RTOL` of W's size) at both ends of each of its steps and ends held
within the bounds; between the points it may leave W by an amount of second order in the
step (``tests/test_braking.py`` replays a profile by an LP over the forces). The speed
converges to the continuous problem's at first order in the step (``n``). Measured on
the 50 random lines of each paper robot that :func:`cablecap.validate.validate_braking`
draws (seed 0), against the fastest certificate found at n = 2,048 (planar) or 1,024 and
4,096 (spatial): the median shortfall is 1.1 % at n = 32 (90th percentile 5.7 %), 0.3 %
at n = 128, and 50 of 50 lines are within 1 % at n = 256 (planar); 2.8 % (7.5 %), 0.7 %,
and 47 of 50 (the worst 3.8 % short, 50 within 1 % at n = 1,024) on the spatial robot.
Raise ``n`` for a closer value; the cost is linear in it. Or ask for ``polish=True``: where
braking as hard as W allows is the line's fastest stop, the speed is refined to the
continuous problem's by the maximum-deceleration curve on a fine grid of the line and
bisection (:mod:`cablecap._braking_polish`; within 1e-6 relative of an independent
integration on both paper robots, ``tests/test_braking_exact.py``).

Execution. The n + 1 points of a chunk of lines get their dynamics and the facets of W
from the compiled kernels (:func:`cablecap.dynamics`, :func:`cablecap.sets.facets`); the
rest, the facet rows and both passes, is one compiled program per size (a ``lax.scan``
over the steps, the lines on the last axis), run through :func:`cablecap._batch.batched`,
so it is compiled once per robot structure and kept on disk like every kernel. A step's
rows are W at its two ends and the target's two rows: the Fourier-Motzkin pairs within
W's rows do not depend on the target and those with a target row are affine in it, so a
step eliminates W's rows once for both of its targets (K_i+1 and rest), the same numbers
as two full eliminations; row pairs that are a facet at no point of the chunk (the null
directions of a full-dimensional W) bound nothing and are left out. Chunks of lines run
on two threads.

Cost. Each line costs n + 1 evaluations of the dynamics and of W's facets (more where the
horizon changes: 51 points a line on average on the planar robot's grid at n = 32) and the
two passes: on the planar robot the facets take about a third of the time, the dynamics a
fifth and the passes a third; see ``benchmarks/bench_braking.py`` and the performance page.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import threading
from collections.abc import Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import jax
import numpy as np
from numpy.typing import ArrayLike

from . import _braking_passes as bp
from . import _braking_polish as fine
from ._batch import WORKERS, batched, check_q
from ._errors import InputError
from ._jax import float64
from ._phase_plane import u_range, wrench_facets, x_range
from .model import Robot
from .multibody import dynamics
from .tension_distribution import (
    joint_columns,
    quotient_generators,
    tensions,
    wrench_generators,
)

__all__ = [
    "DIRECTIONS",
    "FEASIBILITY_RTOL",
    "MAX_DISTANCE",
    "POINTS",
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

#: Directions per pose by default (+-e_i among them; for d = 3 the cube's 26).
DIRECTIONS = 26

#: Grid points (lines x points along them) per chunk: bounds the memory of the facet
#: rows and of the eliminations.
_POINTS_PER_CHUNK = 1 << 15

#: Lines per compiled call of the two passes (``_braking_passes.passes``), at most; fewer
#: run at the sizes of :data:`cablecap._batch.LADDER`.
_LINES = 512

#: Poses per call of the facet kernel here (one compiled size per robot).
_FACET_BLOCK = 2048

#: The facet kernel's block for small batches.
_SMALL_BLOCK = 128


@dataclass(frozen=True, eq=False)
class BrakingProfile:
    """The certified braking profiles, ``n + 1`` nodes each (the stop and after it: rest).

    Attributes
    ----------
    sd : array, shape (..., K, n+1) — speed along the line, from the braking speed to 0
        (then 0).
    s : array, shape (..., K, n+1) — distance along the line (joint space), on the grid
        of the line's horizon.
    t : array, shape (..., K, n+1) — time, s (constant from the stop on).
    sdd : array, shape (..., K, n+1) — d^2s/dt^2 on the step that starts at each node
        (constant on it; negative where braking, positive where the robot must first
        speed up; 0 from the stop on).
    q, qdot, qddot : array, shape (..., K, n+1, d) — the motion q + s u, sd u, sdd u.
    forces : array, shape (..., K, n+1, m) — least-norm cable forces
        (:func:`cablecap.tensions`, ``"min_norm"``) producing it.
    tau : array, shape (..., K, n+1, k) — a hybrid robot's joint actuator forces.
    feasible : array of bool, shape (..., K, n+1) — whether ``tensions`` found forces.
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
    profile : the braking profiles (``profile=True``), else None.
    polished : array of bool, shape (..., K) — with ``polish=True``, where the speed and
        distance are the continuous problem's (:mod:`cablecap._braking_polish`); else None.
    """

    speed: np.ndarray
    distance: np.ndarray
    directions: np.ndarray
    profile: BrakingProfile | None = None
    polished: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class BrakingMCS:
    """The least braking speed over directions, per pose ``(...)``.

    Attributes
    ----------
    speed : array, shape (...,) — min over the K directions evaluated.
    direction : array, shape (..., d) — the direction attaining it (the first on ties).
    distance : array, shape (...,) — the stopping distance along it.
    index : array of int, shape (...,) — its row in ``directions``.
    directions : array, shape (K, d) — the directions evaluated.
    """

    speed: np.ndarray
    direction: np.ndarray
    distance: np.ndarray
    index: np.ndarray
    directions: np.ndarray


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


def _points(lines: _Lines, index: np.ndarray, s: np.ndarray) -> bp.Points:
    """The phase plane's inputs (``_braking_passes.Points``) ``(n,)`` of problems ``index``
    at distances ``s (n,)`` along their lines, from the compiled dynamics and facets."""
    q = lines.q[index] + s[:, None] * lines.u[index]
    dyn = dynamics(lines.robot, q)
    joints = joint_columns(lines.robot)
    # Unbounded joint actuators meet their rows whatever the motion needs: the phase plane
    # is that of the other rows R (W = Z + span(E_U), quotient_generators).
    gens, lo, hi, rows = quotient_generators(lines.robot, joints, *wrench_generators(dyn, joints))
    # A cable without direction (zero length, an undefined pulley): no wrench set there.
    # Its rows are made infeasible (0 u + 0 x <= -1) in bp.facet_rows, so no motion passes.
    bad = ~np.all(np.isfinite(gens), axis=(-2, -1)) | ~np.all(np.isfinite(dyn.G), axis=-1)
    gens = np.where(bad[:, None, None], np.eye(*gens.shape[-2:]), gens)
    # Two compiled sizes: a small batch is not padded to a large block.
    block = _FACET_BLOCK if q.shape[0] > 4 * _SMALL_BLOCK else _SMALL_BLOCK
    hrep = wrench_facets(gens, lo, hi, block)
    size = np.sum(np.linalg.norm(gens, axis=-2) * np.maximum(np.abs(lo), np.abs(hi)), axis=-1)
    tol = np.where(bad, -np.inf, FEASIBILITY_RTOL * size)
    load = (dyn.G + lines.w_ext)[:, rows]
    return bp.Points(
        hrep.normals, hrep.offsets, hrep.valid, dyn.M[:, rows], dyn.N[:, rows], load, tol, bad
    )


def _degenerate(lines: _Lines) -> np.ndarray:
    """Lines ``(p,)`` whose start pose has no wrench set (a cable without direction)."""
    dyn = dynamics(lines.robot, lines.q)
    return ~np.all(np.isfinite(dyn.L), axis=(-2, -1)) | ~np.all(np.isfinite(dyn.G), axis=-1)


#: Grid points along each line's horizon (the stopping distance it may use), by default:
#: the accuracy is first order in the step (see the module docstring).
POINTS = 32

#: The longest way to rest considered, in joint-space units (a turn of a revolute joint;
#: as many metres of a prismatic one): where no bound comes sooner, the robot must stop
#: within it. Without it a line where the speed is bounded only by rounding (no Coriolis
#: term at the pose, e.g. the planar arm at q2 = 0) would get a horizon of 1e16 rad.
MAX_DISTANCE = 2 * math.pi

#: How many times, at most, the horizon of a line is doubled where a longer one may allow
#: more speed (or quartered where it allows no speed at all), beside one refinement.
_GROWTHS = 6

#: A doubling of the horizon that raised the speed by more than this fraction is followed
#: by another (within :data:`_GROWTHS`).
_GAIN = 1e-3


def _solve(lines: _Lines, n: int) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Braking speed ``(p,)``, stopping distance ``(p,)`` and the stop's nodes (s, x, u,
    each ``(p, n+1)``) of the lines: controllable sets on n+1 points of up to
    :data:`_GROWTHS` + 2 horizons a line (the module docstring says which), the fastest
    stop kept."""
    p = lines.q.shape[0]
    rows0, held0 = bp.facet_rows(_points(lines, np.arange(p), np.zeros(p)), lines.u)
    _, x_hi = x_range(rows0)
    held0 &= lines.reach >= 0
    # A first horizon: the distance a constant deceleration u_min(0, x/2) stops in from
    # the limit curve's x, twice over.
    x_top = np.where(np.isfinite(x_hi) & (x_hi > 0), x_hi, 1.0)
    decel, _ = u_range(rows0, 0.5 * x_top)
    with np.errstate(divide="ignore", invalid="ignore"):
        guess = np.where(np.isfinite(decel) & (decel < 0), x_top / -decel, 1.0)
    # Nothing bounds the speed at the start (no Coriolis term along the line): the way to
    # the bound, where there is one, is the horizon that allows the most.
    reach = np.minimum(np.maximum(lines.reach, 0.0), MAX_DISTANCE)
    guess = np.where(~np.isfinite(x_hi), reach, guess)
    horizon = np.minimum(guess, reach)
    speed, dist = np.zeros(p), np.zeros(p)
    nodes = {k: np.zeros((p, n + 1)) for k in ("s", "x", "u")}
    # Whether a line's last horizon was a doubling, and whether it was already refined.
    grew, refined = np.zeros(p, dtype=bool), np.zeros(p, dtype=bool)
    todo = np.flatnonzero(held0 & (horizon > 0))
    for _ in range(_GROWTHS + 2):
        if not todo.size:
            break
        s = horizon[todo, None] * (np.arange(n + 1) / n)[None, :]
        pts = _points(lines, np.repeat(todo, n + 1), s.reshape(-1))
        pts = bp.Points(*(x.reshape(todo.size, n + 1, *x.shape[1:]) for x in pts))
        h = 2.0 * horizon[todo] / n
        columns = bp.columns(pts.valid, pts.load.shape[-1])  # W's dimension, rows R
        got = batched(
            lines.robot,
            bp.passes,
            *pts,
            lines.u[todo],
            h,
            static=(columns,),
            batch_ndim=1,
            chunk=_LINES,
        )
        x0, x, u, stop = got
        # Every horizon's stop is certified: the fastest is kept.
        before = speed[todo]
        better = np.sqrt(x0) > before
        at = todo[better]
        speed[at] = np.sqrt(x0[better])
        stop_s = s[np.arange(todo.size), np.minimum(stop, n)]
        dist[at] = stop_s[better]
        # At rest from the stop on.
        s = np.where(np.arange(n + 1)[None, :] > stop[:, None], stop_s[:, None], s)
        for key, val in (("s", s), ("x", x), ("u", u)):
            nodes[key][at] = val[better]
        room = (horizon[todo] < reach[todo]) & (x0 > 0) & (x0 < (1 - bp.ROUNDING) * x_hi[todo])
        # Needed the whole horizon (or did not stop) below the limit curve's speed at the
        # start, which no horizon exceeds: a longer one may allow more speed. So may one
        # where the stop needed more than half of it, or the next doubling where this one
        # raised the speed: a faster stop may rest further on, beyond the horizon.
        raised = x0 > (1 + _GAIN) ** 2 * before**2
        late = np.where(grew[todo], raised, 2 * stop > n)
        longer = room & ((stop >= n) | late)
        # A stop within the first quarter of the horizon had steps too long for it (the
        # error is first order in them): once, a horizon twice the stop's distance.
        finer = ~longer & ~refined[todo] & (x0 > 0) & (4 * stop < n)
        # No speed at all from a held pose: the steps were too long to stop within
        # (the sets on a coarse grid are empty); a shorter horizon refines them.
        shorter = (x0 == 0) & (before == 0)
        horizon[todo[longer]] = np.minimum(2.0 * horizon[todo[longer]], reach[todo[longer]])
        horizon[todo[finer]] = 2.0 * stop_s[finer]
        horizon[todo[shorter]] *= 0.25
        grew[todo] = longer
        refined[todo[finer]] = True
        todo = todo[longer | finer | shorter]
    return speed, dist, nodes


@float64
def braking_speed(
    robot: Robot,
    q: ArrayLike,
    directions: int | ArrayLike = DIRECTIONS,
    *,
    bounds: tuple[ArrayLike, ArrayLike] | None = None,
    w_ext: ArrayLike | None = None,
    profile: bool = False,
    n: int = POINTS,
    polish: bool = False,
) -> BrakingSpeed:
    """The largest speed at which the robot can still come to rest along each direction.

    On a robot with unbounded joint actuators the phase plane is that of the rows their
    coordinates leave (the free actuators meet their own rows whatever the line needs):
    the same speeds as with bounds too large to bind.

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
    n : steps along each line's horizon (n + 1 evaluations of the dynamics and of W's
        facets per line and horizon; the accuracy is first order in 1 / n).
    polish : refine each speed to the continuous problem's, where braking as hard as W
        allows is the line's fastest stop: the maximum-deceleration curve on a fine grid
        of the line and bisection on the speed (:mod:`cablecap._braking_polish`; within
        1e-6 relative). Used where that curve rests from 0.9 times the certificate's
        speed and its threshold is not below the certificate's by more than
        :data:`POLISH_SLACK`; elsewhere (where braking less hard at first does better) the
        certificate stays. Costs seconds of numpy per batch of lines (the performance
        page): for poses and paths, not grids. ``profile`` keeps the certificate's
        profile.

    Returns
    -------
    BrakingSpeed with arrays (..., K).

    Raises
    ------
    InputError : on a malformed q, directions, bounds, w_ext or n.
    """
    qa = check_q(robot, q)
    u = _directions(robot, directions)
    low, high = _bounds(robot, bounds)
    d = robot.dof
    ext = np.zeros(d) if w_ext is None else np.asarray(w_ext, dtype=float)
    if ext.shape != (d,) or not np.all(np.isfinite(ext)):
        raise InputError(f"w_ext: expected a finite ({d},) wrench, got {w_ext!r}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f"n: expected an integer >= 1, got {n!r}")
    n = int(n)
    lead = qa.shape[:-1]
    k = u.shape[0]
    if len(robot.unbounded_coordinates) == d:
        # Every coordinate has an unbounded actuator: the robot stops at once from any speed.
        inf = np.full((*lead, k), np.inf)
        return BrakingSpeed(inf, np.zeros((*lead, k)), u, None, None)
    flat = qa.reshape(-1, d)
    total = flat.shape[0] * k
    speed, dist = np.zeros(total), np.zeros(total)
    polished = np.zeros(total, dtype=bool)
    prof: dict[str, list[np.ndarray]] = {}
    chunk = max(16, _POINTS_PER_CHUNK // (n + 1))
    # JAX's float64 switch and default device are thread-local: carried into the workers.
    x64, device = jax.config.jax_enable_x64, jax.config.jax_default_device

    def run(start: int) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        with jax.enable_x64(x64), jax.default_device(device):
            ids = np.arange(start, min(start + chunk, total))
            qs, us = flat[ids // k], u[ids % k]
            lines = _Lines(robot, qs, us, ext, _reach(qs, us, low, high))
            got_speed, got_dist, nodes = _solve(lines, n)
            if polish:
                polished[ids] = _polish(lines, got_speed, got_dist)
            # Undefined where the pose itself is (NaN: flagged in a grid, not a speed of 0).
            undefined = _degenerate(lines)
            got_speed[undefined], got_dist[undefined] = np.nan, np.nan
            return got_speed, got_dist, _profile(lines, nodes) if profile else {}

    starts = range(0, total, chunk)
    # Chunks in flight on WORKERS threads (each runs its compiled programs one at a time):
    # every part of a chunk (the facets, the numpy around them, the passes) then keeps a
    # core busy. A caller's own threads (dask) already do; results do not depend on it.
    parallel = WORKERS > 1 and len(starts) > 1
    parallel = parallel and threading.current_thread() is threading.main_thread()
    with ThreadPoolExecutor(WORKERS) if parallel else contextlib.nullcontext() as pool:
        done: Iterable[tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]] = map(run, starts)
        if pool is not None:
            # Each task in a copy of this thread's context: cablecap._batch.fixed_batch holds.
            tasks = [pool.submit(contextvars.copy_context().run, run, st) for st in starts]
            done = (task.result() for task in tasks)
        for start, (got_speed, got_dist, nodes) in zip(starts, done, strict=True):
            speed[start : start + got_speed.size] = got_speed
            dist[start : start + got_speed.size] = got_dist
            for key, val in nodes.items():
                prof.setdefault(key, []).append(val)
    shape = (*lead, k)
    out_profile = None
    if profile:
        joined = {key: np.concatenate(val) for key, val in prof.items()}
        out_profile = BrakingProfile(
            **{key: val.reshape(*shape, *val.shape[1:]) for key, val in joined.items()}
        )
    return BrakingSpeed(
        speed.reshape(shape),
        dist.reshape(shape),
        u,
        out_profile,
        polished.reshape(shape) if polish else None,
    )


#: With ``polish``, the continuous threshold replaces the certificate where it is at least
#: (1 - POLISH_SLACK) times it: the certificate may exceed the continuous speed by the
#: second-order amount it leaves W between its points, but not by more.
POLISH_SLACK = 1e-3

#: Bytes of fine-grid rows per batch of lines polished together.
_POLISH_BYTES = 1 << 26


def _polish(lines: _Lines, speed: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Replace, in place, the certificate's speeds and distances ``(p,)`` of the lines by
    their continuous values where :mod:`cablecap._braking_polish` applies; where it did."""
    todo = np.flatnonzero((speed > 0) & np.isfinite(speed))
    done = np.zeros(speed.shape, dtype=bool)
    if not todo.size:
        return done
    reach = np.minimum(np.maximum(lines.reach, 0.0), MAX_DISTANCE)

    def rows_at(index: np.ndarray, s: np.ndarray) -> tuple[Any, np.ndarray]:
        pts = _points(lines, index, s)
        rows, _ = bp.facet_rows(pts, lines.u[index])
        return rows, pts.tol

    # Rows per point: 2 H of (a, b, c), H from the facets at one pose.
    probe, _ = rows_at(todo[:1], np.zeros(1))
    per_line = 3 * probe.a.size * 8 * (fine.FINE + 1)
    batch = max(1, _POLISH_BYTES // per_line)
    for part in np.array_split(todo, -(-todo.size // batch)):
        horizon = np.minimum(2.0 * dist[part], reach[part])

        def local(index: np.ndarray, s: np.ndarray, part: np.ndarray = part) -> Any:
            return rows_at(part[index], s)

        got = fine.refine(local, horizon, speed[part])
        take = got.used & (got.speed >= (1 - POLISH_SLACK) * speed[part])
        speed[part[take]], dist[part[take]] = got.speed[take], got.distance[take]
        done[part[take]] = True
    return done


def _reach(q: np.ndarray, u: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """How far ``(P,)`` each line q + s u may go within [low, high]; -1 where q is outside."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ahead = np.where(u > 0, (high - q) / u, np.where(u < 0, (low - q) / u, np.inf))
    outside = np.any((q < low) | (q > high), axis=1)
    return np.where(outside, -1.0, np.min(ahead, axis=1))


def _profile(lines: _Lines, nodes: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The certified profile of every line from the forward pass's nodes: speed, time,
    the motion and the least-norm forces producing it, each ``(p, n+1, ...)``."""
    s, x, sdd = nodes["s"], nodes["x"], nodes["u"]
    sd = np.sqrt(np.maximum(x, 0.0))
    # u_s is constant on each step: dt = 2 ds / (sd_i + sd_i+1), exactly; 0 after the stop.
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = np.where(
            sd[:, :-1] + sd[:, 1:] > 0, 2 * np.diff(s, axis=1) / (sd[:, :-1] + sd[:, 1:]), 0.0
        )
    t = np.concatenate([np.zeros((s.shape[0], 1)), np.cumsum(dt, axis=1)], axis=1)
    q = lines.q[:, None, :] + s[..., None] * lines.u[:, None, :]
    qdot = sd[..., None] * lines.u[:, None, :]
    qddot = sdd[..., None] * lines.u[:, None, :]
    got = tensions(lines.robot, q, qdot, qddot, method="min_norm", w_ext=lines.w_ext)
    return {
        "sd": sd,
        "s": s,
        "t": t,
        "sdd": sdd,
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
    directions: int | ArrayLike = DIRECTIONS,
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
    return BrakingMCS(speed, got.directions[arg], dist, arg, got.directions)
