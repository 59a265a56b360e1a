"""The available acceleration set A_a(q, qdot) (eq. 7) as the metrics' kernels take it, and
its quotient by the directions a hybrid robot's unbounded joint actuators make free.

An unbounded actuator on coordinate j adds the whole line R e_j to the wrench set, so
W = Z + span(E_U) (Z the zonotope of the cables and the bounded actuators, U the unbounded
coordinates, k of them) and A_a = {qdd : M qdd + C + G in W} is the cylinder
M^-1 (Z - C - G) + V along V = span(M^-1 E_U). Every ball, facet and distance of a
cylinder lives in V^perp: with Q (d x (d - k)) an orthonormal basis of V^perp, A_a is
{qdd : Q^T qdd in Q^T A_a}, and a ball about 0 lies in A_a iff its projection (a ball of
the same radius) lies in the (d - k)-dimensional zonotope Q^T A_a. So the kernels run
unchanged on that zonotope, with generators Q^T g_i and centre Q^T c.

Q needs no factorization of its own: V^perp = {x : E_U^T M^-1 x = 0} is the span of
B = M E_R (R the other coordinates, the columns of M they select), so Q = B Lq^-T with
Lq Lq^T = B^T B = (M^2)_RR, and Q^T x = Lq^-1 (M x)_R. For a generator x = M^-1 w that is
Lq^-1 w_R: the quotient set is the wrench set's rows R, mapped by Lq^-1; the rows U, which
the free tau_U meets whatever they are, drop out.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import _soa as s
from ._soa import Mat, Vec
from .model import Robot
from .multibody import (
    cable_jacobian,
    cable_jacobian_array,
    christoffel,
    christoffel_array,
    force_bounds,
    is_dense,
    joint_actuation,
    mass_and_gravity,
    mass_and_gravity_array,
)

Array = jax.Array


class AccelSet(NamedTuple):
    """A_a(q, qdot) as :func:`accel_set` gives it, batch last (entries ``(B,)`` arrays), in
    n = d - k dimensions (k the unbounded joint actuators; n = d for any other robot).

    Attributes
    ----------
    generators : n x m' entries, the columns of -M^-1 L^T (and M^-1 sign e_j per bounded
        joint actuator generator of a hybrid robot), projected by Q^T when k > 0.
    lower, upper : m' entries, the generators' force bounds.
    centre : n entries, -M^-1 (C + G), projected by Q^T when k > 0.
    cholesky : d x d entries, the lower Cholesky factor of M.
    gravity : d entries, the gravity term G.
    basis : n x d entries, Q^T, the projection onto V^perp (module docstring); empty when
        k = 0 (the identity) or n = 0.
    reduced : n x n entries, Lq, the lower Cholesky factor of (M^2)_RR; empty when k = 0
        or n = 0.
    """

    generators: Mat
    lower: list[Array]
    upper: list[Array]
    centre: Vec
    cholesky: Mat
    gravity: Vec
    basis: Mat
    reduced: Mat


def kept_rows(robot: Robot) -> list[int]:
    """The rows R the quotient keeps: every coordinate but the unbounded actuators' U."""
    return [j for j in range(robot.dof) if j not in robot.unbounded_coordinates]


def accel_set(robot: Robot, q: Array, qdot: Array | None = None) -> AccelSet:
    """A_a(q, qdot) (eq. 7) at poses ``q (d, B)``: generators (n x m'), bounds (m'), (m'),
    centre (n); also the Cholesky factor of M and the gravity term G. Generators are the
    columns of -M^-1 L^T, the centre -M^-1 (C + G): M is factorized once (unrolled, no
    LAPACK) and solved for each column. With unbounded joint actuators, the quotient
    (module docstring) in n = d - k dimensions."""
    qs = list(q)
    if robot.unbounded_coordinates:
        return _quotient_set(robot, q, qdot)
    if is_dense(len(qs)):
        return _accel_set_dense(robot, q, qdot)
    mass, grav = mass_and_gravity(robot, qs)
    _, jac = cable_jacobian(robot, qs)
    rhs = grav
    if qdot is not None:
        n = christoffel(robot, qs)
        qd = list(qdot)
        rhs = [s.add(g, s.dot(qd, s.apply(n_i, qd))) for g, n_i in zip(grav, n, strict=True)]
    mass, rhs, jac = s.barrier((mass, rhs, jac))
    low = s.barrier(s.cholesky(mass))
    cols = [
        [s.neg(x) for x in s.cho_solve(low, row)] for row in jac
    ]  # row i of L = column i of L^T
    centre = [s.neg(x) for x in s.cho_solve(low, rhs)]
    return _with_actuators(robot, qs, cols, centre, low, grav)


def _with_actuators(
    robot: Robot, qs: list[Array], cols: Mat, centre: Vec, low: Mat, grav: Vec
) -> AccelSet:
    """The set from the cables' generator columns: the force bounds and, on a hybrid
    robot, the joint actuators' generators beside the cables'."""
    lo, hi = force_bounds(robot, qs)
    # A hybrid robot's joint actuators: the generators M^-1 (sign e_j) beside the cables'.
    for gen in joint_actuation(robot):
        unit: Vec = [gen.sign if i == gen.coordinate else 0.0 for i in range(robot.dof)]
        cols.append(s.cho_solve(low, unit))
        lo, hi = [*lo, s.as_array(gen.lower, qs[0])], [*hi, s.as_array(gen.upper, qs[0])]
    return AccelSet(*s.barrier((s.transpose(cols), lo, hi, centre, low, grav)), [], [])


