"""What a robot *does* at a batch of poses: M(q), G(q), Christoffel N(q), cable Jacobian L(q).

Everything comes from forward kinematics by automatic differentiation, so no robot needs
hand-derived formulas. The convention is the paper's eq. (1):

    M(q) qdd + C(q, qdot) + G(q) + w_ext = -L(q)^T f,    C_i = qdot^T N_i(q) qdot,

with ``L = d(cable lengths)/dq``: a cable pulling with tension f does work ``-f dl``.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from ._batch import batched, check_q
from ._jax import float64
from .model import Robot

Array = jax.Array

#: A cable segment shorter than this (m) has no defined direction: its pose gets NaN.
ZERO_LENGTH = 1e-12


def _frames(robot: Robot, q: Array) -> tuple[list[Array], list[Array]]:
    """World rotation ``(3, 3)`` and origin ``(3,)`` of every link's joint frame, base first."""
    rots, origins = [jnp.eye(3, dtype=q.dtype)], [jnp.zeros(3, dtype=q.dtype)]
    k0 = 0
    for lk in robot.links:
        jt = lk.joint_type
        r_j, p_j = jt.transform(q[k0 : k0 + jt.dof])
        k0 += jt.dof
        r_p, o_p = rots[lk.parent], origins[lk.parent]
        origins.append(o_p + r_p @ (jnp.asarray(lk.location, dtype=q.dtype) + p_j))
        rots.append(r_p @ r_j)
    return rots, origins


def _coms_and_rotations(robot: Robot, q: Array) -> tuple[Array, Array]:
    """World centre of mass ``(n, 3)`` and rotation ``(n, 3, 3)`` of the n links."""
    rots, origins = _frames(robot, q)
    coms = [origins[k] + rots[k] @ jnp.asarray(lk.com) for k, lk in enumerate(robot.links, 1)]
    return jnp.stack(coms), jnp.stack(rots[1:])


def mass_matrix_single(robot: Robot, q: Array) -> Array:
    """M(q) ``(d, d)`` at one pose ``q (d,)``: kinetic energy of each link's centre-of-mass
    translation plus its rotation, with the body-frame angular velocity."""
    coms, rots = _coms_and_rotations(robot, q)
    jv, drots = jax.jacfwd(lambda qq: _coms_and_rotations(robot, qq))(q)
    # Body angular velocity Jacobian: omega_b^ = R^T dR/dq_j (skew), column j = vee of it.
    skew = jnp.einsum("nab,nacj->nbcj", rots, drots)
    jw = jnp.stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]], axis=1)  # (n, 3, d)
    mass = jnp.asarray([lk.mass for lk in robot.links])
    inertia = jnp.asarray([lk.inertia for lk in robot.links])
    return jnp.einsum("n,nai,naj->ij", mass, jv, jv) + jnp.einsum(
        "nai,nab,nbj->ij", jw, inertia, jw
    )


def gravity_single(robot: Robot, q: Array) -> Array:
    """G(q) ``(d,)`` = dV/dq with potential V = -sum_k m_k g . c_k(q)."""

    def potential(qq: Array) -> Array:
        coms, _ = _coms_and_rotations(robot, qq)
        mass = jnp.asarray([lk.mass for lk in robot.links])
        return -jnp.sum(mass * (coms @ jnp.asarray(robot.gravity)))

    return jax.grad(potential)(q)


def christoffel_single(robot: Robot, q: Array) -> Array:
    """N(q) ``(d, d, d)`` with ``C_i = qdot^T N[i] qdot``: Christoffel symbols of the first
    kind, N[i, j, k] = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2 (symmetric in j, k)."""
    dm = jax.jacfwd(lambda qq: mass_matrix_single(robot, qq))(q)  # dm[i, j, k] = dM_ij/dq_k
    return 0.5 * (dm + jnp.swapaxes(dm, 1, 2) - jnp.transpose(dm, (2, 0, 1)))


