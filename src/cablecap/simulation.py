"""Forward dynamics: integrate eq. (1) with cable forces chosen within their bounds.

At every step the forces are the bounded least-squares solution of

    -L^T f + S tau = M qdd_des + C + G,     f_min <= f <= f_max,   tau_min <= tau <= tau_max,

so the robot follows a desired acceleration whenever the available wrench set allows it
(the residual says by how much it could not). The joint actuators' forces tau (S their
coordinates, see :mod:`cablecap.tension_distribution`) enter only for a hybrid robot
(k = 0 else). The state is advanced by the classic Runge-Kutta scheme, the forces re-chosen
at every stage (a continuous controller). Poses are batched: q ``(n, d)`` integrates n
independent robots at once.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike

from ._errors import InputError
from ._progress import Progress, tell
from .model import Robot
from .multibody import Dynamics, dynamics
from .sets import distance_to_zonotope

# The forces come from the one force allocation, cablecap.tension_distribution.
from .tension_distribution import (
    JointColumns,
    bounded_least_squares,
    joint_columns,
    needed_wrench,
    quotient_generators,
    wrench_generators,
)

#: A needed wrench within this fraction of its size outside W_a still counts as produced.
FEASIBLE_RTOL = 1e-9

DesiredAcceleration = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Trajectory:
    """A simulated motion of n robots over k steps.

    Attributes
    ----------
    t : array, shape (k + 1, n) — times, s.
    q, qdot : array, shape (k + 1, n, d) — states.
    f : array, shape (k, n, m) — bounded least-squares cable forces at each step start.
    residual : array, shape (k, n) — largest ||-L^T f + S tau - (M qdd_des + C + G)|| over
        the step's stages: 0 when the desired acceleration was produced.
    tau : array, shape (k, n, a) — a hybrid robot's joint actuator forces (N m or N) at
        each step start, with ``f``: one per actuated coordinate, in the order of
        :attr:`cablecap.Robot.joint_actuators`; a = 0 for a cable-only robot.
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    f: np.ndarray
    residual: np.ndarray
    tau: np.ndarray