def _accel_set_dense(robot: Robot, q: Array, qdot: Array | None) -> AccelSet:
    """:func:`accel_set` in the dense form (:data:`cablecap.multibody.DENSE_DOF`): M and N
    as arrays, the Cholesky factor unrolled (d^3 / 6 entries) but each substitution solving
    for every cable at once (entries ``(m, B)``), so the program grows as d^2, not d^2 m."""
    qs = list(q)
    mass_a, grav_a = mass_and_gravity_array(robot, qs)
    _, jac_a = cable_jacobian_array(robot, qs)
    rhs_a = grav_a
    if qdot is not None:
        n = christoffel_array(robot, qs)
        rhs_a = rhs_a + jnp.einsum("j...,ijk...,k...->i...", qdot, n, qdot)
    mass_a, rhs_a, jac_a = s.barrier((mass_a, rhs_a, jac_a))
    low = s.barrier(s.cholesky([list(row) for row in mass_a]))
    solved = s.cho_solve(low, list(jnp.swapaxes(jac_a, 0, 1)))  # d entries (m, B)
    cols: Mat = [[-jnp.asarray(x)[c] for x in solved] for c in range(robot.n_cables)]
    centre = [s.neg(x) for x in s.cho_solve(low, list(rhs_a))]
    return _with_actuators(robot, qs, cols, centre, low, list(grav_a))


def _quotient_set(robot: Robot, q: Array, qdot: Array | None) -> AccelSet:
    """:func:`accel_set` of a robot with unbounded joint actuators: the projection Q^T A_a
    onto V^perp, as the wrench set's rows R mapped by Lq^-1 (module docstring). The arrays
    are formed whole (entries ``(m', B)`` per substitution, as the dense form does)."""
    qs = list(q)
    keep = np.array(kept_rows(robot), dtype=int)
    mass_a, grav_a = mass_and_gravity_array(robot, qs)
    _, jac_a = cable_jacobian_array(robot, qs)
    rhs_a = grav_a
    if qdot is not None:
        rhs_a = rhs_a + jnp.einsum(
            "j...,ijk...,k...->i...", qdot, christoffel_array(robot, qs), qdot
        )
    lo, hi = force_bounds(robot, qs)
    wrench = -jnp.swapaxes(jac_a, 0, 1)  # (d, m, B): the columns of -L^T
    gens = joint_actuation(robot)  # the bounded actuators' sign e_j beside the cables'
    if gens:
        units = np.zeros((robot.dof, len(gens)))
        for c, gen in enumerate(gens):
            units[gen.coordinate, c] = gen.sign
            lo, hi = [*lo, s.as_array(gen.lower, qs[0])], [*hi, s.as_array(gen.upper, qs[0])]
        wrench = jnp.concatenate(
            [wrench, jnp.broadcast_to(units[..., None], (*units.shape, qs[0].shape[-1]))], axis=1
        )
    mass_a, rhs_a, wrench = s.barrier((mass_a, rhs_a, wrench))
    cols_r = mass_a[:, keep]  # (d, n, B): B = M E_R
    gram = jnp.einsum("ia...,ib...->ab...", cols_r, cols_r)  # (M^2)_RR
    reduced = s.barrier(s.cholesky([list(row) for row in gram]))
    solved = s.forward_solve(reduced, list(wrench[keep]))  # n entries (m', B)
    generators: Mat = [[jnp.asarray(row)[c] for c in range(wrench.shape[1])] for row in solved]
    centre = s.forward_solve(reduced, list(-rhs_a[keep]))
    # Q^T = Lq^-1 (M)_R: row a of it from the n rows (d, B) of M on R
    basis: Mat = [list(jnp.asarray(r)) for r in s.forward_solve(reduced, list(mass_a[keep]))]
    low = s.cholesky([list(row) for row in mass_a])
    generators, lo, hi, centre, low, basis = s.barrier((generators, lo, hi, centre, low, basis))
    return AccelSet(generators, lo, hi, centre, low, list(grav_a), basis, reduced)


def accel_map(robot: Robot, accel: AccelSet) -> Mat:
    """The map from a wrench to the acceleration it adds, in the set's n dimensions
    (n x d entries): M^-1, or, with unbounded joint actuators, Q^T M^-1 = Lq^-1 E_R^T
    (module docstring), whose columns U are 0."""
    if not robot.unbounded_coordinates:
        return s.cho_inverse(accel.cholesky)
    keep = kept_rows(robot)
    n = len(keep)
    inverse = s.transpose(
        [
            s.forward_solve(accel.reduced, [1.0 if i == c else 0.0 for i in range(n)])
            for c in range(n)
        ]
    )
    out: Mat = [[0.0] * robot.dof for _ in range(n)]
    for c, j in enumerate(keep):
        for a in range(n):
            out[a][j] = inverse[a][c]
    return out


def project(robot: Robot, accel: AccelSet, points: Array) -> Array:
    """Accelerations ``points (P, d, B)`` in the set's n dimensions: ``Q^T points``
    ``(P, n, B)`` with unbounded joint actuators, else as given."""
    if not robot.unbounded_coordinates:
        return points
    if not accel.basis:  # n = 0
        return points[:, :0]
    like = points[0, 0]
    basis = s.stack_mat(accel.basis, like)  # (n, d, B)
    return jnp.einsum("ad...,pd...->pa...", basis, points)
