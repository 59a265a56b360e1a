"""Paths: metric profiles along a curve of poses, the capability map and task scaling.

A path is a polyline of poses (waypoints). It is resampled by arc length in joint space
(periodic coordinates take the short way across the seam), and along it we report the
SEACM, kappa and the MCS (Fig. 11), the estimated ACM over (path parameter, joint speed),
rho_hat = SEACM - kappa ||qdot||^2 (eq. 21, Fig. 9), and the fastest speed profile that
keeps that estimate sufficient for the motion and the speed within the MCS (task scaling,
Section 5.2.3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike

from ._errors import InputError
from .metrics import evaluate
from .model import Robot


def _wrap(dq: np.ndarray, periodic: np.ndarray) -> np.ndarray:
    """Differences of periodic coordinates folded into [-pi, pi): the short way round."""
    return np.where(periodic, (dq + np.pi) % (2 * np.pi) - np.pi, dq)


def resample(robot: Robot, waypoints: ArrayLike, n: int = 201) -> tuple[np.ndarray, np.ndarray]:
    """Resample a polyline of poses by arc length.

    Parameters
    ----------
    waypoints : array, shape (k, d), k >= 2 — poses in the robot's coordinates.
    n : number of samples.

    Returns
    -------
    s : array, shape (n,) — arc length from the start (joint-space Euclidean, m or rad).
    q : array, shape (n, d) — poses; periodic coordinates folded into [-pi, pi).
    """
    w = np.asarray(waypoints, dtype=float)
    if w.ndim != 2 or w.shape[0] < 2 or w.shape[1] != robot.dof:
        raise InputError(f"path: waypoints must have shape (k >= 2, {robot.dof}), got {w.shape}")
    if not np.all(np.isfinite(w)):
        raise InputError("path: waypoints are not finite")
    if n < 2:
        raise InputError(f"path: need at least 2 samples, got {n}")
    periodic = np.asarray(robot.periodic)
    steps = _wrap(np.diff(w, axis=0), periodic)
    unwrapped = np.concatenate([w[:1], w[:1] + np.cumsum(steps, axis=0)])
    knots = np.concatenate([[0.0], np.cumsum(np.linalg.norm(steps, axis=1))])
    if knots[-1] <= 0:
        raise InputError("path: has zero length")
    s = np.linspace(0.0, knots[-1], n)
    q = np.stack([np.interp(s, knots, unwrapped[:, j]) for j in range(robot.dof)], axis=1)
    q = np.where(periodic, (q + np.pi) % (2 * np.pi) - np.pi, q)
    return s, q


def _nearest(grid_values: xr.DataArray, q: np.ndarray, robot: Robot) -> np.ndarray:
    """Value of a grid variable at the grid point nearest to each pose (periodic dims wrap)."""
    idx = {}
    for dim in grid_values.dims:
        k = robot.coordinates.index(str(dim))
        axis = np.asarray(grid_values[dim].values)
        x = q[:, k]
        if robot.periodic[k]:
            diff = np.abs(_wrap(x[:, None] - axis[None, :], np.array(True)))
        else:
            diff = np.abs(x[:, None] - axis[None, :])
        idx[dim] = xr.DataArray(np.argmin(diff, axis=1), dims="s")
    return np.asarray(grid_values.isel(idx).values)


def profile(
    robot: Robot, waypoints: ArrayLike, n: int = 201, *, mcs: xr.DataArray | None = None
) -> xr.Dataset:
    """Metric profiles along a path (Fig. 11).

    Returns a Dataset over dim ``s`` (arc length) with the poses ``q`` (s, coordinate),
    the normalised path parameter ``u`` in [0, 1], ``seacm``, ``kappa``, ``curvature``
    (||d^2q/ds^2||, by finite differences of the resampled path) and, given a grid MCS
    (:func:`cablecap.controllable_speed.mcs_dataset`), ``mcs`` at the nearest grid pose.
    """
    s, q = resample(robot, waypoints, n)
    vals = evaluate(robot, q, ("seacm", "kappa"))
    periodic = np.asarray(robot.periodic)
    # Differentiate the unwrapped curve: the folded one jumps by 2 pi at a seam.
    smooth = np.where(periodic, np.unwrap(q, axis=0), q)
    dtan = np.gradient(np.gradient(smooth, s, axis=0), s, axis=0)
    data = {
        "q": (("s", "coordinate"), q, {"long_name": "pose along the path"}),
        "u": ("s", s / s[-1], {"long_name": "normalised path parameter"}),
        "seacm": ("s", vals["seacm"], {"long_name": "SEACM (eq. 9)"}),
        "kappa": ("s", vals["kappa"], {"long_name": "kappa (eq. 22)"}),
        "curvature": ("s", np.linalg.norm(dtan, axis=1), {"long_name": "||d2q/ds2||"}),
    }
    if mcs is not None:
        data["mcs"] = ("s", _nearest(mcs, q, robot), {"long_name": "MCS at nearest grid pose"})
    return xr.Dataset(
        data,
        coords={"s": ("s", s, {"long_name": "arc length"}), "coordinate": list(robot.coordinates)},
    )


def capability_map(prof: xr.Dataset, speeds: ArrayLike) -> xr.DataArray:
    """Estimated ACM rho_hat(s, v) = SEACM(s) - kappa(s) v^2 (eq. 21) over the path and a
    range of joint speeds v (Fig. 9): where it is >= 0 the robot keeps capability in every
    direction (eq. 13)."""
    v = np.asarray(speeds, dtype=float)
    if v.ndim != 1 or np.any(v < 0) or not np.all(np.isfinite(v)):
        raise InputError("speeds must be a 1-D array of non-negative numbers")
    rho = prof["seacm"].values[:, None] - prof["kappa"].values[:, None] * v[None, :] ** 2
    return xr.DataArray(
        rho,
        dims=("s", "speed"),
        coords={"s": prof["s"], "speed": v, "u": prof["u"]},
        name="rho_hat",
        attrs={"long_name": "estimated ACM rho_hat = SEACM - kappa v^2 (eq. 21)"},
    )


@dataclass(frozen=True)
class TaskScaling:
    """The fastest speed profile along a path and its traversal time.

    Attributes
    ----------
    s : array, shape (n,) — arc length.
    speed : array, shape (n,) — joint speed ||qdot|| along the path.
    limit : array, shape (n,) — the speed limit at each point (capability and MCS).
    time : array, shape (n,) — time at which each point is reached.
    duration : total traversal time, s (inf if the path cannot be traversed).
    """

    s: np.ndarray
    speed: np.ndarray
    limit: np.ndarray
    time: np.ndarray
    duration: float


def task_scaling(
    s: ArrayLike,
    seacm: ArrayLike,
    kappa: ArrayLike,
    curvature: ArrayLike | None = None,
    *,
    mcs: ArrayLike | None = None,
    v_start: float = 0.0,
    v_end: float = 0.0,
) -> TaskScaling:
    """Fastest speed profile v(s) along a path, from rest to rest by default.

    The path's acceleration is qdd = q' a + q'' v^2 (q' unit tangent, a = dv/dt). It must
    fit inside the capability estimate of eq. (21): ||qdd|| <= rho_hat = SEACM - kappa v^2;
    with ||q' a + q'' v^2|| <= |a| + c v^2 (c the curvature) this holds when

        |a| <= SEACM - (kappa + c) v^2,     v <= sqrt(SEACM / (kappa + c)),

    and the speed must also stay within the MCS where given. The profile is the classic
    phase-plane construction: a forward pass accelerating as hard as allowed, a backward
    pass braking as hard as allowed, and the pointwise minimum (in u = v^2, where constant
    acceleration is linear in s, so the steps are exact for piecewise-constant limits).

    Parameters
    ----------
    s : array, shape (n,) — increasing arc length.
    seacm, kappa : array, shape (n,) — along the path.
    curvature : array, shape (n,) — ||d^2q/ds^2|| (default 0: a straight path).
    mcs : array, shape (n,) — speed limit from the MCS (default none).
    """
    s_a = np.asarray(s, dtype=float)
    n = s_a.shape[0] if s_a.ndim == 1 else 0
    if n < 2 or np.any(np.diff(s_a) <= 0):
        raise InputError("task_scaling: s must be an increasing 1-D array of >= 2 points")

    def along(x: object | None, name: str, default: float) -> np.ndarray:
        arr = np.full(n, default) if x is None else np.asarray(x, dtype=float)
        if arr.shape != (n,):
            raise InputError(f"task_scaling: {name} must have shape ({n},), got {arr.shape}")
        return arr

    rho = np.nan_to_num(along(seacm, "seacm", 0.0), nan=0.0).clip(min=0.0)
    kap = along(kappa, "kappa", 0.0)
    c = along(curvature, "curvature", 0.0)
    vmax = along(mcs, "mcs", np.inf)
    drag = kap + c
    with np.errstate(divide="ignore", invalid="ignore"):
        cap = np.where(drag > 0, np.sqrt(rho / drag), np.inf)
    # No capability (SEACM <= 0 or undefined) allows no motion, Coriolis terms or not.
    cap = np.where(rho > 0, cap, 0.0)
    limit = np.minimum(cap, np.nan_to_num(vmax, nan=0.0, posinf=np.inf))
    u_lim = limit**2

    def a_max(u: float, k: int) -> float:
        return max(rho[k] - drag[k] * u, 0.0)

    ds = np.diff(s_a)
    fwd = np.empty(n)
    fwd[0] = min(v_start**2, u_lim[0])
    for k in range(n - 1):
        fwd[k + 1] = min(u_lim[k + 1], fwd[k] + 2.0 * ds[k] * a_max(fwd[k], k))
    bwd = np.empty(n)
    bwd[-1] = min(v_end**2, u_lim[-1])
    for k in range(n - 1, 0, -1):
        bwd[k - 1] = min(u_lim[k - 1], bwd[k] + 2.0 * ds[k - 1] * a_max(bwd[k], k))
    speed = np.sqrt(np.minimum(fwd, bwd))
    # Constant acceleration between samples: dt = 2 ds / (v_k + v_k+1), exact for it.
    with np.errstate(divide="ignore"):
        dt = np.where(speed[:-1] + speed[1:] > 0, 2.0 * ds / (speed[:-1] + speed[1:]), np.inf)
    time = np.concatenate([[0.0], np.cumsum(dt)])
    return TaskScaling(s_a, speed, limit, time, float(time[-1]))
