"""Simulated motion along straight lines of joint space, the forces from an LP at every stage.

The simulations of :func:`cablecap.validate.check_braking`. The forward dynamics,
qdd = M^-1 (-L^T f + S tau - C - G), are integrated by RK4 in time; at every stage the
forces (cables', and a hybrid robot's joint actuators') are an LP's solution over them
(HiGHS through ``highspy``): within their bounds, and such that qdd = sdd u, the robot
staying on its line q0 + s u, with the sdd nearest a target or the least (the most
deceleration). Batched over lines; the LPs are solved one by one (a third of a
millisecond each).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ._errors import SolverError
from ._progress import Progress, tell
from .braking import MAX_DISTANCE
from .model import Robot
from .multibody import dynamics
from .tension_distribution import joint_columns, require_bounded, wrench_generators

#: A pose counts as held at rest where forces exceeding their bounds by at most this
#: fraction of the largest force bound hold it (the LP's own tolerance is ~1e-7 N).
HELD_RTOL = 1e-6

# How a run ended: still running, at rest where it can be held (within the bounds), no
# forces within bounds kept the line, at rest where it cannot be held, outside the bounds
# (or past MAX_DISTANCE), or not at rest when the steps ran out.
_RUNNING, STOPPED, VIOLATED, UNHELD, OUTSIDE, TIMEOUT = range(6)

#: sdd targets of the lines ``pairs (k,)`` at distances ``s (k,)`` along them and speeds
#: ``sd (k,)``, ``(k,)``.
Target = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


class Lines(NamedTuple):
    """Lines of a robot: start poses q and unit directions u ``(p, d)``, and where the
    robot must stop, ``low`` and ``high`` ``(d,)`` (+-inf: no bound)."""

    robot: Robot
    q: np.ndarray
    u: np.ndarray
    low: np.ndarray
    high: np.ndarray


class Run(NamedTuple):
    """How the runs ended, per line ``(p,)``: ``kind`` (:data:`STOPPED`, ...); where no
    forces kept the line, the least amount by which forces had to exceed their bounds to
    do so (NaN elsewhere; N, or N m for joint actuators); the largest |sdd - target|; the
    largest distance from the line over the distance travelled; and the speed at the end
    over the start speed."""

    kind: np.ndarray
    excess: np.ndarray
    deviation: np.ndarray
    line_error: np.ndarray
    final_speed: np.ndarray


def stop_box(
    robot: Robot, bounds: tuple[ArrayLike, ArrayLike] | None
) -> tuple[np.ndarray, np.ndarray]:
    """Where the robot must stop, ``(lo (d,), hi (d,))``, as ``braking_speed`` has it: the
    caller's bounds, else the joint limits; none (+-inf) on periodic coordinates."""
    d = robot.dof
    if bounds is None:
        lo = [x for lk in robot.links for x in (lk.q_min or (-math.inf,) * lk.joint_type.dof)]
        hi = [x for lk in robot.links for x in (lk.q_max or (math.inf,) * lk.joint_type.dof)]
        low, high = np.array(lo, dtype=float), np.array(hi, dtype=float)
    else:
        low, high = (np.broadcast_to(np.asarray(b, dtype=float), (d,)) for b in bounds)
    per = np.asarray(robot.periodic, dtype=bool)
    return np.where(per, -math.inf, low), np.where(per, math.inf, high)


