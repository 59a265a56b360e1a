"""Forward dynamics: integrate eq. (1) with cable forces chosen within their bounds.

At every step the forces are the bounded least-squares solution of

    -L^T f + S tau = M qdd_des + C + G,     f_min <= f <= f_max,   tau_min <= tau <= tau_max,

so the robot follows a desired acceleration whenever the available wrench set allows it
(the residual says by how much it could not). The joint actuators' forces tau (S their
coordinates, see :mod:`cablecap.tensions`) enter only for a hybrid robot (k = 0 else). The
state is advanced by the classic Runge-Kutta scheme, the forces re-chosen at every stage
(a continuous controller). Poses are batched: q ``(n, d)`` integrates n independent robots
at once.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import lsq_linear

from ._errors import InputError
from .dynamics import Dynamics, dynamics
from .model import Robot
from .sets import distance_to_zonotope
from .tensions import actuator_names, joint_columns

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


#: A hybrid robot's joint actuator columns: S (d, k), tau_min (k,), tau_max (k,).
_Joints = tuple[np.ndarray, np.ndarray, np.ndarray]


def _joints(robot: Robot) -> _Joints:
    cols, lo, hi, _ = joint_columns(robot)
    return cols, lo, hi


def _bounded_forces(
    dyn: Dynamics, need: np.ndarray, joints: _Joints
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bounded least-squares forces ``(n, m)`` and joint actuator forces ``(n, k)`` for the
    wrenches ``need (n, d)``, and the residual ``(n,)``, at poses whose dynamics are ``dyn``
    (batch ``(n,)``), with the joint actuators' columns ``joints``."""
    cols, t_lo, t_hi = joints
    m = dyn.f_min.shape[-1]
    x = np.empty((need.shape[0], m + cols.shape[1]))
    residual = np.empty(need.shape[0])
    for k in range(need.shape[0]):
        a = np.hstack([-dyn.L[k].T, cols])
        # cable bounds pose-dependent where the robot says so
        lo, hi = np.concatenate([dyn.f_min[k], t_lo]), np.concatenate([dyn.f_max[k], t_hi])
        if np.all(hi == lo):  # nothing to choose (e.g. cables switched off)
            x[k] = lo
        else:
            x[k] = np.clip(lsq_linear(a, need[k], bounds=(lo, hi)).x, lo, hi)
        residual[k] = np.linalg.norm(a @ x[k] - need[k])
    return x[:, :m], x[:, m:], residual


