"""Exact time-optimal path scaling in the available wrench set (TOPP-RA).

Along a geometric path q(s) the motion q(t) = q(s(t)) has

    qdot = q' sd,        qddot = q' sdd + q'' sd^2,

and, C(q, qdot) being quadratic in qdot (C = qdot^T N qdot), eq. (1) asks the cables for

    w = M(q) (q' sdd + q'' sd^2) + C(q, q') sd^2 + G(q) + w_ext  =  a(s) u + b(s) x + c(s),

affine in u = sdd and x = sd^2. The motion is feasible where w lies in the available wrench
set W(q) = {-L^T f : f_min <= f <= f_max} (a hybrid robot's joint actuators add their
columns: {-L^T f + S tau : f and tau within bounds}, S the actuated coordinates, as in
:mod:`cablecap.tension_distribution`), a zonotope whose facets ``n_k . w <= h_k``
(:func:`cablecap.sets.facets`) become, at each grid point s_i, linear constraints
``(n_k . a) u + (n_k . b) x <= h_k - n_k . c`` in the phase plane (u, x).

The fastest profile then follows from reachability analysis (H. Pham, Q.-C. Pham, "A new
approach to time-optimal path parameterization based on reachability analysis", IEEE
T-RO 34(3), 2018): u is constant on each step [s_i, s_i+1], so x_i+1 = x_i + 2 ds_i u_i
exactly. A backward pass computes the controllable sets K_i, the x_i from which the end
speed can still be reached; a forward pass takes at each point the largest u that keeps
the next x in K_i+1, which the paper proves time-optimal on the grid. The wrench
constraints of step i are imposed at its start (their collocation scheme) or at both its
ends (their interpolation scheme, the default here, see :data:`SCHEMES`).

Each set is an interval of x, the projection of a polygon in (u, x): one variable is
eliminated exactly by Fourier-Motzkin (every pair of constraints with opposite signs of u
gives one in x alone), so no LP solver and no tolerance enters the passes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ._curve import Curve as Curve
from ._curve import fold, waypoint_curve
from ._errors import InputError, SolverError
from ._phase_plane import FREE, Rows, mirrored, point_rows, u_range, wrench_facets, x_range
from .model import Robot
from .multibody import dynamics
from .tension_distribution import (
    actuation_for,
    joint_columns,
    quotient_generators,
    tensions,
    wrench_generators,
)

__all__ = ["ACTIVE_RTOL", "State", "TimeOptimal", "time_optimal"]

#: A facet counts as active where the needed wrench's slack to it is at most this fraction
#: of the size of W (the radius bound sum_j |L_j| max(|f_min,j|, |f_max,j|), plus
#: max(|tau_min|, |tau_max|) per joint actuator of a hybrid robot).
ACTIVE_RTOL = 1e-6

#: The forward pass may find the speed a rounding error outside the interval the backward
#: pass promised; more than this (relative to the accelerations involved) is a failure.
_CONSISTENCY_RTOL = 1e-7

#: Grid points per block of the limit-curve projection: it holds F^2 pairs of facet
#: constraints per point, so blocks keep its memory near 32 MiB whatever the grid.
_PAIRS_PER_BLOCK = 4_000_000

#: Discretizations of Pham & Pham: the wrench constraints of step i at both its ends, with
#: the same sdd and x_i+1 = x_i + 2 ds_i sdd_i (interpolation: the motion leaves W between
#: grid points by a second-order amount in ds only), or at its start (collocation).
SCHEMES = ("interpolation", "collocation")


class State(NamedTuple):
    """Poses, joint speeds and joint accelerations, each ``(..., d)``."""

    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray


@dataclass(frozen=True, eq=False)
class TimeOptimal:
    """A time-optimal motion along a path, on a grid of n points of the path parameter.

    Attributes
    ----------
    s : array, shape (n,) — path parameter (for waypoints: joint-space chord length).
    sd, sdd : array, shape (n,) — path speed ds/dt and acceleration d^2s/dt^2; sdd_i is
        held on [s_i, s_i+1] (sd^2 is linear in s there), sdd at the last point is the
        feasible value nearest the last step's.
    t : array, shape (n,) — time at which each point is reached, ``dt = 2 ds / (sd_i +
        sd_i+1)`` (exact for a constant sdd); ``inf`` past a point where the motion stalls.
    q, qdot, qddot : array, shape (n, d) — the motion; periodic coordinates folded into
        [-pi, pi).
    dq, ddq : array, shape (n, d) — the path's derivatives q'(s), q''(s).
    forces : array, shape (n, m) — cable forces within their bounds realising the motion.
    tau : array, shape (n, k) — a hybrid robot's joint actuator forces (N m or N) within
        their bounds, realising it with ``forces``: one per actuated coordinate, in the
        order of :attr:`cablecap.Robot.joint_actuators` (k = 0 for a cable-only robot).
    residual : array, shape (n,) — ``|| -L^T forces + S tau - w ||``, N: 0 where they
        produce it.
    slack : array, shape (n,) — the least facet slack ``h_k - n_k . w`` (N) of step i's
        wrench constraints at sdd_i: at point i (collocation), or at point i with x_i and
        point i+1 with x_i+1 (interpolation); at the last point, its own. >= 0 where the
        wrench lies in W, 0 on a facet.
    active : array of bool, shape (n,) — ``|slack|`` within :data:`ACTIVE_RTOL` of W's
        size: the step uses all the robot has.
    successor : array of bool, shape (n,) — no facet is active because the next point's
        controllable set cut sdd_i: the step where the profile joins the braking curve
        towards the end speed.
    sd_max : array, shape (n,) — the exact speed limit: the largest sd with the wrench in W
        for some sdd (the maximum velocity curve; inf where no facet bounds the speed).
    controllable : array, shape (n, 2) — sd range of the controllable set K_i.
    duration : float — traversal time, s.
    curve : the path, ``curve(s, nu)`` ``(n, d)``, periodic coordinates unwrapped.
    periodic : which coordinates are periodic.
    """

    s: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    forces: np.ndarray
    tau: np.ndarray
    residual: np.ndarray
    slack: np.ndarray
    active: np.ndarray
    successor: np.ndarray
    sd_max: np.ndarray
    controllable: np.ndarray
    duration: float
    curve: Curve
    periodic: tuple[bool, ...]

    def at(self, t: ArrayLike, step: ArrayLike | None = None) -> State:
        """The motion at times ``t`` ``(...,)``: pose, speed and acceleration ``(..., d)``.

        Between grid points sdd is constant, so s(t) = s_i + sd_i tau + sdd_i tau^2 / 2
        exactly (tau = t - t_i) and the path is evaluated there, not interpolated; times
        outside [0, duration] are clamped to it. sdd jumps at grid times, where the step
        that starts there is used; ``step`` (integers like ``t``) picks the step instead,
        e.g. its end for an integrator's last stage.
        """
        tt = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        if step is None:
            i = np.clip(np.searchsorted(self.t, tt, side="right") - 1, 0, self.s.size - 2)
        else:
            i = np.broadcast_to(np.asarray(step), tt.shape)
            if not np.issubdtype(i.dtype, np.integer) or np.any((i < 0) | (i > self.s.size - 2)):
                raise InputError(f"at: step must be integers in [0, {self.s.size - 2}]")
        tau = tt - self.t[i]
        s = np.clip(
            self.s[i] + self.sd[i] * tau + 0.5 * self.sdd[i] * tau**2, self.s[0], self.s[-1]
        )
        sd = self.sd[i] + self.sdd[i] * tau
        flat = s.reshape(-1)
        q, dq, ddq = (np.asarray(self.curve(flat, nu)) for nu in (0, 1, 2))
        shape = (*s.shape, q.shape[-1])
        sd1, sdd1 = sd.reshape(-1, 1), self.sdd[i].reshape(-1, 1)
        return State(
            fold(q, self.periodic).reshape(shape),
            (dq * sd1).reshape(shape),
            (dq * sdd1 + ddq * sd1**2).reshape(shape),
        )


def _grid(robot: Robot, path: Any, n: int, s: ArrayLike | None) -> tuple[Curve, np.ndarray]:
    """The curve and the grid of path parameters, shape (n,)."""
    if callable(path):
        curve = path
        if s is None:
            breaks = getattr(path, "x", None)
            if breaks is None:
                raise InputError("time_optimal: a callable path needs the grid s (n,)")
            s = np.linspace(float(np.min(breaks)), float(np.max(breaks)), n)
    else:
        curve, length = waypoint_curve(robot, np.asarray(path, dtype=float))
        if s is None:
            if n < 2:
                raise InputError(f"time_optimal: need at least 2 grid points, got {n}")
            s = np.linspace(0.0, length, n)
    grid = np.asarray(s, dtype=float)
    if grid.ndim != 1 or grid.size < 2 or not np.all(np.isfinite(grid)):
        raise InputError(f"time_optimal: s must be a finite 1-D array of >= 2 points, got {grid}")
    if np.any(np.diff(grid) <= 0):
        raise InputError("time_optimal: s must be strictly increasing")
    return curve, grid


def _limit_curve(rows: Rows) -> tuple[np.ndarray, np.ndarray]:
    """:func:`x_range` with x >= 0 over the grid ``(n, 2, H)``, in blocks of bounded size."""
    n, _, h = rows.a.shape
    block = max(1, _PAIRS_PER_BLOCK // max(h * h, 1))
    lo, hi = np.empty(n), np.empty(n)
    for start in range(0, n, block):
        part = slice(start, start + block)
        lo[part], hi[part] = x_range(Rows(*(x[part] for x in rows)))
    return np.maximum(lo, 0.0), hi


def _forces(
    robot: Robot, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray, w_ext: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cable forces ``(n, m)`` and joint actuator forces ``(n, k)`` within their bounds
    producing the motion's wrench, and the wrench residual ``(n,)``: the least-norm
    tensions (:func:`cablecap.tensions`, ``"min_norm"``) where W holds the wrench;
    bounded least squares (the nearest wrench the robot can make) at the grid points where
    it lies outside W by more than rounding. The external wrench ``w_ext (d,)`` is part of
    what they must produce (eq. 1)."""
    got = tensions(robot, q, qdot, qddot, method="min_norm", w_ext=w_ext)
    forces, tau, residual = got.forces.copy(), got.tau.copy(), got.residual.copy()
    miss = ~got.feasible
    if miss.any():
        forces[miss], tau[miss], residual[miss] = actuation_for(
            robot, q[miss], qdot[miss], qddot[miss], w_ext=w_ext
        )
    return forces, tau, residual


