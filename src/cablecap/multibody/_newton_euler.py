"""Inverse dynamics by projected Newton-Euler: ``M(q) qdd + C(q, qdot) + G(q)`` from the
frames' motion, without forming M or the Christoffel symbols."""

from __future__ import annotations

from collections.abc import Sequence

import jax

from .. import _soa as s
from .._soa import Mat, Vec
from ..model import Robot
from ._mass import spring_wrench
from ._motion import FrameMotion, cross, frame_motion, frames_flat, unflat, vee_product

Array = jax.Array


def inverse_dynamics(
    robot: Robot,
    qs: Sequence[Array],
    qds: Sequence[Array],
    qdds: Sequence[Array],
    motion: FrameMotion | None = None,
) -> Vec:
    """``M(q) qdd + C(q, qdot) + G(q)`` (d entries over the batch) at poses ``qs`` moving
    with speeds ``qds`` and accelerations ``qdds`` (d entries each), without forming M or
    the Christoffel symbols N; ``motion``: the frames' derivatives at ``qs``
    (:func:`frame_motion`) when the caller has them.

    Projected Newton-Euler (Kane's equations), in the world frame. Link k's frame turns
    with the axes w_kj and its origin moves with do_k/dq_j (:class:`FrameMotion`); a
    forward-mode derivative of the frames along qdot, and one of that along qdot again,
    give Rdot, and the accelerations at qdd = 0, Rddot_0 and oddot_0. The angular velocity
    is ``omega = vee(Rdot R^T)``, the angular acceleration
    ``alpha = vee(Rddot_0 R^T + Rdot Rdot^T) + sum_j w_kj qdd_j`` (the skew
    ``d/dt (Rdot R^T)``), and the centre of mass, at world offset ``r = R c_k`` from the
    origin, accelerates by ``a = oddot_0 + Rddot_0 c_k + sum_j do_k/dq_j qdd_j
    + (sum_j w_kj qdd_j) x r``. The link's force ``F = m_k (a - g)`` and moment about its
    centre of mass ``T = I alpha + omega x I omega`` (``I = R I_k R^T``, applied in the
    body frame) then contribute ``do_k/dq_j . F + w_kj . (r x F + T)`` to coordinate j:
    the Lagrangian's eq. (1) term for term, the springs' share of G added as in
    :func:`mass_and_gravity`. Costs a few first and second derivatives of the frames, not
    the d^2 entries of M and d^3 of N."""
    like = qs[0]
    d = len(qs)
    motion = frame_motion(robot, qs) if motion is None else motion

    def flat(*xs: Array) -> list[Array]:
        return [s.as_array(v, like) for v in frames_flat(robot, xs)]

    def rate(*xs: Array) -> list[Array]:
        return jax.jvp(flat, tuple(xs), tuple(qds))[1]

    rates, bias = s.barrier(jax.jvp(rate, tuple(qs), tuple(qds)))
    out: Vec = [0.0] * d
    gravity = [s.const(g) for g in robot.gravity]
    for k, lk in enumerate(robot.links, 1):
        rot, axes, shifts = motion.rots[k], motion.axes[k], motion.shifts[k]
        rot_t = s.transpose(rot)
        oddot, rddot = unflat(bias, k)
        _, rdot = unflat(rates, k)
        omega = vee_product(rdot, rot)
        turn = [
            s.total([s.mul(w[a], x) for w, x in zip(axes, qdds, strict=True)]) for a in range(3)
        ]
        alpha = [
            s.add(s.add(x, y), t)
            for x, y, t in zip(vee_product(rddot, rot), vee_product(rdot, rdot), turn, strict=True)
        ]
        com = [s.const(x) for x in lk.com]
        r = s.apply(rot, com)
        accel = [
            s.add(
                s.add(o, s.dot(rddot[a], com)),
                s.total([s.mul(t[a], x) for t, x in zip(shifts, qdds, strict=True)]),
            )
            for a, o in enumerate(oddot)
        ]
        accel = [s.add(x, y) for x, y in zip(accel, cross(turn, r), strict=True)]
        inertia: Mat = [[s.const(x) for x in row] for row in lk.inertia]
        omega_b = s.apply(rot_t, omega)
        spun = s.apply(inertia, omega_b)
        torque_b = [
            s.add(x, y)
            for x, y in zip(
                s.apply(inertia, s.apply(rot_t, alpha)), cross(omega_b, spun), strict=True
            )
        ]
        force = [s.mul(s.const(lk.mass), s.sub(accel[a], gravity[a])) for a in range(3)]
        moment = [s.add(x, y) for x, y in zip(cross(r, force), s.apply(rot, torque_b), strict=True)]
        # Materialized: every coordinate's term reads them (see _soa.barrier).
        force, moment = s.barrier((force, moment))
        for j in range(d):
            term = s.add(s.dot(shifts[j], force), s.dot(axes[j], moment))
            out[j] = s.add(out[j], term)
    if robot.springs:
        out = [s.add(o, w) for o, w in zip(out, spring_wrench(robot, qs), strict=True)]
    return out
