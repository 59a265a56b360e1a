"""The optimiser: SLSQP on the smooth surrogate at decreasing temperatures, keeping the
best design by the hard objective, inside the box and the constraints."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import jax
import numpy as np

from .._design_space import check_constraints
from .._errors import InputError, SolverError
from .._progress import Progress, tell
from ..model import Robot
from ._objective import RegionObjective
from ._params import INERTIA_RTOL, Design

Array = jax.Array


#: A design meets ``min_clearance`` where its least clearance is at most this far below
#: it (m): SLSQP's constraints hold to its own tolerance, not exactly.
CLEARANCE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Step:
    """One evaluation of the optimiser: ``hard`` and ``surrogate`` objective values at
    ``temperature``."""

    hard: float
    surrogate: float
    temperature: float


@dataclass(frozen=True)
class DesignResult:
    """The outcome of :func:`optimize`.

    Attributes
    ----------
    x : array, shape (n,) — the best design found (best hard objective evaluated).
    robot : its validated robot.
    before, after : the hard objective at ``x0`` and at ``x``.
    history : every evaluation, in order.
    temperatures : the temperature of each stage.
    message : the last stage's optimiser message.
    min_cable_length : the constraint's minimum length, m (None without it).
    shortest_cables : with it, per cable its shortest length over the region at ``x``
        (m), shape (m,).
    min_clearance : the clearance constraint's minimum, m (None without it).
    clearance_before, clearance_after : with it, the least signed clearance of any pair
        over the region at ``x0`` and at ``x``, m.
    """

    x: np.ndarray
    robot: Robot
    before: float
    after: float
    history: tuple[Step, ...]
    temperatures: tuple[float, ...]
    message: str
    min_cable_length: float | None = None
    shortest_cables: np.ndarray | None = None
    min_clearance: float | None = None
    clearance_before: float | None = None
    clearance_after: float | None = None


def default_temperatures(obj: RegionObjective, x: object) -> tuple[float, ...]:
    """Three stages, each a third of the last, starting from a tenth of the SEACM scale of
    the region at ``x`` (the worst case's magnitude for ``"worst-seacm"``, the median
    |SEACM| otherwise): wide enough that the first stage sees many poses' facets, narrow
    enough at the end that the surrogate's bias (<= T log K) is a small part of it."""
    values = obj.seacm(x)
    finite = np.abs(values[np.isfinite(values)])
    scale = float(np.median(finite)) if finite.size else 1.0
    if obj.kind == "worst-seacm" and finite.size:
        scale = max(float(abs(np.min(values))), 1e-3 * scale)
    scale = scale if scale > 0 else 1.0
    return tuple(0.1 * scale / 3**k for k in range(3))


#: Slack an evaluated design may have in a constraint and still be kept, relative to the
#: constraint's scale (the budget, the minimum length, a link's largest moment): SLSQP
#: meets its constraints to about this, and a nanometre or a 1e-9 N is no design change.
FEASIBILITY_RTOL = 1e-9