def _segments(robot: Robot, q: Array) -> Array:
    """Length of every cable segment, ``(total segments,)``, cables in order."""
    rots, origins = _frames(robot, q)
    lengths = []
    for path in robot.attachment_points():
        pts = [origins[k] + rots[k] @ jnp.asarray(loc) for k, loc in path]
        for a, b in zip(pts, pts[1:], strict=False):
            # sqrt of a sum of squares with a safe gradient at 0: the pose is NaN'd below.
            sq = jnp.sum((b - a) ** 2)
            lengths.append(jnp.sqrt(jnp.where(sq > 0, sq, 1.0)) * (sq > 0))
    return jnp.stack(lengths)


def _segment_owner(robot: Robot) -> np.ndarray:
    """Cable index of every segment, ``(total segments,)``."""
    return np.concatenate([np.full(len(c.attachments) - 1, i) for i, c in enumerate(robot.cables)])


def cable_lengths_single(robot: Robot, q: Array) -> Array:
    """Cable lengths ``(m,)``: the sum of each cable's segments."""
    seg = _segments(robot, q)
    return jax.ops.segment_sum(seg, jnp.asarray(_segment_owner(robot)), robot.n_cables)


def cable_jacobian_single(robot: Robot, q: Array) -> Array:
    """L(q) ``(m, d)`` = d(cable lengths)/dq; rows of cables with a zero-length segment are
    NaN (no defined direction), so the pose is flagged instead of silently wrong."""
    seg = _segments(robot, q)
    owner = jnp.asarray(_segment_owner(robot))
    bad = jax.ops.segment_max((seg < ZERO_LENGTH).astype(q.dtype), owner, robot.n_cables) > 0
    jac = jax.jacfwd(lambda qq: cable_lengths_single(robot, qq))(q)
    return jnp.where(bad[:, None], jnp.nan, jac)


def force_bounds_single(robot: Robot, q: Array) -> tuple[Array, Array]:
    """Cable force bounds ``(f_min (m,), f_max (m,))`` at pose q (constant or robot-given)."""
    if robot.force_bounds is not None:
        lo, hi = robot.force_bounds(q)
        return jnp.asarray(lo, dtype=q.dtype), jnp.asarray(hi, dtype=q.dtype)
    return jnp.asarray(robot.f_min, dtype=q.dtype), jnp.asarray(robot.f_max, dtype=q.dtype)


@dataclass(frozen=True)
class Dynamics:
    """Dynamics terms at a batch of poses (leading axes ``...`` of q).

    Attributes
    ----------
    M : array, shape (..., d, d) — mass-inertia matrix.
    G : array, shape (..., d) — gravity term.
    N : array, shape (..., d, d, d) — Christoffel matrices, C_i = qdot^T N[..., i, :, :] qdot.
    L : array, shape (..., m, d) — cable Jacobian d(lengths)/dq; NaN rows for cables with a
        zero-length segment.
    lengths : array, shape (..., m) — cable lengths.
    """

    M: np.ndarray
    G: np.ndarray
    N: np.ndarray
    L: np.ndarray
    lengths: np.ndarray

    def coriolis(self, qdot: np.ndarray) -> np.ndarray:
        """C(q, qdot) ``(..., d)`` = qdot^T N_i qdot for qdot ``(..., d)``."""
        return np.einsum("...j,...ijk,...k->...i", qdot, self.N, qdot)


def _dynamics_single(robot: Robot, q: Array) -> dict[str, Array]:
    return {
        "M": mass_matrix_single(robot, q),
        "G": gravity_single(robot, q),
        "N": christoffel_single(robot, q),
        "L": cable_jacobian_single(robot, q),
        "lengths": cable_lengths_single(robot, q),
    }


@float64
def dynamics(robot: Robot, q: object) -> Dynamics:
    """M, G, N and L at poses ``q``.

    Parameters
    ----------
    robot : the robot.
    q : array, shape (..., d) — poses, in the robot's coordinates (m and rad).

    Returns
    -------
    Dynamics with arrays of shapes (..., d, d), (..., d), (..., d, d, d), (..., m, d), (..., m).
    """
    qa = check_q(robot, q)
    out = batched(robot, _dynamics_single, qa)
    return Dynamics(**out)