class _LP:
    """Dense LPs through one HiGHS instance: ``solve`` gives x, or None where infeasible."""

    def __init__(self) -> None:
        import highspy  # lazily, like the tension QP: only these simulations need it

        self._highs = highspy
        self._solver = highspy.Highs()
        self._solver.setOptionValue("output_flag", False)

    def solve(
        self,
        cost: np.ndarray,
        a: np.ndarray,
        rows: tuple[np.ndarray, np.ndarray],
        cols: tuple[np.ndarray, np.ndarray],
    ) -> np.ndarray | None:
        """min cost.x s.t. rows[0] <= a x <= rows[1], cols[0] <= x <= cols[1] (inf: none)."""
        hs = self._highs
        lp = hs.HighsLp()
        lp.num_row_, lp.num_col_ = a.shape
        lp.col_cost_ = cost
        inf = hs.kHighsInf
        lp.col_lower_, lp.col_upper_ = (np.clip(c, -inf, inf) for c in cols)
        lp.row_lower_, lp.row_upper_ = (np.clip(r, -inf, inf) for r in rows)
        lp.a_matrix_.format_ = hs.MatrixFormat.kColwise
        lp.a_matrix_.start_ = np.arange(0, a.size + 1, a.shape[0])
        lp.a_matrix_.index_ = np.tile(np.arange(a.shape[0]), a.shape[1])
        lp.a_matrix_.value_ = np.ascontiguousarray(a.T).ravel()
        self._solver.passModel(lp)
        self._solver.run()
        status = self._solver.getModelStatus()
        if status == hs.HighsModelStatus.kOptimal:
            return np.array(self._solver.getSolution().col_value)
        if status == hs.HighsModelStatus.kInfeasible:
            return None
        raise SolverError(f"line LP: HiGHS ended with {self._solver.modelStatusToString(status)}")

    def line(
        self,
        gens: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        mu: np.ndarray,
        rhs: np.ndarray,
        target: float | None,
    ) -> tuple[float, np.ndarray] | None:
        """An sdd and forces x ``(g,)`` within [lo, hi] with gens x - mu sdd = rhs (mu = M u,
        rhs = C + G: the robot stays on its line): the sdd nearest ``target``, or the least
        for None. Variables (sdd, e >= |sdd - target|, x). None where no forces do."""
        d, g = gens.shape
        free = np.array([-math.inf, -math.inf])
        cols = (np.r_[free, lo], np.r_[-free, hi])
        eq = np.column_stack([-mu, np.zeros(d), gens])
        if target is None:
            got = self.solve(np.r_[1.0, np.zeros(g + 1)], eq, (rhs, rhs), cols)
        else:
            near = np.zeros((2, g + 2))
            near[:, :2] = [[1.0, -1.0], [1.0, 1.0]]  # sdd - e <= target <= sdd + e
            got = self.solve(
                np.r_[0.0, 1.0, np.zeros(g)],
                np.vstack([eq, near]),
                (np.r_[rhs, -math.inf, target], np.r_[rhs, target, math.inf]),
                cols,
            )
        return None if got is None else (float(got[0]), got[2:])

    def excess(
        self, gens: np.ndarray, lo: np.ndarray, hi: np.ndarray, mu: np.ndarray, rhs: np.ndarray
    ) -> float:
        """The least t (negative: a margin) such that forces within [lo - t, hi + t] give
        gens x - mu sdd = rhs for some sdd (mu = 0: hold the pose); inf where none do.
        Variables (sdd, x, t)."""
        d, g = gens.shape
        eye, col, one = np.eye(g), np.zeros((g, 1)), np.ones((g, 1))
        a = np.vstack(
            [
                np.column_stack([-mu, gens, np.zeros(d)]),
                np.block([[col, eye, -one], [col, eye, one]]),
            ]
        )
        got = self.solve(
            np.r_[np.zeros(g + 1), 1.0],
            a,
            (np.r_[rhs, np.full(g, -math.inf), lo], np.r_[rhs, hi, np.full(g, math.inf)]),
            (np.full(g + 2, -math.inf), np.full(g + 2, math.inf)),
        )
        return math.inf if got is None else float(got[-1])