def _triangle_rows(d: Design, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """The linear constraints ``A x >= 0`` that keep every varied link's principal moments
    within the triangle inequality l_i + l_j - l_k >= 0, rows ``(r, n)``: only those the box
    can break (lower_i + lower_j < upper_k; the box already keeps the moments >= 0)."""
    rows = []
    for k in range(len(d.robot.links)):
        at = [j for j, (g, i, _, _) in enumerate(d.entries) if g == "inertias" and i == k]
        if not at:
            continue
        for big in range(3):
            pair = [at[a] for a in range(3) if a != big]
            if lower[pair].sum() < upper[at[big]]:
                row = np.zeros(d.size)
                row[pair] = 1.0
                row[at[big]] = -1.0
                rows.append(row)
    return np.array(rows).reshape(-1, d.size)


type ValuesAndJacobian = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def _last_x(fn: ValuesAndJacobian) -> ValuesAndJacobian:
    """``fn`` remembered at the last x: SLSQP asks for a constraint's values and for its
    Jacobian separately, at the same x."""
    last: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def call(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = np.asarray(x, dtype=float).tobytes()
        if key not in last:
            last.clear()
            last[key] = fn(x)
        return last[key]

    return call


def _at_least(fn: ValuesAndJacobian, floor: float) -> dict[str, Any]:
    """SLSQP's inequality ``fn(x)[0] >= floor`` (one per value), Jacobian ``fn(x)[1]``."""
    return {"type": "ineq", "fun": lambda x: fn(x)[0] - floor, "jac": lambda x: fn(x)[1]}


def optimize(
    obj: RegionObjective,
    x0: object = None,
    *,
    temperatures: Sequence[float] | None = None,
    max_iter: int = 40,
    force_budget: float | None = None,
    min_cable_length: float | None = None,
    min_clearance: float | None = None,
    progress: Progress | None = None,
) -> DesignResult:
    """Maximise ``obj`` over the design's box by SciPy's L-BFGS-B on the surrogate, one
    run per temperature (warm-started), gradients by JAX; SciPy's SLSQP instead (L-BFGS-B
    takes bounds only) when there are constraints: a force budget, a minimum cable length,
    a minimum clearance, or principal moments (``inertias``) whose box can break the
    triangle inequality.

    Parameters
    ----------
    obj : the objective (:func:`objective`).
    x0 : array, shape (n,) — the start (default: the robot's own numbers).
    temperatures : the surrogate's temperature per stage (default
        :func:`default_temperatures`).
    max_iter : optimiser iterations per stage.
    force_budget : the total of the varied f_max, N (needs the ``force-max`` group of a
        robot with constant force bounds).
    min_cable_length : m, > 0: every cable's length at every pose of the region stays >=
        this (a cable too short to reel, a platform too close to the frame). One
        inequality per cable, its shortest length over the region minus the minimum; its
        Jacobian by JAX (the shortest pose's gradient). It holds at the region's poses,
        not between them; the start need not meet it.
    min_clearance : m: every pair that can interfere (cables with each other, with the
        links' shapes and the obstacles; :func:`cablecap.interference.pairs`) keeps at
        least this signed clearance at every pose of the region. One inequality per pair,
        its least clearance over the region minus the minimum; its Jacobian by JAX
        through the traced attachments (the closest pose's gradient). At the region's
        poses, not between them; the start need not meet it.
    progress : called as ``progress(stage, done, total)`` (:mod:`cablecap._progress`): the
        start's objective, then each stage's evaluations as they happen (their number is
        not known in advance: ``total`` is None).

    Returns
    -------
    DesignResult, the design kept being the evaluated one with the best hard objective
    among those meeting every constraint (to :data:`FEASIBILITY_RTOL`); :class:`SolverError`
    if none gave a finite objective.
    """
    import scipy.optimize

    d = obj.design
    lower, upper = d.bounds
    start = d.x0 if x0 is None else d._check(x0)
    start = np.clip(start, lower, upper)
    forces = np.array([g == "force-max" for g, *_ in d.entries])
    check_constraints(
        d.robot, [g for g, _ in d.vary], force_budget, min_cable_length, start[forces]
    )
    if min_clearance is not None and not math.isfinite(min_clearance):
        raise InputError(f"min_clearance must be a finite distance (m), got {min_clearance}")
    tell(progress, "start objective")
    stages = tuple(float(t) for t in (temperatures or default_temperatures(obj, start)))
    if not stages or not all(math.isfinite(t) and t > 0 for t in stages):
        raise InputError(f"temperatures must be positive, got {stages}")
    constraints: list[dict[str, Any]] = []
    # Whether an evaluated design meets every constraint: only those are kept.
    checks: list[Callable[[np.ndarray], bool]] = []
    if force_budget is not None:
        budget = float(force_budget)
        constraints.append(
            {
                "type": "ineq",
                "fun": lambda x: budget - x[forces].sum(),
                "jac": lambda x: -forces.astype(float),
            }
        )
        checks.append(lambda x: x[forces].sum() <= budget + FEASIBILITY_RTOL * abs(budget))
    triangle = _triangle_rows(d, lower, upper)
    if triangle.size:
        d.robot_at(start)  # InputError naming the link if the start's moments are not physical
        constraints.append(
            {"type": "ineq", "fun": lambda x: triangle @ x, "jac": lambda x: triangle}
        )
        checks.append(lambda x: d.inertia_violation(x) <= INERTIA_RTOL)
    if min_cable_length is not None:
        shortest = float(min_cable_length)
        lengths = _last_x(obj.shortest_cables)
        constraints.append(_at_least(lengths, shortest))
        checks.append(lambda x: bool(lengths(x)[0].min() >= shortest * (1 - FEASIBILITY_RTOL)))
    clearance_before = None
    if min_clearance is not None:
        limit = float(min_clearance)
        clear = _last_x(obj.least_clearances)
        if not clear(start)[0].size:
            raise InputError(
                f"min_clearance: robot {d.robot.name!r} has no pairs that can interfere"
            )
        clearance_before = float(clear(start)[0].min())
        constraints.append(_at_least(clear, limit))
        checks.append(lambda x: bool(clear(x)[0].min() >= limit - CLEARANCE_TOLERANCE))
    history: list[Step] = []
    best = (-math.inf, start)
    before = obj.hard(start)
    message = ""
    x = start
    for k, temperature in enumerate(stages):
        stage = f"stage {k + 1}/{len(stages)} (T = {temperature:.3g}), evaluations"
        tell(progress, stage, 0, None)
        evaluations = 0

        def fun(
            v: np.ndarray, t: float = temperature, stage: str = stage
        ) -> tuple[float, np.ndarray]:
            nonlocal best, evaluations
            soft, grad, hard = obj.surrogate(v, t)
            history.append(Step(hard, soft, t))
            evaluations += 1
            tell(progress, stage, evaluations, None)
            if math.isfinite(hard) and hard > best[0] and all(ok(v) for ok in checks):
                best = (hard, np.array(v))
            if not math.isfinite(soft):  # a pose without a valid facet: step back
                return math.inf, np.zeros_like(v)
            return -soft, -grad

        result = scipy.optimize.minimize(
            fun,
            x,
            jac=True,
            method="SLSQP" if constraints else "L-BFGS-B",
            bounds=list(zip(lower, upper, strict=True)),
            constraints=constraints,
            options={"maxiter": max_iter},
        )
        x = np.clip(result.x, lower, upper)
        message = str(result.message)
    if not math.isfinite(best[0]):
        why = " meeting every constraint" if checks else ""
        raise SolverError(
            f"design optimisation ({obj.kind}): no finite objective{why} was evaluated"
        )
    x_best = best[1]
    robot = d.robot_at(x_best)
    lengths_at = None if min_cable_length is None else obj.shortest_cables(x_best)[0]
    return DesignResult(
        x_best,
        robot,
        before,
        obj.hard(x_best),
        tuple(history),
        stages,
        message,
        None if min_cable_length is None else float(min_cable_length),
        lengths_at,
        None if min_clearance is None else float(min_clearance),
        clearance_before,
        None if min_clearance is None else float(obj.least_clearances(x_best)[0].min()),
    )