def _stage(
    robot: Robot,
    q: np.ndarray,
    qdot: np.ndarray,
    qdd: np.ndarray,
    record: bool,
    joints: JointColumns,
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
    """One evaluation of the controlled dynamics, from one dynamics call: the acceleration
    the cables (and joint actuators) produce when asked for ``qdd`` ``(n, d)``, the wrench
    residual ``(n,)``, and (``record``) the bounded least-squares forces ``(n, m)`` and
    joint actuator forces ``(n, k)``.

    Where the needed wrench lies in W_a (its signed distance to W_a's facets >= 0) some f
    (and tau) within bounds produces ``qdd`` exactly; only the other poses need the forces
    to know what they get."""
    dyn = dynamics(robot, q)
    need = needed_wrench(dyn, qdot, qdd)
    n, m = q.shape[0], robot.n_cables
    # W_a = {-L^T f + S tau} (eq. 3, with a hybrid robot's joint actuators)
    gens, lo, hi = wrench_generators(dyn, joints)
    # Unbounded joint actuators meet their rows U whatever: the distance is in the others.
    gens_r, lo_r, hi_r, rows = quotient_generators(robot, joints, gens, lo, hi)
    need_r = need[:, rows]
    margin = np.full(n, np.nan)  # NaN (a zero-length cable) counts as short
    ok = np.isfinite(gens).all(axis=(-2, -1))
    if ok.any():
        margin[ok] = distance_to_zonotope(
            gens_r[ok], lo_r[ok], hi_r[ok], None, need_r[ok, None, :]
        )[:, 0]
    out, residual = qdd.copy(), np.zeros(n)
    short = ~(margin >= -FEASIBLE_RTOL * (1.0 + np.linalg.norm(need, axis=1)))
    recorded = None
    if record:
        x, lsq_residual = bounded_least_squares(gens, need, lo, hi)
        recorded = x[:, :m], x[:, m:]
        residual[short] = lsq_residual[short]
    if short.any():
        part = Dynamics(**{f.name: getattr(dyn, f.name)[short] for f in fields(dyn)})
        if recorded is None:
            x, residual[short] = bounded_least_squares(
                gens[short], need[short], lo[short], hi[short]
            )
            f, t = x[:, :m], x[:, m:]
        else:
            f, t = recorded[0][short], recorded[1][short]
        made = -np.einsum("nmd,nm->nd", part.L, f) + t @ joints.columns.T
        rhs = made - part.coriolis(qdot[short]) - part.G
        out[short] = np.linalg.solve(part.M, rhs[..., None])[..., 0]
    return out, residual, recorded


def simulate(
    robot: Robot,
    q0: ArrayLike,
    qdot0: ArrayLike,
    dt: ArrayLike,
    steps: int,
    desired: DesiredAcceleration | None = None,
    *,
    stop: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    record_forces: bool = True,
    progress: Progress | None = None,
) -> Trajectory:
    """Integrate eq. (1) from ``(q0, qdot0)`` (each ``(n, d)`` or ``(d,)``) for ``steps``
    steps of ``dt`` (a number, or one per robot ``(n,)``), tracking
    ``desired(t (n,), q, qdot) -> qdd (n, d)`` (default: zero acceleration).
    ``stop(q, qdot) -> bool (n,)`` freezes robots that are done (e.g. at rest).
    ``record_forces=False`` skips the per-step force solve (``f`` and ``tau`` are then
    NaN): the motion is the same, since it only needs the achieved accelerations.

    A hybrid robot's joint actuators act beside the cables, within their bounds (the
    bounded least squares has both); their forces are in :attr:`Trajectory.tau`.

    ``progress`` is called as ``progress("steps", done, steps)`` before the first step and
    after each (:mod:`cablecap._progress`); a motion whose robots all stop ends early.
    """
    q = np.atleast_2d(np.asarray(q0, dtype=float)).copy()
    v = np.atleast_2d(np.asarray(qdot0, dtype=float)).copy()
    if q.shape != v.shape or q.shape[-1] != robot.dof:
        raise InputError(
            f"simulate: q0 and qdot0 must both be (n, {robot.dof}), got {q.shape} and {v.shape}"
        )
    h = np.broadcast_to(np.asarray(dt, dtype=float), q.shape[:1]).copy()
    if not (np.all(h > 0) and np.all(np.isfinite(h))) or steps < 0:
        raise InputError(f"simulate: need dt > 0 and steps >= 0, got {dt!r}, {steps}")
    hh = h[:, None]
    t = np.zeros(q.shape[0])
    ts, qs, vs, fs, rs = [t.copy()], [q.copy()], [v.copy()], [], []
    active = np.ones(q.shape[0], dtype=bool)
    joints = joint_columns(robot)
    taus: list[np.ndarray] = []
    k_act = joints.columns.shape[1]
    tell(progress, "steps", 0, steps)
    for step in range(steps):

        def rate(tt: np.ndarray, qq: np.ndarray, vv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            # The controller acts continuously: the acceleration is re-chosen at every RK
            # stage, so a feasible desired acceleration is followed exactly.
            want = np.zeros_like(qq) if desired is None else np.asarray(desired(tt, qq, vv))
            acc, residual, _ = _stage(robot, qq, vv, want, False, joints)
            return acc, residual

        # The first stage at the step start also gives the reported forces.
        want = np.zeros_like(q) if desired is None else np.asarray(desired(t, q, v))
        k1v, res, recorded = _stage(robot, q, v, want, record_forces, joints)
        if recorded is not None:
            f, tau = recorded
        else:
            f = np.full((q.shape[0], robot.n_cables), np.nan)
            tau = np.full((q.shape[0], k_act), np.nan)
        k1q = v
        k2q = v + 0.5 * hh * k1v
        k2v, r2 = rate(t + 0.5 * h, q + 0.5 * hh * k1q, k2q)
        k3q = v + 0.5 * hh * k2v
        k3v, r3 = rate(t + 0.5 * h, q + 0.5 * hh * k2q, k3q)
        k4q = v + hh * k3v
        k4v, r4 = rate(t + h, q + hh * k3q, k4q)
        res = np.where(active, np.maximum.reduce([res, r2, r3, r4]), 0.0)
        q = np.where(active[:, None], q + hh / 6 * (k1q + 2 * k2q + 2 * k3q + k4q), q)
        v = np.where(active[:, None], v + hh / 6 * (k1v + 2 * k2v + 2 * k3v + k4v), v)
        t = np.where(active, t + h, t)
        if stop is not None:
            active &= ~np.asarray(stop(q, v), dtype=bool)
        ts.append(t.copy())
        qs.append(q.copy())
        vs.append(v.copy())
        fs.append(f)
        taus.append(tau)
        rs.append(res)
        tell(progress, "steps", step + 1, steps)
        if not active.any():
            break
    m = robot.n_cables
    return Trajectory(
        np.stack(ts),
        np.stack(qs),
        np.stack(vs),
        np.stack(fs) if fs else np.zeros((0, q.shape[0], m)),
        np.stack(rs) if rs else np.zeros((0, q.shape[0])),
        np.stack(taus) if taus else np.zeros((0, q.shape[0], k_act)),
    )
