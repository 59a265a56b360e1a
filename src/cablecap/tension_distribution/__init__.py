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
:func:`cablecap.multibody.joint_actuation`, and at the optimum one of them is 0). Both
weigh a newton of cable force and a newton metre (or newton) of joint force alike. The
closed forms are defined for cables only: they refuse a hybrid robot.

An unbounded joint actuator (tau_min = -inf, tau_max = inf, a CASPR hybrid loaded without
tau_max) meets its row j of the wrench equation whatever the other unknowns are, so the
exact methods solve the other rows (their objective over the cables and the bounded
actuators only) and then set tau_j = w_j - (-L^T f + S_b tau_b)_j from row j: the forces
of the robot whose actuator takes whatever its row needs, not a least-norm tau_j.

Where the wrench lies outside W(q), :func:`actuation_for` gives the nearest the robot can
make instead: the bounded least-squares forces (SciPy's ``lsq_linear``, pose by pose) of
``min ||-L^T f + S tau - w||`` within the bounds, with their residual. The simulator
(:mod:`cablecap.simulation`) and the time-optimal motions (:mod:`cablecap.timeopt`) take
their forces, their wrench sets' generators (:func:`wrench_generators`) and a hybrid
robot's actuator columns (:func:`joint_columns`) from here: one force allocation.

Enumeration suits the small redundancy of most cable robots (the paper's planar robot: 33
QP candidates per pose, the spatial one: 15, an 8-cable spatial robot: 129); measured
against per-pose solvers in ``benchmarks/bench_tensions.py``. Robots with more candidates
than :data:`MAX_CANDIDATES` are solved pose by pose by HiGHS: the LP through
``scipy.optimize.linprog``, the QP through ``highspy`` (lazily imported: a dependency,
loaded only when needed).

Two routes compute the same forces. For cable-only robots under
:data:`cablecap.multibody.DENSE_DOF` coordinates (and, for the QP and the LP, at most 2
redundant cables) one compiled program per robot does everything pose by pose, batched:
the wrench by projected Newton-Euler (:func:`cablecap.multibody.inverse_dynamics`, no M
or Christoffel symbols), A from the frames' derivatives
(:func:`cablecap.multibody.cable_rows`), the normal equations ``A A^T`` scaled to a unit
diagonal and factored by an unrolled Cholesky (:func:`_normal`), the closed forms or the
faces, and the acceptance test (:func:`_closed_last`, :func:`_faces_last`). The normal
equations lose cond(A A^T) eps where a QR loses cond(A) eps, so a pose whose scaled
condition number may exceed :data:`NORMAL_COND_MAX` (near a singularity of A) is solved
again by the other route: A from :func:`cablecap.multibody.cable_rows` too, then numpy's
QR, or SVD where the QR cannot tell the rank (:func:`_least_norm`). Other robots take
that route for every pose.
"""

from __future__ import annotations

from ._api import METHODS, Tensions, tensions
from ._hybrid import (
    JointColumns,
    actuation_for,
    actuator_names,
    bounded_least_squares,
    forces_for,
    joint_columns,
    needed_wrench,
    quotient_generators,
    require_bounded,
    wrench_generators,
)
from ._tolerances import (
    BOUND_RTOL,
    GRAM_DET_MIN,
    MAX_CANDIDATES,
    NORMAL_COND_MAX,
    QR_RANK_RTOL,
    WRENCH_RTOL,
)

__all__ = [
    "BOUND_RTOL",
    "GRAM_DET_MIN",
    "MAX_CANDIDATES",
    "METHODS",
    "NORMAL_COND_MAX",
    "QR_RANK_RTOL",
    "WRENCH_RTOL",
    "JointColumns",
    "Tensions",
    "actuation_for",
    "actuator_names",
    "bounded_least_squares",
    "forces_for",
    "joint_columns",
    "needed_wrench",
    "quotient_generators",
    "require_bounded",
    "tensions",
    "wrench_generators",
]