def _held(lp: _LP, robot: Robot, q: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Whether forces within bounds (to HELD_RTOL of ``scale (p,)``) hold each pose of q
    ``(p, d)`` at rest."""
    dyn = dynamics(robot, q)
    gens, lo, hi = wrench_generators(dyn, joint_columns(robot))
    zero = np.zeros(robot.dof)
    return np.array(
        [
            lp.excess(gens[k], lo[k], hi[k], zero, dyn.G[k]) <= HELD_RTOL * scale[k]
            for k in range(q.shape[0])
        ],
        dtype=bool,
    )


def drive(
    lines: Lines,
    v0: np.ndarray,
    dt: np.ndarray,
    steps: int,
    target: Target | None,
    progress: Progress | None = None,
) -> Run:
    """RK4 from the lines' poses at speeds v0 ``(p,)`` along them, steps of dt ``(p,)``,
    the forces at every stage giving the sdd nearest ``target`` (``None``: the least).
    A run ends at rest (its speed along the line at most 0), where no forces keep the
    line, outside the bounds, or after ``steps`` steps. ``progress`` gets "steps"."""
    robot, q0, u = lines.robot, lines.q, lines.u
    require_bounded(robot, "the braking check's line drive")
    joints = joint_columns(robot)
    lp = _LP()
    p = q0.shape[0]
    kind = np.full(p, _RUNNING)
    excess, deviation, off, along = np.full(p, np.nan), np.zeros(p), np.zeros(p), np.zeros(p)
    _, lo0, hi0 = wrench_generators(dynamics(robot, q0), joints)
    scale = np.max(np.maximum(np.abs(lo0), np.abs(hi0)), axis=1)
    q, v = q0.copy(), v0[:, None] * u

    def rate(live: np.ndarray, qq: np.ndarray, vv: np.ndarray) -> np.ndarray:
        # The forward dynamics with the LP's forces, M^-1 (gens x - C - G): sdd u to the
        # LP's tolerance. A run whose LP finds no forces ends at this stage.
        dyn = dynamics(robot, qq)
        gens, lo, hi = wrench_generators(dyn, joints)
        rhs = dyn.coriolis(vv) + dyn.G
        mu = np.einsum("nij,nj->ni", dyn.M, u[live])
        want = None
        if target is not None:
            along = np.einsum("nd,nd->n", qq - q0[live], u[live])
            want = target(live, along, np.einsum("nd,nd->n", vv, u[live]))
        acc = np.zeros_like(qq)
        for j, k in enumerate(live):
            got = lp.line(gens[j], lo[j], hi[j], mu[j], rhs[j], None if want is None else want[j])
            if got is None:
                if kind[k] == _RUNNING:
                    kind[k] = VIOLATED
                    excess[k] = lp.excess(gens[j], lo[j], hi[j], mu[j], rhs[j])
                continue
            sdd, x = got
            if want is not None:
                deviation[k] = max(deviation[k], abs(sdd - want[j]))
            acc[j] = np.linalg.solve(dyn.M[j], gens[j] @ x - rhs[j])
        return acc

    tell(progress, "steps", 0, steps)
    for step in range(steps):
        live = np.flatnonzero(kind == _RUNNING)
        if not live.size:
            break
        h = dt[live, None]
        ql, k1q = q[live], v[live]
        k1v = rate(live, ql, k1q)
        k2q = k1q + 0.5 * h * k1v
        k2v = rate(live, ql + 0.5 * h * k1q, k2q)
        k3q = k1q + 0.5 * h * k2v
        k3v = rate(live, ql + 0.5 * h * k2q, k3q)
        k4q = k1q + h * k3v
        k4v = rate(live, ql + h * k3q, k4q)
        go = kind[live] == _RUNNING
        ok = live[go]
        q[ok] = (ql + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q))[go]
        v[ok] = (k1q + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v))[go]
        rel = q[ok] - q0[ok]
        s = np.einsum("nd,nd->n", rel, u[ok])
        off[ok] = np.maximum(off[ok], np.linalg.norm(rel - s[:, None] * u[ok], axis=1))
        along[ok] = np.maximum(along[ok], np.abs(s))
        inside = np.all((q[ok] >= lines.low) & (q[ok] <= lines.high), axis=1)
        inside &= s <= MAX_DISTANCE
        sd = np.einsum("nd,nd->n", v[ok], u[ok])
        rest = sd <= 0
        if rest.any():
            # Where the robot comes to rest within the step, its speed along the line taken
            # linear in time there: from the step's start, half that speed times the time to
            # 0. Not the step's end, past it.
            stop = ok[rest]
            before = np.einsum("nd,nd->n", k1q[go][rest], u[stop])
            to_rest = before / np.maximum(before - sd[rest], np.finfo(float).tiny) * dt[stop]
            at = ql[go][rest] + (0.5 * before * to_rest)[:, None] * u[stop]
            inside[rest] = np.all((at >= lines.low) & (at <= lines.high), axis=1)
            inside[rest] &= np.einsum("nd,nd->n", at - q0[stop], u[stop]) <= MAX_DISTANCE
            held = _held(lp, robot, at, scale[stop])
            kind[stop] = np.where(inside[rest], np.where(held, STOPPED, UNHELD), OUTSIDE)
        kind[ok[~rest & ~inside]] = OUTSIDE
        tell(progress, "steps", step + 1, steps)
    kind[kind == _RUNNING] = TIMEOUT
    line_error = off / np.maximum(along, np.finfo(float).tiny)
    return Run(kind, excess, deviation, line_error, np.linalg.norm(v, axis=1) / v0)


def first_stop(
    lines: Lines,
    v0: np.ndarray,
    dt: np.ndarray,
    steps: int,
    targets: list[Target | None],
    progress: Progress | None = None,
) -> Run:
    """:func:`drive` with each of ``targets`` in turn on the lines not yet at rest where
    they can be held: a line passes when one of them brings it there. The kind, excess
    and final speed are the last run's of each line; the deviation and the line error the
    first run's (the others have no target to deviate from, or follow another)."""
    first = drive(lines, v0, dt, steps, targets[0], progress)
    kind, excess, speed = first.kind.copy(), first.excess.copy(), first.final_speed.copy()
    for target in targets[1:]:
        todo = np.flatnonzero(kind != STOPPED)
        if not todo.size:
            break
        part = Lines(lines.robot, lines.q[todo], lines.u[todo], lines.low, lines.high)
        run = drive(part, v0[todo], dt[todo], steps, target, progress)
        kind[todo], excess[todo], speed[todo] = run.kind, run.excess, run.final_speed
    return Run(kind, excess, first.deviation, first.line_error, speed)
