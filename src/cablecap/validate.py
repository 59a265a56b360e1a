"""Check the MCS by simulation: below V_max the robot can always be brought to rest.

From random states — q a grid pose of the PCW, qdot in a random direction with
||qdot|| = V_max(q) — a braking controller asks for the constant deceleration of eq. (23),
a = varrho_min - kappa_max V_max^2, along -qdot, where varrho_min and kappa_max are taken
over the neighbourhood of radius r = i* dq that gave V_max (Algorithm 1). Eq. (24) is
exactly V_max^2 = 2 a r, so the robot should stop within r, with every requested
acceleration inside the available set (the bounded least-squares forces then have zero
residual). A violation is a state where the forces could not produce the braking
acceleration, or where the robot left the neighbourhood before stopping.

:func:`validate_braking` (and :func:`check_braking`, which takes the speeds to check)
does the same for the certified braking speeds of :mod:`cablecap.braking`, from both
sides of each speed: see :func:`check_braking` for what each of its checks shows.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike

from ._batch import check_q
from ._errors import InputError, SolverError
from ._line_drive import STOPPED, VIOLATED, Lines, drive, first_stop, stop_box
from ._progress import Progress, tell, within
from .braking import BrakingSpeed, braking_directions, braking_speed
from .controllable_speed import box_extreme, grid_axes, mcs_steps
from .model import Robot
from .simulation import simulate
from .tension_distribution import require_bounded

#: A braking step counts as produced when its wrench residual is below this fraction of
#: the wrench needed (bounded least squares stops at ~1e-10 relative).
RESIDUAL_RTOL = 1e-6


@dataclass(frozen=True)
class MCSValidation:
    """Outcome of :func:`validate_mcs`.

    Attributes
    ----------
    samples : number of simulated states.
    violations : states where braking failed (residual) or left the neighbourhood.
    residual_violations, excursion_violations : the two kinds, counted separately.
    worst_residual : largest relative wrench residual over all steps and states.
    worst_excursion : largest (distance travelled before rest) / r, per axis box norm;
        <= 1 means the robot stopped inside its neighbourhood.
    mean_stop_time : mean time to rest, s.
    """

    samples: int
    violations: int
    residual_violations: int
    excursion_violations: int
    worst_residual: float
    worst_excursion: float
    mean_stop_time: float


def _box_extreme(
    a: np.ndarray,
    idx: tuple[int, ...],
    i: int,
    periodic: list[bool],
    op: Callable[[np.ndarray], Any],
) -> float:
    """min or max of ``a`` over the box of i cells around ``idx`` (wrap or clip per axis)."""
    sl = []
    for ax, (c, n) in enumerate(zip(idx, a.shape, strict=True)):
        r = np.arange(c - i, c + i + 1)
        sl.append(np.mod(r, n) if periodic[ax] else np.unique(np.clip(r, 0, n - 1)))
    return float(op(a[np.ix_(*sl)]))


def _draw(mask: np.ndarray, samples: int, rng: np.random.Generator, empty: str) -> np.ndarray:
    """``samples`` grid cells ``(samples, mask.ndim)`` drawn with replacement among those
    where ``mask`` holds; InputError ``empty`` where it holds nowhere."""
    candidates = np.argwhere(mask)
    if candidates.size == 0:
        raise InputError(empty)
    return candidates[rng.integers(0, len(candidates), samples)]


def _grid_poses(
    robot: Robot, ds: xr.Dataset, dims: list[str], picks: np.ndarray
) -> tuple[np.ndarray, list[int]]:
    """Poses ``(n, d)`` of the grid cells ``picks (n, len(dims))``, fixed coordinates (e.g.
    a constant orientation) filled in, and the robot-coordinate index of every dim."""
    q0 = np.zeros((picks.shape[0], robot.dof))
    for name in robot.coordinates:
        if name not in dims:
            q0[:, robot.coordinates.index(name)] = float(ds[name].values)
    index = [robot.coordinates.index(d) for d in dims]
    for ax, d in enumerate(dims):
        q0[:, index[ax]] = ds[d].values[picks[:, ax]]
    return q0, index


def validate_mcs(
    robot: Robot,
    ds: xr.Dataset,
    *,
    samples: int = 1000,
    steps: int = 100,
    seed: int = 0,
    progress: Progress | None = None,
) -> MCSValidation:
    """Simulate ``samples`` braking manoeuvres from V_max (see the module docstring).

    ``ds`` is a workspace Dataset with ``seacm`` and ``kappa`` over a grid
    (:func:`cablecap.workspace.evaluate_grid`); the MCS is recomputed from it with the box
    neighbourhood (the paper's setting) so that the radius of each pose is known.
    ``progress`` gets the simulation's steps as stage ``"braking: steps"``
    (:mod:`cablecap._progress`).
    """
    if samples < 1 or steps < 2:
        raise InputError(f"validate_mcs: need samples >= 1 and steps >= 2, got {samples}, {steps}")
    for need in ("seacm", "kappa"):
        if need not in ds:
            raise InputError(f"validate_mcs needs the {need!r} variable in the dataset")
    dims, periodic, step = grid_axes(ds["seacm"])
    seacm = ds["seacm"].values
    kappa = ds["kappa"].values
    v_max, best_i = mcs_steps(seacm, kappa, step, periodic, shape="box")
    rho = np.where(np.isnan(seacm), 0.0, np.maximum(seacm, 0.0))
    kap = np.where(np.isnan(kappa), np.inf, kappa)
    rng = np.random.default_rng(seed)
    picks = _draw(v_max > 0, samples, rng, "validate_mcs: the grid has no pose with a positive MCS")
    q0, coord_index = _grid_poses(robot, ds, dims, picks)
    v0 = np.zeros_like(q0)
    decel = np.empty(samples)
    radius = np.empty(samples)
    for k, idx in enumerate(map(tuple, picks)):
        i = int(best_i[idx])
        rho_min = _box_extreme(rho, idx, i, periodic, np.min)
        kap_max = _box_extreme(kap, idx, i, periodic, np.max)
        v = float(v_max[idx])
        decel[k] = rho_min - kap_max * v * v  # eq. (23)
        radius[k] = i * step
        u = rng.normal(size=len(dims))
        v0[k, coord_index] = v * u / np.linalg.norm(u)
    direction = v0 / np.linalg.norm(v0, axis=1, keepdims=True)
    dt = np.linalg.norm(v0, axis=1) / decel / steps

    def brake(_t: np.ndarray, _q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        speed = np.linalg.norm(qdot, axis=1, keepdims=True)
        return -decel[:, None] * qdot / np.where(speed > 0, speed, 1.0)

    def at_rest(_q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        # Stopped once the velocity no longer points forward (the braking overshoots by at
        # most one step): constant deceleration along -qdot keeps the direction fixed.
        return np.einsum("nd,nd->n", qdot, direction) <= 1e-12 * np.linalg.norm(v0, axis=1)

    traj = simulate(
        robot,
        q0,
        v0,
        dt,
        steps + 2,
        desired=brake,
        stop=at_rest,
        record_forces=False,
        progress=within(progress, "braking"),
    )
    # Residuals are wrenches; relative to the braking wrench scale (decel ~ M^-1 w).
    rel_res = traj.residual / (np.abs(decel) + 1.0)[None, :]
    worst_res = rel_res.max(axis=0)
    per = np.asarray(periodic)
    delta = traj.q[:, :, coord_index] - q0[None, :, coord_index]
    delta = np.where(per, (delta + np.pi) % (2 * np.pi) - np.pi, delta)
    excursion = np.abs(delta).max(axis=(0, 2)) / radius
    res_bad = worst_res > RESIDUAL_RTOL
    exc_bad = excursion > 1.0 + 2.0 / steps  # one step of overshoot
    return MCSValidation(
        samples=samples,
        violations=int(np.sum(res_bad | exc_bad)),
        residual_violations=int(res_bad.sum()),
        excursion_violations=int(exc_bad.sum()),
        worst_residual=float(worst_res.max()),
        worst_excursion=float(excursion.max()),
        mean_stop_time=float(traj.t[-1].mean()),
    )


@dataclass(frozen=True)
class ControllabilityCheck:
    """Outcome of :func:`positive_controllability`.

    Attributes
    ----------
    samples : number of (start, target) pairs simulated.
    reached : pairs where the robot came to rest at the target (within ``tol`` of the
        offset) with every commanded acceleration produced by forces within bounds.
    success_rate : reached / samples.
    worst_residual : largest relative wrench residual over all steps and pairs.
    """

    samples: int
    reached: int
    success_rate: float
    worst_residual: float


def positive_controllability(
    robot: Robot,
    ds: xr.Dataset,
    *,
    samples: int = 200,
    offset_cells: float = 2.0,
    share: float = 0.5,
    steps: int = 300,
    tol: float = 1e-2,
    seed: int = 0,
    progress: Progress | None = None,
) -> ControllabilityCheck:
    """Theorem 2 in simulation: from rest at PCW grid poses, reach random nearby poses.

    Each start q0 has SEACM > 0 on the whole box of ``offset_cells`` grid steps around it,
    and the target is q0 plus a random offset of that length. A critically damped PD law
    asks for qdd = w^2 (q_t - q) - 2 w qdot, with w chosen so that the largest command,
    w^2 |offset|, is ``share`` of the smallest SEACM over that box: by eq. (15) such
    accelerations are available at rest in every direction there (the velocities stay
    small, so the Coriolis terms of eq. (12) take little of the rest). A pair counts as
    reached when the robot ends within ``tol`` of the offset from the target, nearly at
    rest, and every command was produced (non-negative forces within their bounds).
    ``progress`` gets the simulation's steps as stage ``"controllability: steps"``
    (:mod:`cablecap._progress`).
    """
    if samples < 1 or not 0 < share < 1 or offset_cells <= 0:
        raise InputError("positive_controllability: need samples >= 1, 0 < share < 1, offset > 0")
    dims, periodic, step = grid_axes(ds["seacm"])
    seacm = np.nan_to_num(ds["seacm"].values, nan=0.0)
    # The capability the manoeuvre may rely on: the smallest SEACM over the box that holds
    # every pose of the motion (offset_cells around the start; the PD path stays in it).
    reach = int(np.ceil(offset_cells))
    floor = box_extreme(seacm, reach, periodic)
    rng = np.random.default_rng(seed)
    picks = _draw(
        floor > 0, samples, rng, "positive_controllability: no grid pose has SEACM > 0 around it"
    )
    q0, index = _grid_poses(robot, ds, dims, picks)
    u = rng.normal(size=(samples, len(dims)))
    offset = np.zeros_like(q0)
    offset[:, index] = offset_cells * step * u / np.linalg.norm(u, axis=1, keepdims=True)
    target = q0 + offset
    cap = share * floor[tuple(picks.T)]
    size = offset_cells * step
    omega = np.sqrt(cap / size)

    def pd(_t: np.ndarray, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        return omega[:, None] ** 2 * (target - q) - 2.0 * omega[:, None] * qdot

    dt = 12.0 / omega / steps  # 12 time constants: the error decays to ~1e-4
    traj = simulate(
        robot,
        q0,
        np.zeros_like(q0),
        dt,
        steps,
        desired=pd,
        record_forces=False,
        progress=within(progress, "controllability"),
    )
    rel_res = (traj.residual / (cap + 1.0)[None, :]).max(axis=0)
    error = np.linalg.norm(traj.q[-1] - target, axis=1) / size
    speed = np.linalg.norm(traj.qdot[-1], axis=1) / (omega * size)
    ok = (rel_res <= RESIDUAL_RTOL) & (error <= tol) & (speed <= tol)
    return ControllabilityCheck(samples, int(ok.sum()), float(ok.mean()), float(rel_res.max()))


#: The braking check's margin: the robot must come to rest from (1 - margin) v and must
#: not from (1 + margin) v.
BRAKING_MARGIN = 0.01

#: Points per line of the speeds checked (``braking_speed``'s n). The speed is first order
#: in 1 / n: at its default 32 a tenth of the planar robot's lines are 4 % slower than the
#: continuous speed (:mod:`cablecap.braking`), which a 1 % margin counts as not tight.
BRAKING_POINTS = 256

#: The reference speed of the tightness check has this many times the points per line.
REFINE = 4

#: The braking from below the speed is steered onto the certified profile's sd^2(s)
#: within this fraction of its stopping distance.
MERGE = 0.05

#: A simulated braking counts as on its line while its distance from the line stays below
#: this fraction of the distance travelled (the LP's forces keep it there to its tolerance).
LINE_RTOL = 1e-6


@dataclass(frozen=True)
class BrakingValidation:
    """Outcome of :func:`check_braking` (and :func:`validate_braking`).

    Attributes
    ----------
    pairs : (pose, direction) pairs checked.
    skipped : pairs left out: their certified speed is 0 (nothing brakes), NaN or inf.
    violations : pairs failing a check: ``below_failed + not_tight + above_stopped``.
    below_stopped, below_failed : (a) from (1 - margin) v the simulated robot came to rest
        at a held pose within the bounds, on the line, every force within its bounds; or
        not.
    below_violated : (a) of the failures, those where no forces within bounds could keep
        the robot on the line.
    worst_deviation : (a) largest |sdd - sdd_profile| over the largest |sdd_profile| of the
        pair: how far the forces had to depart from the profile to stay within bounds.
    worst_line_error : (a) largest distance from the line over the distance travelled.
    worst_final_speed : (a) over the pairs that passed, the largest speed at the stop over
        the start speed (the overshoot of the step that crosses zero speed; NaN if none).
    tight, not_tight : (b) the braking speed of the line at ``refine`` times the points is
        below (1 + margin) v, or not.
    worst_ratio : (b) largest (that reference speed) / v.
    above_failed, above_stopped : (b) the maximum-deceleration simulation from
        (1 + margin) v failed, as it must; or came to rest at a held pose within the
        bounds (a counterexample to the speed).
    above_violated : (b) of the failures, those where no forces within bounds could keep
        the robot on the line (the others stopped where it cannot be held, left the bounds
        or did not stop within the horizon).
    least_excess : (b) over those, the least amount (N; N m for a hybrid robot's joint
        actuators) by which some force had to exceed its bounds to keep the robot on the
        line at the state that failed: how clear the failures are (inf where none).
    """

    pairs: int
    skipped: int
    violations: int
    below_stopped: int
    below_failed: int
    below_violated: int
    worst_deviation: float
    worst_line_error: float
    worst_final_speed: float
    tight: int
    not_tight: int
    worst_ratio: float
    above_failed: int
    above_stopped: int
    above_violated: int
    least_excess: float


def validate_braking(
    robot: Robot,
    ds: xr.Dataset,
    *,
    samples: int = 50,
    directions: int | None = None,
    seed: int = 0,
    margin: float = BRAKING_MARGIN,
    n: int = BRAKING_POINTS,
    refine: int = REFINE,
    steps: int = 100,
    progress: Progress | None = None,
) -> BrakingValidation:
    """Check certified braking speeds by simulation at random (pose, direction) pairs.

    The poses are drawn (``seed``) from the grid poses of ``ds`` (a workspace Dataset with
    ``seacm``) where SEACM > 0: inside the static workspace. The directions are uniform on
    the unit sphere of joint space (``directions=None``) or drawn from
    :func:`cablecap.braking_directions` ``(d, K)`` for ``directions=K``, the set that
    ``braking_mcs`` evaluates. Each pair's speed is ``braking_speed(..., n=n)``, checked
    by :func:`check_braking` (which has the other options).
    """
    if "seacm" not in ds:
        raise InputError("validate_braking needs the 'seacm' variable in the dataset")
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise InputError(f"validate_braking: samples must be an integer >= 1, got {samples!r}")
    dims, _, _ = grid_axes(ds["seacm"])
    rng = np.random.default_rng(seed)
    empty = "validate_braking: no grid pose has SEACM > 0"
    q, _ = _grid_poses(robot, ds, dims, _draw(ds["seacm"].values > 0, samples, rng, empty))
    d = robot.dof
    if directions is None:
        u = rng.normal(size=(samples, d))
    else:
        table = braking_directions(d, directions)
        u = table[rng.integers(0, len(table), samples)]
    return check_braking(
        robot, q, u, margin=margin, n=n, refine=refine, steps=steps, progress=progress
    )


def check_braking(
    robot: Robot,
    q: ArrayLike,
    directions: ArrayLike,
    *,
    speed: ArrayLike | None = None,
    margin: float = BRAKING_MARGIN,
    n: int = BRAKING_POINTS,
    refine: int = REFINE,
    steps: int = 100,
    bounds: tuple[ArrayLike, ArrayLike] | None = None,
    progress: Progress | None = None,
) -> BrakingValidation:
    """Check braking speeds from both sides, by simulation and by a finer certificate.

    Each pair i is a pose ``q[i]`` and a direction ``directions[i]`` (normalised here);
    ``speed[i]`` is the speed v claimed for it, by default its certified braking speed
    (:func:`cablecap.braking_speed` with ``n`` points per line and the profile, within
    ``bounds``, default the joint limits). Pass another ``speed`` to check that claim:
    one too high fails (a), one too low fails (b). No external wrench.

    Both simulations integrate the forward dynamics, qdd = M^-1 (-L^T f + S tau - C - G),
    by RK4 in time from q[i] at speed along the line, with forces from an LP over them
    (HiGHS) at every stage: forces within their bounds that keep the robot on the line
    (qdd = sdd u) with the sdd the LP picks. A run fails where no such forces exist (the
    least excess over the bounds that would do is kept), where it comes to rest (its speed
    along the line reaches 0) at a pose that forces within bounds cannot hold (an LP), or
    outside the bounds or :data:`cablecap.braking.MAX_DISTANCE`, or where it has not
    stopped within the horizon. The checks use the forces and the dynamics, not the facets
    of W that the certificate comes from.

    (a) Below: from (1 - margin) v, up to three controllers in turn, a pair passing when
        one brings the robot to rest held within the bounds, on the line
        (:data:`LINE_RTOL`): the LP's sdd nearest (1) the certified profile replayed
        slower, c^2 sdd(s) with c = (1 - margin) v / v_certified, plus a pull of sd^2 onto
        c^2 x(s) (the profile's sd^2 = x(s)) within :data:`MERGE` of its stopping
        distance (the same stop, reached later); (2) the least (the most deceleration);
        (3) the profile's own sdd(s), pulled onto x(s). Horizon: twice the profile's
        duration, in steps of its ``1 / steps``. A pass is a proof by construction, at the
        integrator's stages (the forces are not checked between them), that a braking
        from (1 - margin) v with every force within bounds exists. A failure of all three
        does not show that none exists, but it says the certificate is fragile there:
        seen where the profile crosses poses that cannot be held and must reach the held
        one beyond them at the very speed of its nodes (between its nodes a profile may
        leave W by more than the margin gives: 3 N of the planar robot's 250 at n = 256,
        where a cable meets a bound mid-step; ``worst_deviation`` is how far (1) departs).
    (b) Above: from (1 + margin) v. First, the braking speed of the same line with
        ``refine * n`` points is below (1 + margin) v: the phase-plane test, exact as the
        step goes to 0 and monotone (no speed above its value brakes), says no braking
        exists, so far as the finer grid resolves it: the certificate is tight to the
        margin. It is the same method, finer, not an independent one. Then a best-effort
        simulation: the LP picks the least sdd (the most deceleration) at every stage,
        horizon 3 times the certified profile's duration. Its failure shows only that this
        greedy policy fails (braking hardest now is not always best: a profile may need to
        speed up first). Its success is a counterexample, a braking from (1 + margin) v,
        which the finer certificate can miss too: seen on the planar robot, before
        ``braking_speed`` searched longer horizons, a stop at 2.66 rad along the line from
        1.02 v where both certificates (n = 256 and 4,096) stopped at 1.28 rad and said
        1.002 v at most (the longer way to rest lay beyond the horizon searched).

    Parameters
    ----------
    robot : the robot.
    q : array, shape (p, d) — poses.
    directions : array, shape (p, d) — one direction per pose.
    speed : array, shape (p,), optional — the speeds to check (> 0, finite).
    margin : in (0, 0.5) — the relative margin either side of v.
    n, refine : points per line of the certified speeds, and the factor of the reference's.
    steps : RK4 steps of the simulations per duration of the braking (>= 10).
    bounds : (lo, hi), each (d,) — where the robot must stop (see ``braking_speed``).
    progress : gets stages "speeds: lines", "reference speeds: lines", "below: steps" and
        "above: steps".

    Returns
    -------
    BrakingValidation. Pairs whose certified speed is 0, NaN or inf are skipped.

    Raises
    ------
    InputError : bad arguments, or a robot with unbounded joint actuators, which the LP of
        the line drive does not handle.
    """
    require_bounded(robot, "check_braking")
    qa = check_q(robot, q)
    d = robot.dof
    if qa.ndim != 2:
        raise InputError(f"check_braking: q must be (p, {d}), got {qa.shape}")
    p = qa.shape[0]
    u = np.asarray(directions, dtype=float)
    if u.shape != (p, d) or not np.all(np.isfinite(u)) or np.any(np.linalg.norm(u, axis=1) == 0):
        raise InputError(f"check_braking: directions must be ({p}, {d}), finite and nonzero")
    u = u / np.linalg.norm(u, axis=1, keepdims=True)
    if not 0 < margin < 0.5:
        raise InputError(f"check_braking: margin must be in (0, 0.5), got {margin!r}")
    for name, value, least in (("refine", refine, 2), ("steps", steps, 10), ("n", n, 1)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
            raise InputError(f"check_braking: {name} must be an integer >= {least}, got {value!r}")
    claimed = None
    if speed is not None:
        claimed = np.asarray(speed, dtype=float)
        if claimed.shape != (p,) or not np.all(np.isfinite(claimed) & (claimed > 0)):
            raise InputError(f"check_braking: speed must be ({p},), finite and > 0")
    cert = _certified(robot, qa, u, n, bounds, within(progress, "speeds"))
    keep = np.flatnonzero(np.isfinite(cert.speed) & (cert.speed > 0))
    if not keep.size:
        raise InputError("check_braking: no pair has a finite positive braking speed")
    cert = _Certified(*(a[keep] for a in cert))
    lines = Lines(robot, qa[keep], u[keep], *stop_box(robot, bounds))
    v = cert.speed if claimed is None else claimed[keep]
    ratio = _reference(lines, refine * n, bounds, within(progress, "reference speeds")) / v
    tight = ratio < 1 + margin
    # The last braking step of each profile (the node before the first at rest), continued
    # past the stop: the integration's rounding must not leave a robot coasting at a crawl.
    last = np.max(np.where(cert.sd > 0, np.arange(n + 1), 0), axis=1)
    merge = MERGE * cert.s[:, -1]
    c = (1 - margin) * v / cert.speed

    def profile(live: np.ndarray, s: np.ndarray, sd: np.ndarray, scale: np.ndarray) -> np.ndarray:
        # The profile's step at s, where its sd^2 is linear in s: its sdd times scale, plus
        # what brings sd^2 to scale times the profile's within the distance ``merge``.
        step = np.clip(np.sum(cert.s[live] <= s[:, None], axis=1) - 1, 0, last[live])
        start, sdd = cert.s[live, step], cert.sdd[live, step]
        x = np.maximum(cert.sd[live, step] ** 2 + 2 * sdd * (s - start), 0.0)
        return scale * sdd + (scale * x - sd * sd) / (2 * merge[live])

    def slower(live: np.ndarray, s: np.ndarray, sd: np.ndarray) -> np.ndarray:
        return profile(live, s, sd, c[live] ** 2)

    def onto(live: np.ndarray, s: np.ndarray, sd: np.ndarray) -> np.ndarray:
        return profile(live, s, sd, np.ones_like(s))

    duration = cert.t[:, -1]
    below = first_stop(
        lines,
        (1 - margin) * v,
        duration / steps,
        2 * steps,
        [slower, None, onto],
        within(progress, "below"),
    )
    above = drive(
        lines, (1 + margin) * v, duration / steps, 3 * steps, None, within(progress, "above")
    )
    deviation = below.deviation / np.max(np.abs(cert.sdd), axis=1)
    ok = (below.kind == STOPPED) & (below.line_error <= LINE_RTOL)
    violated = above.kind == VIOLATED
    return BrakingValidation(
        pairs=int(keep.size),
        skipped=p - int(keep.size),
        violations=int(np.sum(~ok) + np.sum(~tight) + np.sum(above.kind == STOPPED)),
        below_stopped=int(ok.sum()),
        below_failed=int(np.sum(~ok)),
        below_violated=int(np.sum(below.kind == VIOLATED)),
        worst_deviation=float(deviation.max()),
        worst_line_error=float(below.line_error.max()),
        worst_final_speed=float(below.final_speed[ok].max()) if ok.any() else math.nan,
        tight=int(tight.sum()),
        not_tight=int(np.sum(~tight)),
        worst_ratio=float(ratio.max()),
        above_failed=int(np.sum(above.kind != STOPPED)),
        above_stopped=int(np.sum(above.kind == STOPPED)),
        above_violated=int(violated.sum()),
        least_excess=float(above.excess[violated].min()) if violated.any() else math.inf,
    )


class _Certified(NamedTuple):
    """Certified braking speeds ``(p,)`` and profiles ``(p, n+1)`` of pairs."""

    speed: np.ndarray
    s: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    t: np.ndarray


def _pairs(
    robot: Robot,
    q: np.ndarray,
    u: np.ndarray,
    n: int,
    bounds: tuple[ArrayLike, ArrayLike] | None,
    profile: bool,
    progress: Progress | None,
) -> Iterator[tuple[np.ndarray, BrakingSpeed]]:
    """Per distinct direction, the pairs ``rows`` along it and their ``braking_speed``
    (arrays ``(len(rows), 1, ...)``): one call each, since ``braking_speed`` evaluates
    every pose it gets along every direction it gets."""
    distinct, which = np.unique(u, axis=0, return_inverse=True)
    which = which.reshape(-1)
    for g, direction in enumerate(distinct):
        tell(progress, "lines", g, len(distinct))
        rows = np.flatnonzero(which == g)
        got = braking_speed(robot, q[rows], direction[None], bounds=bounds, profile=profile, n=n)
        yield rows, got
    tell(progress, "lines", len(distinct), len(distinct))


def _certified(
    robot: Robot,
    q: np.ndarray,
    u: np.ndarray,
    n: int,
    bounds: tuple[ArrayLike, ArrayLike] | None,
    progress: Progress | None,
) -> _Certified:
    """The certified speed and profile of each pair (pose i, direction i)."""
    p = q.shape[0]
    out = _Certified(np.empty(p), *(np.empty((p, n + 1)) for _ in range(4)))
    for rows, got in _pairs(robot, q, u, n, bounds, True, progress):
        if got.profile is None:
            raise SolverError("braking_speed returned no profile")
        out.speed[rows] = got.speed[:, 0]
        for name in ("s", "sd", "sdd", "t"):
            getattr(out, name)[rows] = getattr(got.profile, name)[:, 0]
    return out


def _reference(
    lines: Lines, n: int, bounds: tuple[ArrayLike, ArrayLike] | None, progress: Progress | None
) -> np.ndarray:
    """The braking speed ``(p,)`` of each pair with ``n`` points per line."""
    speed = np.empty(lines.q.shape[0])
    for rows, got in _pairs(lines.robot, lines.q, lines.u, n, bounds, False, progress):
        speed[rows] = got.speed[:, 0]
    return speed
