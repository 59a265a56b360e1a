"""What a robot *does* at a batch of poses: M(q), G(q), Christoffel N(q), cable Jacobian L(q).

Everything comes from forward kinematics by automatic differentiation, so no robot needs
hand-derived formulas. The convention is the paper's eq. (1):

    M(q) qdd + C(q, qdot) + G(q) + w_ext = -L(q)^T f,    C_i = qdot^T N_i(q) qdot,

with ``L = d(cable lengths)/dq``: a cable pulling with tension f does work ``-f dl``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.extend import core as jcore
from numpy.typing import ArrayLike

from . import _soa as s
from ._batch import batched, check_q
from ._jax import float64
from ._soa import Mat, Scalar, Vec
from .joints import JointType
from .model import Cable, Pulley, Robot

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
def _sincos(x: Array) -> tuple[Array, Array]:
    """``(sin x, cos x)``, materialized: XLA's CPU fusion recomputes a sine inside every
    consumer of it (one 6-DoF inverse dynamics held 73 sines of 3 angles, at 3-4 times an
    add's cost each), so they are computed once and read, and so are the derivatives'."""
    out: tuple[Array, Array] = jax.lax.optimization_barrier((jnp.sin(x), jnp.cos(x)))
    return out


@_sincos.defjvp
def _sincos_jvp(
    primals: tuple[Array], tangents: tuple[Array]
) -> tuple[tuple[Array, Array], tuple[Array, Array]]:
    (x,), (t,) = primals, tangents
    sin, cos = _sincos(x)
    return (sin, cos), (cos * t, -sin * t)


def _joint_transform(jt: JointType, qj: Sequence[Scalar]) -> tuple[Mat, Vec]:
    """``jt.transform(qj)`` with its sines and cosines through :func:`_sincos`: the joint's
    transform traced to a jaxpr and replayed, every ``sin``/``cos`` of one argument read
    from one materialized pair (the transform's trace-time constants kept as they are)."""
    rot, p = jt.transform(qj)
    leaves, tree = jax.tree.flatten((rot, p))
    live = [i for i, x in enumerate(leaves) if not isinstance(x, float)]
    if not live:
        return rot, p

    def arrays(*x: Array) -> list[Array]:
        got = jax.tree.leaves(jt.transform(list(x)))
        return [jnp.asarray(got[i]) for i in live]

    args = [jnp.asarray(x) for x in qj]
    closed = jax.make_jaxpr(arrays)(*args)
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
                pairs[arg] = _sincos(read(arg))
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


def frames(robot: Robot, qs: Sequence[Scalar]) -> tuple[list[Mat], list[Vec]]:
    """World rotation (3 x 3) and origin (3) of every link's joint frame, base first."""
    rots: list[Mat] = [s.identity(3)]
    origins: list[Vec] = [[0.0, 0.0, 0.0]]
    k0 = 0
    for lk in robot.links:
        jt = lk.joint_type
        # Materialized once: otherwise XLA recomputes the sines and cosines inside every
        # consumer's fusion (every point and every derivative of the link).
        r_j, p_j = s.barrier(_joint_transform(jt, qs[k0 : k0 + jt.dof]))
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


def _bodies(robot: Robot, qs: Sequence[Scalar]) -> list[Scalar]:
    """Per link, its centre of mass (3 entries) then its rotation (9, row-major), flat."""
    rots, origins = frames(robot, qs)
    out: list[Scalar] = []
    for k, lk in enumerate(robot.links, 1):
        out += point(rots[k], origins[k], lk.com)
        out += [e for row in rots[k] for e in row]
    return out


def _pulley_length(pulley: Pulley, b: Vec) -> Scalar:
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


def _segments(robot: Robot, qs: Sequence[Scalar]) -> list[Scalar]:
    """Length of every cable segment, cables in order; a cable with a pulley starts with
    the pulley's segment (:func:`_pulley_length`)."""
    pulleys = [c.pulley for c in robot.cables]
    return _path_segments(robot, qs, robot.attachment_points(), pulleys)


def _path_segments(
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
            lengths.append(_pulley_length(pulley, pts[0]))
        for a, b in zip(pts, pts[1:], strict=False):
            diff = [s.sub(y, x) for x, y in zip(a, b, strict=True)]
            sq = jnp.asarray(s.dot(diff, diff))
            # sqrt of a sum of squares with a safe gradient at 0: the pose is NaN'd later.
            lengths.append(jnp.sqrt(jnp.where(sq > 0, sq, 1.0)) * (sq > 0))
    return lengths


def _n_segments(cable: Cable) -> int:
    return len(cable.attachments) - 1 + (cable.pulley is not None)


# ---------------------------------------------------------------------------------------------
# Forward-mode derivatives: one jvp per coordinate, structural zeros kept as constants
# ---------------------------------------------------------------------------------------------


def _dependencies(f: Callable[..., list[Array]], like: Array, n: int) -> list[set[int]]:
    """For each output of ``f(x_0, ..., x_{n-1})``, the inputs along which its derivative is
    not identically zero: read off the jaxpr of its d tangent maps, where JAX's symbolic zero
    tangents (an output that no path from x_j reaches with a nonzero derivative, e.g. a mass
    matrix entry along a translation) come out as broadcast literal zeros. Exact for what
    JAX knows symbolically, never wrong: a derivative that only cancels numerically (R^T R)
    is kept."""
    spec = jax.ShapeDtypeStruct(like.shape, like.dtype)

    def tangents(*xs: Array) -> list[list[Array]]:
        out = []
        for j in range(n):

            def along(x: Array, j: int = j) -> list[Array]:
                return f(*xs[:j], x, *xs[j + 1 :])

            out.append(jax.jvp(along, (xs[j],), (jnp.ones_like(xs[j]),))[1])
        return out

    jaxpr = jax.make_jaxpr(tangents)(*[spec] * n).jaxpr
    producer = {v: eqn for eqn in jaxpr.eqns for v in eqn.outvars}

    def zero(v: object) -> bool:
        if isinstance(v, jcore.Literal):
            return bool(np.all(np.asarray(v.val) == 0))
        eqn = producer.get(v)  # type: ignore[call-overload]
        if eqn is None or eqn.primitive.name not in _PASS_ZERO:
            return False
        return zero(eqn.invars[0])

    outs = jaxpr.outvars
    k = len(outs) // n if n else 0
    return [{j for j in range(n) if not zero(outs[j * k + i])} for i in range(k)]


#: Primitives that carry a zero through unchanged (how JAX instantiates a symbolic zero).
_PASS_ZERO = frozenset({"broadcast_in_dim", "convert_element_type", "reshape", "copy"})


def _linearized(g: Callable[[Array], Array], q: Array) -> tuple[Array, Array]:
    """``g(q)`` for ``q (d, B)`` (any shape ``(..., B)``) and its Jacobian ``(d, ..., B)``:
    ``g`` traced once, its tangent map vmapped over the d unit tangents (the dense form)."""
    values, tangent = jax.linearize(g, q)
    eye = jnp.broadcast_to(jnp.eye(q.shape[0], dtype=q.dtype)[:, :, None], (q.shape[0], *q.shape))
    return values, jax.vmap(tangent)(eye)


def _linearized_entries(
    f: Callable[[list[Array]], Sequence[Scalar]], qs: Sequence[Array]
) -> tuple[Array, Array]:
    """:func:`_linearized` of a function of the coordinates' list that returns a list of
    entries (constants among them): values ``(n, B)`` and Jacobian ``(d, n, B)``."""
    like = qs[0]
    return _linearized(
        lambda x: jnp.stack([s.as_array(v, like) for v in f(list(x))]), s.stack(qs, like)
    )


def _partials(
    f: Callable[[Sequence[Array]], list[Scalar]], qs: Sequence[Array]
) -> tuple[list[Scalar], list[list[Scalar]]]:
    """``f(qs)`` and its partial derivatives ``[df/dq_0, ..., df/dq_{d-1}]`` by ``jax.jvp``,
    one coordinate at a time; outputs that do not depend on q_j get the constant 0.0, so
    sparsity (a link that q_j does not move) costs nothing downstream. (One jvp vmapped over
    all tangents makes a d times smaller program but ran 4x slower: measured, kept for the
    dense form only, :data:`DENSE_DOF`.)"""
    like = qs[0]
    if is_dense(len(qs)):
        stacked, jac = _linearized_entries(f, qs)
        return list(stacked), [list(row) for row in jac]

    def arrays(*xs: Array) -> list[Array]:
        return [s.as_array(v, like) for v in f(xs)]

    deps = _dependencies(arrays, like, len(qs))
    values = f(qs)
    partials: list[list[Scalar]] = []
    for j in range(len(qs)):
        if not any(j in dep for dep in deps):
            partials.append([0.0] * len(values))
            continue

        def along(x: Array, j: int = j) -> list[Array]:
            return arrays(*qs[:j], x, *qs[j + 1 :])

        _, tangent = jax.jvp(along, (qs[j],), (jnp.ones_like(qs[j]),))
        row: list[Scalar] = [t if j in dep else 0.0 for t, dep in zip(tangent, deps, strict=True)]
        partials.append(row)
    return values, partials


def mass_and_gravity(robot: Robot, qs: Sequence[Array]) -> tuple[Mat, Vec]:
    """M(q) (d x d) and G(q) (d): kinetic energy of each link's centre-of-mass translation
    plus its rotation with the body-frame angular velocity; G = dV/dq with the potential
    V = -sum_k m_k g . c_k(q), plus the passive springs' k (l - l0)^2 / 2. Entries over the
    batch; from :data:`DENSE_DOF` coordinates on, views of
    :func:`mass_and_gravity_array`'s arrays."""
    if is_dense(len(qs)):
        mass, grav = mass_and_gravity_array(robot, qs)
        return [list(row) for row in mass], list(grav)
    return _mass_unrolled(robot, qs)


def mass_and_gravity_array(robot: Robot, qs: Sequence[Array]) -> tuple[Array, Array]:
    """M ``(d, d, B)`` and G ``(d, B)`` as :func:`_mass_unrolled` forms them, from the
    bodies' Jacobian ``(d, links, 12, B)`` by einsums over links and axes."""
    d, k = len(qs), len(robot.links)
    like = qs[0]
    values, jac = _linearized_entries(lambda x: _bodies(robot, x), qs)
    batch = values.shape[1:]
    values = values.reshape(k, 12, *batch)
    jac = jac.reshape(d, k, 12, *batch)
    jv = jac[:, :, :3]  # (d, k, 3, B): d com_k / dq_j
    rot = values[:, 3:].reshape(k, 3, 3, *batch)
    drot = jac[:, :, 3:].reshape(d, k, 3, 3, *batch)
    rel = jnp.einsum("kab...,jkac...->jkbc...", rot, drot)  # R^T dR/dq_j
    jw = jnp.stack([rel[:, :, 2, 1], rel[:, :, 0, 2], rel[:, :, 1, 0]], axis=2)  # (d, k, 3, B)
    masses = jnp.stack([jnp.asarray(lk.mass, like.dtype) for lk in robot.links])
    inertia = jnp.stack([jnp.asarray(lk.inertia, like.dtype) for lk in robot.links])
    mass = jnp.einsum("k,ika...,jka...->ij...", masses, jv, jv) + jnp.einsum(
        "kab,ikb...,jka...->ij...", inertia, jw, jw
    )
    # The lower triangle mirrored, as the unrolled form does: exactly symmetric.
    lower = np.tril(np.ones((d, d), bool)).reshape(d, d, *[1] * len(batch))
    mass = jnp.where(lower, mass, jnp.swapaxes(mass, 0, 1))
    gravity = jnp.asarray(robot.gravity, like.dtype)
    grav = -jnp.einsum("k,a,ika...->i...", masses, gravity, jv)
    if robot.springs:
        grav = grav + s.stack(_spring_wrench(robot, qs), like)
    return mass, grav


def _mass_unrolled(robot: Robot, qs: Sequence[Array]) -> tuple[Mat, Vec]:
    """:func:`mass_and_gravity` entry by entry, structural zeros kept as constants."""
    d = robot.dof
    values, partials = _partials(lambda x: _bodies(robot, x), qs)
    m_lower: Mat = [[0.0] * (i + 1) for i in range(d)]
    grav: Vec = [0.0] * d
    for k, lk in enumerate(robot.links):
        rot = [values[12 * k + 3 + 3 * a : 12 * k + 6 + 3 * a] for a in range(3)]
        jv = [p[12 * k : 12 * k + 3] for p in partials]  # jv[j]: d com / dq_j
        jw = []  # jw[j]: body angular velocity per unit qdot_j, vee(R^T dR/dq_j)
        for p in partials:
            drot = [p[12 * k + 3 + 3 * a : 12 * k + 6 + 3 * a] for a in range(3)]
            rel = s.matmul(s.transpose(rot), drot)
            jw.append([rel[2][1], rel[0][2], rel[1][0]])
        inertia: Mat = [[s.const(x) for x in row] for row in lk.inertia]
        for i in range(d):
            spin = s.apply(inertia, jw[i])
            for j in range(i + 1):
                term = s.add(s.mul(s.const(lk.mass), s.dot(jv[i], jv[j])), s.dot(spin, jw[j]))
                m_lower[i][j] = s.add(m_lower[i][j], term)
            weight = s.dot([s.const(g) for g in robot.gravity], jv[i])
            grav[i] = s.sub(grav[i], s.mul(s.const(lk.mass), weight))
    if robot.springs:
        grav = [s.add(g, w) for g, w in zip(grav, _spring_wrench(robot, qs), strict=True)]
    full = [[m_lower[max(i, j)][min(i, j)] for j in range(d)] for i in range(d)]
    return full, grav


def _spring_wrench(robot: Robot, qs: Sequence[Array]) -> Vec:
    """The passive springs' term of G (d): sum over springs of L_s^T k (l_s - l0), the
    gradient of their potential k (l_s - l0)^2 / 2, so it enters eq. (1) beside gravity
    (a spring pulling with tension t acts as a cable would, -L_s^T t, on the right-hand
    side). A spring with a zero-length segment has no direction: its pose gets NaN."""
    paths = robot.spring_points()
    segments, partials = _partials(
        lambda x: _path_segments(robot, x, paths, [None] * len(paths)), qs
    )
    out: Vec = [0.0] * robot.dof
    start = 0
    for spring in robot.springs:
        own = range(start, start + len(spring.attachments) - 1)
        start = own.stop
        short = functools.reduce(jnp.logical_or, [segments[k] < ZERO_LENGTH for k in own])
        length = s.total([segments[k] for k in own])
        tension = s.mul(s.const(spring.stiffness), s.sub(length, s.const(spring.rest_length)))
        tension = jnp.where(short, jnp.nan, tension)
        for j, p in enumerate(partials):
            out[j] = s.add(out[j], s.mul(tension, s.total([p[k] for k in own])))
    return out


def _lower(m: Mat) -> list[Scalar]:
    return [m[i][j] for i in range(len(m)) for j in range(i + 1)]


def christoffel(robot: Robot, qs: Sequence[Array]) -> list[Mat]:
    """N (d x d x d) with ``C_i = qdot^T N[i] qdot``: Christoffel symbols of the first kind,
    ``N[i][j][k] = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2`` (symmetric in j, k); from
    :data:`DENSE_DOF` coordinates on, views of :func:`christoffel_array`."""
    if is_dense(len(qs)):
        return [[list(row) for row in n_i] for n_i in christoffel_array(robot, qs)]
    d = robot.dof
    _, dm_flat = _partials(lambda x: _lower(mass_and_gravity(robot, x)[0]), qs)

    def dm(i: int, j: int, k: int) -> Scalar:  # dM_ij / dq_k
        a, b = max(i, j), min(i, j)
        return dm_flat[k][a * (a + 1) // 2 + b]

    return [
        [
            [s.mul(0.5, s.sub(s.add(dm(i, j, k), dm(i, k, j)), dm(j, k, i))) for k in range(d)]
            for j in range(d)
        ]
        for i in range(d)
    ]


def christoffel_array(robot: Robot, qs: Sequence[Array]) -> Array:
    """:func:`christoffel` as one array ``(d, d, d, B)``: the dense form's dM/dq by one
    linearization of :func:`mass_and_gravity_array`, whatever d (the consumers of the dense form use
    it directly instead of d^3 entries)."""
    if not is_dense(len(qs)):
        like = qs[0]
        return jnp.stack([s.stack_mat(n_i, like) for n_i in christoffel(robot, qs)])
    _, dm = _linearized(lambda x: mass_and_gravity_array(robot, list(x))[0], s.stack(qs, qs[0]))
    # dm[k, i, j] = dM_ij / dq_k; N[i, j, k] = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2.
    return 0.5 * (jnp.moveaxis(dm, 0, 2) + jnp.swapaxes(dm, 0, 1) - dm)


def cable_jacobian(robot: Robot, qs: Sequence[Array]) -> tuple[list[Scalar], Mat]:
    """Cable lengths (m) and L = d(lengths)/dq (m x d), each cable the sum of its segments;
    rows of cables with a zero-length segment are NaN (no defined direction), so the pose is
    flagged instead of silently wrong. One kinematics pass gives the segments, their
    derivatives and the zero-length test. From :data:`DENSE_DOF` coordinates on, views of
    :func:`cable_jacobian_array`."""
    if is_dense(len(qs)):
        lengths_a, jac_a = cable_jacobian_array(robot, qs)
        return list(lengths_a), [list(row) for row in jac_a]
    segments, partials = _partials(lambda x: _segments(robot, x), qs)
    lengths: list[Scalar] = []
    rows: Mat = []
    start = 0
    for cable in robot.cables:
        own = range(start, start + _n_segments(cable))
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
    if not is_dense(len(qs)):
        lengths, rows = cable_jacobian(robot, qs)
        return s.stack(lengths, like), s.stack_mat(rows, like)
    segments, jac = _linearized_entries(lambda x: _segments(robot, x), qs)
    counts = [_n_segments(c) for c in robot.cables]
    owner = np.zeros((len(counts), sum(counts)))  # owner[c, k]: segment k belongs to cable c
    for c, start in enumerate(np.cumsum([0, *counts[:-1]])):
        owner[c, start : start + counts[c]] = 1.0
    short = jnp.einsum("cs,s...->c...", owner, (segments < ZERO_LENGTH).astype(like.dtype)) > 0
    summed = jnp.einsum("cs,s...->c...", owner, segments)
    per_cable = jnp.einsum("cs,js...->cj...", owner, jac)
    return summed, jnp.where(short[:, None], jnp.nan, per_cable)


def _frames_flat(robot: Robot, qs: Sequence[Scalar]) -> list[Scalar]:
    """Per link (base excluded), its joint frame's origin (3 entries) then its rotation
    (9, row-major), flat."""
    rots, origins = frames(robot, qs)
    out: list[Scalar] = []
    for rot, origin in zip(rots[1:], origins[1:], strict=True):
        out += origin
        out += [e for row in rot for e in row]
    return out


def _unflat(entries: Sequence[Scalar], k: int) -> tuple[Vec, Mat]:
    """Link k's (from 1) origin and rotation out of :func:`_frames_flat`'s list."""
    base = 12 * (k - 1)
    origin = list(entries[base : base + 3])
    return origin, [list(entries[base + 3 + 3 * a : base + 6 + 3 * a]) for a in range(3)]


def _vee_product(a: Mat, b: Mat) -> Vec:
    """``vee(a b^T)``, the entries (2, 1), (0, 2), (1, 0) of ``a b^T``: the world angular
    velocity of a frame R when ``a = dR`` and ``b = R`` (``dR R^T`` is skew)."""
    return [s.dot(a[2], b[1]), s.dot(a[0], b[2]), s.dot(a[1], b[0])]


def _cross(a: Sequence[Scalar], b: Sequence[Scalar]) -> Vec:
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
    values, partials = _partials(lambda x: _frames_flat(robot, x), qs)
    rots: list[Mat] = [s.identity(3)]
    origins: list[Vec] = [[0.0, 0.0, 0.0]]
    axes: list[list[Vec]] = [[[0.0, 0.0, 0.0]] * d]
    shifts: list[list[Vec]] = [[[0.0, 0.0, 0.0]] * d]
    for k in range(1, len(robot.links) + 1):
        origin, rot = _unflat(values, k)
        rots.append(rot)
        origins.append(origin)
        moved = [_unflat(p, k) for p in partials]
        axes.append([_vee_product(drot, rot) for _, drot in moved])
        shifts.append([dorigin for dorigin, _ in moved])
    # Materialized, as every cable and link reads them (see _soa.barrier); not the shifts,
    # which for a translation are the derivative's exact 1.0, folded by XLA where visible.
    rots, origins, axes = s.barrier((rots, origins, axes))
    return FrameMotion(rots, origins, axes, shifts)


def _point_partials(motion: FrameMotion, link: int, offset: Sequence[Scalar]) -> list[Vec]:
    """``dp/dq_j`` (3 entries, per coordinate j) of the point at world offset ``offset``
    from link ``link``'s origin."""
    return [
        [s.add(t, c) for t, c in zip(shift, _cross(axis, offset), strict=True)]
        for axis, shift in zip(motion.axes[link], motion.shifts[link], strict=True)
    ]


def _pulley_partials(
    pulley: Pulley, motion: FrameMotion, link: int, offset: Vec, point: Vec, like: Array
) -> tuple[Array, Vec]:
    """A base pulley's segment (:func:`_pulley_length`) to ``point``, fixed in link
    ``link`` at world offset ``offset``: its length and its partials (d entries), the
    length's gradient in the point (three forward-mode passes) times the point's."""

    def length(*p: Array) -> Array:
        return jnp.asarray(_pulley_length(pulley, list(p)))

    at = tuple(s.as_array(x, like) for x in point)
    units = [
        tuple(jnp.ones_like(like) if a == b else jnp.zeros_like(like) for b in range(3))
        for a in range(3)
    ]
    grad = [jax.jvp(length, at, e)[1] for e in units]
    d = len(motion.axes[0])
    if link == 0:
        return length(*at), [0.0] * d
    return length(*at), [s.dot(grad, dp) for dp in _point_partials(motion, link, offset)]


def cable_rows(
    robot: Robot, qs: Sequence[Array], motion: FrameMotion | None = None
) -> tuple[list[Scalar], Mat]:
    """:func:`cable_jacobian`'s lengths (m) and L (m x d, NaN rows where a segment has no
    direction) from the frames' derivatives (:func:`frame_motion`, or ``motion`` if given)
    instead of a derivative pass per cable segment. A straight segment from ``p_a`` to
    ``p_b``, unit direction u, changes length by ``dl/dq_j = u . (dp_b/dq_j - dp_a/dq_j)``
    with ``dp/dq_j = do/dq_j + w_j x r``, so ``dl/dq_j = u . do_b/dq_j + w_bj . (r_b x u)``
    less the same for the end a: a cross product per end and two 3-term dots per coordinate
    that moves it. A base pulley's segment: :func:`_pulley_partials`. For the dense form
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
            part, row = _pulley_partials(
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
            arms = [_cross(off, u) for _, _, off in ends]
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
        return [s.as_array(v, like) for v in _frames_flat(robot, xs)]

    def rate(*xs: Array) -> list[Array]:
        return jax.jvp(flat, tuple(xs), tuple(qds))[1]

    rates, bias = s.barrier(jax.jvp(rate, tuple(qs), tuple(qds)))
    out: Vec = [0.0] * d
    gravity = [s.const(g) for g in robot.gravity]
    for k, lk in enumerate(robot.links, 1):
        rot, axes, shifts = motion.rots[k], motion.axes[k], motion.shifts[k]
        rot_t = s.transpose(rot)
        oddot, rddot = _unflat(bias, k)
        _, rdot = _unflat(rates, k)
        omega = _vee_product(rdot, rot)
        turn = [
            s.total([s.mul(w[a], x) for w, x in zip(axes, qdds, strict=True)]) for a in range(3)
        ]
        alpha = [
            s.add(s.add(x, y), t)
            for x, y, t in zip(
                _vee_product(rddot, rot), _vee_product(rdot, rdot), turn, strict=True
            )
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
        accel = [s.add(x, y) for x, y in zip(accel, _cross(turn, r), strict=True)]
        inertia: Mat = [[s.const(x) for x in row] for row in lk.inertia]
        omega_b = s.apply(rot_t, omega)
        spun = s.apply(inertia, omega_b)
        torque_b = [
            s.add(x, y)
            for x, y in zip(
                s.apply(inertia, s.apply(rot_t, alpha)), _cross(omega_b, spun), strict=True
            )
        ]
        force = [s.mul(s.const(lk.mass), s.sub(accel[a], gravity[a])) for a in range(3)]
        moment = [
            s.add(x, y) for x, y in zip(_cross(r, force), s.apply(rot, torque_b), strict=True)
        ]
        # Materialized: every coordinate's term reads them (see _soa.barrier).
        force, moment = s.barrier((force, moment))
        for j in range(d):
            term = s.add(s.dot(shifts[j], force), s.dot(axes[j], moment))
            out[j] = s.add(out[j], term)
    if robot.springs:
        out = [s.add(o, w) for o, w in zip(out, _spring_wrench(robot, qs), strict=True)]
    return out


def _lengths_last(robot: Robot, q: Array) -> Array:
    """Cable lengths ``(m, B)`` at poses ``q (d, B)``: the segments summed per cable."""
    qs = list(q)
    segments = _segments(robot, qs)
    out: list[Scalar] = []
    start = 0
    for cable in robot.cables:
        own = segments[start : start + _n_segments(cable)]
        start += len(own)
        out.append(s.total(own))
    return s.stack(out, qs[0])


@float64
def cable_lengths(robot: Robot, q: ArrayLike) -> np.ndarray:
    """Cable lengths at poses ``q``: the inverse kinematics alone, no derivatives.

    Parameters
    ----------
    robot : the robot.
    q : array, shape (..., d) — poses, in the robot's coordinates (m and rad).

    Returns
    -------
    array, shape (..., m) — per cable the sum of its segments' lengths (m), the straight
    runs between attachment points and, for a cable with a base pulley, the arc it wraps
    plus the tangent run (:attr:`Dynamics.lengths`, without the Jacobian). A pulley whose
    geometry is undefined at a pose (the next attachment on its swivel axis or inside its
    circle) counts 0 for its segment there, as in :attr:`Dynamics.lengths`.
    """
    qa = check_q(robot, q)
    lengths: np.ndarray = batched(robot, _lengths_last, qa)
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
    actuator pushes both ways (a cable only pulls)."""
    out: list[ActuatorGenerator] = []
    for j, lo, hi in robot.joint_actuators:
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
        "f_min": jnp.stack(lo),
        "f_max": jnp.stack(hi),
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