def _needed(dyn: Dynamics, qdot: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """The wrench ``-L^T f`` that produces ``qdd``: M qdd + C + G (eq. 1), ``(n, d)``."""
    return np.einsum("nij,nj->ni", dyn.M, qdd) + dyn.coriolis(qdot) + dyn.G


def _stage(
    robot: Robot,
    q: np.ndarray,
    qdot: np.ndarray,
    qdd: np.ndarray,
    record: bool,
    joints: _Joints,
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
    """One evaluation of the controlled dynamics, from one dynamics call: the acceleration
    the cables (and joint actuators) produce when asked for ``qdd`` ``(n, d)``, the wrench
    residual ``(n,)``, and (``record``) the bounded least-squares forces ``(n, m)`` and
    joint actuator forces ``(n, k)``.

    Where the needed wrench lies in W_a (its signed distance to W_a's facets >= 0) some f
    (and tau) within bounds produces ``qdd`` exactly; only the other poses need the forces
    to know what they get."""
    dyn = dynamics(robot, q)
    need = _needed(dyn, qdot, qdd)
    cols, t_lo, t_hi = joints
    n, g = q.shape[0], cols.shape[1]
    # W_a = {-L^T f + S tau} (eq. 3, with a hybrid robot's joint actuators)
    gens = np.concatenate(
        [-np.swapaxes(dyn.L, -1, -2), np.broadcast_to(cols, (n, *cols.shape))], -1
    )
    lo = np.concatenate([dyn.f_min, np.broadcast_to(t_lo, (n, g))], -1)
    hi = np.concatenate([dyn.f_max, np.broadcast_to(t_hi, (n, g))], -1)
    margin = np.full(n, np.nan)  # NaN (a zero-length cable) counts as short
    ok = np.isfinite(gens).all(axis=(-2, -1))
    if ok.any():
        margin[ok] = distance_to_zonotope(gens[ok], lo[ok], hi[ok], None, need[ok, None, :])[:, 0]
    out, residual = qdd.copy(), np.zeros(n)
    short = ~(margin >= -FEASIBLE_RTOL * (1.0 + np.linalg.norm(need, axis=1)))
    recorded = None
    if record:
        forces, tau, lsq_residual = _bounded_forces(dyn, need, joints)
        recorded = forces, tau
        residual[short] = lsq_residual[short]
    if short.any():
        part = Dynamics(**{f.name: getattr(dyn, f.name)[short] for f in fields(dyn)})
        if recorded is None:
            f, t, residual[short] = _bounded_forces(part, need[short], joints)
        else:
            f, t = recorded[0][short], recorded[1][short]
        made = -np.einsum("nmd,nm->nd", part.L, f) + t @ cols.T
        rhs = made - part.coriolis(qdot[short]) - part.G
        out[short] = np.linalg.solve(part.M, rhs[..., None])[..., 0]
    return out, residual, recorded


def actuation_for(
    robot: Robot,
    q: np.ndarray,
    qdot: np.ndarray,
    qdd: np.ndarray,
    w_ext: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bounded least-squares cable forces ``(n, m)`` and joint actuator forces ``(n, k)``
    (a hybrid robot's, in the order of :attr:`cablecap.Robot.joint_actuators`; k = 0 for
    a cable-only robot) for desired accelerations ``(n, d)``, and the wrench residual
    ``(n,)`` of ``-L^T f + S tau`` against ``M qdd + C + G + w_ext`` (``w_ext (d,)`` or
    ``(n, d)``, an external wrench, default 0)."""
    dyn = dynamics(robot, q)
    need = _needed(dyn, qdot, qdd)
    if w_ext is not None:
        need = need + np.asarray(w_ext, dtype=float)
    return _bounded_forces(dyn, need, _joints(robot))


def forces_for(
    robot: Robot, q: np.ndarray, qdot: np.ndarray, qdd: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Bounded least-squares cable forces ``(n, m)`` for desired accelerations ``(n, d)``,
    and the wrench residual ``(n,)``, of a cable-only robot.

    Raises
    ------
    InputError : on a hybrid robot, whose joint actuators share the wrench: use
        :func:`actuation_for`, which returns their forces too.
    """
    if robot.joint_actuators:
        raise InputError(
            f"forces_for: {robot.name!r} is a hybrid robot with joint actuators on "
            f"{actuator_names(robot)}, which share the wrench: use actuation_for(), which "
            "returns their forces too"
        )
    forces, _, residual = actuation_for(robot, q, qdot, qdd)
    return forces, residual


def simulate(
    robot: Robot,
    q0: ArrayLike,
    qdot0: ArrayLike,
    dt: ArrayLike,
    steps: int,
    desired: DesiredAcceleration | None = None,
    stop: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    record_forces: bool = True,
) -> Trajectory:
    """Integrate eq. (1) from ``(q0, qdot0)`` (each ``(n, d)`` or ``(d,)``) for ``steps``
    steps of ``dt`` (a number, or one per robot ``(n,)``), tracking
    ``desired(t (n,), q, qdot) -> qdd (n, d)`` (default: zero acceleration).
    ``stop(q, qdot) -> bool (n,)`` freezes robots that are done (e.g. at rest).
    ``record_forces=False`` skips the per-step force solve (``f`` and ``tau`` are then
    NaN): the motion is the same, since it only needs the achieved accelerations.

    A hybrid robot's joint actuators act beside the cables, within their bounds (the
    bounded least squares has both); their forces are in :attr:`Trajectory.tau`.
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
    joints = _joints(robot)
    taus: list[np.ndarray] = []
    k_act = joints[0].shape[1]
    for _ in range(steps):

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
