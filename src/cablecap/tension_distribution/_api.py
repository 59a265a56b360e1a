"""``tensions``: cable forces (and joint torques) for a motion, by the method asked, through
the compiled route where the robot allows it and the numpy route elsewhere."""

from __future__ import annotations

import difflib
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._batch import batched, check_q
from .._errors import InputError
from .._jax import float64
from ..model import Robot
from ._compiled import closed_last, faces_fused, faces_last, is_fused
from ._hybrid import JointColumns, actuator_names, joint_columns, quotient_generators
from ._numpy import SOLVERS, accept, problem_last

#: The methods, by name.
METHODS = ("min_norm", "min_sum", "closed_form", "improved_closed_form")


@dataclass(frozen=True)
class Tensions:
    """Cable forces realising a motion at a batch of poses (leading axes ``...`` of q).

    Attributes
    ----------
    forces : array, shape (..., m) — cable forces, N, within ``f_min <= f <= f_max``; NaN
        where the method found none.
    feasible : array, shape (...,) bool — whether forces were found. For ``"min_norm"`` and
        ``"min_sum"`` False means the wrench lies outside the available wrench set; the
        closed-form methods can also fail inside it (they search only part of it).
    residual : array, shape (...,) — ``||-L^T f + S tau - wrench||``, N or N m (rounding
        where feasible); NaN where not.
    wrench : array, shape (..., d) — the wrench the cables (and joint actuators) must
        produce, ``M qdd + C + G + w_ext`` (eq. 1).
    method : the method's name.
    tau : array, shape (..., k) — a hybrid robot's joint actuator forces, N m or N, one per
        actuated coordinate in the order of :attr:`cablecap.Robot.joint_actuators`, within
        ``tau_min <= tau <= tau_max``; NaN where ``forces`` are. k = 0 for a cable-only
        robot.
    """

    forces: np.ndarray
    feasible: np.ndarray
    residual: np.ndarray
    wrench: np.ndarray
    method: str
    tau: np.ndarray


def _broadcast(robot: Robot, value: ArrayLike, shape: tuple[int, ...], name: str) -> np.ndarray:
    arr = check_q(robot, value, name)
    try:
        return np.broadcast_to(arr, shape)
    except ValueError:
        raise InputError(f"{name}: shape {arr.shape} does not broadcast to q's {shape}") from None


