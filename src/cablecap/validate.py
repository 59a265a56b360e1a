"""Check the MCS by simulation: below V_max the robot can always be brought to rest.

From random states — q a grid pose of the PCW, qdot in a random direction with
||qdot|| = V_max(q) — a braking controller asks for the constant deceleration of eq. (23),
a = varrho_min - kappa_max V_max^2, along -qdot, where varrho_min and kappa_max are taken
over the neighbourhood of radius r = i* dq that gave V_max (Algorithm 1). Eq. (24) is
exactly V_max^2 = 2 a r, so the robot should stop within r, with every requested
acceleration inside the available set (the bounded least-squares forces then have zero
residual). A violation is a state where the forces could not produce the braking
acceleration, or where the robot left the neighbourhood before stopping.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from ._errors import InputError
from ._progress import Progress, within
from .controllable_speed import box_extreme, grid_axes, mcs_steps
from .model import Robot
from .simulation import simulate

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
    candidates = np.argwhere(v_max > 0)
    if candidates.size == 0:
        raise InputError("validate_mcs: the grid has no pose with a positive MCS")
    rng = np.random.default_rng(seed)
    picks = candidates[rng.integers(0, len(candidates), samples)]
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
    starts = np.argwhere(floor > 0)
    if starts.size == 0:
        raise InputError("positive_controllability: no grid pose has SEACM > 0 around it")
    rng = np.random.default_rng(seed)
    picks = starts[rng.integers(0, len(starts), samples)]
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
