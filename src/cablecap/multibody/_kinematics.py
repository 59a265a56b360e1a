"""Forward kinematics, batch last: every link's frame, points on links, and each cable's
segments (pulleys included), the joint tree unrolled while tracing."""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.extend import core as jcore

from .. import _soa as s
from .._soa import Mat, Scalar, Vec
from ..joints import JointType
from ..model import Cable, Pulley, Robot

Array = jax.Array


#: A cable segment shorter than this (m) has no defined direction: its pose gets NaN.
ZERO_LENGTH = 1e-12

#: From this many coordinates on, derivatives and the dynamics' products are formed as
#: arrays over the coordinates (one linearization vmapped over the d unit tangents, then
#: einsums) instead of unrolled entry by entry: the unrolled program grows as d^2 x links
#: for M and d^3 x links for N, which XLA took over 15 minutes to compile for a 24-DoF
#: CASPR robot (42 MB of HLO) and most of BioBiped's (9 DoF) first call to trace, while the
#: dense one stays small. Below it the unrolled form wins at run time (one vmapped jvp ran
#: 4x slower than d unrolled ones on the 6-DoF paper robot) and keeps structural zeros.
DENSE_DOF = 8


def is_dense(d: int) -> bool:
    """Whether poses of ``d`` coordinates take the dense form (see :data:`DENSE_DOF`)."""
    return d >= DENSE_DOF


# ---------------------------------------------------------------------------------------------
# Forward kinematics, batch-last: every coordinate q_j is an array over the batch, every
# transform a nested list of such arrays (see cablecap._soa), the tree unrolled while tracing.
# ---------------------------------------------------------------------------------------------


@jax.custom_jvp
def sincos(x: Array) -> tuple[Array, Array]:
    """``(sin x, cos x)``, materialized: XLA's CPU fusion recomputes a sine inside every
    consumer of it (one 6-DoF inverse dynamics held 73 sines of 3 angles, at 3-4 times an
    add's cost each), so they are computed once and read, and so are the derivatives'."""
    out: tuple[Array, Array] = jax.lax.optimization_barrier((jnp.sin(x), jnp.cos(x)))
    return out


@sincos.defjvp
def _sincos_jvp(
    primals: tuple[Array], tangents: tuple[Array]
) -> tuple[tuple[Array, Array], tuple[Array, Array]]:
    (x,), (t,) = primals, tangents
    sin, cos = sincos(x)
    return (sin, cos), (cos * t, -sin * t)


def joint_transform(jt: JointType, qj: Sequence[Scalar]) -> tuple[Mat, Vec]:
    """``jt.transform(qj)`` with its sines and cosines through :func:`sincos`: the joint's
    transform traced to a jaxpr and replayed, every ``sin``/``cos`` of one argument read
    from one materialized pair (the transform's trace-time constants kept as they are)."""
    args = [jnp.asarray(x) for x in qj]
    # The coordinates' constants and types decide the jaxpr: traced once per kind, not
    # once per call (the nested derivatives of the spatial kappa call it 156 times).
    kinds = tuple(
        x if isinstance(x, float) else jax.typeof(a) for x, a in zip(qj, args, strict=True)
    )
    constants, tree, live, closed = _transform_jaxpr(jt, kinds)
    leaves: list[object] = list(constants)
    if not live:
        done: tuple[Mat, Vec] = jax.tree.unflatten(tree, leaves)
        return done
    env: dict[object, object] = dict(zip(closed.jaxpr.constvars, closed.consts, strict=True))
    env.update(zip(closed.jaxpr.invars, args, strict=True))
    pairs: dict[object, tuple[Array, Array]] = {}

    def read(v: object) -> object:
        return v.val if isinstance(v, jcore.Literal) else env[v]

    for eqn in closed.jaxpr.eqns:
        name = eqn.primitive.name
        if name in ("sin", "cos"):
            arg = eqn.invars[0]
            if arg not in pairs:
                pairs[arg] = sincos(read(arg))
            env[eqn.outvars[0]] = pairs[arg][0 if name == "sin" else 1]
            continue
        # A transform is elementwise arithmetic on its coordinates: primitives without
        # sub-jaxprs, whose equation parameters are their bind parameters.
        got = eqn.primitive.bind(*[read(v) for v in eqn.invars], **eqn.params)
        outs = got if eqn.primitive.multiple_results else [got]
        env.update(zip(eqn.outvars, outs, strict=True))
    for i, v in zip(live, closed.jaxpr.outvars, strict=True):
        leaves[i] = read(v)
    out: tuple[Mat, Vec] = jax.tree.unflatten(tree, leaves)
    return out


@functools.lru_cache(maxsize=256)
def _transform_jaxpr(
    jt: JointType, kinds: tuple[Any, ...]
) -> tuple[tuple[float | None, ...], Any, tuple[int, ...], Any]:
    """For :func:`joint_transform`, coordinates of ``kinds`` (a float constant, or an
    array's type): the transform's leaves (the constants; None where an array), its tree,
    which leaves are arrays and the closed jaxpr that computes those from the coordinates
    (constants among them as inputs)."""
    # Which entries fold to constants depends on the constant coordinates only.
    probe = [k if isinstance(k, float) else jnp.zeros(k.shape, k.dtype) for k in kinds]
    leaves, tree = jax.tree.flatten(jt.transform(probe))
    live = tuple(i for i, x in enumerate(leaves) if not isinstance(x, float))

    def arrays(*x: Array) -> list[Array]:
        got = jax.tree.leaves(jt.transform(list(x)))
        return [jnp.asarray(got[i]) for i in live]

    specs = [
        jnp.asarray(k)
        if isinstance(k, float)
        else jax.ShapeDtypeStruct(k.shape, k.dtype, weak_type=k.weak_type)
        for k in kinds
    ]
    closed = jax.make_jaxpr(arrays)(*specs)
    return tuple(x if isinstance(x, float) else None for x in leaves), tree, live, closed