@float64
def tensions(
    robot: Robot,
    q: ArrayLike,
    qdot: ArrayLike,
    qddot: ArrayLike,
    *,
    method: str = "min_norm",
    w_ext: ArrayLike | None = None,
) -> Tensions:
    """Cable forces within the pose's bounds that produce the motion ``(q, qdot, qddot)``.

    Parameters
    ----------
    robot : the robot.
    q, qdot, qddot : array, shape (..., d) — poses, joint speeds and accelerations (qdot,
        qddot broadcast to q's shape).
    method : ``"min_norm"`` (default), ``"min_sum"``, ``"closed_form"`` or
        ``"improved_closed_form"`` (see the module's docstring).
    w_ext : array, shape (..., d), optional — external wrench of eq. (1), which the cables
        must balance as well (default 0).

    Returns
    -------
    Tensions with forces (..., m), tau (..., k), feasible (...,), residual (...,) and
    wrench (..., d); on a hybrid robot the joint actuators' forces tau share the work (see
    the module's docstring). Infeasible poses (and poses with a zero-length cable) get NaN
    forces and ``feasible=False``, never an exception.

    Raises
    ------
    InputError : a bad argument (shape, NaN, unknown method), or a closed-form method on a
        hybrid robot (they distribute cable forces only: use ``"min_norm"``).
    """
    if method not in METHODS:
        close = difflib.get_close_matches(str(method), METHODS, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise InputError(f"method: unknown {method!r}{hint} (known: {', '.join(METHODS)})")
    if robot.joint_actuators and method not in ("min_norm", "min_sum"):
        raise InputError(
            f"method {method!r} distributes cable forces only, and {robot.name!r} is a hybrid "
            f"robot with joint actuators on {actuator_names(robot)}: use method='min_norm' "
            "(or 'min_sum'), which include the actuators"
        )
    qa = check_q(robot, q, "q")
    shape = qa.shape
    qd = _broadcast(robot, qdot, shape, "qdot")
    qdd = _broadcast(robot, qddot, shape, "qddot")
    ext = np.zeros(shape) if w_ext is None else _broadcast(robot, w_ext, shape, "w_ext")
    m, lead = robot.n_cables, shape[:-1]
    # A hybrid robot's actuators: more unknowns, columns S beside -L^T (split for the LP,
    # whose objective is then sum f + sum |tau|).
    joints = joint_columns(robot, split=method == "min_sum")
    fused = faces_fused(robot) if method in ("min_norm", "min_sum") else is_fused(robot)
    solve = _solve_fused if fused else _solve_numpy
    x, feasible, residual, wrench = solve(robot, qa, qd, qdd, ext, method, joints)
    return Tensions(
        x[:, :m].reshape((*lead, m)),
        feasible.reshape(lead),
        residual.reshape(lead),
        wrench,
        method,
        (x[:, m:] @ joints.to_tau.T).reshape((*lead, joints.to_tau.shape[0])),
    )


def _solve_fused(
    robot: Robot,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    ext: np.ndarray,
    method: str,
    joints: JointColumns,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_solve_numpy` in a compiled kernel, dynamics, solve and acceptance in one
    program (:func:`closed_last` for the closed forms, :func:`faces_last` for the QP
    and the LP); the poses whose normal equations it cannot trust are solved again by
    :func:`_solve_numpy`.

    The improved closed form starts from the closed form and changes nothing where that
    fits the bounds, so its passes run only on the poses where the closed form failed:
    every pose pays the closed form, only those the passes."""
    m = robot.n_cables
    if method in ("min_norm", "min_sum"):
        objective = "norm" if method == "min_norm" else "sum"
        got = batched(robot, faces_last, q, qd, qdd, ext, static=(objective,))
    else:
        got = batched(robot, closed_last, q, qd, qdd, ext, static=("closed_form",))
    x, feasible = got["forces"].reshape(-1, m), got["feasible"].reshape(-1)
    residual, wrench = got["residual"].reshape(-1), got["wrench"]
    exact = got["exact"].reshape(-1)
    flat = [v.reshape(-1, v.shape[-1]) for v in (q, qd, qdd, ext)]
    if method == "improved_closed_form":
        again = np.flatnonzero(exact & ~feasible)
        if again.size:
            more = batched(robot, closed_last, *[v[again] for v in flat], static=(method,))
            x[again], feasible[again] = more["forces"], more["feasible"]
            residual[again], exact[again] = more["residual"], more["exact"]
    redo = np.flatnonzero(~exact)
    if redo.size:
        rq, rqd, rqdd, rext = (v[redo] for v in flat)
        x[redo], feasible[redo], residual[redo], _ = _solve_numpy(
            robot, rq, rqd, rqdd, rext, method, joints
        )
    return x, feasible, residual, wrench


def _solve_numpy(
    robot: Robot,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    ext: np.ndarray,
    method: str,
    joints: JointColumns,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The forces ``(n, m + g)`` of ``method`` (its :data:`SOLVERS` entry, numpy) at the
    motions ``(..., d)``, accepted by :func:`accept`: with their feasibility and residual
    ``(n,)`` (n the poses, flattened) and the wrench ``(..., d)``."""
    d, m = robot.dof, robot.n_cables
    got = batched(robot, problem_last, q, qd, qdd, ext)
    g = joints.columns.shape[1]
    lead = got["f_min"].shape[:-1]
    a = np.concatenate([got["a"], np.broadcast_to(joints.columns, (*lead, d, g))], axis=-1).reshape(
        -1, d, m + g
    )
    lo = np.concatenate([got["f_min"], np.broadcast_to(joints.lower, (*lead, g))], axis=-1)
    hi = np.concatenate([got["f_max"], np.broadcast_to(joints.upper, (*lead, g))], axis=-1)
    lo, hi = lo.reshape(-1, m + g), hi.reshape(-1, m + g)
    w = got["wrench"].reshape(-1, d)
    # Unbounded actuators (columns e_j on (-inf, inf)) meet their rows U whatever the other
    # unknowns are: solve the rows R with the bounded columns, then tau_U from rows U.
    free = np.concatenate([np.zeros(m, bool), joints.free])
    a_r, lo_r, hi_r, rows = quotient_generators(robot, joints, a, lo, hi)
    w_r = w[:, rows]
    x_r = np.full((w.shape[0], int((~free).sum())), np.nan)
    # A zero-length cable has no direction (NaN row of L): its pose has no forces.
    ok = np.isfinite(a).all(axis=(1, 2)) & np.isfinite(lo_r).all(-1) & np.isfinite(hi_r).all(-1)
    if ok.any() and not rows.any():  # every row free: each objective's least is 0 clipped
        x_r[ok] = np.clip(0.0, lo_r[ok], hi_r[ok])
    elif ok.any():
        x_r[ok] = SOLVERS[method](a_r[ok], w_r[ok], lo_r[ok], hi_r[ok])
    x_r, feasible, residual = accept(a_r, w_r, lo_r, hi_r, x_r)
    x = np.full((w.shape[0], m + g), np.nan)
    x[:, ~free] = x_r
    if free.any():  # a free column is +e_j: its magnitude is what row j still needs
        need = w - np.einsum("ndc,nc->nd", a[:, :, ~free], np.nan_to_num(x_r))
        x[:, free] = np.where(feasible[:, None], need @ joints.columns[:, joints.free], np.nan)
    return x, feasible, residual, got["wrench"]
