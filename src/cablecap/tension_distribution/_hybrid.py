"""Force allocation with joint actuators: which joints have them, their columns beside the
cables', and the bounded least-squares forces that simulation and time-optimal motion use."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .._errors import InputError
from ..model import Robot
from ..multibody import (
    Dynamics,
    dynamics,
    joint_actuation,
)


def actuator_names(robot: Robot) -> str:
    """The joints that have actuators, with their coordinates, for error messages:
    ``"carriage (x1), arm (ry2)"``."""
    names = []
    j = 0
    for lk in robot.links:
        dof = lk.joint_type.dof
        if lk.actuated:
            names.append(f"{lk.name} ({', '.join(robot.coordinates[j : j + dof])})")
        j += dof
    return ", ".join(names)


class JointColumns(NamedTuple):
    """A hybrid robot's joint actuators as g columns beside the cables' ``-L^T``
    (:func:`joint_columns`); g = k = 0 for a cable-only robot.

    Attributes
    ----------
    columns : array, shape (d, g) — the columns S.
    lower, upper : array, shape (g,) — the bounds of the column magnitudes x.
    to_tau : array, shape (k, g) — the actuator forces ``tau = to_tau @ x``, one per
        actuated coordinate in the order of :attr:`cablecap.Robot.joint_actuators`.

    An unbounded actuator is one column ``e_j`` on ``(-inf, inf)`` (:attr:`free`).
    """

    columns: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    to_tau: np.ndarray

    @property
    def free(self) -> np.ndarray:
        """Which columns ``(g,)`` are unbounded actuators' (bounds ``(-inf, inf)``)."""
        return np.isinf(self.lower)


def joint_columns(robot: Robot, split: bool = False) -> JointColumns:
    """A hybrid robot's joint actuators as columns beside the cables' ``-L^T``.

    Unsplit (g = k): S selects the actuated coordinates, bounds ``[tau_min, tau_max]``,
    ``to_tau`` the identity. ``split``: the generators of
    :func:`cablecap.multibody.joint_actuation` (sign e_j on [lo, hi], lo >= 0; an actuator
    whose range holds 0 gives +e_j and -e_j), so that ``sum x = sum |tau|`` at an optimum,
    then one column e_j on (-inf, inf) per unbounded actuator (which no objective counts:
    its row is met whatever the others do). A cable-only robot gets g = k = 0."""
    d = robot.dof
    acts = robot.joint_actuators
    if split:
        index = {act.coordinate: a for a, act in enumerate(acts)}
        # (coordinate, sign, lower, upper) per column
        gens = [tuple(gen) for gen in joint_actuation(robot)]
        gens += [(j, 1.0, -np.inf, np.inf) for j in robot.unbounded_coordinates]
        cols = np.zeros((d, len(gens)))
        to_tau = np.zeros((len(acts), len(gens)))
        for g, (j, sign, _, _) in enumerate(gens):
            cols[int(j), g] = sign
            to_tau[index[int(j)], g] = sign
        lo = np.array([gen[2] for gen in gens], dtype=float)
        hi = np.array([gen[3] for gen in gens], dtype=float)
        return JointColumns(cols, lo, hi, to_tau)
    cols = np.zeros((d, len(acts)))
    for a, act in enumerate(acts):
        cols[act.coordinate, a] = 1.0
    lo = np.array([act.tau_min for act in acts], dtype=float)
    hi = np.array([act.tau_max for act in acts], dtype=float)
    return JointColumns(cols, lo, hi, np.eye(len(acts)))


def require_bounded(robot: Robot, what: str) -> None:
    """Refuse a robot with unbounded joint actuators where ``what`` (a motion computed
    from the zonotope W itself: its facets, an LP over its magnitudes) has no quotient
    form yet, rather than return a number that ignores the free directions."""
    free = robot.unbounded_coordinates
    if free:
        names = ", ".join(robot.coordinates[j] for j in free)
        raise InputError(
            f"{what}: {robot.name!r} has unbounded joint actuators on {names} (no tau_max), "
            f"which {what} does not handle yet; give them bounds (tau_max=... to load(), "
            "--tau-max on the command line)"
        )


