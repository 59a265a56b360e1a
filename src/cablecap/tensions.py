"""Tension distribution: cable forces within their bounds that realise a motion.

At every pose the forces must produce the wrench that eq. (1) asks for,

    -L(q)^T f = w,    w = M(q) qdd + C(q, qdot) + G(q) + w_ext,    f_min(q) <= f <= f_max(q),

and among the many solutions of a redundant robot (m cables > d coordinates) a method picks
one:

- ``"min_norm"``: the solution of least 2-norm (a strictly convex QP, unique);
- ``"min_sum"``: the solution of least total force (an LP);
- ``"closed_form"``: the point of ``-L^T f = w`` nearest the mid-range forces
  ``f_m = (f_min + f_max) / 2``, accepted when it lies within the bounds
  (A. Pott, T. Bruckmann, L. Mikelsons, "Closed-form force distribution for parallel wire
  robots", Computational Kinematics, Springer 2009, pp. 25-34);
- ``"improved_closed_form"``: the closed form, then, while a force is out of bounds, the
  most violated cable is fixed at the bound it broke and the closed form is re-solved for
  the others, until the forces fit or fewer than d cables are left (A. Pott, "An improved
  force distribution algorithm for over-constrained cable-driven parallel robots",
  Computational Kinematics, Mechanisms and Machine Science 15, Springer 2014, pp. 139-146).

The QP and the LP are solved exactly and batched, by enumerating faces of the solution
polytope. Write the solutions as ``f = f0 + P y`` with ``f0 = A^+ w`` (A = -L^T) and P the
projector onto null(A). The QP's optimum lies in the relative interior of some face; on it
a set S of forces sits at chosen bounds, and (dropping dependent ones) the optimum is the
least-norm point with those forces fixed: ``f = f0 + P[:, S] P[S, S]^-1 (bound_S - f0_S)``
(``||f||^2 = ||f0||^2 + ||P y||^2``, since f0 is orthogonal to null(A)). Every feasible
candidate of that form (|S| <= m - rank A, each fixed force at either bound) is a point of
the polytope, so the least objective over the feasible candidates is the optimum; the LP's
optimum is a vertex, the candidates with |S| = m - rank A. Every candidate solves the
wrench equation to rounding (``A P = 0``), whatever the conditioning of ``P[S, S]``; no
feasible candidate means the wrench is outside the available wrench set W(q).

A hybrid robot (joints with their own actuators, :attr:`cablecap.Robot.joint_actuators`)
has k more bounded unknowns, the actuators' generalised forces tau (N m or N) on their
coordinates (S the d x k selection of those coordinates, as in the capability metrics):

    -L(q)^T f + S tau = w,    f_min <= f <= f_max,    tau_min <= tau <= tau_max.

The exact methods optimise over the whole actuation vector (f, tau), not over f alone (which
would leave tau undetermined wherever the actuators have room): ``"min_norm"`` minimises
``||f||^2 + ||tau||^2`` (unique), ``"min_sum"`` its 1-norm ``sum f + sum |tau|`` (an actuator
pushes both ways, so its effort is |tau|: tau is split into the parts tau+ = max(tau, 0)
and tau- = max(-tau, 0), the generators +e_j and -e_j of
:func:`cablecap.dynamics.joint_actuation`, and at the optimum one of them is 0). Both
weigh a newton of cable force and a newton metre (or newton) of joint force alike. The
closed forms are defined for cables only: they refuse a hybrid robot.

Where the wrench lies outside W(q), :func:`actuation_for` gives the nearest the robot can
make instead: the bounded least-squares forces (SciPy's ``lsq_linear``, pose by pose) of
``min ||-L^T f + S tau - w||`` within the bounds, with their residual. The simulator
(:mod:`cablecap.simulate`) and the time-optimal motions (:mod:`cablecap.timeopt`) take
their forces, their wrench sets' generators (:func:`wrench_generators`) and a hybrid
robot's actuator columns (:func:`joint_columns`) from here: one force allocation.

Enumeration suits the small redundancy of most cable robots (the paper's planar robot: 33
QP candidates per pose, the spatial one: 15, an 8-cable spatial robot: 129); measured
against per-pose solvers in ``benchmarks/bench_tensions.py``. Robots with more candidates
than :data:`MAX_CANDIDATES` are solved pose by pose by HiGHS: the LP through
``scipy.optimize.linprog``, the QP through ``highspy`` (lazily imported: a dependency,
loaded only when needed).

Two routes compute the same forces. For cable-only robots under
:data:`cablecap.dynamics.DENSE_DOF` coordinates (and, for the QP and the LP, at most 2
redundant cables) one compiled program per robot does everything pose by pose, batched:
the wrench by projected Newton-Euler (:func:`cablecap.dynamics.inverse_dynamics`, no M
or Christoffel symbols), A from the frames' derivatives
(:func:`cablecap.dynamics.cable_rows`), the normal equations ``A A^T`` scaled to a unit
diagonal and factored by an unrolled Cholesky (:func:`_normal`), the closed forms or the
faces, and the acceptance test (:func:`_closed_last`, :func:`_faces_last`). The normal
equations lose cond(A A^T) eps where a QR loses cond(A) eps, so a pose whose scaled
condition number may exceed :data:`NORMAL_COND_MAX` (near a singularity of A) is solved
again by the other route: A from :func:`cablecap.dynamics.cable_rows` too, then numpy's
QR, or SVD where the QR cannot tell the rank (:func:`_least_norm`). Other robots take
that route for every pose.
"""

from __future__ import annotations

import difflib
import functools
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from numpy.typing import ArrayLike

from . import _soa as s
from ._batch import batched, check_q
from ._errors import InputError
from ._jax import float64
from ._soa import Mat, Scalar, Vec
from .dynamics import (
    Dynamics,
    cable_rows,
    dynamics,
    force_bounds,
    frame_motion,
    inverse_dynamics,
    is_dense,
    joint_actuation,
)
from .model import Robot

#: The methods, by name.
METHODS = ("min_norm", "min_sum", "closed_form", "improved_closed_form")

#: A force within this fraction of the pose's largest bound outside its range still counts
#: as within (rounding); it is then clipped onto the bound.
BOUND_RTOL = 1e-9

#: The wrench must be produced to this fraction of its scale (||w|| plus the largest wrench
#: a cable at its largest bound can give), or the pose is infeasible.
WRENCH_RTOL = 1e-9

#: A face whose fixed forces' null-space Gram matrix P[S, S] has a determinant below this
#: is dependent (its eigenvalues lie in [0, 1], so the determinant bounds the smallest):
#: another subset of the same face gives its point.
GRAM_DET_MIN = 1e-12

