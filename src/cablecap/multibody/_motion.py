"""Every link's frame with its first derivatives in one pass, and the cable rows (lengths
and L) read from them."""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .. import _soa as s
from .._soa import Mat, Scalar, Vec
from ..model import Pulley, Robot
from ._cables import cable_jacobian
from ._kinematics import ZERO_LENGTH, frames, is_dense, pulley_length
from ._partials import coordinate_partials, fold_key

Array = jax.Array


def frames_flat(robot: Robot, qs: Sequence[Scalar]) -> list[Scalar]:
    """Per link (base excluded), its joint frame's origin (3 entries) then its rotation
    (9, row-major), flat."""
    rots, origins = frames(robot, qs)
    out: list[Scalar] = []
    for rot, origin in zip(rots[1:], origins[1:], strict=True):
        out += origin
        out += [e for row in rot for e in row]
    return out


def unflat(entries: Sequence[Scalar], k: int) -> tuple[Vec, Mat]:
    """Link k's (from 1) origin and rotation out of :func:`frames_flat`'s list."""
    base = 12 * (k - 1)
    origin = list(entries[base : base + 3])
    return origin, [list(entries[base + 3 + 3 * a : base + 6 + 3 * a]) for a in range(3)]


def vee_product(a: Mat, b: Mat) -> Vec:
    """``vee(a b^T)``, the entries (2, 1), (0, 2), (1, 0) of ``a b^T``: the world angular
    velocity of a frame R when ``a = dR`` and ``b = R`` (``dR R^T`` is skew)."""
    return [s.dot(a[2], b[1]), s.dot(a[0], b[2]), s.dot(a[1], b[0])]


def cross(a: Sequence[Scalar], b: Sequence[Scalar]) -> Vec:
    """``a x b`` (3 entries each)."""
    return [
        s.sub(s.mul(a[1], b[2]), s.mul(a[2], b[1])),
        s.sub(s.mul(a[2], b[0]), s.mul(a[0], b[2])),
        s.sub(s.mul(a[0], b[1]), s.mul(a[1], b[0])),
    ]


class FrameMotion(NamedTuple):
    """Every link's frame at a batch of poses with its first derivatives, entries over the
    batch (lists indexed by link, the base first; index 0 is the fixed base frame).

    Attributes
    ----------
    rots : per link, its world rotation R_k (3 x 3).
    origins : per link, its joint frame's origin o_k (3).
    axes : per link, per coordinate j, the world angular velocity of the frame per unit
        qdot_j, ``w_kj = vee(dR_k/dq_j R_k^T)`` (3 entries; constants 0.0 where q_j does
        not move the link).
    shifts : per link, per coordinate j, the origin's velocity per unit qdot_j,
        ``do_k/dq_j`` (3).

    A point fixed in link k at world offset ``r = R_k b`` from the origin moves by
    ``dp/dq_j = do_k/dq_j + w_kj x r``: one pass of forward-mode derivatives of the frames
    serves every cable attachment and centre of mass (no derivative per point).
    """

    rots: list[Mat]
    origins: list[Vec]
    axes: list[list[Vec]]
    shifts: list[list[Vec]]


def frame_motion(robot: Robot, qs: Sequence[Array]) -> FrameMotion:
    """The links' frames and their first derivatives at poses ``qs`` (d entries over the
    batch): :class:`FrameMotion`."""
    d = len(qs)
    values, partials = coordinate_partials(
        lambda x: frames_flat(robot, x), qs, ("frames", fold_key(robot))
    )
    rots: list[Mat] = [s.identity(3)]
    origins: list[Vec] = [[0.0, 0.0, 0.0]]
    axes: list[list[Vec]] = [[[0.0, 0.0, 0.0]] * d]
    shifts: list[list[Vec]] = [[[0.0, 0.0, 0.0]] * d]
    for k in range(1, len(robot.links) + 1):
        origin, rot = unflat(values, k)
        rots.append(rot)
        origins.append(origin)
        moved = [unflat(p, k) for p in partials]
        axes.append([vee_product(drot, rot) for _, drot in moved])
        shifts.append([dorigin for dorigin, _ in moved])
    # Materialized, as every cable and link reads them (see _soa.barrier); not the shifts,
    # which for a translation are the derivative's exact 1.0, folded by XLA where visible.
    rots, origins, axes = s.barrier((rots, origins, axes))
    return FrameMotion(rots, origins, axes, shifts)


