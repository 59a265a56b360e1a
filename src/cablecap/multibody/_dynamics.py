"""The dynamics at a batch of poses as arrays (:class:`Dynamics`), and the joint actuators'
generators of the wrench set."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import jax
import numpy as np
from numpy.typing import ArrayLike

from .. import _soa as s
from .._batch import batched, check_q
from .._jax import float64
from ..model import Robot
from ._cables import cable_jacobian_array, force_bounds
from ._kinematics import is_dense
from ._mass import christoffel_array, mass_and_gravity, mass_and_gravity_array

Array = jax.Array


class ActuatorGenerator(NamedTuple):
    """A joint actuator's generator of the wrench set (:func:`joint_actuation`): the wrench
    ``sign e_j`` (e_j the unit vector of coordinate j) scaled by a force in
    ``[lower, upper]``, ``0 <= lower <= upper``.

    Attributes
    ----------
    coordinate : the index j of its coordinate in q.
    sign : +1.0 or -1.0.
    lower, upper : the force's bounds, N m or N.
    """

    coordinate: int
    sign: float
    lower: float
    upper: float


def joint_actuation(robot: Robot) -> tuple[ActuatorGenerator, ...]:
    """The joint actuators of a hybrid robot as generators of its wrench set, beside the
    cables': per generator an :class:`ActuatorGenerator` ``(j, sign, lo, hi)``, the wrench
    ``sign e_j`` scaled by a force in ``[lo, hi]``, ``0 <= lo <= hi``.

    An actuator whose range [tau_min, tau_max] straddles 0 gives two generators, +e_j on
    [0, tau_max] and -e_j on [0, -tau_min]: their Minkowski sum is the segment
    [tau_min, tau_max] e_j, so every set built from them is the same, and the wrench
    closure test, which asks whether the generators *positively* span R^d, sees that the
    actuator pushes both ways (a cable only pulls).

    An unbounded actuator (:attr:`cablecap.Robot.unbounded_coordinates`) has no generator:
    it adds a subspace, not a segment, and the metrics project it out."""
    out: list[ActuatorGenerator] = []
    for j, lo, hi in robot.joint_actuators:
        if not np.isfinite(hi):
            continue
        if lo >= 0.0:
            out.append(ActuatorGenerator(j, 1.0, lo, hi))
        elif hi <= 0.0:
            out.append(ActuatorGenerator(j, -1.0, -hi, -lo))
        else:
            out += [ActuatorGenerator(j, 1.0, 0.0, hi), ActuatorGenerator(j, -1.0, 0.0, -lo)]
    return tuple(out)


def _dynamics_last(robot: Robot, q: Array, with_n: bool = True) -> dict[str, Array]:
    """Every dynamics term at poses ``q (d, B)``, batch last: M ``(d, d, B)``, G ``(d, B)``,
    N ``(d, d, d, B)`` (when asked for), L ``(m, d, B)``, lengths, f_min, f_max ``(m, B)``."""
    qs = list(q)
    like = qs[0]
    if is_dense(len(qs)):
        mass_a, grav_a = mass_and_gravity_array(robot, qs)
    else:
        mass, grav = mass_and_gravity(robot, qs)
        mass_a, grav_a = s.stack_mat(mass, like), s.stack(grav, like)
    lengths, jac = cable_jacobian_array(robot, qs)
    lo, hi = force_bounds(robot, qs)
    out = {
        "f_min": s.stack(lo, like),
        "f_max": s.stack(hi, like),
        "M": mass_a,
        "G": grav_a,
        "L": jac,
        "lengths": lengths,
    }
    if with_n:
        out["N"] = christoffel_array(robot, qs)
    return out


@dataclass(frozen=True)
class Dynamics:
    """Dynamics terms at a batch of poses (leading axes ``...`` of q).

    Attributes
    ----------
    M : array, shape (..., d, d) — mass-inertia matrix.
    G : array, shape (..., d) — gravity term, with the passive springs' forces (a robot
        with :attr:`~cablecap.Robot.springs`): every metric sees them.
    N : array, shape (..., d, d, d) — Christoffel matrices, C_i = qdot^T N[..., i, :, :] qdot.
    L : array, shape (..., m, d) — cable Jacobian d(lengths)/dq; NaN rows for cables with a
        zero-length segment or an undefined pulley geometry (the next attachment on the
        pulley's swivel axis or inside its circle).
    lengths : array, shape (..., m) — cable lengths.
    f_min, f_max : array, shape (..., m) — the cable force bounds at these poses (the
        robot's ``force_bounds`` function where it has one, else the cables' constants):
        what every consumer of the forces (simulation, reports) must use.
    """

    M: np.ndarray
    G: np.ndarray
    N: np.ndarray
    L: np.ndarray
    lengths: np.ndarray
    f_min: np.ndarray
    f_max: np.ndarray

    def coriolis(self, qdot: np.ndarray) -> np.ndarray:
        """C(q, qdot) ``(..., d)`` = qdot^T N_i qdot for qdot ``(..., d)``."""
        return np.einsum("...j,...ijk,...k->...i", qdot, self.N, qdot)


@float64
def dynamics(robot: Robot, q: ArrayLike) -> Dynamics:
    """M, G, N and L at poses ``q``.

    Parameters
    ----------
    robot : the robot.
    q : array, shape (..., d) — poses, in the robot's coordinates (m and rad).

    Returns
    -------
    Dynamics with arrays of shapes (..., d, d), (..., d), (..., d, d, d), (..., m, d) and
    (..., m) for the lengths and the force bounds.
    """
    qa = check_q(robot, q)
    return Dynamics(**batched(robot, _dynamics_last, qa))
