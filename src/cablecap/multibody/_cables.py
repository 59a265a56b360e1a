"""Cable lengths, the cable Jacobian L = d(lengths)/dq and the cables' force bounds at a
batch of poses."""

from __future__ import annotations

import functools
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from numpy.typing import ArrayLike

from .. import _soa as s
from .._batch import batched, check_q
from .._jax import float64
from .._soa import Mat, Scalar
from ..model import Robot
from ._kinematics import ZERO_LENGTH, cable_segments, is_dense, n_segments
from ._partials import coordinate_partials, fold_key, linearized_entries

Array = jax.Array


def cable_jacobian(robot: Robot, qs: Sequence[Array]) -> tuple[list[Scalar], Mat]:
    """Cable lengths (m) and L = d(lengths)/dq (m x d), each cable the sum of its segments;
    rows of cables with a zero-length segment are NaN (no defined direction), so the pose is
    flagged instead of silently wrong. One kinematics pass gives the segments, their
    derivatives and the zero-length test. From :data:`DENSE_DOF` coordinates on, views of
    :func:`cable_jacobian_array`."""
    if is_dense(len(qs)):
        lengths_a, jac_a = cable_jacobian_array(robot, qs)
        return list(lengths_a), [list(row) for row in jac_a]
    segments, partials = coordinate_partials(
        lambda x: cable_segments(robot, x), qs, ("segments", fold_key(robot))
    )
    lengths: list[Scalar] = []
    rows: Mat = []
    start = 0
    for cable in robot.cables:
        own = range(start, start + n_segments(cable))
        start = own.stop
        short = functools.reduce(jnp.logical_or, [segments[k] < ZERO_LENGTH for k in own])
        lengths.append(s.total([segments[k] for k in own]))
        rows.append(
            [
                jnp.where(short, jnp.nan, s.as_array(s.total([p[k] for k in own]), qs[0]))
                for p in partials
            ]
        )
    return lengths, rows


def cable_jacobian_array(robot: Robot, qs: Sequence[Array]) -> tuple[Array, Array]:
    """:func:`cable_jacobian` as arrays, lengths ``(m, B)`` and L ``(m, d, B)``: in the dense
    form (:data:`DENSE_DOF`), the segments' Jacobian summed per cable by one einsum."""
    like = qs[0]
    if not robot.cables:  # a robot of joint actuators only (a CASPR set without cables)
        return s.stack([], like), jnp.zeros((0, len(qs), *like.shape), like.dtype)
    if not is_dense(len(qs)):
        lengths, rows = cable_jacobian(robot, qs)
        return s.stack(lengths, like), s.stack_mat(rows, like)
    segments, jac = linearized_entries(lambda x: cable_segments(robot, x), qs)
    counts = [n_segments(c) for c in robot.cables]
    owner = np.zeros((len(counts), sum(counts)))  # owner[c, k]: segment k belongs to cable c
    for c, start in enumerate(np.cumsum([0, *counts[:-1]])):
        owner[c, start : start + counts[c]] = 1.0
    short = jnp.einsum("cs,s...->c...", owner, (segments < ZERO_LENGTH).astype(like.dtype)) > 0
    summed = jnp.einsum("cs,s...->c...", owner, segments)
    per_cable = jnp.einsum("cs,js...->cj...", owner, jac)
    return summed, jnp.where(short[:, None], jnp.nan, per_cable)


def lengths_last(robot: Robot, q: Array) -> Array:
    """Cable lengths ``(m, B)`` at poses ``q (d, B)``: the segments summed per cable."""
    qs = list(q)
    segments = cable_segments(robot, qs)
    out: list[Scalar] = []
    start = 0
    for cable in robot.cables:
        own = segments[start : start + n_segments(cable)]
        start += len(own)
        out.append(s.total(own))
    return s.stack(out, qs[0])


@float64
def cable_lengths(robot: Robot, q: ArrayLike) -> np.ndarray:
    """Cable lengths ``(..., m)`` of ``robot`` at poses ``q (..., d)`` (its coordinates, m
    and rad): the inverse kinematics alone, no derivatives.

    Per cable the sum of its segments' lengths (m), the straight runs between attachment
    points and, for a cable with a base pulley, the arc it wraps plus the tangent run
    (:attr:`Dynamics.lengths`, without the Jacobian). A pulley whose geometry is undefined
    at a pose (the next attachment on its swivel axis or inside its circle) counts 0 for
    its segment there, as in :attr:`Dynamics.lengths`.
    """
    qa = check_q(robot, q)
    lengths: np.ndarray = batched(robot, lengths_last, qa)
    return lengths


def force_bounds(robot: Robot, qs: Sequence[Array]) -> tuple[list[Array], list[Array]]:
    """Cable force bounds ``(f_min, f_max)``, m entries each, at the poses ``qs``: the
    cables' constants, or the robot's pose-dependent ``force_bounds`` function (written for
    one pose ``q (d,)``, mapped over the batch here)."""
    like = qs[0]
    if robot.force_bounds is None:
        return (
            [s.as_array(s.const(c.f_min), like) for c in robot.cables],
            [s.as_array(s.const(c.f_max), like) for c in robot.cables],
        )
    fn = robot.force_bounds
    q = jnp.stack(list(qs), axis=-1).reshape(-1, len(qs))

    def one(x: Array) -> tuple[Array, Array]:
        lo, hi = fn(x)
        m = robot.n_cables
        return (
            jnp.broadcast_to(jnp.asarray(lo, like.dtype), (m,)),
            jnp.broadcast_to(jnp.asarray(hi, like.dtype), (m,)),
        )

    lo, hi = jax.vmap(one)(q)
    return (
        [lo[:, c].reshape(like.shape) for c in range(robot.n_cables)],
        [hi[:, c].reshape(like.shape) for c in range(robot.n_cables)],
    )