#: A pose whose QR factor R of A^T has a diagonal entry below this fraction of its largest
#: may be (nearly) rank-deficient: its f0 and null space come from an SVD instead.
QR_RANK_RTOL = 1e-8

#: The most QP or LP candidates per pose that enumeration takes, sum over k <= m - d of
#: C(m, k) 2^k for the QP: the spatial paper robot needs 15, 6 DoF on 8 cables (CASPR's
#: 2S) 129, on 9 cables 835, on 10 cables 4,521 (past it: HiGHS per pose).
MAX_CANDIDATES = 4096

#: Candidate forces held in memory at once (floats), chunking the poses.
_CHUNK_FLOATS = 1 << 22

#: The closed forms are solved in the compiled kernel through the normal equations,
#: ``A A^T y = b`` (scaled to a unit diagonal, see :func:`_normal`), which lose
#: cond(A A^T) eps to rounding where the QR of :func:`_least_norm` loses cond(A) eps. A
#: pose whose scaled A A^T may have a condition number above this (so its forces may be
#: off by more than about 1e-10 relative) is solved again by that QR, or its SVD.
NORMAL_COND_MAX = 1e6


@dataclass(frozen=True)
class Tensions:
    """Cable forces realising a motion at a batch of poses (leading axes ``...`` of q).

    Attributes
    ----------
    forces : array, shape (..., m) — cable forces, N, within ``f_min <= f <= f_max``; NaN
        where the method found none.
    feasible : array, shape (...,) bool — whether forces were found. For ``"min_norm"`` and
        ``"min_sum"`` False means the wrench lies outside the available wrench set; the
        closed-form methods can also fail inside it (they search only part of it).
    residual : array, shape (...,) — ``||-L^T f + S tau - wrench||``, N or N m (rounding
        where feasible); NaN where not.
    wrench : array, shape (..., d) — the wrench the cables (and joint actuators) must
        produce, ``M qdd + C + G + w_ext`` (eq. 1).
    method : the method's name.
    tau : array, shape (..., k) — a hybrid robot's joint actuator forces, N m or N, one per
        actuated coordinate in the order of :attr:`cablecap.Robot.joint_actuators`, within
        ``tau_min <= tau <= tau_max``; NaN where ``forces`` are. k = 0 for a cable-only
        robot.
    """

    forces: np.ndarray
    feasible: np.ndarray
    residual: np.ndarray
    wrench: np.ndarray
    method: str
    tau: np.ndarray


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
    """

    columns: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    to_tau: np.ndarray


def joint_columns(robot: Robot, split: bool = False) -> JointColumns:
    """A hybrid robot's joint actuators as columns beside the cables' ``-L^T``.

    Unsplit (g = k): S selects the actuated coordinates, bounds ``[tau_min, tau_max]``,
    ``to_tau`` the identity. ``split``: the generators of
    :func:`cablecap.dynamics.joint_actuation` (sign e_j on [lo, hi], lo >= 0; an actuator
    whose range holds 0 gives +e_j and -e_j), so that ``sum x = sum |tau|`` at an optimum.
    A cable-only robot gets g = k = 0."""
    d = robot.dof
    acts = robot.joint_actuators
    if split:
        index = {act.coordinate: a for a, act in enumerate(acts)}
        gens = joint_actuation(robot)
        cols = np.zeros((d, len(gens)))
        to_tau = np.zeros((len(acts), len(gens)))
        for g, gen in enumerate(gens):
            cols[gen.coordinate, g] = gen.sign
            to_tau[index[gen.coordinate], g] = gen.sign
        lo = np.array([gen.lower for gen in gens], dtype=float)
        hi = np.array([gen.upper for gen in gens], dtype=float)
        return JointColumns(cols, lo, hi, to_tau)
    cols = np.zeros((d, len(acts)))
    for a, act in enumerate(acts):
        cols[act.coordinate, a] = 1.0
    lo = np.array([act.tau_min for act in acts], dtype=float)
    hi = np.array([act.tau_max for act in acts], dtype=float)
    return JointColumns(cols, lo, hi, np.eye(len(acts)))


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


def _broadcast(robot: Robot, value: ArrayLike, shape: tuple[int, ...], name: str) -> np.ndarray:
    arr = check_q(robot, value, name)
    try:
        return np.broadcast_to(arr, shape)
    except ValueError:
        raise InputError(f"{name}: shape {arr.shape} does not broadcast to q's {shape}") from None


@float64
def tensions(
    robot: Robot,
    q: ArrayLike,
    qdot: ArrayLike,
    qddot: ArrayLike,
    *,
    method: str = "min_norm",
    w_ext: ArrayLike | None = None,
) -> Tensions:
    """Cable forces within the pose's bounds that produce the motion ``(q, qdot, qddot)``.

    Parameters
    ----------
    robot : the robot.
    q, qdot, qddot : array, shape (..., d) — poses, joint speeds and accelerations (qdot,
        qddot broadcast to q's shape).
    method : ``"min_norm"`` (default), ``"min_sum"``, ``"closed_form"`` or
        ``"improved_closed_form"`` (see the module's docstring).
    w_ext : array, shape (..., d), optional — external wrench of eq. (1), which the cables
        must balance as well (default 0).

    Returns
    -------
    Tensions with forces (..., m), tau (..., k), feasible (...,), residual (...,) and
    wrench (..., d); on a hybrid robot the joint actuators' forces tau share the work (see
    the module's docstring). Infeasible poses (and poses with a zero-length cable) get NaN
    forces and ``feasible=False``, never an exception.

    Raises
    ------
    InputError : a bad argument (shape, NaN, unknown method), or a closed-form method on a
        hybrid robot (they distribute cable forces only: use ``"min_norm"``).
    """
    if method not in METHODS:
        close = difflib.get_close_matches(str(method), METHODS, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise InputError(f"method: unknown {method!r}{hint} (known: {', '.join(METHODS)})")
    if robot.joint_actuators and method not in ("min_norm", "min_sum"):
        raise InputError(
            f"method {method!r} distributes cable forces only, and {robot.name!r} is a hybrid "
            f"robot with joint actuators on {actuator_names(robot)}: use method='min_norm' "
            "(or 'min_sum'), which include the actuators"
        )
    qa = check_q(robot, q, "q")
    shape = qa.shape
    qd = _broadcast(robot, qdot, shape, "qdot")
    qdd = _broadcast(robot, qddot, shape, "qddot")
    ext = np.zeros(shape) if w_ext is None else _broadcast(robot, w_ext, shape, "w_ext")
    m, lead = robot.n_cables, shape[:-1]
    # A hybrid robot's actuators: more unknowns, columns S beside -L^T (split for the LP,
    # whose objective is then sum f + sum |tau|).
    joints = joint_columns(robot, split=method == "min_sum")
    fused = _faces_fused(robot) if method in ("min_norm", "min_sum") else _fused(robot)
    solve = _solve_fused if fused else _solve_numpy
    x, feasible, residual, wrench = solve(robot, qa, qd, qdd, ext, method, joints)
    return Tensions(
        x[:, :m].reshape((*lead, m)),
        feasible.reshape(lead),
        residual.reshape(lead),
        wrench,
        method,
        (x[:, m:] @ joints.to_tau.T).reshape((*lead, joints.to_tau.shape[0])),
    )


def _solve_fused(
    robot: Robot,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    ext: np.ndarray,
    method: str,
    joints: JointColumns,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_solve_numpy` in a compiled kernel, dynamics, solve and acceptance in one
    program (:func:`_closed_last` for the closed forms, :func:`_faces_last` for the QP
    and the LP); the poses whose normal equations it cannot trust are solved again by
    :func:`_solve_numpy`.

    The improved closed form starts from the closed form and changes nothing where that
    fits the bounds, so its passes run only on the poses where the closed form failed:
    every pose pays the closed form, only those the passes."""
    m = robot.n_cables
    if method in ("min_norm", "min_sum"):
        objective = "norm" if method == "min_norm" else "sum"
        got = batched(robot, _faces_last, q, qd, qdd, ext, static=(objective,))
    else:
        got = batched(robot, _closed_last, q, qd, qdd, ext, static=("closed_form",))
    x, feasible = got["forces"].reshape(-1, m), got["feasible"].reshape(-1)
    residual, wrench = got["residual"].reshape(-1), got["wrench"]
    exact = got["exact"].reshape(-1)
    flat = [v.reshape(-1, v.shape[-1]) for v in (q, qd, qdd, ext)]
    if method == "improved_closed_form":
        again = np.flatnonzero(exact & ~feasible)
        if again.size:
            more = batched(robot, _closed_last, *[v[again] for v in flat], static=(method,))
            x[again], feasible[again] = more["forces"], more["feasible"]
            residual[again], exact[again] = more["residual"], more["exact"]
    redo = np.flatnonzero(~exact)
    if redo.size:
        rq, rqd, rqdd, rext = (v[redo] for v in flat)
        x[redo], feasible[redo], residual[redo], _ = _solve_numpy(
            robot, rq, rqd, rqdd, rext, method, joints
        )
    return x, feasible, residual, wrench


def _solve_numpy(
    robot: Robot,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    ext: np.ndarray,
    method: str,
    joints: JointColumns,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The forces ``(n, m + g)`` of ``method`` (its :data:`_SOLVERS` entry, numpy) at the
    motions ``(..., d)``, accepted by :func:`_accept`: with their feasibility and residual
    ``(n,)`` (n the poses, flattened) and the wrench ``(..., d)``."""
    d, m = robot.dof, robot.n_cables
    got = batched(robot, _problem_last, q, qd, qdd, ext)
    g = joints.columns.shape[1]
    lead = got["f_min"].shape[:-1]
    a = np.concatenate([got["a"], np.broadcast_to(joints.columns, (*lead, d, g))], axis=-1).reshape(
        -1, d, m + g
    )
    lo = np.concatenate([got["f_min"], np.broadcast_to(joints.lower, (*lead, g))], axis=-1)
    hi = np.concatenate([got["f_max"], np.broadcast_to(joints.upper, (*lead, g))], axis=-1)
    lo, hi = lo.reshape(-1, m + g), hi.reshape(-1, m + g)
    w = got["wrench"].reshape(-1, d)
    x = np.full((w.shape[0], m + g), np.nan)
    # A zero-length cable has no direction (NaN row of L): its pose has no forces.
    ok = np.isfinite(a).all(axis=(1, 2)) & np.isfinite(lo).all(-1) & np.isfinite(hi).all(-1)
    if ok.any():
        x[ok] = _SOLVERS[method](a[ok], w[ok], lo[ok], hi[ok])
    x, feasible, residual = _accept(a, w, lo, hi, x)
    return x, feasible, residual, got["wrench"]


def _problem(
    robot: Robot, q: jax.Array, qd: jax.Array, qdd: jax.Array, ext: jax.Array
) -> tuple[Mat, Vec, list[jax.Array], list[jax.Array]]:
    """At poses ``q (d, B)`` with speeds, accelerations and external wrenches ``(d, B)``:
    A = -L^T (d x m entries), the wrench ``M qdd + C + G + w_ext`` (d) and the force
    bounds (m each) of eq. (1), entries over the batch: A and the wrench from one pass of
    the frames' derivatives (:func:`cablecap.dynamics.frame_motion`)."""
    qs = list(q)
    motion = frame_motion(robot, qs)
    _, rows = cable_rows(robot, qs, motion)
    a = [[s.neg(row[i]) for row in rows] for i in range(robot.dof)]
    need = inverse_dynamics(robot, qs, list(qd), list(qdd), motion)
    wrench = [s.add(n, e) for n, e in zip(need, list(ext), strict=True)]
    lo, hi = force_bounds(robot, qs)
    return a, wrench, lo, hi


def _problem_last(
    robot: Robot, q: jax.Array, qd: jax.Array, qdd: jax.Array, ext: jax.Array
) -> dict[str, jax.Array]:
    """:func:`_problem` as arrays: a ``(d, m, B)``, wrench ``(d, B)``, f_min, f_max ``(m, B)``."""
    a, wrench, lo, hi = _problem(robot, q, qd, qdd, ext)
    like = q[0]
    return {
        "a": s.stack_mat(a, like),
        "wrench": s.stack(wrench, like),
        "f_min": jnp.stack(lo),
        "f_max": jnp.stack(hi),
    }


def _accept(
    a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray, f: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Forces within rounding of their bounds are clipped onto them; the pose is feasible
    when they then produce the wrench to :data:`WRENCH_RTOL`. The others become NaN."""
    scale = np.maximum(np.abs(lo), np.abs(hi)).max(-1, initial=0.0)
    tol = BOUND_RTOL * scale[:, None]
    with np.errstate(invalid="ignore"):
        inside = np.all((f >= lo - tol) & (f <= hi + tol), axis=-1)
    f = np.clip(f, lo, hi)
    residual = np.linalg.norm(np.einsum("ndm,nm->nd", a, np.nan_to_num(f)) - w, axis=-1)
    reach = np.linalg.norm(a, axis=1).max(-1, initial=0.0) * scale
    feasible = inside & (residual <= WRENCH_RTOL * (np.linalg.norm(w, axis=-1) + reach))
    f[~feasible] = np.nan
    return f, feasible, np.where(feasible, residual, np.nan)


# ---------------------------------------------------------------------------------------------
# Closed forms (Pott 2009, 2014): least-squares steps towards the mid-range forces
# ---------------------------------------------------------------------------------------------


def _nearest(a: np.ndarray, w: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The point of ``a f = w`` nearest ``target`` (n, m): ``target + a^+ (w - a target)``.
    Zero columns of ``a`` (cables taken out) get no change."""
    gap = w - np.einsum("ndm,nm->nd", a, target)
    return target + _least_norm(a, gap, null=False)[0]


def _closed_form(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Pott, Bruckmann, Mikelsons 2009: f = f_m + A^+ (w - A f_m), f_m the mid-range."""
    return _nearest(a, w, 0.5 * (lo + hi))


def _improved_closed_form(
    a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> np.ndarray:
    """Pott 2014: while some free force is out of bounds, fix the most violated one at the
    bound it broke (its wrench moves to the right-hand side) and re-solve the closed form
    for the free cables; give up when fewer than d would be left free."""
    n, d, m = a.shape
    mid = 0.5 * (lo + hi)
    tol = BOUND_RTOL * np.maximum(np.abs(lo), np.abs(hi)).max(-1)
    free = np.ones((n, m), dtype=bool)
    f = _nearest(a, w, mid)
    for _ in range(m - d + 1):  # each pass fixes one cable of every pose still violating
        over, under = f - hi, lo - f
        worst = np.maximum(over, under).max(-1)
        todo = np.flatnonzero(worst > tol)
        if todo.size == 0:
            break
        up = over[todo].max(-1) > under[todo].max(-1)
        cable = np.where(up, over[todo].argmax(-1), under[todo].argmax(-1))
        free[todo, cable] = False
        f[todo, cable] = np.where(up, hi[todo, cable], lo[todo, cable])
        alive = free[todo].sum(-1) >= d
        f[todo[~alive]] = np.nan
        rows = todo[alive]
        if rows.size:
            keep = free[rows]
            a_free = a[rows] * keep[:, None, :]
            fixed = np.where(keep, 0.0, f[rows])
            rhs = w[rows] - np.einsum("ndm,nm->nd", a[rows], fixed)
            f[rows] = np.where(keep, _nearest(a_free, rhs, np.where(keep, mid[rows], 0.0)), fixed)
    return f


# ---------------------------------------------------------------------------------------------
# Closed forms in the compiled kernel: every pose's scalars as arrays over the batch
# ---------------------------------------------------------------------------------------------


def _fused(robot: Robot) -> bool:
    """Whether the closed forms run in the compiled kernel: A A^T can be positive definite
    (m >= d), and d small enough to unroll its factorization (the dense robots,
    :data:`cablecap.dynamics.DENSE_DOF`, take the numpy path)."""
    return robot.n_cables >= robot.dof and not is_dense(robot.dof)


def _gram(cols: Sequence[Sequence[Scalar]]) -> Mat:
    """The lower triangle of ``cols cols^T`` (d x d, entries above the diagonal 0.0)."""
    d = len(cols)
    return [[s.dot(cols[i], cols[j]) if j <= i else 0.0 for j in range(d)] for i in range(d)]


def _lower_inverse(low: Mat) -> Mat:
    """The inverse of a lower-triangular matrix (d x d), row by row:
    ``X_ij = -(sum_{j <= k < i} L_ik X_kj) / L_ii``."""
    d = len(low)
    inv: Mat = [[0.0] * d for _ in range(d)]
    for i in range(d):
        diag = 1.0 / jnp.asarray(low[i][i])
        inv[i][i] = diag
        for j in range(i):
            inv[i][j] = s.neg(
                s.mul(s.total([s.mul(low[i][k], inv[k][j]) for k in range(j, i)]), diag)
            )
    return inv


class _Normal(NamedTuple):
    """A factorization of the normal equations ``G y = b``, G = A K A^T (d x d): the
    Jacobi scaling ``scale`` (d, 1 / sqrt(G_ii)), the inverse ``inv`` of the Cholesky
    factor of the scaled ``S G S`` (unit diagonal), and ``solid (B,)``, whether the scaled
    matrix's condition number is at most :data:`NORMAL_COND_MAX`."""

    scale: Vec
    inv: Mat
    solid: jax.Array

    def solve(self, b: Vec) -> Vec:
        """``G^-1 b`` (d entries): ``S X^T X S b``, X = :attr:`inv`; each stage
        materialized, as every entry of the next reads it (see :func:`cablecap._soa.barrier`)."""
        d = len(b)
        scaled = s.barrier([s.mul(x, c) for x, c in zip(b, self.scale, strict=True)])
        z = s.barrier([s.dot(self.inv[i][: i + 1], scaled[: i + 1]) for i in range(d)])
        y = [s.dot([self.inv[i][j] for i in range(j, d)], z[j:]) for j in range(d)]
        out: Vec = s.barrier([s.mul(c, x) for c, x in zip(self.scale, y, strict=True)])
        return out


def _normal(gram: Mat) -> _Normal:
    """:class:`_Normal` of the symmetric ``gram`` (lower triangle read).

    Scaling G to a unit diagonal (the rows of A to unit norm, which leaves the solutions of
    A f = w as they are) brings its condition number within a factor d of the best over
    diagonal scalings (van der Sluis); a cable robot's A mixes forces and moments, whose
    rows differ in scale by the platform's size. The scaled matrix's eigenvalues sum to d,
    so its condition number is at most ``d ||X||_F^2`` (X the inverse factor,
    ``||G^-1||_2 <= ||X||_F^2``): a bound read off the factor the solve uses anyway."""
    d = len(gram)
    roots = [1.0 / jnp.sqrt(jnp.asarray(gram[i][i])) for i in range(d)]
    scale: Vec = list(roots)
    unit: Mat = [
        [
            1.0 if i == j else s.mul(s.mul(gram[i][j], scale[i]), scale[j]) if j < i else 0.0
            for j in range(d)
        ]
        for i in range(d)
    ]
    inv = _lower_inverse(s.barrier(s.cholesky(unit)))
    bound = d * s.as_array(s.total([s.mul(x, x) for row in inv for x in row]), roots[0])
    # NaN (a zero row, or a matrix not positive definite) compares False: not solid.
    return s.barrier(_Normal(scale, inv, bound <= NORMAL_COND_MAX))


def _nearest_point(
    a: Mat, cols: Sequence[Sequence[Scalar]], normal: _Normal, g: Sequence[Scalar], w: Vec
) -> Vec:
    """The point of ``A f = w`` nearest ``g`` (m entries) moving only the columns kept in
    ``cols`` (A's, the others 0.0): ``f = g + cols^T G^-1 (w - A g)``, G = cols cols^T
    factored in ``normal``."""
    gap = [s.sub(wi, s.dot(row, g)) for wi, row in zip(w, a, strict=True)]
    y = normal.solve(gap)
    out: Vec = s.barrier([s.add(gc, s.dot([col[c] for col in cols], y)) for c, gc in enumerate(g)])
    return out


def _first_max(values: Sequence[jax.Array]) -> tuple[jax.Array, jax.Array]:
    """The largest of the entries and the index of its first occurrence, as numpy's
    ``max`` and ``argmax`` along the cables (NaN propagates into the maximum)."""
    best, index = values[0], jnp.zeros(values[0].shape, jnp.int32)
    for c, v in enumerate(values[1:], 1):
        index = jnp.where(v > best, c, index)
        best = jnp.maximum(best, v)
    return best, index


def _closed_last(
    robot: Robot, q: jax.Array, qd: jax.Array, qdd: jax.Array, ext: jax.Array, method: str
) -> dict[str, jax.Array]:
    """:func:`_closed_form` or :func:`_improved_closed_form`, then :func:`_accept`, at poses
    ``q (d, B)`` (speeds, accelerations, external wrenches ``(d, B)``): forces ``(m, B)``,
    feasible, residual ``(B,)``, the wrench ``(d, B)``, and ``exact (B,)``, False where a
    factorization was not trustworthy (the pose is to be solved again by numpy)."""
    a, w, lo, hi = s.barrier(_problem(robot, q, qd, qdd, ext))
    like = q[0]
    d, m = robot.dof, robot.n_cables
    mid = [0.5 * (x + y) for x, y in zip(lo, hi, strict=True)]
    tol = BOUND_RTOL * _bound_scale(lo, hi)
    normal = _normal(_gram(a))
    f, exact = _nearest_point(a, a, normal, mid, w), normal.solid
    if method == "improved_closed_form":
        free = [jnp.ones(like.shape, bool)] * m
        # Each pass fixes one cable of every pose still violating, so a pose in pass p has
        # m - p free cables: fewer than d in the last pass, which only gives up (NaN) on
        # the poses still violating, as fewer than d cables cannot produce a wrench of R^d.
        for fixed in range(1, m - d + 2):
            over_max, over_at = _first_max([x - y for x, y in zip(f, hi, strict=True)])
            under_max, under_at = _first_max([x - y for x, y in zip(lo, f, strict=True)])
            todo = jnp.maximum(over_max, under_max) > tol
            if fixed > m - d:
                f = [jnp.where(todo, jnp.nan, fc) for fc in f]
                break
            up = over_max > under_max
            cable = jnp.where(up, over_at, under_at)
            hit = [todo & (cable == c) for c in range(m)]
            free = [fr & ~h for fr, h in zip(free, hit, strict=True)]
            f = [
                jnp.where(h, jnp.where(up, y, x), fc)
                for h, x, y, fc in zip(hit, lo, hi, f, strict=True)
            ]
            cols = [[jnp.where(fr, x, 0.0) for x, fr in zip(row, free, strict=True)] for row in a]
            normal = _normal(_gram(cols))
            target = [jnp.where(fr, mc, fc) for fr, mc, fc in zip(free, mid, f, strict=True)]
            moved = _nearest_point(a, cols, normal, target, w)
            f = [jnp.where(todo, x, fc) for x, fc in zip(moved, f, strict=True)]
            exact = exact & ~(todo & ~normal.solid)
    return _accepted(a, w, lo, hi, f, exact)


def _bound_scale(lo: Sequence[jax.Array], hi: Sequence[jax.Array]) -> jax.Array:
    """The pose's largest bound in magnitude ``(B,)``: :func:`_accept`'s scale (its rounding
    allowance is :data:`BOUND_RTOL` of it)."""
    return functools.reduce(
        jnp.maximum, [jnp.maximum(jnp.abs(x), jnp.abs(y)) for x, y in zip(lo, hi, strict=True)]
    )


def _accepted(
    a: Mat,
    w: Vec,
    lo: Sequence[jax.Array],
    hi: Sequence[jax.Array],
    forces: Sequence[Scalar],
    exact: jax.Array,
) -> dict[str, jax.Array]:
    """:func:`_accept` entry by entry on the ``forces`` (m entries) of the problem
    ``(a, w, lo, hi)``: forces within rounding of their bounds clipped onto them, the pose
    feasible when they produce the wrench to :data:`WRENCH_RTOL`. Returns the kernels'
    outputs: forces ``(m, B)`` (NaN where infeasible), feasible, residual, ``exact``
    ``(B,)`` and the wrench ``(d, B)``. A pose with a NaN row of A (a zero-length cable)
    has NaN normal equations, so it is not ``exact``: the numpy route flags it."""
    scale = _bound_scale(lo, hi)
    f = [s.as_array(x, scale) for x in forces]
    like = f[0]
    tol = BOUND_RTOL * scale
    inside = functools.reduce(
        jnp.logical_and,
        [(fc >= x - tol) & (fc <= y + tol) for fc, x, y in zip(f, lo, hi, strict=True)],
    )
    f = [jnp.clip(fc, x, y) for fc, x, y in zip(f, lo, hi, strict=True)]
    safe = [jnp.where(jnp.isnan(fc), 0.0, fc) for fc in f]
    miss = [s.sub(s.dot(row, safe), wi) for row, wi in zip(a, w, strict=True)]
    residual = jnp.sqrt(s.as_array(s.dot(miss, miss), like))
    size = jnp.sqrt(s.as_array(s.dot(w, w), like))
    column = jnp.sqrt(
        functools.reduce(
            jnp.maximum, [s.as_array(s.dot(col, col), like) for col in zip(*a, strict=True)]
        )
    )
    feasible = inside & (residual <= WRENCH_RTOL * (size + column * scale))
    return {
        "forces": jnp.stack([jnp.where(feasible, fc, jnp.nan) for fc in f]),
        "feasible": feasible,
        "residual": jnp.where(feasible, residual, jnp.nan),
        "wrench": s.stack(w, like),
        "exact": exact,
    }


# ---------------------------------------------------------------------------------------------
# Exact QP and LP by face enumeration (see the module's docstring)
# ---------------------------------------------------------------------------------------------


#: The most faces per pose (sum over k <= m - d of C(m, k) 2^k for the QP) that the
#: compiled kernel enumerates, each unrolled in its program: the 8-cable spatial robots
#: (6 DoF, 8 cables) need 129, the paper's 33 and 15. More redundant robots, and faces of
#: more than 2 fixed forces, are enumerated by numpy.
FUSED_FACES = 256


def _faces_fused(robot: Robot) -> bool:
    """Whether ``"min_norm"`` and ``"min_sum"`` run in the compiled kernel: a cable-only
    robot that the closed forms' kernel takes (:func:`_fused`), at most 2 redundant cables
    (every face's Gram matrix 1 x 1 or 2 x 2, solved by formula) and at most
    :data:`FUSED_FACES` faces."""
    m, r = robot.n_cables, robot.n_cables - robot.dof
    return (
        _fused(robot)
        and not robot.joint_actuators
        and r <= 2
        and _count(m, range(r + 1)) <= FUSED_FACES
    )


def _faces_last(
    robot: Robot, q: jax.Array, qd: jax.Array, qdd: jax.Array, ext: jax.Array, objective: str
) -> dict[str, jax.Array]:
    """:func:`_best_face` (``objective`` ``"norm"`` or ``"sum"``), then :func:`_accept`, at
    poses ``q (d, B)`` (speeds, accelerations, external wrenches ``(d, B)``); the outputs
    of :func:`_accepted`, ``exact`` False where the normal equations were not trustworthy.

    f0 = A^+ w and the projector P onto null(A) come from the normal equations' factor
    (:func:`_normal`): with ``B = X S A``, ``A^T (A A^T)^-1 A = B^T B``, so
    ``P = I - B^T B``. A face fixing the forces S at bounds b_S has the point
    ``f = f0 + P[:, S] y``, ``P[S, S] y = b_S - f0_S`` (1 x 1 or 2 x 2, by formula), and
    the objective ``||f0||^2 + y . (b_S - f0_S)`` (f0 is orthogonal to null(A)) or
    ``sum f0 + y . (1^T P)_S``; it counts where its Gram matrix is regular
    (:data:`GRAM_DET_MIN`) and its point lies within the bounds. The faces are scanned in
    numpy's order, the first least kept: the single forces all at once, the pairs in a
    loop (one compiled body, not C(m, 2) unrolled ones: seconds of compilation, not a
    minute), and only the winner's forces are formed."""
    a, w, lo, hi = s.barrier(_problem(robot, q, qd, qdd, ext))
    d, m = robot.dof, robot.n_cables
    like = q[0]
    normal = _normal(_gram(a))
    scaled = [[s.mul(c, x) for x in row] for c, row in zip(normal.scale, a, strict=True)]
    rows = [
        [s.dot(normal.inv[i][: i + 1], [scaled[k][c] for k in range(i + 1)]) for c in range(m)]
        for i in range(d)
    ]
    y0 = normal.solve(w)
    f0 = s.stack([s.dot([row[c] for row in a], y0) for c in range(m)], like)  # (m, B)
    b = s.stack_mat(rows, like)  # (d, m, B)
    proj = jnp.eye(m)[:, :, None] - jnp.einsum("icn,ien->cen", b, b)  # (m, m, B)
    bounds = jnp.stack([jnp.stack(lo), jnp.stack(hi)])  # (2, m, B): lower, upper
    tol = BOUND_RTOL * _bound_scale(lo, hi)
    floor, ceiling = bounds[0] - tol, bounds[1] + tol
    if objective == "norm":
        base, sizes = jnp.sum(f0 * f0, axis=0), range(m - d + 1)
    else:
        base, sizes = jnp.sum(f0, axis=0), range(m - d, m - d + 1)
    weight = jnp.sum(proj, axis=0)  # (m, B): 1^T P, the LP's gain per unit step
    diag = jnp.diagonal(proj, axis1=0, axis2=1).T  # (m, B)
    cables = jnp.arange(m)

    def inside(cand: jax.Array, fixed: jax.Array) -> jax.Array:
        """Whether candidates ``(..., m, B)`` lie within the bounds, the cables ``fixed``
        (``(..., m, 1)``, broadcast) excepted: those sit on their bounds exactly."""
        slack = jnp.minimum(cand - floor, ceiling - cand)
        return jnp.min(jnp.where(fixed, jnp.inf, slack), axis=-2) >= 0

    def gain(step: jax.Array, gap: jax.Array, own: jax.Array) -> jax.Array:
        """The objective's change for a step along fixed cables' columns."""
        return step * (gap if objective == "norm" else own)

    def keep(
        best: jax.Array, index: jax.Array, value: jax.Array, first: int | jax.Array
    ) -> tuple[jax.Array, jax.Array]:
        """The running least ``best`` and its face ``index`` after the faces ``value``
        ``(k, B)`` numbered from ``first``: a face replaces only a strictly larger one."""
        low = jnp.min(value, axis=0)
        better = low < best
        face = (first + jnp.argmin(value, axis=0)).astype(index.dtype)
        return jnp.where(better, low, best), jnp.where(better, face, index)

    # Faces numbered in numpy's order: k = 0; k = 1 cable by cable, the lower bound first;
    # k = 2 the pairs in combinations order, their bounds in product order.
    best, index = jnp.full(like.shape, jnp.inf), jnp.zeros(like.shape, jnp.int32)
    if 0 in sizes:
        best = jnp.where(inside(f0, jnp.zeros((m, 1), bool)), base, jnp.inf)
    if 1 in sizes:
        solid = diag > GRAM_DET_MIN
        gap = bounds - f0  # (2, m, B)
        step = gap / jnp.where(solid, diag, 1.0)
        cand = f0 + proj[None] * step[:, :, None]  # [u, i, c]: cable i at bound u
        ok = solid & inside(cand, jnp.eye(m, dtype=bool)[:, :, None])
        value = jnp.where(ok, base + gain(step, gap, weight), jnp.inf)
        best, index = keep(best, index, jnp.swapaxes(value, 0, 1).reshape(2 * m, -1), 1)
    pairs = list(itertools.combinations(range(m), 2))
    ups = jnp.asarray(list(itertools.product((0, 1), repeat=2)))  # (4, 2)
    if 2 in sizes:
        table = jnp.asarray(pairs)

        def scan(p: jax.Array, carry: tuple[jax.Array, jax.Array]) -> tuple[jax.Array, jax.Array]:
            i, j = table[p, 0], table[p, 1]
            col_i, col_j = proj[i], proj[j]  # (m, B)
            pii, pjj, pij = col_i[i], col_j[j], col_i[j]
            det = pii * pjj - pij * pij
            solid = det > GRAM_DET_MIN
            inv = 1.0 / jnp.where(solid, det, 1.0)
            gap_i = bounds[ups[:, 0], i] - f0[i]  # (4, B)
            gap_j = bounds[ups[:, 1], j] - f0[j]
            y_i = (pjj * gap_i - pij * gap_j) * inv
            y_j = (pii * gap_j - pij * gap_i) * inv
            cand = f0 + col_i * y_i[:, None] + col_j * y_j[:, None]  # (4, m, B)
            ok = solid & inside(cand, ((cables == i) | (cables == j))[:, None])
            value = base + gain(y_i, gap_i, weight[i]) + gain(y_j, gap_j, weight[j])
            return keep(*carry, jnp.where(ok, value, jnp.inf), 1 + 2 * m + 4 * p)

        best, index = jax.lax.fori_loop(0, len(pairs), scan, (best, index))
    # The winner's forces from its fixed cables, in two slots (cable -1: slot unused).
    faces = [[(-1, 0), (-1, 0)]] + [[(i, u), (-1, 0)] for i in range(m) for u in (0, 1)]
    faces += [
        [(i, ui), (j, uj)] for i, j in pairs for ui, uj in itertools.product((0, 1), repeat=2)
    ]
    slots = jnp.asarray(faces)[index]  # (B, 2, 2): per slot its cable and bound

    def at(values: jax.Array, cable: jax.Array) -> jax.Array:
        """``values[cable]`` per pose, for values ``(m, ..., B)`` and cables ``(B,)``."""
        where = jnp.maximum(cable, 0).reshape(1, *[1] * (values.ndim - 2), -1)
        return jnp.take_along_axis(values, where, axis=0)[0]

    cable, upper = slots[:, :, 0].T, slots[:, :, 1].T  # (2, B) each
    fixed = [
        jnp.where(u == 1, at(bounds[1], c), at(bounds[0], c))
        for c, u in zip(cable, upper, strict=True)
    ]
    gaps = [jnp.where(c >= 0, x - at(f0, c), 0.0) for c, x in zip(cable, fixed, strict=True)]
    cols = [at(proj, c) for c in cable]  # (m, B): P's columns of the fixed cables
    p00, p11, p01 = at(diag, cable[0]), at(diag, cable[1]), at(cols[0], cable[1])
    two = cable[1] >= 0
    det = jnp.where(two, p00 * p11 - p01 * p01, p00)
    det = jnp.where(det > 0, det, 1.0)
    y = [
        jnp.where(two, p11 * gaps[0] - p01 * gaps[1], gaps[0]) / det,
        jnp.where(two, p00 * gaps[1] - p01 * gaps[0], 0.0) / det,
    ]
    f = f0 + cols[0] * y[0] + cols[1] * y[1]
    for c, x in zip(cable, fixed, strict=True):
        f = jnp.where(cables[:, None] == c, x, f)
    f = jnp.where(jnp.isfinite(best), f, jnp.nan)
    return _accepted(a, w, lo, hi, list(f), normal.solid)


def _faces(m: int, sizes: range) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per size k: the k-subsets of the m cables (K, k) and the 2^k choices of upper (True)
    or lower bound for each (2^k, k)."""
    out = []
    for k in sizes:
        subsets = list(itertools.combinations(range(m), k))
        ups = list(itertools.product((False, True), repeat=k))
        out.append(
            (
                np.array(subsets, dtype=np.intp).reshape(len(subsets), k),
                np.array(ups, dtype=bool).reshape(len(ups), k),
            )
        )
    return out


def _count(m: int, sizes: range) -> int:
    return sum(math.comb(m, k) * 2**k for k in sizes)


def _least_norm(
    a: np.ndarray, w: np.ndarray, null: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``f0 = A^+ w`` (n, m), the projector P onto null(A) (n, m, m; when ``null``, else
    left empty) and rank A (n,).

    From a QR factorization of A^T (four times cheaper than an SVD at these sizes: 3.7 vs
    13 us per 6 x 7 pose, measured): its last m - d columns of Q span null(A) orthonormally
    to rounding, whatever the conditioning. Poses whose R has a small diagonal entry (A
    nearly rank-deficient: QR does not reveal the rank) take the SVD."""
    n, d, m = a.shape
    f0, proj = np.empty((n, m)), np.empty((n, m, m) if null else (0, m, m))
    rank = np.full(n, d)
    svd = np.ones(n, dtype=bool)
    if m >= d:
        qmat, rmat = np.linalg.qr(np.swapaxes(a, 1, 2), mode="complete" if null else "reduced")
        diag = np.abs(np.diagonal(rmat[:, :d], axis1=1, axis2=2))
        svd = diag.min(-1) <= QR_RANK_RTOL * diag.max(-1)
        qr = ~svd
        top = qmat[qr, :, :d]
        # A = R^T Q1^T, so A^+ w = Q1 R^-T w
        f0[qr] = np.einsum(
            "nmk,nk->nm",
            top,
            np.linalg.solve(np.swapaxes(rmat[qr, :d], 1, 2), w[qr][..., None])[..., 0],
        )
        if null:  # the last m - d columns of Q span null(A)
            rest = qmat[qr, :, d:]
            proj[qr] = np.einsum("nmk,njk->nmj", rest, rest)
    if svd.any():
        u, sv, vt = np.linalg.svd(a[svd], full_matrices=False)
        # numpy's pinv cut-off: singular values below max(d, m) eps sigma_max are zero.
        kept = sv > max(d, m) * np.finfo(float).eps * sv[:, :1]
        inv = np.where(kept, 1.0 / np.where(kept, sv, 1.0), 0.0)
        rows = vt * kept[..., None]  # the row space of A, orthonormal
        f0[svd] = np.einsum("nkm,nk->nm", rows, inv * np.einsum("ndk,nd->nk", u, w[svd]))
        if null:
            proj[svd] = np.eye(m) - np.einsum("nkm,nkj->nmj", rows, rows)
        rank[svd] = kept.sum(-1)
    return f0, proj, rank


def _solve_gram(gram: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Whether each Gram matrix ``(..., k, k)`` is well-conditioned (determinant over
    :data:`GRAM_DET_MIN`), and ``gram^-1 rhs`` for ``rhs (..., k, s)`` (garbage where not).
    k = 1 and 2 (every face of the paper's robots) by formula, elementwise: a LAPACK call
    per face costs more than its arithmetic (measured 20 -> 8 us per planar pose)."""
    k = gram.shape[-1]
    if k == 1:
        det = gram[..., 0, 0]
        return det > GRAM_DET_MIN, rhs / np.where(det > GRAM_DET_MIN, det, 1.0)[..., None, None]
    if k == 2:
        g00, g01, g11 = gram[..., 0, 0], gram[..., 0, 1], gram[..., 1, 1]
        det = g00 * g11 - g01 * g01
        solid = det > GRAM_DET_MIN
        inv = 1.0 / np.where(solid, det, 1.0)
        r0, r1 = rhs[..., 0, :], rhs[..., 1, :]
        y0 = (g11[..., None] * r0 - g01[..., None] * r1) * inv[..., None]
        y1 = (g00[..., None] * r1 - g01[..., None] * r0) * inv[..., None]
        return solid, np.stack([y0, y1], axis=-2)
    solid = np.linalg.det(gram) > GRAM_DET_MIN
    return solid, np.linalg.solve(np.where(solid[..., None, None], gram, np.eye(k)), rhs)


def _best_face(
    a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray, objective: str
) -> np.ndarray:
    """The feasible candidate of least objective (``"norm"``: ||f||^2, ``"sum"``: sum f)
    over the faces of the solution polytope; NaN where none is feasible."""
    n, d, m = a.shape
    f0, proj, rank = _least_norm(a, w)
    top = m - int(rank.min())
    sizes = range(0, top + 1) if objective == "norm" else range(m - int(rank.max()), top + 1)
    tol = BOUND_RTOL * np.maximum(np.abs(lo), np.abs(hi)).max(-1, keepdims=True)
    floor, ceiling = (lo - tol)[:, None], (hi + tol)[:, None]
    best = np.full((n, m), np.inf)
    score = np.full(n, np.inf)
    for subsets, ups in _faces(m, sizes):
        k = subsets.shape[1]
        if k == 0:  # no force fixed: f0 itself
            cand, solid = f0[:, None, :], np.ones((n, 1), dtype=bool)
        else:
            gram = proj[:, subsets[:, :, None], subsets[:, None, :]]  # (n, K, k, k)
            bound = np.where(ups, hi[:, subsets][:, :, None, :], lo[:, subsets][:, :, None, :])
            gap = np.swapaxes(bound - f0[:, subsets][:, :, None, :], -1, -2)  # (n, K, k, 2^k)
            solid, y = _solve_gram(gram, gap)
            # P[S, :] = P[:, S]^T (P is symmetric): the steps of all 2^k sign choices at once
            cand = f0[:, None, None, :] + np.swapaxes(y, -1, -2) @ proj[:, subsets, :]
            # the fixed forces exactly at their bounds, not a rounding either side
            where = np.broadcast_to(subsets[None, :, None, :], bound.shape)
            np.put_along_axis(cand, where, bound, axis=-1)
            cand = cand.reshape(n, -1, m)
            solid = np.repeat(solid, len(ups), axis=1)
        inside = solid & ((cand >= floor) & (cand <= ceiling)).all(-1)
        value = np.einsum("nkm,nkm->nk", cand, cand) if objective == "norm" else cand.sum(-1)
        value = np.where(inside, value, np.inf)
        pick = value.argmin(-1)
        low = value[np.arange(n), pick]
        better = low < score
        score = np.where(better, low, score)
        best[better] = cand[better, pick[better]]
    best[~np.isfinite(score)] = np.nan
    return best


def _enumerated(objective: str) -> Callable[..., np.ndarray]:
    def solve(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        n, d, m = a.shape
        r = max(m - d, 0)  # the redundancy where A has full rank
        sizes = range(r + 1) if objective == "norm" else range(r, r + 1)
        count = _count(m, sizes)
        if count > MAX_CANDIDATES:
            return _linprog(a, w, lo, hi) if objective == "sum" else _highs_qp(a, w, lo, hi)
        per = max(1, _CHUNK_FLOATS // (count * m))
        out = [
            _best_face(a[i : i + per], w[i : i + per], lo[i : i + per], hi[i : i + per], objective)
            for i in range(0, n, per)
        ]
        return np.concatenate(out)

    return solve


def _linprog(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """min sum f per pose by HiGHS (``scipy.optimize.linprog``), for robots too redundant to
    enumerate; NaN where the LP is infeasible."""
    from scipy.optimize import linprog

    out = np.full(lo.shape, np.nan)
    for k in range(a.shape[0]):
        res = linprog(
            np.ones(a.shape[2]),
            A_eq=a[k],
            b_eq=w[k],
            bounds=np.stack([lo[k], hi[k]], axis=-1),
            method="highs",
        )
        if res.status == 0:
            out[k] = res.x
    return out


def _highs_qp(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """min ||f||^2 per pose by HiGHS' QP solver (``highspy``), for robots too redundant to
    enumerate; NaN where the QP is infeasible."""
    import highspy  # lazily: only the most redundant robots need it

    n, d, m = a.shape
    solver = highspy.Highs()
    solver.setOptionValue("output_flag", False)
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = m, d
    lp.col_cost_ = np.zeros(m)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = np.arange(0, d * m + 1, d)
    lp.a_matrix_.index_ = np.tile(np.arange(d), m)
    hessian = highspy.HighsHessian()  # the identity: 1/2 f^T I f
    hessian.dim_, hessian.format_ = m, highspy.HessianFormat.kTriangular
    hessian.start_, hessian.index_, hessian.value_ = np.arange(m + 1), np.arange(m), np.ones(m)
    out = np.full((n, m), np.nan)
    for k in range(n):
        lp.col_lower_, lp.col_upper_ = lo[k], hi[k]
        lp.row_lower_ = lp.row_upper_ = w[k]
        lp.a_matrix_.value_ = a[k].T.ravel()
        solver.passModel(lp)
        solver.passHessian(hessian)
        solver.run()
        if solver.getModelStatus() == highspy.HighsModelStatus.kOptimal:
            out[k] = solver.getSolution().col_value
    return out


_SOLVERS: dict[str, Callable[..., np.ndarray]] = {
    "min_norm": _enumerated("norm"),
    "min_sum": _enumerated("sum"),
    "closed_form": _closed_form,
    "improved_closed_form": _improved_closed_form,
}
