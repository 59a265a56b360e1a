"""Forward dynamics: integrate eq. (1) with cable forces chosen within their bounds.

At every step the forces are the bounded least-squares solution of

    -L^T f = M qdd_des + C + G,     f_min <= f <= f_max,

so the robot follows a desired acceleration whenever the available wrench set allows it
(the residual says by how much it could not). The state is advanced by the classic
Runge-Kutta scheme, the forces re-chosen at every stage (a continuous controller). Poses
are batched: q ``(n, d)``
integrates n independent robots at once.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear

from ._errors import InputError
from .dynamics import dynamics
from .metrics import capacity_margin
from .model import Robot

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
    residual : array, shape (k, n) — largest ||-L^T f - (M qdd_des + C + G)|| over the
        step's stages: 0 when the desired acceleration was produced.
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    f: np.ndarray
    residual: np.ndarray


def _accel(robot: Robot, q: np.ndarray, qdot: np.ndarray, f: np.ndarray) -> np.ndarray:
    """qdd = M^-1 (-L^T f - C - G) for batches q, qdot (n, d), f (n, m)."""
    d = dynamics(robot, q)
    rhs = -np.einsum("nmd,nm->nd", d.L, f) - d.coriolis(qdot) - d.G
    return np.linalg.solve(d.M, rhs[..., None])[..., 0]


def _achieved(
    robot: Robot, q: np.ndarray, qdot: np.ndarray, qdd: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The acceleration the cables produce when asked for ``qdd`` ``(n, d)``, and the
    wrench residual ``(n,)``. Where the needed wrench lies in W_a (capacity margin >= 0,
    one batched call) some f within bounds produces ``qdd`` exactly; only the other poses
    need the bounded least-squares forces."""
    d = dynamics(robot, q)
    need = np.einsum("nij,nj->ni", d.M, qdd) + d.coriolis(qdot) + d.G
    margin = capacity_margin(robot, q, need[:, None, :])
    out, residual = qdd.copy(), np.zeros(q.shape[0])
    short = ~(margin >= -FEASIBLE_RTOL * (1.0 + np.linalg.norm(need, axis=1)))
    if short.any():
        f, residual[short] = forces_for(robot, q[short], qdot[short], qdd[short])
        out[short] = _accel(robot, q[short], qdot[short], f)
    return out, residual


def forces_for(
    robot: Robot, q: np.ndarray, qdot: np.ndarray, qdd: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Bounded least-squares cable forces ``(n, m)`` for desired accelerations ``(n, d)``,
    and the wrench residual ``(n,)``."""
    d = dynamics(robot, q)
    need = np.einsum("nij,nj->ni", d.M, qdd) + d.coriolis(qdot) + d.G
    forces = np.empty((q.shape[0], robot.n_cables))
    residual = np.empty(q.shape[0])
    for k in range(q.shape[0]):
        a = -d.L[k].T
        lo, hi = d.f_min[k], d.f_max[k]  # pose-dependent where the robot says so
        if np.all(hi == lo):  # nothing to choose (e.g. cables switched off)
            forces[k] = lo
        else:
            forces[k] = np.clip(lsq_linear(a, need[k], bounds=(lo, hi)).x, lo, hi)
        residual[k] = np.linalg.norm(a @ forces[k] - need[k])
    return forces, residual


def simulate(
    robot: Robot,
    q0: object,
    qdot0: object,
    dt: object,
    steps: int,
    desired: DesiredAcceleration | None = None,
    stop: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    record_forces: bool = True,
) -> Trajectory:
    """Integrate eq. (1) from ``(q0, qdot0)`` (each ``(n, d)`` or ``(d,)``) for ``steps``
    steps of ``dt`` (a number, or one per robot ``(n,)``), tracking
    ``desired(t (n,), q, qdot) -> qdd (n, d)`` (default: zero acceleration).
    ``stop(q, qdot) -> bool (n,)`` freezes robots that are done (e.g. at rest).
    ``record_forces=False`` skips the per-step force solve (``f`` is then NaN): the motion
    is the same, since it only needs the achieved accelerations.
    """
    q = np.atleast_2d(np.asarray(q0, dtype=float)).copy()
    v = np.atleast_2d(np.asarray(qdot0, dtype=float)).copy()
    if q.shape != v.shape or q.shape[-1] != robot.dof:
        raise InputError(
            f"simulate: q0 and qdot0 must both be (n, {robot.dof}), got {q.shape} and {v.shape}"
        )
    h = np.broadcast_to(np.asarray(dt, dtype=float), q.shape[:1]).copy()
    if not (np.all(h > 0) and np.all(np.isfinite(h))) or steps < 0:
        raise InputError(f"simulate: need dt > 0 and steps >= 0, got {dt}, {steps}")
    hh = h[:, None]
    t = np.zeros(q.shape[0])
    ts, qs, vs, fs, rs = [t.copy()], [q.copy()], [v.copy()], [], []
    active = np.ones(q.shape[0], dtype=bool)
    for _ in range(steps):

        def rate(tt: np.ndarray, qq: np.ndarray, vv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            # The controller acts continuously: the acceleration is re-chosen at every RK
            # stage, so a feasible desired acceleration is followed exactly.
            want = np.zeros_like(qq) if desired is None else np.asarray(desired(tt, qq, vv))
            return _achieved(robot, qq, vv, want)

        want = np.zeros_like(q) if desired is None else np.asarray(desired(t, q, v))
        if record_forces:  # reported forces, at the step start
            f = forces_for(robot, q, v, want)[0]
        else:
            f = np.full((q.shape[0], robot.n_cables), np.nan)
        k1v, res = rate(t, q, v)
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
        rs.append(res)
        if not active.any():
            break
    m = robot.n_cables
    return Trajectory(
        np.stack(ts),
        np.stack(qs),
        np.stack(vs),
        np.stack(fs) if fs else np.zeros((0, q.shape[0], m)),
        np.stack(rs) if rs else np.zeros((0, q.shape[0])),
    )
