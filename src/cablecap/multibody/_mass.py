"""The mass matrix M(q), the gravity and spring wrench G(q) and the Christoffel symbols N(q)
from the links' kinetic and potential energy, unrolled or dense."""

from __future__ import annotations

import functools
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from .. import _soa as s
from .._soa import Mat, Scalar, Vec
from ..model import Robot
from ._kinematics import ZERO_LENGTH, bodies, is_dense, path_segments
from ._partials import coordinate_partials, fold_key, linearized, linearized_entries

Array = jax.Array


def mass_and_gravity(robot: Robot, qs: Sequence[Array]) -> tuple[Mat, Vec]:
    """M(q) (d x d) and G(q) (d): kinetic energy of each link's centre-of-mass translation
    plus its rotation with the body-frame angular velocity; G = dV/dq with the potential
    V = -sum_k m_k g . c_k(q), plus the passive springs' k (l - l0)^2 / 2. Entries over the
    batch; from :data:`DENSE_DOF` coordinates on, views of
    :func:`mass_and_gravity_array`'s arrays."""
    if is_dense(len(qs)):
        mass, grav = mass_and_gravity_array(robot, qs)
        return [list(row) for row in mass], list(grav)
    return mass_unrolled(robot, qs)


def mass_and_gravity_array(robot: Robot, qs: Sequence[Array]) -> tuple[Array, Array]:
    """M ``(d, d, B)`` and G ``(d, B)`` as :func:`mass_unrolled` forms them, from the
    bodies' Jacobian ``(d, links, 12, B)`` by einsums over links and axes."""
    d, k = len(qs), len(robot.links)
    like = qs[0]
    values, jac = linearized_entries(lambda x: bodies(robot, x), qs)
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
        grav = grav + s.stack(spring_wrench(robot, qs), like)
    return mass, grav


def mass_unrolled(robot: Robot, qs: Sequence[Array]) -> tuple[Mat, Vec]:
    """:func:`mass_and_gravity` entry by entry, structural zeros kept as constants."""
    d = robot.dof
    values, partials = coordinate_partials(
        lambda x: bodies(robot, x), qs, ("bodies", fold_key(robot))
    )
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
        grav = [s.add(g, w) for g, w in zip(grav, spring_wrench(robot, qs), strict=True)]
    full = [[m_lower[max(i, j)][min(i, j)] for j in range(d)] for i in range(d)]
    return full, grav


def spring_wrench(robot: Robot, qs: Sequence[Array]) -> Vec:
    """The passive springs' term of G (d): sum over springs of L_s^T k (l_s - l0), the
    gradient of their potential k (l_s - l0)^2 / 2, so it enters eq. (1) beside gravity
    (a spring pulling with tension t acts as a cable would, -L_s^T t, on the right-hand
    side). A spring with a zero-length segment has no direction: its pose gets NaN."""
    paths = robot.spring_points()
    segments, partials = coordinate_partials(
        lambda x: path_segments(robot, x, paths, [None] * len(paths)), qs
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


def lower_entries(m: Mat) -> list[Scalar]:
    return [m[i][j] for i in range(len(m)) for j in range(i + 1)]


def christoffel(robot: Robot, qs: Sequence[Array]) -> list[Mat]:
    """N (d x d x d) with ``C_i = qdot^T N[i] qdot``: Christoffel symbols of the first kind,
    ``N[i][j][k] = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2`` (symmetric in j, k); from
    :data:`DENSE_DOF` coordinates on, views of :func:`christoffel_array`."""
    if is_dense(len(qs)):
        return [[list(row) for row in n_i] for n_i in christoffel_array(robot, qs)]
    d = robot.dof
    _, dm_flat = coordinate_partials(
        lambda x: lower_entries(mass_and_gravity(robot, x)[0]), qs, ("mass", fold_key(robot))
    )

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
    _, dm = linearized(lambda x: mass_and_gravity_array(robot, list(x))[0], s.stack(qs, qs[0]))
    # dm[k, i, j] = dM_ij / dq_k; N[i, j, k] = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2.
    return 0.5 * (jnp.moveaxis(dm, 0, 2) + jnp.swapaxes(dm, 0, 1) - dm)
