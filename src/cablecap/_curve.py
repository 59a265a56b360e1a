"""The path through a list of waypoints, and what makes one unusable, without JAX.

:func:`cablecap.timeopt.time_optimal` and :func:`cablecap.motion.trajectory` follow the
curve of :func:`waypoint_curve`; ``cablecap trajectory`` checks its waypoints with
:func:`check_waypoint_path` before the kernels load.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ._errors import InputError
from .model import Robot

#: A geometric path: ``curve(s, nu)`` is the nu-th derivative of q at parameters s, shape
#: ``(n, d)`` for ``s (n,)`` (scipy's CubicSpline, PPoly, BSpline and Akima splines are).
Curve = Callable[[np.ndarray, int], np.ndarray]

#: ||q'|| below this fraction of its maximum along the path is a cusp (see
#: :func:`check_waypoint_path`).
CUSP_RTOL = 1e-9


def fold(q: np.ndarray, periodic: tuple[bool, ...]) -> np.ndarray:
    """Periodic coordinates of ``q (..., d)`` into [-pi, pi), as
    :func:`cablecap.paths.resample` has them."""
    return np.where(np.asarray(periodic), (q + np.pi) % (2 * np.pi) - np.pi, q)


def waypoint_curve(robot: Robot, waypoints: np.ndarray) -> tuple[Curve, float]:
    """The not-a-knot cubic spline through the waypoints ``(k, d)`` at their cumulative
    joint-space chord lengths (periodic coordinates the short way across a seam), and its
    length.

    A spline reproduces cubics, so collinear waypoints (the paper's paths) give the
    polyline itself, parametrised by arc length like :func:`cablecap.paths.resample`: the
    same path, q'' = 0, as the conservative profile sees it."""
    if waypoints.ndim != 2 or waypoints.shape[0] < 2 or waypoints.shape[1] != robot.dof:
        raise InputError(
            f"time_optimal: waypoints must have shape (k >= 2, {robot.dof}), got {waypoints.shape}"
        )
    if not np.all(np.isfinite(waypoints)):
        raise InputError("time_optimal: waypoints are not finite")
    periodic = np.asarray(robot.periodic)
    unwrapped = np.where(periodic, np.unwrap(waypoints, axis=0), waypoints)
    chords = np.linalg.norm(np.diff(unwrapped, axis=0), axis=1)
    if np.any(chords <= 0):
        k = int(np.flatnonzero(chords <= 0)[0])
        raise InputError(f"time_optimal: waypoints {k} and {k + 1} coincide")
    knots = np.concatenate([[0.0], np.cumsum(chords)])
    # SciPy's interpolation loads in 0.1 s: only when a path is made.
    from scipy.interpolate import CubicSpline

    return CubicSpline(knots, unwrapped, axis=0), float(knots[-1])


def check_waypoint_path(robot: Robot, waypoints: np.ndarray, n: int) -> None:
    """:class:`InputError` unless :func:`cablecap.motion.trajectory` can follow the
    waypoints ``(k, d)`` on ``n`` grid points: the curve's own checks, and no point where
    the path turns back (waypoints A, B, A: q' = 0 there, the curvature in arc length is
    infinite and eq. (21)'s profile is 0 / 0)."""
    if n < 2:
        raise InputError(f"trajectory: n must be at least 2, got {n}")
    curve, length = waypoint_curve(robot, np.asarray(waypoints, dtype=float))
    s = np.linspace(0.0, length, n)
    gain = np.linalg.norm(np.asarray(curve(s, 1)), axis=1)
    if np.any(gain <= CUSP_RTOL * gain.max()):
        k = int(np.argmin(gain))
        q = fold(np.asarray(curve(s[k : k + 1], 0))[0], robot.periodic)
        raise InputError(
            f"trajectory: the path turns back at s = {s[k]:.6g} (q = "
            f"{np.array2string(q, precision=4)}, q' = 0): split it there"
        )