def point_partials(motion: FrameMotion, link: int, offset: Sequence[Scalar]) -> list[Vec]:
    """``dp/dq_j`` (3 entries, per coordinate j) of the point at world offset ``offset``
    from link ``link``'s origin."""
    return [
        [s.add(t, c) for t, c in zip(shift, cross(axis, offset), strict=True)]
        for axis, shift in zip(motion.axes[link], motion.shifts[link], strict=True)
    ]


def pulley_partials(
    pulley: Pulley, motion: FrameMotion, link: int, offset: Vec, point: Vec, like: Array
) -> tuple[Array, Vec]:
    """A base pulley's segment (:func:`pulley_length`) to ``point``, fixed in link
    ``link`` at world offset ``offset``: its length and its partials (d entries), the
    length's gradient in the point (three forward-mode passes) times the point's."""

    def length(*p: Array) -> Array:
        return jnp.asarray(pulley_length(pulley, list(p)))

    at = tuple(s.as_array(x, like) for x in point)
    units = [
        tuple(jnp.ones_like(like) if a == b else jnp.zeros_like(like) for b in range(3))
        for a in range(3)
    ]
    grad = [jax.jvp(length, at, e)[1] for e in units]
    d = len(motion.axes[0])
    if link == 0:
        return length(*at), [0.0] * d
    return length(*at), [s.dot(grad, dp) for dp in point_partials(motion, link, offset)]


def cable_rows(
    robot: Robot, qs: Sequence[Array], motion: FrameMotion | None = None
) -> tuple[list[Scalar], Mat]:
    """:func:`cable_jacobian`'s lengths (m) and L (m x d, NaN rows where a segment has no
    direction) from the frames' derivatives (:func:`frame_motion`, or ``motion`` if given)
    instead of a derivative pass per cable segment. A straight segment from ``p_a`` to
    ``p_b``, unit direction u, changes length by ``dl/dq_j = u . (dp_b/dq_j - dp_a/dq_j)``
    with ``dp/dq_j = do/dq_j + w_j x r``, so ``dl/dq_j = u . do_b/dq_j + w_bj . (r_b x u)``
    less the same for the end a: a cross product per end and two 3-term dots per coordinate
    that moves it. A base pulley's segment: :func:`pulley_partials`. For the dense form
    (:data:`DENSE_DOF`) this is :func:`cable_jacobian`."""
    if is_dense(len(qs)):
        return cable_jacobian(robot, qs)
    like = qs[0]
    d = len(qs)
    motion = frame_motion(robot, qs) if motion is None else motion
    lengths: list[Scalar] = []
    rows: Mat = []
    for cable, path in zip(robot.cables, robot.attachment_points(), strict=True):
        offsets = [s.apply(motion.rots[k], [s.const(x) for x in loc]) for k, loc in path]
        points = [
            [s.add(o, r) for o, r in zip(motion.origins[k], off, strict=True)]
            for (k, _), off in zip(path, offsets, strict=True)
        ]
        row: Vec = [0.0] * d
        parts: list[Scalar] = []
        if cable.pulley is not None:
            part, row = pulley_partials(
                cable.pulley, motion, path[0][0], offsets[0], points[0], like
            )
            parts.append(part)
        for i in range(len(path) - 1):
            diff = [s.sub(y, x) for x, y in zip(points[i], points[i + 1], strict=True)]
            sq = jnp.asarray(s.dot(diff, diff))
            # sqrt of a sum of squares with a safe gradient at 0: the pose is NaN'd below.
            length = jnp.sqrt(jnp.where(sq > 0, sq, 1.0)) * (sq > 0)
            parts.append(length)
            u = [s.mul(x, 1.0 / jnp.where(sq > 0, length, 1.0)) for x in diff]
            ends = [(path[e][0], sign, offsets[e]) for e, sign in ((i + 1, 1.0), (i, -1.0))]
            ends = [(k, sign, off) for k, sign, off in ends if k]
            arms = [cross(off, u) for _, _, off in ends]
            # Materialized: every coordinate's entry reads them (see _soa.barrier).
            u, arms = s.barrier((u, arms))
            for (k, sign, _), arm in zip(ends, arms, strict=True):
                for j in range(d):
                    term = s.add(s.dot(motion.shifts[k][j], u), s.dot(motion.axes[k][j], arm))
                    row[j] = s.add(row[j], s.mul(sign, term))
        short = functools.reduce(jnp.logical_or, [p < ZERO_LENGTH for p in parts])
        lengths.append(s.total(parts))
        rows.append([jnp.where(short, jnp.nan, s.as_array(x, like)) for x in row])
    return lengths, rows