def wrench_generators(
    dyn: Dynamics, joints: JointColumns
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The generators of the available wrench set W = {-L^T f + S x} (eq. 3, with a hybrid
    robot's joint actuator columns ``joints``) at the poses of ``dyn`` (batch ``(...,)``):
    ``(gens (..., d, m + g), lower (..., m + g), upper (..., m + g))``, the cables' first."""
    lead = dyn.f_min.shape[:-1]
    cols = joints.columns
    gens = np.concatenate(
        [-np.swapaxes(dyn.L, -1, -2), np.broadcast_to(cols, (*lead, *cols.shape))], axis=-1
    )
    g = cols.shape[1]
    lo = np.concatenate([dyn.f_min, np.broadcast_to(joints.lower, (*lead, g))], axis=-1)
    hi = np.concatenate([dyn.f_max, np.broadcast_to(joints.upper, (*lead, g))], axis=-1)
    return gens, lo, hi


def quotient_generators(
    robot: Robot, joints: JointColumns, gens: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """W = Z + span(E_U) as the zonotope Z in the rows R the unbounded actuators leave
    (:func:`wrench_generators`' ``gens (..., d, m + g)`` and bounds, ``joints`` as given
    there): whether a wrench w lies in W is whether w_R lies in Z_R, and its distance to W
    is w_R's to Z_R (deleting rows U is the orthogonal projection along span(E_U)).
    Returns ``(gens (..., n, m + g'), lower, upper (..., m + g'), rows (d,) bool)``, the
    free columns dropped; for a robot without unbounded actuators, the input and all rows."""
    rows = np.ones(robot.dof, bool)
    rows[list(robot.unbounded_coordinates)] = False
    cols = np.concatenate([np.ones(robot.n_cables, bool), ~joints.free])
    return gens[..., rows, :][..., cols], lower[..., cols], upper[..., cols], rows


def needed_wrench(
    dyn: Dynamics, qdot: np.ndarray, qddot: np.ndarray, w_ext: ArrayLike | None = None
) -> np.ndarray:
    """The wrench ``-L^T f + S tau`` that produces ``qddot (..., d)`` at speeds
    ``qdot (..., d)``: ``M qddot + C + G + w_ext`` (eq. 1), ``(..., d)``."""
    need = np.einsum("...ij,...j->...i", dyn.M, qddot) + dyn.coriolis(qdot) + dyn.G
    return need if w_ext is None else need + np.asarray(w_ext, dtype=float)


def bounded_least_squares(
    gens: np.ndarray, need: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per pose, the magnitudes ``x (n, m + g)`` within ``[lower, upper]`` (each
    ``(n, m + g)``) whose wrench ``gens @ x`` (``gens (n, d, m + g)``) is nearest
    ``need (n, d)``, and the residual ``||gens @ x - need|| (n,)``: SciPy's ``lsq_linear``,
    pose by pose, its answer clipped onto the bounds (it may step a rounding outside)."""
    from scipy.optimize import lsq_linear  # lazily: the exact methods do not need it

    x = np.empty(lower.shape)
    residual = np.empty(need.shape[0])
    for k in range(need.shape[0]):
        lo, hi = lower[k], upper[k]
        if np.all(hi == lo):  # nothing to choose (e.g. cables switched off)
            x[k] = lo
        else:
            x[k] = np.clip(lsq_linear(gens[k], need[k], bounds=(lo, hi)).x, lo, hi)
        residual[k] = np.linalg.norm(gens[k] @ x[k] - need[k])
    return x, residual


def actuation_for(
    robot: Robot,
    q: np.ndarray,
    qdot: np.ndarray,
    qdd: np.ndarray,
    *,
    w_ext: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bounded least-squares cable forces ``(n, m)`` and joint actuator forces ``(n, k)``
    (a hybrid robot's, in the order of :attr:`cablecap.Robot.joint_actuators`; k = 0 for
    a cable-only robot) for desired accelerations ``(n, d)``, and the wrench residual
    ``(n,)`` of ``-L^T f + S tau`` against ``M qdd + C + G + w_ext`` (``w_ext (d,)`` or
    ``(n, d)``, an external wrench, default 0)."""
    dyn = dynamics(robot, q)
    need = needed_wrench(dyn, qdot, qdd, w_ext)
    gens, lo, hi = wrench_generators(dyn, joint_columns(robot))
    x, residual = bounded_least_squares(gens, need, lo, hi)
    m = robot.n_cables
    return x[:, :m], x[:, m:], residual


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