def time_optimal(
    robot: Robot,
    path: object,
    n: int = 301,
    *,
    s: ArrayLike | None = None,
    sd_start: float = 0.0,
    sd_end: float = 0.0,
    w_ext: ArrayLike | None = None,
    scheme: str = "interpolation",
    with_forces: bool = True,
) -> TimeOptimal:
    """The fastest motion along a geometric path that the cables (and a hybrid robot's
    joint actuators) can produce.

    Parameters
    ----------
    robot : the robot.
    path : array, shape (k, d) — waypoints in the robot's coordinates, joined by the
        not-a-knot cubic spline at their joint-space chord lengths (the polyline itself
        when they are collinear); or a curve ``path(s, nu) -> (n, d)``, the nu-th
        derivative of q at s (e.g. a :class:`scipy.interpolate.CubicSpline`).
    n : grid points, uniform in s (ignored when ``s`` is given).
    s : array, shape (n,), optional — the grid of path parameters (a curve without
        breakpoints ``x`` needs it).
    sd_start, sd_end : path speeds ds/dt at the ends (default: rest to rest).
    w_ext : array, shape (d,), optional — a constant external wrench, eq. (1).
    scheme : one of :data:`SCHEMES`: ``"interpolation"`` (default) keeps the motion
        within W between grid points to second order in ds, so that it can be followed
        (see ``tests/test_time_optimal.py``); ``"collocation"`` is TOPP-RA's first form.
    with_forces : False skips the cable forces (``forces``, ``tau`` and ``residual`` are
        NaN), the costly part when only the profile or its duration is wanted.

    Returns
    -------
    TimeOptimal

    Raises
    ------
    InputError
        On a malformed path, or where no motion along it can be produced: the wrench set
        cannot hold a grid point at any speed, or the boundary speeds are unreachable.
    SolverError
        If the forward pass leaves the intervals of the backward one by more than rounding.
    """
    if scheme not in SCHEMES:
        raise InputError(f"time_optimal: scheme must be one of {SCHEMES}, got {scheme!r}")
    for name, v in (("sd_start", sd_start), ("sd_end", sd_end)):
        if not (np.isfinite(v) and v >= 0):
            raise InputError(f"time_optimal: {name} must be a finite speed >= 0, got {v}")
    curve, grid = _grid(robot, path, n, s)
    npts = grid.size
    q_u, dq, ddq = (np.asarray(curve(grid, nu), dtype=float) for nu in (0, 1, 2))
    if q_u.shape != (npts, robot.dof) or dq.shape != q_u.shape or ddq.shape != q_u.shape:
        raise InputError(
            f"time_optimal: the path must give ({npts}, {robot.dof}) arrays, got {q_u.shape}"
        )
    ext = np.zeros(robot.dof) if w_ext is None else np.asarray(w_ext, dtype=float)
    if ext.shape != (robot.dof,) or not np.all(np.isfinite(ext)):
        raise InputError(f"time_optimal: w_ext must be a finite ({robot.dof},) wrench")

    if len(robot.unbounded_coordinates) == robot.dof:
        raise InputError(
            f"time_optimal: every coordinate of {robot.name!r} has an unbounded joint "
            "actuator, so nothing bounds the motion (no time-optimal one): bound them "
            "(tau_max=... / --tau-max)"
        )
    dyn = dynamics(robot, q_u)
    # w = a u + b x + c: C(q, q' sd) = sd^2 C(q, q') (the Christoffel form is quadratic).
    wa = np.einsum("nij,nj->ni", dyn.M, dq)
    wb = np.einsum("nij,nj->ni", dyn.M, ddq) + dyn.coriolis(dq)
    wc = dyn.G + ext
    # A hybrid robot's joint actuators: their columns S and bounds beside the cables'.
    joints = joint_columns(robot)
    # Unbounded joint actuators meet their rows whatever the path needs: the constraints
    # are the other rows' (W = Z + span(E_U), quotient_generators).
    gens, lo, hi, rows = quotient_generators(robot, joints, *wrench_generators(dyn, joints))
    wa, wb, wc = wa[:, rows], wb[:, rows], wc[:, rows]
    if not np.all(np.isfinite(gens)):  # the joints' columns are finite: a cable's is not
        k = int(np.flatnonzero(~np.isfinite(gens).all(axis=(1, 2)))[0])
        raise InputError(f"time_optimal: a cable has no direction at s = {grid[k]:.6g}")
    hrep = wrench_facets(gens, lo, hi)
    point = point_rows(hrep, wa, wb, wc)
    point_lo, point_hi = _limit_curve(point)
    empty = point_lo > point_hi
    if empty.any():
        k = int(np.flatnonzero(empty)[0])
        raise InputError(
            f"time_optimal: no speed along the path is feasible at s = {grid[k]:.6g} "
            f"(q = {np.array2string(fold(q_u[k], robot.periodic), precision=4)}): the "
            "available wrench set cannot provide what the pose needs (gravity, the external "
            "wrench, the path's bend) at any speed and acceleration"
        )
    ds = np.diff(grid)
    # The constraints on step i's (u_i, x_i): collocation imposes those of point i;
    # interpolation adds point i+1's at the step's end, x_i+1 = x_i + 2 ds_i u_i.
    step = Rows(*(x[:-1] for x in point))
    if scheme == "interpolation":
        shifted = point.a[1:] + 2.0 * ds[:, None, None] * point.b[1:]
        step = step.join(mirrored(shifted, point.b[1:], point.c[1:]))
    step_lo, step_hi = _limit_curve(step)
    x_lo, x_hi = np.append(step_lo, point_lo[-1]), np.append(step_hi, point_hi[-1])
    if np.any(x_lo > x_hi):
        k = int(np.flatnonzero(x_lo > x_hi)[0])
        raise InputError(
            f"time_optimal: no speed is feasible on the step from s = {grid[k]:.6g} to "
            f"{grid[k + 1]:.6g}: refine the grid"
        )
    k_lo, k_hi = _backward(step, ds, x_lo, x_hi, sd_end**2, grid)
    x, u, cut = _forward(step, ds, k_lo, k_hi, sd_start**2, grid)
    last = Rows(*(r[-1] for r in point))
    w_lo, w_hi = (float(v) for v in u_range(last, x[-1]))
    u[-1] = min(max(u[-2], w_lo), w_hi)

    sd = np.sqrt(x)
    qdot = dq * sd[:, None]
    qddot = dq * u[:, None] + ddq * x[:, None]
    with np.errstate(divide="ignore"):
        steps = np.where(sd[:-1] + sd[1:] > 0, 2.0 * ds / (sd[:-1] + sd[1:]), np.inf)
    t = np.concatenate([[0.0], np.cumsum(steps)])
    # Facet slacks h_k - n_k . w of every constraint the scheme imposes on each step.
    slack = np.append(
        np.min(step.c - step.a * u[:-1, None, None] - step.b * x[:-1, None, None], axis=(1, 2)),
        np.min(last.c - last.a * u[-1] - last.b * x[-1]),
    )
    size = np.sum(np.linalg.norm(gens, axis=-2) * np.maximum(np.abs(lo), np.abs(hi)), axis=-1)
    active = np.abs(slack) <= ACTIVE_RTOL * size
    if with_forces:
        forces, tau, residual = _forces(robot, q_u, qdot, qddot, ext)
    else:
        forces, residual = np.full((npts, robot.n_cables), np.nan), np.full(npts, np.nan)
        tau = np.full((npts, len(robot.joint_actuators)), np.nan)
    return TimeOptimal(
        s=grid,
        sd=sd,
        sdd=u,
        t=t,
        q=fold(q_u, robot.periodic),
        qdot=qdot,
        qddot=qddot,
        dq=dq,
        ddq=ddq,
        forces=forces,
        tau=tau,
        residual=residual,
        slack=slack,
        active=active,
        successor=cut & ~active,
        sd_max=np.sqrt(point_hi),
        controllable=np.sqrt(np.stack([k_lo, k_hi], axis=-1)),
        duration=float(t[-1]),
        curve=curve,
        periodic=tuple(robot.periodic),
    )


