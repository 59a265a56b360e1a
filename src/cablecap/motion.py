"""A motion along a path, whole: the time-optimal profile, its forces and the conservative
profile beside it, as one xarray Dataset (what ``cablecap trajectory`` writes).

:func:`trajectory` puts together :func:`cablecap.timeopt.time_optimal` (the exact profile in
the available wrench set), :mod:`cablecap.tension_distribution` (the forces by another method) and
:func:`cablecap.paths.task_scaling` (eq. 21) on the same curve, re-parametrised by its
joint-space arc length.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike

from ._choices import check_actuated_method
from ._curve import check_waypoint_path
from ._errors import InputError
from ._progress import Progress, tell
from .interference import along_path
from .metrics import evaluate
from .model import Robot
from .multibody import dynamics
from .paths import TaskScaling, task_scaling
from .tension_distribution import METHODS, tensions
from .timeopt import TimeOptimal, time_optimal

__all__ = ["conservative_motion", "trajectory"]


def _conservative(robot: Robot, best: TimeOptimal) -> tuple[TaskScaling, dict[str, np.ndarray]]:
    """The task scaling of eq. (21) on ``best``'s path and grid, and the SEACM and kappa it
    used, by joint-space arc length (see :func:`trajectory`)."""
    # qdot = q' sd, so the joint speed per unit path speed is ||q'||; arc length sigma
    # has dsigma/ds = ||q'|| and d2q/dsigma2 = (q'' - (q'.q''/||q'||^2) q') / ||q'||^2.
    gain = np.linalg.norm(best.dq, axis=1)
    arc = np.concatenate([[0.0], np.cumsum(0.5 * (gain[1:] + gain[:-1]) * np.diff(best.s))])
    along = np.einsum("nd,nd->n", best.dq, best.ddq) / gain**2
    bend = np.linalg.norm(best.ddq - along[:, None] * best.dq, axis=1) / gain**2
    metrics = evaluate(robot, best.q, ("seacm", "kappa"))
    return task_scaling(arc, metrics["seacm"], metrics["kappa"], bend), metrics


def conservative_motion(robot: Robot, best: TimeOptimal) -> TimeOptimal:
    """The conservative profile of eq. (21) on a time-optimal motion's path, as a motion
    that :meth:`~cablecap.timeopt.TimeOptimal.at` can play (e.g. to track it,
    :func:`cablecap.tracking.track`).

    The path speed is :func:`trajectory`'s ``conservative_sd`` at ``best``'s grid points;
    between them, as in ``best``, sd^2 is linear in s (a constant sdd per step), so the
    times ``t`` come from ``dt = 2 ds / (sd_i + sd_i+1)`` and differ from the task scaling's
    own (``conservative_t``, linear in arc length) by the path's change of speed ||q'||
    within a step. The wrench-set fields (``slack``, ``active``, ``successor``, ``sd_max``,
    ``controllable``) are ``best``'s; ``forces``, ``tau`` and ``residual`` are NaN.

    Parameters
    ----------
    robot : the robot ``best`` was made for.
    best : the time-optimal motion (:func:`cablecap.time_optimal`).

    Returns
    -------
    TimeOptimal with the conservative ``sd``, ``sdd``, ``t``, ``qdot``, ``qddot`` and
    ``duration``.

    Raises
    ------
    InputError : where the conservative profile stops inside the path (SEACM <= 0 there):
        no finite motion follows it.
    """
    cons, _ = _conservative(robot, best)
    sd = cons.speed / np.linalg.norm(best.dq, axis=1)
    inner = sd[1:-1]
    if np.any(~(inner > 0)):
        k = int(np.flatnonzero(~(inner > 0))[0]) + 1
        raise InputError(
            f"conservative_motion: the eq. (21) profile stops at s = {best.s[k]:.6g} (no "
            "capability there): it never reaches the end"
        )
    ds = np.diff(best.s)
    x = sd**2
    sdd = np.append(np.diff(x) / (2.0 * ds), 0.0)
    sdd[-1] = sdd[-2]
    t = np.concatenate([[0.0], np.cumsum(2.0 * ds / (sd[:-1] + sd[1:]))])
    nan = np.full_like(best.forces, np.nan)
    return replace(
        best,
        sd=sd,
        sdd=sdd,
        t=t,
        qdot=best.dq * sd[:, None],
        qddot=best.dq * sdd[:, None] + best.ddq * x[:, None],
        forces=nan,
        tau=np.full_like(best.tau, np.nan),
        residual=np.full_like(best.residual, np.nan),
        duration=float(t[-1]),
    )


def trajectory(
    robot: Robot,
    waypoints: ArrayLike,
    *,
    n: int = 301,
    method: str = "min_norm",
    allow_interference: bool = False,
    progress: Progress | None = None,
) -> xr.Dataset:
    """The time-optimal motion along the waypoints' path and the conservative profile beside
    it, as an xarray Dataset over dims ``s``, ``coordinate`` and ``cable``.

    The exact profile is :func:`cablecap.timeopt.time_optimal`'s (the waypoints joined by
    its spline, n grid points, rest to rest). The conservative one is the task scaling of
    eq. (21) (:func:`cablecap.paths.task_scaling`) on the same curve: SEACM and kappa at the
    same poses, re-parametrised by joint-space arc length (the trapezoid rule on ||q'||,
    exact for the polyline of collinear waypoints, where it is
    :func:`cablecap.paths.profile`'s path) with the curve's exact curvature; it has no MCS
    cap, which would need a workspace grid around the path. Cable forces come from
    ``method`` (:data:`cablecap.tension_distribution.METHODS`); with ``"min_norm"`` they are
    ``time_optimal``'s own (bounded least squares where the wrench is outside W by more than
    rounding); the other methods give NaN forces where they find none.

    Parameters
    ----------
    robot : the robot.
    waypoints : array, shape (k, d) — the path's waypoints in the robot's coordinates
        (radians for angles), k >= 2.
    n : grid points along the path, at least 2.
    method : the tension method, one of :data:`cablecap.tension_distribution.METHODS`.
    allow_interference : go on where a pair interferes at a sample of the path; by default
        such a path is refused, naming the first sample and pair. Between samples the
        clearance is estimated (:func:`cablecap.interference.along_path`) and reported,
        not judged.
    progress : called as ``progress(stage, done, total)`` as each stage starts: the
        time-optimal profile, the forces (other methods than ``"min_norm"``) and the
        conservative profile (see :mod:`cablecap._progress`).

    Returns
    -------
    xarray.Dataset
        Over ``s`` (n), ``coordinate`` (d), ``cable`` (m) and, for a hybrid robot,
        ``actuator`` (k): the exact profile (``t``, ``q``, ``qdot``, ``qddot``, ``sd``,
        ``sdd``, ``sd_max``, ``speed``), the forces (``forces``, ``residual``, ``f_min``,
        ``f_max``; ``tau``, ``tau_min``, ``tau_max``), ``seacm`` and ``kappa``, the
        conservative profile (``conservative_sd``, ``conservative_speed``,
        ``conservative_t``), the least ``clearance`` (m) at each sample and the
        attributes ``duration_s``, ``conservative_duration_s``, ``min_clearance_m`` and
        ``min_clearance_between_m`` (the estimate between samples).

    Raises
    ------
    InputError
        On a bad method or n, a path that turns back (q' = 0 inside it: split it there),
        one that :func:`cablecap.timeopt.time_optimal` refuses, or one that interferes
        (without ``allow_interference``).
    """
    if method not in METHODS:
        raise InputError(f"trajectory: method must be one of {', '.join(METHODS)}, got {method!r}")
    check_actuated_method(robot, method)
    check_waypoint_path(robot, np.asarray(waypoints, dtype=float), n)
    tell(progress, "time-optimal profile")
    best = time_optimal(robot, waypoints, n, with_forces=method == "min_norm")
    if method == "min_norm":
        forces, tau, residual = best.forces, best.tau, best.residual
    else:
        tell(progress, f"forces ({method})")
        got = tensions(robot, best.q, best.qdot, best.qddot, method=method)
        forces, tau, residual = got.forces, got.tau, got.residual
    bounds = dynamics(robot, best.q)
    tell(progress, "clearance along the path")
    room = along_path(robot, best.s, best.q, best.dq)
    hit = room.first_interference()
    if hit is not None and not allow_interference:
        where, pair, value = hit
        raise InputError(
            f"trajectory: the path interferes at s = {where:.4g} ({pair}: clearance "
            f"{value:.3g} m); allow_interference=True (--allow-interference) to go on"
        )

    gain = np.linalg.norm(best.dq, axis=1)
    tell(progress, "conservative profile")
    cons, metrics = _conservative(robot, best)

    units = set(robot.units)
    joint = robot.units[0] if len(units) == 1 else "m or rad (see coordinate_units)"
    cables = [c.name for c in robot.cables]

    def var(dims: tuple[str, ...], values: Any, unit: str, name: str) -> Any:
        return (dims, np.asarray(values, dtype=float), {"units": unit, "long_name": name})

    S, SQ, SC = ("s",), ("s", "coordinate"), ("s", "cable")
    # A hybrid robot's joint actuators (dim "actuator", their coordinates' names).
    acts = robot.joint_actuators
    actuated = [robot.coordinates[a.coordinate] for a in acts]
    joint_vars = (
        {
            "tau": var(("s", "actuator"), tau, "N m or N", f"joint actuator forces ({method})"),
            "tau_min": var(("actuator",), [a.tau_min for a in acts], "N m or N", "lower tau bound"),
            "tau_max": var(("actuator",), [a.tau_max for a in acts], "N m or N", "upper tau bound"),
        }
        if acts
        else {}
    )
    return xr.Dataset(
        {
            "t": var(S, best.t, "s", "time, exact profile"),
            "q": var(SQ, best.q, joint, "pose"),
            "qdot": var(SQ, best.qdot, f"{joint}/s", "joint speed, exact profile"),
            "qddot": var(SQ, best.qddot, f"{joint}/s^2", "joint acceleration, exact profile"),
            "sd": var(S, best.sd, f"{joint}/s", "path speed ds/dt, exact profile"),
            "sdd": var(S, best.sdd, f"{joint}/s^2", "path acceleration, exact profile"),
            "sd_max": var(S, best.sd_max, f"{joint}/s", "exact speed limit (wrench set W)"),
            "speed": var(S, gain * best.sd, f"{joint}/s", "||qdot||, exact profile"),
            "forces": var(SC, forces, "N", f"cable forces ({method})"),
            "residual": var(S, residual, "N, N m", "wrench residual ||-L^T f + S tau - w||"),
            "f_min": var(SC, bounds.f_min, "N", "lower cable force bound"),
            "f_max": var(SC, bounds.f_max, "N", "upper cable force bound"),
            **joint_vars,
            "seacm": var(S, metrics["seacm"], f"{joint}/s^2", "SEACM (eq. 9)"),
            "kappa": var(S, metrics["kappa"], "1/" + joint, "kappa (eq. 22)"),
            "conservative_sd": var(
                S, cons.speed / gain, f"{joint}/s", "path speed, conservative (eq. 21)"
            ),
            "conservative_speed": var(
                S, cons.speed, f"{joint}/s", "||qdot||, conservative (eq. 21)"
            ),
            "conservative_t": var(S, cons.time, "s", "time, conservative (eq. 21)"),
            "clearance": var(S, room.clearance, "m", "least clearance (negative: interference)"),
        },
        coords={
            "s": ("s", best.s, {"units": joint, "long_name": "path parameter"}),
            "coordinate": list(robot.coordinates),
            "coordinate_units": ("coordinate", list(robot.units)),
            "cable": cables,
            **({"actuator": actuated} if acts else {}),
        },
        attrs={
            "robot": robot.name,
            "duration_s": best.duration,
            "conservative_duration_s": cons.duration,
            "tension_method": method,
            "time_units": "s",
            "force_units": "N",
            "profile": "exact: time-optimal in the available wrench set (TOPP-RA, "
            "interpolation scheme), rest to rest",
            "conservative_profile": "task scaling of eq. (21) on the same path, no MCS cap",
            "min_clearance_m": float(np.min(room.clearance)),
            "min_clearance_between_m": float(np.min(room.between, initial=np.inf)) + 0.0,
        },
    )