def frames(robot: Robot, qs: Sequence[Scalar]) -> tuple[list[Mat], list[Vec]]:
    """World rotation (3 x 3) and origin (3) of every link's joint frame, base first."""
    rots: list[Mat] = [s.identity(3)]
    origins: list[Vec] = [[0.0, 0.0, 0.0]]
    k0 = 0
    for lk in robot.links:
        jt = lk.joint_type
        # Materialized once: otherwise XLA recomputes the sines and cosines inside every
        # consumer's fusion (every point and every derivative of the link).
        r_j, p_j = s.barrier(joint_transform(jt, qs[k0 : k0 + jt.dof]))
        k0 += jt.dof
        r_p, o_p = rots[lk.parent], origins[lk.parent]
        offset = [s.add(s.const(x), p) for x, p in zip(lk.location, p_j, strict=True)]
        origin = [s.add(o, r) for o, r in zip(o_p, s.apply(r_p, offset), strict=True)]
        origin, rot = s.barrier((origin, s.matmul(r_p, r_j)))
        origins.append(origin)
        rots.append(rot)
    return rots, origins


def point(rot: Mat, origin: Vec, local: Sequence[object]) -> Vec:
    """World position of a point fixed in a frame."""
    moved = s.apply(rot, [s.const(x) for x in local])
    return [s.add(o, m) for o, m in zip(origin, moved, strict=True)]


def bodies(robot: Robot, qs: Sequence[Scalar]) -> list[Scalar]:
    """Per link, its centre of mass (3 entries) then its rotation (9, row-major), flat."""
    rots, origins = frames(robot, qs)
    out: list[Scalar] = []
    for k, lk in enumerate(robot.links, 1):
        out += point(rots[k], origins[k], lk.com)
        out += [e for row in rots[k] for e in row]
    return out


def pulley_length(pulley: Pulley, b: Vec) -> Scalar:
    """Length of a cable from a swivelling base pulley's entry point to the point ``b``:
    the arc it wraps plus the straight run from the tangent point to ``b``; 0 (so the pose
    gets NaN, as for a zero-length segment) where the geometry is undefined: ``b`` on the
    swivel axis (no pulley plane) or on or inside the pulley circle (no tangent).

    In the pulley's plane, with the centre C at the origin, u the unit vector from the axis
    towards ``b`` and a the axis, the entry point is (-r, 0) and ``b`` is (x, y) =
    (rho - r, (b - entry) . a), rho the distance of ``b`` from the axis. The tangent run is
    t = sqrt(x^2 + y^2 - r^2); the cable, moving along a at the entry point, wraps the angle
    pi - atan2(y, x) - atan2(t, r) (the direction of ``b`` seen from C, less the angle
    between C->b and C->tangent point, acos(r / |C b|)). Every branch is smooth where the
    geometry is defined: atan2's cut (x < 0, y = 0) lies inside the circle."""
    norm = float(np.linalg.norm(pulley.axis))
    axis = [float(v) / norm for v in pulley.axis]
    r = s.const(pulley.radius)
    d = [s.sub(bi, float(fi)) for bi, fi in zip(b, pulley.location, strict=True)]
    along = s.dot(d, axis)
    perp = [s.sub(di, s.mul(along, ai)) for di, ai in zip(d, axis, strict=True)]
    rho2 = jnp.asarray(s.dot(perp, perp))
    x = jnp.sqrt(jnp.where(rho2 > ZERO_LENGTH**2, rho2, 1.0)) - r
    y = jnp.asarray(along)
    t2 = x * x + y * y - r * r
    ok = (rho2 > ZERO_LENGTH**2) & (t2 > ZERO_LENGTH**2)
    t = jnp.sqrt(jnp.where(ok, t2, 1.0))
    wrap = jnp.pi - jnp.arctan2(jnp.where(ok, y, 1.0), jnp.where(ok, x, 1.0)) - jnp.arctan2(t, r)
    # The double where keeps the gradient finite where the pose is NaN'd anyway.
    return jnp.where(ok, r * wrap + t, 0.0)


def cable_segments(robot: Robot, qs: Sequence[Scalar]) -> list[Scalar]:
    """Length of every cable segment, cables in order; a cable with a pulley starts with
    the pulley's segment (:func:`pulley_length`)."""
    pulleys = [c.pulley for c in robot.cables]
    return path_segments(robot, qs, robot.attachment_points(), pulleys)


def path_segments(
    robot: Robot,
    qs: Sequence[Scalar],
    paths: Sequence[Sequence[tuple[int, Sequence[float]]]],
    pulleys: Sequence[Pulley | None],
) -> list[Scalar]:
    """Length of every segment of the paths (each a list of ``(link, local point)``), in
    order; a path with a pulley starts with the pulley's segment."""
    rots, origins = frames(robot, qs)
    lengths: list[Scalar] = []
    for path, pulley in zip(paths, pulleys, strict=True):
        pts = [point(rots[k], origins[k], loc) for k, loc in path]
        if pulley is not None:
            lengths.append(pulley_length(pulley, pts[0]))
        for a, b in zip(pts, pts[1:], strict=False):
            diff = [s.sub(y, x) for x, y in zip(a, b, strict=True)]
            sq = jnp.asarray(s.dot(diff, diff))
            # sqrt of a sum of squares with a safe gradient at 0: the pose is NaN'd later.
            lengths.append(jnp.sqrt(jnp.where(sq > 0, sq, 1.0)) * (sq > 0))
    return lengths


def n_segments(cable: Cable) -> int:
    return len(cable.attachments) - 1 + (cable.pulley is not None)