def _backward(
    step: Rows,
    ds: np.ndarray,
    x_lo: np.ndarray,
    x_hi: np.ndarray,
    x_end: float,
    grid: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Controllable sets K_i = [lo_i, hi_i] of x, from the end.

    The step's rows ``h u + x <= hi_i+1`` and ``-h u - x <= -lo_i+1`` (h = 2 ds_i) are
    eliminated against the wrench rows of the other sign (together they only say K_i+1 is
    not empty; the wrench rows among themselves gave [x_lo, x_hi]). Their coefficients do
    not depend on K_i+1, so the loop only forms the right sides."""
    npts = grid.size
    if not x_lo[-1] <= x_end <= x_hi[-1]:
        raise InputError(
            f"time_optimal: the end speed sd_end = {np.sqrt(x_end):.6g} is outside the "
            f"feasible range [{np.sqrt(x_lo[-1]):.6g}, {np.sqrt(x_hi[-1]):.6g}] there"
        )
    h = 2.0 * ds[:, None]
    alpha, beta = step.a[:, 0], -step.a[:, 1]
    coef = np.concatenate([beta + h * step.b[:, 1], h * step.b[:, 0] - alpha], axis=-1)
    base = np.concatenate([h * step.c[:, 1], h * step.c[:, 0]], axis=-1)
    to_hi = np.concatenate([beta, np.zeros_like(alpha)], axis=-1)
    to_lo = np.concatenate([np.zeros_like(alpha), -alpha], axis=-1)
    with np.errstate(divide="ignore"):
        inverse = np.where(coef != 0, 1.0 / coef, 0.0)
    upper, lower, free = coef > 0, coef < 0, coef == 0
    lo, hi = np.empty(npts), np.empty(npts)
    lo[-1] = hi[-1] = x_end
    for i in range(npts - 2, -1, -1):
        with np.errstate(over="ignore"):
            rhs = base[i] + to_hi[i] * min(hi[i + 1], FREE) + to_lo[i] * lo[i + 1]
        ratio = rhs * inverse[i]
        top = np.min(ratio, where=upper[i], initial=x_hi[i])
        bottom = np.max(ratio, where=lower[i], initial=x_lo[i])
        if top < bottom or np.any(rhs[free[i]] < 0):
            raise InputError(
                f"time_optimal: from s = {grid[i]:.6g} the end speed sd_end = "
                f"{np.sqrt(x_end):.6g} cannot be reached: the path cannot be traversed"
            )
        lo[i], hi[i] = bottom, top
    return lo, hi


def _forward(
    step: Rows,
    ds: np.ndarray,
    k_lo: np.ndarray,
    k_hi: np.ndarray,
    x_start: float,
    grid: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Greedy forward pass: the largest u at each point that keeps
    x_i+1 in K_i+1. Returns x, u and where K_i+1 cut u before W did, each (n,)."""
    npts = grid.size
    if not k_lo[0] <= x_start <= k_hi[0]:
        raise InputError(
            f"time_optimal: the start speed sd_start = {np.sqrt(x_start):.6g} is outside "
            f"the controllable range [{np.sqrt(k_lo[0]):.6g}, {np.sqrt(k_hi[0]):.6g}]"
        )
    x, u = np.empty(npts), np.empty(npts)
    cut = np.zeros(npts, dtype=bool)
    x[0] = x_start
    for i in range(npts - 1):
        h = 2.0 * ds[i]
        w_lo, w_hi = (float(v) for v in u_range(Rows(step.a[i], step.b[i], step.c[i]), x[i]))
        step_lo, step_hi = (k_lo[i + 1] - x[i]) / h, (k_hi[i + 1] - x[i]) / h
        lo, hi = max(w_lo, step_lo), min(w_hi, step_hi)
        if lo - hi > _CONSISTENCY_RTOL * (1.0 + abs(lo) + abs(hi)):
            raise SolverError(
                f"time_optimal: forward pass left the controllable set at s = {grid[i]:.6g} "
                f"(sdd in [{lo:.6g}, {hi:.6g}])"
            )
        cut[i] = step_hi < w_hi
        # Rounding may put x_i+1 a hair outside K_i+1: clip, and keep u consistent with it.
        x[i + 1] = min(max(x[i] + h * hi, k_lo[i + 1]), k_hi[i + 1])
        u[i] = (x[i + 1] - x[i]) / h
    return x, u, cut
